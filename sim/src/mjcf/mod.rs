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
//! - [`fingers`]: the gripper's two fingers that grasp by contact;
//! - [`shapes`]: the arms' collision geometry, coop's collision model's solids;
//! - [`xml`]: number and pose formatting, exact to the last bit;
//! - [`world_job`]: what the MuJoCo world process reads beside the model.

pub mod arm;
pub mod cell;
pub mod fingers;
pub mod shapes;
pub mod xml;

use std::path::{Path, PathBuf};

use anyhow::Context;
use arm_dynamics::ArmModel;
use nalgebra::Vector3;

use crate::scenario::Scenario;
use crate::world_core::TRUTH_EVERY;

/// Writes `scenario`'s cell into `dir`: `NAME.xml` ([`cell::cell`]) and beside it
/// `NAME.world.json` ([`world_job`]); the paths of both, model first.
pub fn write(scenario: &Scenario, dir: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    if scenario.plant.gravity_by_robot {
        anyhow::bail!(
            "{}: [plant] gravity_by_robot: the MuJoCo world applies the torques as sent and compensates no gravity for the arms; run it in coop's world",
            scenario.file.display()
        );
    }
    let name = format!("{}.xml", scenario.name);
    let model = dir.join(&name);
    let xml = cell::cell(scenario)?;
    std::fs::write(&model, xml).with_context(|| format!("writing {}", model.display()))?;
    let job = dir.join(format!("{}.world.json", scenario.name));
    let text = serde_json::to_string_pretty(&world_job(scenario, &name))?;
    std::fs::write(&job, text).with_context(|| format!("writing {}", job.display()))?;
    Ok((model, job))
}

/// What `worlds/mujoco/world.py` needs beside the model `mjcf_file` (a file name in
/// the same folder): the control period, s; every `TRUTH_EVERY` periods a truth; the distance within which a closing gripper takes hold, m, and
/// the grasp spring's stiffness and damping (grasp-frame axes); the fingers' joint
/// positions touching and closed, their grip force and friction; the seed and
/// the `[sensors]` imperfections, and each arm's true tool; whether the box
/// starts held (a scripted carry); per arm its joint-name prefix, start joints and
/// effort limits and its actuators' lag and ripple (`[plant]`).
pub fn world_job(scenario: &Scenario, mjcf_file: &str) -> serde_json::Value {
    let world = crate::world::World::new(scenario);
    let s = &scenario.sensors;
    serde_json::json!({
        "mjcf": mjcf_file,
        "control_period": scenario.control_period_ns as f64 * 1e-9,
        "truth_every": TRUTH_EVERY,
        "capture_m": scenario.capture.position,
        "grasp_stiffness": scenario.grasp_stiffness,
        "grasp_damping": scenario.grasp_damping,
        // The fingers that grasp by contact (`fingers`): each finger's joint where
        // its pad touches the face and where a closed one aims, m.
        "fingers": {
            "touching": scenario.fingers.opening,
            "closed": fingers::travel(&scenario.fingers),
            "grip_force_n": scenario.fingers.grip_force,
            "friction": scenario.fingers.friction,
        },
        // The wrist and joint sensors' imperfections (`[sensors]`), seeded.
        "seed": scenario.seed,
        "sensors": {
            "force_noise": s.force_noise,
            "force_bias": s.force_bias,
            "force_drift": s.force_drift,
            "tool_weight": s.tool_weight,
            "force_lowpass_hz": s.force_lowpass_hz,
            "encoder_noise": s.encoder_noise,
            "encoder_resolution": s.encoder_resolution,
            "joint_velocity": s.joint_velocity,
            "velocity_noise": s.velocity_noise,
        },
        // A scripted carry starts with the box held (as coop's world starts it).
        "start_held": scenario.service.is_none(),
        "arms": scenario.arms.iter().enumerate().map(|(i, a)| serde_json::json!({
            "prefix": arm::prefix(i),
            "q_start": a.q_start,
            "effort": a.model.effort_limits(),
            // The true tool (what a sensor with `tool_weight` reads): mass, kg, and
            // centre of mass in the tip frame, m.
            "tool": world.arms[i].tool.as_ref().map(|t| serde_json::json!({
                "mass": t.mass, "com": [t.com.x, t.com.y, t.com.z],
            })),
            // The joints' friction (`[plant]`), the law the world applies at every
            // step (the model's `damping` and `frictionloss` are MuJoCo's own
            // approximation of it, for the model on its own).
            "friction": plant_friction(&scenario.plant, a.model.dof()),
            // The actuators' imperfections (`[plant]`).
            "actuation": {
                "lag_s": scenario.plant.actuator_lag,
                "ripple": scenario.plant.torque_ripple,
                "ripple_periods": scenario.plant.ripple_periods,
            },
        })).collect::<Vec<_>>(),
    })
}

/// The `[plant]` friction of an arm of `dof` joints as the world job carries it
/// (viscous with `joint_friction`, Coulomb, breakaway, its two velocities), or null
/// where it has none.
fn plant_friction(plant: &crate::scenario::PlantToml, dof: usize) -> serde_json::Value {
    let f = plant.joint_friction_model(dof);
    if f.is_zero() {
        return serde_json::Value::Null;
    }
    serde_json::json!({
        "viscous": f.viscous,
        "coulomb": f.coulomb,
        "stiction": f.stiction,
        "stribeck_velocity": f.stribeck_velocity,
        "smoothing_velocity": f.smoothing_velocity,
    })
}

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
        arm::write_chain(&mut body, a, &arm::prefix(i), 2, "", &[], &[])?;
    }
    Ok(xml::document(
        name,
        &format!(
            "timestep=\"0.001\" gravity=\"{}\" integrator=\"implicitfast\"",
            xml::vec3(gravity)
        ),
        &body,
        "",
    ))
}
