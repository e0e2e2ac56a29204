//! The coordinator core: the I/O-free state machine around the control law. It takes
//! arm state messages and the time, and returns one command per arm. The simulator,
//! the Zenoh binary and the tests all drive this same struct.

use coop_protocol::{
    ArmCommand, ArmState, CellModeWire, CommandMode, CoordinatorStatus, LinkStatus, MessageError,
    PROTOCOL_VERSION, Pose,
};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::config::{ConfigError, ControllerConfig};
use crate::control_law::{ControlError, Controller, Reference};
use crate::input::ArmInput;
use crate::supervisor::{ArmLink, CellMode, TimingConfig};
use crate::trajectory::{InternalSchedule, Trajectory, min_jerk};
use crate::trip::{Envelope, TripConfig, TripMonitor, TripReason};

/// Static set-up of a coordinator.
#[derive(Debug, Clone)]
pub struct CoordinatorConfig {
    /// The control law's configuration.
    pub controller: ControllerConfig,
    /// ᵒT_gᵢ for every arm.
    pub grasp_offsets: Vec<Isometry3<f64>>,
    /// Joints of every arm (to validate states).
    pub dofs: Vec<usize>,
    /// A command is valid until its state's sample time plus this, ns (agent clock).
    pub command_validity_ns: u64,
    /// Grasp stiffness per arm, when the absolute pose is corrected for deflection.
    pub deflection_correction: Option<Vec<[f64; 6]>>,
    /// Bumpless start: the desired internal wrench begins at the measured one and
    /// blends into the task's schedule over this many seconds (minimum-jerk); 0 = off.
    pub internal_blend_s: f64,
    /// Staleness, extrapolation, hold and resync rules.
    pub timing: TimingConfig,
    /// In a hold the desired internal wrench ramps to this fraction of its value at
    /// the hold's start (0: release the squeeze entirely, 1: keep it).
    pub hold_internal_fraction: f64,
    /// The envelope past which the cell trips (stops every arm); None: never.
    pub trip: Option<TripConfig>,
}

/// Why a state message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateRejected {
    /// Malformed (version, sizes, NaN).
    #[error("arm {arm}: malformed state: {error}")]
    Malformed {
        /// Arm the message claims.
        arm: u16,
        /// The defect.
        error: MessageError,
    },
    /// Not an arm of this cell.
    #[error("state from unknown arm {0}")]
    UnknownArm(u16),
    /// Not newer than the state already held (replay or reordering).
    #[error("arm {arm}: state seq {got} is not newer than {last}")]
    OutOfOrder {
        /// Arm.
        arm: u16,
        /// Held sequence.
        last: u64,
        /// Received.
        got: u64,
    },
}

impl StateRejected {
    /// A short, stable name of the reason, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            StateRejected::Malformed { error, .. } => error.kind(),
            StateRejected::UnknownArm(_) => "unknown_arm",
            StateRejected::OutOfOrder { .. } => "out_of_order",
        }
    }
}

/// Why no commands came out of a step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Some arm has never reported.
    #[error("no state yet from arm {0}")]
    Waiting(u16),
    /// Some arm is at a kinematic singularity (no Λ).
    #[error("arm {0} reports a singular Jacobian")]
    Singular(u16),
    /// The control law refused the inputs.
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// The coordinator core for K arms.
#[derive(Debug, Clone)]
pub struct CoordinatorCore {
    config: CoordinatorConfig,
    controller: Controller,
    trajectory: Trajectory,
    internal: InternalSchedule,
    latest: Vec<Option<ArmState>>,
    /// Per arm, the wrench rate between its last two states (agent clock), for the
    /// prediction.
    wrench_rate: Vec<Vector6<f64>>,
    /// Per arm, since when (coordinator clock) its states report safe mode.
    safe_since: Vec<Option<u64>>,
    links: Vec<ArmLink>,
    inputs: Vec<ArmInput>,
    reference: Reference,
    commands: Vec<ArmCommand>,
    seq: u64,
    mode: CellMode,
    /// Task time in ns (integer: no drift from summing periods).
    task_time_ns: u64,
    last_step_ns: Option<u64>,
    hold: Option<Hold>,
    blend: Option<Blend>,
    /// Since when (ns) the commands blend from those of the hold (bumpless transfer).
    command_blend_since: Option<u64>,
    held_commands: Vec<[f64; 6]>,
    held_valid: Vec<bool>,
    holds: u64,
    rejected_states: u64,
    trip: Option<TripMonitor>,
    /// Per pair, the last step's internal force error ‖ᵃf_r − ᵃf_rd‖ (no
    /// allocation per cycle).
    force_errors: Vec<f64>,
    /// Per arm, whether its latest state reports saturated torques.
    saturated: Vec<bool>,
}

