//! The supervision of the cell: its mode (starting, running, holding, tripped), the
//! task clock that stops during holds, the reference of every step (the task, a
//! frozen hold, or the task with fading offsets after a start or a resync), the
//! bumpless transfer of the commands out of a hold, and the trip. Plain data and
//! arithmetic; the coordinator core calls it once per step.
//!
//! Modes (`docs/protocol.md`, coordinator rules 4, 5 and 7):
//! - `starting` → `running` at the first step with every arm's state; a coordinator
//!   started on a cell away from the task's start blends from the measured pose.
//! - `running` → `holding` when some arm is not fit (stale, gone, safe too long): the
//!   reference freezes at the measured absolute pose, the desired internal wrench
//!   ramps to `hold_internal_fraction` of its value, the task clock stops.
//! - `holding` → `running` when every arm is fit again: the reference starts at the
//!   measured pose and internal wrench and blends back onto the task; the commands
//!   blend from the hold's last ones.
//! - `running` → `tripped` (latched) when the envelope is left for long enough.

use arm_dynamics::min_jerk;
use coop_protocol::{ArmCommand, CellMode, CommandMode};
use nalgebra::{Isometry3, UnitQuaternion, Vector6};

use crate::core::timing::TimingConfig;
use crate::core::trip::{Envelope, TripConfig, TripMonitor, TripReason};
use crate::law::control_law::{Controller, Reference};
use crate::law::cooperative_state::CooperativeState;
use crate::law::trajectory::{InternalSchedule, Trajectory};

/// What the supervision is configured with.
#[derive(Debug, Clone)]
pub struct SupervisorConfig {
    /// Timing of holds and blends.
    pub timing: TimingConfig,
    /// Bumpless start of the internal wrench over this many seconds (0 = off).
    pub internal_blend_s: f64,
    /// In a hold the desired internal wrench ramps to this fraction of its value.
    pub hold_internal_fraction: f64,
    /// The envelope past which the cell trips; None: never.
    pub trip: Option<TripConfig>,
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

/// The cell's supervision.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    trajectory: Trajectory,
    internal: InternalSchedule,
    mode: CellMode,
    reference: Reference,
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
    trip: Option<TripMonitor>,
    /// Per pair, the last step's internal force error ‖ᵃf_r − ᵃf_rd‖ (no allocation
    /// per cycle).
    force_errors: Vec<f64>,
    /// Per arm, whether its latest state reports saturated torques.
    saturated: Vec<bool>,
    /// The trip monitor watches (see [`Supervisor::set_watching`]).
    watching: bool,
    /// A stop that needs no trip envelope (the clearance monitor's), latched.
    stopped: Option<(u64, TripReason)>,
    /// The fraction of the reference's speed the clearance monitor allows.
    speed: f64,
}

impl Supervisor {
    /// The supervision of `k` arms running `trajectory` and `internal`.
    pub fn new(
        k: usize,
        config: SupervisorConfig,
        trajectory: Trajectory,
        internal: InternalSchedule,
    ) -> Self {
        Self {
            trip: config.trip.map(TripMonitor::new),
            config,
            trajectory,
            internal,
            mode: CellMode::Starting,
            reference: Reference::hold(&Isometry3::identity(), vec![Vector6::zeros(); k - 1]),
            task_time_ns: 0,
            last_step_ns: None,
            hold: None,
            blend: None,
            command_blend_since: None,
            held_commands: vec![[0.0; 6]; k],
            held_valid: vec![false; k],
            holds: 0,
            force_errors: vec![0.0; k - 1],
            saturated: vec![false; k],
            watching: true,
            stopped: None,
            speed: 1.0,
        }
    }

    /// The cell's mode.
    pub fn mode(&self) -> CellMode {
        self.mode
    }
    /// The reference of the last step.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
    /// Task time of the last step (it stops during holds), s.
    pub fn task_time(&self) -> f64 {
        self.task_time_ns as f64 * 1e-9
    }
    /// How long the reference blends back onto the task after a hold, s.
    pub fn resync_blend_s(&self) -> f64 {
        self.config.timing.resync_blend_s
    }
    /// Holds entered so far.
    pub fn holds(&self) -> u64 {
        self.holds
    }
    /// Per pair, the last step's internal force error ‖ᵃf_r − ᵃf_rd‖, N.
    pub fn internal_force_errors(&self) -> &[f64] {
        &self.force_errors
    }
    /// Why the cell tripped and when (ns), if it did.
    pub fn trip(&self) -> Option<(u64, TripReason)> {
        self.trip
            .as_ref()
            .and_then(TripMonitor::tripped)
            .or_else(|| self.stopped.clone())
    }

    /// Stops the cell now for `reason` (latched), whatever its trip envelope: the
    /// clearance monitor's stop. Every command is a stop from this step on.
    pub fn stop_now(&mut self, now_ns: u64, reason: TripReason) {
        if self.mode == CellMode::Tripped {
            return;
        }
        self.stopped = Some((now_ns, reason));
        self.mode = CellMode::Tripped;
    }

