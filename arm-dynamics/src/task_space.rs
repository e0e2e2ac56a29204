//! Task-space terms Λ = (J M⁻¹ Jᵀ)⁻¹ and μ = Λ (J M⁻¹ (c + g) − J̇q̇)
//! (`docs/paper.md`, "Task-space dynamics per arm"), without allocating.

use nalgebra::{Cholesky, DMatrix, Matrix6, Vector6};

use crate::dynamics::{ArmDynamics, SINGULAR_CONDITION, TaskSpace};
use crate::error::{SingularJacobian, StateError};

impl ArmDynamics {
    /// Cholesky factor of M, reusing the factor's storage from the previous cycle.
    pub(crate) fn factor_mass_matrix(&mut self) -> Result<(), StateError> {
        let n = self.dof();
        let mut buffer = match self.cholesky.take() {
            Some(c) => c.unpack_dirty(),
            None => DMatrix::zeros(n, n),
        };
        buffer.copy_from(&self.mass);
        self.cholesky = Cholesky::new(buffer);
        if self.cholesky.is_none() {
            return Err(StateError::MassNotPositiveDefinite);
        }
        Ok(())
    }

    pub(crate) fn compute_task_space(&mut self) -> Result<TaskSpace, SingularJacobian> {
        let chol = self.cholesky.as_ref().expect("factored in update");
        self.minv_jt.tr_copy_from(&self.jacobian);
        chol.solve_mut(&mut self.minv_jt);
        // A = J M⁻¹ Jᵀ, by hand: nalgebra's dynamic-size gemm packs into a heap buffer.
        let (j, x) = (&self.jacobian, &self.minv_jt);
        let a: Matrix6<f64> =
            Matrix6::from_fn(|r, c| (0..j.ncols()).map(|k| j[(r, k)] * x[(k, c)]).sum());
        let singular = |condition| SingularJacobian {
            condition,
            limit: SINGULAR_CONDITION,
        };
        let Some(a_chol) = a.cholesky() else {
            return Err(singular(f64::INFINITY));
        };
        // (max/min pivot)² estimates the condition number of J M⁻¹ Jᵀ.
        let d = a_chol.l_dirty().diagonal();
        let condition = (d.max() / d.min()).powi(2);
        if condition.is_nan() || condition >= SINGULAR_CONDITION {
            return Err(singular(condition));
        }
        let lambda = a_chol.inverse();
        let b = &mut self.scratch.n_vector2;
        b.copy_from(&self.coriolis);
        *b += &self.gravity_torque;
        chol.solve_mut(b);
        let mut jb = Vector6::zeros();
        self.jacobian.mul_to(b, &mut jb);
        let mu = lambda * (jb - self.jdot_qdot);
        Ok(TaskSpace { lambda, mu })
    }
}
