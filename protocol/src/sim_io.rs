//! The simulated hardware's interface: what the simulated world (`sim world`) sends an
//! agent's driver each arm cycle, and the torques it takes back. A real robot's driver
//! replaces these with the vendor's interface.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{MessageError, Pose};

/// World → agent: one arm's sensors, sampled at `time_ns` (world clock).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SimSensors {
    /// Arm index.
    pub arm: u16,
    /// World clock, ns.
    pub time_ns: u64,
    /// Joint positions (encoders).
    pub q: Vec<f64>,
    /// Joint velocities (empty: the arm measures none; the agent estimates them).
    pub qd: Vec<f64>,
    /// Wrist wrench on the end-effector, end-effector frame.
    pub wrench: [f64; 6],
    /// A robot-side fault that stopped the arm (absent: none). A driver in another
    /// process reports its robot's errors and reflexes here (`docs/hardware.md`); the
    /// simulated world has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<SimFault>,
}

/// A robot-side fault, as an out-of-process driver reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SimFault {
    /// `communication`, `limit`, `collision`, `discontinuity`, `user_stop` or `other`.
    pub kind: String,
    /// The robot's own words.
    pub detail: String,
}

/// Agent → world: the torques to apply until the next ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SimTorque {
    /// Arm index.
    pub arm: u16,
    /// Strictly increasing per agent.
    pub seq: u64,
    /// Joint torques, N·m.
    pub tau: Vec<f64>,
    /// The gripper: keep, open or close (absent: keep).
    #[serde(default)]
    pub gripper: crate::GripperCommand,
    /// Asks the driver to clear its robot's fault and take torques again (absent:
    /// false). Sent once, when the operator releases the emergency stop.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub recover: bool,
}

impl SimTorque {
    /// Checks the arm (`dof` gives its joint count, `None` for an unknown arm), the
    /// number of torques and that each is finite. The world applies nothing else.
    pub fn validate(&self, dof: impl Fn(u16) -> Option<usize>) -> Result<(), MessageError> {
        let n = dof(self.arm).ok_or(MessageError::UnknownArm(self.arm))?;
        if self.tau.len() != n {
            return Err(MessageError::Size {
                field: "tau",
                expected: n,
                got: self.tau.len(),
            });
        }
        if !self.tau.iter().all(|x| x.is_finite()) {
            return Err(MessageError::NotFinite { field: "tau" });
        }
        Ok(())
    }
}

/// Ground truth of one arm.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ArmTruth {
    /// True joint positions.
    pub q: Vec<f64>,
    /// True joint velocities.
    pub qd: Vec<f64>,
    /// Torques commanded by the agent.
    pub tau_command: Vec<f64>,
    /// Torques applied after saturation and friction.
    pub tau_applied: Vec<f64>,
    /// True grasp-spring wrench on the end-effector, world frame.
    pub grasp_wrench: [f64; 6],
    /// The same wrench in the end-effector's own (true) frame: what its tool feels,
    /// whatever the base's true pose (absent: a world that predates the field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool_wrench: Option<[f64; 6]>,
    /// Distance of the tool from its grasp frame on the object, m.
    #[serde(default)]
    pub grasp_gap: f64,
    /// Its gripper is closed (on the object or on nothing).
    #[serde(default)]
    pub gripper_closed: bool,
    /// Its wrist sensor's true zero now: the bias plus its drift, [f; m], sensor
    /// frame (absent: a world that predates the field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_zero: Option<[f64; 6]>,
    /// Its gripper holds the object (closed within the capture tolerance).
    #[serde(default)]
    pub holding: bool,
}

/// World → recorders and viewers, on `<prefix>/<cell>/sim/truth` (every 10 periods),
/// and `/world/truth` in a record: the simulator's ground truth.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct WorldTruth {
    /// World time, ns (simulated time in `sim run`, the world's clock in `sim world`).
    #[serde(default)]
    pub time_ns: u64,
    /// True object pose (centre of mass).
    pub object_pose: Pose,
    /// True object twist [v; ω], world frame.
    pub object_twist: [f64; 6],
    /// Every arm.
    pub arms: Vec<ArmTruth>,
    /// The object presses on a support.
    #[serde(default)]
    pub object_resting: bool,
}
