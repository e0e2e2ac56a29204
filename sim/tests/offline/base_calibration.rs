//! The relative-base estimator (`coop_calibration::bases`) against the world's
//! kinematics: two-arm-pick-place's UR5s with their bases truly off by up to
//! 20 mm and 3° (the worst), holding the box rigidly at twelve poses; each
//! arm's joints are where the true arm must be to hold it there (inverse
//! kinematics on the world's arm), read through two-arm-real's 3.8 µrad encoders;
//! the tools as the controller's nominal forward kinematics puts them.
//!
//! Goal: the base of arm 1 relative to arm 0 recovered to ≤ 0.5 mm and ≤ 1 mrad.

use arm_dynamics::dh::PoseToml;
use arm_dynamics::{ArmDynamics, inverse_kinematics};
use coop_calibration::{HeldPose, estimate_bases};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::plant::plant_model;
use sim::scenario::imperfections::ArmErrorToml;

use crate::common::scenario;

const RESOLUTION: f64 = 3.8e-6;

/// Twelve poses of the box about its start, lifted 10 cm: moved up to 5 cm and
/// turned up to 0.3 rad about all three axes.
fn object_poses(start: &Isometry3<f64>) -> Vec<Isometry3<f64>> {
    (0..12)
        .map(|k| {
            let t = k as f64 / 12.0 * std::f64::consts::TAU;
            let shift =
                Translation3::new(0.05 * t.sin(), 0.03 * (2.0 * t).cos(), 0.1 + 0.03 * t.cos());
            let turn = UnitQuaternion::from_scaled_axis(Vector3::new(
                0.2 * (t + 0.5).sin(),
                0.15 * (2.0 * t).sin(),
                0.3 * t.cos(),
            ));
            let mut p = shift * start;
            p.rotation = turn * p.rotation;
            p
        })
        .collect()
}

fn quantised(q: &[f64]) -> Vec<f64> {
    q.iter()
        .map(|v| (v / RESOLUTION).round() * RESOLUTION)
        .collect()
}

#[test]
fn twelve_held_poses_recover_a_20_mm_3_degree_base_error_within_the_goal() {
    let mut s = scenario("two-arm-pick-place");
    let errors = [
        PoseToml {
            xyz: [0.01, -0.005, 0.002],
            rpy: [0.0, 0.0, 0.0175],
        },
        PoseToml {
            xyz: [-0.012, 0.016, 0.0],
            rpy: [0.01, -0.02, 0.0524],
        },
    ];
    // The grasps as the fingers really closed: 1 mm and 5 mrad off the nominal.
    let grasp_error = Isometry3::from_parts(
        Translation3::new(0.001, 0.0, -0.001),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.005, 0.0)),
    );
    s.plant.arms = errors
        .iter()
        .map(|e| ArmErrorToml {
            base: Some(*e),
            ..Default::default()
        })
        .collect();
    let truth: Vec<ArmDynamics> = (0..2)
        .map(|i| {
            let a = &s.arms[i];
            ArmDynamics::new(plant_model(&a.model, &s.plant, a.tool.as_ref(), i, s.seed))
        })
        .collect();
    let mut truth = truth;
    let mut nominal: Vec<ArmDynamics> = (0..2)
        .map(|i| ArmDynamics::new(s.arms[i].model.clone()))
        .collect();
    let grasps = [s.arms[0].grasp, s.arms[1].grasp * grasp_error];
    let mut seeds: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q_start.clone()).collect();
    let poses: Vec<HeldPose> = object_poses(&s.object_pose)
        .iter()
        .map(|o| {
            let tools: Vec<Isometry3<f64>> = (0..2)
                .map(|i| {
                    let q = inverse_kinematics(&mut truth[i], &(o * grasps[i]), &seeds[i])
                        .expect("the true arm reaches the box");
                    seeds[i] = q.clone();
                    let read = quantised(&q);
                    nominal[i]
                        .update_joint_space(&read, &vec![0.0; read.len()])
                        .unwrap();
                    *nominal[i].tip_pose()
                })
                .collect();
            HeldPose {
                reference: tools[0],
                other: tools[1],
            }
        })
        .collect();
    let e = estimate_bases(&poses).unwrap();
    // The truth: C_i = B_i E_i B_i⁻¹ (a true tool is C_i · the nominal one), X = C_0⁻¹ C_1.
    let c = |i: usize| {
        let b = s.arms[i].model.base;
        b * errors[i].to_isometry() * b.inverse()
    };
    let x = c(0).inverse() * c(1);
    let d = x.inverse() * e.base;
    let (dp, da) = (d.translation.vector.norm(), d.rotation.angle());
    println!(
        "base: {:.4} mm, {:.4} mrad off (σ {:.4} mm, {:.4} mrad); residual {:.2e} m, {:.2e} rad; \
         {} iterations; injected {:.1} mm, {:.1} mrad relative",
        dp * 1e3,
        da * 1e3,
        e.std.0 * 1e3,
        e.std.1 * 1e3,
        e.residual.0,
        e.residual.1,
        e.iterations,
        x.translation.vector.norm() * 1e3,
        x.rotation.angle() * 1e3,
    );
    assert!(dp <= 5e-4 && da <= 1e-3, "{dp} m, {da} rad");
    // The grasp between the tools, too: arm 1's tool in arm 0's, as truly held.
    let z = grasps[0].inverse() * grasps[1];
    let dz = z.inverse() * e.grasp;
    assert!(dz.translation.vector.norm() <= 5e-4 && dz.rotation.angle() <= 1e-3);
}
