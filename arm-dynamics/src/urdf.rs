//! Loading an arm from a URDF file (parsed by `urdf-rs`), between a base and a tip link.
//!
//! Bodies are the links moved by the chain's movable joints. Every other link below
//! the base is lumped into the moving body it rides on: links on fixed joints (a
//! flange, a hand, links hanging beyond the tip) and whole branches off the chain,
//! whose movable joints (gripper fingers) are locked at zero. Links that do not move
//! (the base and what is fixed to it) carry no dynamics and are dropped.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Unit, Vector3};
use urdf_rs::JointType;

use crate::collision::{CollisionShape, Geometry};
use crate::dh::pose_from_xyz_rpy;
use crate::error::LoadError;
use crate::inertia::RigidInertia;
use crate::model::{ArmModel, Joint, JointKind, JointLimits};
use crate::visual::{Shape, Visual};

/// Reads a URDF file and extracts the chain `base` → `tip`. Without `base`, the
/// tree's root link is the base.
pub fn load_urdf_file(
    path: impl AsRef<Path>,
    base: Option<&str>,
    tip: &str,
) -> Result<ArmModel, LoadError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| LoadError::Io {
        file: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse_urdf(&text, path, base, tip)
}

/// Where a link sits: on which moving body (`None`: the fixed base), and its pose in
/// that body's frame.
type Placement = (Option<usize>, Isometry3<f64>);

/// Parses URDF text; `path` is only used in error messages.
pub fn parse_urdf(
    text: &str,
    path: &Path,
    base: Option<&str>,
    tip: &str,
) -> Result<ArmModel, LoadError> {
    let file = || path.to_path_buf();
    let robot = urdf_rs::read_from_string(text).map_err(|e| LoadError::Parse {
        file: file(),
        reason: format!("not a valid URDF: {e}").replace('\n', " "),
    })?;
    let known = |link: &str| robot.links.iter().any(|l| l.name == link);
    let unknown = |link: &str| LoadError::UnknownLink {
        file: file(),
        link: link.to_string(),
        known: robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    };
    let parent_joint = parent_joints(&robot, path)?;
    let base = match base {
        Some(b) if !known(b) => return Err(unknown(b)),
        Some(b) => b,
        None => root_link(&robot, &parent_joint, path)?,
    };
    if !known(tip) {
        return Err(unknown(tip));
    }
    let path_joints = chain(&robot, &parent_joint, (base, tip), path)?;
    let (joints, mut placement, tip_pose) = movable_joints(&robot, &path_joints, base, path)?;
    if joints.is_empty() {
        return Err(LoadError::Invalid {
            file: file(),
            field: format!("chain {base} → {tip}"),
            reason: "has no movable joint".into(),
        });
    }
    // Every other link below the base rides on the body of its nearest placed ancestor.
    let mut bodies = vec![RigidInertia::zero(); joints.len()];
    let mut visuals = Vec::new();
    let mut collision = Vec::new();
    for l in &robot.links {
        let Some((body, pose)) = place(l.name.as_str(), &robot, &parent_joint, &mut placement)
        else {
            continue; // not below the base
        };
        visuals.extend(link_visuals(l, body, &pose));
        collision.extend(link_collisions(l, body, &pose, path.parent()));
        let Some(body) = body else { continue }; // fixed to the base
        let (local, origin) = link_inertia(l, path)?;
        let frame = pose * origin;
        bodies[body] = bodies[body].combined(&local.transformed(&frame));
    }
    Ok(ArmModel {
        name: robot.name.clone(),
        joints,
        bodies,
        tip: tip_pose,
        base: Isometry3::identity(),
        visuals,
        collision,
        body_names: path_joints
            .iter()
            .map(|&j| &robot.joints[j])
            .filter(|j| j.joint_type != JointType::Fixed)
            .map(|j| j.child.link.clone())
            .collect(),
        base_name: base.to_string(),
    })
}

/// For each link, the joint that has it as its child; every joint's links defined,
/// no link the child of two joints.
fn parent_joints<'a>(
    robot: &'a urdf_rs::Robot,
    path: &Path,
) -> Result<HashMap<&'a str, usize>, LoadError> {
    let file = || path.to_path_buf();
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    for (j, joint) in robot.joints.iter().enumerate() {
        for name in [&joint.parent.link, &joint.child.link] {
            if !robot.links.iter().any(|l| &l.name == name) {
                return Err(LoadError::Invalid {
                    file: file(),
                    field: format!("joint `{}`", joint.name),
                    reason: format!("refers to link `{name}`, which is not defined"),
                });
            }
        }
        if parent_joint.insert(joint.child.link.as_str(), j).is_some() {
            return Err(LoadError::Invalid {
                file: file(),
                field: format!("link `{}`", joint.child.link),
                reason: "is the child of more than one joint".into(),
            });
        }
    }
    Ok(parent_joint)
}

