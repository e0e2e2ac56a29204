//! Run metrics (`metrics.json`) and the per-cycle trace behind `report.png`.

use coordinator::CoordinatorCore;
use serde::Serialize;

use crate::world::World;

/// What `sim run` reports. Errors are taken after the scenario's settle time; the
/// peak torque ratio over the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Metrics {
    /// RMS of |p_ad − p_a| (controlled absolute position), m.
    pub absolute_position_rms_m: f64,
    /// Max of |p_ad − p_a|, m.
    pub absolute_position_max_m: f64,
    /// RMS of the angle between R_a and R_ad, rad.
    pub absolute_orientation_rms_rad: f64,
    /// Max of that angle, rad.
    pub absolute_orientation_max_rad: f64,
    /// RMS of |p_ad − p_object| with the object's true pose from the world, m.
    pub object_position_rms_m: f64,
    /// RMS of the angle between the object's true attitude and R_ad, rad.
    pub object_orientation_rms_rad: f64,
    /// Standard deviation over time of the object's true position error in the
    /// object's frame, m: what the tracking does, without the grasps' static sag
    /// that dominates `object_position_rms_m` — and without the controller's own
    /// estimate (`absolute_position_*`), which moves with how it is formed.
    #[serde(default)]
    pub object_tracking_std_m: f64,
    /// RMS over time of the internal force error, all pairs (‖ᵃf_r − ᵃf_rd‖), N.
    pub internal_force_rms_n: f64,
    /// Max over time and pairs of the internal force error, N.
    pub internal_force_max_n: f64,
    /// RMS over time of the *true* internal force error (from the grasps' real
    /// wrenches, not the sensors'), N: what the object feels. In-process runs only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub internal_force_true_rms_n: Option<f64>,
    /// Median over time of |p_ad − p_a|, m: what the loop does most of the time, which
    /// a few stalled cycles of a busy host barely move (the RMS and max show those).
    #[serde(default)]
    pub absolute_position_p50_m: f64,
    /// Median over time of the internal force error (worst pair each cycle), N.
    #[serde(default)]
    pub internal_force_p50_n: f64,
    /// RMS over time of the internal moment error, all pairs, N·m.
    pub internal_moment_rms_nm: f64,
    /// max |τ| / limit over arms, joints and the whole run.
    pub peak_torque_ratio: f64,
    /// Control cycles run.
    pub cycles: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s (the only field that differs between identical runs).
    pub wall_time_s: f64,
    /// Why the coordinator tripped the cell (every arm stopped), if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trip: Option<String>,
    /// The tasks of a service run, in the order they ended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<TaskMetrics>,
    /// Tasks accepted that had not ended when the run stopped (its duration ran out,
    /// or Ctrl-C), running or queued, by id.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub interrupted_tasks: Vec<u64>,
    /// The world's clearance (`docs/safety.md`): the smallest distance of any checked
    /// pair of the collision model and the collisions, from the truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance: Option<crate::truth_clearance::ClearanceMetrics>,
    /// The calibrations the run's tasks made, each against the world's truth
    /// (`docs/calibration.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<crate::calibration_truth::CalibrationMetrics>,
}

/// How one task of a service run ended.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TaskMetrics {
    /// Its id.
    pub id: u64,
    /// `done`, `refused`, `cancelled` or `aborted`.
    pub outcome: coop_protocol::task::TaskOutcome,
    /// Why, when not done: the same map as `TaskEnded`'s `reason` (`check`, `phase`,
    /// `waypoint`, `arm`, `detail`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<coop_protocol::task::Refusal>,
    /// When it ended, s.
    pub ended_s: f64,
    /// A task that placed the object: |p − p_place| of the object's true pose after
    /// the release against the commanded place pose, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place_position_error_m: Option<f64>,
    /// The angle between its true attitude and the commanded one, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place_orientation_error_rad: Option<f64>,
    /// How far the released object moved (truth) after the task ended, until the next
    /// task started or the run ended, m: 0 for a box that stays where it was put.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moved_after_m: Option<f64>,
    /// The coordinator's own estimate of that error (`TaskEnded`'s `place_error`),
    /// from the tools before they opened: what a client without the truth learns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimated_place_error: Option<coop_protocol::task::PlaceError>,
    /// While this task carried the object together (after the settle time), the
    /// absolute position error's RMS, the coordinator's estimate against its
    /// reference (the run's `absolute_position_rms_m`, this task's cycles only), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absolute_position_rms_m: Option<f64>,
    /// The same cycles' true internal force RMS (the run's
    /// `internal_force_true_rms_n`, this task's cycles only), N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub internal_force_true_rms_n: Option<f64>,
    /// The phases it went through, in order, with how long each took (from the
    /// status the run watched: 10 ms resolution in `sim launch`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseTime>,
}