    /// The fraction `speed` (0–1) of the reference's speed from the next step on:
    /// task time advances that much slower, the reference's twist and acceleration
    /// are scaled by `speed` and `speed²` (the clearance monitor's slow-down).
    pub fn set_speed(&mut self, speed: f64) {
        self.speed = if speed.is_finite() {
            speed.clamp(0.0, 1.0)
        } else {
            0.0
        };
    }

    /// The fraction of the reference's speed in effect.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// A new program (a task phase): the reference follows `trajectory` and
    /// `internal` from task time 0. With `blend_s` > 0 the desired internal wrench
    /// starts at the measured one (`estimate`: the evaluation's) and blends into the
    /// program's (bumpless).
    pub fn set_program(
        &mut self,
        now_ns: u64,
        program: (Trajectory, InternalSchedule),
        blend_s: f64,
        estimate: &CooperativeState,
    ) {
        (self.trajectory, self.internal) = program;
        self.task_time_ns = 0;
        self.blend = None;
        if blend_s > 0.0 {
            self.start_blend(now_ns, blend_s, (false, true), estimate);
        }
        self.fill_reference(now_ns);
    }

    /// Whether the trip monitor watches the cooperative envelope (only while the arms
    /// hold the object together: the absolute and internal errors of arms that move
    /// on their own mean nothing).
    pub fn set_watching(&mut self, watching: bool) {
        self.watching = watching;
    }

    /// Whether the cell is coming back from a hold or a restart: the reference blends
    /// from the measured pose onto the task, or the commands from the hold's. The
    /// errors then are the recovery's, not a steady disturbance's: the integral
    /// action does not integrate them.
    pub fn resyncing(&self) -> bool {
        self.command_blend_since.is_some()
            || self
                .blend
                .as_ref()
                .is_some_and(|b| b.pose != Vector6::zeros())
    }

    /// The arm's agent restarted: it has no hold command to blend from.
    pub fn forget(&mut self, arm: usize) {
        self.held_valid[arm] = false;
    }

    /// The first half of a step at `now_ns`: the task clock, the mode's transition
    /// (`all_fit`: every arm lets the cell run) and this step's reference, from the
    /// step's object estimate (updated by the core from this step's inputs).
    pub fn begin_step(
        &mut self,
        now_ns: u64,
        all_fit: bool,
        estimate: &CooperativeState,
    ) -> &Reference {
        let dt = self.last_step_ns.map_or(0, |l| now_ns.saturating_sub(l));
        self.last_step_ns = Some(now_ns);
        if self.mode == CellMode::Running {
            self.task_time_ns += (dt as f64 * self.speed).round() as u64;
        }
        self.transition(now_ns, all_fit, estimate);
        self.fill_reference(now_ns);
        &self.reference
    }

    /// The second half, after the control law ran: the internal force errors and the
    /// trip (`saturated(i)`: arm i's latest state reports clamped torques).
    pub fn end_step(
        &mut self,
        now_ns: u64,
        controller: &Controller,
        saturated: impl Fn(usize) -> bool,
    ) {
        for ((e, h), hd) in self
            .force_errors
            .iter_mut()
            .zip(controller.state().h_r_object())
            .zip(&self.reference.internal)
        {
            *e = (h - hd).fixed_rows::<3>(0).norm();
        }
        self.watch_envelope(now_ns, controller, saturated);
    }

    /// What every command of this step asks of the arms.
    pub fn command_mode(&self) -> CommandMode {
        match self.mode {
            CellMode::Holding => CommandMode::Hold,
            CellMode::Tripped => CommandMode::Stop,
            _ => CommandMode::Run,
        }
    }

    /// Trips the cell (latched) once its errors or torques have left the healthy
    /// envelope for long enough; only while the cell runs the task. A hold has its
    /// own rules (it is entered because some arm is stale, gone or safe, and its
    /// errors are made of that arm's last, extrapolated state): watching it could
    /// latch a cell that was about to rejoin a restarted agent.
    fn watch_envelope(
        &mut self,
        now_ns: u64,
        controller: &Controller,
        saturated: impl Fn(usize) -> bool,
    ) {
        let Some(monitor) = self.trip.as_mut() else {
            return;
        };
        if self.mode != CellMode::Running || !self.watching {
            monitor.pause();
            return;
        }
        for (i, sat) in self.saturated.iter_mut().enumerate() {
            *sat = saturated(i);
        }
        let envelope = Envelope {
            internal_force_errors: &self.force_errors,
            position_error_m: controller.absolute_error().fixed_rows::<3>(0).norm(),
            saturated: &self.saturated,
        };
        if monitor.check(now_ns, envelope).is_some() {
            self.mode = CellMode::Tripped;
        }
    }

