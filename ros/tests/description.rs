//! `robot_description` is the arm the cell runs: the URDF the bridge writes, read back
//! by coop's own URDF loader, has the same kinematics and the same dynamics (mass
//! matrix, gravity torques) as the model it was written from, at random joint
//! positions — for a URDF arm (the UR5 of the pick-place cell) and the DH models.

use arm_dynamics::ArmDynamics;
use arm_dynamics::urdf::parse_urdf;
use coop_ros::description::urdf;
use coop_scene::CellGeometry;
use coop_scene::geometry::{ArmGeometry, primitive_visuals};
use nalgebra::Isometry3;

fn check(scenario: &str, arms: &[ArmGeometry]) {
    for arm in arms {
        let text = urdf(arm);
        let tool = format!("{}/tool", arm.name);
        let mut back = parse_urdf(
            &text,
            std::path::Path::new("robot_description"),
            None,
            &tool,
        )
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
        .with_base(arm.model.base);
        // URDF has no rotor inertia (armature): the model's is carried over to compare.
        for (b, j) in back.joints.iter_mut().zip(&arm.model.joints) {
            b.armature = j.armature;
        }
        assert_eq!(back.dof(), arm.model.dof());
        let names: Vec<&str> = back.joints.iter().map(|j| j.name.as_str()).collect();
        let expected: Vec<String> = arm
            .model
            .joints
            .iter()
            .map(|j| format!("{}/{}", arm.name, j.name))
            .collect();
        assert_eq!(names, expected);
        let (mut a, mut b) = (ArmDynamics::new(arm.model.clone()), ArmDynamics::new(back));
        let n = arm.model.dof();
        for k in 0..20 {
            let q: Vec<f64> = (0..n)
                .map(|i| ((k * 7 + i * 3) as f64 * 0.37).sin() * 2.0)
                .collect();
            let qd = vec![0.0; n];
            a.update(&q, &qd).unwrap();
            b.update(&q, &qd).unwrap();
            let (ta, tb) = (a.tip_pose(), b.tip_pose());
            assert!(
                (ta.translation.vector - tb.translation.vector).norm() < 1e-9
                    && ta.rotation.angle_to(&tb.rotation) < 1e-9,
                "{scenario} {}: tip {ta} vs {tb} at {q:?}",
                arm.name
            );
            let dm = (a.mass_matrix() - b.mass_matrix()).norm();
            assert!(dm < 1e-6, "{scenario} {}: |ΔM| = {dm}", arm.name);
            assert!(
                (a.gravity_torques() - b.gravity_torques()).norm() < 1e-6,
                "{scenario} {}",
                arm.name
            );
        }
    }
}

#[test]
fn a_urdf_arm_reads_back_as_itself() {
    let s =
        coop_scenario::Scenario::load(coop_testkit::paths::scenario("two-arm-pick-place")).unwrap();
    check("two-arm-pick-place", &CellGeometry::from_scenario(&s).arms);
}

/// DH models (joint offsets folded into the joint origins), mounted off the origin.
#[test]
fn dh_arms_read_back_as_themselves() {
    for file in ["puma560.toml", "panda.toml", "ur5.toml"] {
        let model = arm_dynamics::load_arm(
            coop_testkit::paths::config(&format!("arms/{file}")),
            None,
            None,
        )
        .unwrap()
        .with_base(Isometry3::translation(0.4, -0.2, 0.1));
        let arm = ArmGeometry {
            name: "a".into(),
            visuals: primitive_visuals(&model),
            model,
            grasp: Isometry3::identity(),
        };
        check(file, &[arm]);
    }
}
