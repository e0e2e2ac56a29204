//! The arms' relative bases from a jointly held object: a closed chain.
//!
//! Both tools hold one rigid body. At each pose k the controller's forward
//! kinematics (its nominal bases, the encoders' angles) give arm 0's tool A_k and
//! arm i's tool B_k in the world. If the true world differs from the nominal one by
//! C_0 at arm 0 and C_i at arm i (a true tool is C · the nominal one), and the
//! grasps truly hold the object at G_0 and G_i, then
//!
//! A_k · Z = X · B_k,   X = C_0⁻¹ C_i,   Z = G_0⁻¹ G_i,
//!
//! for every k: the robot-world/hand-eye form "AZ = XB", two constant unknowns.
//! Only X, arm i's base relative to arm 0's, is observable (a common offset of the
//! whole cell is not), and Z, where arm i's tool sits in arm 0's tool frame. Both
//! are found by Gauss–Newton on SE(3) × SE(3) (12 parameters, right perturbations),
//! the residual at each pose the position and rotation vector of
//! (A_k Z)⁻¹ X B_k, position and rotation rows each weighted by their own residual.
//! The poses must turn the object about at least two axes; a set that does not is
//! refused, saying so.

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

/// The largest condition number of the weighted normal equations accepted.
pub const MAX_CONDITION: f64 = 1.0e8;

/// One pose of the held object: the two arms' tools as the controller's forward
/// kinematics puts them (world frame, nominal bases).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldPose {
    /// The reference arm's (arm 0's) tool.
    pub reference: Isometry3<f64>,
    /// The other arm's tool.
    pub other: Isometry3<f64>,
}

/// What the poses gave.
#[derive(Debug, Clone, PartialEq)]
pub struct BasesEstimate {
    /// X: the correction of the other arm's base relative to the reference's (world
    /// frame; its true tool is X · the nominal one, with the reference's taken as
    /// right).
    pub base: Isometry3<f64>,
    /// Z: the other arm's tool in the reference arm's tool frame, as held.
    pub grasp: Isometry3<f64>,
    /// One standard deviation of X: position (the largest axis, m) and rotation
    /// (the largest axis, rad).
    pub std: (f64, f64),
    /// The residual's RMS after the fit: position (m), rotation (rad).
    pub residual: (f64, f64),
    /// Gauss–Newton iterations taken.
    pub iterations: usize,
}

/// Why no estimate was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BasesRefusal {
    /// Fewer poses than can fix twelve unknowns.
    #[error("{given} poses: at least 3 are needed, turning the object about two axes")]
    TooFewPoses {
        /// How many were given.
        given: usize,
    },
    /// A pose with a NaN or an infinity.
    #[error("pose {pose}: a tool pose is not finite")]
    NotFinite {
        /// Its index.
        pose: usize,
    },
    /// The poses leave a direction of the unknowns unseen.
    #[error(
        "the poses cannot fix both the base and the grasp: condition {condition:.3e} above \
         {limit:.0e}; the object turns about {turns}: add poses that turn it about another axis"
    )]
    PoorlyConditioned {
        /// The normal equations' condition number.
        condition: f64,
        /// [`MAX_CONDITION`].
        limit: f64,
        /// How the object's rotations lie.
        turns: String,
    },
}

/// A small motion: translation and rotation vector.
fn exp(d: &Vector6<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(d[0], d[1], d[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])),
    )
}

/// The residual of one pose: (A Z)⁻¹ X B as position and rotation vector.
fn residual(p: &HeldPose, x: &Isometry3<f64>, z: &Isometry3<f64>) -> Vector6<f64> {
    let e = (p.reference * z).inverse() * x * p.other;
    let (t, r) = (e.translation.vector, e.rotation.scaled_axis());
    Vector6::new(t.x, t.y, t.z, r.x, r.y, r.z)
}

