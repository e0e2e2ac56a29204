//! Kinematics and rigid-body dynamics of one serial arm, for coop's agents, the
//! simulator and the `arm-model` inspection tool.
//!
//! # Layout
//! - [`model`]: the arm as a chain of joints and bodies ([`ArmModel`]); every loader
//!   produces it.
//! - [`dh`]: loads a Denavit–Hartenberg table (standard or modified) from TOML.
//! - [`urdf`]: loads a base→tip chain from URDF, lumping fixed and off-chain links.
//! - [`visual`]: shapes attached to the bodies, for viewers (never read by dynamics).
//! - [`collision`]: the collision geometry attached to the bodies, for clearance checks.
//! - [`inertia`]: one body's inertial parameters, transforming and lumping them.
//! - [`spatial`]: spatial inertia about a fixed point, what CRBA sums per body.
//! - [`ArmDynamics`] (in `dynamics`): the per-cycle workspace. Its `update(q, q̇)`
//!   runs forward kinematics and the Jacobian (`kinematics`), CRBA for M and g
//!   (`crba`), RNEA for c and J̇q̇ (`rnea`) and the task-space terms Λ, μ
//!   (`task_space`), all in the world frame and without allocating.
//! - [`friction`]: joint friction (viscous, Coulomb, breakaway), the plant's and a
//!   feed-forward model's.
//! - [`min_jerk()`]: the minimum-jerk timing law every blend in coop uses.
//! - [`ik`]: damped-least-squares inverse kinematics (scenario set-up, task checks).
//! - [`min_norm_joint_rates`]: q̇ = J⁺ v, the joint speeds a tip twist asks.
//! - [`error`]: load errors that name file and field; per-cycle input errors.
//!
//! Conventions (see `docs/conventions.md`): SI units; twists [v; ω] and wrenches
//! [f; m], linear part first; world-frame axes; the tip origin as reference point;
//! gravity (0, 0, −9.81) m/s² unless set.

pub mod collision;
pub mod crba;
pub mod dh;
mod dynamics;
pub mod error;
pub mod friction;
pub mod ik;
pub mod inertia;
mod joint_rates;
mod kinematics;
mod min_jerk;
pub mod model;
mod rnea;
pub mod spatial;
mod task_space;
pub mod urdf;
pub mod visual;

pub use collision::{CollisionShape, Geometry};
pub use dh::{load_dh_file, parse_dh};
pub use dynamics::{ArmDynamics, SINGULAR_CONDITION, STANDARD_GRAVITY, TaskSpace};
pub use error::{LoadError, SingularJacobian, StateError};
pub use friction::{FrictionError, JointFriction};
pub use ik::{IkError, inverse_kinematics};
pub use inertia::RigidInertia;
pub use joint_rates::min_norm_joint_rates;
pub use min_jerk::min_jerk;
pub use model::{ArmModel, Joint, JointKind, JointLimits, torque_ratio};
pub use urdf::{load_urdf_file, parse_urdf};
pub use visual::{Shape, Visual};

use nalgebra::{Matrix3, Vector3};

/// The skew-symmetric matrix S(r) with S(r) f = r × f (`docs/paper.md` erratum 2:
/// the paper's eq. (7) prints x and z swapped).
pub fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// Loads an arm from a file by extension: `.urdf` needs `tip` (and optionally `base`);
/// anything else is read as a DH TOML table.
pub fn load_arm(
    path: impl AsRef<std::path::Path>,
    base: Option<&str>,
    tip: Option<&str>,
) -> Result<ArmModel, LoadError> {
    let path = path.as_ref();
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
    {
        let tip = tip.ok_or_else(|| LoadError::Invalid {
            file: path.to_path_buf(),
            field: "tip".into(),
            reason: "a URDF arm needs the name of its tip link".into(),
        })?;
        load_urdf_file(path, base, tip)
    } else {
        load_dh_file(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skew_matrix_is_the_cross_product() {
        // Erratum 2 (docs/paper.md): the printed eq. (7) swaps x and z and fails this.
        let (r, f) = (Vector3::new(0.3, -1.2, 2.0), Vector3::new(-0.7, 0.4, 1.1));
        assert!((skew(&r) * f - r.cross(&f)).norm() < 1e-15);
        assert_eq!(skew(&r).transpose(), -skew(&r));
    }
}
