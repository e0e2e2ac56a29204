//! The agent core: one arm's I/O-free state machine, in the shape of a sans-IO
//! protocol implementation. It is fed sensor samples, commands, emergency stops,
//! robot faults, the coordinator's liveliness and its timeouts with the time, as one
//! input type ([`AgentInput`] to [`AgentCore::handle`]), and polled for the state
//! message to send, the torques to apply, the gripper, its next wake-up and its
//! events (`poll_*`). It never reads a clock or a socket: the Zenoh process, the simulator
//! and the tests drive this same struct.
//!
//! Modes (`AgentMode`): `Idle` until the first command, `Following` while the last
//! command is valid (its deadline, on this agent's clock, is not past), `HoldingLast`
//! for `hold_time` after the deadline (or half the command's validity, when that is
//! longer: `ArmCommand::hold_after_deadline_ns`), then `Safe`: gravity compensation plus a
//! Cartesian impedance hold at the pose where safe mode began, with the wrench
//! carried then fed forward so a shared object is neither dropped nor squeezed.
//! `Safe` is left only for a command computed from a state that already reported
//! `Safe` (the coordinator's word).

use std::collections::VecDeque;

use arm_dynamics::{ArmDynamics, ArmModel, StateError, min_jerk};
use coop_protocol::calibration::ArmCalibration;
use coop_protocol::convert::{vector6, write_row_major};
use coop_protocol::latency::Histogram;
use coop_protocol::{
    AgentMode, ArmCommand, ArmState, CommandEcho, CommandMode, GripperCommand, Health,
    PROTOCOL_VERSION, Pose, RefusalEcho,
};
use nalgebra::{Isometry3, Vector3, Vector6};

use crate::calibration_check::{self, CalibrationRefused};
use crate::cancellation::{WrenchHistory, bounded_cancellation};
use crate::command_check::{CommandRejected, Receiver, check};
use crate::estimation::EstimationConfig;
use crate::estimator::{Estimator, world_wrench};
use crate::events::{AgentEvent, AgentStats, SafeCause};
use crate::input::{AgentHandled, AgentInput};
use crate::torque::{Saturation, TorqueConfig, TorqueError, TorqueOutput};

/// What the agent core is woken for: the entries of its timer table
/// ([`AgentCore::next_timer`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timer {
    /// The cycle's wait for the command answering its sample is over: τ from the
    /// last valid command.
    CommandWait,
    /// The last command's deadline has passed: hold it (`holding_last`).
    Deadline,
    /// Its hold is over: safe mode.
    Hold,
}

/// Gains of the local Cartesian impedance hold (safe and idle modes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldGains {
    /// Stiffness [N/m ×3, N·m/rad ×3].
    pub stiffness: [f64; 6],
    /// Damping [N·s/m ×3, N·m·s/rad ×3].
    pub damping: [f64; 6],
}

/// Everything an agent needs besides its arm model.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    /// This arm's index in the cell.
    pub arm: u16,
    /// Torque bounds and null-space damping.
    pub torque: TorqueConfig,
    /// After a sample, the agent waits this long for the command computed from it
    /// before applying the last valid one, ns (counted from the sample).
    pub command_wait_ns: u64,
    /// How long the last command is still applied after its deadline, ns.
    pub hold_time_ns: u64,
    /// A command whose deadline lies further ahead than this is refused, ns.
    pub max_validity_ns: u64,
    /// Local hold gains.
    pub hold: HoldGains,
    /// Gravity in the world frame, m/s².
    pub gravity: [f64; 3],
    /// Leaving safe mode, the torque blends from the safe-mode torque to the
    /// commanded one over this time (minimum-jerk), ns: a bumpless return.
    pub resume_blend_ns: u64,
    /// Time constant of the low-pass on the wrist wrench whose value safe mode feeds
    /// forward, ns (0: the last sample). The carried load, not the last vibration:
    /// entering safe mode from an oscillating loop with the instantaneous wrench fed
    /// forward kept squeezing the box with the oscillation's peak (600 N).
    pub carried_wrench_filter_ns: u64,
    /// Velocity estimation, momentum observer, wrist zero, friction feed-forward
    /// (all off by default).
    pub estimation: EstimationConfig,
}

/// One sample's cycle: sample, state sent, command awaited, τ applied.
#[derive(Debug, Clone, Copy)]
struct Cycle {
    sample_ns: u64,
    /// The state of this sample (None: the sample was refused, nothing was sent).
    seq: Option<u64>,
    sent_ns: Option<u64>,
    answered: bool,
    applied: bool,
}

/// The event queue's bound: a shell that never drains it loses the oldest.
const EVENT_QUEUE: usize = 64;