/// The one link that is no joint's child (the base, when none is named).
fn root_link<'a>(
    robot: &'a urdf_rs::Robot,
    parent_joint: &HashMap<&str, usize>,
    path: &Path,
) -> Result<&'a str, LoadError> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_joint.contains_key(n))
        .collect();
    match roots.as_slice() {
        [one] => Ok(*one),
        _ => Err(LoadError::Invalid {
            file: path.to_path_buf(),
            field: "robot".into(),
            reason: format!(
                "has {} root links ({}); name the base link",
                roots.len(),
                roots.join(", ")
            ),
        }),
    }
}

/// The joints from `base` down to `tip`, in that order.
fn chain(
    robot: &urdf_rs::Robot,
    parent_joint: &HashMap<&str, usize>,
    (base, tip): (&str, &str),
    path: &Path,
) -> Result<Vec<usize>, LoadError> {
    let mut path_joints = Vec::new();
    let mut link = tip;
    while link != base {
        let Some(&j) = parent_joint.get(link) else {
            return Err(LoadError::NotAChain {
                file: path.to_path_buf(),
                base: base.to_string(),
                tip: tip.to_string(),
            });
        };
        path_joints.push(j);
        link = robot.joints[j].parent.link.as_str();
    }
    path_joints.reverse();
    Ok(path_joints)
}

/// The chain's movable joints (fixed ones folded into the next one's origin), where
/// each of the chain's links sits, and the tip's pose on the last body.
#[allow(clippy::type_complexity)]
fn movable_joints<'a>(
    robot: &'a urdf_rs::Robot,
    path_joints: &[usize],
    base: &'a str,
    path: &Path,
) -> Result<(Vec<Joint>, HashMap<&'a str, Placement>, Isometry3<f64>), LoadError> {
    let mut placement: HashMap<&str, Placement> = HashMap::new();
    placement.insert(base, (None, Isometry3::identity()));
    let mut joints = Vec::new();
    let mut owner: Option<usize> = None;
    let mut pending = Isometry3::identity();
    for &j in path_joints {
        let uj = &robot.joints[j];
        let origin = pose_from_xyz_rpy(uj.origin.xyz.0, uj.origin.rpy.0);
        let kind = match uj.joint_type {
            JointType::Fixed => None,
            JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
            JointType::Prismatic => Some(JointKind::Prismatic),
            ref other => {
                return Err(LoadError::Invalid {
                    file: path.to_path_buf(),
                    field: format!("joint `{}`.type", uj.name),
                    reason: format!("{other:?} joints cannot be part of a serial arm"),
                });
            }
        };
        match kind {
            None => pending *= origin,
            Some(kind) => {
                joints.push(movable_joint(uj, kind, pending * origin, path)?);
                owner = Some(joints.len() - 1);
                pending = Isometry3::identity();
            }
        }
        placement.insert(uj.child.link.as_str(), (owner, pending));
    }
    Ok((joints, placement, pending))
}

/// A link's inertia about its centre of mass and the centre's frame on the link,
/// refused when it is not physical.
fn link_inertia(
    l: &urdf_rs::Link,
    path: &Path,
) -> Result<(RigidInertia, Isometry3<f64>), LoadError> {
    let i = &l.inertial;
    let local = RigidInertia {
        mass: i.mass.value,
        com: Vector3::zeros(),
        inertia: Matrix3::new(
            i.inertia.ixx,
            i.inertia.ixy,
            i.inertia.ixz,
            i.inertia.ixy,
            i.inertia.iyy,
            i.inertia.iyz,
            i.inertia.ixz,
            i.inertia.iyz,
            i.inertia.izz,
        ),
    };
    if let Some(reason) = local.physical_error() {
        return Err(LoadError::Invalid {
            file: path.to_path_buf(),
            field: format!("link `{}`.inertial", l.name),
            reason,
        });
    }
    Ok((local, pose_from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0)))
}

