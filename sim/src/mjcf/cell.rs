//! A scenario's whole cell as MJCF, as the world has it (`World::new`: the true
//! bases, the tools lumped into the last bodies with their errors, the box with its
//! true mass, inertia and pose): the floor, the `[[supports]]` as fixed boxes with
//! their friction, the obstacles, the box as a free body, and at each tip a
//! massless tool body behind a wrist force/torque sensor, with the palm's pad and
//! two fingers that close on the box by contact ([`super::fingers`]).
//!
//! The arms collide by coop's own collision model ([`super::shapes`]).

use std::fmt::Write;

use crate::scenario::{ObstacleShape, Scenario};

use super::arm::{self, UnphysicalBody};
use super::fingers::{Fingers, SOLIMP, SOLREF};
use super::shapes::{self, Bits};
use super::xml::{escape, num, pose, vec3};

/// Half the palm pad's thickness, m: its outer face is the tool frame's z = 0 plane
/// (the grasp frame sits on the box's face), the pad behind it. It touches nothing:
/// the fingers hold the box, or coop's spring does (`worlds/mujoco/world.py`), and
/// a stiff palm contact beside the spring made the squeeze's loop unstable (a 60 N
/// internal force error within 0.1 s of the grasp, docs/worlds.md); the world
/// measures its distance to the box for the spring's capture.
pub const PAD_HALF_THICKNESS: f64 = 0.005;

/// Half the pad's side, m.
pub const PAD_HALF_SIDE: f64 = 0.04;

/// The object's half-edges, m: its `size`, or — a scenario that gives none (its
/// object is a mass at the grasps) — the box whose faces pass through the grasp
/// frames, at least 5 cm from its centre on every axis, so that fingers have faces
/// to close on.
pub fn half_size(scenario: &Scenario) -> nalgebra::Vector3<f64> {
    scenario.object_size.map(|s| s * 0.5).unwrap_or_else(|| {
        scenario
            .arms
            .iter()
            .fold(nalgebra::Vector3::repeat(0.05), |h, a| {
                h.zip_map(&a.grasp.translation.vector, |h, p| h.max(p.abs()))
            })
    })
}

