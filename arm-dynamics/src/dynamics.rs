//! [`ArmDynamics`]: one arm's per-cycle workspace. `update(q, q̇)` computes, in the
//! world frame and without allocating, the tip pose and twist, J, J̇q̇, M (CRBA), g(q),
//! c(q, q̇) (RNEA) and the task-space terms Λ, μ. The algorithms live in
//! `kinematics.rs`, `rnea.rs`, `crba.rs` and `task_space.rs`.

use nalgebra::{
    Cholesky, DMatrix, DVector, Dyn, Isometry3, Matrix3, Matrix6, Matrix6xX, MatrixXx6, Vector3,
    Vector6,
};

use crate::error::{SingularJacobian, StateError, check_vector};
use crate::model::ArmModel;

/// Standard gravity in the world frame, m/s² (z up).
pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Task-space dynamics of the tip: Λ v̇ + μ = d + h, with τ = Jᵀ d
/// (`docs/paper.md`, choices the paper leaves open; the paper's eq. 18 with E = I).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpace {
    /// Λ = (J M⁻¹ Jᵀ)⁻¹, the tip's operational-space inertia.
    pub lambda: Matrix6<f64>,
    /// μ = Λ (J M⁻¹ (c + g) − J̇ q̇), the tip's bias wrench.
    pub mu: Vector6<f64>,
}

/// Condition-number estimate of J M⁻¹ Jᵀ above which Λ is reported singular.
pub const SINGULAR_CONDITION: f64 = 1e8;

/// Per-arm computation workspace; see the module doc.
#[derive(Debug, Clone)]
pub struct ArmDynamics {
    pub(crate) model: ArmModel,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) q: DVector<f64>,
    pub(crate) qd: DVector<f64>,
    // Kinematics of body i (world frame).
    pub(crate) pose: Vec<Isometry3<f64>>,
    pub(crate) axis: Vec<Vector3<f64>>,
    pub(crate) com: Vec<Vector3<f64>>,
    pub(crate) inertia: Vec<Matrix3<f64>>,
    pub(crate) tip: Isometry3<f64>,
    pub(crate) jacobian: Matrix6xX<f64>,
    pub(crate) twist: Vector6<f64>,
    pub(crate) jdot_qdot: Vector6<f64>,
    // Joint-space dynamics.
    pub(crate) mass: DMatrix<f64>,
    pub(crate) gravity_torque: DVector<f64>,
    pub(crate) coriolis: DVector<f64>,
    pub(crate) cholesky: Option<Cholesky<f64, Dyn>>,
    pub(crate) minv_jt: MatrixXx6<f64>,
    pub(crate) task: Result<TaskSpace, SingularJacobian>,
    pub(crate) scratch: Scratch,
}

/// Buffers of the recursive algorithms, sized once.
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    pub omega: Vec<Vector3<f64>>,
    pub omega_dot: Vec<Vector3<f64>>,
    pub acc: Vec<Vector3<f64>>,
    pub composite: Vec<crate::spatial::SpatialInertia>,
    pub motion: Vec<Vector6<f64>>,
    pub n_vector: DVector<f64>,
    pub n_vector2: DVector<f64>,
}

impl ArmDynamics {
    /// A workspace for `model`, with standard gravity; call [`Self::update`] before reading.
    pub fn new(model: ArmModel) -> Self {
        let n = model.dof();
        let v3 = vec![Vector3::zeros(); n];
        let mut s = Self {
            gravity: STANDARD_GRAVITY,
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
            pose: vec![Isometry3::identity(); n],
            axis: v3.clone(),
            com: v3.clone(),
            inertia: vec![Matrix3::zeros(); n],
            tip: Isometry3::identity(),
            jacobian: Matrix6xX::zeros(n),
            twist: Vector6::zeros(),
            jdot_qdot: Vector6::zeros(),
            mass: DMatrix::zeros(n, n),
            gravity_torque: DVector::zeros(n),
            coriolis: DVector::zeros(n),
            cholesky: Cholesky::new(DMatrix::identity(n, n)),
            minv_jt: MatrixXx6::zeros(n),
            task: Err(SingularJacobian {
                condition: f64::INFINITY,
                limit: SINGULAR_CONDITION,
            }),
            scratch: Scratch {
                omega: v3.clone(),
                omega_dot: v3.clone(),
                acc: v3,
                composite: vec![crate::spatial::SpatialInertia::zero(); n + 1],
                motion: vec![Vector6::zeros(); n],
                n_vector: DVector::zeros(n),
                n_vector2: DVector::zeros(n),
            },
            model,
        };
        let zeros = vec![0.0; n];
        // A zero configuration of a valid model always updates; an invalid one is
        // reported by the first real update.
        let _ = s.update(&zeros, &zeros);
        s
    }

    /// Sets the gravity vector in the world frame (default [`STANDARD_GRAVITY`]).
    pub fn set_gravity(&mut self, gravity: Vector3<f64>) {
        self.gravity = gravity;
    }