/// A link's shapes placed on the body it rides on: its visual geometry, or its
/// collision geometry when it has no visual. Meshes are left out (coop draws
/// primitives only); a capsule is drawn as its cylinder.
fn link_visuals(link: &urdf_rs::Link, body: Option<usize>, pose: &Isometry3<f64>) -> Vec<Visual> {
    let shapes: Vec<(&urdf_rs::Pose, &urdf_rs::Geometry, Option<[f64; 4]>)> =
        if link.visual.is_empty() {
            link.collision
                .iter()
                .map(|c| (&c.origin, &c.geometry, None))
                .collect()
        } else {
            link.visual
                .iter()
                .map(|v| {
                    let rgba = v.material.as_ref().and_then(|m| m.color.as_ref());
                    (&v.origin, &v.geometry, rgba.map(|c| c.rgba.0))
                })
                .collect()
        };
    shapes
        .into_iter()
        .filter_map(|(origin, geometry, rgba)| {
            let shape = match geometry {
                urdf_rs::Geometry::Box { size } => Shape::Box { size: size.0 },
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => Shape::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                urdf_rs::Geometry::Mesh { .. } => return None,
            };
            Some(Visual {
                body,
                origin: pose * pose_from_xyz_rpy(origin.xyz.0, origin.rpy.0),
                shape,
                rgba,
            })
        })
        .collect()
}

/// A link's collision geometry placed on the body it rides on.
fn link_collisions(
    link: &urdf_rs::Link,
    body: Option<usize>,
    pose: &Isometry3<f64>,
    dir: Option<&Path>,
) -> Vec<CollisionShape> {
    link.collision
        .iter()
        .map(|c| CollisionShape {
            body,
            link: link.name.clone(),
            origin: pose * pose_from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0),
            geometry: match &c.geometry {
                urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
                urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
                urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
                    filename: filename.clone(),
                    scale: scale.as_ref().map_or([1.0; 3], |s| s.0),
                    path: dir.and_then(|d| find_mesh(filename, d)),
                },
            },
        })
        .collect()
}

/// Where mesh `filename` is: `file://…` or a path relative to `dir` (the URDF's
/// folder); `package://name/rest` as `name/rest` in `dir` or any folder above it.
fn find_mesh(filename: &str, dir: &Path) -> Option<std::path::PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        return dir.ancestors().map(|a| a.join(rest)).find(|p| p.is_file());
    }
    let p = dir.join(filename.strip_prefix("file://").unwrap_or(filename));
    p.is_file().then_some(p)
}

/// Finds (and memoises) where `link` rides, walking up to a placed ancestor; off-chain
/// joints count at their zero position. `None` when the link is not below the base.
fn place<'a>(
    link: &'a str,
    robot: &'a urdf_rs::Robot,
    parent_joint: &HashMap<&'a str, usize>,
    placement: &mut HashMap<&'a str, Placement>,
) -> Option<Placement> {
    if let Some(p) = placement.get(link) {
        return Some(*p);
    }
    let j = &robot.joints[*parent_joint.get(link)?];
    let (body, parent_pose) = place(j.parent.link.as_str(), robot, parent_joint, placement)?;
    let p = (
        body,
        parent_pose * pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
    );
    placement.insert(link, p);
    Some(p)
}

fn movable_joint(
    uj: &urdf_rs::Joint,
    kind: JointKind,
    origin: Isometry3<f64>,
    path: &Path,
) -> Result<Joint, LoadError> {
    let invalid = |field: &str, reason: String| LoadError::Invalid {
        file: path.to_path_buf(),
        field: format!("joint `{}`.{field}", uj.name),
        reason,
    };
    let axis = Vector3::from(uj.axis.xyz.0);
    if axis.norm().is_nan() || axis.norm() <= 1e-9 {
        return Err(invalid("axis", "must be a non-zero vector".into()));
    }
    let lim = &uj.limit;
    let continuous = uj.joint_type == JointType::Continuous;
    let (lower, upper) = if continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        if lim.lower > lim.upper {
            return Err(invalid(
                "limit",
                format!("lower {} is above upper {}", lim.lower, lim.upper),
            ));
        }
        (lim.lower, lim.upper)
    };
    let effort = if lim.effort > 0.0 {
        lim.effort
    } else if continuous {
        f64::INFINITY
    } else {
        return Err(invalid(
            "limit.effort",
            "must be positive (it bounds the joint torque)".into(),
        ));
    };
    let velocity = if lim.velocity > 0.0 {
        lim.velocity
    } else {
        f64::INFINITY
    };
    Ok(Joint {
        name: uj.name.clone(),
        kind,
        origin,
        axis: Unit::new_normalize(axis),
        offset: 0.0,
        limits: JointLimits {
            lower,
            upper,
            velocity,
            effort,
        },
        armature: 0.0,
    })
}
