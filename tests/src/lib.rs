//! Shared fixtures of coop's cross-crate tests: shipped arm models placed in a cell.

use std::path::PathBuf;

use arm_dynamics::{ArmDynamics, ArmModel, load_arm};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Path of a file under `config/`.
pub fn config(rel: &str) -> PathBuf {
    coop_testkit::paths::config(rel)
}

/// A shipped arm model by file name under `config/arms/` (URDF tip: `tool0`).
pub fn arm_model(file: &str) -> ArmModel {
    load_arm(config(&format!("arms/{file}")), None, Some("tool0")).unwrap()
}

/// The arm mounted at `(x, y, z)` rotated by `yaw` about the world z axis.
pub fn mounted(file: &str, x: f64, y: f64, z: f64, yaw: f64) -> ArmDynamics {
    let base = Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    );
    ArmDynamics::new(arm_model(file).with_base(base))
}
