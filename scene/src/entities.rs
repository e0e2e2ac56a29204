//! The scene (`/scene`): shapes on the arms' link frames, the object as it truly is,
//! as estimated and as referenced, the tables, arrows for the forces, the paths, and
//! the cell's state as text. Every entity is replaced by id each update.

use arm_dynamics::Shape;
use foxglove::messages::{
    ArrowPrimitive, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive, line_primitive,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::convert::{aligning, color, pose, timestamp, vector};
use crate::frames::{self, WORLD};
use crate::geometry::CellGeometry;

/// Colours, chosen to be told apart at a glance: measured things warm, desired ones
/// green, the estimate blue.
pub mod palette {
    /// An arm's housings when its file names no colour.
    pub const HOUSING: [f64; 4] = [0.33, 0.55, 0.75, 1.0];
    /// An arm's tubes when its file names no colour.
    pub const TUBE: [f64; 4] = [0.78, 0.78, 0.80, 1.0];
    /// The object as it truly is.
    pub const OBJECT: [f64; 4] = [0.85, 0.55, 0.25, 1.0];
    /// The estimated object (edges).
    pub const ESTIMATED: [f64; 4] = [0.15, 0.45, 0.95, 1.0];
    /// The reference (a ghost box, the reference path, desired forces).
    pub const DESIRED: [f64; 4] = [0.15, 0.75, 0.30, 0.35];
    /// A measured grasp wrench.
    pub const WRENCH: [f64; 4] = [0.95, 0.80, 0.10, 1.0];
    /// The measured internal force.
    pub const INTERNAL: [f64; 4] = [0.90, 0.25, 0.20, 1.0];
    /// The travelled path.
    pub const TRAVELLED: [f64; 4] = [0.90, 0.25, 0.20, 1.0];
    /// Tables.
    pub const TABLE: [f64; 4] = [0.55, 0.45, 0.35, 1.0];
    /// Text.
    pub const TEXT: [f64; 4] = [1.0, 1.0, 1.0, 1.0];
    /// The closest checked pair's segment and its label.
    pub const CLEARANCE: [f64; 4] = [1.0, 0.55, 0.0, 1.0];
}

/// Arrow length per newton of force, m/N (20 N draws 10 cm).
pub const ARROW_M_PER_N: f64 = 0.005;
/// Forces below this are not drawn, N.
pub const ARROW_MIN_N: f64 = 0.5;

/// What the dynamic part of the scene is drawn from at one instant (world frame).
pub struct SceneInputs<'a> {
    /// Estimated object pose.
    pub estimated: Isometry3<f64>,
    /// Reference object pose.
    pub reference: Isometry3<f64>,
    /// True object pose (simulation).
    pub truth: Option<Isometry3<f64>>,
    /// Per arm: its tool position and the measured force on it (arms not heard from
    /// are `None`).
    pub grasp_forces: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
    /// Per pair: the internal force measured and desired, object frame.
    pub internal: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// The reference path and the travelled one, world frame.
    pub reference_path: &'a [Vector3<f64>],
    /// The path travelled (the true one in simulation, else the estimated).
    pub travelled_path: &'a [Vector3<f64>],
    /// Lines of text: the mode, the task, the links.
    pub text: String,
    /// The closest checked pair (`docs/safety.md`): its closest points, world frame,
    /// and its label (the pair and the distance).
    pub clearance: Option<([Vector3<f64>; 2], String)>,
}

fn entity(stamp_ns: u64, frame: &str, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: frame.to_string(),
        id,
        frame_locked: true,
        ..Default::default()
    }
}

fn cube(at: &Isometry3<f64>, size: &Vector3<f64>, rgba: [f64; 4]) -> CubePrimitive {
    CubePrimitive {
        pose: Some(pose(at)),
        size: Some(vector(size)),
        color: Some(color(rgba)),
    }
}

/// An arrow from `tail` along `v` (world frame), drawn when `|v|` ≥ [`ARROW_MIN_N`].
fn arrow(
    tail: &Vector3<f64>,
    v: &Vector3<f64>,
    diameter: f64,
    rgba: [f64; 4],
) -> Option<ArrowPrimitive> {
    let n = v.norm();
    if n.is_nan() || n < ARROW_MIN_N {
        return None;
    }
    let length = n * ARROW_M_PER_N;
    // Foxglove's arrow points along its pose's +x.
    let rotation = aligning(&Vector3::x_axis(), v, &Vector3::z_axis());
    let head = (0.25 * length).min(0.03);
    Some(ArrowPrimitive {
        pose: Some(pose(&Isometry3::from_parts((*tail).into(), rotation))),
        shaft_length: length - head,
        shaft_diameter: diameter,
        head_length: head,
        head_diameter: 2.5 * diameter,
        color: Some(color(rgba)),
    })
}

fn line(points: &[Vector3<f64>], rgba: [f64; 4], thickness: f64) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(&Isometry3::identity())),
        thickness,
        scale_invariant: true,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p.x,
                y: p.y,
                z: p.z,
            })
            .collect(),
        color: Some(color(rgba)),
        ..Default::default()
    }
}

/// The twelve edges of a box of edges `size`, centred on its frame.
fn box_edges(size: &Vector3<f64>, rgba: [f64; 4]) -> LinePrimitive {
    let h = size / 2.0;
    let corner = |i: usize| Point3 {
        x: if i & 1 == 0 { -h.x } else { h.x },
        y: if i & 2 == 0 { -h.y } else { h.y },
        z: if i & 4 == 0 { -h.z } else { h.z },
    };
    let mut points = Vec::new();
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                points.push(corner(i));
                points.push(corner(i | bit));
            }
        }
    }
    LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: Some(pose(&Isometry3::identity())),
        thickness: 3.0,
        scale_invariant: true,
        points,
        color: Some(color(rgba)),
        ..Default::default()
    }
}

