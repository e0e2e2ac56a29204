//! Loading an arm from a TOML Denavit–Hartenberg table (`config/arms/*.toml`).
//!
//! ```toml
//! name = "PUMA 560"
//! convention = "standard"     # or "modified" (Craig)
//! angle_unit = "deg"          # unit of alpha, theta and revolute limits; default "rad"
//! tool = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # optional, tip in the last DH frame
//!
//! [[links]]                   # one per joint, base to tip
//! a = 0.0                     # m
//! alpha = 90.0                # standard: α_i; modified: α_{i-1}
//! d = 0.0                     # m; joint variable offset for prismatic joints
//! theta = 0.0                 # joint variable offset for revolute joints
//! type = "revolute"           # or "prismatic"
//! lower = -160.0              # position bounds (angle_unit, or m)
//! upper = 160.0
//! velocity = 180.0            # speed bound (angle_unit/s, or m/s); optional
//! effort = 97.6               # torque bound, N·m (N for prismatic)
//! armature = 0.0              # reflected rotor inertia, kg·m²; optional
//! mass = 0.0                  # kg
//! com = [0.0, 0.0, 0.0]       # centre of mass in DH link frame i, m
//! inertia = { xx = 0.0, yy = 0.35, zz = 0.0, xy = 0.0, xz = 0.0, yz = 0.0 }  # about the COM, link frame axes
//! ```
//!
//! The link frame of row `i` is the DH frame `i` of the chosen convention; the
//! inertial parameters are given in that frame (as Corke's toolbox and Craig do).

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::error::LoadError;
use crate::inertia::RigidInertia;
use crate::model::{ArmModel, Joint, JointKind, JointLimits};

/// Which Denavit–Hartenberg convention the table uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DhConvention {
    /// Frame i = Frame i−1 · Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i).
    Standard,
    /// Frame i = Frame i−1 · Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i) (Craig).
    Modified,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
enum AngleUnit {
    #[default]
    Rad,
    Deg,
}

