//! The agent core: one arm's I/O-free state machine. Fed sensor samples, commands and
//! the time; it produces state messages and joint torques. The simulator, the Zenoh
//! binary and the tests all drive this same struct.
//!
//! Modes (`AgentMode`): `Idle` until the first command, `Following` while the last
//! command is valid (its deadline, on this agent's clock, is not past), `HoldingLast`
//! for `hold_time` after the deadline, then `Safe`: gravity compensation plus a
//! Cartesian impedance hold at the pose where safe mode began, with the wrench
//! measured then fed forward so a shared object is neither dropped nor squeezed.
//! `Safe` is left only for a command computed from a state that already reported
//! `Safe` (the coordinator's word).

use arm_dynamics::{ArmDynamics, ArmModel, StateError};
use coop_protocol::{
    AgentMode, ArmCommand, ArmState, CommandEcho, CommandMode, Health, MessageError,
    PROTOCOL_VERSION, Pose,
};
use nalgebra::{Isometry3, Vector3, Vector6};

use crate::torque::{Saturation, TorqueConfig, TorqueError, TorqueOutput};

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
}

/// Why a command was not accepted (the previous one stays in force).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRejected {
    /// Malformed.
    #[error("malformed command: {0}")]
    Malformed(#[from] MessageError),
    /// Not for this arm.
    #[error("command for arm {got}, this is arm {expected}")]
    WrongArm {
        /// This agent's arm.
        expected: u16,
        /// Arm in the command.
        got: u16,
    },
    /// Sequence number not newer than the last accepted one (replay or reordering).
    #[error("command seq {got} is not newer than {last}")]
    OutOfOrder {
        /// Last accepted.
        last: u64,
        /// Received.
        got: u64,
    },
    /// Claims to answer a state this agent has not sent yet.
    #[error("command answers state {got}, newest sent is {newest}")]
    FromTheFuture {
        /// Newest state sequence sent.
        newest: u64,
        /// Claimed.
        got: u64,
    },
    /// Its deadline has already passed.
    #[error("command expired {late_ns} ns ago")]
    Expired {
        /// How late it arrived.
        late_ns: u64,
    },
    /// Its deadline lies further ahead than any command may be valid.
    #[error("command deadline {ahead_ns} ns ahead, at most {max_ns} ns allowed")]
    DeadlineTooFar {
        /// How far ahead.
        ahead_ns: u64,
        /// The bound (`max_validity_ns`).
        max_ns: u64,
    },
    /// The emergency stop is engaged: no command is applied until it is released.
    #[error("emergency stop engaged")]
    EmergencyStop,
    /// In safe mode, only a command computed after the coordinator saw `Safe` counts.
    #[error("safe mode: command answers state {got}, safe mode was reported from state {since}")]
    NotAcknowledgingSafe {
        /// First state that reported Safe.
        since: u64,
        /// The state the command answers.
        got: u64,
    },
}

impl CommandRejected {
    /// A short, stable name of the reason, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            CommandRejected::Malformed(e) => e.kind(),
            CommandRejected::WrongArm { .. } => "wrong_arm",
            CommandRejected::OutOfOrder { .. } => "out_of_order",
            CommandRejected::FromTheFuture { .. } => "from_the_future",
            CommandRejected::Expired { .. } => "expired",
            CommandRejected::DeadlineTooFar { .. } => "deadline_too_far",
            CommandRejected::EmergencyStop => "emergency_stop",
            CommandRejected::NotAcknowledgingSafe { .. } => "not_acknowledging_safe",
        }
    }
}

/// One arm's agent core.
#[derive(Debug, Clone)]
pub struct AgentCore {
    config: AgentConfig,
    dynamics: ArmDynamics,
    torque: TorqueOutput,
    state: ArmState,
    command: Option<ArmCommand>,
    last_command_seq: Option<u64>,
    mode: AgentMode,
    safe_since_seq: Option<u64>,
    hold_anchor: Option<(Isometry3<f64>, Vector6<f64>)>,
    wrench: Vector6<f64>,
    /// The wrench, low-passed (`carried_wrench_filter_ns`): what safe mode carries.
    carried: Vector6<f64>,
    last_sample_ns: Option<u64>,
    tau: Vec<f64>,
    last_torque_time_ns: Option<u64>,
    saturation: Saturation,
    rejected: u64,
    stops: u64,
    resume_from: Vec<f64>,
    resume_since: Option<u64>,
    estopped: bool,
}

fn row_major_into(out: &mut [f64], rows: usize, cols: usize, at: impl Fn(usize, usize) -> f64) {
    for r in 0..rows {
        for c in 0..cols {
            out[r * cols + c] = at(r, c);
        }
    }
}

