//! Signed distances against hand-computed cases, to 1e-9 m.

use arm_dynamics::parse_urdf;
use coop_collision::{CellModel, Contacts, PairClass, Placed, signed_distance};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn cuboid(x: [f64; 3], half: [f64; 3], rz: f64) -> Placed {
    Placed::Cuboid {
        pose: Isometry3::from_parts(
            Translation3::new(x[0], x[1], x[2]),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rz),
        ),
        half: Vector3::from(half),
    }
}

#[test]
fn two_boxes_face_to_face_and_edge_to_face() {
    // Unit cubes 3 m apart along x: faces 2 m apart.
    let a = cuboid([0.0; 3], [0.5; 3], 0.0);
    let b = cuboid([3.0, 0.0, 0.0], [0.5; 3], 0.0);
    let (d, p) = signed_distance(&a, &b);
    assert!((d - 2.0).abs() < 1e-9, "{d}");
    assert!((p[0].x - 0.5).abs() < 1e-9 && (p[1].x - 2.5).abs() < 1e-9);
    // The second turned 45° about z: its edge is √2/2 from its centre.
    let c = cuboid([3.0, 0.0, 0.0], [0.5; 3], std::f64::consts::FRAC_PI_4);
    let (d, _) = signed_distance(&a, &c);
    assert!((d - (2.5 - 0.5 * 2f64.sqrt())).abs() < 1e-9, "{d}");
    // Overlapping by 0.1 m: negative, the depth.
    let e = cuboid([0.9, 0.0, 0.0], [0.5; 3], 0.0);
    let (d, _) = signed_distance(&a, &e);
    assert!((d + 0.1).abs() < 1e-9, "{d}");
}

#[test]
fn two_capsules_skew_and_parallel() {
    // Along x at z = 0 and along y at z = 1: segments 1 m apart, radii 0.1 and 0.2.
    let a = Placed::Capsule {
        a: Point3::new(-1.0, 0.0, 0.0),
        b: Point3::new(1.0, 0.0, 0.0),
        radius: 0.1,
    };
    let b = Placed::Capsule {
        a: Point3::new(0.3, -1.0, 1.0),
        b: Point3::new(0.3, 1.0, 1.0),
        radius: 0.2,
    };
    let (d, p) = signed_distance(&a, &b);
    assert!((d - 0.7).abs() < 1e-9, "{d}");
    assert!((p[0] - Point3::new(0.3, 0.0, 0.1)).norm() < 1e-9);
    assert!((p[1] - Point3::new(0.3, 0.0, 0.8)).norm() < 1e-9);
    // End to end along one line: 0.5 m between the ends.
    let c = Placed::Capsule {
        a: Point3::new(1.5, 0.0, 0.0),
        b: Point3::new(2.5, 0.0, 0.0),
        radius: 0.05,
    };
    let (d, _) = signed_distance(&a, &c);
    assert!((d - 0.35).abs() < 1e-9, "{d}");
    // Crossing: the depth is the sum of the radii.
    let x = Placed::Capsule {
        a: Point3::new(0.0, -1.0, 0.0),
        b: Point3::new(0.0, 1.0, 0.0),
        radius: 0.2,
    };
    let (d, _) = signed_distance(&a, &x);
    assert!((d + 0.3).abs() < 1e-9, "{d}");
}

#[test]
fn a_ball_and_a_capsule_against_a_box() {
    let table = cuboid([0.0, 0.0, -0.5], [1.0, 1.0, 0.5], 0.0);
    let ball = Placed::Ball {
        centre: Point3::new(0.2, 0.1, 0.3),
        radius: 0.1,
    };
    let (d, _) = signed_distance(&ball, &table);
    assert!((d - 0.2).abs() < 1e-9, "{d}");
    // A capsule tilted towards the table: its low end 0.05 m up, radius 0.02.
    let c = Placed::Capsule {
        a: Point3::new(0.0, 0.0, 0.05),
        b: Point3::new(0.3, 0.0, 0.5),
        radius: 0.02,
    };
    let (d, _) = signed_distance(&c, &table);
    assert!((d - 0.03).abs() < 1e-9, "{d}");
}