/// One phase of a task and its time.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct PhaseTime {
    /// The phase (`approach`, `grasp`, `carry`, `place`, `release`, …).
    pub phase: coop_protocol::task::Phase,
    /// When the run's trace first showed the task in it, s.
    pub started_s: f64,
    /// Until the trace showed the next phase (or the task ended), s.
    pub duration_s: f64,
}

/// How far a released object may move after its task ended and still count as left
/// where it was placed, m (the truth's; the box settling into the table's contact is
/// a few µm).
pub const LEFT_AT_REST_M: f64 = 1e-3;

impl TaskMetrics {
    /// The task did its work: `done`, and a placed object stayed where it was put
    /// (the truth says so; the coordinator cannot see the object once it let go).
    pub fn succeeded(&self) -> bool {
        self.outcome == coop_protocol::task::TaskOutcome::Done
            && self.moved_after_m.is_none_or(|m| m <= LEFT_AT_REST_M)
    }
}

/// The tasks of a service run as the simulator sees them, for `sim run` and
/// `sim launch` alike: how each ended against the world's truth, which were
/// accepted, and how far a placed object moves after its release.
#[derive(Debug, Clone, Default)]
pub struct TaskLog {
    /// The tasks that ended, in order.
    pub ended: Vec<TaskMetrics>,
    /// The last placed task (index into `ended`) and the object's true pose as it
    /// ended, while the object is left alone.
    resting: Option<(usize, nalgebra::Isometry3<f64>)>,
}

/// A task that ended, as its record or its `TaskEnded` tells it.
pub struct Ended<'a> {
    /// Its id.
    pub id: u64,
    /// How it ended.
    pub outcome: coop_protocol::task::TaskOutcome,
    /// Why, when not done.
    pub reason: Option<&'a coop_protocol::task::Refusal>,
    /// When, s.
    pub at_s: f64,
    /// The pose it was to place the object at.
    pub place: Option<nalgebra::Isometry3<f64>>,
    /// The coordinator's estimate of the placement error.
    pub estimate: Option<coop_protocol::task::PlaceError>,
}

impl TaskLog {
    /// Task `e` ended with the object truly at `truth` (None: not known yet).
    pub fn ended(&mut self, e: Ended<'_>, truth: Option<&nalgebra::Isometry3<f64>>) {
        let done = e.outcome == coop_protocol::task::TaskOutcome::Done;
        let placed = e.place.filter(|_| done);
        let errors = placed
            .zip(truth)
            .map(|(p, o)| coop_protocol::task::PlaceError::of(&p, o));
        if let (Some(_), Some(o)) = (placed, truth) {
            self.resting = Some((self.ended.len(), *o));
        }
        self.ended.push(TaskMetrics {
            id: e.id,
            outcome: e.outcome,
            reason: e.reason.cloned(),
            ended_s: e.at_s,
            place_position_error_m: errors.map(|x| x.position),
            place_orientation_error_rad: errors.map(|x| x.angle),
            moved_after_m: placed.map(|_| 0.0),
            estimated_place_error: e.estimate,
            absolute_position_rms_m: None,
            internal_force_true_rms_n: None,
            phases: Vec::new(),
        });
    }

    /// The object truly at `truth` now; `busy`: a task runs (the object is no longer
    /// left alone).
    pub fn observe(&mut self, truth: &nalgebra::Isometry3<f64>, busy: bool) {
        let Some((k, rest)) = self.resting else {
            return;
        };
        if busy {
            self.resting = None;
            return;
        }
        let moved = (truth.translation.vector - rest.translation.vector).norm();
        let m = self.ended[k].moved_after_m.get_or_insert(0.0);
        *m = m.max(moved);
    }

    /// Of `accepted`, the tasks that have not ended.
    pub fn unfinished(&self, accepted: &[u64]) -> Vec<u64> {
        let ended = |id: &u64| self.ended.iter().any(|t| t.id == *id);
        accepted.iter().copied().filter(|id| !ended(id)).collect()
    }
}

