//! The closed loop in simulated time: the world, one agent core per arm and the
//! coordinator core, joined by the simulated network (an ideal network is the case
//! with no delay and no loss). Time advances to the earliest of: a message's arrival,
//! a core's timeout, a physics step, a sample. Each core is driven exactly as its
//! Zenoh shell drives it — `handle` at the instant of each input, then its polls
//! drained — so the simulator runs the cores' own timing rules and nothing else.
//! Deterministic: one thread, seeded noise, integer nanosecond time.
//!
//! Within one instant the order is: samples (at a period's start), states arriving
//! at the coordinator, its timeout, commands arriving at the agents, their timeouts;
//! then the physics step that starts at that instant. A torque thus acts from the
//! first physics step after it arrives, as on hardware.

use arm_agent::{AgentCore, AgentHandled, AgentInput, DrivenAgent};

use crate::sim_arm::SimArm;
use coop_protocol::{ArmCommand, ArmState, GripperCommand};
use coordinator::{CoordinatorCore, Event, Handled, StepError};

use crate::calibration_truth::{CalibrationMetrics, CalibrationTruth};
use crate::metrics::{Ended, Metrics, Recorder, TaskLog};
use crate::network::Network;
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::world::World;
use coop_protocol::task::{PlaceError, Refusal, ReplyOutcome, TaskAction, TaskReply, TaskRequest};
use coop_scenario::ScheduledTask;
use coordinator::CoordinatorInput;
use coordinator::task::TaskRecord;
use coordinator::task::Validator;

/// Something in the loop failed; the run stops (a real cell would hold).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// Set-up failed.
    #[error("set-up: {0}")]
    Setup(String),
    /// An agent refused its sensor sample.
    #[error("t = {t:.3} s, arm {arm}: sample refused: {reason}")]
    Sample {
        /// Time, s.
        t: f64,
        /// Arm.
        arm: usize,
        /// Why.
        reason: String,
    },
    /// The coordinator could not step (a singular arm, refused inputs).
    #[error("t = {t:.3} s: coordinator: {reason}")]
    Coordinator {
        /// Time, s.
        t: f64,
        /// Why.
        reason: String,
    },
    /// The simulation diverged (non-finite state).
    #[error("t = {t:.3} s: the simulation diverged (unstable loop)")]
    Diverged {
        /// Time, s.
        t: f64,
    },
}

/// Something that watches the loop (the MCAP writer, progress display). Every
/// method has a default that does nothing.
pub trait Observer {
    /// The coordinator is about to be given `input` at `t_ns` (every input: states
    /// as they reach it, refused ones too, timeouts, tasks; what a record must hold).
    fn on_input(&mut self, _t_ns: u64, _input: &CoordinatorInput) {}
    /// The coordinator sent `command` at `t_ns`.
    fn on_command(&mut self, _t_ns: u64, _command: &ArmCommand) {}
    /// The coordinator stepped at `t_ns`; called once every event of that instant has
    /// been handled (the agents' torques set), before the physics step.
    fn on_step(&mut self, _t_ns: u64, _coordinator: &CoordinatorCore, _world: &World) {}
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// What the loop's cores counted, summed over the arms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoopCounts {
    /// States the coordinator refused (duplicates, out of order).
    pub states_refused: u64,
    /// Commands the agents refused (duplicates, out of order, expired).
    pub commands_refused: u64,
    /// Agent cycles whose command did not arrive within the command wait.
    pub late_cycles: u64,
    /// Coordinator steps taken at the deadline without every arm's fresh state.
    pub deadline_steps: u64,
    /// Agent torques with the agent's own wrench cancelled instead of a command's
    /// that was older than it allowed (`arm_agent::cancellation`).
    pub local_cancellations: u64,
}

