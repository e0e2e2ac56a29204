//! What the coordinator needs from each arm every cycle (world frame, SI units).

use arm_dynamics::{ArmDynamics, SingularJacobian};
use nalgebra::{Isometry3, Matrix6, Vector6};

/// One arm's state as seen by the control law: its end-effector pose and twist, its
/// task-space model terms and its measured wrist wrench.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmInput {
    /// End-effector pose in the world frame.
    pub pose: Isometry3<f64>,
    /// End-effector twist v_i = [ṗ; ω] (eq. 13), world frame.
    pub twist: Vector6<f64>,
    /// Task-space inertia Λ_i (eq. 18 with E = I).
    pub lambda: Matrix6<f64>,
    /// Task-space bias μ_i: Λ_i v̇_i + μ_i = d_i + h_i.
    pub mu: Vector6<f64>,
    /// Measured wrench h̃_i = [f; m] that the object exerts on end-effector i
    /// (eq. 23), world frame, moment about the end-effector origin.
    pub wrench: Vector6<f64>,
}

impl ArmInput {
    /// The input an arm with model state `arm` and measured wrench `wrench` reports;
    /// fails where its Jacobian is singular (no Λ).
    pub fn from_dynamics(
        arm: &ArmDynamics,
        wrench: Vector6<f64>,
    ) -> Result<Self, SingularJacobian> {
        let ts = arm.task_space()?;
        Ok(Self {
            pose: *arm.tip_pose(),
            twist: *arm.tip_twist(),
            lambda: ts.lambda,
            mu: ts.mu,
            wrench,
        })
    }

    /// Index and name of the first non-finite field, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let t = self.pose.translation.vector;
        let r = self.pose.rotation.coords;
        if t.iter().chain(r.iter()).any(|v| !v.is_finite()) {
            return Some("pose");
        }
        if self.twist.iter().any(|v| !v.is_finite()) {
            return Some("twist");
        }
        if self.lambda.iter().any(|v| !v.is_finite()) {
            return Some("lambda");
        }
        if self.mu.iter().any(|v| !v.is_finite()) {
            return Some("mu");
        }
        if self.wrench.iter().any(|v| !v.is_finite()) {
            return Some("wrench");
        }
        None
    }
}
