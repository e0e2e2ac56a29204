//! URDF loading: the UR5 URDF equals the UR5 DH table; fixed and off-chain links are
//! lumped into the body they ride on; bad files and links give named errors.

mod common;

use std::path::Path;

use arm_dynamics::{ArmDynamics, LoadError, parse_urdf};
use common::*;
use nalgebra::{DMatrix, Isometry3, Point3, Vector3};

#[test]
fn ur5_from_urdf_equals_ur5_from_dh_table() {
    let (dh, urdf) = (ur5(), ur5_urdf());
    let mut r = rng(11);
    for _ in 0..10 {
        let (q, qd) = (random_q(&mut r, 6, 3.0), random_q(&mut r, 6, 2.0));
        let (a, b) = (updated(&dh, &q, &qd), updated(&urdf, &q, &qd));
        let close = |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).norm() < 1e-12;
        assert!((a.tip_pose().to_homogeneous() - b.tip_pose().to_homogeneous()).norm() < 1e-12);
        assert!((a.jacobian() - b.jacobian()).norm() < 1e-12);
        assert!(close(a.mass_matrix(), b.mass_matrix()), "M differs");
        assert!((a.gravity_torques() - b.gravity_torques()).norm() < 1e-11);
        assert!((a.coriolis_torques() - b.coriolis_torques()).norm() < 1e-11);
    }
    assert_eq!(dh.effort_limits(), urdf.effort_limits());
}

fn ur5_with_hand() -> String {
    let ur5 = std::fs::read_to_string(config("ur5.urdf")).unwrap();
    let body: String = ur5
        .lines()
        .skip_while(|l| !l.contains("<robot"))
        .skip(1)
        .take_while(|l| !l.contains("</robot>"))
        .collect::<Vec<_>>()
        .join("\n");
    let fixture = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ur5_with_hand.urdf"),
    )
    .unwrap();
    fixture.replace("INCLUDE_UR5", &body)
}

/// Point masses (body index, position in that body's frame, mass) the fixture adds.
fn added_point_masses() -> Vec<(usize, Point3<f64>, f64)> {
    let p = |xyz: [f64; 3], rpy: [f64; 3]| arm_dynamics::dh::pose_from_xyz_rpy(xyz, rpy);
    let link6_to_tool0: Isometry3<f64> = ur5_urdf().tip;
    let sensor = p([-0.2, 0.05, 0.1], [0.3, 0.0, 0.0]) * Point3::new(0.01, 0.02, 0.03);
    let hand_frame = link6_to_tool0 * p([0.0, 0.0, 0.05], [0.0, 0.0, 0.5]);
    vec![
        (2, sensor, 0.7),
        (5, hand_frame * Point3::new(0.0, 0.01, 0.04), 1.2),
        (5, hand_frame * Point3::new(0.0, 0.04, 0.1), 0.1),
        (5, hand_frame * Point3::new(0.0, -0.04, 0.1), 0.1),
    ]
}

#[test]
fn fixed_and_off_chain_links_are_lumped_into_their_moving_body() {
    let text = ur5_with_hand();
    let with_hand = parse_urdf(
        &text,
        Path::new("ur5_with_hand.urdf"),
        Some("base_link"),
        "tool0",
    )
    .unwrap();
    assert_eq!(
        with_hand.dof(),
        6,
        "finger joints must not become arm joints"
    );
    let plain = ur5_urdf();
    let mut r = rng(12);
    for _ in 0..5 {
        let q = random_q(&mut r, 6, 3.0);
        let a = updated(&with_hand, &q, &[0.0; 6]);
        let b = updated(&plain, &q, &[0.0; 6]);
        // Independent prediction: each point mass m at p on body k adds m J_pᵀ J_p to
        // M and −J_pᵀ m g to g(q), with J_p the point's linear Jacobian.
        let mut m_expected = b.mass_matrix().clone();
        let mut g_expected = b.gravity_torques().clone();
        for (k, local, m) in added_point_masses() {
            let p = b.body_pose(k) * local;
            let mut jp = DMatrix::zeros(3, 6);
            for i in 0..=k {
                let z: Vector3<f64> = b.jacobian().fixed_view::<3, 1>(3, i).into_owned();
                let o = b.body_pose(i).translation.vector;
                jp.set_column(i, &z.cross(&(p.coords - o)));
            }
            m_expected += jp.transpose() * &jp * m;
            g_expected -= jp.transpose() * (Vector3::new(0.0, 0.0, -9.81) * m);
        }
        assert!((a.mass_matrix() - &m_expected).norm() < 1e-12, "M");
        assert!((a.gravity_torques() - &g_expected).norm() < 1e-11, "g");
        assert!((a.tip_pose().to_homogeneous() - b.tip_pose().to_homogeneous()).norm() < 1e-12);
    }
    // Choosing the hand as tip moves the tip frame, not the dynamics.
    let to_hand = parse_urdf(&text, Path::new("x.urdf"), None, "hand").unwrap();
    let q = [0.1, -1.0, 1.0, 0.2, 0.5, 0.3];
    let (a, b) = (
        updated(&with_hand, &q, &[0.0; 6]),
        updated(&to_hand, &q, &[0.0; 6]),
    );
    assert!((a.mass_matrix() - b.mass_matrix()).norm() < 1e-12);
    let offset = (a.tip_pose().inverse() * b.tip_pose()).translation.vector;
    assert!((offset - Vector3::new(0.0, 0.0, 0.05)).norm() < 1e-12);
}