/// The stacked, weighted residuals and their Jacobian in the 12 perturbations.
fn linearise(
    poses: &[HeldPose],
    x: &Isometry3<f64>,
    z: &Isometry3<f64>,
    w: (f64, f64),
) -> (DVector<f64>, DMatrix<f64>) {
    let n = poses.len();
    let weight = |i: usize| if i % 6 < 3 { w.0 } else { w.1 };
    let r = DVector::from_iterator(
        6 * n,
        poses
            .iter()
            .flat_map(|p| residual(p, x, z).iter().copied().collect::<Vec<_>>())
            .enumerate()
            .map(|(i, v)| v * weight(i)),
    );
    let h = 1e-7;
    let mut j = DMatrix::zeros(6 * n, 12);
    for c in 0..12 {
        let d = Vector6::from_fn(|i, _| if i == c % 6 { h } else { 0.0 });
        let (xp, zp) = if c < 6 {
            (x * exp(&d), *z)
        } else {
            (*x, z * exp(&d))
        };
        for (k, p) in poses.iter().enumerate() {
            let rp = residual(p, &xp, &zp);
            for i in 0..6 {
                j[(6 * k + i, c)] = (rp[i] * weight(6 * k + i) - r[6 * k + i]) / h;
            }
        }
    }
    (r, j)
}

/// The RMS of the position rows and of the rotation rows of unweighted residuals.
fn rms(poses: &[HeldPose], x: &Isometry3<f64>, z: &Isometry3<f64>) -> (f64, f64) {
    let (mut p, mut r) = (0.0, 0.0);
    for pose in poses {
        let e = residual(pose, x, z);
        p += e.fixed_rows::<3>(0).norm_squared();
        r += e.fixed_rows::<3>(3).norm_squared();
    }
    let n = (3 * poses.len()) as f64;
    ((p / n).sqrt(), (r / n).sqrt())
}

/// How the object's rotations between poses lie (relative to the first).
fn turns(poses: &[HeldPose]) -> String {
    let axes: Vec<Vector3<f64>> = poses
        .iter()
        .skip(1)
        .map(|p| (poses[0].reference.rotation.inverse() * p.reference.rotation).scaled_axis())
        .collect();
    let mut m = DMatrix::zeros(axes.len().max(1), 3);
    for (k, a) in axes.iter().enumerate() {
        m.row_mut(k).copy_from(&a.transpose());
    }
    let mut s: Vec<f64> = m.singular_values().iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let big = s.iter().filter(|&&v| v > 0.02 * s[0].max(1e-12)).count();
    match big {
        0 => "no axis at all (it never turns)".into(),
        1 => "one axis only".into(),
        _ => format!(
            "axes spread {:.3}, {:.3}, {:.3} rad",
            s[0],
            s[1],
            s.get(2).unwrap_or(&0.0)
        ),
    }
}

