//! A wrist sensor's bias and the tool's mass and centre of mass beyond it, from
//! static poses with nothing held.
//!
//! At rest, a sensor under a tool of mass m whose centre of mass is c (sensor
//! frame) reads the tool's weight and its own bias b:
//!
//! f = m u + b_f,   τ = c × (m u) + b_m = −[u]× (m c) + b_m,
//!
//! u the gravity vector in the sensor frame (R_sᵀ g, from the arm's forward
//! kinematics). Linear in x = (m, m c, b_f, b_m): six rows per pose, ten unknowns,
//! solved by least squares (SVD, columns scaled), each kind of row weighted by its
//! own residual (forces in N, moments in N·m). The unknowns are separable only if the
//! gravity directions differ enough: with all of them along one line, m c along it
//! and the mass against the bias cannot be told apart. The design's condition
//! number is checked first and a poor pose set refused, saying how the directions
//! lie.

use crate::lsq::{Solved, reweighted_by_kind, rms_by_kind, skew, solve_scaled};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3, Vector6};

/// The largest condition number of the scaled design accepted. The eight poses
/// of [`crate::wrist_poses::OFFSETS`] measure 2.0 on a UR5, and about 10 / w with
/// the wrist's joints limited to ±w rad (a PUMA 560: 14.6 at ±0.5, 52 at ±0.2, 202
/// at ±0.05). Beyond 50 a reading's noise is amplified fifty-fold into the
/// estimate, and the tool's centre of mass (a moment's worth of millimetres) is
/// the first to go.
pub const MAX_CONDITION: f64 = 50.0;

/// One static pose's averaged reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticSample {
    /// Gravity in the sensor frame, m/s² (R_sᵀ g: the arm's forward kinematics).
    pub gravity: Vector3<f64>,
    /// The reading, averaged over the pose's dwell: force (N), moment (N·m), sensor
    /// frame.
    pub wrench: Vector6<f64>,
}

/// What the poses gave.
#[derive(Debug, Clone, PartialEq)]
pub struct WristEstimate {
    /// The sensor's bias: force (N), moment (N·m).
    pub bias: Vector6<f64>,
    /// The tool's mass, kg.
    pub mass: f64,
    /// The tool's centre of mass, sensor frame, m.
    pub com: Vector3<f64>,
    /// One standard deviation of each: bias force and moment (per axis, the
    /// largest), mass, centre of mass (the largest axis).
    pub std: WristStd,
    /// The residual's RMS after the fit: force (N), moment (N·m).
    pub residual: (f64, f64),
    /// The scaled design's condition number.
    pub condition: f64,
}

/// The standard deviations of a [`WristEstimate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristStd {
    /// Bias force, N (the largest axis).
    pub bias_force: f64,
    /// Bias moment, N·m (the largest axis).
    pub bias_moment: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m (the largest axis).
    pub com: f64,
}

/// Why no estimate was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WristRefusal {
    /// Fewer poses than can determine ten unknowns.
    #[error("{given} poses: at least 3 are needed, with different gravity directions")]
    TooFewPoses {
        /// How many were given.
        given: usize,
    },
    /// A sample with a NaN or an infinity.
    #[error("pose {pose}: its reading or gravity is not finite")]
    NotFinite {
        /// The sample's index.
        pose: usize,
    },
    /// The gravity directions do not separate the unknowns.
    #[error(
        "the poses cannot separate bias, mass and centre of mass: condition {condition:.3e} \
         above {limit}; {how}"
    )]
    PoorlyConditioned {
        /// The scaled design's condition number.
        condition: f64,
        /// [`MAX_CONDITION`].
        limit: f64,
        /// How the gravity directions lie, and what to add.
        how: String,
    },
}

/// The design: six rows per sample, columns (m, m c, b_f, b_m).
fn design(samples: &[StaticSample]) -> (DMatrix<f64>, DVector<f64>) {
    let n = samples.len();
    let mut a = DMatrix::zeros(6 * n, 10);
    let mut y = DVector::zeros(6 * n);
    for (k, s) in samples.iter().enumerate() {
        let r = 6 * k;
        a.view_mut((r, 0), (3, 1)).copy_from(&s.gravity);
        a.view_mut((r, 4), (3, 3)).copy_from(&Matrix3::identity());
        a.view_mut((r + 3, 1), (3, 3))
            .copy_from(&(-skew(&s.gravity)));
        a.view_mut((r + 3, 7), (3, 3))
            .copy_from(&Matrix3::identity());
        y.rows_mut(r, 6).copy_from(&s.wrench);
    }
    (a, y)
}

