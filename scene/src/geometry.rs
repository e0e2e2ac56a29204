//! What a cell looks like, from its scenario: each arm's model, base and shapes, the
//! object's box, the grasps, the tables. Built once; frames move, shapes do not.

use arm_dynamics::{ArmModel, Shape, Visual};
use coop_scenario::Scenario;
use nalgebra::{Isometry3, Translation3, Vector3};

use crate::convert::aligning;

/// One arm: its model (mounted at its base), its grasp and what to draw of it.
#[derive(Debug, Clone)]
pub struct ArmGeometry {
    /// The scenario's name of the arm (the prefix of its frames).
    pub name: String,
    /// The model, mounted at its base in the world.
    pub model: ArmModel,
    /// ᵒT_g: the grasp frame in the object frame.
    pub grasp: Isometry3<f64>,
    /// Shapes on its bodies: the model's (URDF visuals), or [`primitive_visuals`].
    pub visuals: Vec<Visual>,
}

/// A table: a slab whose top face is the support's surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slab {
    /// Centre of the slab, world frame.
    pub centre: Vector3<f64>,
    /// Edges along world x, y, z, m.
    pub size: Vector3<f64>,
}

/// Thickness drawn for a support (the simulator's support is a surface).
pub const SLAB_THICKNESS: f64 = 0.04;

/// The whole cell.
#[derive(Debug, Clone)]
pub struct CellGeometry {
    /// The cell's name (the scenario's).
    pub cell: String,
    /// Every arm, in arm order.
    pub arms: Vec<ArmGeometry>,
    /// The object's box edges along its x, y, z, m.
    pub object_size: Vector3<f64>,
    /// The tables.
    pub tables: Vec<Slab>,
}

impl CellGeometry {
    /// The cell a scenario describes. The object is the scenario's `size` box, or —
    /// when it names none — the uniform box with the object's mass and inertia.
    pub fn from_scenario(s: &Scenario) -> Self {
        let arms = s
            .arms
            .iter()
            .map(|a| ArmGeometry {
                name: a.name.clone(),
                model: a.model.clone(),
                grasp: a.grasp,
                visuals: if a.model.visuals.is_empty() {
                    primitive_visuals(&a.model)
                } else {
                    a.model.visuals.clone()
                },
            })
            .collect();
        let tables = s
            .supports
            .iter()
            .map(|t| Slab {
                centre: Vector3::new(
                    (t.x[0] + t.x[1]) / 2.0,
                    (t.y[0] + t.y[1]) / 2.0,
                    t.top - SLAB_THICKNESS / 2.0,
                ),
                size: Vector3::new(t.x[1] - t.x[0], t.y[1] - t.y[0], SLAB_THICKNESS),
            })
            .collect();
        Self {
            cell: s.name.clone(),
            arms,
            object_size: s
                .object_size
                .unwrap_or_else(|| equivalent_box(s.object_mass, &s.object_inertia)),
            tables,
        }
    }
}

/// Edges of the uniform box of mass `m` with principal inertia `i` (I_x = m (b² + c²)
/// / 12, …, solved for a, b, c); an axis the inertia cannot give is drawn 1 cm.
pub fn equivalent_box(m: f64, i: &Vector3<f64>) -> Vector3<f64> {
    let edge = |sq: f64| if sq > 0.0 { sq.sqrt() } else { 0.01 };
    let k = 6.0 / m;
    Vector3::new(
        edge(k * (i.y + i.z - i.x)),
        edge(k * (i.x + i.z - i.y)),
        edge(k * (i.x + i.y - i.z)),
    )
}

/// Radius of the primitive shapes drawn for a body of an arm that has no visuals.
const PRIMITIVE_RADIUS: f64 = 0.04;

/// Shapes for a model without visuals (a DH table): per body, a housing along its
/// joint axis and a tube from the joint to the next one (the tip, after the last).
pub fn primitive_visuals(model: &ArmModel) -> Vec<Visual> {
    let mut out = Vec::new();
    for (i, joint) in model.joints.iter().enumerate() {
        out.push(Visual {
            body: Some(i),
            // The joint frame's axis, which body i's frame shares.
            origin: Isometry3::from_parts(
                Translation3::identity(),
                aligning(&Vector3::z_axis(), &joint.axis, &Vector3::x_axis()),
            ),
            shape: Shape::Cylinder {
                radius: PRIMITIVE_RADIUS,
                length: 2.2 * PRIMITIVE_RADIUS,
            },
            rgba: None,
        });
        let next = match model.joints.get(i + 1) {
            Some(j) => j.origin.translation.vector,
            None => model.tip.translation.vector,
        };
        if let Some(tube) = tube(Some(i), &next, 0.8 * PRIMITIVE_RADIUS) {
            out.push(tube);
        }
    }
    out
}

/// A cylinder from the body frame's origin to `end`, or none when they coincide.
fn tube(body: Option<usize>, end: &Vector3<f64>, radius: f64) -> Option<Visual> {
    let length = end.norm();
    (length > 1e-6).then(|| Visual {
        body,
        origin: Isometry3::from_parts(
            Translation3::from(end / 2.0),
            aligning(&Vector3::z_axis(), end, &Vector3::x_axis()),
        ),
        shape: Shape::Cylinder { radius, length },
        rgba: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_equivalent_box_of_the_carried_box_is_its_size() {
        // two-arm-carry's 5 kg box: 0.3 × 0.4 × 0.2 m.
        let b = equivalent_box(5.0, &Vector3::new(0.0833, 0.0542, 0.1042));
        assert!((b - Vector3::new(0.3, 0.4, 0.2)).norm() < 2e-3, "{b}");
    }

    #[test]
    fn primitive_tubes_join_each_joint_to_the_next() {
        let m = arm_dynamics::load_dh_file(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/arms/ur5.toml"),
        )
        .unwrap();
        let v = primitive_visuals(&m);
        for (i, t) in v
            .iter()
            .filter(|v| v.origin.translation.vector.norm() > 0.0)
            .enumerate()
        {
            let end = t.origin
                * nalgebra::Point3::new(0.0, 0.0, {
                    let Shape::Cylinder { length, .. } = t.shape else {
                        panic!()
                    };
                    length / 2.0
                });
            let next = m
                .joints
                .get(t.body.unwrap() + 1)
                .map_or(m.tip.translation.vector, |j| j.origin.translation.vector);
            assert!((end.coords - next).norm() < 1e-9, "tube {i}");
        }
    }
}
