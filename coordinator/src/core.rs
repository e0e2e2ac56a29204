//! The coordinator core: the I/O-free state machine of the cell's coordinator, in the
//! shape of a sans-IO protocol implementation. It is fed one input type with the time
//! (`handle`) and polled for what it decided (`poll_*`); it never reads a clock, a
//! socket or a file. The Zenoh process, the simulator and the replay tool drive this
//! same struct, so one set of timing rules runs in all of them (`docs/cores.md`).
//!
//! # Layout
//! `impl CoordinatorCore` is split by what each part does: this file (construction,
//! `handle` and its per-kind handlers, the polls, the timer table, the step and the
//! orderly stop, the getters), `evaluation.rs` (one evaluation of the law and its
//! commands), `service.rs` (the task service's inputs and polls). The parts it is
//! made of:
//! - [`input`]: the one input type, and what the core made of one.
//! - [`recorded`]: the core that writes each input to a log first ([`Recorded`](recorded::Recorded)).
//! - [`timing`]: the timing rules — when to step, staleness, extrapolation, blends.
//! - [`cycle`]: rule 0 — who is answered when: steps that begin a cycle, answers on
//!   arrival within it, the deadline step.
//! - [`arms`]: each arm's latest state, round trip and age from echoed timestamps,
//!   liveliness, safe-mode spell; whether it lets the cell run ([`Unfit`](arms::Unfit)).
//! - [`round_trips`]: every arm's round trips as a histogram, and when they no
//!   longer fit the commands' validity.
//! - [`accuracy`]: how well the cell tracked, as the core estimates it (RMS and
//!   maxima of the absolute and internal errors while carried).
//! - [`validity`]: how long a command stays valid: fixed, or from each arm's link.
//! - [`prediction`]: a state message → the control law's input, moved over its age.
//! - [`supervisor`]: the cell's modes (starting, running, holding, tripped), the task
//!   clock, the reference of every step, hold, resync and bumpless blends.
//! - [`schedule`]: the gains scheduled on the measured round trip (the delay-margin
//!   rule), bounded below, bumpless.
//! - [`trip`]: the healthy envelope; outside it for long enough, the cell stops
//!   every arm, latched.
//! - [`status`]: the status message built from the core's parts.
//! - [`errors`]: why a state was refused, why a step produced no commands.
//! - [`events`]: the events the core reports and the counters it keeps.

pub mod accuracy;
pub mod arms;
pub mod clearance;
pub mod cycle;
pub mod errors;
// One evaluation of the law — a step's or an answer's — and its commands.
mod evaluation;
pub mod events;
pub mod input;
pub mod obstacles;
pub mod prediction;
pub mod recorded;
pub mod round_trips;
pub mod schedule;
// Tasks at run time: the runner after each step, requests and controls.
mod service;
pub mod status;
pub mod supervisor;
pub mod timing;
pub mod trip;
pub mod validity;

pub use errors::{StateRejected, StepError};

use std::collections::VecDeque;

use coop_protocol::{ArmCommand, ArmState, CellMode, CommandMode, CoordinatorStatus};
use nalgebra::{Isometry3, Vector6};

use crate::core::accuracy::{Accuracy, internal_errors};
use crate::core::arms::{Arm, Unfit};
use crate::core::cycle::Cycle;
use crate::core::events::{CoordinatorStats, Event};
use crate::core::prediction::StateInputs;
use crate::core::round_trips::RoundTrips;
use crate::core::schedule::{GainSchedule, ScheduleConfig, internal_stiffness};
use crate::core::supervisor::{Supervisor, SupervisorConfig};
use crate::core::timing::{StepClock, TimingConfig};
use crate::core::trip::{TripConfig, TripReason};
use crate::core::validity::Validity;
use crate::law::config::{ConfigError, ControllerConfig};
use crate::law::control_law::{Controller, Reference};
use crate::law::trajectory::{InternalSchedule, Trajectory};
use crate::task::runner::TaskNews;
use crate::task::{TaskConfig, TaskRecord, TaskRunner};
use coop_protocol::task::{Phase, TaskProgress};
use input::{CoordinatorInput, Handled};

