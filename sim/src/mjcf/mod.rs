//! MuJoCo models (MJCF) built from coop's own descriptions, so that a second world —
//! one that shares no dynamics code with `arm-dynamics` — can run the same cell
//! (docs/worlds.md). Nothing here is hand-copied from a model file: every body,
//! joint and inertia comes from the [`ArmModel`] the agents use, which is what lets
//! the cross-check (`sim/tests/offline/mujoco_dynamics.rs`) compare MuJoCo's mass
//! matrix, bias forces and Jacobians with `arm-dynamics`' to 1e-9.
//!
//! - [`arm`]: one arm's kinematic chain as nested bodies (joints, inertias, the tip
//!   as a site);
//! - [`cell`]: a scenario's whole cell as the world has it (supports, obstacles, the
//!   box as a free body, the arms with their tools' pads);
//! - [`xml`]: number and pose formatting, exact to the last bit.

pub mod arm;
pub mod cell;
pub mod xml;

use arm_dynamics::ArmModel;
use nalgebra::Vector3;

/// A model of `arms` alone (no object, no floor), each under the world body at its
/// base, with `gravity`: what the dynamics cross-check loads. Arm `i`'s names start
/// with `arm{i}_` ([`arm::prefix`]).
pub fn arms_only(
    name: &str,
    arms: &[ArmModel],
    gravity: &Vector3<f64>,
) -> Result<String, arm::UnphysicalBody> {
    let mut body = String::new();
    for (i, a) in arms.iter().enumerate() {
        arm::write_chain(&mut body, a, &arm::prefix(i), 2, "")?;
    }
    Ok(format!(
        "<mujoco model=\"{}\">\n  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>\n  <option timestep=\"0.001\" gravity=\"{}\" integrator=\"implicitfast\"/>\n  <worldbody>\n{body}  </worldbody>\n</mujoco>\n",
        xml::escape(name),
        xml::vec3(gravity),
    ))
}