const LINK: &str = r#"<robot name="one">
  <link name="base"/>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="bar"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="bar">
    <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><box size="0.1 0.1 0.5"/></geometry></collision>
  </link>
  <joint name="tipj" type="fixed"><parent link="bar"/><child link="tip"/><origin xyz="0 0 0.5"/></joint>
  <link name="tip"/>
</robot>"#;

/// A bar on a joint 1 m up, turning about y, over a table whose top is at 0.4 m.
fn bar_over_table() -> CellModel {
    let arm = parse_urdf(LINK, "one.urdf".as_ref(), None, "tip").unwrap();
    CellModel::builder()
        .arm(&arm, 0.05)
        .support(
            "table",
            Isometry3::translation(0.0, 0.0, 0.2),
            Vector3::new(2.0, 2.0, 0.2),
        )
        .build()
}

#[test]
fn a_link_at_a_known_pose_against_a_table() {
    let m = bar_over_table();
    let mut poses = m.poses();
    // Pointing straight down (q = π): its far face at 1 − 0.5 = 0.5 m, 0.1 above.
    let q = [std::f64::consts::PI];
    m.place(&mut poses, |_| &q, None);
    let c = m.clearance(&mut poses, Contacts::default());
    let env = c.by_class[PairClass::Environment.index()].unwrap();
    assert!((env.distance - 0.1).abs() < 1e-9, "{}", env.distance);
    assert_eq!(m.bodies()[env.a].name, "arm 0 bar");
    assert_eq!(m.bodies()[env.b].name, "table");
    // Turned 60° off vertical: the lowest corner is at 1 − 0.5 cos 60° − 0.05 sin 60°.
    let q = [std::f64::consts::PI - std::f64::consts::FRAC_PI_3];
    m.place(&mut poses, |_| &q, None);
    let env = m.clearance(&mut poses, Contacts::default()).by_class[2].unwrap();
    let low = 1.0 - 0.5 * 0.5 - 0.05 * (3f64).sqrt() / 2.0;
    assert!(
        (env.distance - (low - 0.4)).abs() < 1e-9,
        "{}",
        env.distance
    );
}

#[test]
fn a_ball_beside_above_and_off_the_rim_of_a_standing_cylinder() {
    // A post of radius 0.1 from z = 0 to 1 (centre at 0.5, along z).
    let post = Placed::Cylinder {
        pose: Isometry3::translation(1.0, 0.0, 0.5),
        half_length: 0.5,
        radius: 0.1,
    };
    // Beside its side, and above its top face (not its rim: a capsule would say
    // 0.1 closer): both in closed form, exact.
    let beside = Placed::Ball {
        centre: Point3::new(1.5, 0.0, 0.5),
        radius: 0.1,
    };
    let (d, _) = signed_distance(&beside, &post);
    assert!((d - 0.3).abs() < 1e-12, "{d}");
    let above = Placed::Ball {
        centre: Point3::new(1.0, 0.0, 1.4),
        radius: 0.1,
    };
    let (d, _) = signed_distance(&above, &post);
    assert!((d - 0.3).abs() < 1e-12, "{d}");
    // Off its rim at 45°, 0.4 m from the rim's point (1.1, 0, 1): GJK's case, two
    // curved surfaces, within its tolerance (0.1 µm).
    let off = Placed::Ball {
        centre: Point3::new(1.1, 0.0, 1.0) + Vector3::new(1.0, 0.0, 1.0).normalize() * 0.4,
        radius: 0.1,
    };
    let (d, [on_ball, on_post]) = signed_distance(&off, &post);
    assert!((d - 0.3).abs() < 1e-7, "{d}");
    assert!(
        (on_post - Point3::new(1.1, 0.0, 1.0)).norm() < 1e-3,
        "{on_post}"
    );
    assert!(((on_ball - on_post).norm() - d).abs() < 1e-12);
}