/// The arms' shapes, one entity per body (and the base), locked to its frame.
fn arm_entities(stamp_ns: u64, cell: &CellGeometry, out: &mut Vec<SceneEntity>) {
    for arm in &cell.arms {
        let mut per_body: Vec<SceneEntity> = (0..=arm.model.dof())
            .map(|b| {
                let frame = match b {
                    0 => frames::base_frame(&arm.name),
                    b => frames::link_frame(&arm.name, b - 1),
                };
                entity(stamp_ns, &frame, format!("{frame}/shapes"))
            })
            .collect();
        for v in &arm.visuals {
            let e = &mut per_body[v.body.map_or(0, |b| b + 1)];
            match v.shape {
                Shape::Box { size } => e.cubes.push(cube(
                    &v.origin,
                    &size.into(),
                    v.rgba.unwrap_or(palette::TUBE),
                )),
                Shape::Cylinder { radius, length } => e.cylinders.push(CylinderPrimitive {
                    pose: Some(pose(&v.origin)),
                    size: Some(vector(&Vector3::new(2.0 * radius, 2.0 * radius, length))),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(color(v.rgba.unwrap_or(palette::HOUSING))),
                }),
                Shape::Sphere { radius } => e.spheres.push(SpherePrimitive {
                    pose: Some(pose(&v.origin)),
                    size: Some(vector(&Vector3::repeat(2.0 * radius))),
                    color: Some(color(v.rgba.unwrap_or(palette::TUBE))),
                }),
            }
        }
        out.extend(
            per_body.into_iter().filter(|e| {
                !(e.cubes.is_empty() && e.cylinders.is_empty() && e.spheres.is_empty())
            }),
        );
    }
}

/// The object three times: as it truly is (in simulation, `with_truth`), as the
/// coordinator estimates it (solid without the truth), and where it should be.
fn object_entities(
    stamp_ns: u64,
    size: &Vector3<f64>,
    with_truth: bool,
    entities: &mut Vec<SceneEntity>,
) {
    let here = Isometry3::identity();
    if with_truth {
        let mut e = entity(stamp_ns, frames::OBJECT_TRUE, "object/true".into());
        e.cubes.push(cube(&here, size, palette::OBJECT));
        entities.push(e);
    }
    let mut e = entity(
        stamp_ns,
        frames::OBJECT_ESTIMATED,
        "object/estimated".into(),
    );
    if !with_truth {
        // Without the truth the estimate is the best picture of the object.
        e.cubes.push(cube(&here, size, palette::OBJECT));
    }
    e.lines.push(box_edges(&(size * 1.01), palette::ESTIMATED));
    entities.push(e);
    let mut e = entity(
        stamp_ns,
        frames::OBJECT_REFERENCE,
        "object/reference".into(),
    );
    e.cubes.push(cube(&here, &(size * 1.02), palette::DESIRED));
    entities.push(e);
}

/// The whole scene at `stamp_ns`.
pub fn scene_update(stamp_ns: u64, cell: &CellGeometry, at: &SceneInputs<'_>) -> SceneUpdate {
    let mut entities = Vec::new();
    arm_entities(stamp_ns, cell, &mut entities);
    let size = &cell.object_size;
    object_entities(stamp_ns, size, at.truth.is_some(), &mut entities);
    let mut e = entity(stamp_ns, WORLD, "tables".into());
    for t in &cell.tables {
        e.cubes.push(cube(
            &Isometry3::from_parts(t.centre.into(), UnitQuaternion::identity()),
            &t.size,
            palette::TABLE,
        ));
    }
    if !e.cubes.is_empty() {
        entities.push(e);
    }
    let mut e = entity(stamp_ns, WORLD, "forces".into());
    for (tool, force) in at.grasp_forces.iter().flatten() {
        e.arrows.extend(arrow(tool, force, 0.012, palette::WRENCH));
    }
    let centre = at.estimated.translation.vector;
    for (measured, desired) in &at.internal {
        let r = at.estimated.rotation;
        e.arrows
            .extend(arrow(&centre, &(r * desired), 0.03, palette::DESIRED));
        e.arrows
            .extend(arrow(&centre, &(r * measured), 0.012, palette::INTERNAL));
    }
    entities.push(e);
    let mut e = entity(stamp_ns, WORLD, "paths".into());
    if at.reference_path.len() >= 2 {
        e.lines
            .push(line(at.reference_path, [0.15, 0.75, 0.30, 1.0], 2.0));
    }
    if at.travelled_path.len() >= 2 {
        e.lines
            .push(line(at.travelled_path, palette::TRAVELLED, 2.0));
    }
    entities.push(e);
    if let Some((points, label)) = &at.clearance {
        let mut e = entity(stamp_ns, WORLD, "clearance".into());
        e.lines.push(line(points, palette::CLEARANCE, 3.0));
        let middle = (points[0] + points[1]) * 0.5;
        e.texts.push(TextPrimitive {
            pose: Some(pose(&Isometry3::from_parts(
                middle.into(),
                UnitQuaternion::identity(),
            ))),
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color: Some(color(palette::CLEARANCE)),
            text: label.clone(),
        });
        entities.push(e);
    }
    let mut e = entity(stamp_ns, WORLD, "status".into());
    let above = at.reference.translation.vector + Vector3::new(0.0, 0.0, 0.25 + size.z);
    e.texts.push(TextPrimitive {
        pose: Some(pose(&Isometry3::from_parts(
            above.into(),
            UnitQuaternion::identity(),
        ))),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(color(palette::TEXT)),
        text: at.text.clone(),
    });
    entities.push(e);
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