/// One arm's agent core.
///
/// Inputs, each with the time `now_ns` on the agent's own monotonic clock:
/// - [`handle_sample`](Self::handle_sample): the arm's sensors (it starts a cycle);
/// - [`handle_command`](Self::handle_command): a command arrived;
/// - [`handle_estop`](Self::handle_estop): the emergency stop was engaged or released;
/// - [`handle_coordinator_liveliness`](Self::handle_coordinator_liveliness): the
///   coordinator's token appeared or vanished;
/// - [`handle_timeout`](Self::handle_timeout): the instant of `poll_timeout` passed;
/// - a calibration from the coordinator (its wrist or its base), believed or refused
///   (`calibration_check.rs`).
///
/// Outputs:
/// - [`poll_state`](Self::poll_state): the state message of this cycle's sample,
///   stamped with its send time (once per sample);
/// - [`poll_torques`](Self::poll_torques): the joint torques, once per cycle, as soon
///   as the command answering this cycle's state arrived or the command wait ended;
/// - [`poll_timeout`](Self::poll_timeout): the next instant the core must be woken
///   without an input (the end of the command wait; with τ applied, the instant the
///   mode changes: deadline, end of the hold time);
/// - [`poll_event`](Self::poll_event), [`stats`](Self::stats).
///
/// A driver loops: wait for the arm's sample or a message until `poll_timeout()`;
/// feed it (`handle_timeout` when the wait ran out); send `poll_state`, apply
/// `poll_torques`, drain `poll_event`.
#[derive(Debug, Clone)]
pub struct AgentCore {
    config: AgentConfig,
    dynamics: ArmDynamics,
    torque: TorqueOutput,
    state: ArmState,
    /// Base corrections believed; a state carries it from its sample on.
    base_revision: u32,
    command: Option<ArmCommand>,
    last_command_seq: Option<u64>,
    mode: AgentMode,
    safe_since_seq: Option<u64>,
    hold_anchor: Option<(Isometry3<f64>, Vector6<f64>)>,
    wrench: Vector6<f64>,
    /// Recent wrenches, for a cancellation of bounded age (`cancellation.rs`).
    wrench_history: WrenchHistory,
    /// The wrench, low-passed (`carried_wrench_filter_ns`): what safe mode carries.
    carried: Vector6<f64>,
    last_sample_ns: Option<u64>,
    tau: Vec<f64>,
    last_torque_time_ns: Option<u64>,
    saturation: Saturation,
    resume_from: Vec<f64>,
    resume_since: Option<u64>,
    estopped: bool,
    cycle: Option<Cycle>,
    state_ready: bool,
    tau_ready: bool,
    coordinator_seen: bool,
    /// The gripper as last asked of the hardware (`Keep`: never asked).
    gripper: GripperCommand,
    /// A change of the gripper not yet handed to the driver.
    gripper_due: Option<GripperCommand>,
    events: VecDeque<AgentEvent>,
    /// State sent → the command computed from it received, agent clock.
    loop_latency: Histogram,
    stats: AgentStats,
    /// What the agent estimates each cycle (`estimator.rs`).
    estimator: Estimator,
    /// g(q) + the joint bias: what the local holds add.
    hold_bias: Vec<f64>,
}

