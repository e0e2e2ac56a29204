//! How well the cell tracked, from the coordinator's own estimates: the absolute
//! motion's error (p_ad − p_a and the angle between R_a and R_ad) and the internal
//! wrench's (ᵃh_r − ᵃh_rd per pair), summed while the object is carried together
//! after a settle time. The core keeps one; `sim` keeps another beside the world's
//! truth, on its own clock, with the same arithmetic.

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Sums of squared errors and the largest errors over the steps counted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Accuracy {
    n: u64,
    pos_sq: f64,
    pos_max: f64,
    ori_sq: f64,
    ori_max: f64,
    force_sq: f64,
    force_max: f64,
    moment_sq: f64,
}

/// RMS and maxima of an [`Accuracy`] (0 before any step counted).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct AccuracySummary {
    /// Steps counted.
    pub accuracy_steps: u64,
    /// RMS of |p_ad − p_a|, m.
    pub absolute_position_rms_m: f64,
    /// Max of |p_ad − p_a|, m.
    pub absolute_position_max_m: f64,
    /// RMS of the angle between R_a and R_ad, rad.
    pub absolute_orientation_rms_rad: f64,
    /// Max of that angle, rad.
    pub absolute_orientation_max_rad: f64,
    /// RMS over steps of the internal force error, all pairs (‖ᵃf_r − ᵃf_rd‖), N.
    pub internal_force_rms_n: f64,
    /// Max over steps and pairs of the internal force error, N.
    pub internal_force_max_n: f64,
    /// RMS over steps of the internal moment error, all pairs, N·m.
    pub internal_moment_rms_nm: f64,
}

/// The internal wrench errors of one step: Σ‖Δf‖², Σ‖Δm‖² over pairs and the
/// largest ‖Δf‖.
pub fn internal_errors(internal: &[Vector6<f64>], desired: &[Vector6<f64>]) -> (f64, f64, f64) {
    let (mut f_sq, mut m_sq, mut f_max) = (0.0, 0.0, 0.0_f64);
    for (h, hd) in internal.iter().zip(desired) {
        let d = h - hd;
        let f = d.fixed_rows::<3>(0).norm_squared();
        f_sq += f;
        f_max = f_max.max(f.sqrt());
        m_sq += d.fixed_rows::<3>(3).norm_squared();
    }
    (f_sq, m_sq, f_max)
}

impl Accuracy {
    /// Counts one step: `e_p` = p_ad − p_a, the attitudes R_a and R_ad, and the
    /// internal wrench errors of [`internal_errors`].
    pub fn observe(
        &mut self,
        e_p: &Vector3<f64>,
        (r_a, r_ad): (&UnitQuaternion<f64>, &UnitQuaternion<f64>),
        (f_sq, m_sq, f_max): (f64, f64, f64),
    ) {
        let ori = r_a.angle_to(r_ad);
        self.n += 1;
        self.pos_sq += e_p.norm_squared();
        self.pos_max = self.pos_max.max(e_p.norm());
        self.ori_sq += ori * ori;
        self.ori_max = self.ori_max.max(ori);
        self.force_sq += f_sq;
        self.force_max = self.force_max.max(f_max);
        self.moment_sq += m_sq;
    }

    /// Steps counted.
    pub fn steps(&self) -> u64 {
        self.n
    }

    /// The RMS and maxima so far.
    pub fn summary(&self) -> AccuracySummary {
        let n = self.n.max(1) as f64;
        AccuracySummary {
            accuracy_steps: self.n,
            absolute_position_rms_m: (self.pos_sq / n).sqrt(),
            absolute_position_max_m: self.pos_max,
            absolute_orientation_rms_rad: (self.ori_sq / n).sqrt(),
            absolute_orientation_max_rad: self.ori_max,
            internal_force_rms_n: (self.force_sq / n).sqrt(),
            internal_force_max_n: self.force_max,
            internal_moment_rms_nm: (self.moment_sq / n).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_and_maxima_of_known_errors() {
        let mut a = Accuracy::default();
        assert_eq!(a.summary().absolute_position_rms_m, 0.0);
        let id = UnitQuaternion::identity();
        let tilted = UnitQuaternion::from_euler_angles(0.02, 0.0, 0.0);
        let h = [Vector6::new(3.0, 4.0, 0.0, 0.0, 0.0, 2.0)];
        let hd = [Vector6::zeros()];
        a.observe(
            &Vector3::new(0.003, 0.004, 0.0),
            (&id, &tilted),
            internal_errors(&h, &hd),
        );
        a.observe(&Vector3::zeros(), (&id, &id), internal_errors(&hd, &hd));
        let s = a.summary();
        assert_eq!(s.accuracy_steps, 2);
        assert!((s.absolute_position_rms_m - (0.005f64.powi(2) / 2.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.absolute_position_max_m, 0.005);
        assert!((s.absolute_orientation_max_rad - 0.02).abs() < 1e-12);
        assert!((s.internal_force_rms_n - (25.0f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.internal_force_max_n, 5.0);
        assert!((s.internal_moment_rms_nm - 2.0f64.sqrt()).abs() < 1e-12);
    }
}
