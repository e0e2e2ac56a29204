//! `robot_description`: each arm as URDF, written from the model the cell runs (DH or
//! URDF alike), with the bridge's names — links `<arm>/base`, `<arm>/link1` … `<arm>/tool`
//! (the frames it publishes on `/tf`), joints `<arm>/<joint>` (the names in its joint
//! states) — so RViz's and Foxglove's robot models draw the arms straight from `/tf`
//! and the joint states, without a `robot_state_publisher`.

use std::fmt::Write;

use arm_dynamics::model::JointKind;
use arm_dynamics::visual::Shape;
use coop_scene::frames::{base_frame, link_frame, tool_frame};
use coop_scene::geometry::ArmGeometry;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// The joint state name of joint `j` of `arm`.
pub fn joint_name(arm: &str, joint: &str) -> String {
    format!("{arm}/{joint}")
}

fn origin(t: &Isometry3<f64>) -> String {
    let p = t.translation.vector;
    let (r, pi, y) = t.rotation.euler_angles();
    format!(
        "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
        p.x, p.y, p.z, r, pi, y
    )
}

/// The URDF of `arm`: its name is the arm's.
pub fn urdf(arm: &ArmGeometry) -> String {
    let m = &arm.model;
    let name = &arm.name;
    let mut links: Vec<String> = vec![base_frame(name)];
    links.extend((0..m.dof()).map(|i| link_frame(name, i)));
    let mut out = String::new();
    let _ = writeln!(out, "<?xml version=\"1.0\"?>\n<robot name=\"{name}\">");
    for (i, link) in links.iter().enumerate() {
        let _ = writeln!(out, "  <link name=\"{link}\">");
        if i > 0 {
            write_inertial(&mut out, &m.bodies[i - 1]);
        }
        let body = i.checked_sub(1);
        for v in arm.visuals.iter().filter(|v| v.body == body) {
            let geometry = match v.shape {
                Shape::Box { size } => {
                    format!("<box size=\"{} {} {}\"/>", size[0], size[1], size[2])
                }
                Shape::Cylinder { radius, length } => {
                    format!("<cylinder radius=\"{radius}\" length=\"{length}\"/>")
                }
                Shape::Sphere { radius } => format!("<sphere radius=\"{radius}\"/>"),
            };
            let _ = writeln!(
                out,
                "    <visual>{}<geometry>{geometry}</geometry></visual>",
                origin(&v.origin)
            );
        }
        let _ = writeln!(out, "  </link>");
    }
    let _ = writeln!(out, "  <link name=\"{}\"/>", tool_frame(name));
    for (i, j) in m.joints.iter().enumerate() {
        let (folded, kind) = urdf_joint(j);
        let a = j.axis;
        let l = &j.limits;
        let _ = writeln!(
            out,
            "  <joint name=\"{}\" type=\"{kind}\"><parent link=\"{}\"/><child link=\"{}\"/>{}<axis xyz=\"{} {} {}\"/><limit lower=\"{}\" upper=\"{}\" velocity=\"{}\" effort=\"{}\"/></joint>",
            joint_name(name, &j.name),
            links[i],
            links[i + 1],
            origin(&folded),
            a.x,
            a.y,
            a.z,
            finite_or(l.lower, -1e3),
            finite_or(l.upper, 1e3),
            finite_or(l.velocity, 1e3),
            finite_or(l.effort, 1e6),
        );
    }
    let _ = writeln!(
        out,
        "  <joint name=\"{}\" type=\"fixed\"><parent link=\"{}\"/><child link=\"{}\"/>{}</joint>",
        joint_name(name, "tool"),
        links[m.dof()],
        tool_frame(name),
        origin(&m.tip)
    );
    out.push_str("</robot>\n");
    out
}

/// A body's `<inertial>` element.
fn write_inertial(out: &mut String, b: &arm_dynamics::RigidInertia) {
    let c = b.com;
    let j = b.inertia;
    let _ = writeln!(
        out,
        "    <inertial><origin xyz=\"{} {} {}\"/><mass value=\"{}\"/><inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/></inertial>",
        c.x,
        c.y,
        c.z,
        b.mass,
        j[(0, 0)],
        j[(0, 1)],
        j[(0, 2)],
        j[(1, 1)],
        j[(1, 2)],
        j[(2, 2)]
    );
}

/// A joint's origin with its offset (DH models) folded in — URDF moves by q alone —
/// and its URDF type.
fn urdf_joint(j: &arm_dynamics::Joint) -> (Isometry3<f64>, &'static str) {
    // A joint's offset (DH models) folded into its origin: URDF moves by q alone.
    let folded = j.origin
        * match j.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&j.axis, j.offset),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(j.axis.into_inner() * j.offset),
                UnitQuaternion::identity(),
            ),
        };
    let kind = match j.kind {
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
    };
    (folded, kind)
}

/// URDF has no infinities: an unbounded limit is written as a large one.
fn finite_or(v: f64, instead: f64) -> f64 {
    if v.is_finite() { v } else { instead }
}