/// Static set-up of a coordinator.
#[derive(Debug, Clone)]
pub struct CoordinatorConfig {
    /// The control law's configuration.
    pub controller: ControllerConfig,
    /// ᵒT_gᵢ for every arm.
    pub grasp_offsets: Vec<Isometry3<f64>>,
    /// Joints of every arm (to validate states).
    pub dofs: Vec<usize>,
    /// A command is valid until its state's sample time plus this (agent clock):
    /// fixed, or from each arm's measured link (`validity.rs`).
    pub validity: Validity,
    /// Grasp stiffness per arm, when the absolute pose is corrected for deflection.
    pub deflection_correction: Option<Vec<[f64; 6]>>,
    /// Bumpless start: the desired internal wrench begins at the measured one and
    /// blends into the task's schedule over this many seconds (minimum-jerk); 0 = off.
    pub internal_blend_s: f64,
    /// When to step, staleness, extrapolation, hold and resync rules.
    pub timing: TimingConfig,
    /// In a hold the desired internal wrench ramps to this fraction of its value at
    /// the hold's start (0: release the squeeze entirely, 1: keep it).
    pub hold_internal_fraction: f64,
    /// The envelope past which the cell trips (stops every arm); None: never.
    pub trip: Option<TripConfig>,
    /// The cell as a service: tasks at run time (None: the one scripted task of
    /// `new`'s trajectory, with the object grasped from the start).
    pub service: Option<TaskConfig>,
    /// Gains scheduled on the measured round trip (None: the configured gains
    /// always).
    pub schedule: Option<ScheduleConfig>,
    /// The accuracy figures count the steps this long after the first, s.
    pub settle_time: f64,
    /// The clearance monitor's model and distances (None: no clearance checks).
    pub clearance: Option<clearance::ClearanceConfig>,
    /// The calibration its cell was configured with, for the status (None: the
    /// nominal cell).
    pub calibration: Option<coop_protocol::calibration::CalibrationStatus>,
}

/// What the coordinator core is woken for: the entries of its timer table
/// ([`CoordinatorCore::next_timer`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timer {
    /// Arms are pending (rule 0): answer them.
    Answer,
    /// Without every state, the step (or an arm's answer) is due (rule 0).
    Deadline,
    /// Leaving: the next orderly stop.
    Stop,
}

/// The orderly stop in progress: stops still to send, and when the next is due.
#[derive(Debug, Clone, Copy)]
struct Closing {
    left: u32,
    next_ns: u64,
}

/// The event queue's bound: a shell that never drains it loses the oldest.
const EVENT_QUEUE: usize = 256;

