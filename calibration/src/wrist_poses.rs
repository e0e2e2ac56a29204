//! The poses a wrist calibration visits: the arm where it is, its last three joints
//! turned so that gravity reaches the sensor from eight well-spread directions,
//! each inside the joints' limits; the set checked for conditioning before the arm
//! moves, so a poor one is refused, not measured.

use arm_dynamics::ArmDynamics;
use nalgebra::{Vector3, Vector6};

use crate::wrist::{StaticSample, WristRefusal, condition_of, refusal_for};

/// The last three joints' offsets from where the arm is, rad, in the order tried:
/// the tool turned about two axes and tilted both ways (the ones the test against
/// the world's sensor measured: condition 2.0 on a UR5).
pub const OFFSETS: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.7, 0.0],
    [0.0, -0.7, 0.0],
    [0.8, 0.0, 1.5],
    [-0.8, 0.0, -1.5],
    [0.8, 0.7, 3.0],
    [-0.8, -0.7, 1.5],
    [0.0, 0.9, -1.5],
];

/// Up to [`OFFSETS`]`.len()` joint configurations for a wrist calibration of the
/// arm of `dynamics` at `q`, under `gravity` (world): each offset, its three
/// entries times `gains` (a scale, and a sign that turns the other way where one
/// way is in the way), applied to the last three joints, each joint stopping at
/// its limit. Refused when the set would
/// be poorly conditioned (its gravity directions checked with the model's forward
/// kinematics before anything moves) or fewer than three poses can be computed.
pub fn wrist_poses(
    dynamics: &mut ArmDynamics,
    q: &[f64],
    gravity: &Vector3<f64>,
    gains: [f64; 3],
) -> Result<Vec<Vec<f64>>, WristRefusal> {
    let n = dynamics.model().dof();
    if n < 3 || q.len() != n {
        return Err(WristRefusal::TooFewPoses { given: 0 });
    }
    let limits: Vec<(f64, f64)> = dynamics
        .model()
        .joints
        .iter()
        .map(|j| (j.limits.lower, j.limits.upper))
        .collect();
    let mut poses = Vec::new();
    let mut samples = Vec::new();
    for offsets in OFFSETS {
        // Each joint stops at its limit: a wrist that cannot turn far gives poses
        // close together, which the conditioning check then refuses, saying why.
        let mut p = q.to_vec();
        for (k, o) in offsets.iter().enumerate() {
            let (lo, hi) = limits[n - 3 + k];
            p[n - 3 + k] = (p[n - 3 + k] + o * gains[k]).clamp(lo, hi);
        }
        if dynamics.update_joint_space(&p, &vec![0.0; n]).is_err() {
            continue;
        }
        samples.push(StaticSample {
            gravity: dynamics.tip_pose().rotation.inverse() * gravity,
            wrench: Vector6::zeros(),
        });
        poses.push(p);
    }
    if poses.len() < 3 {
        return Err(WristRefusal::TooFewPoses { given: poses.len() });
    }
    let condition = condition_of(&samples);
    if let Some(refusal) = refusal_for(&samples, condition) {
        return Err(refusal);
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The PUMA 560 of `config/arms`, its wrist joints limited to ±`wrist` rad.
    fn puma(wrist: f64) -> ArmDynamics {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/arms/puma560.toml");
        let mut model = arm_dynamics::load_dh_file(path).unwrap();
        for j in &mut model.joints[3..] {
            j.limits.lower = j.limits.lower.max(-wrist);
            j.limits.upper = j.limits.upper.min(wrist);
        }
        ArmDynamics::new(model)
    }

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);
    const Q: [f64; 6] = [0.0, 0.4, -0.6, 0.1, 0.6, 0.0];

    #[test]
    fn eight_poses_within_the_limits_and_well_conditioned() {
        let mut d = puma(3.0);
        let poses = wrist_poses(&mut d, &Q, &G, [1.0; 3]).unwrap();
        assert_eq!(poses.len(), 8);
        let limits: Vec<_> = d.model().joints.iter().map(|j| j.limits).collect();
        for p in &poses {
            assert_eq!(&p[..3], &Q[..3], "only the wrist turns");
            for (v, l) in p.iter().zip(&limits) {
                assert!(*v >= l.lower && *v <= l.upper, "{v} outside {l:?}");
            }
        }
    }

    /// Wrist joints limited to ±0.05 rad cannot turn the tool enough (condition
    /// 202): refused before anything moves, saying the poses cannot separate the
    /// unknowns.
    #[test]
    fn a_wrist_that_cannot_turn_is_refused_before_it_moves() {
        let mut d = puma(0.05);
        let q = [0.0, 0.4, -0.6, 0.0, 0.0, 0.0];
        let e = wrist_poses(&mut d, &q, &G, [1.0; 3]).unwrap_err();
        assert!(
            matches!(e, WristRefusal::PoorlyConditioned { .. })
                && e.to_string().contains("another axis"),
            "{e}"
        );
    }
}
