//! The payload's mass, centre of mass and inertia while it is carried.
//!
//! The arms' contact wrenches, summed at the object's frame (the grasp matrix W,
//! eq. 4), accelerate a rigid body. Newton–Euler about the object's frame origin,
//! everything in the object's frame (ω, α its angular velocity and acceleration,
//! a its origin's acceleration less gravity, R its rotation):
//!
//! f = m a + ([α]× + [ω]×²) (m c),
//! τ = I_o α + ω × (I_o ω) + (m c) × a,
//!
//! linear in φ = (m, m c, I_o) — ten parameters, I_o the inertia about the frame's
//! origin (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) — and solved by least squares (columns
//! scaled; force and moment rows weighted by their own residuals). The centre of mass
//! is m c / m, the inertia about it I_o − m (|c|² 1 − c cᵀ) (parallel axes). A motion
//! that does not turn the object about every axis leaves parts of the inertia
//! unseen: refused, saying so.

use crate::lsq::{Solved, reweighted_by_kind, rms_by_kind, skew, solve_scaled};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, SymmetricEigen, Vector3, Vector6};

/// The largest condition number of the scaled design accepted.
pub const MAX_CONDITION: f64 = 1.0e4;

/// One instant of the carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarriedSample {
    /// The object's pose (world).
    pub pose: Isometry3<f64>,
    /// Its angular velocity (world), rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Its angular acceleration (world), rad/s².
    pub angular_acceleration: Vector3<f64>,
    /// Its frame origin's acceleration (world), m/s².
    pub acceleration: Vector3<f64>,
    /// The arms' wrench on it, summed at its frame origin (world): force (N),
    /// moment (N·m).
    pub wrench: Vector6<f64>,
}

/// What the carry gave.
#[derive(Debug, Clone, PartialEq)]
pub struct PayloadEstimate {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, object frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, object axes, kg·m².
    pub inertia: Matrix3<f64>,
    /// Its principal moments, ascending, kg·m².
    pub principal: Vector3<f64>,
    /// The residual's RMS: force (N), moment (N·m).
    pub residual: (f64, f64),
    /// The scaled design's condition number.
    pub condition: f64,
}

/// Why no estimate was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PayloadRefusal {
    /// Fewer samples than unknowns.
    #[error("{given} samples: at least 2 are needed, over a motion that turns the object")]
    TooFewSamples {
        /// How many.
        given: usize,
    },
    /// A sample with a NaN or an infinity.
    #[error("sample {sample}: not finite")]
    NotFinite {
        /// Its index.
        sample: usize,
    },
    /// The motion leaves a direction of the parameters unseen.
    #[error(
        "the motion cannot separate the payload's parameters: condition {condition:.3e} above \
         {limit:.0e}; the least-excited parameter is {weakest}: turn the object about every \
         axis, faster"
    )]
    PoorlyConditioned {
        /// The scaled design's condition number.
        condition: f64,
        /// [`MAX_CONDITION`].
        limit: f64,
        /// The parameter the smallest singular direction weighs most.
        weakest: &'static str,
    },
}

const NAMES: [&str; 10] = [
    "the mass", "m·c_x", "m·c_y", "m·c_z", "I_xx", "I_xy", "I_xz", "I_yy", "I_yz", "I_zz",
];

/// I v as a linear map of the six inertia components (Ixx, Ixy, Ixz, Iyy, Iyz, Izz).
fn inertia_map(v: &Vector3<f64>) -> nalgebra::Matrix3x6<f64> {
    nalgebra::Matrix3x6::new(
        v.x, v.y, v.z, 0.0, 0.0, 0.0, //
        0.0, v.x, 0.0, v.y, v.z, 0.0, //
        0.0, 0.0, v.x, 0.0, v.y, v.z,
    )
}

/// The design (six rows per sample) and the readings, in the object's frame.
fn design(samples: &[CarriedSample], gravity: &Vector3<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let n = samples.len();
    let mut a = DMatrix::zeros(6 * n, 10);
    let mut y = DVector::zeros(6 * n);
    for (k, s) in samples.iter().enumerate() {
        let rt = s.pose.rotation.inverse();
        let w = rt * s.angular_velocity;
        let al = rt * s.angular_acceleration;
        let acc = rt * (s.acceleration - gravity);
        let r = 6 * k;
        a.view_mut((r, 0), (3, 1)).copy_from(&acc);
        a.view_mut((r, 1), (3, 3))
            .copy_from(&(skew(&al) + skew(&w) * skew(&w)));
        a.view_mut((r + 3, 1), (3, 3)).copy_from(&(-skew(&acc)));
        a.view_mut((r + 3, 4), (3, 6))
            .copy_from(&(inertia_map(&al) + skew(&w) * inertia_map(&w)));
        let f = rt * s.wrench.fixed_rows::<3>(0);
        let m = rt * s.wrench.fixed_rows::<3>(3);
        y.rows_mut(r, 3).copy_from(&f);
        y.rows_mut(r + 3, 3).copy_from(&m);
    }
    (a, y)
}