/// One control cycle's numbers for plots. The errors and internal wrenches are NaN
/// outside the cooperative phases (the object is not carried together: they mean
/// nothing); the object's truth, the tools and the grippers are always there.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The run's time, s (simulated time in `sim run`, the launcher's clock in
    /// `sim launch`), increasing through every task.
    pub t: f64,
    /// The service's phase then (`idle` between tasks; `carry` in a scripted run).
    pub phase: coop_protocol::task::Phase,
    /// The running task, if any.
    pub task: Option<u64>,
    /// The object was carried together (the errors are defined).
    pub carried: bool,
    /// Per arm, its tool's distance from its grasp frame on the object (truth), m.
    pub grasp_gap: Vec<f64>,
    /// Per arm, its gripper is closed.
    pub gripper_closed: Vec<bool>,
    /// p_ad − p_a, m.
    pub position_error: [f64; 3],
    /// Orientation error vector e_O (rad).
    pub orientation_error: [f64; 3],
    /// p_ad − p_object (truth), m.
    pub object_error: [f64; 3],
    /// p_ad, m (the path plot's reference).
    pub reference: [f64; 3],
    /// p_object (truth), m (the path plot's travelled path).
    pub object: [f64; 3],
    /// ᵃh_r per pair.
    pub internal: Vec<[f64; 6]>,
    /// ᵃh_rd per pair.
    pub internal_desired: Vec<[f64; 6]>,
    /// max_k |τ_k| / limit_k per arm.
    pub torque_ratio: Vec<f64>,
    /// The smallest distance of any checked pair (truth), m (NaN: not measured).
    pub clearance: f64,
}

/// Accumulates metrics and the trace cycle by cycle.
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    settle: f64,
    /// The coordinator's estimates against its reference: the core's own
    /// arithmetic (`coordinator::Accuracy`), counted on this run's clock.
    estimate: coordinator::Accuracy,
    obj_sq: f64,
    obj_ori_sq: f64,
    /// Sums of the object-frame error and of its squared norm (the std).
    obj_local_sum: nalgebra::Vector3<f64>,
    obj_local_sq: f64,
    /// The true internal force's Σ|f − f_d|² and the cycles that had it (a launch
    /// may miss the truth of a few).
    true_force_sq: Option<(f64, u64)>,
    /// Per task that carried the object: its id, cycles counted, Σ|e_p|² and the
    /// true internal force's Σ|f − f_d|².
    per_task: Vec<(u64, u64, f64, f64)>,
    /// The cooperative state fed the grasps' true wrenches, and its inputs: kept
    /// between cycles (its configuration is the controller's; every update
    /// recomputes it from the inputs).
    truth: Option<coordinator::CooperativeState>,
    truth_inputs: Vec<coordinator::ArmInput>,
    peak_torque: f64,
    cycles: u64,
    /// The world's clearance, when the scenario has a collision model.
    clearance: Option<crate::truth_clearance::TruthClearance>,
    /// The trace, one sample per cycle.
    pub trace: Vec<Sample>,
}

pub use arm_dynamics::torque_ratio;

/// One cycle's numbers, as [`Recorder::observe_values`] takes them.
#[derive(Debug, Clone)]
pub struct CycleValues<'a> {
    /// The run's time, s.
    pub t: f64,
    /// The service's phase.
    pub phase: coop_protocol::task::Phase,
    /// The running task.
    pub task: Option<u64>,
    /// The object is carried together (the errors and internal wrenches count).
    pub carried: bool,
    /// Per arm, tool to grasp frame (truth), m.
    pub grasp_gap: Vec<f64>,
    /// Per arm, gripper closed.
    pub gripper_closed: Vec<bool>,
    /// The absolute frame as the coordinator estimates it.
    pub absolute: &'a nalgebra::Isometry3<f64>,
    /// p_ad.
    pub reference_position: &'a nalgebra::Vector3<f64>,
    /// R_ad.
    pub reference_orientation: &'a nalgebra::UnitQuaternion<f64>,
    /// Orientation error vector e_O (eq. 35).
    pub e_o: [f64; 3],
    /// The object's true pose.
    pub object: &'a nalgebra::Isometry3<f64>,
    /// ᵃh_r per pair.
    pub internal: &'a [nalgebra::Vector6<f64>],
    /// ᵃh_rd per pair.
    pub internal_desired: &'a [nalgebra::Vector6<f64>],
    /// ᵃh_r per pair from the grasps' true wrenches, if known.
    pub internal_true: Option<&'a [nalgebra::Vector6<f64>]>,
    /// max_k |τ_k| / limit_k per arm.
    pub torque_ratio: Vec<f64>,
    /// Per arm, its true joint positions.
    pub joints: Vec<&'a [f64]>,
    /// The object presses on a support (truth).
    pub resting: bool,
}

