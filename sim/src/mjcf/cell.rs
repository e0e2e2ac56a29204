//! A scenario's whole cell as MJCF, as the world has it (`World::new`: the true
//! bases, the tools lumped into the last bodies with their errors, the box with its
//! true mass, inertia and pose): the floor, the `[[supports]]` as fixed boxes with
//! their friction, the obstacles, the box as a free body, and at each tip a
//! massless tool body behind a wrist force/torque sensor, with the pad that touches
//! the box.
//!
//! Not yet here: fingers that close by contact (`worlds/mujoco/world.py` holds the
//! box with coop's grasp spring meanwhile), the arms' collision geometry.

use std::fmt::Write;

use crate::scenario::{ObstacleShape, Scenario};

use super::arm::{self, UnphysicalBody};
use super::xml::{escape, num, pose, vec3};

/// Half the pad's thickness, m: its outer face is the tool frame's z = 0 plane (the
/// grasp frame sits on the box's face), the pad behind it. It touches nothing: the
/// grasp is coop's spring (`worlds/mujoco/world.py`), and a stiff contact beside it
/// made the squeeze's loop unstable (a 60 N internal force error within 0.1 s of
/// the grasp, docs/worlds.md); the world measures its distance to the box.
pub const PAD_HALF_THICKNESS: f64 = 0.005;

/// Half the pad's side, m.
pub const PAD_HALF_SIDE: f64 = 0.04;

/// The cell of `scenario` as MJCF, its time step the scenario's physics step.
pub fn cell(scenario: &Scenario) -> Result<String, UnphysicalBody> {
    let world = crate::world::World::new(scenario);
    let mut body = String::new();
    let _ = writeln!(
        body,
        "    <geom name=\"floor\" type=\"plane\" size=\"0 0 1\" rgba=\"0.8 0.8 0.8 1\"/>"
    );
    for (i, s) in scenario.supports.iter().enumerate() {
        let bottom = s.thickness.map_or(0.0, |t| s.top - t).max(0.0);
        let half = [
            0.5 * (s.x[1] - s.x[0]),
            0.5 * (s.y[1] - s.y[0]),
            0.5 * (s.top - bottom),
        ];
        let centre = [
            0.5 * (s.x[0] + s.x[1]),
            0.5 * (s.y[0] + s.y[1]),
            0.5 * (s.top + bottom),
        ];
        let name = s.name.clone().unwrap_or_else(|| format!("support{i}"));
        let _ = writeln!(
            body,
            "    <geom name=\"{}\" type=\"box\" pos=\"{} {} {}\" size=\"{} {} {}\" friction=\"{} 0.005 0.0001\" rgba=\"0.6 0.5 0.4 1\"/>",
            escape(&name),
            num(centre[0]),
            num(centre[1]),
            num(centre[2]),
            num(half[0]),
            num(half[1]),
            num(half[2]),
            num(s.friction)
        );
    }
    for o in &scenario.obstacles {
        let shape = match (o.shape, o.size, o.radius, o.length) {
            (ObstacleShape::Box, Some(e), _, _) => format!(
                "type=\"box\" size=\"{} {} {}\"",
                num(0.5 * e[0]),
                num(0.5 * e[1]),
                num(0.5 * e[2])
            ),
            (ObstacleShape::Cylinder, _, Some(r), Some(l)) => {
                format!("type=\"cylinder\" size=\"{} {}\"", num(r), num(0.5 * l))
            }
            (ObstacleShape::Sphere, _, Some(r), _) => {
                format!("type=\"sphere\" size=\"{}\"", num(r))
            }
            // The scenario's loader refuses an obstacle without its dimensions.
            _ => continue,
        };
        let _ = writeln!(
            body,
            "    <geom name=\"{}\" {shape} {} rgba=\"0.7 0.3 0.3 1\"/>",
            escape(&o.name),
            pose(&o.pose.to_isometry())
        );
    }
    let object = &world.object;
    let size = scenario
        .object_size
        .map(|s| s * 0.5)
        .unwrap_or_else(|| nalgebra::Vector3::repeat(0.05));
    let _ = writeln!(body, "    <body name=\"object\" {}>", pose(&object.pose));
    let _ = writeln!(body, "      <freejoint name=\"object\"/>");
    let _ = writeln!(
        body,
        "      <inertial pos=\"0 0 0\" mass=\"{}\" {}/>",
        num(object.mass),
        arm::principal(&object.inertia)
    );
    let _ = writeln!(
        body,
        "      <geom name=\"object\" type=\"box\" size=\"{}\" rgba=\"0.2 0.4 0.8 1\"/>",
        vec3(&size)
    );
    let _ = writeln!(body, "    </body>");
    let pad = format!(
        "<geom name=\"PAD\" type=\"box\" pos=\"0 0 {}\" size=\"{} {} {}\" contype=\"0\" conaffinity=\"0\" rgba=\"0.1 0.1 0.1 1\"/>",
        num(-PAD_HALF_THICKNESS),
        num(PAD_HALF_SIDE),
        num(PAD_HALF_SIDE),
        num(PAD_HALF_THICKNESS)
    );
    let mut sensors = String::new();
    for i in 0..scenario.arms.len() {
        let p = arm::prefix(i);
        // The tool beyond the wrist sensor: a massless body fixed at the tip (its mass
        // is lumped into the last link, as coop's model has it), so the sensor reads
        // what the box and the pad exert on it, nothing of its own weight.
        let tool = format!(
            "<body name=\"{p}tool\">\n  <site name=\"{p}sensor\"/>\n  {}\n</body>",
            pad.replace("PAD", &format!("{p}pad"))
        );
        arm::write_chain(&mut body, world.arm_dynamics(i).model(), &p, 2, &tool)?;
        let _ = writeln!(
            sensors,
            "    <force name=\"{p}force\" site=\"{p}sensor\"/>\n    <torque name=\"{p}torque\" site=\"{p}sensor\"/>"
        );
    }
    let option = format!(
        "timestep=\"{}\" gravity=\"{}\" integrator=\"implicitfast\" cone=\"elliptic\"",
        num(scenario.physics_step_ns as f64 * 1e-9),
        vec3(&scenario.gravity)
    );
    let sensors = format!("  <sensor>\n{sensors}  </sensor>\n");
    Ok(super::xml::document(
        &scenario.name,
        &option,
        &body,
        &sensors,
    ))
}