/// The payload's parameters from `samples` of its carry, under `gravity` (world).
pub fn estimate_payload(
    samples: &[CarriedSample],
    gravity: &Vector3<f64>,
) -> Result<PayloadEstimate, PayloadRefusal> {
    if samples.len() < 2 {
        return Err(PayloadRefusal::TooFewSamples {
            given: samples.len(),
        });
    }
    let finite = |s: &CarriedSample| {
        s.pose.translation.vector.iter().all(|v| v.is_finite())
            && s.pose.rotation.coords.iter().all(|v| v.is_finite())
            && s.angular_velocity.iter().all(|v| v.is_finite())
            && s.angular_acceleration.iter().all(|v| v.is_finite())
            && s.acceleration.iter().all(|v| v.is_finite())
            && s.wrench.iter().all(|v| v.is_finite())
    };
    if let Some(sample) = samples.iter().position(|s| !finite(s)) {
        return Err(PayloadRefusal::NotFinite { sample });
    }
    let (a, y) = design(samples, gravity);
    let first = solve_scaled(&a, &y);
    let condition = first.condition;
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(PayloadRefusal::PoorlyConditioned {
            condition,
            limit: MAX_CONDITION,
            weakest: NAMES[first.weakest],
        });
    }
    let (Solved { x, .. }, _) = reweighted_by_kind(&a, &y, &first);
    let mass = x[0];
    let com = Vector3::new(x[1], x[2], x[3]) / mass;
    let io = Matrix3::new(x[4], x[5], x[6], x[5], x[7], x[8], x[6], x[8], x[9]);
    let inertia = io - (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
    let mut principal: Vec<f64> = SymmetricEigen::new(inertia)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    principal.sort_by(f64::total_cmp);
    Ok(PayloadEstimate {
        mass,
        com,
        inertia,
        principal: Vector3::new(principal[0], principal[1], principal[2]),
        residual: rms_by_kind(&(&y - &a * &x)),
        condition,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    /// The box of two-arm-pick-place, 20 % heavier than the scenario says, its
    /// centre of mass 3 cm off its middle: mass, centre (object frame), inertia
    /// about the centre.
    fn truth() -> (f64, Vector3<f64>, Matrix3<f64>) {
        (
            6.0,
            Vector3::new(0.03, -0.01, 0.02),
            Matrix3::from_diagonal(&Vector3::new(0.1, 0.065, 0.125)),
        )
    }

    /// The rigid body's wrench at its frame origin (world) for a motion: Newton–Euler
    /// about the centre, moved to the origin.
    fn wrench(
        pose: &Isometry3<f64>,
        w: &Vector3<f64>,
        al: &Vector3<f64>,
        acc: &Vector3<f64>,
    ) -> Vector6<f64> {
        let (m, c, ic) = truth();
        let r = pose.rotation;
        let rc = r * c;
        let ic_w =
            r.to_rotation_matrix().matrix() * ic * r.to_rotation_matrix().matrix().transpose();
        let a_c = acc + al.cross(&rc) + w.cross(&w.cross(&rc));
        let f = m * (a_c - G);
        let tau_c = ic_w * al + w.cross(&(ic_w * w));
        let tau_o = tau_c + rc.cross(&f);
        Vector6::new(f.x, f.y, f.z, tau_o.x, tau_o.y, tau_o.z)
    }

    /// 3 s of a carry that sways the box about all three axes (±0.3 rad at 0.7–1.3
    /// Hz) while moving it ±5 cm, sampled at 1 kHz, with the two wrist sensors'
    /// noise (σ 0.1 N, 0.005 N·m each) on the wrench and a tracking error of
    /// 0.05 m/s² and 0.05 rad/s² on the accelerations the controller reports.
    fn carry(seed: u64) -> Vec<CarriedSample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let nf = Normal::new(0.0, 0.1 * 2f64.sqrt()).unwrap();
        let nm = Normal::new(0.0, 0.005 * 2f64.sqrt()).unwrap();
        let na = Normal::new(0.0, 0.05).unwrap();
        let (amp, freq) = ([0.3, 0.25, 0.3], [0.7, 1.0, 1.3]);
        (0..3000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let ph = |i: usize| std::f64::consts::TAU * freq[i] * t;
                // Rotation vector θ(t) with small angles: ω ≈ θ̇, α ≈ θ̈ (world), made
                // consistent by building the pose from the integrated ω.
                let th = Vector3::from_fn(|i, _| amp[i] * ph(i).sin());
                let thd =
                    Vector3::from_fn(|i, _| amp[i] * std::f64::consts::TAU * freq[i] * ph(i).cos());
                let thdd = Vector3::from_fn(|i, _| {
                    -amp[i] * (std::f64::consts::TAU * freq[i]).powi(2) * ph(i).sin()
                });
                let rot = UnitQuaternion::from_scaled_axis(th);
                // For the test's purpose the body's ω and α are taken as θ̇ and θ̈
                // and the wrench computed from those same values, so model and data
                // agree exactly but for the noise.
                let p = Vector3::new(0.3 + 0.05 * ph(0).sin(), 0.05 * ph(1).cos(), 0.45);
                let acc = Vector3::new(
                    -0.05 * (std::f64::consts::TAU * freq[0]).powi(2) * ph(0).sin(),
                    -0.05 * (std::f64::consts::TAU * freq[1]).powi(2) * ph(1).cos(),
                    0.0,
                );
                let pose = Isometry3::from_parts(Translation3::from(p), rot);
                let mut h = wrench(&pose, &thd, &thdd, &acc);
                for i in 0..6 {
                    h[i] += if i < 3 {
                        nf.sample(&mut rng)
                    } else {
                        nm.sample(&mut rng)
                    };
                }
                let noisy = |v: Vector3<f64>, rng: &mut ChaCha8Rng| {
                    v + Vector3::from_fn(|_, _| na.sample(rng))
                };
                CarriedSample {
                    pose,
                    angular_velocity: thd,
                    angular_acceleration: noisy(thdd, &mut rng),
                    acceleration: noisy(acc, &mut rng),
                    wrench: h,
                }
            })
            .collect()
    }

    /// Goals: mass within 1 %, centre of mass within 5 mm, principal inertias within
    /// 10 %, in ≤ 3 s of motion; five seeds.
    #[test]
    fn three_seconds_of_swaying_carry_identify_the_payload() {
        let (m, c, ic) = truth();
        let mut p: Vec<f64> = SymmetricEigen::new(ic)
            .eigenvalues
            .iter()
            .copied()
            .collect();
        p.sort_by(f64::total_cmp);
        for seed in 0..5 {
            let e = estimate_payload(&carry(seed), &G).unwrap();
            println!(
                "seed {seed}: mass {:+.3} %, centre of mass {:.2} mm, principal {:+.1} / {:+.1} / {:+.1} %, \
                 residual {:.3} N, {:.4} N·m, condition {:.2}",
                (e.mass - m) / m * 100.0,
                (e.com - c).norm() * 1e3,
                (e.principal[0] - p[0]) / p[0] * 100.0,
                (e.principal[1] - p[1]) / p[1] * 100.0,
                (e.principal[2] - p[2]) / p[2] * 100.0,
                e.residual.0,
                e.residual.1,
                e.condition
            );
            assert!(
                ((e.mass - m) / m).abs() < 0.01,
                "seed {seed}: mass {}",
                e.mass
            );
            assert!((e.com - c).norm() < 0.005, "seed {seed}: com {}", e.com);
            for (i, (got, want)) in e.principal.iter().zip(&p).enumerate() {
                let rel = (got - want) / want;
                assert!(
                    rel.abs() < 0.10,
                    "seed {seed}: principal {i}: {got} against {want}"
                );
            }
        }
    }

    /// Carried without turning, the inertia is not seen at all: refused, naming it.
    #[test]
    fn a_carry_that_never_turns_is_refused() {
        let samples: Vec<CarriedSample> = carry(1)
            .into_iter()
            .map(|mut s| {
                s.pose.rotation = UnitQuaternion::identity();
                s.angular_velocity = Vector3::zeros();
                s.angular_acceleration = Vector3::zeros();
                s
            })
            .collect();
        let e = estimate_payload(&samples, &G).unwrap_err();
        assert!(
            matches!(e, PayloadRefusal::PoorlyConditioned { weakest, .. } if weakest.starts_with('I')),
            "{e}"
        );
        assert!(e.to_string().contains("turn the object about every axis"));
    }
}