/// The coordinator core for K arms.
///
/// Inputs: one type, [`CoordinatorInput`], given with the time `now_ns` on the
/// coordinator's own monotonic clock to [`handle`](Self::handle) (a shell that
/// records holds the core in a [`recorded::Recorded`], which writes each input first):
/// - `State`: an arm's state message arrived;
/// - `Liveliness`: an agent's liveliness token appeared or vanished;
/// - `Timeout`: the instant [`poll_timeout`](Self::poll_timeout) gave has passed;
/// - `Close`: the coordinator is leaving;
/// - `TaskSubmitted`, `TaskRevalidated`, `TaskControl`: the task service's
///   submissions (as their validation ended), new checks of queued tasks, cancels,
///   pauses and resumes (`core/service.rs`);
/// - `Recovered`: the coordinator takes over from a predecessor that died (before
///   any other input).
///
/// Outputs:
/// - [`poll_timeout`](Self::poll_timeout): the next instant the core must be woken
///   if no input comes first (a pending arm's answer, a deadline, or the next
///   orderly stop);
/// - [`poll_command`](Self::poll_command): the commands of the last step or answer,
///   one per arm it answers, stamped;
/// - [`poll_event`](Self::poll_event): steps, mode changes, the trip, refusals;
/// - [`stats`](Self::stats): the counters the core keeps; getters for the status,
///   the control law and the arms.
///
/// A driver loops: wait for an input until `poll_timeout()` (any time if `None`) and
/// feed it to `handle`; when none is waiting any more and `poll_timeout()` has
/// come, hand it `Timeout`; then drain `poll_command()` (send each) and
/// `poll_event()`. Every step runs in `handle_timeout`: inputs that arrived together
/// are all taken in before it (a state overtaken by its successor in the same
/// instant does not trigger a step of its own).
/// To leave, hand it `Close` and keep looping until
/// [`is_closed`](Self::is_closed).
#[derive(Debug, Clone)]
pub struct CoordinatorCore {
    config: CoordinatorConfig,
    controller: Controller,
    supervisor: Supervisor,
    arms: Vec<Arm>,
    inputs: StateInputs,
    clock: StepClock,
    /// The last step's command for every arm (for records and observers).
    commands: Vec<ArmCommand>,
    /// Commands to send, drained by `poll_command` from `next_out`.
    outbox: Vec<ArmCommand>,
    next_out: usize,
    events: VecDeque<Event>,
    stats: CoordinatorStats,
    seq: u64,
    closing: Option<Closing>,
    last_failure: Option<StepError>,
    /// Since when the core is due (rule 0: an arm pending, or every live arm).
    pending_since: Option<u64>,
    /// Who has been answered in the cycle (`cycle.rs`).
    cycle: Cycle,
    /// The instant of the cycle's step: its reference is for then.
    cycle_ns: u64,
    /// Which arms the evaluation at hand answers (no allocation per cycle).
    recipients: Vec<bool>,
    /// The end-effector acceleration of the command last sent to each arm (what the
    /// prediction moves its state along; an answer to another arm changes nothing).
    commanded: Vec<Vector6<f64>>,
    /// The step's reference moved to an answer's instant.
    moved: Reference,
    /// The service's task runner (None: the scripted task).
    runner: Option<TaskRunner>,
    /// Per-arm commands of the per-arm law (no allocation per step).
    per_arm: Vec<nalgebra::Vector6<f64>>,
    /// When the integral action last advanced (its time step).
    integral_ns: Option<u64>,
    /// The gain schedule, and the smallest internal scale last reported.
    schedule: Option<GainSchedule>,
    reported_scale: f64,
    /// The first arm that does not let the cell run, and why, at the last
    /// evaluation (None: every arm does).
    unfit: Option<(u16, Unfit)>,
    /// Every arm's round trips.
    round_trips: RoundTrips,
    /// The tracking errors while carried, after the settle time.
    accuracy: Accuracy,
    /// The first step's instant (the settle time counts from it).
    first_step_ns: Option<u64>,
    /// The clearance monitor (None: no clearance checks).
    clearance: Option<clearance::ClearanceMonitor>,
    /// The obstacles declared at run time.
    obstacles: Vec<obstacles::DeclaredObstacle>,
    /// How many times they changed.
    world: u64,
    /// The payload's mass its last payload calibration measured, kg: what tasks
    /// are validated with from then on.
    measured_payload: Option<f64>,
}

/// Stamps `c` as command `seq`, sent at `now_ns`, answering state `s`: valid until
/// that state's sample time (agent clock) plus `validity_ns`.
fn answer(c: &mut ArmCommand, s: &ArmState, seq: u64, now_ns: u64, validity_ns: u64) {
    c.seq = seq;
    c.state_seq = s.seq;
    c.state_sample_time_ns = s.sample_time_ns;
    c.send_time_ns = now_ns;
    c.deadline_ns = s.sample_time_ns.saturating_add(validity_ns);
}

/// The service's task runner (None: the scripted task), moving the arms on their own
/// with the absolute loop's gains.
fn task_runner(config: &CoordinatorConfig, controller: &Controller) -> Option<TaskRunner> {
    let gains = config.controller.gains;
    config.service.clone().map(|t| {
        let gains = (
            nalgebra::Vector6::from(gains.kp),
            nalgebra::Vector6::from(gains.kv),
        );
        TaskRunner::new(t, config.grasp_offsets.clone(), gains, controller.state())
    })
}