/// The other arm's base relative to the reference's, and the grasp between them,
/// from `poses` of one object held by both.
pub fn estimate_bases(poses: &[HeldPose]) -> Result<BasesEstimate, BasesRefusal> {
    if poses.len() < 3 {
        return Err(BasesRefusal::TooFewPoses { given: poses.len() });
    }
    let finite = |t: &Isometry3<f64>| {
        t.translation.vector.iter().all(|v| v.is_finite())
            && t.rotation.coords.iter().all(|v| v.is_finite())
    };
    if let Some(pose) = poses
        .iter()
        .position(|p| !(finite(&p.reference) && finite(&p.other)))
    {
        return Err(BasesRefusal::NotFinite { pose });
    }
    // Start: the nominal base (no correction), the grasp as the first pose has it.
    let mut x = Isometry3::identity();
    let mut z = poses[0].reference.inverse() * poses[0].other;
    // Weights: a millimetre against a milliradian to begin with, then each kind of
    // row by its own residual.
    let mut w = (1.0e3, 1.0e3);
    let mut iterations = 0;
    let mut condition = 0.0;
    let mut normal = DMatrix::zeros(12, 12);
    for round in 0..2 {
        for _ in 0..30 {
            iterations += 1;
            let (r, j) = linearise(poses, &x, &z, w);
            normal = j.transpose() * &j;
            let sv = normal.singular_values();
            condition = sv.max() / sv.min().max(1e-300);
            let Some(step) = normal
                .clone()
                .cholesky()
                .map(|c| c.solve(&(-(j.transpose() * r))))
            else {
                condition = f64::INFINITY;
                break;
            };
            x *= exp(&Vector6::from_column_slice(&step.as_slice()[..6]));
            z *= exp(&Vector6::from_column_slice(&step.as_slice()[6..]));
            if step.norm() < 1e-12 {
                break;
            }
        }
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(BasesRefusal::PoorlyConditioned {
                condition,
                limit: MAX_CONDITION,
                turns: turns(poses),
            });
        }
        if round == 0 {
            let (p, r) = rms(poses, &x, &z);
            w = (1.0 / p.max(1e-9), 1.0 / r.max(1e-9));
        }
    }
    // Covariance: σ² (JᵀJ)⁻¹, σ² the weighted residual's variance per degree of
    // freedom (about 1 after the reweighting).
    let (r, _) = linearise(poses, &x, &z, w);
    let dof = (6 * poses.len()).saturating_sub(12).max(1) as f64;
    let sigma2 = r.norm_squared() / dof;
    let cov = normal
        .try_inverse()
        .unwrap_or_else(|| DMatrix::zeros(12, 12))
        * sigma2;
    let sd = |range: std::ops::Range<usize>| {
        range
            .map(|i| cov[(i, i)].max(0.0).sqrt())
            .fold(0.0, f64::max)
    };
    Ok(BasesEstimate {
        base: x,
        grasp: z,
        std: (sd(0..3), sd(3..6)),
        residual: rms(poses, &x, &z),
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        exp(&Vector6::new(t[0], t[1], t[2], r[0], r[1], r[2]))
    }

    /// Exact data from a known X and Z: recovered to rounding, from a start 20 mm
    /// and 50 mrad away.
    #[test]
    fn exact_poses_give_the_exact_base_and_grasp() {
        let x = pose([0.02, -0.015, 0.01], [0.03, -0.05, 0.02]);
        let z = pose([0.0, 0.4, 0.0], [3.1, 0.0, 0.0]);
        let poses: Vec<HeldPose> = (0..6)
            .map(|k| {
                let a = pose(
                    [0.3 + 0.02 * k as f64, 0.01 * k as f64, 0.35],
                    [
                        0.2 * (k as f64).sin(),
                        0.3 * (k as f64).cos(),
                        0.1 * k as f64,
                    ],
                );
                // A Z = X B  ⇒  B = X⁻¹ A Z.
                HeldPose {
                    reference: a,
                    other: x.inverse() * a * z,
                }
            })
            .collect();
        let e = estimate_bases(&poses).unwrap();
        let dx = x.inverse() * e.base;
        assert!(
            dx.translation.vector.norm() < 1e-9,
            "{}",
            dx.translation.vector
        );
        assert!(dx.rotation.angle() < 1e-9);
        assert!((z.inverse() * e.grasp).translation.vector.norm() < 1e-9);
    }

    /// An object that only translates, or turns about one axis only, leaves the base
    /// and the grasp confounded: refused, saying how it turns.
    #[test]
    fn poses_turning_about_one_axis_are_refused() {
        let x = pose([0.01, 0.0, 0.0], [0.0, 0.0, 0.02]);
        let z = pose([0.0, 0.4, 0.0], [3.1, 0.0, 0.0]);
        let about_z: Vec<HeldPose> = (0..6)
            .map(|k| {
                let a = pose([0.3, 0.01 * k as f64, 0.35], [0.0, 0.0, 0.2 * k as f64]);
                HeldPose {
                    reference: a,
                    other: x.inverse() * a * z,
                }
            })
            .collect();
        let e = estimate_bases(&about_z).unwrap_err();
        assert!(
            matches!(e, BasesRefusal::PoorlyConditioned { .. })
                && e.to_string().contains("one axis only"),
            "{e}"
        );
        assert_eq!(
            estimate_bases(&about_z[..2]),
            Err(BasesRefusal::TooFewPoses { given: 2 })
        );
    }
}
