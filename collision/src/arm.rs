//! An arm in the collision model: its bodies' solids from the model's collision
//! geometry (or capsules between its joints), the forward kinematics of its body
//! frames, and how far any point of a body can move when the joints move.

use arm_dynamics::{ArmModel, Geometry, Joint, JointKind};
use nalgebra::{Isometry3, Point3, Vector3};

use crate::body::Part;
use crate::solid::Solid;

/// The solids an arm occupies, per body, and how they were made.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmShapes {
    /// The base's parts (fixed at the arm's mounting).
    pub base: Vec<Part>,
    /// Each moving body's parts.
    pub bodies: Vec<Vec<Part>>,
    /// How the shapes were made, for `coop cell clearance`.
    pub source: ShapeSource,
}

/// Where an arm's collision shapes came from.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeSource {
    /// The model's collision primitives as they are, and its meshes as their
    /// vertices' convex hulls (`hulls` of them).
    Primitives {
        /// Meshes taken as convex hulls.
        hulls: usize,
    },
    /// Capsules of `radius` from each joint to the next (a DH table, or a URDF with a
    /// collision mesh that could not be read: `meshes` counts them, `why` says the
    /// first's reason).
    JointCapsules {
        /// The capsules' radius, m.
        radius: f64,
        /// Mesh geometries left out.
        meshes: usize,
        /// Why the first was left out (none: no mesh).
        why: Option<String>,
    },
}

impl ArmShapes {
    /// The shapes of `model`: its collision primitives and meshes (as convex hulls)
    /// when it has some and every mesh reads, else capsules of `radius` between its
    /// joints.
    pub fn of(model: &ArmModel, radius: f64) -> Self {
        if model.collision.is_empty() {
            return Self::joint_capsules(model, radius, 0, None);
        }
        let mut solids = Vec::with_capacity(model.collision.len());
        let (mut hulls, mut unread, mut why) = (0, 0, None);
        for c in &model.collision {
            match solid(&c.geometry) {
                Ok(s) => {
                    hulls += usize::from(matches!(s, Solid::Hull(_)));
                    solids.push(s);
                }
                Err(reason) => {
                    unread += 1;
                    why.get_or_insert(reason);
                }
            }
        }
        if unread > 0 {
            return Self::joint_capsules(model, radius, unread, why);
        }
        let mut base = Vec::new();
        let mut bodies = vec![Vec::new(); model.dof()];
        for (c, solid) in model.collision.iter().zip(solids) {
            let part = Part {
                origin: c.origin,
                solid,
            };
            match c.body {
                Some(b) => bodies[b].push(part),
                None => base.push(part),
            }
        }
        Self {
            base,
            bodies,
            source: ShapeSource::Primitives { hulls },
        }
    }

    /// One capsule per body, from its joint to the next joint (the tip for the last).
    fn joint_capsules(model: &ArmModel, radius: f64, meshes: usize, why: Option<String>) -> Self {
        let n = model.dof();
        let bodies = (0..n)
            .map(|i| {
                let end = if i + 1 < n {
                    model.joints[i + 1].origin.translation.vector
                } else {
                    model.tip.translation.vector
                };
                let solid = if end.norm() < 1e-9 {
                    Solid::Ball { radius }
                } else {
                    Solid::Capsule {
                        a: Point3::origin(),
                        b: Point3::from(end),
                        radius,
                    }
                };
                vec![Part {
                    origin: Isometry3::identity(),
                    solid,
                }]
            })
            .collect();
        Self {
            base: Vec::new(),
            bodies,
            source: ShapeSource::JointCapsules {
                radius,
                meshes,
                why,
            },
        }
    }
}

/// A URDF primitive as the solid it is (a capsule as a segment with a radius, a
/// mesh as its convex hull); or why a mesh cannot be.
fn solid(g: &Geometry) -> Result<Solid, String> {
    Ok(match *g {
        Geometry::Box { size } => Solid::Cuboid {
            half: Vector3::from(size) * 0.5,
        },
        Geometry::Sphere { radius } => Solid::Ball { radius },
        Geometry::Cylinder { radius, length } => Solid::Cylinder {
            half_length: 0.5 * length,
            radius,
        },
        Geometry::Capsule { radius, length } => Solid::Capsule {
            a: Point3::new(0.0, 0.0, -0.5 * length),
            b: Point3::new(0.0, 0.0, 0.5 * length),
            radius,
        },
        Geometry::Mesh {
            ref filename,
            scale,
            ref path,
        } => match path {
            Some(p) => Solid::Hull(std::sync::Arc::new(crate::mesh::hull_of(p, scale)?)),
            None => return Err(format!("{filename} not found")),
        },
    })
}

/// The arm's kinematic chain, for its body frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The mounting in the world.
    pub base: Isometry3<f64>,
    /// The movable joints, base to tip.
    pub joints: Vec<Joint>,
    /// `reach[j][b]`: a bound on the distance from joint j's origin to any point of
    /// body b's parts (b ≥ j), in any configuration, m.
    reach: Vec<Vec<f64>>,
}

impl Chain {
    /// The chain of `model` with the bodies' `parts`.
    pub fn new(model: &ArmModel, parts: &[Vec<Part>]) -> Self {
        let n = model.dof();
        let extent: Vec<f64> = parts
            .iter()
            .map(|ps| {
                ps.iter()
                    .map(|p| {
                        let (c, r) = p.bound();
                        c.coords.norm() + r
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        let reach = (0..n)
            .map(|j| {
                (0..n)
                    .map(|b| {
                        if b < j {
                            return 0.0;
                        }
                        // A prismatic joint between adds its longest stroke.
                        let links: f64 = (j + 1..=b)
                            .map(|k| {
                                let joint = &model.joints[k];
                                let stroke = match joint.kind {
                                    JointKind::Revolute => 0.0,
                                    JointKind::Prismatic => {
                                        joint.limits.lower.abs().max(joint.limits.upper.abs())
                                            + joint.offset.abs()
                                    }
                                };
                                joint.origin.translation.vector.norm() + stroke
                            })
                            .sum();
                        links + extent[b]
                    })
                    .collect()
            })
            .collect();
        Self {
            base: model.base,
            joints: model.joints.clone(),
            reach,
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Each body's frame in the world at joint positions `q`, into `out`.
    pub fn frames(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        let mut t = self.base;
        for ((j, &qi), o) in self.joints.iter().zip(q).zip(out.iter_mut()) {
            t = t * j.origin * j.motion(qi);
            *o = t;
        }
    }

    /// A bound on how far any point of body `b` moves when the joints go from `q0` to
    /// `q1`, each monotonically: Σ_{j ≤ b} |Δq_j| · reach(j, b) for a revolute joint
    /// (a point at distance ρ from the axis moves along an arc of ρ|Δq|), |Δq_j| for
    /// a prismatic one.
    pub fn motion_bound(&self, b: usize, q0: &[f64], q1: &[f64]) -> f64 {
        (0..=b)
            .map(|j| {
                let dq = (q1[j] - q0[j]).abs();
                match self.joints[j].kind {
                    JointKind::Revolute => dq * self.reach[j][b],
                    JointKind::Prismatic => dq,
                }
            })
            .sum()
    }
}
