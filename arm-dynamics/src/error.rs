//! Errors of model loading and of the per-cycle update.

use std::path::PathBuf;

/// A model file that cannot be turned into an arm. Every variant names the file and,
/// where there is one, the field, so a user can fix the file without reading code.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File that failed.
        file: PathBuf,
        /// Operating-system reason.
        reason: String,
    },
    /// The file is not valid TOML / URDF, or misses a required field.
    #[error("{file}: {reason}")]
    Parse {
        /// File that failed.
        file: PathBuf,
        /// Parser message (it names the field and position).
        reason: String,
    },
    /// A field has a value the model cannot use.
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// File that failed.
        file: PathBuf,
        /// Dotted path of the offending field, e.g. `links[2].mass`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A link named on the command line or in a scenario does not exist.
    #[error("{file}: unknown link `{link}` (links in this file: {known})")]
    UnknownLink {
        /// File searched.
        file: PathBuf,
        /// The missing link.
        link: String,
        /// Comma-separated list of the links that exist.
        known: String,
    },
    /// Base and tip are both links, but the tip does not hang below the base.
    #[error("{file}: link `{tip}` is not below base link `{base}` in the kinematic tree")]
    NotAChain {
        /// File searched.
        file: PathBuf,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
}

/// A per-cycle input that the model refuses. Nothing is updated when this is returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// A vector has the wrong number of entries.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongSize {
        /// Which input (`q`, `qd`, `qdd`, `tau`).
        what: &'static str,
        /// The arm's number of joints.
        expected: usize,
        /// Entries received.
        got: usize,
    },
    /// A NaN or infinite value.
    #[error("{what}[{index}] is not finite ({value})")]
    NotFinite {
        /// Which input.
        what: &'static str,
        /// Index of the first bad entry.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// The joint-space mass matrix is not positive definite (bad inertial parameters).
    #[error("mass matrix is not positive definite: check the link inertias")]
    MassNotPositiveDefinite,
}

/// The Jacobian has lost rank at this configuration, so the task-space inertia
/// Λ = (J M⁻¹ Jᵀ)⁻¹ does not exist (or is numerically meaningless).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "Jacobian is singular: condition estimate of J M⁻¹ Jᵀ is {condition:.3e} (limit {limit:.1e})"
)]
pub struct SingularJacobian {
    /// Condition-number estimate of J M⁻¹ Jᵀ (∞ when its factorisation failed).
    pub condition: f64,
    /// The limit above which the configuration is reported singular.
    pub limit: f64,
}

/// Checks that `v` has `n` finite entries.
pub(crate) fn check_vector(what: &'static str, v: &[f64], n: usize) -> Result<(), StateError> {
    if v.len() != n {
        return Err(StateError::WrongSize {
            what,
            expected: n,
            got: v.len(),
        });
    }
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(StateError::NotFinite { what, index, value });
    }
    Ok(())
}
