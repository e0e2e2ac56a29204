//! The one place coop's nalgebra (0.35) meets parry's (0.34): poses and points are
//! copied component by component.

use nalgebra::{Isometry3, Point3};
use parry3d_f64::na as pa;

/// A pose in parry's types.
pub(crate) fn iso(p: &Isometry3<f64>) -> pa::Isometry3<f64> {
    let t = &p.translation.vector;
    let q = p.rotation.quaternion();
    pa::Isometry3::from_parts(
        pa::Translation3::new(t.x, t.y, t.z),
        pa::UnitQuaternion::new_unchecked(pa::Quaternion::new(q.w, q.i, q.j, q.k)),
    )
}

/// A point in parry's types.
pub(crate) fn point(p: &Point3<f64>) -> pa::Point3<f64> {
    pa::Point3::new(p.x, p.y, p.z)
}

/// A point back in coop's types.
pub(crate) fn from_point(p: &pa::Point3<f64>) -> Point3<f64> {
    Point3::new(p.x, p.y, p.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn a_pose_maps_a_point_the_same_in_both() {
        let p = Isometry3::from_parts(
            Translation3::new(0.3, -0.2, 1.1),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -1.0, 0.7)),
        );
        let x = Point3::new(0.5, 0.25, -2.0);
        let ours = p * x;
        let theirs = from_point(&(iso(&p) * point(&x)));
        assert!((ours - theirs).norm() < 1e-15);
    }
}