fn angle_between(a: &nalgebra::UnitQuaternion<f64>, b: &nalgebra::UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

impl Recorder {
    /// A recorder that ignores errors before `settle_time` seconds.
    pub fn new(settle_time: f64) -> Self {
        Self {
            settle: settle_time,
            ..Self::default()
        }
    }

    /// The same recorder, also measuring the world's clearance (`truth`).
    pub fn with_clearance(mut self, truth: Option<crate::truth_clearance::TruthClearance>) -> Self {
        self.clearance = truth;
        self
    }

    /// Observes the cycle that just ran at time `t` s.
    pub fn observe(&mut self, t: f64, coordinator: &CoordinatorCore, world: &World) {
        use coop_protocol::task::Phase;
        // A service's errors count while the object is carried together.
        let phase = coordinator.phase();
        let carried = matches!(phase, Phase::Carry | Phase::Holding);
        let k = world.arms.len();
        let ctl = coordinator.controller();
        let reference = coordinator.reference();
        let e = ctl.absolute_error();
        let abs = ctl.state().absolute_pose();
        let torque_ratio: Vec<f64> = world
            .arms
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let limits = world.arm_dynamics(i).model().effort_limits();
                torque_ratio(&a.tau_command, &limits)
            })
            .collect();
        // The internal wrench the grasps really carry: the same mapping, the world's
        // spring wrenches in place of the sensors'.
        let mut truth = self.truth.take().unwrap_or_else(|| ctl.state().clone());
        let mut inputs = std::mem::take(&mut self.truth_inputs);
        if carried {
            inputs.clear();
            inputs.extend_from_slice(coordinator.arm_inputs());
            for (i, input) in inputs.iter_mut().enumerate() {
                // The grasp's true wrench as the tool feels it (its own frame), turned
                // into the world the controller works in: an arm's base known only
                // relative to arm 0 leaves the whole cell's frame off the world's by
                // arm 0's error, and the true world's axes would read that turn of
                // the squeeze as internal force.
                let r = input.pose.rotation.to_rotation_matrix();
                input.wrench = coordinator::law::cooperative_state::rotate6(
                    r.matrix(),
                    &world.tip_frame_wrench(i),
                );
            }
            truth.update(&inputs);
        }
        self.observe_values(&CycleValues {
            t,
            phase,
            task: coordinator.task_progress().map(|p| p.id),
            carried,
            grasp_gap: (0..k).map(|i| world.grasp_gap(i)).collect(),
            gripper_closed: (0..k).map(|i| world.gripper_closed(i)).collect(),
            absolute: abs,
            reference_position: &reference.position,
            reference_orientation: &reference.orientation,
            e_o: [e[3], e[4], e[5]],
            object: &world.object.pose,
            internal: ctl.state().h_r_object(),
            internal_desired: &reference.internal,
            internal_true: Some(truth.h_r_object()),
            torque_ratio,
            joints: world.arms.iter().map(|a| a.q.as_slice()).collect(),
            resting: world.support_force() > 0.0,
        });
        self.truth = Some(truth);
        self.truth_inputs = inputs;
    }

    /// Observes one cycle's numbers, however they were obtained (the in-process loop,
    /// or status and truth messages in `sim launch`).
    pub fn observe_values(&mut self, v: &CycleValues<'_>) {
        let clearance = match self.clearance.as_mut() {
            Some(c) if v.joints.len() == v.grasp_gap.len() => c.observe(
                v.t,
                &v.joints,
                v.object,
                v.gripper_closed
                    .iter()
                    .copied()
                    .zip(v.grasp_gap.iter().copied()),
                v.resting,
            ),
            _ => f64::NAN,
        };
        if !v.carried {
            let nan3 = [f64::NAN; 3];
            let nan6 = [f64::NAN; 6];
            self.trace.push(Sample {
                t: v.t,
                phase: v.phase,
                task: v.task,
                carried: false,
                grasp_gap: v.grasp_gap.clone(),
                gripper_closed: v.gripper_closed.clone(),
                position_error: nan3,
                orientation_error: nan3,
                object_error: nan3,
                reference: nan3,
                object: v.object.translation.vector.into(),
                internal: vec![nan6; v.internal_desired.len()],
                internal_desired: vec![nan6; v.internal_desired.len()],
                torque_ratio: v.torque_ratio.clone(),
                clearance,
            });
            self.peak_torque = v
                .torque_ratio
                .iter()
                .copied()
                .fold(self.peak_torque, f64::max);
            return;
        }
        self.cycles += 1;
        let e_p = v.reference_position - v.absolute.translation.vector;
        let obj = v.reference_position - v.object.translation.vector;
        let obj_ori = angle_between(&v.object.rotation, v.reference_orientation);
        self.peak_torque = v
            .torque_ratio
            .iter()
            .copied()
            .fold(self.peak_torque, f64::max);
        if v.t >= self.settle {
            self.estimate.observe(
                &e_p,
                (&v.absolute.rotation, v.reference_orientation),
                coordinator::internal_errors(v.internal, v.internal_desired),
            );
            self.obj_sq += obj.norm_squared();
            let local = v.object.rotation.inverse() * obj;
            self.obj_local_sum += local;
            self.obj_local_sq += local.norm_squared();
            self.obj_ori_sq += obj_ori * obj_ori;
            let true_sq = v.internal_true.map(|h_true| {
                h_true
                    .iter()
                    .zip(v.internal_desired)
                    .map(|(h, hd)| (h - hd).fixed_rows::<3>(0).norm_squared())
                    .sum::<f64>()
            });
            if let Some(sq) = true_sq {
                let sum = self.true_force_sq.get_or_insert((0.0, 0));
                sum.0 += sq;
                sum.1 += 1;
            }
            if let Some(id) = v.task {
                let k = match self.per_task.iter().position(|t| t.0 == id) {
                    Some(k) => k,
                    None => {
                        self.per_task.push((id, 0, 0.0, 0.0));
                        self.per_task.len() - 1
                    }
                };
                let t = &mut self.per_task[k];
                t.1 += 1;
                t.2 += e_p.norm_squared();
                t.3 += true_sq.unwrap_or(f64::NAN);
            }
        }
        self.trace.push(Sample {
            t: v.t,
            phase: v.phase,
            task: v.task,
            carried: true,
            grasp_gap: v.grasp_gap.clone(),
            gripper_closed: v.gripper_closed.clone(),
            position_error: e_p.into(),
            orientation_error: v.e_o,
            object_error: obj.into(),
            reference: (*v.reference_position).into(),
            object: v.object.translation.vector.into(),
            internal: v.internal.iter().map(|h| (*h).into()).collect(),
            internal_desired: v.internal_desired.iter().map(|h| (*h).into()).collect(),
            torque_ratio: v.torque_ratio.clone(),
            clearance,
        });
    }

    /// Each of `tasks` that carried the object: its own absolute and true internal
    /// force RMS, from its cycles.
    pub fn task_accuracy(&self, tasks: &mut [TaskMetrics]) {
        for t in tasks {
            t.phases = phase_times(&self.trace, t.id, t.ended_s);
            let Some(&(_, n, abs_sq, true_sq)) = self.per_task.iter().find(|p| p.0 == t.id) else {
                continue;
            };
            let n = n as f64;
            t.absolute_position_rms_m = Some((abs_sq / n).sqrt());
            t.internal_force_true_rms_n = Some((true_sq / n).sqrt()).filter(|v| v.is_finite());
        }
    }

    /// The trace's samples after the settle time.
    fn settled(&self) -> impl Iterator<Item = &Sample> {
        self.trace
            .iter()
            .filter(|t| t.carried && t.t >= self.settle)
    }

    /// The metrics so far.
    pub fn metrics(&self, sim_time_s: f64, wall_time_s: f64) -> Metrics {
        let n = self.estimate.steps().max(1) as f64;
        let e = self.estimate.summary();
        Metrics {
            absolute_position_rms_m: e.absolute_position_rms_m,
            absolute_position_max_m: e.absolute_position_max_m,
            absolute_orientation_rms_rad: e.absolute_orientation_rms_rad,
            absolute_orientation_max_rad: e.absolute_orientation_max_rad,
            object_position_rms_m: (self.obj_sq / n).sqrt(),
            object_orientation_rms_rad: (self.obj_ori_sq / n).sqrt(),
            object_tracking_std_m: (self.obj_local_sq / n
                - (self.obj_local_sum / n).norm_squared())
            .max(0.0)
            .sqrt(),
            internal_force_rms_n: e.internal_force_rms_n,
            internal_force_max_n: e.internal_force_max_n,
            internal_force_true_rms_n: self
                .true_force_sq
                .map(|(sq, n)| (sq / n.max(1) as f64).sqrt()),
            internal_moment_rms_nm: e.internal_moment_rms_nm,
            peak_torque_ratio: self.peak_torque,
            cycles: self.cycles,
            sim_time_s,
            wall_time_s,
            trip: None,
            tasks: Vec::new(),
            interrupted_tasks: Vec::new(),
            calibration: None,
            clearance: self.clearance.as_ref().and_then(|c| c.metrics()),
            absolute_position_p50_m: median(
                self.settled()
                    .map(|t| nalgebra::Vector3::from(t.position_error).norm()),
            ),
            internal_force_p50_n: median(self.settled().map(|t| {
                t.internal
                    .iter()
                    .zip(&t.internal_desired)
                    .map(|(h, d)| {
                        nalgebra::Vector3::new(h[0] - d[0], h[1] - d[1], h[2] - d[2]).norm()
                    })
                    .fold(0.0, f64::max)
            })),
        }
    }
}