impl CoordinatorCore {
    /// A coordinator running `trajectory` and `internal` (task time 0 = first step).
    pub fn new(
        config: CoordinatorConfig,
        trajectory: Trajectory,
        internal: InternalSchedule,
    ) -> Result<Self, ConfigError> {
        let k = config.grasp_offsets.len();
        if config.dofs.len() != k {
            return Err(ConfigError {
                field: "arms".into(),
                reason: format!("{} arm models for {k} grasps", config.dofs.len()),
            });
        }
        let mut controller =
            Controller::new(config.controller.clone(), config.grasp_offsets.clone())?;
        controller
            .state_mut()
            .set_grasp_stiffness(config.deflection_correction.as_deref());
        let commands: Vec<ArmCommand> = (0..k as u16).map(ArmCommand::zero).collect();
        let supervisor = Supervisor::new(
            k,
            SupervisorConfig {
                timing: config.timing,
                internal_blend_s: config.internal_blend_s,
                hold_internal_fraction: config.hold_internal_fraction,
                trip: config.trip,
            },
            trajectory,
            internal,
        );
        let runner = task_runner(&config, &controller);
        let mut supervisor = supervisor;
        let config_answer = config.timing.answer;
        if runner.is_some() {
            supervisor.set_watching(false);
        }
        Ok(Self {
            runner,
            per_arm: vec![nalgebra::Vector6::zeros(); k],
            integral_ns: None,
            schedule: config.schedule.map(|c| {
                let mut grasp = controller.state().grasp().clone();
                let k = internal_stiffness(&mut grasp, &config.grasp_offsets, &c.grasp_stiffness);
                GainSchedule::new(c, &config.controller.gains, &k)
            }),
            reported_scale: 1.0,
            unfit: None,
            round_trips: RoundTrips::new(k),
            accuracy: Accuracy::default(),
            first_step_ns: None,
            clearance: config
                .clearance
                .clone()
                .map(clearance::ClearanceMonitor::new),
            obstacles: Vec::new(),
            world: 0,
            measured_payload: None,
            config,
            controller,
            supervisor,
            arms: vec![Arm::new(); k],
            inputs: StateInputs::new(k),
            clock: StepClock::default(),
            outbox: Vec::with_capacity(k),
            next_out: 0,
            commands,
            events: VecDeque::with_capacity(EVENT_QUEUE),
            stats: CoordinatorStats::default(),
            seq: 0,
            closing: None,
            last_failure: None,
            pending_since: None,
            cycle: Cycle::new(k, config_answer),
            cycle_ns: 0,
            recipients: vec![false; k],
            commanded: vec![Vector6::zeros(); k],
            moved: Reference::hold(
                &Isometry3::identity(),
                vec![Vector6::zeros(); k.saturating_sub(1)],
            ),
        })
    }

    // ---- inputs ----

    /// An arm's state message arrived at `now_ns`. A refused one changes nothing (and
    /// is counted and reported as an event). An accepted one makes its arm pending:
    /// on arrival (rule 0) the core is due at once, `poll_timeout()` says now;
    /// gathered, once every live arm is pending.
    fn handle_state(
        &mut self,
        now_ns: u64,
        on: u16,
        state: &ArmState,
    ) -> Result<(), StateRejected> {
        self.clock.touch(now_ns);
        if let Err(error) = self.check_state(on, state) {
            self.stats.states_refused.add(error.kind());
            self.push_event(Event::StateRefused {
                at_ns: now_ns,
                error: error.clone(),
            });
            return Err(error);
        }
        let i = state.arm as usize;
        self.inputs.on_state(i, self.arms[i].latest.as_ref(), state);
        if let Some(rtt) = self.arms[i].accept(now_ns, state, self.seq) {
            let judged = (self.arms[i].validity_ns, self.config.validity);
            let period = self.config.timing.period_ns;
            if let Some(short) = self.round_trips.record(i, rtt, judged, period) {
                self.push_event(Event::ValidityShort {
                    at_ns: now_ns,
                    short,
                });
            }
        }
        self.stats.states_accepted += 1;
        self.note_ready(now_ns);
        Ok(())
    }

    /// Arm `arm`'s liveliness token appeared (`alive`) or vanished at `now_ns`. A token
    /// that reappears is a new agent process (a restart): its sequence numbers start
    /// over, so the arm's held state and link are forgotten and it rejoins on its
    /// first state. A vanished token may leave every remaining arm fresh: the step is
    /// then due. Unknown arms are ignored.
    fn handle_liveliness(&mut self, now_ns: u64, arm: u16, alive: bool) {
        self.clock.touch(now_ns);
        let i = arm as usize;
        let Some(a) = self.arms.get_mut(i) else {
            return;
        };
        if a.set_alive(alive) {
            self.inputs.forget(i);
            self.supervisor.forget(i);
            self.cycle.forget(i);
            self.stats.arm_restarts += 1;
            self.push_event(Event::ArmRestarted { at_ns: now_ns, arm });
        }
        self.note_ready(now_ns);
    }

