//! Controller configuration as it appears in scenario files (`[controller]`), and its
//! validation.

use nalgebra::Vector6;
use serde::Deserialize;

use crate::law::grasp::{RightInverse, Topology};
use crate::law::orientation::OrientationErrorKind;

/// Diagonal gains of eq. (34). Each is six numbers: x, y, z, then rx, ry, rz.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// K_p: absolute pose stiffness (1/s²).
    pub kp: [f64; 6],
    /// K_v: absolute velocity gain (1/s).
    pub kv: [f64; 6],
    /// M: internal-loop mass, per pair (kg, kg·m²).
    pub m: [f64; 6],
    /// D: internal-loop damping, per pair (N·s/m, N·m·s/rad).
    pub d: [f64; 6],
}

impl Gains {
    /// Critically damped absolute loop with natural frequency ω (K_p = ω², K_v = 2ω)
    /// and the given internal impedance.
    pub fn critically_damped(omega: f64, m: [f64; 6], d: [f64; 6]) -> Self {
        Self {
            kp: [omega * omega; 6],
            kv: [2.0 * omega; 6],
            m,
            d,
        }
    }
    pub(crate) fn vectors(&self) -> [Vector6<f64>; 4] {
        [self.kp, self.kv, self.m, self.d].map(|g| Vector6::from_column_slice(&g))
    }
}

/// Which right inverse of W (`docs/paper.md`, choices the paper leaves open: W†).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InverseKind {
    /// W‡ with load-sharing weights (default: equal).
    #[default]
    NonSqueezing,
    /// Moore–Penrose W† = Wᵀ(WWᵀ)⁻¹.
    MoorePenrose,
}

/// Task-space coordinates of eq. (18–24).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// Twists, E = I (the paper's remark after eq. 25); the default.
    #[default]
    Twist,
    /// Roll–pitch–yaw coordinates x_i = [p; φ] with E(x) of eq. (21).
    RollPitchYaw,
}

/// Everything that shapes the control law.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Gains of eq. (34).
    pub gains: Gains,
    /// Orientation error of the absolute loop.
    #[serde(default)]
    pub orientation_error: OrientationErrorKind,
    /// Pairs that define the internal forces.
    #[serde(default)]
    pub topology: Topology,
    /// Right inverse of W.
    #[serde(default)]
    pub inverse: InverseKind,
    /// Load-sharing weights λ_i for the non-squeezing inverse (default 1/K each).
    #[serde(default)]
    pub weights: Option<Vec<f64>>,
    /// Coordinates of the decoupling law.
    #[serde(default)]
    pub formulation: Formulation,
    /// Include Ṫ ẋ in eq. (32) (leaving it out is only for comparison).
    #[serde(default = "yes")]
    pub velocity_product_compensation: bool,
    /// Integral action on the absolute and internal errors (`[controller.integral]`;
    /// none by default, as in the paper).
    #[serde(default)]
    pub integral: Option<IntegralGains>,
}

fn yes() -> bool {
    true
}