#[test]
fn a_chain_through_a_prismatic_finger_has_seven_joints() {
    let text = ur5_with_hand();
    let arm = parse_urdf(&text, Path::new("x.urdf"), None, "finger_l").unwrap();
    assert_eq!(arm.dof(), 7);
    assert_eq!(arm.joints[6].kind, arm_dynamics::JointKind::Prismatic);
    assert_eq!(arm.joints[6].limits.effort, 20.0);
    let mut d = ArmDynamics::new(arm);
    d.update(&[0.0, -1.0, 1.0, 0.0, 0.5, 0.0, 0.02], &[0.0; 7])
        .unwrap();
}

#[test]
fn unknown_links_broken_files_and_non_chains_are_named() {
    let text = ur5_with_hand();
    let path = Path::new("cell/ur5.urdf");
    match parse_urdf(&text, path, None, "gripper") {
        Err(e @ LoadError::UnknownLink { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains("cell/ur5.urdf") && s.contains("`gripper`") && s.contains("tool0"),
                "{s}"
            );
        }
        other => panic!("{other:?}"),
    }
    let e = parse_urdf(&text, path, Some("finger_l"), "tool0")
        .unwrap_err()
        .to_string();
    assert!(e.contains("not below base link `finger_l`"), "{e}");
    let e = parse_urdf("<robot name='x'><link name='a'/>", path, None, "a")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cell/ur5.urdf: not a valid URDF"), "{e}");
    let e = parse_urdf(
        &text.replace("effort=\"150.0\"", "effort=\"0\""),
        path,
        None,
        "tool0",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("shoulder_pan_joint") && e.contains("limit.effort"),
        "{e}"
    );
    let e = parse_urdf(
        &text.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1),
        path,
        None,
        "tool0",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("axis"), "{e}");
}

#[test]
fn ur5_visuals_ride_their_bodies_and_tubes_end_at_the_next_joint() {
    use arm_dynamics::Shape;
    let m = ur5_urdf();
    // base disc, a housing and a tube per link, the gripper palm on tool0.
    assert_eq!(m.visuals.len(), 1 + 2 * 6 + 1);
    assert_eq!(
        m.visuals[0].body, None,
        "base_link's disc is fixed to the base"
    );
    for body in 0..6 {
        let on: Vec<_> = m.visuals.iter().filter(|v| v.body == Some(body)).collect();
        let tube = on
            .iter()
            .find(|v| {
                matches!(v.shape, Shape::Cylinder { .. })
                    && v.origin.translation.vector.norm() > 1e-9
            })
            .expect("a tube");
        // The tube is centred halfway to the next joint (or the tip, after the last).
        let next = match m.joints.get(body + 1) {
            Some(j) => j.origin.translation.vector,
            None => m.tip.translation.vector,
        };
        let Shape::Cylinder { length, .. } = tube.shape else {
            unreachable!()
        };
        assert!(
            (tube.origin.translation.vector * 2.0 - next).norm() < 1e-12,
            "body {body}"
        );
        assert!((length - next.norm()).abs() < 1e-12, "body {body}");
        // Its axis (z) points along the link.
        let axis = tube.origin.rotation * Vector3::z();
        assert!(
            axis.cross(&next).norm() < 1e-9 * next.norm().max(1.0),
            "body {body}"
        );
        assert!(tube.rgba.is_some(), "the file's material colour is kept");
    }
    let palm = m.visuals.last().unwrap();
    assert_eq!(palm.body, Some(5), "tool0's palm rides the last body");
    assert!(matches!(palm.shape, Shape::Box { .. }));
}

#[test]
fn collision_geometry_stands_in_for_missing_visuals_and_meshes_are_left_out() {
    let text = r#"<robot name="r">
      <link name="base"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="l"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="l">
        <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
        <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision>
      </link>
      <joint name="f" type="fixed"><parent link="l"/><child link="tip"/><origin xyz="0 0 0.2"/></joint>
      <link name="tip"><visual><geometry><mesh filename="hand.stl"/></geometry></visual></link>
    </robot>"#;
    let m = parse_urdf(text, Path::new("r.urdf"), None, "tip").unwrap();
    assert_eq!(m.visuals.len(), 1, "the mesh is left out: {:?}", m.visuals);
    let v = &m.visuals[0];
    assert_eq!(v.body, Some(0));
    assert_eq!(v.shape, arm_dynamics::Shape::Sphere { radius: 0.05 });
    assert!((v.origin.translation.vector - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
    assert_eq!(v.rgba, None);
}
