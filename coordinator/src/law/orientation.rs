//! Orientation errors e_O that point from the current attitude R toward the desired
//! one R_d, so that +K_p e_O in eq. (34) is negative feedback.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// Which orientation error the absolute loop uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OrientationErrorKind {
    /// Unit-quaternion error, valid for any rotation (the default).
    #[default]
    Quaternion,
    /// The paper's eq. (35) with the corrected sign; meaningful for |θ| < π/2.
    Paper,
}

/// Eq. (35), corrected (`docs/paper.md` erratum 3): e_O = ½ (n × n_d + s × s_d + a × a_d),
/// with n, s, a the columns of R. For R = I, R_d = Rot_z(θ): e_O = sin θ ẑ.
pub fn paper_error(r: &Rotation3<f64>, r_d: &Rotation3<f64>) -> Vector3<f64> {
    let (m, md) = (r.matrix(), r_d.matrix());
    (0..3)
        .map(|c| m.column(c).cross(&md.column(c)))
        .sum::<Vector3<f64>>()
        * 0.5
}

/// Unit-quaternion error, scaled to agree with eq. (35) to first order:
/// e_O = 2 (η ε_d − η_d ε − S(ε_d) ε) = 2 vec(Q_d Q⁻¹), taking the shorter way round.
/// For R = I, R_d = Rot_z(θ): e_O = 2 sin(θ/2) ẑ ≈ θ ẑ, so ė_O ≈ ω_d − ω.
pub fn quaternion_error(q: &UnitQuaternion<f64>, q_d: &UnitQuaternion<f64>) -> Vector3<f64> {
    let e = q_d.quaternion() * q.quaternion().conjugate();
    let sign = if e.w < 0.0 { -1.0 } else { 1.0 };
    e.vector().into_owned() * (2.0 * sign)
}

/// The error of the chosen kind.
pub fn orientation_error(
    kind: OrientationErrorKind,
    q: &UnitQuaternion<f64>,
    q_d: &UnitQuaternion<f64>,
) -> Vector3<f64> {
    match kind {
        OrientationErrorKind::Quaternion => quaternion_error(q, q_d),
        OrientationErrorKind::Paper => {
            paper_error(&q.to_rotation_matrix(), &q_d.to_rotation_matrix())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_errors_point_toward_the_desired_attitude() {
        // Sign pinned by erratum 3 (docs/paper.md): R = I, R_d = Rot_z(θ) gives +sin θ ẑ.
        for theta in [0.1_f64, 0.5, 1.2, -0.7] {
            let rd = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
            let e = paper_error(&Rotation3::identity(), &rd.to_rotation_matrix());
            assert!((e - Vector3::z() * theta.sin()).norm() < 1e-15, "paper {e}");
            let e = quaternion_error(&UnitQuaternion::identity(), &rd);
            assert!(
                (e - Vector3::z() * 2.0 * (theta / 2.0).sin()).norm() < 1e-15,
                "quat {e}"
            );
        }
    }

    #[test]
    fn errors_agree_to_first_order_and_vanish_at_the_target() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let small = UnitQuaternion::from_scaled_axis(Vector3::new(1e-4, -2e-4, 3e-4));
        let qd = small * q;
        let (ep, eq) = (
            orientation_error(OrientationErrorKind::Paper, &q, &qd),
            orientation_error(OrientationErrorKind::Quaternion, &q, &qd),
        );
        assert!((ep - small.scaled_axis()).norm() < 1e-10);
        assert!((eq - small.scaled_axis()).norm() < 1e-10);
        assert!(
            quaternion_error(&q, &q).norm() < 1e-15
                && paper_error(&q.into(), &q.into()).norm() < 1e-15
        );
    }

    #[test]
    fn quaternion_error_takes_the_short_way_and_survives_large_angles() {
        let qd = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 3.0);
        let e = quaternion_error(&UnitQuaternion::identity(), &qd);
        assert!(e.x > 0.0 && (e.norm() - 2.0 * 1.5_f64.sin()).abs() < 1e-12);
        // The same attitude written as −Q gives the same error.
        let neg = UnitQuaternion::new_unchecked(-qd.into_inner());
        assert!((quaternion_error(&UnitQuaternion::identity(), &neg) - e).norm() < 1e-15);
        // The paper's error collapses beyond π/2: at θ = 3 rad it is only sin 3 ≈ 0.14.
        let p = paper_error(&Rotation3::identity(), &qd.to_rotation_matrix());
        assert!(p.norm() < 0.15);
    }
}
