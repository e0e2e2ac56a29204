//! Numerical inverse kinematics (damped least squares), used to place arms at their
//! grasps when a scenario starts. Not on the control path.

use nalgebra::{DVector, Isometry3, Matrix6, Vector6};

use crate::dynamics::ArmDynamics;

/// The target could not be reached from the seed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// Did not converge (target out of reach, or the seed is on the wrong side).
    #[error(
        "no solution: residual {position_m:.2e} m / {angle_rad:.2e} rad after {iterations} iterations"
    )]
    NoConvergence {
        /// Remaining position error, m.
        position_m: f64,
        /// Remaining orientation error, rad.
        angle_rad: f64,
        /// Iterations run.
        iterations: usize,
    },
    /// Converged outside the joint range.
    #[error("solution puts joint {joint} at {value:.4}, outside [{lower:.4}, {upper:.4}]")]
    OutOfRange {
        /// Joint index.
        joint: usize,
        /// Value found.
        value: f64,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// The seed has the wrong size or is not finite.
    #[error("bad seed: {0}")]
    Seed(String),
}

/// Joint positions that put the tip at `target` (world frame), starting from `seed`.
pub fn inverse_kinematics(
    arm: &mut ArmDynamics,
    target: &Isometry3<f64>,
    seed: &[f64],
) -> Result<Vec<f64>, IkError> {
    let n = arm.dof();
    let zeros = vec![0.0; n];
    arm.update_joint_space(seed, &zeros)
        .map_err(|e| IkError::Seed(e.to_string()))?;
    let mut q = DVector::from_column_slice(seed);
    let max_iterations = 500;
    let error = |arm: &ArmDynamics| {
        let pose = arm.tip_pose();
        let dp = target.translation.vector - pose.translation.vector;
        let dr = (target.rotation * pose.rotation.inverse()).scaled_axis();
        Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
    };
    for it in 0..max_iterations {
        let e = error(arm);
        if e.fixed_rows::<3>(0).norm() < 1e-12 && e.fixed_rows::<3>(3).norm() < 1e-12 {
            for (joint, j) in arm.model().joints.iter().enumerate() {
                let value = q[joint];
                if value < j.limits.lower || value > j.limits.upper {
                    return Err(IkError::OutOfRange {
                        joint,
                        value,
                        lower: j.limits.lower,
                        upper: j.limits.upper,
                    });
                }
            }
            return Ok(q.iter().copied().collect());
        }
        let j = arm.jacobian();
        let damping = if it < max_iterations / 2 { 1e-4 } else { 1e-2 };
        let a: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * damping;
        let Some(chol) = a.cholesky() else { break };
        let mut dq = j.transpose() * chol.solve(&e);
        let step = dq.amax();
        if step > 0.3 {
            dq *= 0.3 / step;
        }
        q += dq;
        arm.update_joint_space(q.as_slice(), &zeros)
            .map_err(|e| IkError::Seed(e.to_string()))?;
    }
    let e = error(arm);
    Err(IkError::NoConvergence {
        position_m: e.fixed_rows::<3>(0).norm(),
        angle_rad: e.fixed_rows::<3>(3).norm(),
        iterations: max_iterations,
    })
}