/// A configuration value the controller cannot run with; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct ConfigError {
    /// Dotted field path below `[controller]`, e.g. `gains.kp[3]`.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl ControllerConfig {
    /// Default choices with the given gains.
    pub fn with_gains(gains: Gains) -> Self {
        Self {
            gains,
            orientation_error: OrientationErrorKind::default(),
            topology: Topology::default(),
            inverse: InverseKind::default(),
            weights: None,
            formulation: Formulation::default(),
            velocity_product_compensation: true,
            integral: None,
        }
    }

    /// Checks gains are positive definite (every diagonal entry finite and > 0) and
    /// builds the right inverse for `k` arms.
    pub fn right_inverse(&self, k: usize) -> Result<RightInverse, ConfigError> {
        let g = &self.gains;
        for (name, values) in [("kp", g.kp), ("kv", g.kv), ("m", g.m), ("d", g.d)] {
            if let Some((i, v)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                return Err(ConfigError {
                    field: format!("gains.{name}[{i}]"),
                    reason: format!(
                        "{v} is not a positive number: the gain matrices must be positive definite"
                    ),
                });
            }
        }
        if let Some(i) = &self.integral {
            i.check(g)?;
        }
        let err = |reason: String| ConfigError {
            field: "weights".into(),
            reason,
        };
        match (self.inverse, &self.weights) {
            (InverseKind::MoorePenrose, Some(_)) => {
                Err(err("weights apply to the non-squeezing inverse only".into()))
            }
            (InverseKind::MoorePenrose, None) => Ok(RightInverse::MoorePenrose),
            (InverseKind::NonSqueezing, None) => Ok(crate::law::grasp::Grasp::equal_weights(k)),
            (InverseKind::NonSqueezing, Some(w)) => {
                if w.len() != k {
                    return Err(err(format!("{} weights for {k} arms", w.len())));
                }
                if w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(err("each weight must be a finite number ≥ 0".into()));
                }
                let sum: f64 = w.iter().sum();
                if (sum - 1.0).abs() > 1e-9 {
                    return Err(err(format!("weights sum to {sum}, not 1")));
                }
                Ok(RightInverse::NonSqueezing { weights: w.clone() })
            }
        }
    }
}

/// `[controller.integral]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegralGains {
    /// K_I on the absolute pose error, per axis, 1/s³.
    #[serde(default)]
    pub absolute: [f64; 6],
    /// K_H on the internal wrench error, per axis, 1/s.
    #[serde(default)]
    pub internal: [f64; 6],
    /// Bound on |K_I ∫ e_a| per axis, m/s² and rad/s².
    #[serde(default = "default_absolute_limit")]
    pub absolute_limit: [f64; 6],
    /// Bound on |K_H ∫ e_h| per axis, N and N·m.
    #[serde(default = "default_internal_limit")]
    pub internal_limit: [f64; 6],
    /// A reset decays the integral terms with this time constant, s.
    #[serde(default = "default_reset_time")]
    pub reset_time: f64,
}

fn default_absolute_limit() -> [f64; 6] {
    [2.0; 6]
}
fn default_internal_limit() -> [f64; 6] {
    [10.0, 10.0, 10.0, 1.0, 1.0, 1.0]
}
fn default_reset_time() -> f64 {
    0.1
}

impl IntegralGains {
    /// Checks signs and bounds; `kp`, `kv`, `m`, `d` are eq. (34)'s gains.
    pub fn check(&self, gains: &Gains) -> Result<(), ConfigError> {
        let err = |field: String, reason: String| ConfigError { field, reason };
        for (name, v) in [
            ("absolute", self.absolute),
            ("internal", self.internal),
            ("absolute_limit", self.absolute_limit),
            ("internal_limit", self.internal_limit),
        ] {
            if let Some((i, x)) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !(x.is_finite() && **x >= 0.0))
            {
                return Err(err(
                    format!("integral.{name}[{i}]"),
                    format!("{x} must be ≥ 0"),
                ));
            }
        }
        if !(self.reset_time.is_finite() && self.reset_time > 0.0) {
            let reason = format!("{} must be a positive number", self.reset_time);
            return Err(err("integral.reset_time".into(), reason));
        }
        for i in 0..6 {
            if self.absolute[i] >= gains.kv[i] * gains.kp[i] {
                let reason = format!(
                    "{} ≥ kv·kp = {}: the absolute loop would be unstable",
                    self.absolute[i],
                    gains.kv[i] * gains.kp[i]
                );
                return Err(err(format!("integral.absolute[{i}]"), reason));
            }
            if self.internal[i] >= gains.d[i] / gains.m[i] {
                let reason = format!(
                    "{} ≥ d/m = {}: the internal loop would be unstable",
                    self.internal[i],
                    gains.d[i] / gains.m[i]
                );
                return Err(err(format!("integral.internal[{i}]"), reason));
            }
        }
        Ok(())
    }
}