/// The cell of `scenario` as MJCF, its time step the scenario's physics step.
pub fn cell(scenario: &Scenario) -> Result<String, UnphysicalBody> {
    let world = crate::world::World::new(scenario);
    let bits = Bits::new(scenario.arms.len());
    let cell = bits.cell();
    let mut body = String::new();
    // The floor catches a dropped object; the arms stand on it (their first links
    // reach into it), so they do not collide with it.
    let _ = writeln!(
        body,
        "    <geom name=\"floor\" type=\"plane\" size=\"0 0 1\" contype=\"1\" conaffinity=\"1\" rgba=\"0.8 0.8 0.8 1\"/>"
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
            "    <geom name=\"{}\" type=\"box\" pos=\"{} {} {}\" size=\"{} {} {}\" friction=\"{} 0.005 0.0001\" priority=\"1\" solref=\"{SOLREF}\" solimp=\"{SOLIMP}\" {cell} rgba=\"0.6 0.5 0.4 1\"/>",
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
            "    <geom name=\"{}\" {shape} {} {cell} rgba=\"0.7 0.3 0.3 1\"/>",
            escape(&o.name),
            pose(&o.pose.to_isometry())
        );
    }
    let object = &world.object;
    let size = half_size(scenario);
    // An object without a `size` has no shape in coop's collision model either: its
    // box here is only the faces the fingers close on, which the arms pass through.
    let object_bits = if scenario.object_size.is_some() {
        cell.clone()
    } else {
        "contype=\"1\" conaffinity=\"1\"".to_string()
    };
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
        "      <geom name=\"object\" type=\"box\" size=\"{}\" {object_bits} rgba=\"0.2 0.4 0.8 1\"/>",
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
    let mut actuators = String::new();
    let mut assets = String::new();
    let mut excludes = String::new();
    let mut equalities = String::new();
    for (i, a) in scenario.arms.iter().enumerate() {
        let p = arm::prefix(i);
        let fingers = Fingers::new(&(size * 2.0), &a.grasp, scenario.fingers);
        // The gripper's moving parts are bodies of their own: their mass and centre
        // of mass out of the tool lumped into the last link (their rotational
        // inertia stays), where what is left is still a rigid body. A light last
        // link with no tool to take them from (the FR3's) keeps them, weightless
        // (compensated, as a robot compensates a load it is told of): their
        // inertia alone is a model error.
        let mut model = world.arm_dynamics(i).model().clone();
        let gripper = fingers
            .mass_point(&scenario.grasp_stiffness)
            .transformed(&model.tip);
        let last = model.bodies.len() - 1;
        let rest = model.bodies[last].removed(&gripper).filter(arm::rigid);
        let weightless = rest.is_none();
        if let Some(rest) = rest {
            model.bodies[last] = rest;
        }
        // What the mount's springs hang from: the tip as the arm starts.
        let tip = arm::apparent_inertia(&model, &a.q_start).map_err(|e| UnphysicalBody {
            model: a.model.name.clone(),
            body: "tip".into(),
            reason: format!("its start joints: {e}"),
        })?;
        // The tool beyond the wrist sensor: a massless body fixed at the tip (its mass
        // is lumped into the last link, as coop's model has it), so the sensor reads
        // what the box exerts on it through the fingers, and the fingers' own weight.
        let tool = format!(
            "<body name=\"{p}tool\">\n  <site name=\"{p}sensor\"/>\n  {}\n{}</body>",
            pad.replace("PAD", &format!("{p}pad")),
            fingers.gripper(
                &p,
                (&scenario.grasp_stiffness, &scenario.grasp_damping),
                &tip,
                &bits.pads(i),
                weightless
            )
        );
        actuators.push_str(&fingers.actuators(&p));
        equalities.push_str(&fingers.coupling(&p));
        // coop's collision model of the arm, body by body (base first).
        let shapes = coop_collision::arm::ArmShapes::of(&a.model, a.collision_radius);
        let links = bits.links(i);
        let names = |k: usize| arm::body_name(&a.model, k);
        let geoms: Vec<String> = std::iter::once(shapes::geoms(
            &shapes.base,
            &format!("{p}{}", a.model.base_name),
            &links,
            &mut assets,
        ))
        .chain(shapes.bodies.iter().enumerate().map(|(k, parts)| {
            shapes::geoms(parts, &format!("{p}{}", names(k)), &links, &mut assets)
        }))
        .collect();
        // The plant's joint friction (`[plant]`): what two-arm-real's agents
        // compensate has to be there.
        let drag = arm::JointDrag::of(&scenario.plant.joint_friction_model(model.dof()));
        arm::write_chain(&mut body, &model, &p, 2, &tool, &geoms, &drag)?;
        // The link the gripper is on touches the object it holds, as coop's
        // allowed-collision rules have it (the flange at the face it grasps): not a
        // collision, and no path for the squeeze beside the wrist sensor.
        let _ = writeln!(
            excludes,
            "    <exclude body1=\"{}\" body2=\"object\"/>",
            escape(&format!("{p}{}", names(a.model.dof() - 1)))
        );
        let _ = writeln!(
            sensors,
            "    <force name=\"{p}force\" site=\"{p}sensor\"/>\n    <torque name=\"{p}torque\" site=\"{p}sensor\"/>"
        );
    }
    let option = format!(
        "timestep=\"{}\" gravity=\"{}\" integrator=\"implicitfast\" cone=\"elliptic\" impratio=\"10\" noslip_iterations=\"10\"",
        num(scenario.physics_step_ns as f64 * 1e-9),
        vec3(&scenario.gravity)
    );
    let after = format!(
        "  <asset>\n{assets}  </asset>\n  <contact>\n{excludes}  </contact>\n  <equality>\n{equalities}  </equality>\n  <actuator>\n{actuators}  </actuator>\n  <sensor>\n{sensors}  </sensor>\n"
    );
    Ok(super::xml::document(&scenario.name, &option, &body, &after))
}