/// How the gravity directions lie: the spread of their unit vectors about their
/// mean, as the singular values of that spread (a line has one, a plane two).
fn spread(samples: &[StaticSample]) -> String {
    let units: Vec<Vector3<f64>> = samples.iter().map(|s| s.gravity.normalize()).collect();
    let mean = units.iter().sum::<Vector3<f64>>() / units.len() as f64;
    let mut m = DMatrix::zeros(units.len(), 3);
    for (k, u) in units.iter().enumerate() {
        m.row_mut(k).copy_from(&(u - mean).transpose());
    }
    let sv = m.singular_values();
    let mut s: Vec<f64> = sv.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let shape = match s.iter().filter(|&&x| x > 0.05 * s[0].max(1e-12)).count() {
        0 => "all the same",
        1 => "along one line",
        2 => "in one plane",
        _ => "spread, but not enough",
    };
    format!(
        "the gravity directions in the sensor frame lie {shape} (spread {:.3}, {:.3}, {:.3}): \
         add poses that turn the tool about another axis",
        s[0],
        s.get(1).copied().unwrap_or(0.0),
        s.get(2).copied().unwrap_or(0.0)
    )
}

/// The scaled design's condition number for poses with these gravity directions
/// (their readings play no part: a pose set can be checked before it is visited).
pub fn condition_of(samples: &[StaticSample]) -> f64 {
    let (a, y) = design(samples);
    solve_scaled(&a, &y).condition
}

/// The refusal a pose set of `condition` earns, if any.
pub(crate) fn refusal_for(samples: &[StaticSample], condition: f64) -> Option<WristRefusal> {
    (condition.is_nan() || condition > MAX_CONDITION).then(|| WristRefusal::PoorlyConditioned {
        condition,
        limit: MAX_CONDITION,
        how: spread(samples),
    })
}

