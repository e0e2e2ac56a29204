//! From a task-space command d_i to the joint torques an arm may actually receive:
//! τ = Jᵀ d (eq. 38 with E = I), null-space damping on redundant arms, then the
//! configured torque and torque-rate bounds. Non-finite commands never reach τ.

use arm_dynamics::ArmDynamics;
use nalgebra::Vector6;

/// Bounds and the null-space gain of one arm's torque output.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueConfig {
    /// |τ_k| ≤ effort[k], N·m (N for prismatic joints).
    pub effort: Vec<f64>,
    /// |dτ_k/dt| ≤ max_rate, N·m/s (∞: no rate bound).
    pub max_rate: f64,
    /// Joint damping −k q̇ applied in the dynamically consistent null space of J
    /// (arms with more than six joints only), N·m·s/rad.
    pub null_space_damping: f64,
}

/// Why no torque was produced (the previous torque stays in force).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TorqueError {
    /// d contains NaN or ∞.
    #[error("task-space command d[{index}] is not finite ({value})")]
    NonFiniteCommand {
        /// First bad component.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The configuration does not fit the arm.
    #[error("torque config: {0}")]
    Config(String),
}

/// What limiting did to the last torque.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Saturation {
    /// Joints clamped to their effort bound.
    pub clamped_joints: usize,
    /// Joints slowed by the rate bound.
    pub rate_limited_joints: usize,
    /// max_k |τ_k| / effort_k of the torque actually sent.
    pub peak_ratio: f64,
}

/// Stateful torque output (it remembers the last torque for the rate bound).
#[derive(Debug, Clone)]
pub struct TorqueOutput {
    config: TorqueConfig,
    last: Vec<f64>,
    tau0: Vec<f64>,
}

impl TorqueOutput {
    /// Output for an arm with `dof` joints, starting from zero torque.
    pub fn new(dof: usize, config: TorqueConfig) -> Result<Self, TorqueError> {
        if config.effort.len() != dof {
            return Err(TorqueError::Config(format!(
                "{} effort limits for {dof} joints",
                config.effort.len()
            )));
        }
        if let Some((k, e)) = config
            .effort
            .iter()
            .enumerate()
            .find(|(_, e)| e.is_nan() || **e <= 0.0)
        {
            return Err(TorqueError::Config(format!(
                "effort[{k}] = {e} must be positive"
            )));
        }
        if config.max_rate.is_nan() || config.max_rate <= 0.0 {
            return Err(TorqueError::Config(format!(
                "max_rate = {} must be positive",
                config.max_rate
            )));
        }
        if !(config.null_space_damping >= 0.0 && config.null_space_damping.is_finite()) {
            return Err(TorqueError::Config(
                "null_space_damping must be finite and ≥ 0".into(),
            ));
        }
        Ok(Self {
            config,
            last: vec![0.0; dof],
            tau0: vec![0.0; dof],
        })
    }

    /// The torque sent last.
    pub fn last(&self) -> &[f64] {
        &self.last
    }

    /// Sets the torque the rate bound starts from (e.g. the torque already applied
    /// when a new command source takes over).
    pub fn reset_to(&mut self, tau: &[f64]) {
        self.last.copy_from_slice(tau);
    }

    /// τ for command `d` at the arm's current state, `dt` seconds after the last one.
    /// Writes `out` (and remembers it) only on success.
    pub fn compute(
        &mut self,
        arm: &ArmDynamics,
        d: &Vector6<f64>,
        dt: f64,
        out: &mut [f64],
    ) -> Result<Saturation, TorqueError> {
        self.compute_with_bias(arm, d, None, dt, out)
    }