    /// The model this workspace computes.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Recomputes everything for joint positions `q` and velocities `qd`.
    /// Invalid input changes nothing.
    pub fn update(&mut self, q: &[f64], qd: &[f64]) -> Result<(), StateError> {
        self.update_joint_space(q, qd)?;
        self.task = self.compute_task_space();
        Ok(())
    }

    /// As [`Self::update`] but without the task-space terms (Λ, μ are left as they
    /// were): what a physics simulator needs for forward dynamics, and cheaper.
    pub fn update_joint_space(&mut self, q: &[f64], qd: &[f64]) -> Result<(), StateError> {
        let n = self.dof();
        check_vector("q", q, n)?;
        check_vector("qd", qd, n)?;
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        self.forward_kinematics();
        self.composite_rigid_body();
        self.velocity_products();
        self.factor_mass_matrix()
    }

    /// Joint positions of the last update.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }
    /// Joint velocities of the last update.
    pub fn qd(&self) -> &DVector<f64> {
        &self.qd
    }
    /// Tip pose in the world frame.
    pub fn tip_pose(&self) -> &Isometry3<f64> {
        &self.tip
    }
    /// Tip twist v = J q̇ = [ṗ; ω], world frame, reference point the tip origin.
    pub fn tip_twist(&self) -> &Vector6<f64> {
        &self.twist
    }
    /// Geometric Jacobian (rows: linear then angular velocity, world axes, tip origin).
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.jacobian
    }
    /// J̇ q̇: the tip's acceleration at zero joint acceleration, without gravity.
    pub fn jdot_qdot(&self) -> &Vector6<f64> {
        &self.jdot_qdot
    }
    /// Joint-space mass matrix M(q) (symmetric positive definite).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }
    /// Gravity torques g(q): the torques that hold the arm still against gravity.
    pub fn gravity_torques(&self) -> &DVector<f64> {
        &self.gravity_torque
    }
    /// Coriolis and centrifugal torques c(q, q̇) = C(q, q̇) q̇.
    pub fn coriolis_torques(&self) -> &DVector<f64> {
        &self.coriolis
    }
    /// Λ and μ, or the reason they do not exist at this configuration.
    pub fn task_space(&self) -> Result<&TaskSpace, SingularJacobian> {
        self.task.as_ref().map_err(|e| *e)
    }
    /// World pose of body `i` (the frame after joint `i`'s motion).
    pub fn body_pose(&self, i: usize) -> &Isometry3<f64> {
        &self.pose[i]
    }

    /// Joint accelerations q̈ = M⁻¹ (τ + Jᵀ h − c − g) for torques `tau` and a wrench
    /// `tip_wrench` = [f; m] exerted *on* the tip by the environment (world frame,
    /// moment about the tip origin). Used by the simulator.
    pub fn forward_dynamics(
        &mut self,
        tau: &[f64],
        tip_wrench: &Vector6<f64>,
        qdd: &mut [f64],
    ) -> Result<(), StateError> {
        let n = self.dof();
        check_vector("tau", tau, n)?;
        if qdd.len() != n {
            return Err(StateError::WrongSize {
                what: "qdd",
                expected: n,
                got: qdd.len(),
            });
        }
        let rhs = &mut self.scratch.n_vector;
        self.jacobian.tr_mul_to(tip_wrench, rhs);
        for k in 0..n {
            rhs[k] += tau[k] - self.coriolis[k] - self.gravity_torque[k];
        }
        let chol = self
            .cholesky
            .as_ref()
            .ok_or(StateError::MassNotPositiveDefinite)?;
        chol.solve_mut(rhs);
        qdd.copy_from_slice(rhs.as_slice());
        Ok(())
    }

    /// Joint torques for a task-space command: τ = Jᵀ d (eq. 38 with E = I), plus
    /// `tau0` projected into the dynamically consistent null space,
    /// (I − Jᵀ J̄ᵀ) τ₀ with J̄ = M⁻¹ Jᵀ Λ, so that τ₀ does not disturb the tip.
    /// Without Λ (singular J) or without `tau0`, τ = Jᵀ d.
    pub fn joint_torques(&self, d: &Vector6<f64>, tau0: Option<&[f64]>, out: &mut [f64]) {
        let n = self.dof();
        let mut command = *d;
        let tau0 = tau0.filter(|_| self.task.is_ok());
        if let (Some(t0), Ok(ts)) = (tau0, &self.task) {
            // J M⁻¹ τ₀ = (M⁻¹ Jᵀ)ᵀ τ₀ since M is symmetric.
            let mut w = Vector6::zeros();
            for r in 0..6 {
                w[r] = (0..n).map(|k| self.minv_jt[(k, r)] * t0[k]).sum();
            }
            command -= ts.lambda * w;
        }
        for (k, o) in out.iter_mut().enumerate().take(n) {
            *o = self.jacobian.column(k).dot(&command) + tau0.map_or(0.0, |t| t[k]);
        }
    }
}