/// The bias, tool mass and centre of mass from `samples` (static, nothing held,
/// each averaged over its dwell), or why they cannot be told apart.
pub fn estimate_wrist(samples: &[StaticSample]) -> Result<WristEstimate, WristRefusal> {
    if samples.len() < 3 {
        return Err(WristRefusal::TooFewPoses {
            given: samples.len(),
        });
    }
    if let Some(pose) = samples.iter().position(|s| {
        !(s.gravity
            .iter()
            .chain(s.wrench.iter())
            .all(|v| v.is_finite()))
    }) {
        return Err(WristRefusal::NotFinite { pose });
    }
    let (a, y) = design(samples);
    let first = solve_scaled(&a, &y);
    let condition = first.condition;
    if let Some(refusal) = refusal_for(samples, condition) {
        return Err(refusal);
    }
    let (Solved { x, cov, .. }, weighted) = reweighted_by_kind(&a, &y, &first);
    let residual = rms_by_kind(&(&y - &a * &x));
    // The weighted residual's variance per degree of freedom scales the covariance.
    let dof = (a.nrows() - a.ncols()).max(1) as f64;
    let sigma2 = weighted / dof;
    let var = |i: usize| (cov[(i, i)] * sigma2).max(0.0);
    let mass = x[0];
    let p = Vector3::new(x[1], x[2], x[3]);
    let com = p / mass;
    // c = p / m: to first order σ_c ≈ σ_p / m (the mass is known to far better).
    let std = WristStd {
        bias_force: (4..7).map(var).fold(0.0, f64::max).sqrt(),
        bias_moment: (7..10).map(var).fold(0.0, f64::max).sqrt(),
        mass: var(0).sqrt(),
        com: (1..4).map(var).fold(0.0, f64::max).sqrt() / mass.abs().max(1e-9),
    };
    Ok(WristEstimate {
        bias: Vector6::new(x[4], x[5], x[6], x[7], x[8], x[9]),
        mass,
        com,
        std,
        residual,
        condition,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    /// A sensor's averaged reading under a tool at orientation `r` (sensor to world):
    /// the weight, the bias, and noise of σ_f, σ_m after averaging.
    fn reading(
        r: &UnitQuaternion<f64>,
        tool: (f64, Vector3<f64>),
        bias: &Vector6<f64>,
        noise: (f64, f64),
        rng: &mut ChaCha8Rng,
    ) -> StaticSample {
        let u = r.inverse() * G;
        let f = u * tool.0;
        let m = tool.1.cross(&f);
        let nf = Normal::new(0.0, noise.0).unwrap();
        let nm = Normal::new(0.0, noise.1).unwrap();
        let mut w = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z) + bias;
        for i in 0..6 {
            w[i] += if i < 3 {
                nf.sample(rng)
            } else {
                nm.sample(rng)
            };
        }
        StaticSample {
            gravity: u,
            wrench: w,
        }
    }

    /// Eight orientations a wrist reaches by turning its last joints: tool down,
    /// tilted 60° four ways, sideways twice, and up-ish.
    fn eight() -> Vec<UnitQuaternion<f64>> {
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let t = |axis: Vector3<f64>, a: f64| {
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a) * down
        };
        vec![
            down,
            t(Vector3::x(), 1.05),
            t(-Vector3::x(), 1.05),
            t(Vector3::y(), 1.05),
            t(-Vector3::y(), 1.05),
            t(Vector3::x(), 1.57),
            t(Vector3::y(), 1.57),
            t(Vector3::new(1.0, 1.0, 0.0), 2.3),
        ]
    }

    /// A 1.15 kg gripper 6 cm out, a sensor biased (1.5, −2, 3) N / (0.05, −0.03,
    /// 0.02) N·m, readings averaged over 0.5 s of 1 kHz samples of σ 0.1 N /
    /// 0.005 N·m (two-arm-real's sensor): recovered far inside the goals (0.1 N,
    /// 0.01 N·m, 1 %, 2 mm), over ten seeds, with standard deviations that cover
    /// the error.
    #[test]
    fn eight_poses_recover_bias_mass_and_centre_of_mass() {
        let tool = (1.15, Vector3::new(0.004, -0.002, 0.06));
        let bias = Vector6::new(1.5, -2.0, 3.0, 0.05, -0.03, 0.02);
        let avg = (500f64).sqrt();
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let samples: Vec<_> = eight()
                .iter()
                .map(|r| reading(r, tool, &bias, (0.1 / avg, 0.005 / avg), &mut rng))
                .collect();
            let e = estimate_wrist(&samples).unwrap();
            let db = e.bias - bias;
            let (ef, em) = (db.fixed_rows::<3>(0).norm(), db.fixed_rows::<3>(3).norm());
            assert!(
                ef < 0.02 && em < 0.002,
                "seed {seed}: bias off {ef} N, {em} N·m"
            );
            assert!(
                ((e.mass - tool.0) / tool.0).abs() < 0.002,
                "seed {seed}: {}",
                e.mass
            );
            assert!((e.com - tool.1).norm() < 2e-4, "seed {seed}: {}", e.com);
            assert!(e.std.mass > 0.0 && (e.mass - tool.0).abs() < 5.0 * e.std.mass);
            assert!(e.condition < MAX_CONDITION, "{}", e.condition);
            assert!(
                e.residual.0 < 0.05 && e.residual.1 < 0.005,
                "{:?}",
                e.residual
            );
        }
    }

    /// Noise-free readings are fitted exactly: the estimator has no bias of its own.
    #[test]
    fn exact_readings_give_the_exact_tool() {
        let tool = (0.7, Vector3::new(-0.01, 0.02, 0.09));
        let bias = Vector6::new(-0.4, 0.2, 1.1, -0.01, 0.004, 0.03);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let samples: Vec<_> = eight()[..4]
            .iter()
            .map(|r| reading(r, tool, &bias, (1e-300, 1e-300), &mut rng))
            .collect();
        let e = estimate_wrist(&samples).unwrap();
        assert!((e.bias - bias).norm() < 1e-9, "{}", e.bias - bias);
        assert!((e.mass - tool.0).abs() < 1e-9 && (e.com - tool.1).norm() < 1e-9);
    }

    /// Turning the tool only about gravity leaves every reading the same: mass and
    /// bias cannot be told apart, and the refusal says the directions are all one.
    /// Three poses a nanoradian apart are the same poses. Too few poses and a NaN
    /// are refused before any fit.
    #[test]
    fn a_degenerate_pose_set_is_refused_saying_how_it_lies() {
        let tool = (1.0, Vector3::new(0.0, 0.0, 0.05));
        let bias = Vector6::zeros();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let about_gravity: Vec<_> = (0..6)
            .map(|k| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), k as f64))
            .map(|r| reading(&r, tool, &bias, (0.001, 0.0001), &mut rng))
            .collect();
        let e = estimate_wrist(&about_gravity).unwrap_err();
        assert!(
            matches!(e, WristRefusal::PoorlyConditioned { .. })
                && e.to_string().contains("all the same"),
            "{e}"
        );
        let a_line = [0.0, 1e-9, -1e-9]
            .map(|a| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a))
            .map(|r| reading(&r, tool, &bias, (0.001, 0.0001), &mut rng));
        assert!(matches!(
            estimate_wrist(&a_line),
            Err(WristRefusal::PoorlyConditioned { .. })
        ));
        assert_eq!(
            estimate_wrist(&about_gravity[..2]),
            Err(WristRefusal::TooFewPoses { given: 2 })
        );
        let mut bad = about_gravity.clone();
        bad[3].wrench[4] = f64::NAN;
        assert_eq!(
            estimate_wrist(&bad),
            Err(WristRefusal::NotFinite { pose: 3 })
        );
    }
}
