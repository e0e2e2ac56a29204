//! The dynamic force/motion control law: the linear action α (eq. 34) on the
//! decoupled system ẏ = α (eq. 33), obtained by the nonlinear decoupling action d
//! (eq. 32). Per cycle: arm inputs and the reference in, one task-space command d_i
//! per arm out; the agents apply τ_i = J_iᵀ d_i (eq. 38). No allocation after `new`.

use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::config::{ConfigError, ControllerConfig, Formulation};
pub use crate::law::control_error::ControlError;
use crate::law::cooperative_state::CooperativeState;
use crate::law::grasp::Grasp;
use crate::law::integral::{IntegralAction, IntegralMode};
use crate::law::orientation::orientation_error;
use crate::law::rpy::RpyWorkspace;

/// The desired motion of the object and the desired internal wrenches at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Desired absolute position p_ad, world frame, m.
    pub position: Vector3<f64>,
    /// Desired absolute attitude R_ad.
    pub orientation: UnitQuaternion<f64>,
    /// Desired absolute twist v_ad, world frame.
    pub twist: Vector6<f64>,
    /// Desired absolute acceleration v̇_ad, world frame.
    pub acceleration: Vector6<f64>,
    /// Desired internal wrenches ᵃh_rd in the object frame, one per pair (K−1).
    pub internal: Vec<Vector6<f64>>,
}

impl Reference {
    /// Hold a pose with the given internal wrenches.
    pub fn hold(pose: &Isometry3<f64>, internal: Vec<Vector6<f64>>) -> Self {
        Self {
            position: pose.translation.vector,
            orientation: pose.rotation,
            twist: Vector6::zeros(),
            acceleration: Vector6::zeros(),
            internal,
        }
    }
}

impl Reference {
    /// This reference `dt` s later, into `out`: the pose moved to second order along
    /// the twist and acceleration (the attitude by the world-frame angular velocity),
    /// the twist along the acceleration, the internal wrenches as they are. An answer
    /// between two steps uses it (`core.rs`, rule 0); the desired motion's jerk over
    /// a fraction of a period is below the rounding of the poses.
    pub fn advance_into(&self, dt: f64, out: &mut Reference) {
        let v = self.twist.fixed_rows::<3>(0);
        let w = self.twist.fixed_rows::<3>(3);
        let a = self.acceleration.fixed_rows::<3>(0);
        let b = self.acceleration.fixed_rows::<3>(3);
        out.position = self.position + (v + a * (dt / 2.0)) * dt;
        out.orientation =
            UnitQuaternion::from_scaled_axis((w + b * (dt / 2.0)) * dt) * self.orientation;
        out.twist = self.twist + self.acceleration * dt;
        out.acceleration = self.acceleration;
        out.internal.clone_from(&self.internal);
    }
}

/// The coordinator's control law for K arms.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    gains: [Vector6<f64>; 4],
    state: CooperativeState,
    e_a: Vector6<f64>,
    alpha: Vec<Vector6<f64>>,
    z: Vec<Vector6<f64>>,
    accel: Vec<Vector6<f64>>,
    commands: Vec<Vector6<f64>>,
    /// Commands being computed; swapped into `commands` only when all are finite.
    pending: Vec<Vector6<f64>>,
    rpy: RpyWorkspace,
    integral: Option<IntegralAction>,
}

impl Controller {
    /// A controller for arms grasping the object at `grasp_offsets` (ᵒT_g_i, one per arm).
    pub fn new(
        config: ControllerConfig,
        grasp_offsets: Vec<Isometry3<f64>>,
    ) -> Result<Self, ConfigError> {
        let k = grasp_offsets.len();
        let inverse = config.right_inverse(k)?;
        let grasp = Grasp::new(k, config.topology, inverse).map_err(|e| ConfigError {
            field: "arms".into(),
            reason: e.to_string(),
        })?;
        let z = vec![Vector6::zeros(); k];
        let integral = config
            .integral
            .as_ref()
            .map(|g| IntegralAction::new(g, k - 1));
        Ok(Self {
            integral,
            gains: config.gains.vectors(),
            config,
            state: CooperativeState::new(grasp, grasp_offsets),
            e_a: Vector6::zeros(),
            alpha: z.clone(),
            z: z.clone(),
            accel: z.clone(),
            commands: z.clone(),
            pending: z,
            rpy: RpyWorkspace::new(k),
        })
    }

