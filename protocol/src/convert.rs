//! The wire's poses, 6-vectors and row-major matrices ↔ nalgebra, written once.
//! Quaternions are `[w, x, y, z]` on the wire and `(i, j, k, w)` in nalgebra's
//! storage; matrices are row-major on the wire and column-major in nalgebra.

use nalgebra::{Isometry3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::Pose;

impl Pose {
    /// The pose as an isometry (the quaternion renormalised: a validated message is
    /// within 1e-6 of unit length).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let [w, x, y, z] = self.orientation;
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.position)),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// The message form of an isometry.
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let q = p.rotation.coords; // (i, j, k, w)
        Pose {
            position: p.translation.vector.into(),
            orientation: [q[3], q[0], q[1], q[2]],
        }
    }
}

/// A 6 × 6 matrix from its row-major flattening (36 values).
pub fn matrix6_from_row_major(values: &[f64]) -> Matrix6<f64> {
    Matrix6::from_row_slice(values)
}

/// Writes the `rows` × `cols` matrix whose entries `at(r, c)` gives into `out`,
/// row-major (the wire's order).
pub fn write_row_major(
    out: &mut [f64],
    rows: usize,
    cols: usize,
    at: impl Fn(usize, usize) -> f64,
) {
    for r in 0..rows {
        for c in 0..cols {
            out[r * cols + c] = at(r, c);
        }
    }
}

/// A wire 6-vector (twist, wrench, command) as a column vector.
pub fn vector6(values: &[f64; 6]) -> Vector6<f64> {
    Vector6::from(*values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_round_trip_with_the_scalar_first_on_the_wire() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let p = Pose::from_isometry(&iso);
        // w first: a rotation of θ about z has w = cos(θ/2).
        let about_z = Pose::from_isometry(&Isometry3::rotation(Vector3::z() * 0.5));
        assert!((about_z.orientation[0] - 0.25f64.cos()).abs() < 1e-15);
        assert!((about_z.orientation[3] - 0.25f64.sin()).abs() < 1e-15);
        let back = p.to_isometry();
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }

    #[test]
    fn matrices_are_row_major_on_the_wire() {
        let mut flat = [0.0; 36];
        write_row_major(&mut flat, 6, 6, |r, c| (10 * r + c) as f64);
        assert_eq!(flat[1], 1.0, "second entry of the first row");
        assert_eq!(flat[6], 10.0, "first entry of the second row");
        let m = matrix6_from_row_major(&flat);
        assert_eq!(m[(1, 0)], 10.0);
        assert_eq!(m[(0, 1)], 1.0);
    }
}
