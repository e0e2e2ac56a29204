//! Kinematic imperfections of the world (`[[plant.arms]]`, `[plant.object]`): what
//! a real cell gets wrong about itself before it is calibrated — each arm's base
//! measured by hand, where its fingers really hold, its tool's centre of mass, and
//! where the object really lies. Only the world has them; the controller keeps the
//! scenario's nominal values (`docs/control.md`, `docs/conventions.md`: a
//! true frame is the nominal one composed with its error, the error in the
//! nominal frame).

use arm_dynamics::dh::PoseToml;
use nalgebra::{Isometry3, Vector3};
use serde::Deserialize;

/// The largest base or grasp error taken as an imperfection, m: beyond, the
/// scenario describes another cell, and is refused.
pub const MAX_POSITION_ERROR: f64 = 0.1;

/// The largest rotation error taken as an imperfection, rad.
pub const MAX_ANGLE_ERROR: f64 = 0.2;

/// The largest error of a tool's centre of mass, m.
pub const MAX_TOOL_COM_ERROR: f64 = 0.05;

/// One arm's errors (`[[plant.arms]]`, in the scenario's arm order; arms beyond
/// the list have none).
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ArmErrorToml {
    /// The true base relative to the scenario's `base` (in the nominal base frame):
    /// the true mounting is `base · base_error`.
    pub base: Option<PoseToml>,
    /// Where the fingers really hold, relative to where the tool frame says (in the
    /// tool frame): the grasp the world makes is the tool's pose composed with it.
    pub grasp: Option<PoseToml>,
    /// The tool's true centre of mass less the scenario's `tool.com`, m (tip frame).
    pub tool_com: [f64; 3],
}

/// The object's error (`[plant.object]`).
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectErrorToml {
    /// Its true start pose relative to `[object] pose` (in the object's frame).
    pub pose: Option<PoseToml>,
}

impl ArmErrorToml {
    /// The base error as a transform (identity when none).
    pub fn base_error(&self) -> Isometry3<f64> {
        self.base
            .as_ref()
            .map_or_else(Isometry3::identity, PoseToml::to_isometry)
    }

    /// The grasp error as a transform (identity when none).
    pub fn grasp_error(&self) -> Isometry3<f64> {
        self.grasp
            .as_ref()
            .map_or_else(Isometry3::identity, PoseToml::to_isometry)
    }

    /// The tool's centre-of-mass error.
    pub fn tool_com_error(&self) -> Vector3<f64> {
        Vector3::from(self.tool_com)
    }
}

impl ObjectErrorToml {
    /// The object's pose error as a transform (identity when none).
    pub fn pose_error(&self) -> Isometry3<f64> {
        self.pose
            .as_ref()
            .map_or_else(Isometry3::identity, PoseToml::to_isometry)
    }
}

/// Why a pose error is not an imperfection (beyond `max_position` m or
/// `max_angle` rad, or not finite), if it is not.
pub(crate) fn check_pose(p: &PoseToml, max_position: f64, max_angle: f64) -> Option<String> {
    if p.xyz.iter().chain(&p.rpy).any(|v| !v.is_finite()) {
        return Some("every component must be finite".into());
    }
    let e = p.to_isometry();
    let (d, a) = (e.translation.vector.norm(), e.rotation.angle());
    if d > max_position {
        return Some(format!(
            "{:.1} mm off: more than the {:.0} mm an imperfection may be",
            d * 1e3,
            max_position * 1e3
        ));
    }
    if a > max_angle {
        return Some(format!(
            "{a:.3} rad off: more than the {max_angle} rad an imperfection may be"
        ));
    }
    None
}

/// Why the errors of a scenario with `arms` arms and the capture tolerance
/// `capture` (m, rad) are refused: the field and the reason.
pub(crate) fn check(
    arms: &[ArmErrorToml],
    object: &ObjectErrorToml,
    arm_count: usize,
    capture: (f64, f64),
) -> Option<(String, String)> {
    if arms.len() > arm_count {
        return Some((
            "plant.arms".into(),
            format!("{} entries: the scenario has {arm_count} arms", arms.len()),
        ));
    }
    for (i, a) in arms.iter().enumerate() {
        let field = |name: &str| format!("plant.arms[{i}].{name}");
        for (name, pose) in [("base", &a.base), ("grasp", &a.grasp)] {
            if let Some(why) = pose
                .as_ref()
                .and_then(|p| check_pose(p, MAX_POSITION_ERROR, MAX_ANGLE_ERROR))
            {
                return Some((field(name), why));
            }
        }
        let c = a.tool_com_error();
        if !c.iter().all(|v| v.is_finite()) || c.norm() > MAX_TOOL_COM_ERROR {
            return Some((
                field("tool_com"),
                format!(
                    "{:.1} mm: must be finite and within {:.0} mm",
                    c.norm() * 1e3,
                    MAX_TOOL_COM_ERROR * 1e3
                ),
            ));
        }
    }
    // Beyond the capture tolerance no gripper would close on it: a task would fail
    // for a reason that is not an imperfection's.
    if let Some(why) = object
        .pose
        .as_ref()
        .and_then(|p| check_pose(p, capture.0, capture.1))
    {
        return Some((
            "plant.object.pose".into(),
            format!("{why} (the capture tolerance)"),
        ));
    }
    None
}