    /// Number of arms K.
    pub fn arms(&self) -> usize {
        self.commands.len()
    }

    /// One control cycle: updates the cooperative state, computes α (eq. 34) and the
    /// commands d_i (eq. 32). On error the last good commands are kept.
    pub fn step(
        &mut self,
        arms: &[ArmInput],
        reference: &Reference,
    ) -> Result<&[Vector6<f64>], ControlError> {
        self.step_from(arms, reference, true)
    }

    /// The same cycle on a cooperative state the caller has already updated from
    /// `arms` (`state_mut().update(arms)`: the coordinator core's object estimate of
    /// the evaluation, which its supervision and task runner read too), so the
    /// estimate is computed once.
    pub fn step_estimated(
        &mut self,
        arms: &[ArmInput],
        reference: &Reference,
    ) -> Result<&[Vector6<f64>], ControlError> {
        self.step_from(arms, reference, false)
    }

    fn step_from(
        &mut self,
        arms: &[ArmInput],
        reference: &Reference,
        estimate: bool,
    ) -> Result<&[Vector6<f64>], ControlError> {
        let k = self.arms();
        if arms.len() != k {
            return Err(ControlError::WrongArmCount {
                expected: k,
                got: arms.len(),
            });
        }
        if reference.internal.len() != k - 1 {
            return Err(ControlError::WrongPairCount {
                expected: k - 1,
                got: reference.internal.len(),
            });
        }
        for (i, a) in arms.iter().enumerate() {
            if let Some(field) = a.first_non_finite() {
                return Err(ControlError::NonFiniteInput { arm: i, field });
            }
        }
        let finite = reference.position.iter().all(|v| v.is_finite())
            && reference.orientation.coords.iter().all(|v| v.is_finite())
            && reference
                .twist
                .iter()
                .chain(reference.acceleration.iter())
                .all(|v| v.is_finite())
            && reference
                .internal
                .iter()
                .all(|h| h.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(ControlError::NonFiniteReference);
        }
        if self.config.formulation == Formulation::RollPitchYaw {
            self.rpy.check(arms)?;
        }
        if estimate {
            self.state.update(arms);
        }
        self.linear_action(reference);
        // z = α − Ṫ v (eq. 32's bracket).
        for b in 0..k {
            self.z[b] = self.alpha[b];
            if self.config.velocity_product_compensation {
                self.z[b] -= self.state.tdot_v()[b];
            }
        }
        let cmd = &mut self.pending;
        match self.config.formulation {
            Formulation::Twist => {
                // eq. (32) with E = I: d = Λ T⁻¹ (α − Ṫv) + μ − h̃.
                self.state.apply_t_inverse(&self.z, &mut self.accel);
                for (i, a) in arms.iter().enumerate() {
                    cmd[i] = a.lambda * self.accel[i] + a.mu - a.wrench;
                }
            }
            Formulation::RollPitchYaw => {
                let products = self.config.velocity_product_compensation;
                self.rpy
                    .decouple(&mut self.state, arms, &self.z, products, cmd)?;
            }
        }
        if let Some(arm) = cmd.iter().position(|d| d.iter().any(|v| !v.is_finite())) {
            return Err(ControlError::NonFiniteCommand { arm });
        }
        std::mem::swap(&mut self.commands, &mut self.pending);
        Ok(&self.commands)
    }

    /// What the integral action does at the next step, `dt` s after the last one
    /// (nothing without `[controller.integral]`).
    pub fn set_integral(&mut self, mode: IntegralMode, dt: f64) {
        if let Some(i) = self.integral.as_mut() {
            i.set(mode, dt);
        }
    }