    /// The instant of [`poll_timeout`](Self::poll_timeout) has come (`now_ns` at or
    /// after it; earlier calls do nothing): the timer that fired ([`Timer`]) — the
    /// pending arms answered, by a step that begins a cycle or by an answer within it
    /// (`cycle.rs`); the deadline step on the latest states; or the next orderly stop.
    fn handle_timeout(&mut self, now_ns: u64) {
        match self.next_timer() {
            Some((Timer::Stop, at)) if now_ns >= at => self.send_stops(now_ns),
            // Due the instant the arms became pending (never later than now).
            Some((Timer::Answer, _)) => {
                if self.cycle.wants_step(&self.arms) {
                    self.step(now_ns, false);
                } else {
                    self.answer_pending(now_ns, false);
                }
            }
            Some((Timer::Deadline, at)) if now_ns >= at => {
                let after = self.config.timing.step_after_ns;
                if self.cycle.deadline_wants_step(&self.arms, now_ns, after) {
                    self.step(now_ns, true);
                } else {
                    self.answer_pending(now_ns, true);
                }
            }
            _ => {}
        }
    }

    /// The coordinator is leaving (end of the task, SIGTERM, Ctrl-C): every arm that
    /// reported is told to go to its local safe mode now (`mode = stop`), and again
    /// one and two periods later (`timing.stop_repeats` in all) in case one is lost.
    /// States are still taken in meanwhile, so each stop answers the newest. No step
    /// runs any more.
    fn handle_close(&mut self, now_ns: u64) {
        if self.closing.is_some() {
            return;
        }
        self.closing = Some(Closing {
            left: self.config.timing.stop_repeats.max(1),
            next_ns: now_ns,
        });
        self.send_stops(now_ns);
    }

    /// Takes in `input` at `now_ns`: the core's one entry point (the shells, `sim
    /// run` and `sim replay` all come through here).
    pub fn handle(&mut self, now_ns: u64, input: &CoordinatorInput) -> Handled {
        match input {
            CoordinatorInput::State { on, state } => match self.handle_state(now_ns, *on, state) {
                Ok(()) => Handled::Taken,
                Err(e) => Handled::Refused(e),
            },
            CoordinatorInput::Liveliness { arm, alive } => {
                self.handle_liveliness(now_ns, *arm, *alive);
                Handled::Taken
            }
            CoordinatorInput::Timeout => {
                self.handle_timeout(now_ns);
                Handled::Taken
            }
            CoordinatorInput::Close => {
                self.handle_close(now_ns);
                Handled::Taken
            }
            CoordinatorInput::TaskSubmitted { task, refusal } => {
                let Some(result) = CoordinatorInput::validation(task, refusal) else {
                    return Handled::Taken;
                };
                Handled::Reply(self.submit_task(now_ns, result))
            }
            CoordinatorInput::TaskRevalidated { id, task, refusal } => {
                if let Some(result) = CoordinatorInput::validation(task, refusal) {
                    self.revalidated(now_ns, *id, result);
                }
                Handled::Taken
            }
            CoordinatorInput::Recovered { snapshot } => {
                self.recover(snapshot, now_ns);
                Handled::Taken
            }
            CoordinatorInput::TaskControl { action, id } => {
                Handled::Reply(self.control_task(now_ns, *action, *id))
            }
            CoordinatorInput::Obstacle { request } => {
                Handled::Obstacle(self.declare_obstacle(request))
            }
        }
    }

    // ---- outputs ----

    /// The next instant the core must be woken without an input: its timer table's
    /// armed entry ([`next_timer`](Self::next_timer)). None before any input, and once
    /// closed.
    pub fn poll_timeout(&self) -> Option<u64> {
        self.next_timer().map(|(_, at)| at)
    }

    /// The timer table's armed entry and its instant: leaving, the next orderly stop
    /// ([`Timer::Stop`]); else, with arms pending, the instant they became due
    /// ([`Timer::Answer`], rule 0); else the next deadline ([`Timer::Deadline`],
    /// `cycle.rs`: on arrival the earliest arm's, `timing.step_after` past its last
    /// command; gathered, past the last step).
    pub fn next_timer(&self) -> Option<(Timer, u64)> {
        match self.closing {
            Some(c) => (c.left > 0).then_some((Timer::Stop, c.next_ns)),
            None => self
                .pending_since
                .map(|t| (Timer::Answer, t))
                .or_else(|| self.deadline().map(|t| (Timer::Deadline, t))),
        }
    }