/// The frozen reference of a hold.
#[derive(Debug, Clone)]
struct Hold {
    pose: Isometry3<f64>,
    internal_from: Vec<Vector6<f64>>,
    since_ns: u64,
}

/// Offsets of the reference from the task, faded out (minimum-jerk) after a start or
/// a hold so that the reference starts where the cell is: bumpless.
#[derive(Debug, Clone)]
struct Blend {
    since_ns: u64,
    duration_s: f64,
    pose: Vector6<f64>,
    internal: Vec<Vector6<f64>>,
}

fn pose_of(s: &ArmState) -> Isometry3<f64> {
    let [w, x, y, z] = s.pose.orientation;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    Isometry3::from_parts(Translation3::from(Vector3::from(s.pose.position)), q)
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
        let inputs = vec![
            ArmInput {
                pose: Isometry3::identity(),
                twist: Vector6::zeros(),
                lambda: Matrix6::identity(),
                mu: Vector6::zeros(),
                wrench: Vector6::zeros()
            };
            k
        ];
        let commands = (0..k)
            .map(|i| ArmCommand {
                version: PROTOCOL_VERSION,
                arm: i as u16,
                seq: 0,
                state_seq: 0,
                state_sample_time_ns: 0,
                send_time_ns: 0,
                deadline_ns: 0,
                d: [0.0; 6],
                mode: CommandMode::Run,
            })
            .collect();
        let trip = config.trip.map(TripMonitor::new);
        Ok(Self {
            reference: Reference::hold(&Isometry3::identity(), vec![Vector6::zeros(); k - 1]),
            config,
            controller,
            trajectory,
            internal,
            latest: vec![None; k],
            wrench_rate: vec![Vector6::zeros(); k],
            safe_since: vec![None; k],
            links: vec![ArmLink::new(); k],
            inputs,
            commands,
            seq: 0,
            mode: CellMode::Starting,
            task_time_ns: 0,
            last_step_ns: None,
            hold: None,
            blend: None,
            command_blend_since: None,
            held_commands: vec![[0.0; 6]; k],
            held_valid: vec![false; k],
            holds: 0,
            rejected_states: 0,
            trip,
            force_errors: vec![0.0; k - 1],
            saturated: vec![false; k],
        })
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.latest.len()
    }

    /// Offers an arm's state message received at `now_ns` (coordinator clock).
    pub fn handle_state(&mut self, now_ns: u64, state: &ArmState) -> Result<(), StateRejected> {
        let r = self.check_state(state);
        match r {
            Ok(()) => {
                self.links[state.arm as usize].on_state(now_ns, state);
                let i = state.arm as usize;
                self.safe_since[i] = match (state.mode, self.safe_since[i]) {
                    (coop_protocol::AgentMode::Safe, None) => Some(now_ns),
                    (coop_protocol::AgentMode::Safe, since) => since,
                    _ => None,
                };
                self.wrench_rate[i] = match &self.latest[i] {
                    Some(prev) if state.sample_time_ns > prev.sample_time_ns => {
                        let dt = (state.sample_time_ns - prev.sample_time_ns) as f64 * 1e-9;
                        (Vector6::from(state.wrench) - Vector6::from(prev.wrench)) / dt
                    }
                    _ => Vector6::zeros(),
                };
                match &mut self.latest[state.arm as usize] {
                    Some(held) => held.clone_from(state),
                    slot => *slot = Some(state.clone()),
                }
            }
            Err(_) => self.rejected_states += 1,
        }
        r
    }

    /// Records that arm `arm`'s liveliness token appeared or vanished. A token that
    /// reappears is a new agent process (a restart): its sequence numbers start over,
    /// so the arm's held state and link are forgotten and it rejoins on its first state.
    pub fn set_alive(&mut self, arm: u16, alive: bool) {
        let Some(l) = self.links.get_mut(arm as usize) else {
            return;
        };
        if alive && !l.alive {
            *l = ArmLink::new();
            self.latest[arm as usize] = None;
            self.held_valid[arm as usize] = false;
            self.wrench_rate[arm as usize] = Vector6::zeros();
            self.safe_since[arm as usize] = None;
        }
        l.alive = alive;
    }

    fn check_state(&self, state: &ArmState) -> Result<(), StateRejected> {
        let arm = state.arm;
        let Some(&dof) = self.config.dofs.get(arm as usize) else {
            return Err(StateRejected::UnknownArm(arm));
        };
        state
            .validate(dof)
            .map_err(|error| StateRejected::Malformed { arm, error })?;
        if let Some(held) = &self.latest[arm as usize] {
            if state.seq <= held.seq {
                return Err(StateRejected::OutOfOrder {
                    arm,
                    last: held.seq,
                    got: state.seq,
                });
            }
        }
        Ok(())
    }

    /// One control cycle at `now_ns` (coordinator clock) on the latest states.
    pub fn step(&mut self, now_ns: u64) -> Result<&[ArmCommand], StepError> {
        let t = &self.config.timing;
        let mut all_fresh = true;
        for (i, s) in self.latest.iter().enumerate() {
            let Some(s) = s else {
                if self.mode == CellMode::Starting {
                    return Err(StepError::Waiting(i as u16));
                }
                // A restarted agent has not reported yet: hold on its last input.
                all_fresh = false;
                continue;
            };
            if s.health.singular {
                return Err(StepError::Singular(i as u16));
            }
            let link = &mut self.links[i];
            link.age_ns = link.age_at(now_ns);
            // An arm in its local safe mode holds its pose: if the others went on
            // with the task they would fight it (a soak without this rule crushed
            // the object with 1 kN). An emergency stop holds the cell at once; a
            // missed deadline only once the agent has not resumed within the grace.
            let safe_too_long = self.safe_since[i].is_some_and(|since| {
                s.health.estopped || now_ns.saturating_sub(since) > t.safe_grace_ns
            });
            all_fresh &= link.alive && link.age_ns <= t.stale_after_ns && !safe_too_long;
            let input = &mut self.inputs[i];
            input.pose = pose_of(s);
            input.twist = Vector6::from_column_slice(&s.twist);
            input.lambda = Matrix6::from_row_slice(&s.lambda);
            input.mu = Vector6::from_column_slice(&s.mu);
            input.wrench = Vector6::from_column_slice(&s.wrench);
            if t.predict || link.age_ns > t.extrapolate_after_ns {
                // Move the old pose along its twist over its age (bounded); with
                // prediction, also along the acceleration last commanded to the arm
                // (the decoupled model: the arm does what it was told), and the twist
                // with it.
                let dt = link.age_ns.min(t.max_extrapolation_ns) as f64 * 1e-9;
                let acc = if t.predict && self.mode != CellMode::Starting {
                    self.controller.accelerations()[i]
                } else {
                    Vector6::zeros()
                };
                let v = input.twist.fixed_rows::<3>(0).into_owned();
                let w = input.twist.fixed_rows::<3>(3).into_owned();
                let dv = acc.fixed_rows::<3>(0).into_owned();
                let dw = acc.fixed_rows::<3>(3).into_owned();
                input.pose = Isometry3::from_parts(
                    Translation3::from(input.pose.translation.vector + (v + dv * (dt / 2.0)) * dt),
                    UnitQuaternion::from_scaled_axis((w + dw * (dt / 2.0)) * dt)
                        * input.pose.rotation,
                );
                input.twist += acc * dt;
                if t.predict {
                    input.wrench += self.wrench_rate[i] * dt;
                }
            }
        }
        let dt = self.last_step_ns.map_or(0, |l| now_ns.saturating_sub(l));
        self.last_step_ns = Some(now_ns);
        if self.mode == CellMode::Running {
            self.task_time_ns += dt;
        }
        self.transition(now_ns, all_fresh);
        self.fill_reference(now_ns);
        self.controller.step(&self.inputs, &self.reference)?;
        let state = self.controller.state();
        for ((e, h), hd) in self
            .force_errors
            .iter_mut()
            .zip(state.h_r_object())
            .zip(&self.reference.internal)
        {
            *e = (h - hd).fixed_rows::<3>(0).norm();
        }
        self.watch_envelope(now_ns);
        self.seq += 1;
        let mode = match self.mode {
            CellMode::Holding => CommandMode::Hold,
            CellMode::Tripped => CommandMode::Stop,
            _ => CommandMode::Run,
        };
        let d = self.controller.commands();
        for (i, c) in self.commands.iter_mut().enumerate() {
            let Some(s) = self.latest[i].as_ref() else {
                continue;
            };
            answer(c, s, self.seq, now_ns, self.config.command_validity_ns);
            c.d = if mode == CommandMode::Stop {
                [0.0; 6]
            } else {
                d[i].into()
            };
            c.mode = mode;
        }
        if mode != CommandMode::Stop {
            self.blend_commands(now_ns);
        }
        Ok(&self.commands)
    }

    /// Trips the cell (latched) once its errors or torques have left the healthy
    /// envelope for long enough; only while the cell runs the task. A hold has its
    /// own rules (it is entered because some arm is stale, gone or safe, and its
    /// errors are made of that arm's last, extrapolated state): watching it could
    /// latch a cell that was about to rejoin a restarted agent.
    fn watch_envelope(&mut self, now_ns: u64) {
        let Some(monitor) = self.trip.as_mut() else {
            return;
        };
        if self.mode != CellMode::Running {
            monitor.pause();
            return;
        }
        for (sat, s) in self.saturated.iter_mut().zip(&self.latest) {
            *sat = s.as_ref().is_some_and(|s| s.health.saturated_joints > 0);
        }
        let envelope = Envelope {
            internal_force_errors: &self.force_errors,
            position_error_m: self.controller.absolute_error().fixed_rows::<3>(0).norm(),
            saturated: &self.saturated,
        };
        if monitor.check(now_ns, envelope).is_some() {
            self.mode = CellMode::Tripped;
        }
    }

    /// Per pair, the last step's internal force error ‖ᵃf_r − ᵃf_rd‖, N.
    pub fn internal_force_errors(&self) -> &[f64] {
        &self.force_errors
    }

    /// Why the cell tripped and when (coordinator clock, ns), if it did.
    pub fn trip(&self) -> Option<(u64, TripReason)> {
        self.trip.as_ref().and_then(TripMonitor::tripped)
    }

    /// Commands that tell every arm the coordinator is leaving ([`CommandMode::Stop`]):
    /// each answers the arm's latest state, so an agent accepts it within the usual
    /// validity. Arms that never reported get none.
    pub fn stop_commands(&mut self, now_ns: u64) -> Vec<ArmCommand> {
        self.seq += 1;
        let mut out = Vec::with_capacity(self.commands.len());
        for (c, s) in self.commands.iter().zip(&self.latest) {
            let Some(s) = s else { continue };
            let mut c = c.clone();
            answer(&mut c, s, self.seq, now_ns, self.config.command_validity_ns);
            c.d = [0.0; 6];
            c.mode = CommandMode::Stop;
            out.push(c);
        }
        out
    }

    /// Bumpless transfer out of a hold: the arm that came back reports a pose and a
    /// wrench the hold had only extrapolated, and the live arms' commands would step
    /// with that news. For `command_blend_s` the commands blend (minimum-jerk) from
    /// the last ones of the hold to the control law's.
    fn blend_commands(&mut self, now_ns: u64) {
        let blend = self.config.timing.command_blend_s;
        if self.mode == CellMode::Holding || blend <= 0.0 {
            // Only an arm that reported during the hold has a hold command to blend
            // from; one that (re)joined starts from the control law's.
            for ((h, c), (v, s)) in self
                .held_commands
                .iter_mut()
                .zip(&self.commands)
                .zip(self.held_valid.iter_mut().zip(&self.latest))
            {
                *h = c.d;
                *v = s.is_some();
            }
            return;
        }
        let Some(since) = self.command_blend_since else {
            return;
        };
        let x = now_ns.saturating_sub(since) as f64 * 1e-9 / blend;
        if x >= 1.0 {
            self.command_blend_since = None;
            return;
        }
        let s = min_jerk(x, blend).0;
        for ((c, h), valid) in self
            .commands
            .iter_mut()
            .zip(&self.held_commands)
            .zip(&self.held_valid)
        {
            if !valid {
                continue;
            }
            for (d, from) in c.d.iter_mut().zip(h) {
                *d = from + (*d - from) * s;
            }
        }
    }

    /// Mode changes: start, hold when an arm is stale or gone, resync when all are back.
    fn transition(&mut self, now_ns: u64, all_fresh: bool) {
        match (self.mode, all_fresh) {
            (CellMode::Starting, _) => {
                self.mode = CellMode::Running;
                if self.away_from_task_start() {
                    // A coordinator (re)started on a cell that holds its object away
                    // from where the task begins (after a crash): the reference starts
                    // at the measured pose and blends onto the task, as after a hold.
                    let s = self
                        .config
                        .internal_blend_s
                        .max(self.config.timing.resync_blend_s);
                    self.start_blend(now_ns, s, true);
                } else if self.config.internal_blend_s > 0.0 {
                    self.start_blend(now_ns, self.config.internal_blend_s, false);
                }
            }
            (CellMode::Running, false) => {
                self.controller.state_mut().update(&self.inputs);
                self.hold = Some(Hold {
                    pose: *self.controller.state().absolute_pose(),
                    internal_from: self.reference.internal.clone(),
                    since_ns: now_ns,
                });
                self.blend = None;
                self.holds += 1;
                self.mode = CellMode::Holding;
            }
            (CellMode::Holding, true) => {
                self.mode = CellMode::Running;
                self.hold = None;
                self.command_blend_since = Some(now_ns);
                self.start_blend(now_ns, self.config.timing.resync_blend_s, true);
            }
            _ => {}
        }
    }

    /// Whether the measured absolute pose is more than 5 mm or 0.05 rad from the
    /// task's pose at its start.
    fn away_from_task_start(&mut self) -> bool {
        self.controller.state_mut().update(&self.inputs);
        let mut task = self.reference.clone();
        self.trajectory.sample_into(self.task_time(), &mut task);
        let abs = self.controller.state().absolute_pose();
        let dp = (abs.translation.vector - task.position).norm();
        let dr = (abs.rotation * task.orientation.inverse()).angle();
        dp > 5e-3 || dr > 0.05
    }

    /// Offsets that make the reference start at the measured pose and internal wrench.
    fn start_blend(&mut self, now_ns: u64, duration_s: f64, pose_too: bool) {
        self.controller.state_mut().update(&self.inputs);
        let mut task = self.reference.clone();
        self.trajectory.sample_into(self.task_time(), &mut task);
        self.internal
            .sample_into(self.task_time(), &mut task.internal);
        let state = self.controller.state();
        let abs = state.absolute_pose();
        let pose = if pose_too {
            let dp = abs.translation.vector - task.position;
            let dr = (abs.rotation * task.orientation.inverse()).scaled_axis();
            Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
        } else {
            Vector6::zeros()
        };
        let internal = state
            .h_r_object()
            .iter()
            .zip(&task.internal)
            .map(|(m, d)| m - d)
            .collect();
        self.blend = (duration_s > 0.0).then_some(Blend {
            since_ns: now_ns,
            duration_s,
            pose,
            internal,
        });
    }

    /// The reference for this step: the task (plus fading offsets), or the hold.
    fn fill_reference(&mut self, now_ns: u64) {
        if let Some(h) = &self.hold {
            let r = &mut self.reference;
            r.position = h.pose.translation.vector;
            r.orientation = h.pose.rotation;
            r.twist = Vector6::zeros();
            r.acceleration = Vector6::zeros();
            let ramp = self.config.timing.hold_ramp_s;
            let x = if ramp > 0.0 {
                now_ns.saturating_sub(h.since_ns) as f64 * 1e-9 / ramp
            } else {
                1.0
            };
            let s = min_jerk(x, ramp.max(1e-9)).0;
            let target = self.config.hold_internal_fraction;
            for (o, from) in r.internal.iter_mut().zip(&h.internal_from) {
                *o = from * (1.0 + (target - 1.0) * s);
            }
            return;
        }
        self.trajectory
            .sample_into(self.task_time(), &mut self.reference);
        self.internal
            .sample_into(self.task_time(), &mut self.reference.internal);
        if let Some(b) = &self.blend {
            let elapsed = now_ns.saturating_sub(b.since_ns) as f64 * 1e-9;
            if elapsed >= b.duration_s {
                self.blend = None;
                return;
            }
            let (s, sd, sdd) = min_jerk(elapsed / b.duration_s, b.duration_s);
            let (fade, fade_d, fade_dd) = (1.0 - s, -sd, -sdd);
            let r = &mut self.reference;
            let dp = b.pose.fixed_rows::<3>(0).into_owned();
            let dr = b.pose.fixed_rows::<3>(3).into_owned();
            r.position += dp * fade;
            r.orientation = UnitQuaternion::from_scaled_axis(dr * fade) * r.orientation;
            r.twist += b.pose * fade_d;
            r.acceleration += b.pose * fade_dd;
            for (h, o) in r.internal.iter_mut().zip(&b.internal) {
                *h += o * fade;
            }
        }
    }

    /// The cell's status at `now_ns` (for publishing and recording; it allocates).
    pub fn status(&self, now_ns: u64) -> CoordinatorStatus {
        let pose = |p: &Isometry3<f64>| {
            let q = p.rotation.coords;
            Pose {
                position: p.translation.vector.into(),
                orientation: [q[3], q[0], q[1], q[2]],
            }
        };
        let ctl = &self.controller;
        let r = &self.reference;
        let blocks = |v: &[Vector6<f64>]| v.iter().map(|b| (*b).into()).collect();
        CoordinatorStatus {
            version: PROTOCOL_VERSION,
            time_ns: now_ns,
            task_time: self.task_time(),
            mode: match self.mode {
                CellMode::Starting => CellModeWire::Starting,
                CellMode::Running => CellModeWire::Running,
                CellMode::Holding => CellModeWire::Holding,
                CellMode::Tripped => CellModeWire::Tripped,
            },
            trip: self.trip().map(|(_, r)| r.to_string()),
            holds: self.holds,
            links: self
                .links
                .iter()
                .map(|l| LinkStatus {
                    age_ns: l.age_at(now_ns),
                    rtt_ns: l.rtt_ns.unwrap_or(-1.0),
                    alive: l.alive,
                })
                .collect(),
            absolute_pose: pose(ctl.state().absolute_pose()),
            reference_pose: pose(&Isometry3::from_parts(r.position.into(), r.orientation)),
            e_a: (*ctl.absolute_error()).into(),
            v_a: (*ctl.state().v_a()).into(),
            y: blocks(ctl.state().y()),
            h_r_object: blocks(ctl.state().h_r_object()),
            h_r_desired: blocks(&r.internal),
            alpha: blocks(ctl.alpha()),
            traffic: Default::default(),
        }
    }

    /// The cell's mode.
    pub fn mode(&self) -> CellMode {
        self.mode
    }
    /// Per-arm link timing (age, round trip, liveliness) as of the last step.
    pub fn links(&self) -> &[ArmLink] {
        &self.links
    }
    /// Holds entered so far.
    pub fn holds(&self) -> u64 {
        self.holds
    }

    /// The commands of the last successful step.
    pub fn commands(&self) -> &[ArmCommand] {
        &self.commands
    }
    /// Task time of the last step (it stops during holds), s.
    pub fn task_time(&self) -> f64 {
        self.task_time_ns as f64 * 1e-9
    }
    /// The reference of the last step.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
    /// The control law (its cooperative state, α, e_a).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    /// The latest accepted state of every arm.
    pub fn latest_states(&self) -> &[Option<ArmState>] {
        &self.latest
    }
    /// States refused so far.
    pub fn rejected_states(&self) -> u64 {
        self.rejected_states
    }
    /// The configuration.
    pub fn config(&self) -> &CoordinatorConfig {
        &self.config
    }
}