    /// Scales the loops' bandwidth per axis (`schedule.rs`): σ_a on the absolute loop
    /// (K_p → σ² K_p, K_v → σ K_v), σ_i on the internal impedance (M → M/σ²,
    /// D → D/σ), the same damping ratios; 1 everywhere is the configuration.
    pub fn set_gain_scale(&mut self, absolute: &Vector6<f64>, internal: &Vector6<f64>) {
        let g = self.config.gains.vectors();
        for c in 0..6 {
            self.gains[0][c] = g[0][c] * absolute[c] * absolute[c];
            self.gains[1][c] = g[1][c] * absolute[c];
            self.gains[2][c] = g[2][c] / (internal[c] * internal[c]);
            self.gains[3][c] = g[3][c] / internal[c];
        }
        if let Some(i) = self.integral.as_mut() {
            i.set_scale(absolute, internal);
        }
    }

    /// Advances the integral action without a control step, in the mode
    /// [`set_integral`](Self::set_integral) gave this step (the cooperative law is
    /// not in charge: the core sets `Reset`, so the terms decay).
    pub fn advance_integral(&mut self) {
        if let Some(i) = self.integral.as_mut() {
            i.update(&Vector6::zeros(), std::iter::empty());
        }
    }

    /// The integral action's state (None: not configured).
    pub fn integral(&self) -> Option<&IntegralAction> {
        self.integral.as_ref()
    }

    /// α of eq. (34): absolute tracking with K_p, K_v; internal impedance with M, D;
    /// with `[controller.integral]`, the integral terms (`integral.rs`).
    fn linear_action(&mut self, reference: &Reference) {
        let [kp, kv, m, d] = &self.gains;
        let pose = self.state.absolute_pose();
        let e_p = reference.position - pose.translation.vector;
        let e_o = orientation_error(
            self.config.orientation_error,
            &pose.rotation,
            &reference.orientation,
        );
        self.e_a = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z);
        let v_a = self.state.v_a();
        let h_r = self.state.h_r_object();
        if let Some(i) = self.integral.as_mut() {
            let errors = reference.internal.iter().zip(h_r).map(|(d, h)| d - h);
            i.update(&self.e_a, errors);
        }
        let zero = Vector6::zeros();
        let integral_a = self.integral.as_ref().map_or(&zero, |i| i.absolute());
        self.alpha[0] = reference.acceleration
            + kv.component_mul(&(reference.twist - v_a))
            + kp.component_mul(&self.e_a)
            + integral_a;
        let y = self.state.y();
        for p in 0..self.arms() - 1 {
            let mut force_error = reference.internal[p] - h_r[p];
            if let Some(i) = &self.integral {
                force_error += i.internal()[p];
            }
            self.alpha[p + 1] = -(force_error + d.component_mul(&y[p + 1])).component_div(m);
        }
    }

    /// Commands d_i of the last successful step (world frame, at each end-effector).
    pub fn commands(&self) -> &[Vector6<f64>] {
        &self.commands
    }
    /// The end-effector accelerations a_i = (T⁻¹(α − Ṫv))_i commanded at the last step
    /// (world frame, `[v̇; ω̇]`): what the decoupled arms do until the next command.
    pub fn accelerations(&self) -> &[Vector6<f64>] {
        &self.accel
    }

    /// α of the last step, K blocks (absolute, then pairs).
    pub fn alpha(&self) -> &[Vector6<f64>] {
        &self.alpha
    }
    /// Absolute pose error e_a = [p_ad − p_a; e_O] (eq. 35) of the last step.
    pub fn absolute_error(&self) -> &Vector6<f64> {
        &self.e_a
    }
    /// The cooperative state of the last step.
    pub fn state(&self) -> &CooperativeState {
        &self.state
    }
    /// Mutable cooperative state (for T and T⁻¹ applications in tests and tools).
    pub fn state_mut(&mut self) -> &mut CooperativeState {
        &mut self.state
    }
    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }
}