/// The cores, the world and the network of one run.
pub struct ClosedLoop {
    /// The world.
    pub world: World,
    /// The sensors.
    pub sensors: Sensors,
    /// One agent core per arm, each driving its simulated robot.
    pub agents: Vec<DrivenAgent<SimArm>>,
    /// The coordinator core.
    pub coordinator: CoordinatorCore,
    /// Metrics and trace.
    pub recorder: Recorder,
    /// Links, clocks, outages (ideal: every message arrives when sent).
    pub network: Network<ArmState, ArmCommand>,
    period_ns: u64,
    step_ns: u64,
    substeps: u64,
    t_ns: u64,
    /// The coordinator stepped at this instant: observe once it is settled.
    stepped_at: Option<u64>,
    failure: Option<RunError>,
    inbox_states: Vec<ArmState>,
    spare_states: Vec<ArmState>,
    inbox_commands: Vec<ArmCommand>,
    /// Tasks still to submit (a service scenario's `[[tasks]]`), in time order.
    to_submit: std::collections::VecDeque<ScheduledTask>,
    /// How the tasks ended, against the truth.
    pub tasks: TaskLog,
    /// The ids of the tasks accepted so far.
    accepted: Vec<u64>,
    /// The checker of submitted tasks (a service).
    validator: Option<Validator>,
    /// What calibrations are judged against, and how they fared.
    calibration_truth: CalibrationTruth,
    calibration: CalibrationMetrics,
    /// What each calibration task reported, in the order they ended.
    pub reports: Vec<coop_protocol::calibration::CalibrationReport>,
}

impl ClosedLoop {
    /// Builds the world, the cores and the network of `scenario`.
    pub fn new(scenario: &Scenario) -> Result<Self, RunError> {
        Self::calibrated(scenario, scenario)
    }