/// The median of `values` (0 when there are none).
fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Task `id`'s phases in the trace: each run of samples in one phase, from its first
/// sample to the next phase's first (the last until `ended_s`).
fn phase_times(trace: &[Sample], id: u64, ended_s: f64) -> Vec<PhaseTime> {
    let mut phases: Vec<PhaseTime> = Vec::new();
    let mut last_t = f64::NAN;
    for s in trace.iter().filter(|s| s.task == Some(id)) {
        if phases.last().is_none_or(|p| p.phase != s.phase) {
            if let Some(p) = phases.last_mut() {
                p.duration_s = s.t - p.started_s;
            }
            phases.push(PhaseTime {
                phase: s.phase,
                started_s: s.t,
                duration_s: 0.0,
            });
        }
        last_t = s.t;
    }
    if let Some(p) = phases.last_mut() {
        p.duration_s = ended_s.max(last_t) - p.started_s;
    }
    phases
}

#[cfg(test)]
mod tests {
    use super::*;
    use coop_protocol::task::Phase;

    fn sample(t: f64, task: Option<u64>, phase: Phase) -> Sample {
        Sample {
            t,
            phase,
            task,
            carried: false,
            grasp_gap: vec![],
            gripper_closed: vec![],
            position_error: [0.0; 3],
            orientation_error: [0.0; 3],
            object_error: [0.0; 3],
            reference: [0.0; 3],
            object: [0.0; 3],
            internal: vec![],
            internal_desired: vec![],
            torque_ratio: vec![],
            clearance: f64::NAN,
        }
    }

    #[test]
    fn a_tasks_phases_are_timed_from_the_trace_until_it_ends() {
        use Phase::*;
        let trace: Vec<Sample> = [
            (0.0, None, Idle),
            (0.5, Some(1), Approach),
            (1.0, Some(1), Approach),
            (1.5, Some(1), Grasp),
            (2.0, Some(1), Carry),
            (3.0, Some(1), Carry),
            (3.5, Some(2), Approach),
        ]
        .into_iter()
        .map(|(t, task, p)| sample(t, task, p))
        .collect();
        let phases = phase_times(&trace, 1, 3.25);
        let got: Vec<_> = phases
            .iter()
            .map(|p| (p.phase, p.started_s, p.duration_s))
            .collect();
        assert_eq!(
            got,
            vec![(Approach, 0.5, 1.0), (Grasp, 1.5, 0.5), (Carry, 2.0, 1.25)]
        );
        assert_eq!(phase_times(&trace, 2, 3.5)[0].duration_s, 0.0);
        assert!(phase_times(&trace, 3, 9.0).is_empty());
    }
}
