//! `[service]` (the cell as a service: the object starts on its support, the arms
//! away from it, grippers open, and tasks come at run time) and `[[tasks]]` (the
//! tasks a simulated run submits, each at its time).

use arm_dynamics::dh::PoseToml;
use coop_protocol::PROTOCOL_VERSION;
use coop_protocol::task::{MotionLimits, TaskRequest};
use coordinator::task::TaskConfig;
use nalgebra::Vector6;
use serde::Deserialize;

/// `[service]`: the task runner's parameters (`docs/tasks.md`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceToml {
    /// Each arm starts this far back along its tool z from its grasp pose, m.
    #[serde(default = "default_start_clearance")]
    pub start_clearance: f64,
    /// Pre-grasp distance (and retreat), m.
    #[serde(default = "default_approach")]
    pub approach: f64,
    /// The squeeze of a task that names none: ᵃh_rd per pair, object frame.
    pub squeeze: Vec<[f64; 6]>,
    /// Gripper closing/opening time, s.
    #[serde(default = "default_gripper_time")]
    pub gripper_time: f64,
    /// Squeeze ramp, s.
    #[serde(default = "default_squeeze_ramp")]
    pub squeeze_ramp: f64,
    /// Settling after each move, s.
    #[serde(default = "default_settle")]
    pub settle: f64,
    /// Arrival tolerance of the arms' own moves, m.
    #[serde(default = "default_reach_tolerance")]
    pub reach_tolerance: f64,
    /// How far below the place pose the lowering searches for the support, m.
    #[serde(default = "default_press")]
    pub press: f64,
    /// Limits of the arms' own moves.
    #[serde(default)]
    pub arm_limits: MotionLimits,
    /// The cell's bounds on tasks (speeds, manipulability, torque margin).
    #[serde(default, rename = "limits")]
    pub cell_limits: CellLimitsToml,
}

/// `[service.limits]`: what a task may ask of the cell.
pub type CellLimitsToml = coordinator::task::CellLimits;

fn default_start_clearance() -> f64 {
    0.12
}
fn default_approach() -> f64 {
    0.08
}
fn default_gripper_time() -> f64 {
    0.3
}
fn default_squeeze_ramp() -> f64 {
    0.5
}
fn default_settle() -> f64 {
    0.3
}
fn default_reach_tolerance() -> f64 {
    0.001
}
fn default_press() -> f64 {
    0.01
}

impl ServiceToml {
    /// The task runner's configuration; the object starts at `object`.
    pub fn task_config(&self, object: nalgebra::Isometry3<f64>) -> TaskConfig {
        let mut c = TaskConfig::new(self.squeeze.iter().map(|s| Vector6::from(*s)).collect());
        c.approach = self.approach;
        c.gripper_time_s = self.gripper_time;
        c.squeeze_ramp_s = self.squeeze_ramp;
        c.settle_s = self.settle;
        c.reach_tolerance = self.reach_tolerance;
        c.press = self.press;
        c.arm_limits = self.arm_limits;
        c.initial_object = Some(object);
        c
    }

    /// Every number with the field it came from, for validation.
    pub(crate) fn numbers(&self) -> Vec<(&'static str, f64)> {
        let l = &self.arm_limits;
        vec![
            ("service.start_clearance", self.start_clearance),
            ("service.approach", self.approach),
            ("service.gripper_time", self.gripper_time),
            ("service.squeeze_ramp", self.squeeze_ramp),
            ("service.settle", self.settle),
            ("service.reach_tolerance", self.reach_tolerance),
            ("service.press", self.press),
            ("service.arm_limits.speed", l.speed),
            ("service.arm_limits.acceleration", l.acceleration),
            ("service.arm_limits.angular_speed", l.angular_speed),
            (
                "service.arm_limits.angular_acceleration",
                l.angular_acceleration,
            ),
        ]
    }
}

/// `[[tasks]]`: one task a simulated run submits.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskEntryToml {
    /// When the run submits it, s.
    pub at: f64,
    /// Where the object lies (absent: where the cell last put it).
    #[serde(default)]
    pub pick: Option<PoseToml>,
    /// The poses to carry it through; the last is the place pose (none in a
    /// calibration).
    #[serde(default)]
    pub carry: Vec<PoseToml>,
    /// Place and release at the last pose (default), or keep holding it.
    #[serde(default = "yes")]
    pub place: bool,
    /// Lift above pick and place, m.
    #[serde(default = "default_lift")]
    pub lift: f64,
    /// The squeeze per pair (absent: `[service] squeeze`).
    #[serde(default)]
    pub squeeze: Vec<[f64; 6]>,
    /// Carry limits.
    #[serde(default)]
    pub limits: MotionLimits,
    /// When each carry pose is reached, s after the lift (absent: by the limits).
    #[serde(default)]
    pub times: Vec<f64>,
    /// Changes of the squeeze during the carry.
    #[serde(default)]
    pub squeeze_changes: Vec<coop_protocol::task::SqueezeChange>,
    /// A calibration instead of a carry (`calibrate = { procedure = "wrist" }`).
    #[serde(default)]
    pub calibrate: Option<coop_protocol::calibration::Calibrate>,
}

fn yes() -> bool {
    true
}
fn default_lift() -> f64 {
    0.05
}

/// A task and when a run submits it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledTask {
    /// Submission time, s.
    pub at: f64,
    /// The request.
    pub request: TaskRequest,
}

impl TaskEntryToml {
    /// The wire request.
    pub fn request(&self) -> TaskRequest {
        let pose = |p: &PoseToml| coop_protocol::Pose::from_isometry(&p.to_isometry());
        TaskRequest {
            version: PROTOCOL_VERSION,
            pick: self.pick.as_ref().map(pose),
            carry: self.carry.iter().map(pose).collect(),
            place: self.place && self.calibrate.is_none(),
            squeeze: self.squeeze.clone(),
            limits: self.limits,
            lift: self.lift,
            phases: Vec::new(),
            mass: None,
            times: self.times.clone(),
            squeeze_changes: self.squeeze_changes.clone(),
            calibrate: self.calibrate.clone(),
        }
    }
}