impl AgentCore {
    /// An agent for `model` (mounted at its base in the cell).
    pub fn new(model: ArmModel, config: AgentConfig) -> Result<Self, TorqueError> {
        let n = model.dof();
        let torque = TorqueOutput::new(n, config.torque.clone())?;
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
        };
        Ok(Self {
            config,
            dynamics,
            torque,
            state,
            command: None,
            last_command_seq: None,
            mode: AgentMode::Idle,
            safe_since_seq: None,
            hold_anchor: None,
            wrench: Vector6::zeros(),
            carried: Vector6::zeros(),
            last_sample_ns: None,
            tau: vec![0.0; n],
            last_torque_time_ns: None,
            saturation: Saturation::default(),
            rejected: 0,
            stops: 0,
            resume_from: vec![0.0; n],
            resume_since: None,
            estopped: false,
        })
    }

    /// Takes one sensor sample at `now_ns` (agent clock): joint positions and
    /// velocities and the wrist wrench `[f; m]` exerted by the object on the
    /// end-effector, in the *end-effector* frame (as a wrist sensor reports it).
    /// Returns the state message to send.
    pub fn sample(
        &mut self,
        now_ns: u64,
        q: &[f64],
        qd: &[f64],
        wrench_tip: &[f64; 6],
    ) -> Result<&ArmState, StateError> {
        if let Some((i, v)) = wrench_tip.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(StateError::NotFinite {
                what: "wrench",
                index: i,
                value: *v,
            });
        }
        self.dynamics.update(q, qd)?;
        let r = self.dynamics.tip_pose().rotation;
        let f = r * Vector3::new(wrench_tip[0], wrench_tip[1], wrench_tip[2]);
        let m = r * Vector3::new(wrench_tip[3], wrench_tip[4], wrench_tip[5]);
        let wrench = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        let finite = wrench
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
            .map_or(Ok(()), |(index, value)| {
                Err(StateError::NotFinite {
                    what: "wrench in the world frame",
                    index,
                    value: *value,
                })
            });
        if let Err(e) = finite.and_then(|()| self.model_terms_finite()) {
            // Finite but absurd readings (a velocity of 1e308 rad/s) overflow the
            // model: refuse the sample, and go on from the last good one so no
            // torque is computed from it.
            let (q, qd) = (self.state.q.clone(), self.state.qd.clone());
            self.dynamics.update(&q, &qd)?;
            return Err(e);
        }
        let pose = *self.dynamics.tip_pose();
        self.wrench = wrench;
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
        let n = self.dynamics.dof();
        let s = &mut self.state;
        s.seq += 1;
        s.sample_time_ns = now_ns;
        s.send_time_ns = now_ns;
        s.q.copy_from_slice(q);
        s.qd.copy_from_slice(qd);
        let qv = pose.rotation.coords; // (i, j, k, w)
        s.pose = Pose {
            position: pose.translation.vector.into(),
            orientation: [qv[3], qv[0], qv[1], qv[2]],
        };
        s.twist = (*self.dynamics.tip_twist()).into();
        let j = self.dynamics.jacobian();
        row_major_into(&mut s.jacobian, 6, n, |r, c| j[(r, c)]);
        match self.dynamics.task_space() {
            Ok(ts) => {
                row_major_into(&mut s.lambda, 6, 6, |r, c| ts.lambda[(r, c)]);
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
        s.health.rejected_commands = self.rejected;
        s.health.estopped = self.estopped;
        if self.mode == AgentMode::Safe && self.safe_since_seq.is_none() {
            self.safe_since_seq = Some(s.seq);
        }
        Ok(&self.state)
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

    /// Mode from the clock and the last command's deadline.
    fn update_mode(&mut self, now_ns: u64) {
        let next = match (&self.command, self.mode) {
            (None, AgentMode::Safe) => AgentMode::Safe,
            (None, _) => AgentMode::Idle,
            (Some(_), AgentMode::Safe) => AgentMode::Safe,
            (Some(c), _) if now_ns <= c.deadline_ns => AgentMode::Following,
            (Some(c), _) if now_ns <= c.deadline_ns.saturating_add(self.config.hold_time_ns) => {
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
        self.mode = next;
    }

    /// Offers a command received at `now_ns`. Accepted commands replace the previous one.
    pub fn handle_command(&mut self, now_ns: u64, cmd: &ArmCommand) -> Result<(), CommandRejected> {
        let result = self.check_command(now_ns, cmd);
        match result {
            Ok(()) => {
                self.last_command_seq = Some(cmd.seq);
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
                        self.stops += 1;
                    }
                    self.command = None;
                    self.mode = AgentMode::Safe;
                    return Ok(());
                }
                self.command = Some(cmd.clone());
                if self.mode == AgentMode::Safe {
                    self.safe_since_seq = None;
                    if self.config.resume_blend_ns > 0 {
                        self.resume_from.copy_from_slice(&self.tau);
                        self.resume_since = Some(now_ns);
                    }
                }
                self.mode = AgentMode::Following;
                self.hold_anchor = None;
            }
            Err(_) => self.rejected += 1,
        }
        result
    }

    /// Engages (true) or releases (false) the emergency stop. Engaged: safe mode at
    /// once, holding the pose and the carried wrench, and every command refused.
    /// Released: still safe, until a command answers a state that reported it.
    pub fn emergency_stop(&mut self, engaged: bool) {
        if engaged && self.mode != AgentMode::Safe {
            self.hold_anchor = Some((*self.dynamics.tip_pose(), self.carried));
            self.safe_since_seq = None;
            self.command = None;
            self.mode = AgentMode::Safe;
        }
        self.estopped = engaged;
    }

    /// A new coordinator process took over (its liveliness token came back after it
    /// had vanished): its sequence numbers start over, so the last accepted one is
    /// forgotten. Every other check stays — its first commands must still answer a
    /// state that reported safe mode, within their deadlines.
    pub fn coordinator_restarted(&mut self) {
        self.last_command_seq = None;
    }

    /// Whether the emergency stop is engaged.
    pub fn emergency_stopped(&self) -> bool {
        self.estopped
    }

    fn check_command(&self, now_ns: u64, cmd: &ArmCommand) -> Result<(), CommandRejected> {
        if self.estopped {
            return Err(CommandRejected::EmergencyStop);
        }
        cmd.validate()?;
        if cmd.arm != self.config.arm {
            return Err(CommandRejected::WrongArm {
                expected: self.config.arm,
                got: cmd.arm,
            });
        }
        if let Some(last) = self.last_command_seq.filter(|&l| cmd.seq <= l) {
            return Err(CommandRejected::OutOfOrder { last, got: cmd.seq });
        }
        if cmd.state_seq > self.state.seq {
            return Err(CommandRejected::FromTheFuture {
                newest: self.state.seq,
                got: cmd.state_seq,
            });
        }
        if now_ns > cmd.deadline_ns {
            return Err(CommandRejected::Expired {
                late_ns: now_ns - cmd.deadline_ns,
            });
        }
        if cmd.deadline_ns - now_ns > self.config.max_validity_ns {
            return Err(CommandRejected::DeadlineTooFar {
                ahead_ns: cmd.deadline_ns - now_ns,
                max_ns: self.config.max_validity_ns,
            });
        }
        // A stop is always obeyed: in safe mode it only keeps the arm there.
        if self.mode == AgentMode::Safe && cmd.mode != CommandMode::Stop {
            let since = self.safe_since_seq.unwrap_or(u64::MAX);
            if cmd.state_seq < since {
                return Err(CommandRejected::NotAcknowledgingSafe {
                    since,
                    got: cmd.state_seq,
                });
            }
        }
        Ok(())
    }

    /// Joint torques for `now_ns`, from the current mode, with the arm's freshest
    /// Jacobian (eq. 38), within the torque and rate bounds.
    pub fn torques(&mut self, now_ns: u64) -> &[f64] {
        self.update_mode(now_ns);
        let dt = self
            .last_torque_time_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        let dt = if self.last_torque_time_ns.is_none() {
            f64::INFINITY
        } else {
            dt
        };
        self.last_torque_time_ns = Some(now_ns);
        let result = match (&self.command, &self.hold_anchor) {
            (Some(c), _) if matches!(self.mode, AgentMode::Following | AgentMode::HoldingLast) => {
                let d = Vector6::from_column_slice(&c.d);
                self.torque.compute(&self.dynamics, &d, dt, &mut self.tau)
            }
            (_, Some((anchor, carried))) => {
                let d = self.hold_wrench(anchor, carried);
                let g = self.dynamics.gravity_torques().as_slice();
                self.torque
                    .compute_with_bias(&self.dynamics, &d, Some(g), dt, &mut self.tau)
            }
            _ => Ok(Saturation::default()),
        };
        if let Ok(s) = result {
            self.saturation = s;
        }
        if let Some(since) = self.resume_since {
            // Between two torques within the limits, so within the limits too.
            let x = now_ns.saturating_sub(since) as f64 / self.config.resume_blend_ns as f64;
            if x >= 1.0 || self.mode != AgentMode::Following {
                self.resume_since = None;
            } else {
                let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                for (t, from) in self.tau.iter_mut().zip(&self.resume_from) {
                    *t = from + (*t - from) * s;
                }
            }
        }
        // On error the TorqueOutput left τ as it was: the last good torque.
        &self.tau
    }

    /// Cartesian impedance toward `anchor`, plus the wrench carried at entry.
    fn hold_wrench(&self, anchor: &Isometry3<f64>, carried: &Vector6<f64>) -> Vector6<f64> {
        let pose = self.dynamics.tip_pose();
        let e_p = anchor.translation.vector - pose.translation.vector;
        let e_o = (anchor.rotation * pose.rotation.inverse()).scaled_axis();
        let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z);
        let k = Vector6::from_column_slice(&self.config.hold.stiffness);
        let c = Vector6::from_column_slice(&self.config.hold.damping);
        k.component_mul(&e) - c.component_mul(self.dynamics.tip_twist()) - carried
    }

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
    /// Orderly stops (`CommandMode::Stop`) obeyed so far.
    pub fn stops(&self) -> u64 {
        self.stops
    }
    /// Commands refused so far.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected
    }
    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }
}
