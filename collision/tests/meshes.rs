//! A URDF's collision mesh as its vertices' convex hull: a box-shaped STL written
//! here, found through `package://`, scaled as the URDF says, gives the distances of
//! the box it is (to 1e-7 m: an STL's vertices are f32); a mesh that cannot be found leaves the arm to joint
//! capsules, saying which file.

use std::path::Path;

use arm_dynamics::load_urdf_file;
use coop_collision::arm::{ArmShapes, ShapeSource};
use coop_collision::{Placed, Solid, signed_distance};
use nalgebra::{Isometry3, Point3, Vector3};

fn urdf(mesh: &str) -> String {
    format!(
        r#"<robot name="one">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.5 0 0" rpy="0 0 0.3"/>
      <geometry><mesh filename="{mesh}" scale="0.5 1 1"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="tj" type="fixed"><parent link="l1"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>"#
    )
}

/// A binary STL of the box of half edges `h` about the origin (12 triangles).
fn write_box(path: &Path, h: [f32; 3]) {
    let v = |x: f32, y: f32, z: f32| stl_io::Vertex::new([x * h[0], y * h[1], z * h[2]]);
    let corners = |k: usize| {
        let s = |b: usize| if k >> b & 1 == 1 { 1.0 } else { -1.0 };
        v(s(0), s(1), s(2))
    };
    // Each face as two triangles of its four corners (index bits: x, y, z).
    let faces = [
        [0, 2, 6, 4],
        [1, 5, 7, 3],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 6, 7, 5],
    ];
    let triangles: Vec<stl_io::Triangle> = faces
        .iter()
        .flat_map(|f| {
            [[f[0], f[1], f[2]], [f[0], f[2], f[3]]].map(|t| stl_io::Triangle {
                normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                vertices: t.map(corners),
            })
        })
        .collect();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let mut f = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut f, triangles.iter()).unwrap();
}

#[test]
fn a_mesh_found_through_its_package_is_its_hull_and_measures_as_the_box_it_is() {
    let dir = std::env::temp_dir().join(format!("coop-mesh-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_box(
        &dir.join("one_description/meshes/box.stl"),
        [0.2, 0.1, 0.05],
    );
    let file = dir.join("one_description/urdf/one.urdf");
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(&file, urdf("package://one_description/meshes/box.stl")).unwrap();
    let model = load_urdf_file(&file, None, "tip").unwrap();
    let shapes = ArmShapes::of(&model, 0.05);
    assert_eq!(shapes.source, ShapeSource::Primitives { hulls: 1 });
    let part = &shapes.bodies[0][0];
    assert!(matches!(part.solid, Solid::Hull(_)));
    // The scale halves x: a box of half edges (0.1, 0.1, 0.05) at (0.5, 0, 0), turned
    // 0.3 rad about z (the body's frame is the world's at q = 0).
    let hull = Placed::new(&part.solid, &part.origin);
    let cuboid = Placed::new(
        &Solid::Cuboid {
            half: Vector3::new(0.1, 0.1, 0.05),
        },
        &part.origin,
    );
    for (c, r) in [
        (Point3::new(0.9, 0.0, 0.0), 0.05),
        (Point3::new(0.5, 0.4, 0.3), 0.1),
        (Point3::new(0.52, 0.01, 0.0), 0.02),
    ] {
        let ball = Placed::new(
            &Solid::Ball { radius: r },
            &Isometry3::translation(c.x, c.y, c.z),
        );
        let (h, _) = signed_distance(&hull, &ball);
        let (b, _) = signed_distance(&cuboid, &ball);
        assert!((h - b).abs() < 1e-7, "hull {h}, box {b} at {c:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mesh_that_is_not_there_leaves_the_arm_to_joint_capsules_saying_which() {
    let dir = std::env::temp_dir().join(format!("coop-mesh-missing-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("one.urdf");
    std::fs::write(&file, urdf("meshes/none.stl")).unwrap();
    let model = load_urdf_file(&file, None, "tip").unwrap();
    match ArmShapes::of(&model, 0.05).source {
        ShapeSource::JointCapsules { meshes, why, .. } => {
            assert_eq!(meshes, 1);
            assert_eq!(why.as_deref(), Some("meshes/none.stl not found"));
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}
