//! The frame tree (`/tf`): the world, each arm's base and links down to its tool, the
//! object as estimated, as referenced and (in simulation) as it truly is, and the
//! grasp frames on the estimated object. Parent → child, as ROS's TF has it.

use foxglove::messages::{FrameTransform, FrameTransforms};
use nalgebra::Isometry3;

use crate::convert::{quaternion, timestamp, vector};
use crate::geometry::{ArmGeometry, CellGeometry};

/// The fixed frame everything hangs from.
pub const WORLD: &str = "world";
/// The object as the coordinator estimates it from the arms (the absolute frame).
pub const OBJECT_ESTIMATED: &str = "object/estimated";
/// Where the task wants the object now.
pub const OBJECT_REFERENCE: &str = "object/reference";
/// Where the object truly is (simulation only).
pub const OBJECT_TRUE: &str = "object/true";

/// Arm `arm`'s base frame.
pub fn base_frame(arm: &str) -> String {
    format!("{arm}/base")
}
/// The frame of arm `arm`'s body `body` (0-based: `link1` is moved by the first joint).
pub fn link_frame(arm: &str, body: usize) -> String {
    format!("{arm}/link{}", body + 1)
}
/// Arm `arm`'s tip (tool) frame.
pub fn tool_frame(arm: &str) -> String {
    format!("{arm}/tool")
}
/// Arm `arm`'s grasp frame on the estimated object.
pub fn grasp_frame(arm: &str) -> String {
    format!("{arm}/grasp")
}

fn transform(stamp_ns: u64, parent: &str, child: String, t: &Isometry3<f64>) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(stamp_ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child,
        translation: Some(vector(&t.translation.vector)),
        rotation: Some(quaternion(&t.rotation)),
    }
}

/// An arm's chain at joint positions `q`: world → base → link1 → … → tool.
pub fn arm_transforms(stamp_ns: u64, arm: &ArmGeometry, q: &[f64], out: &mut Vec<FrameTransform>) {
    let m = &arm.model;
    out.push(transform(stamp_ns, WORLD, base_frame(&arm.name), &m.base));
    let mut parent = base_frame(&arm.name);
    for (i, (j, &qi)) in m.joints.iter().zip(q).enumerate() {
        let child = link_frame(&arm.name, i);
        out.push(transform(
            stamp_ns,
            &parent,
            child.clone(),
            &(j.origin * j.motion(qi)),
        ));
        parent = child;
    }
    if q.len() >= m.dof() {
        out.push(transform(stamp_ns, &parent, tool_frame(&arm.name), &m.tip));
    }
}

/// What the frame tree is built from at one instant.
pub struct FrameInputs<'a> {
    /// Per arm, its joint positions (`None`: not heard from; its chain is left out).
    pub q: Vec<Option<&'a [f64]>>,
    /// The estimated object pose.
    pub estimated: Isometry3<f64>,
    /// The reference pose.
    pub reference: Isometry3<f64>,
    /// The true object pose, when known.
    pub truth: Option<Isometry3<f64>>,
}

/// Every frame of the cell at `stamp_ns`.
pub fn frame_transforms(
    stamp_ns: u64,
    cell: &CellGeometry,
    at: &FrameInputs<'_>,
) -> FrameTransforms {
    let mut out = Vec::new();
    for (arm, q) in cell.arms.iter().zip(&at.q) {
        if let Some(q) = q {
            arm_transforms(stamp_ns, arm, q, &mut out);
        }
    }
    out.push(transform(
        stamp_ns,
        WORLD,
        OBJECT_ESTIMATED.into(),
        &at.estimated,
    ));
    out.push(transform(
        stamp_ns,
        WORLD,
        OBJECT_REFERENCE.into(),
        &at.reference,
    ));
    if let Some(t) = &at.truth {
        out.push(transform(stamp_ns, WORLD, OBJECT_TRUE.into(), t));
    }
    for arm in &cell.arms {
        out.push(transform(
            stamp_ns,
            OBJECT_ESTIMATED,
            grasp_frame(&arm.name),
            &arm.grasp,
        ));
    }
    FrameTransforms { transforms: out }
}