    /// The world of `scenario` as written, driven by agents and a coordinator that
    /// believe `controller` (the same cell with a calibration applied:
    /// `Scenario::apply_calibration`).
    pub fn calibrated(scenario: &Scenario, controller: &Scenario) -> Result<Self, RunError> {
        let world = World::new(scenario);
        let calibration_truth = CalibrationTruth::of(scenario, &world);
        let sensors = Sensors::new(
            scenario.sensors.clone(),
            &world,
            scenario.physics_step_ns as f64 * 1e-9,
            scenario.seed,
        );
        let rate_hz = 1e9 / scenario.control_period_ns as f64;
        let plant = &scenario.plant;
        let agents = (0..scenario.arms.len())
            .map(|i| {
                let model = controller.arms[i].model.clone();
                let robot = SimArm::new(
                    i as u16,
                    model.dof(),
                    rate_hz,
                    plant.gravity_by_robot,
                    &plant.robot_faults,
                );
                AgentCore::new(model, controller.agent_config(i))
                    .map(|core| DrivenAgent::new(core, robot))
                    .map_err(|e| RunError::Setup(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let coordinator = CoordinatorCore::new(
            controller.coordinator_config(),
            controller.trajectory.clone(),
            controller.internal.clone(),
        )
        .map_err(|e| RunError::Setup(e.to_string()))?;
        let k = agents.len();
        Ok(Self {
            network: Network::new(
                &scenario.network,
                k,
                scenario.control_period_ns,
                scenario.seed,
            ),
            world,
            sensors,
            agents,
            coordinator,
            recorder: Recorder::new(scenario.settle_time)
                .with_clearance(crate::truth_clearance::TruthClearance::of(scenario)),
            period_ns: scenario.control_period_ns,
            step_ns: scenario.physics_step_ns,
            substeps: scenario.control_period_ns / scenario.physics_step_ns,
            t_ns: 0,
            stepped_at: None,
            failure: None,
            inbox_states: Vec::new(),
            spare_states: Vec::new(),
            inbox_commands: Vec::new(),
            to_submit: scenario.tasks.iter().cloned().collect(),
            validator: controller.task_validator(),
            tasks: TaskLog::default(),
            accepted: Vec::new(),
            calibration_truth,
            calibration: CalibrationMetrics::default(),
            reports: Vec::new(),
        })
    }

    /// Simulated time, ns.
    pub fn time_ns(&self) -> u64 {
        self.t_ns
    }

    /// The run's metrics so far, with `wall_time_s` as its wall-clock time.
    pub fn metrics(&self, wall_time_s: f64) -> Metrics {
        let mut m = self.recorder.metrics(self.t_ns as f64 * 1e-9, wall_time_s);
        m.trip = self
            .coordinator
            .trip()
            .map(|(t, r)| format!("{r} at {:.3} s", t as f64 * 1e-9));
        m.tasks = self.tasks.ended.clone();
        self.recorder.task_accuracy(&mut m.tasks);
        m.interrupted_tasks = self.tasks.unfinished(&self.accepted);
        m.calibration =
            (self.calibration != CalibrationMetrics::default()).then(|| self.calibration.clone());
        m
    }

    /// What the cores counted so far.
    pub fn counts(&self) -> LoopCounts {
        let c = self.coordinator.stats();
        LoopCounts {
            states_refused: c.states_refused.total(),
            commands_refused: self
                .agents
                .iter()
                .map(|a| a.stats().commands_refused.total())
                .sum(),
            late_cycles: self.agents.iter().map(|a| a.stats().late_cycles).sum(),
            deadline_steps: c.deadline_steps,
            local_cancellations: self
                .agents
                .iter()
                .map(|a| a.stats().local_cancellations)
                .sum(),
        }
    }

    /// One control period: every agent samples its arm at the period's start, then
    /// the events of the period run at their instants between the physics steps.
    pub fn cycle(&mut self, observer: &mut dyn Observer) -> Result<(), RunError> {
        let t0 = self.t_ns;
        self.submit_due(t0, observer);
        self.revalidate_due(observer);
        self.world.refresh();
        for i in 0..self.agents.len() {
            self.sample(i, t0)?;
        }
        for n in 0..self.substeps {
            let tk = t0 + n * self.step_ns;
            self.run_events(tk, observer)?;
            self.world.step();
            self.sensors.track(&self.world);
        }
        // What arrives after the last physics step and before the next sample.
        self.run_events(t0 + self.period_ns - 1, observer)?;
        self.check_finite(t0)?;
        let busy = self.coordinator.task_progress().is_some();
        self.tasks.observe(&self.world.object.pose, busy);
        self.t_ns += self.period_ns;
        Ok(())
    }

    /// Submits the scheduled tasks due by `t` (on the coordinator's clock: true time).
    fn submit_due(&mut self, t: u64, observer: &mut dyn Observer) {
        while let Some(task) = self.to_submit.front() {
            if task.at * 1e9 > t as f64 {
                break;
            }
            let task = self.to_submit.pop_front().expect("just seen");
            self.submit_observed(task.request, observer);
        }
    }

    /// Checks again, now, a queued task whose start the tasks ahead moved (the core
    /// asks; in simulated time the check takes no time).
    fn revalidate_due(&mut self, observer: &mut dyn Observer) {
        while let Some((id, request, input)) = self.coordinator.poll_revalidation() {
            let checked = match self.validator.as_mut() {
                Some(v) => v.check(request, input),
                None => Err(Refusal::new(
                    "not_a_service",
                    "this scenario has no [service]",
                )),
            };
            let input = CoordinatorInput::revalidated(id, &checked);
            self.feed(self.t_ns, &input, observer);
        }
    }

    /// Validates `request` and submits it now (in simulated time validation takes
    /// no time; a real shell runs it off the loop's thread).
    pub fn submit(&mut self, request: TaskRequest) -> TaskReply {
        self.submit_observed(request, &mut crate::closed_loop::NoObserver)
    }

    /// A cancel, pause or resume of task `id` (None: the running one), now.
    pub fn control(&mut self, action: TaskAction, id: Option<u64>) -> TaskReply {
        let input = CoordinatorInput::TaskControl { action, id };
        self.reply_of(&input, &mut NoObserver)
    }

    /// An obstacle declared or removed now, and the coordinator's answer.
    pub fn obstacle(
        &mut self,
        request: coop_protocol::obstacle::ObstacleRequest,
    ) -> coop_protocol::obstacle::ObstacleReply {
        let input = CoordinatorInput::Obstacle { request };
        self.feed(self.t_ns, &input, &mut NoObserver)
            .obstacle_reply()
    }

    /// The coordinator's answer to a submission or a control, now.
    fn reply_of(&mut self, input: &CoordinatorInput, observer: &mut dyn Observer) -> TaskReply {
        self.feed(self.t_ns, input, observer).task_reply()
    }

    /// Every input of the coordinator comes through here: told to `observer` (a
    /// record keeps it), then handled.
    fn feed(&mut self, t: u64, input: &CoordinatorInput, observer: &mut dyn Observer) -> Handled {
        observer.on_input(t, input);
        self.coordinator.handle(t, input)
    }

    /// [`Self::submit`], telling `observer` (a record keeps the input).
    pub fn submit_observed(
        &mut self,
        request: TaskRequest,
        observer: &mut dyn Observer,
    ) -> TaskReply {
        let checked = self
            .coordinator
            .validation_input(&request)
            .and_then(|input| match self.validator.as_mut() {
                Some(v) => v.check(request, input),
                None => Err(Refusal {
                    check: "not_a_service".into(),
                    phase: None,
                    waypoint: None,
                    arm: None,
                    detail: "this scenario has no [service]".into(),
                }),
            });
        let reply = self.reply_of(&CoordinatorInput::submitted(&checked), observer);
        if reply.outcome == ReplyOutcome::Accepted {
            self.accepted.extend(reply.id);
        }
        reply
    }

    /// A task ended: its record, with the placement error from the world's truth.
    fn task_ended(&mut self, r: &TaskRecord) {
        let estimate = r.place.zip(r.rest).map(|(p, e)| PlaceError::of(&p, &e));
        let ended = Ended {
            id: r.id,
            outcome: r.outcome,
            reason: r.reason.as_ref(),
            at_s: r.at_ns as f64 * 1e-9,
            place: r.place,
            estimate,
        };
        self.tasks.ended(ended, Some(&self.world.object.pose));
        if let Some(report) = &r.calibration {
            self.reports.push(report.clone());
            // The coordinator hands each arm its calibration (as over
            // `arm/<i>/calibration`; here at once).
            for c in report.per_arm() {
                let i = usize::from(c.arm());
                if let Some(agent) = self.agents.get_mut(i) {
                    let now = self.network.clocks[i].at(self.t_ns);
                    agent.handle(now, AgentInput::Calibration(&c));
                }
            }
            let zeros: Vec<_> = (0..self.world.arms.len())
                .map(|i| self.sensors.zero(i))
                .collect();
            let now = crate::calibration_truth::Now {
                zeros: &zeros,
                object: &self.world.object.pose,
            };
            self.calibration_truth
                .judge(report, r.rest.as_ref(), &now, &mut self.calibration);
        }
    }

    /// Agent `i` samples its arm at true time `t` and sends its state: the robot
    /// delivers the sensors' reading (and its own g(q)), the agent takes the fault
    /// report and the sample from its driver.
    fn sample(&mut self, i: usize, t: u64) -> Result<(), RunError> {
        let r = self.sensors.read(i, &self.world);
        let g = self.world.arm_dynamics(i).gravity_torques().as_slice();
        let now = self.network.clocks[i].at(t);
        let agent = &mut self.agents[i];
        agent.driver_mut().deliver(t, r, g);
        if let Some(AgentHandled::SampleRefused(e)) = agent.on_sample(now) {
            return Err(RunError::Sample {
                t: t as f64 * 1e-9,
                arm: i,
                reason: e.to_string(),
            });
        }
        if let Some(state) = agent.poll_state(now) {
            let cut = self.network.out(i, t);
            self.network.up[i].send(t, state, cut);
        }
        self.drive(i, t)
    }

    /// Agent `i`'s outputs to its robot, and the robot's to the world: the torques it
    /// was sent, its gripper, its brakes while a fault stops it.
    fn drive(&mut self, i: usize, t: u64) -> Result<(), RunError> {
        let agent = &mut self.agents[i];
        agent.drive().map_err(|e| RunError::Sample {
            t: t as f64 * 1e-9,
            arm: i,
            reason: format!("{e:#}"),
        })?;
        while agent.poll_event().is_some() {}
        let robot = agent.driver_mut();
        if let Some(tau) = robot.take_torque() {
            self.world.set_torque(i, tau);
        }
        apply_gripper(&mut self.world, i, robot.take_gripper());
        self.world.arms[i].braked = robot.faulted();
        Ok(())
    }

    /// The operator engages (`true`) or releases the emergency stop of every arm now;
    /// a release asks a faulted robot to recover (`DrivenAgent::handle`).
    pub fn estop(&mut self, engaged: bool) -> Result<(), RunError> {
        for i in 0..self.agents.len() {
            let now = self.network.clocks[i].at(self.t_ns);
            self.agents[i].handle(now, AgentInput::EmergencyStop(engaged));
            self.drive(i, self.t_ns)?;
        }
        Ok(())
    }

    /// Runs every event due at or before `until`, each at its own instant, in time
    /// order; then tells the observer about a step at the last instant.
    fn run_events(&mut self, until: u64, observer: &mut dyn Observer) -> Result<(), RunError> {
        while let Some(t) = self.next_event().filter(|&t| t <= until) {
            if self.stepped_at.is_some_and(|s| s < t) {
                self.observe_step(observer);
            }
            self.run_instant(t, observer);
            if let Some(e) = self.failure.take() {
                return Err(e);
            }
        }
        if self.stepped_at.is_some() {
            self.observe_step(observer);
        }
        Ok(())
    }

    fn observe_step(&mut self, observer: &mut dyn Observer) {
        if let Some(t) = self.stepped_at.take() {
            self.recorder
                .observe(t as f64 * 1e-9, &self.coordinator, &self.world);
            observer.on_step(t, &self.coordinator, &self.world);
        }
    }

    /// The earliest pending event: an arrival, or a core's timeout (true time).
    fn next_event(&self) -> Option<u64> {
        let net = &self.network;
        let arrivals = net.up.iter().filter_map(|l| l.next_due());
        let arrivals = arrivals.chain(net.down.iter().filter_map(|l| l.next_due()));
        let agents = self
            .agents
            .iter()
            .zip(&net.clocks)
            .filter_map(|(a, c)| a.poll_timeout().map(|t| c.first_at_or_after(t)));
        arrivals
            .chain(agents)
            .chain(self.coordinator.poll_timeout())
            .min()
    }

    /// Everything that happens at instant `t`.
    fn run_instant(&mut self, t: u64, observer: &mut dyn Observer) {
        for i in 0..self.agents.len() {
            self.inbox_states.clear();
            self.network.up[i].deliver(t, &mut self.inbox_states);
            // Each state moved into its input and out again, into the spare buffer
            // (the two swap: no allocation per state once both have grown).
            let mut states = std::mem::take(&mut self.inbox_states);
            let mut handled = std::mem::take(&mut self.spare_states);
            for s in states.drain(..) {
                let input = CoordinatorInput::State {
                    on: i as u16,
                    state: s,
                };
                self.feed(t, &input, observer);
                if let CoordinatorInput::State { state: s, .. } = input {
                    handled.push(s);
                }
            }
            (self.inbox_states, self.spare_states) = (handled, states);
            self.network.up[i].recycle(&mut self.inbox_states);
            self.drain_coordinator(t, observer);
        }
        if self.coordinator.poll_timeout().is_some_and(|d| d <= t) {
            self.feed(t, &CoordinatorInput::Timeout, observer);
            self.drain_coordinator(t, observer);
        }
        for i in 0..self.agents.len() {
            let now = self.network.clocks[i].at(t);
            let agent = &mut self.agents[i];
            self.inbox_commands.clear();
            self.network.down[i].deliver(t, &mut self.inbox_commands);
            for c in &self.inbox_commands {
                agent.handle(now, AgentInput::Command(c));
            }
            if agent.poll_timeout().is_some_and(|d| d <= now) {
                agent.handle(now, AgentInput::Timeout);
            }
            if let Err(e) = self.drive(i, t) {
                self.failure = Some(e);
            }
        }
    }

    /// Sends the coordinator's commands and takes in its events.
    fn drain_coordinator(&mut self, t: u64, observer: &mut dyn Observer) {
        while let Some(c) = self.coordinator.poll_command() {
            observer.on_command(t, &c);
            let i = c.arm as usize;
            let cut = self.network.out(i, t);
            self.network.down[i].send(t, &c, cut);
        }
        while let Some(e) = self.coordinator.poll_event() {
            match e {
                Event::Stepped { at_ns, .. } => self.stepped_at = Some(at_ns),
                Event::TaskEnded { record } => self.task_ended(&record),
                Event::StepFailed { error, .. } if !matches!(error, StepError::Waiting(_)) => {
                    self.failure = Some(RunError::Coordinator {
                        t: t as f64 * 1e-9,
                        reason: error.to_string(),
                    });
                }
                _ => {}
            }
        }
    }

    fn check_finite(&self, t_ns: u64) -> Result<(), RunError> {
        let finite = self
            .world
            .object
            .pose
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && self
                .world
                .arms
                .iter()
                .all(|a| a.q.iter().all(|v| v.is_finite()));
        if finite {
            Ok(())
        } else {
            Err(RunError::Diverged {
                t: t_ns as f64 * 1e-9,
            })
        }
    }
}

/// Runs `scenario` to its end; returns the metrics (wall time measured here).
pub fn run(
    scenario: &Scenario,
    observer: &mut dyn Observer,
) -> Result<(ClosedLoop, Metrics), RunError> {
    let started = std::time::Instant::now();
    let mut cl = ClosedLoop::new(scenario)?;
    for _ in 0..scenario.cycles() {
        cl.cycle(observer)?;
    }
    let metrics = cl.metrics(started.elapsed().as_secs_f64());
    Ok((cl, metrics))
}

/// Hands an agent's gripper change to the world.
fn apply_gripper(world: &mut World, arm: usize, g: Option<GripperCommand>) {
    match g {
        Some(GripperCommand::Open) => {
            world.set_gripper(arm, false);
        }
        Some(GripperCommand::Close) => {
            world.set_gripper(arm, true);
        }
        Some(GripperCommand::Keep) | None => {}
    }
}