impl AgentCore {
    /// An agent for `model` (mounted at its base in the cell).
    pub fn new(model: ArmModel, config: AgentConfig) -> Result<Self, TorqueError> {
        let n = model.dof();
        let torque = TorqueOutput::new(n, config.torque.clone())?;
        let e = &config.estimation;
        if let Some(f) = &e.friction {
            f.check(n).map_err(|e| TorqueError::Config(e.to_string()))?;
        }
        if let Some(k) = e.observer_gain.filter(|k| !(k.is_finite() && *k > 0.0)) {
            return Err(TorqueError::Config(format!(
                "observer gain {k} must be a positive number"
            )));
        }
        if !(e.velocity_filter_hz.is_finite() && e.velocity_filter_hz >= 0.0) {
            return Err(TorqueError::Config(format!(
                "velocity filter {} Hz must be ≥ 0",
                e.velocity_filter_hz
            )));
        }
        let estimator = Estimator::new(n, e.clone());
        let mut dynamics = ArmDynamics::new(model);
        dynamics.set_gravity(Vector3::from(config.gravity));
        let state = ArmState {
            version: PROTOCOL_VERSION,
            arm: config.arm,
            seq: 0,
            sample_time_ns: 0,
            send_time_ns: 0,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            pose: Pose {
                position: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            twist: [0.0; 6],
            jacobian: vec![0.0; 6 * n],
            lambda: vec![0.0; 36],
            mu: [0.0; 6],
            wrench: [0.0; 6],
            mode: AgentMode::Idle,
            health: Health::default(),
            echo: CommandEcho::default(),
            refused: None,
            wrist: None,
            base_revision: 0,
        };
        Ok(Self {
            config,
            dynamics,
            torque,
            state,
            base_revision: 0,
            command: None,
            last_command_seq: None,
            mode: AgentMode::Idle,
            safe_since_seq: None,
            hold_anchor: None,
            wrench: Vector6::zeros(),
            wrench_history: Default::default(),
            carried: Vector6::zeros(),
            last_sample_ns: None,
            tau: vec![0.0; n],
            last_torque_time_ns: None,
            saturation: Saturation::default(),
            resume_from: vec![0.0; n],
            resume_since: None,
            estopped: false,
            cycle: None,
            state_ready: false,
            tau_ready: false,
            coordinator_seen: false,
            gripper: GripperCommand::Keep,
            gripper_due: None,
            events: VecDeque::with_capacity(EVENT_QUEUE),
            stats: AgentStats::default(),
            loop_latency: Histogram::default(),
            estimator,
            hold_bias: vec![0.0; n],
        })
    }

    // ---- inputs ----

    /// Takes in `input` at `now_ns`: the core's one entry point (the Zenoh shell, the
    /// simulated cell and the tests all come through here).
    pub fn handle(&mut self, now_ns: u64, input: AgentInput<'_>) -> AgentHandled {
        match input {
            AgentInput::Sample { q, qd, wrench } => {
                match self.handle_sample(now_ns, q, qd, wrench) {
                    Ok(()) => AgentHandled::Taken,
                    Err(e) => AgentHandled::SampleRefused(e),
                }
            }
            AgentInput::Command(c) => match self.handle_command(now_ns, c) {
                Ok(()) => AgentHandled::Taken,
                Err(e) => AgentHandled::CommandRefused(e),
            },
            AgentInput::EmergencyStop(engaged) => {
                self.handle_estop(now_ns, engaged);
                AgentHandled::Taken
            }
            AgentInput::RobotFault(fault) => {
                self.handle_robot_fault(now_ns, fault);
                AgentHandled::Taken
            }
            AgentInput::CoordinatorLiveliness(alive) => {
                self.handle_coordinator_liveliness(now_ns, alive);
                AgentHandled::Taken
            }
            AgentInput::Timeout => {
                self.handle_timeout(now_ns);
                AgentHandled::Taken
            }
            AgentInput::Calibration(c) => {
                let believed =
                    calibration_check::for_arm(c, self.config.arm).and_then(|()| match c {
                        ArmCalibration::Wrist(r) => self.handle_wrist_calibration(now_ns, r),
                        ArmCalibration::Base(r) => self.handle_base_calibration(now_ns, r),
                    });
                match believed {
                    Ok(()) => {
                        self.stats.calibrations_applied += 1;
                        AgentHandled::Taken
                    }
                    Err(error) => {
                        self.stats.calibrations_refused += 1;
                        self.push_event(AgentEvent::CalibrationRefused {
                            at_ns: now_ns,
                            error: error.clone(),
                        });
                        AgentHandled::CalibrationRefused(error)
                    }
                }
            }
        }
    }

    /// A wrist calibration of this arm: believed from now on (the zero, the weight
    /// taken off, the model's last body, the model brought to the arm's current
    /// state at once: τ may be due before the next sample), or refused saying why.
    fn handle_wrist_calibration(
        &mut self,
        now_ns: u64,
        report: &coop_protocol::calibration::WristReport,
    ) -> Result<(), CalibrationRefused> {
        let e = &self.config.estimation;
        let open = self.estimator.gripper_open();
        let tool = calibration_check::wrist(report, e.tool, open)?;
        let model = self
            .dynamics
            .model()
            .clone()
            .with_tool(e.tool.as_ref(), &tool);
        self.dynamics = self.rebuilt(model, "the model with that tool")?;
        let bias = Vector6::from(report.bias);
        self.config.estimation.tool = Some(tool);
        self.config.estimation.wrist_bias = Some(bias);
        self.estimator.believe_wrist(tool, bias);
        self.push_event(AgentEvent::WristCalibrated {
            at_ns: now_ns,
            mass: tool.mass,
        });
        Ok(())
    }

    /// A base correction of this arm: its model's base is X · the one it had from now
    /// on (the model brought to the arm's current state at once), and the states say
    /// so by their `base_revision`; or refused saying why.
    fn handle_base_calibration(
        &mut self,
        now_ns: u64,
        report: &coop_protocol::calibration::BaseReport,
    ) -> Result<(), CalibrationRefused> {
        let x = calibration_check::base(report)?;
        let mut model = self.dynamics.model().clone();
        model.base = x * model.base;
        self.dynamics = self.rebuilt(model, "the model on that base")?;
        self.base_revision += 1;
        self.push_event(AgentEvent::BaseCorrected {
            at_ns: now_ns,
            position: x.translation.vector.norm(),
            angle: x.rotation.angle(),
            revision: self.base_revision,
        });
        Ok(())
    }

    /// `model`'s dynamics under this agent's gravity at the arm's current state
    /// (`what` names it if that state is not finite in it).
    fn rebuilt(
        &self,
        model: ArmModel,
        what: &'static str,
    ) -> Result<ArmDynamics, CalibrationRefused> {
        let mut dynamics = ArmDynamics::new(model);
        dynamics.set_gravity(Vector3::from(self.config.gravity));
        let (q, qd) = (self.dynamics.q(), self.dynamics.qd());
        dynamics
            .update(q.as_slice(), qd.as_slice())
            .map_err(|_| CalibrationRefused::NotFinite(what))?;
        Ok(dynamics)
    }

    /// A sensor sample at `now_ns`: joint positions and velocities and the wrist
    /// wrench `[f; m]` exerted by the object on the end-effector, in the
    /// *end-effector* frame (as a wrist sensor reports it). It starts a cycle: its
    /// state is ready for [`poll_state`](Self::poll_state). A refused sample (non-finite,
    /// or absurd enough to overflow the model) sends nothing; its cycle's τ comes from
    /// the last good sample at the end of the command wait.
    fn handle_sample(
        &mut self,
        now_ns: u64,
        q: &[f64],
        qd: &[f64],
        wrench_tip: &[f64; 6],
    ) -> Result<(), StateError> {
        if self.cycle.is_some_and(|c| !c.applied) {
            // The next sample came before the command wait was seen to end (a stalled
            // driver loop): the last cycle's τ is due now, from the last command.
            self.apply(now_ns);
        }
        self.stats.cycles += 1;
        let result = self.take_sample(now_ns, q, qd, wrench_tip);
        self.cycle = Some(Cycle {
            sample_ns: now_ns,
            seq: result.is_ok().then_some(self.state.seq),
            sent_ns: None,
            answered: false,
            applied: false,
        });
        self.state_ready = result.is_ok();
        if let Err(error) = &result {
            self.stats.samples_refused += 1;
            self.push_event(AgentEvent::SampleRefused {
                at_ns: now_ns,
                error: error.clone(),
            });
        }
        result
    }

    /// A command received at `now_ns`. An accepted one replaces the previous one; if it
    /// answers this cycle's state, τ is due now. A refused one changes nothing (and is
    /// counted and reported).
    fn handle_command(&mut self, now_ns: u64, cmd: &ArmCommand) -> Result<(), CommandRejected> {
        if let Err(error) = check(&self.receiver(), now_ns, cmd) {
            self.stats.commands_refused.add(error.kind());
            if let Some(kind) = error.echoed_kind() {
                // Echoed, so the coordinator sees its commands are not applied and
                // still measures the round trip they made.
                self.state.refused = Some(RefusalEcho {
                    seq: cmd.seq,
                    send_time_ns: cmd.send_time_ns,
                    receive_time_ns: now_ns,
                    kind,
                    late_ns: match error {
                        CommandRejected::Expired { late_ns } => late_ns,
                        _ => 0,
                    },
                });
            }
            self.push_event(AgentEvent::CommandRefused {
                at_ns: now_ns,
                error: error.clone(),
            });
            return Err(error);
        }
        self.stats.commands_accepted += 1;
        self.last_command_seq = Some(cmd.seq);
        // Only a refusal newer than the last accepted command is news.
        self.state.refused = None;
        self.state.echo = CommandEcho {
            seq: cmd.seq,
            send_time_ns: cmd.send_time_ns,
            receive_time_ns: now_ns,
        };
        if cmd.mode == CommandMode::Stop {
            // An orderly stop: safe mode now, as if the deadline had passed.
            if self.mode != AgentMode::Safe {
                self.hold_anchor = Some((*self.dynamics.tip_pose(), self.carried));
                self.safe_since_seq = None;
                self.stats.stops += 1;
            }
            self.command = None;
            self.set_mode(now_ns, AgentMode::Safe, Some(SafeCause::Stop));
        } else {
            self.command = Some(*cmd);
            if cmd.gripper != GripperCommand::Keep && cmd.gripper != self.gripper {
                self.gripper = cmd.gripper;
                self.gripper_due = Some(cmd.gripper);
                self.estimator
                    .set_gripper_open(cmd.gripper == GripperCommand::Open);
            }
            if self.mode == AgentMode::Safe {
                self.safe_since_seq = None;
                if self.config.resume_blend_ns > 0 {
                    self.resume_from.copy_from_slice(&self.tau);
                    self.resume_since = Some(now_ns);
                }
            }
            self.set_mode(now_ns, AgentMode::Following, None);
            self.hold_anchor = None;
        }
        if let Some(c) = self.cycle.as_mut()
            && !c.applied
            && c.seq == Some(cmd.state_seq)
        {
            c.answered = true;
            let latency_ns = now_ns.saturating_sub(c.sent_ns.unwrap_or(c.sample_ns));
            self.loop_latency.record(latency_ns);
            self.push_event(AgentEvent::Answered {
                at_ns: now_ns,
                latency_ns,
            });
            self.apply(now_ns);
        }
        Ok(())
    }

    /// The emergency stop was engaged (`true`) or released at `now_ns`. Engaged: safe
    /// mode at once (the next τ computed is the safe one), holding the pose and the
    /// carried wrench, and every command refused. Released: still safe, until a
    /// command answers a state that reported it.
    fn handle_estop(&mut self, now_ns: u64, engaged: bool) {
        if engaged == self.estopped {
            return;
        }
        if engaged {
            self.stats.estops += 1;
            self.go_safe_here(now_ns, SafeCause::EmergencyStop);
        }
        self.estopped = engaged;
        self.push_event(AgentEvent::EmergencyStop {
            at_ns: now_ns,
            engaged,
        });
    }

    /// The robot stopped itself at `now_ns` (`Some`: the driver's words for its error
    /// or reflex) or recovered (`None`). A fault: safe mode at once, holding the pose
    /// and the carried wrench for when the robot takes torques again, every command
    /// refused, and the fault in the state's health, so the coordinator holds the
    /// cell (rule 4). Cleared: still safe, until a command answers a state that
    /// reported it. Told each cycle: the same fault again changes nothing.
    fn handle_robot_fault(&mut self, now_ns: u64, fault: Option<&str>) {
        if fault == self.state.health.robot_fault.as_deref() {
            return;
        }
        let fault = fault.map(str::to_string);
        if fault.is_some() && self.state.health.robot_fault.is_none() {
            self.stats.robot_faults += 1;
            self.go_safe_here(now_ns, SafeCause::RobotFault);
        }
        // The state's health is where the fault is kept: reported with every state.
        self.state.health.robot_fault = fault.clone();
        self.push_event(AgentEvent::RobotFault {
            at_ns: now_ns,
            detail: fault,
        });
    }

    /// The robot's fault, if it reports one.
    pub fn robot_fault(&self) -> Option<&str> {
        self.state.health.robot_fault.as_deref()
    }

    /// Safe mode at once for `cause` (unless safe already), holding the tip where it
    /// is with the wrench it carries, the last command dropped.
    fn go_safe_here(&mut self, now_ns: u64, cause: SafeCause) {
        if self.mode != AgentMode::Safe {
            self.hold_anchor = Some((*self.dynamics.tip_pose(), self.carried));
            self.safe_since_seq = None;
            self.command = None;
            self.set_mode(now_ns, AgentMode::Safe, Some(cause));
        }
    }

    /// The coordinator's liveliness token appeared (`alive`) or vanished at `now_ns`.
    /// A token that appears after the first one is a new coordinator process: its
    /// sequence numbers start over, so the last accepted one is forgotten. Every other
    /// check stays — its first commands must still answer a state that reported safe
    /// mode, within their deadlines.
    fn handle_coordinator_liveliness(&mut self, now_ns: u64, alive: bool) {
        if !alive {
            return;
        }
        if self.coordinator_seen {
            self.last_command_seq = None;
            // The old coordinator's refusal is not the new one's (its sequence
            // numbers and clock were another process's).
            self.state.refused = None;
            self.state.echo = CommandEcho::default();
            self.push_event(AgentEvent::CoordinatorRestarted { at_ns: now_ns });
        }
        self.coordinator_seen = true;
    }

    /// The instant of [`poll_timeout`](Self::poll_timeout) has come: the command wait
    /// ended (τ from the last valid command, a missed deadline), or the mode changes.
    fn handle_timeout(&mut self, now_ns: u64) {
        match self.next_timer() {
            Some((Timer::CommandWait, at)) if now_ns >= at => self.apply(now_ns),
            // A deadline or the end of a hold: the mode follows the clock.
            _ => self.update_mode(now_ns),
        }
    }

    // ---- outputs ----

    /// This cycle's state message, once, stamped as sent at `now_ns`.
    pub fn poll_state(&mut self, now_ns: u64) -> Option<&ArmState> {
        if !self.state_ready {
            return None;
        }
        self.state_ready = false;
        self.state.send_time_ns = now_ns;
        if let Some(c) = self.cycle.as_mut() {
            c.sent_ns = Some(now_ns);
        }
        Some(&self.state)
    }

    /// This cycle's joint torques, once, when due: bounded, from the current mode, with
    /// the arm's freshest Jacobian (eq. 38).
    pub fn poll_torques(&mut self) -> Option<&[f64]> {
        if !self.tau_ready {
            return None;
        }
        self.tau_ready = false;
        Some(&self.tau)
    }

    /// A change of the gripper to hand to the hardware, once: what an accepted command
    /// asked that differs from what was asked last. Nothing else moves the gripper
    /// (hold, safe mode and the emergency stop leave it as it is).
    pub fn poll_gripper(&mut self) -> Option<GripperCommand> {
        self.gripper_due.take()
    }

    /// The next instant the core must be woken without an input: its timer table's
    /// armed entry ([`next_timer`](Self::next_timer)).
    pub fn poll_timeout(&self) -> Option<u64> {
        self.next_timer().map(|(_, at)| at)
    }

    /// The timer table's armed entry and its instant: the end of this cycle's wait for
    /// its command ([`Timer::CommandWait`]); else, following, just past the last
    /// command's deadline ([`Timer::Deadline`]); holding it, just past its hold
    /// ([`Timer::Hold`]).
    pub fn next_timer(&self) -> Option<(Timer, u64)> {
        if let Some(c) = self.cycle.filter(|c| !c.applied) {
            return Some((
                Timer::CommandWait,
                c.sample_ns + self.config.command_wait_ns,
            ));
        }
        let c = self.command.as_ref()?;
        match self.mode {
            AgentMode::Following => Some((Timer::Deadline, c.deadline_ns.saturating_add(1))),
            AgentMode::HoldingLast => Some((
                Timer::Hold,
                c.deadline_ns
                    .saturating_add(c.hold_after_deadline_ns(self.config.hold_time_ns))
                    .saturating_add(1),
            )),
            _ => None,
        }
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<AgentEvent> {
        self.events.pop_front()
    }

    /// The counters the core keeps.
    pub fn stats(&self) -> &AgentStats {
        &self.stats
    }

    /// Every answered cycle's loop latency: its state sent → the command computed
    /// from it received (agent clock).
    pub fn loop_latency(&self) -> &Histogram {
        &self.loop_latency
    }

    // ---- the rules ----

    fn receiver(&self) -> Receiver {
        Receiver {
            arm: self.config.arm,
            last_seq: self.last_command_seq,
            newest_state: self.state.seq,
            mode: self.mode,
            safe_since_seq: self.safe_since_seq,
            estopped: self.estopped,
            robot_fault: self.state.health.robot_fault.is_some(),
            max_validity_ns: self.config.max_validity_ns,
        }
    }

    fn push_event(&mut self, e: AgentEvent) {
        if self.events.len() >= EVENT_QUEUE {
            self.events.pop_front();
            self.stats.events_left_out += 1;
        }
        self.events.push_back(e);
    }

    fn set_mode(&mut self, now_ns: u64, next: AgentMode, cause: Option<SafeCause>) {
        if next == self.mode {
            return;
        }
        if (self.mode, next) == (AgentMode::Following, AgentMode::HoldingLast) {
            self.stats.expired += 1;
        }
        if next == AgentMode::Safe && cause == Some(SafeCause::Expired) {
            self.stats.safe_entries += 1;
        }
        self.push_event(AgentEvent::ModeChanged {
            at_ns: now_ns,
            from: self.mode,
            to: next,
            cause: (next == AgentMode::Safe).then_some(cause).flatten(),
        });
        self.mode = next;
    }

    /// The sample proper: model update, the wrench in the world frame, the state.
    fn take_sample(
        &mut self,
        now_ns: u64,
        q: &[f64],
        qd: &[f64],
        wrench_tip: &[f64; 6],
    ) -> Result<(), StateError> {
        if let Some((i, v)) = wrench_tip.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(StateError::NotFinite {
                what: "wrench",
                index: i,
                value: *v,
            });
        }
        // No velocities in the sample (encoders only): estimate them.
        let estimated = qd.is_empty();
        let e = &mut self.estimator;
        e.begin_sample(now_ns, self.last_sample_ns);
        if estimated {
            check_positions(q, self.dynamics.dof())?;
            let before = self.last_sample_ns.is_some();
            let qd = e.velocity(now_ns, q, (&mut self.dynamics, &self.wrench), before);
            self.dynamics.update(q, qd)
        } else {
            self.dynamics.update(q, qd)
        }
        .inspect_err(|_| {
            if estimated {
                self.estimator.revert_velocity();
            }
        })?;
        let r = self.dynamics.tip_pose().rotation;
        let raw = Vector6::from_column_slice(wrench_tip);
        self.state.wrist = Some(*wrench_tip);
        let gravity = Vector3::from(self.config.gravity);
        let tip = self.estimator.wrist_wrench(now_ns, raw, &r, &gravity);
        let wrench = match world_wrench(&tip, &r).and_then(|w| {
            self.model_terms_finite()?;
            Ok(w)
        }) {
            Ok(w) => w,
            Err(e) => {
                // Finite but absurd readings (a velocity of 1e308 rad/s) overflow the
                // model: refuse the sample, and go on from the last good one so no
                // torque is computed from it.
                if estimated {
                    self.estimator.revert_velocity();
                }
                let (q, qd) = (self.state.q.clone(), self.state.qd.clone());
                self.dynamics.update(&q, &qd)?;
                return Err(e);
            }
        };
        let wrench = self.estimator.observe(now_ns, &self.dynamics, wrench);
        self.wrench = wrench;
        self.wrench_history.push(now_ns, wrench);
        // First-order low-pass, exact for any sample interval; the first sample
        // starts it.
        let tau = self.config.carried_wrench_filter_ns as f64;
        self.carried = match self.last_sample_ns {
            Some(t) if tau > 0.0 => {
                let a = 1.0 - (-(now_ns.saturating_sub(t) as f64) / tau).exp();
                self.carried + (wrench - self.carried) * a
            }
            _ => wrench,
        };
        self.last_sample_ns = Some(now_ns);
        // After the wrench: entering a hold captures what the arm carries now.
        self.update_mode(now_ns);
        self.fill_state(now_ns);
        Ok(())
    }

    /// The state message of the sample just taken.
    fn fill_state(&mut self, now_ns: u64) {
        let n = self.dynamics.dof();
        let s = &mut self.state;
        s.seq += 1;
        s.sample_time_ns = now_ns;
        s.send_time_ns = now_ns;
        s.q.copy_from_slice(self.dynamics.q().as_slice());
        s.qd.copy_from_slice(self.dynamics.qd().as_slice());
        s.pose = Pose::from_isometry(self.dynamics.tip_pose());
        s.base_revision = self.base_revision;
        s.twist = (*self.dynamics.tip_twist()).into();
        let j = self.dynamics.jacobian();
        write_row_major(&mut s.jacobian, 6, n, |r, c| j[(r, c)]);
        match self.dynamics.task_space() {
            Ok(ts) => {
                write_row_major(&mut s.lambda, 6, 6, |r, c| ts.lambda[(r, c)]);
                s.mu = ts.mu.into();
                s.health.singular = false;
            }
            Err(_) => {
                s.lambda.iter_mut().for_each(|x| *x = 0.0);
                s.mu = [0.0; 6];
                s.health.singular = true;
            }
        }
        s.wrench = self.wrench.into();
        s.mode = self.mode;
        s.health.saturated_joints = self.saturation.clamped_joints as u32;
        s.health.peak_torque_ratio = self.saturation.peak_ratio;
        s.health.rejected_commands = self.stats.commands_refused.total();
        s.health.estopped = self.estopped;
        if self.mode == AgentMode::Safe && self.safe_since_seq.is_none() {
            self.safe_since_seq = Some(s.seq);
        }
    }

    /// The tip twist, Jacobian, Λ and μ of the last update are finite.
    fn model_terms_finite(&self) -> Result<(), StateError> {
        let d = &self.dynamics;
        // (No allocation: this runs every cycle.)
        let task = d.task_space().ok();
        let terms = d.tip_twist().iter().chain(d.jacobian().iter()).chain(
            task.iter()
                .flat_map(|ts| ts.lambda.iter().chain(ts.mu.iter())),
        );
        match terms.enumerate().find(|(_, v)| !v.is_finite()) {
            Some((index, value)) => Err(StateError::NotFinite {
                what: "model terms of the sample (twist, J, Λ, μ)",
                index,
                value: *value,
            }),
            None => Ok(()),
        }
    }

    /// Mode from the clock and the last command's deadline (agent rules 3–5).
    fn update_mode(&mut self, now_ns: u64) {
        let next = match (&self.command, self.mode) {
            (None, AgentMode::Safe) => AgentMode::Safe,
            (None, _) => AgentMode::Idle,
            (Some(_), AgentMode::Safe) => AgentMode::Safe,
            (Some(c), _) if now_ns <= c.deadline_ns => AgentMode::Following,
            (Some(c), _)
                if now_ns
                    <= c.deadline_ns
                        .saturating_add(c.hold_after_deadline_ns(self.config.hold_time_ns)) =>
            {
                AgentMode::HoldingLast
            }
            (Some(_), _) => AgentMode::Safe,
        };
        let holding = matches!(next, AgentMode::Safe | AgentMode::Idle);
        if holding && self.hold_anchor.is_none() {
            // Hold where we are, carrying what we carried.
            self.hold_anchor = Some((*self.dynamics.tip_pose(), self.carried));
        }
        if !holding {
            self.hold_anchor = None;
        }
        if next == AgentMode::Safe && self.mode != AgentMode::Safe {
            self.command = None;
        }
        self.set_mode(now_ns, next, Some(SafeCause::Expired));
    }

    /// The cycle's τ at `now_ns`: a missed deadline unless its command arrived.
    fn apply(&mut self, now_ns: u64) {
        self.compute_torques(now_ns);
        if let Some(c) = self.cycle.as_mut() {
            if !c.answered && self.mode == AgentMode::Following {
                self.stats.late_cycles += 1;
            }
            c.applied = true;
        }
        self.tau_ready = true;
    }

    /// Joint torques for `now_ns`, from the current mode, with the arm's freshest
    /// Jacobian (eq. 38), within the torque and rate bounds.
    fn compute_torques(&mut self, now_ns: u64) {
        self.update_mode(now_ns);
        let dt = self
            .last_torque_time_ns
            .map_or(f64::INFINITY, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_torque_time_ns = Some(now_ns);
        let result = match (&self.command, &self.hold_anchor) {
            (Some(c), _) if matches!(self.mode, AgentMode::Following | AgentMode::HoldingLast) => {
                let (d, local) = bounded_cancellation(c, now_ns, &self.wrench_history);
                self.stats.local_cancellations += u64::from(local);
                let bias = Some(self.estimator.joint_bias());
                self.torque
                    .compute_with_bias(&self.dynamics, &d, bias, dt, &mut self.tau)
            }
            (_, Some((anchor, carried))) => {
                let d = self.hold_wrench(anchor, carried);
                let g = self.dynamics.gravity_torques();
                let joint_bias = self.estimator.joint_bias();
                for (k, b) in self.hold_bias.iter_mut().enumerate() {
                    *b = g[k] + joint_bias[k];
                }
                let bias = Some(self.hold_bias.as_slice());
                self.torque
                    .compute_with_bias(&self.dynamics, &d, bias, dt, &mut self.tau)
            }
            _ => Ok(Saturation::default()),
        };
        if let Ok(s) = result {
            self.saturation = s;
            self.stats.peak_torque_ratio = self.stats.peak_torque_ratio.max(s.peak_ratio);
        }
        if let Some(since) = self.resume_since {
            // Between two torques within the limits, so within the limits too.
            let x = now_ns.saturating_sub(since) as f64 / self.config.resume_blend_ns as f64;
            if x >= 1.0 || self.mode != AgentMode::Following {
                self.resume_since = None;
            } else {
                let s = min_jerk(x, 1.0).0;
                for (t, from) in self.tau.iter_mut().zip(&self.resume_from) {
                    *t = from + (*t - from) * s;
                }
            }
        }
        // On error the TorqueOutput left τ as it was: the last good torque.
        self.estimator
            .torque_applied(now_ns, &self.tau, self.dynamics.qd().as_slice());
    }

    /// Cartesian impedance toward `anchor`, plus the wrench carried at entry.
    fn hold_wrench(&self, anchor: &Isometry3<f64>, carried: &Vector6<f64>) -> Vector6<f64> {
        let pose = self.dynamics.tip_pose();
        let e_p = anchor.translation.vector - pose.translation.vector;
        let e_o = (anchor.rotation * pose.rotation.inverse()).scaled_axis();
        let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z);
        let k = vector6(&self.config.hold.stiffness);
        let c = vector6(&self.config.hold.damping);
        k.component_mul(&e) - c.component_mul(self.dynamics.tip_twist()) - carried
    }

    // ---- getters ----

    /// Current mode.
    pub fn mode(&self) -> AgentMode {
        self.mode
    }
    /// The arm model workspace (updated at the last sample).
    pub fn dynamics(&self) -> &ArmDynamics {
        &self.dynamics
    }
    /// The last state message.
    pub fn state(&self) -> &ArmState {
        &self.state
    }
    /// The last torques.
    pub fn last_torques(&self) -> &[f64] {
        &self.tau
    }
    /// Saturation of the last torques.
    pub fn saturation(&self) -> Saturation {
        self.saturation
    }
    /// Whether the emergency stop is engaged.
    pub fn emergency_stopped(&self) -> bool {
        self.estopped
    }
    /// The momentum observer's residual r ≈ τ_ext (None: no observer).
    pub fn observer_residual(&self) -> Option<&[f64]> {
        self.estimator.observer_residual()
    }
    /// The joint torques added to this cycle's command (friction fed forward, the
    /// unmodelled torque cancelled).
    pub fn joint_bias(&self) -> &[f64] {
        self.estimator.joint_bias()
    }
    /// The wrist sensor's tare offset (tip frame), once a tare has run.
    pub fn tare_offset(&self) -> Option<&Vector6<f64>> {
        self.estimator.tare_offset()
    }
    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }
}

/// Positions of the right size and finite (checked before they are differentiated).
fn check_positions(q: &[f64], dof: usize) -> Result<(), StateError> {
    if q.len() != dof {
        return Err(StateError::WrongSize {
            what: "q",
            expected: dof,
            got: q.len(),
        });
    }
    match q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, value)) => Err(StateError::NotFinite {
            what: "q",
            index,
            value: *value,
        }),
        None => Ok(()),
    }
}