    /// The next command to send. Only arms that reported get one; each is stamped with
    /// its sequence number, the state it answers and its deadline on the agent's clock.
    pub fn poll_command(&mut self) -> Option<ArmCommand> {
        let c = self.outbox.get(self.next_out).copied();
        self.next_out += c.is_some() as usize;
        c
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// The counters the core keeps.
    pub fn stats(&self) -> &CoordinatorStats {
        &self.stats
    }

    /// Whether the coordinator is leaving (`handle_close` was called).
    pub fn is_closing(&self) -> bool {
        self.closing.is_some()
    }

    /// Whether the orderly stop has been sent its last time.
    pub fn is_closed(&self) -> bool {
        self.closing.is_some_and(|c| c.left == 0)
    }

    // ---- the rules ----

    fn check_state(&self, on: u16, state: &ArmState) -> Result<(), StateRejected> {
        let arm = state.arm;
        if on != arm {
            return Err(StateRejected::WrongKey { on, arm });
        }
        let Some(&dof) = self.config.dofs.get(arm as usize) else {
            return Err(StateRejected::UnknownArm(arm));
        };
        state
            .validate(dof)
            .map_err(|error| StateRejected::Malformed { arm, error })?;
        if let Some(held) = &self.arms[arm as usize].latest
            && state.seq <= held.seq
        {
            return Err(StateRejected::OutOfOrder {
                arm,
                last: held.seq,
                got: state.seq,
            });
        }
        Ok(())
    }

    /// The next deadline without a pending arm (rule 0, `cycle.rs`).
    fn deadline(&self) -> Option<u64> {
        let after = self.config.timing.step_after_ns;
        self.cycle
            .deadline(&self.arms, self.clock.deadline(after), after)
    }

    /// Who the evaluation at `now_ns` answers (`everyone`: a deadline step); each is
    /// noted as commanded now, so a deadline that fails is not retried at once.
    fn choose_recipients(&mut self, now_ns: u64, everyone: bool) {
        let after = self.config.timing.step_after_ns;
        for (i, (r, a)) in self.recipients.iter_mut().zip(&self.arms).enumerate() {
            *r = self.cycle.recipient(i, a, everyone, now_ns, after);
        }
        for (i, &r) in self.recipients.iter().enumerate() {
            if r {
                self.cycle.sent(i, now_ns);
            }
        }
    }

    /// After an input at `now_ns`: once rule 0 says so, the core is due now.
    fn note_ready(&mut self, now_ns: u64) {
        if self.closing.is_none() && self.pending_since.is_none() && self.cycle.due(&self.arms) {
            self.pending_since = Some(now_ns);
        }
    }

    fn push_event(&mut self, e: Event) {
        if self.events.len() >= EVENT_QUEUE {
            self.events.pop_front();
            self.stats.events_left_out += 1;
        }
        self.events.push_back(e);
    }

    /// One step at `now_ns` (`at_deadline`: woken by a deadline): a new cycle.
    fn step(&mut self, now_ns: u64, at_deadline: bool) {
        self.clock.stepped(now_ns);
        self.pending_since = None;
        self.choose_recipients(now_ns, at_deadline);
        let before = self.supervisor.mode();
        let result = self.run_control(now_ns);
        let after = self.supervisor.mode();
        if after != before {
            self.push_event(Event::ModeChanged {
                at_ns: now_ns,
                from: before,
                to: after,
            });
            if let (CellMode::Holding, Some((arm, cause))) = (after, self.unfit) {
                self.stats.holds_by_cause.add(cause.code());
                self.push_event(Event::Held {
                    at_ns: now_ns,
                    arm,
                    cause,
                });
            }
            if let (CellMode::Tripped, Some((_, reason))) = (after, self.supervisor.trip()) {
                self.push_event(Event::Tripped {
                    at_ns: now_ns,
                    reason,
                });
            }
        }
        self.stats.holds = self.supervisor.holds();
        match result {
            Ok(()) => {
                self.stats.steps += 1;
                self.stats.deadline_steps += (at_deadline && after != CellMode::Starting) as u64;
                self.last_failure = None;
                self.push_event(Event::Stepped {
                    at_ns: now_ns,
                    deadline: at_deadline,
                });
                self.cycle.begin(&self.arms);
                self.cycle_ns = now_ns;
                self.count_accuracy(now_ns);
            }
            Err(error) => {
                // The pending states stay pending: the next step answers them.
                self.cycle.fail();
                self.failed(now_ns, error);
                return;
            }
        }
        self.arms.iter_mut().for_each(|a| a.fresh = false);
    }

    /// After a step that produced commands: its errors count while the object is
    /// carried together, `settle_time` after the first step.
    fn count_accuracy(&mut self, now_ns: u64) {
        let first = *self.first_step_ns.get_or_insert(now_ns);
        let settled = (now_ns - first) as f64 * 1e-9 >= self.config.settle_time;
        if !settled || !matches!(self.phase(), Phase::Carry | Phase::Holding) {
            return;
        }
        let (reference, estimate) = (self.supervisor.reference(), self.controller.state());
        let absolute = estimate.absolute_pose();
        self.accuracy.observe(
            &(reference.position - absolute.translation.vector),
            (&absolute.rotation, &reference.orientation),
            internal_errors(estimate.h_r_object(), &reference.internal),
        );
    }

    /// An evaluation that produced nothing: counted, and an event when the reason is
    /// new.
    fn failed(&mut self, now_ns: u64, error: StepError) {
        self.stats.failed_steps += 1;
        if self.last_failure.as_ref() != Some(&error) {
            self.last_failure = Some(error.clone());
            self.push_event(Event::StepFailed {
                at_ns: now_ns,
                error,
            });
        }
    }

    /// The pending and overdue arms answered within the cycle (rule 0, on arrival;
    /// `at_deadline`: woken by an overdue arm's deadline): the law on every arm's
    /// latest state moved to `now_ns` and the step's reference moved there; the
    /// integral action, supervision and task clock as the step left them.
    fn answer_pending(&mut self, now_ns: u64, at_deadline: bool) {
        self.pending_since = None;
        self.choose_recipients(now_ns, false);
        match self.evaluate_answer(now_ns) {
            Ok(()) => {
                self.stats.answers += 1;
                self.stats.deadline_steps += at_deadline as u64;
                self.cycle.answered(&self.arms);
                self.arms.iter_mut().for_each(|a| a.fresh = false);
            }
            // The pending states stay pending: the next step answers them.
            Err(error) => self.failed(now_ns, error),
        }
    }

    /// Every arm's round trips (command sent → the state echoing it, less the
    /// agent's own time; coordinator clock).
    pub fn round_trips(&self) -> &RoundTrips {
        &self.round_trips
    }
    /// The tracking errors as the core estimates them: while carried, after the
    /// settle time.
    pub fn accuracy(&self) -> &Accuracy {
        &self.accuracy
    }

    /// The gain schedule (None: off).
    pub fn gain_schedule(&self) -> Option<&GainSchedule> {
        self.schedule.as_ref()
    }

    /// One round of the orderly stop: a stop for every arm that reported, answering
    /// its latest state, so an agent accepts it within the usual validity.
    fn send_stops(&mut self, now_ns: u64) {
        self.seq += 1;
        self.outbox.clear();
        self.next_out = 0;
        let period = self.config.timing.period_ns;
        for (c, a) in self.commands.iter().zip(&mut self.arms) {
            let Some(s) = &a.latest else { continue };
            let mut c = *c;
            a.validity_ns = self.config.validity.for_link(&a.link, period);
            answer(&mut c, s, self.seq, now_ns, a.validity_ns);
            c.d = [0.0; 6];
            c.mode = CommandMode::Stop;
            self.outbox.push(c);
        }
        self.count_out();
        if let Some(c) = self.closing.as_mut() {
            c.left -= 1;
            c.next_ns = now_ns.saturating_add(self.config.timing.period_ns);
            if c.left == 0 {
                self.push_event(Event::Closed { at_ns: now_ns });
            }
        }
    }

    fn count_out(&mut self) {
        self.stats.commands += self.outbox.len() as u64;
        self.stats.stops += self
            .outbox
            .iter()
            .filter(|c| c.mode == CommandMode::Stop)
            .count() as u64;
    }

    // ---- getters ----

    /// Number of arms.
    pub fn arm_count(&self) -> usize {
        self.arms.len()
    }
    /// What the core knows of each arm (latest state, link, liveliness).
    pub fn arms(&self) -> &[Arm] {
        &self.arms
    }
    /// Arm `i`'s latest accepted state.
    pub fn latest_state(&self, i: usize) -> Option<&ArmState> {
        self.arms.get(i).and_then(|a| a.latest.as_ref())
    }
    /// The cell's mode.
    pub fn mode(&self) -> CellMode {
        self.supervisor.mode()
    }
    /// Holds entered so far.
    pub fn holds(&self) -> u64 {
        self.supervisor.holds()
    }
    /// The last step's command for every arm (also for arms that got none: those keep
    /// their earlier one).
    pub fn commands(&self) -> &[ArmCommand] {
        &self.commands
    }
    /// Task time of the last step (it stops during holds), s.
    pub fn task_time(&self) -> f64 {
        self.supervisor.task_time()
    }
    /// The reference of the last step.
    pub fn reference(&self) -> &Reference {
        self.supervisor.reference()
    }
    /// The arms' inputs of the last step (as the control law used them).
    pub fn arm_inputs(&self) -> &[crate::law::arm_input::ArmInput] {
        self.inputs.inputs()
    }
    /// The control law (its cooperative state, α, e_a).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    /// Per pair, the last step's internal force error ‖ᵃf_r − ᵃf_rd‖, N.
    pub fn internal_force_errors(&self) -> &[f64] {
        self.supervisor.internal_force_errors()
    }
    /// Why the cell tripped and when (coordinator clock, ns), if it did.
    pub fn trip(&self) -> Option<(u64, TripReason)> {
        self.supervisor.trip()
    }
    /// The cell's status at `now_ns` (for publishing and recording; it allocates).
    pub fn status(&self, now_ns: u64) -> CoordinatorStatus {
        let mut s =
            crate::core::status::status(now_ns, &self.supervisor, &self.controller, &self.arms);
        s.phase = self.phase();
        s.task = self.task_progress();
        s.hold = self.hold_reason();
        s.clearance = self.clearance.as_ref().and_then(|c| c.status());
        s.calibration.clone_from(&self.config.calibration);
        if self.measured_payload.is_some() {
            // Measured in this run: believed from then on.
            s.calibration.get_or_insert_with(Default::default).payload = true;
        }
        for (i, a) in self.arms.iter().enumerate() {
            // A base its agent corrected in this run.
            if a.latest.as_ref().is_some_and(|l| l.base_revision > 0) {
                let c = s.calibration.get_or_insert_with(Default::default);
                if !c.bases.contains(&(i as u16)) {
                    c.bases.push(i as u16);
                    c.bases.sort_unstable();
                }
            }
        }
        s.gains = self.schedule.as_ref().map(|g| coop_protocol::GainScale {
            absolute: (*g.absolute()).into(),
            internal: (*g.internal()).into(),
            loop_delay_s: g.last_loop_delay(),
        });
        s
    }
    /// Why the cell holds, in words (`Unfit::describe`), while it holds; None
    /// otherwise (also in a hold whose arms are all fit again: it ends at the next
    /// step).
    pub fn hold_reason(&self) -> Option<String> {
        (self.supervisor.mode() == CellMode::Holding)
            .then_some(self.unfit)
            .flatten()
            .map(|(arm, why)| why.describe(arm))
    }

    /// The configuration.
    pub fn config(&self) -> &CoordinatorConfig {
        &self.config
    }
    /// What the cell is doing (a scripted coordinator: `carry`).
    pub fn phase(&self) -> Phase {
        self.runner.as_ref().map_or(Phase::Carry, TaskRunner::phase)
    }
    /// What a restarted coordinator must know of this one's tasks (None: scripted).
    pub fn task_snapshot(&self) -> Option<crate::task::TaskSnapshot> {
        self.runner.as_ref().map(TaskRunner::snapshot)
    }

    /// Takes over from a coordinator that died, as its last snapshot says (call
    /// before the first input): its running task is reported aborted, and the cell
    /// starts holding the object together if the grippers had it, else idle.
    fn recover(&mut self, saved: &crate::task::TaskSnapshot, now_ns: u64) {
        let Some(r) = self.runner.as_mut() else {
            return;
        };
        r.recover(saved, now_ns);
        // Through the queue's bound like every event.
        while let Some(news) = self.runner.as_mut().and_then(TaskRunner::poll_news) {
            if let TaskNews::Ended(record) = news {
                self.push_event(Event::TaskEnded { record });
            }
        }
    }

    /// The running task's progress.
    pub fn task_progress(&self) -> Option<TaskProgress> {
        self.runner
            .as_ref()
            .and_then(|r| r.progress(self.supervisor.task_time()))
    }
    /// The tasks that ended (done, refused, cancelled, aborted), oldest first: the
    /// last `task::runner::ENDED_KEPT` (events report every one as it ends).
    pub fn tasks_ended(&self) -> &VecDeque<TaskRecord> {
        static NONE: VecDeque<TaskRecord> = VecDeque::new();
        self.runner.as_ref().map_or(&NONE, |r| r.ended())
    }
    /// Where the service last knew the object to lie or be held.
    pub fn object_estimate(&self) -> Option<Isometry3<f64>> {
        self.runner.as_ref().and_then(TaskRunner::object)
    }
}