impl AngleUnit {
    fn to_rad(self, v: f64) -> f64 {
        match self {
            AngleUnit::Rad => v,
            AngleUnit::Deg => v.to_radians(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
enum DhJointType {
    #[default]
    Revolute,
    Prismatic,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DhFile {
    name: String,
    convention: DhConvention,
    #[serde(default)]
    angle_unit: AngleUnit,
    #[serde(default)]
    tool: Option<PoseToml>,
    links: Vec<DhLink>,
}

/// A pose as `xyz` (m) and fixed-axis roll–pitch–yaw `rpy` (rad), as in URDF.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseToml {
    /// Translation, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw about fixed x, y, z, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseToml {
    /// As an isometry: translation, then R = Rz(yaw) Ry(pitch) Rx(roll).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        pose_from_xyz_rpy(self.xyz, self.rpy)
    }
}

/// URDF-style pose: translation `xyz`, rotation Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DhLink {
    a: f64,
    alpha: f64,
    d: f64,
    #[serde(default)]
    theta: f64,
    #[serde(default, rename = "type")]
    kind: DhJointType,
    lower: f64,
    upper: f64,
    #[serde(default = "infinite")]
    velocity: f64,
    effort: f64,
    #[serde(default)]
    armature: f64,
    mass: f64,
    com: [f64; 3],
    inertia: InertiaToml,
}

fn infinite() -> f64 {
    f64::INFINITY
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InertiaToml {
    xx: f64,
    yy: f64,
    zz: f64,
    #[serde(default)]
    xy: f64,
    #[serde(default)]
    xz: f64,
    #[serde(default)]
    yz: f64,
}

impl InertiaToml {
    fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.xx, self.xy, self.xz, self.xy, self.yy, self.yz, self.xz, self.yz, self.zz,
        )
    }
}

fn rot_x(a: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a),
    )
}
fn rot_z(a: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
    )
}
fn trans(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

/// Reads a DH table from a TOML file.
pub fn load_dh_file(path: impl AsRef<Path>) -> Result<ArmModel, LoadError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| LoadError::Io {
        file: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse_dh(&text, path)
}

/// Parses a DH table; `path` is only used in error messages.
pub fn parse_dh(text: &str, path: &Path) -> Result<ArmModel, LoadError> {
    let file: DhFile = toml::from_str(text).map_err(|e| LoadError::Parse {
        file: path.to_path_buf(),
        reason: e.to_string().replace('\n', " ").trim().to_string(),
    })?;
    build(file, path)
}

/// A joint's placement before its motion (after `previous_fixed`, the fixed part of
/// the link before it) and the fixed part after it, up to DH frame i (where the
/// link's inertia is given), in `convention`.
fn dh_placement(
    convention: DhConvention,
    kind: JointKind,
    previous_fixed: &Isometry3<f64>,
    l: &DhLink,
    (alpha, theta): (f64, f64),
) -> (Isometry3<f64>, Isometry3<f64>) {
    match (convention, kind) {
        (DhConvention::Standard, JointKind::Revolute) => (
            *previous_fixed,
            trans(0.0, 0.0, l.d) * trans(l.a, 0.0, 0.0) * rot_x(alpha),
        ),
        (DhConvention::Standard, JointKind::Prismatic) => (
            previous_fixed * rot_z(theta),
            trans(l.a, 0.0, 0.0) * rot_x(alpha),
        ),
        (DhConvention::Modified, JointKind::Revolute) => (
            rot_x(alpha) * trans(l.a, 0.0, 0.0) * trans(0.0, 0.0, l.d),
            Isometry3::identity(),
        ),
        (DhConvention::Modified, JointKind::Prismatic) => (
            rot_x(alpha) * trans(l.a, 0.0, 0.0) * rot_z(theta),
            Isometry3::identity(),
        ),
    }
}

/// A link's numbers are usable: none NaN, bounds in order, effort and speed
/// positive, armature not negative. The field at fault and why.
fn check_link(l: &DhLink) -> Result<(), (&'static str, String)> {
    let numbers = [
        ("a", l.a),
        ("alpha", l.alpha),
        ("d", l.d),
        ("theta", l.theta),
        ("lower", l.lower),
        ("upper", l.upper),
        ("effort", l.effort),
        ("armature", l.armature),
        ("mass", l.mass),
    ];
    if let Some((name, v)) = numbers.iter().find(|(_, v)| v.is_nan()) {
        return Err((name, format!("{v} is not a number")));
    }
    if l.lower > l.upper {
        return Err((
            "lower",
            format!("lower bound {} is above upper bound {}", l.lower, l.upper),
        ));
    }
    if l.effort.is_nan() || l.effort <= 0.0 {
        return Err(("effort", "must be positive".into()));
    }
    if l.velocity.is_nan() || l.velocity <= 0.0 {
        return Err(("velocity", "must be positive".into()));
    }
    if l.armature < 0.0 {
        return Err(("armature", "must not be negative".into()));
    }
    Ok(())
}

fn build(file: DhFile, path: &Path) -> Result<ArmModel, LoadError> {
    let invalid = |field: String, reason: String| LoadError::Invalid {
        file: path.to_path_buf(),
        field,
        reason,
    };
    if file.links.is_empty() {
        return Err(invalid(
            "links".into(),
            "an arm needs at least one link".into(),
        ));
    }
    let unit = file.angle_unit;
    let mut joints = Vec::with_capacity(file.links.len());
    let mut bodies = Vec::with_capacity(file.links.len());
    // Fixed part of the previous link (standard DH) that precedes the next joint.
    let mut previous_fixed = Isometry3::identity();
    for (i, l) in file.links.iter().enumerate() {
        let field = |f: &str| format!("links[{i}].{f}");
        check_link(l).map_err(|(name, reason)| invalid(field(name), reason))?;
        let alpha = unit.to_rad(l.alpha);
        let theta = unit.to_rad(l.theta);
        let (kind, offset, scale) = match l.kind {
            DhJointType::Revolute => (JointKind::Revolute, theta, unit.to_rad(1.0)),
            DhJointType::Prismatic => (JointKind::Prismatic, l.d, 1.0),
        };
        let (origin, after) =
            dh_placement(file.convention, kind, &previous_fixed, l, (alpha, theta));
        let inertia_dh = RigidInertia {
            mass: l.mass,
            com: Vector3::from(l.com),
            inertia: l.inertia.matrix(),
        };
        if let Some(reason) = inertia_dh.physical_error() {
            return Err(invalid(field("inertia"), reason));
        }
        bodies.push(inertia_dh.transformed(&after));
        joints.push(Joint {
            name: format!("joint{}", i + 1),
            kind,
            origin,
            axis: Vector3::z_axis(),
            offset,
            limits: JointLimits {
                lower: l.lower * scale,
                upper: l.upper * scale,
                velocity: l.velocity * scale,
                effort: l.effort,
            },
            armature: l.armature,
        });
        previous_fixed = after;
    }
    let tool = file.tool.map(|t| t.to_isometry()).unwrap_or_default();
    let joints_len = joints.len();
    Ok(ArmModel {
        name: file.name,
        joints,
        bodies,
        tip: previous_fixed * tool,
        base: Isometry3::identity(),
        visuals: Vec::new(),
        collision: Vec::new(),
        body_names: (1..=joints_len).map(|i| format!("link{i}")).collect(),
        base_name: "base".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"
name = "planar"
convention = "standard"
[[links]]
a = 1.0
alpha = 0.0
d = 0.0
lower = -3.0
upper = 3.0
effort = 10.0
mass = 1.0
com = [-0.5, 0, 0]
inertia = { xx = 0.0, yy = 0.1, zz = 0.1 }
[[links]]
a = 0.5
alpha = 0.0
d = 0.0
lower = -3.0
upper = 3.0
effort = 10.0
mass = 1.0
com = [-0.25, 0, 0]
inertia = { xx = 0.0, yy = 0.1, zz = 0.1 }
"#;

    #[test]
    fn standard_dh_planar_arm_reaches_where_trigonometry_says() {
        let arm = parse_dh(TWO_LINK, Path::new("two.toml")).unwrap();
        let (q1, q2) = (0.3_f64, -0.7_f64);
        let p = arm.forward_kinematics(&[q1, q2]).translation.vector;
        let expected = Vector3::new(
            q1.cos() + 0.5 * (q1 + q2).cos(),
            q1.sin() + 0.5 * (q1 + q2).sin(),
            0.0,
        );
        assert!((p - expected).norm() < 1e-12, "{p} vs {expected}");
    }

    #[test]
    fn bad_fields_are_named_with_the_file() {
        let bad = TWO_LINK.replacen("mass = 1.0", "mass = -1.0", 1);
        let e = parse_dh(&bad, Path::new("arms/x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("arms/x.toml") && e.contains("links[0].inertia"),
            "{e}"
        );
        let bad = TWO_LINK.replacen("effort = 10.0", "effort = 0.0", 1);
        let e = parse_dh(&bad, Path::new("x.toml")).unwrap_err().to_string();
        assert!(
            e.contains("links[0].effort") && e.contains("positive"),
            "{e}"
        );
        let bad = TWO_LINK.replacen("lower = -3.0", "lower = 4.0", 1);
        let e = parse_dh(&bad, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("links[0].lower"), "{e}");
        let bad = TWO_LINK.replacen("mass = 1.0\n", "", 1);
        let e = parse_dh(&bad, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("mass"), "{e}");
        let bad = TWO_LINK.replacen("convention = \"standard\"", "convention = \"weird\"", 1);
        let e = parse_dh(&bad, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("convention") || e.contains("weird"), "{e}");
    }
}
