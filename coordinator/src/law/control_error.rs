//! Why a step of the control law produced no commands (`control_law.rs`, `rpy.rs`).

/// Why a control step produced no commands. The previous commands stay available.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// Not one input per arm.
    #[error("expected {expected} arm inputs, got {got}")]
    WrongArmCount {
        /// K.
        expected: usize,
        /// Inputs given.
        got: usize,
    },
    /// The reference has the wrong number of internal wrenches.
    #[error("reference has {got} internal wrenches, expected {expected} (one per pair)")]
    WrongPairCount {
        /// K − 1.
        expected: usize,
        /// Wrenches given.
        got: usize,
    },
    /// NaN or ∞ in an arm's input.
    #[error("arm {arm}: {field} is not finite")]
    NonFiniteInput {
        /// Zero-based arm index.
        arm: usize,
        /// Offending field.
        field: &'static str,
    },
    /// NaN or ∞ in the reference.
    #[error("reference is not finite")]
    NonFiniteReference,
    /// The command came out non-finite (it is withheld, never sent to a torque).
    #[error("command for arm {arm} is not finite")]
    NonFiniteCommand {
        /// Zero-based arm index.
        arm: usize,
    },
    /// Roll–pitch–yaw formulation at its singularity (pitch = ±π/2).
    #[error("arm {arm}: roll–pitch–yaw coordinates are singular (pitch {pitch:.4} rad)")]
    RpySingular {
        /// Zero-based arm index.
        arm: usize,
        /// The arm's pitch angle.
        pitch: f64,
    },
}
