//! Each arm on its own: the single-arm task-space computed torque that moves an arm
//! while it does not hold the object together with the others (idle, approach, the
//! moves onto and away from the grasp). Same structure as the cooperative law's
//! decoupling (eq. 32 for K = 1, E = I) on the Λ, μ and h̃ the agent already sends:
//!
//!   d = Λ (v̇_d + K_v (v_d − v) + K_p e) + μ − h̃,   e = [p_d − p; e_O],
//!
//! which makes the end-effector a critically damped second-order system about its
//! reference (v̇ = v̇_d + K_v ė + K_p e). e_O is the unit-quaternion error of eq. (35)'s
//! sign convention (`orientation::quaternion_error`).

use nalgebra::{Isometry3, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::orientation::quaternion_error;

/// The reference of one end-effector at one instant (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmReference {
    /// Desired pose.
    pub pose: Isometry3<f64>,
    /// Desired twist [ṗ; ω].
    pub twist: Vector6<f64>,
    /// Desired acceleration.
    pub acceleration: Vector6<f64>,
}

impl ArmReference {
    /// Standing still at `pose`.
    pub fn at(pose: Isometry3<f64>) -> Self {
        Self {
            pose,
            twist: Vector6::zeros(),
            acceleration: Vector6::zeros(),
        }
    }
}

/// The pose error e = [p_d − p; e_O] of `input` against `r`.
pub fn pose_error(input: &ArmInput, r: &ArmReference) -> Vector6<f64> {
    let e_p = r.pose.translation.vector - input.pose.translation.vector;
    let e_o = quaternion_error(&input.pose.rotation, &r.pose.rotation);
    Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z)
}

/// The task-space command d of one arm following `r` with gains `kp`, `kv` (1/s²,
/// 1/s per axis).
pub fn arm_command(
    input: &ArmInput,
    r: &ArmReference,
    kp: &Vector6<f64>,
    kv: &Vector6<f64>,
) -> Vector6<f64> {
    let e = pose_error(input, r);
    let a = r.acceleration + kv.component_mul(&(r.twist - input.twist)) + kp.component_mul(&e);
    input.lambda * a + input.mu - input.wrench
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix6, Translation3, UnitQuaternion, Vector3};

    fn input(pose: Isometry3<f64>) -> ArmInput {
        ArmInput {
            pose,
            twist: Vector6::zeros(),
            lambda: Matrix6::identity() * 2.0,
            mu: Vector6::new(0.0, 0.0, 19.62, 0.0, 0.0, 0.0),
            wrench: Vector6::zeros(),
        }
    }

    /// The command pulls toward the reference (a sign flip would push away), and at
    /// the reference it is the bias μ − h̃ alone.
    #[test]
    fn pulls_toward_the_reference_and_compensates_the_bias() {
        let kp = Vector6::repeat(100.0);
        let kv = Vector6::repeat(20.0);
        let here = Isometry3::identity();
        let there = Isometry3::from_parts(
            Translation3::new(0.01, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1),
        );
        let mut i = input(here);
        i.wrench = Vector6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0);
        let d = arm_command(&i, &ArmReference::at(there), &kp, &kv);
        assert!(d[0] > 0.0, "toward +x: {d}");
        assert!(d[5] > 0.0, "toward +z rotation: {d}");
        let d0 = arm_command(&i, &ArmReference::at(here), &kp, &kv);
        assert!((d0 - (i.mu - i.wrench)).norm() < 1e-12);
        // Moving away from the reference is damped.
        i.twist[1] = 0.1;
        let d = arm_command(&i, &ArmReference::at(here), &kp, &kv);
        assert!(d[1] < 0.0);
    }
}