    /// Trips the cell now for `reason` (latched), if it has a trip envelope and runs
    /// the task (the gain schedule's verdict that no gains fit the measured delay).
    pub fn trip_now(&mut self, now_ns: u64, reason: TripReason) {
        if let Some(monitor) = self.trip.as_mut()
            && self.mode == CellMode::Running
            && self.watching
        {
            monitor.trip_now(now_ns, reason);
            self.mode = CellMode::Tripped;
        }
    }

    /// Bumpless transfer out of a hold: the arm that came back reports a pose and a
    /// wrench the hold had only extrapolated, and the live arms' commands would step
    /// with that news. For `command_blend_s` the commands blend (minimum-jerk) from
    /// the last ones of the hold to the control law's. `reported(i)`: arm i has a
    /// state (only such an arm got a command in the hold); `issued(i)`: arm i's
    /// command was just computed (the others keep theirs, blended already).
    pub fn blend_commands(
        &mut self,
        now_ns: u64,
        commands: &mut [ArmCommand],
        reported: impl Fn(usize) -> bool,
        issued: impl Fn(usize) -> bool,
    ) {
        let blend = self.config.timing.command_blend_s;
        if self.mode == CellMode::Holding || blend <= 0.0 {
            // Only an arm that reported during the hold has a hold command to blend
            // from; one that (re)joined starts from the control law's.
            for (i, (h, c)) in self
                .held_commands
                .iter_mut()
                .zip(commands.iter())
                .enumerate()
            {
                if issued(i) {
                    *h = c.d;
                }
                if issued(i) || !reported(i) {
                    self.held_valid[i] = reported(i);
                }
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
        for (i, ((c, h), valid)) in commands
            .iter_mut()
            .zip(&self.held_commands)
            .zip(&self.held_valid)
            .enumerate()
        {
            if !valid || !issued(i) {
                continue;
            }
            for (d, from) in c.d.iter_mut().zip(h) {
                *d = from + (*d - from) * s;
            }
        }
    }

    /// Mode changes: start, hold when an arm is not fit, resync when all are back.
    fn transition(&mut self, now_ns: u64, all_fit: bool, estimate: &CooperativeState) {
        match (self.mode, all_fit) {
            (CellMode::Starting, _) => {
                self.mode = CellMode::Running;
                if self.away_from_task_start(estimate) {
                    // A coordinator (re)started on a cell that holds its object away
                    // from where the task begins (after a crash): the reference starts
                    // at the measured pose and blends onto the task, as after a hold.
                    let s = self
                        .config
                        .internal_blend_s
                        .max(self.config.timing.resync_blend_s);
                    self.start_blend(now_ns, s, (true, true), estimate);
                } else if self.config.internal_blend_s > 0.0 {
                    let s = self.config.internal_blend_s;
                    self.start_blend(now_ns, s, (false, true), estimate);
                }
            }
            (CellMode::Running, false) => {
                self.hold = Some(Hold {
                    pose: *estimate.absolute_pose(),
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
                let s = self.config.timing.resync_blend_s;
                self.start_blend(now_ns, s, (true, true), estimate);
            }
            _ => {}
        }
    }

    /// The object's estimate moved without the object (an arm's base was corrected):
    /// a hold re-freezes at the new estimate; otherwise the reference starts there
    /// and blends back onto the task over `resync_blend_s`, the internal wrench
    /// untouched.
    pub fn re_anchor(&mut self, now_ns: u64, estimate: &CooperativeState) {
        match (&mut self.hold, self.mode) {
            (Some(h), _) => h.pose = *estimate.absolute_pose(),
            (None, CellMode::Running) => {
                let s = self.config.timing.resync_blend_s;
                self.start_blend(now_ns, s, (true, false), estimate);
            }
            _ => {}
        }
    }

    /// Whether the measured absolute pose is more than 5 mm or 0.05 rad from the
    /// task's pose at its start.
    fn away_from_task_start(&self, estimate: &CooperativeState) -> bool {
        let mut task = self.reference.clone();
        self.trajectory.sample_into(self.task_time(), &mut task);
        let abs = estimate.absolute_pose();
        let dp = (abs.translation.vector - task.position).norm();
        let dr = (abs.rotation * task.orientation.inverse()).angle();
        dp > 5e-3 || dr > 0.05
    }

    /// Offsets that make the reference start at the measured pose (`pose_too`) and
    /// internal wrench (`internal_too`).
    fn start_blend(
        &mut self,
        now_ns: u64,
        duration_s: f64,
        (pose_too, internal_too): (bool, bool),
        state: &CooperativeState,
    ) {
        let mut task = self.reference.clone();
        self.trajectory.sample_into(self.task_time(), &mut task);
        self.internal
            .sample_into(self.task_time(), &mut task.internal);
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
            .map(|(m, d)| {
                if internal_too {
                    m - d
                } else {
                    Vector6::zeros()
                }
            })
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
        if self.speed < 1.0 {
            self.reference.twist *= self.speed;
            self.reference.acceleration *= self.speed * self.speed;
        }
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
}
