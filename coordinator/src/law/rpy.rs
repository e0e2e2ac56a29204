//! The decoupling law in roll–pitch–yaw coordinates x_i = [p_i; φ_i], as the paper
//! writes it (eqs. 20–24, 28–32) with E(x) ≠ I:
//!
//! Λ_x = Eᵀ Λ E, n_x = Eᵀ (Λ Ė ẋ + μ), T_x = R Uᵀ E, Ṫ_x ẋ = Ṫ v + T Ė ẋ,
//! d = E⁻ᵀ Λ_x T_x⁻¹ (α − Ṫ_x ẋ) + E⁻ᵀ n_x − h̃.
//!
//! It gives the same d as the twist form (tests check it); it exists to show that,
//! and for users who specify tasks in minimal coordinates. φ = (roll, pitch, yaw)
//! with R = Rz(yaw) Ry(pitch) Rx(roll), singular at pitch = ±π/2.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::control_error::ControlError;
use crate::law::cooperative_state::CooperativeState;

/// |cos(pitch)| below which E_o is treated as singular.
const SINGULAR_COS: f64 = 1e-6;

/// E_o(φ): maps RPY rates (roll, pitch, yaw) to the angular velocity ω (eq. 21).
pub fn rpy_rate_matrix(phi: &Vector3<f64>) -> Matrix3<f64> {
    let (sp, cp) = phi.y.sin_cos();
    let (sy, cy) = phi.z.sin_cos();
    Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
}

/// d/dt E_o(φ) for rates φ̇.
pub fn rpy_rate_matrix_dot(phi: &Vector3<f64>, phi_dot: &Vector3<f64>) -> Matrix3<f64> {
    let (sp, cp) = phi.y.sin_cos();
    let (sy, cy) = phi.z.sin_cos();
    let (pd, yd) = (phi_dot.y, phi_dot.z);
    Matrix3::new(
        -sy * yd * cp - cy * sp * pd,
        -cy * yd,
        0.0,
        cy * yd * cp - sy * sp * pd,
        -sy * yd,
        0.0,
        -cp * pd,
        0.0,
        0.0,
    )
}

fn block_diag(e_o: &Matrix3<f64>) -> Matrix6<f64> {
    let mut e = Matrix6::identity();
    e.fixed_view_mut::<3, 3>(3, 3).copy_from(e_o);
    e
}

/// Buffers of the RPY path, sized for K arms.
#[derive(Debug, Clone)]
pub(crate) struct RpyWorkspace {
    e: Vec<Matrix6<f64>>,
    e_dot_xdot: Vec<Vector6<f64>>,
    t_e_dot_xdot: Vec<Vector6<f64>>,
    z: Vec<Vector6<f64>>,
    accel: Vec<Vector6<f64>>,
}

impl RpyWorkspace {
    pub(crate) fn new(k: usize) -> Self {
        let z = vec![Vector6::zeros(); k];
        Self {
            e: vec![Matrix6::identity(); k],
            e_dot_xdot: z.clone(),
            t_e_dot_xdot: z.clone(),
            z: z.clone(),
            accel: z,
        }
    }

    /// Refuses configurations at the RPY singularity before anything is computed.
    pub(crate) fn check(&self, arms: &[ArmInput]) -> Result<(), ControlError> {
        for (arm, a) in arms.iter().enumerate() {
            let (_, pitch, _) = a.pose.rotation.euler_angles();
            if pitch.cos().abs() < SINGULAR_COS {
                return Err(ControlError::RpySingular { arm, pitch });
            }
        }
        Ok(())
    }

    /// Eq. (32) literally, with E(x) for every arm; `z` is α − Ṫ v.
    pub(crate) fn decouple(
        &mut self,
        state: &mut CooperativeState,
        arms: &[ArmInput],
        z: &[Vector6<f64>],
        velocity_products: bool,
        out: &mut [Vector6<f64>],
    ) -> Result<(), ControlError> {
        for (i, a) in arms.iter().enumerate() {
            let (roll, pitch, yaw) = a.pose.rotation.euler_angles();
            let phi = Vector3::new(roll, pitch, yaw);
            let e_o = rpy_rate_matrix(&phi);
            let omega = a.twist.fixed_rows::<3>(3).into_owned();
            let e_o_inv = e_o
                .try_inverse()
                .ok_or(ControlError::RpySingular { arm: i, pitch })?;
            let phi_dot = e_o_inv * omega;
            self.e[i] = block_diag(&e_o);
            let mut e_dot = Matrix6::zeros();
            e_dot
                .fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&rpy_rate_matrix_dot(&phi, &phi_dot));
            let lin = a.twist.fixed_rows::<3>(0);
            let xdot = Vector6::new(lin[0], lin[1], lin[2], phi_dot.x, phi_dot.y, phi_dot.z);
            self.e_dot_xdot[i] = e_dot * xdot;
        }
        // Ṫ_x ẋ = Ṫ v + T Ė ẋ, so α − Ṫ_x ẋ = z − T Ė ẋ.
        state.apply_t(&self.e_dot_xdot, &mut self.t_e_dot_xdot);
        for ((zb, given), ted) in self.z.iter_mut().zip(z).zip(&self.t_e_dot_xdot) {
            *zb = if velocity_products {
                given - ted
            } else {
                *given
            };
        }
        // T_x⁻¹ = E⁻¹ T⁻¹.
        state.apply_t_inverse(&self.z, &mut self.accel);
        for (i, a) in arms.iter().enumerate() {
            let e = &self.e[i];
            let e_inv = e.try_inverse().expect("checked above");
            let xddot = e_inv * self.accel[i];
            let lambda_x = e.transpose() * a.lambda * e;
            // n_x is the model's own term (eq. 24); only Ṫ_x ẋ is switchable.
            let n_x = e.transpose() * (a.lambda * self.e_dot_xdot[i] + a.mu);
            let e_inv_t = e_inv.transpose();
            out[i] = e_inv_t * (lambda_x * xddot) + e_inv_t * n_x - a.wrench;
        }
        Ok(())
    }
}
