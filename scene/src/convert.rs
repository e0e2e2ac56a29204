//! nalgebra and coop's wire types to Foxglove's message types.

use coop_protocol::Pose;
use foxglove::messages::{Color, Pose as FxPose, Quaternion, Timestamp, Vector3 as FxVector3};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

/// A Foxglove timestamp from nanoseconds.
pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// A Foxglove vector.
pub fn vector(v: &Vector3<f64>) -> FxVector3 {
    FxVector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A Foxglove quaternion (x, y, z, w).
pub fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// A Foxglove pose.
pub fn pose(t: &Isometry3<f64>) -> FxPose {
    FxPose {
        position: Some(vector(&t.translation.vector)),
        orientation: Some(quaternion(&t.rotation)),
    }
}

/// An isometry from coop's wire pose (a non-unit quaternion is normalised).
pub fn isometry(p: &Pose) -> Isometry3<f64> {
    p.to_isometry()
}

/// A colour from red, green, blue, alpha in 0–1.
pub fn color([r, g, b, a]: [f64; 4]) -> Color {
    Color { r, g, b, a }
}

/// The rotation taking axis `from` onto the direction of `to`; when they are opposite,
/// a half turn about `perpendicular` (an axis at right angles to `from`).
pub fn aligning(
    from: &Unit<Vector3<f64>>,
    to: &Vector3<f64>,
    perpendicular: &Unit<Vector3<f64>>,
) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(from, to)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(perpendicular, std::f64::consts::PI))
}