    /// As [`Self::compute`], with a joint-space torque `bias` (e.g. g(q)) added before
    /// the bounds.
    pub fn compute_with_bias(
        &mut self,
        arm: &ArmDynamics,
        d: &Vector6<f64>,
        bias: Option<&[f64]>,
        dt: f64,
        out: &mut [f64],
    ) -> Result<Saturation, TorqueError> {
        if let Some((index, &value)) = d.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TorqueError::NonFiniteCommand { index, value });
        }
        let n = arm.dof();
        let redundant = n > 6 && self.config.null_space_damping > 0.0;
        if redundant {
            for (t, qd) in self.tau0.iter_mut().zip(arm.qd().iter()) {
                *t = -self.config.null_space_damping * qd;
            }
        }
        arm.joint_torques(d, redundant.then_some(self.tau0.as_slice()), out);
        if let Some(b) = bias {
            out.iter_mut().zip(b).for_each(|(t, b)| *t += b);
        }
        Ok(self.limit(out, dt))
    }

    /// Applies the effort and rate bounds to `tau` in place and remembers it.
    pub fn limit(&mut self, tau: &mut [f64], dt: f64) -> Saturation {
        let mut s = Saturation::default();
        let step = self.config.max_rate * dt.max(0.0);
        for (k, t) in tau.iter_mut().enumerate() {
            let e = self.config.effort[k];
            if !t.is_finite() {
                // Cannot happen for finite d and a finite model; hold the last torque.
                *t = self.last[k];
            }
            if t.abs() > e {
                *t = t.clamp(-e, e);
                s.clamped_joints += 1;
            }
            let prev = self.last[k];
            if (*t - prev).abs() > step {
                *t = prev + (*t - prev).clamp(-step, step);
                s.rate_limited_joints += 1;
            }
            s.peak_ratio = s.peak_ratio.max(t.abs() / e);
            self.last[k] = *t;
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_dynamics::load_dh_file;

    fn arm(file: &str) -> ArmDynamics {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/arms")
            .join(file);
        ArmDynamics::new(load_dh_file(path).unwrap())
    }

    #[test]
    fn torque_is_jacobian_transpose_of_the_command_within_bounds() {
        let mut a = arm("ur5.toml");
        a.update(&[0.1, -1.0, 1.2, -0.3, 0.8, 0.1], &[0.0; 6])
            .unwrap();
        let mut out = TorqueOutput::new(
            6,
            TorqueConfig {
                effort: a.model().effort_limits(),
                max_rate: f64::INFINITY,
                null_space_damping: 0.0,
            },
        )
        .unwrap();
        let d = Vector6::new(10.0, -5.0, 20.0, 1.0, 0.5, -0.2);
        let mut tau = [0.0; 6];
        let s = out.compute(&a, &d, 1e-3, &mut tau).unwrap();
        let expect = a.jacobian().transpose() * d;
        assert!((nalgebra::DVector::from_column_slice(&tau) - expect).norm() < 1e-12);
        assert_eq!(s.clamped_joints, 0);
    }

    #[test]
    fn effort_and_rate_bounds_hold_and_nan_is_refused() {
        let mut a = arm("ur5.toml");
        a.update(&[0.1, -1.0, 1.2, -0.3, 0.8, 0.1], &[0.0; 6])
            .unwrap();
        let effort = a.model().effort_limits();
        let mut out = TorqueOutput::new(
            6,
            TorqueConfig {
                effort: effort.clone(),
                max_rate: 1000.0,
                null_space_damping: 0.0,
            },
        )
        .unwrap();
        let huge = Vector6::new(1e5, 1e5, 1e5, 1e4, 1e4, 1e4);
        let mut tau = [0.0; 6];
        let s = out.compute(&a, &huge, 1e-3, &mut tau).unwrap();
        // 1000 N·m/s over 1 ms: at most 1 N·m from zero.
        assert!(tau.iter().all(|t| t.abs() <= 1.0 + 1e-12), "{tau:?}");
        assert!(s.rate_limited_joints > 0 && s.clamped_joints > 0);
        for _ in 0..1000 {
            out.compute(&a, &huge, 1e-3, &mut tau).unwrap();
        }
        assert!(
            tau.iter().zip(&effort).all(|(t, e)| t.abs() <= *e),
            "{tau:?}"
        );
        let before = tau;
        let bad = Vector6::new(0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0);
        let err = out.compute(&a, &bad, 1e-3, &mut tau).unwrap_err();
        assert!(
            matches!(err, TorqueError::NonFiniteCommand { index: 1, value } if value.is_nan()),
            "{err}"
        );
        assert_eq!(tau, before, "a refused command must not touch τ");
        assert_eq!(out.last(), &before);
    }

    #[test]
    fn redundant_arm_gets_null_space_damping() {
        let mut a = arm("panda.toml");
        a.update(
            &[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7],
            &[0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.3],
        )
        .unwrap();
        let cfg = |k| TorqueConfig {
            effort: a.model().effort_limits(),
            max_rate: f64::INFINITY,
            null_space_damping: k,
        };
        let (mut plain, mut damped) = (
            TorqueOutput::new(7, cfg(0.0)).unwrap(),
            TorqueOutput::new(7, cfg(5.0)).unwrap(),
        );
        let d = Vector6::new(1.0, 0.0, 2.0, 0.0, 0.1, 0.0);
        let (mut t1, mut t2) = ([0.0; 7], [0.0; 7]);
        plain.compute(&a, &d, 1e-3, &mut t1).unwrap();
        damped.compute(&a, &d, 1e-3, &mut t2).unwrap();
        let diff: Vec<f64> = t1.iter().zip(&t2).map(|(x, y)| y - x).collect();
        assert!(diff.iter().any(|x| x.abs() > 1e-3), "no null-space torque");
        // The difference is dynamically consistent: J M⁻¹ Δτ = 0.
        let mut qdd = [0.0; 7];
        let mut a2 = a.clone();
        a2.forward_dynamics(&diff, &Vector6::zeros(), &mut qdd)
            .unwrap();
        let mut qdd0 = [0.0; 7];
        a2.forward_dynamics(&[0.0; 7], &Vector6::zeros(), &mut qdd0)
            .unwrap();
        let dq: Vec<f64> = qdd.iter().zip(&qdd0).map(|(x, y)| x - y).collect();
        assert!((a.jacobian() * nalgebra::DVector::from_column_slice(&dq)).norm() < 1e-9);
    }

    #[test]
    fn bad_configs_are_refused() {
        let c = |effort: Vec<f64>, rate: f64| {
            TorqueOutput::new(
                2,
                TorqueConfig {
                    effort,
                    max_rate: rate,
                    null_space_damping: 0.0,
                },
            )
        };
        assert!(
            c(vec![1.0], 1.0)
                .unwrap_err()
                .to_string()
                .contains("1 effort limits for 2 joints")
        );
        assert!(
            c(vec![1.0, 0.0], 1.0)
                .unwrap_err()
                .to_string()
                .contains("effort[1]")
        );
        assert!(
            c(vec![1.0, 1.0], f64::NAN)
                .unwrap_err()
                .to_string()
                .contains("max_rate")
        );
    }
}
