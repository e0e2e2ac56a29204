//! The task runner's parameters (scenario section `[service]`, `docs/tasks.md`).

use coop_protocol::task::MotionLimits;
use nalgebra::{Isometry3, Vector6};

/// How the runner takes a task through its phases.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskConfig {
    /// Pre-grasp distance back along each tool's z axis from its grasp pose, m (also
    /// how far each arm retreats after letting go).
    pub approach: f64,
    /// Limits of each arm's own moves (approach, onto the grasp, retreat).
    pub arm_limits: MotionLimits,
    /// The cell's bounds on the object's motion (`[service.cell_limits]`): the
    /// runner's guard never commands more, whatever a task's own limits say.
    pub cell_limits: MotionLimits,
    /// Per arm, each joint's speed limit, rad/s or m/s (the arm models'): the guard
    /// brakes a task whose reference would turn a joint faster (empty: unchecked).
    pub joint_speed_limits: Vec<Vec<f64>>,
    /// Time the grippers take to close or open, s.
    pub gripper_time_s: f64,
    /// Duration of the squeeze's ramp up after the grasp and down before the release, s.
    pub squeeze_ramp_s: f64,
    /// The squeeze of a task that names none: ᵃh_rd per pair, object frame.
    pub default_squeeze: Vec<Vector6<f64>>,
    /// Contact is confirmed when every arm measures at least this fraction of the
    /// force the squeeze puts on it.
    pub contact_fraction: f64,
    /// The support has the object once the arms carry less than this fraction of the
    /// weight they carried when the lowering began.
    pub support_fraction: f64,
    /// How far below the place pose the lowering searches for the support, m.
    pub press: f64,
    /// The lowering's speed and acceleration are the carry's divided by this.
    pub place_slowdown: f64,
    /// Time to settle after each move before its end is checked, s.
    pub settle_s: f64,
    /// Duration of the move that lets go of the fingers' preload before the lift
    /// (`relax.rs`; only with `grasp_stiffness`), s.
    pub relax_s: f64,
    /// The grasp's contact is judged over this last part of the squeeze's settle, s
    /// (`contact.rs`); at most `settle_s`.
    pub contact_window_s: f64,
    /// An arm has arrived when within this distance of its pose, m.
    pub reach_tolerance: f64,
    /// Extra time an arm may take to arrive before the task is aborted, s.
    pub arrive_timeout_s: f64,
    /// Tasks that may wait behind the running one.
    pub queue: usize,
    /// A hold because the agents refuse the commands (`commands_refused`) that lasts
    /// this long ends the running task and the queued ones with that reason, s: a
    /// link that needs another validity does not heal by waiting.
    pub refused_abort_s: f64,
    /// Where the object lies at start-up, if known.
    pub initial_object: Option<Isometry3<f64>>,
    /// Each grasp's stiffness [N/m ×3, N·m/rad ×3] (grasp-frame axes), from the
    /// gripper's calibration: where the object is left is estimated from the tools
    /// corrected for the grasps' deflection under the measured wrenches, so that the
    /// next grasp closes on the object, not on the last grasp's sag (which would add
    /// up task after task).
    pub grasp_stiffness: Option<Vec<[f64; 6]>>,
    /// The cell's support surfaces, as (top height, x range, y range), world frame, m,
    /// and the object's box edges: an object put down on a support rests with its
    /// lowest face on the top, which fixes the height of the estimate (the tools'
    /// kinematics alone would carry each grasp's small error into the next, task after
    /// task).
    pub supports: Vec<(f64, [f64; 2], [f64; 2])>,
    /// The object's box edges along its x, y, z, m.
    pub object_size: Option<nalgebra::Vector3<f64>>,
    /// Gravity, world frame, m/s² (what a wrist calibration's static poses weigh
    /// the tool against).
    pub gravity: nalgebra::Vector3<f64>,
    /// A calibration's wait at each of its poses before it measures (the arms and
    /// the grasps settle, the sensor's low-pass forgets the move), s.
    pub calibration_settle_s: f64,
    /// How long it averages at each pose, s.
    pub calibration_dwell_s: f64,
}

impl TaskConfig {
    /// Defaults for `pairs` = K − 1 pairs, squeezing with `default_squeeze`.
    pub fn new(default_squeeze: Vec<Vector6<f64>>) -> Self {
        Self {
            approach: 0.08,
            arm_limits: MotionLimits::default(),
            cell_limits: CellLimits::default().motion(),
            joint_speed_limits: Vec::new(),
            gripper_time_s: 0.3,
            squeeze_ramp_s: 0.5,
            default_squeeze,
            contact_fraction: 0.5,
            support_fraction: 0.3,
            press: 0.01,
            place_slowdown: 3.0,
            settle_s: 0.3,
            relax_s: 0.2,
            contact_window_s: 0.1,
            reach_tolerance: 0.003,
            arrive_timeout_s: 2.0,
            queue: 8,
            refused_abort_s: 1.0,
            initial_object: None,
            grasp_stiffness: None,
            supports: Vec::new(),
            object_size: None,
            gravity: nalgebra::Vector3::new(0.0, 0.0, -9.81),
            calibration_settle_s: 0.5,
            calibration_dwell_s: 0.5,
        }
    }
}

/// The cell's bounds on tasks.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellLimits {
    /// Largest carry speed a task may ask for, m/s.
    pub speed: f64,
    /// Largest linear acceleration, m/s².
    pub acceleration: f64,
    /// Largest angular speed, rad/s.
    pub angular_speed: f64,
    /// Largest angular acceleration, rad/s².
    pub angular_acceleration: f64,
    /// Smallest manipulability √det(J Jᵀ) any arm may pass through.
    pub min_manipulability: f64,
    /// Static torques must stay within this fraction of each joint's effort.
    pub torque_fraction: f64,
    /// Planned joint speeds must stay within this fraction of each joint's velocity
    /// limit (the coordinator's guard stops a task at the limit itself).
    pub joint_speed_fraction: f64,
    /// The path is checked at least every this many metres (and 0.02 rad).
    pub sample_step: f64,
}

impl Default for CellLimits {
    fn default() -> Self {
        Self {
            speed: 0.5,
            acceleration: 1.0,
            angular_speed: 1.5,
            angular_acceleration: 3.0,
            min_manipulability: 0.002,
            torque_fraction: 0.8,
            joint_speed_fraction: 0.9,
            sample_step: 0.005,
        }
    }
}

impl CellLimits {
    /// The motion limits alone.
    pub fn motion(&self) -> MotionLimits {
        MotionLimits {
            speed: self.speed,
            acceleration: self.acceleration,
            angular_speed: self.angular_speed,
            angular_acceleration: self.angular_acceleration,
        }
    }
}
