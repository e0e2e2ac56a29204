//! The swept check misses nothing that dense sampling of the same motion finds: for
//! seeded random motions of two arms over a table, whenever sampling every 1 mm of
//! any point's travel finds a pair closer than the margin, the sweep refuses; and
//! when the sweep passes a motion, no sample comes closer than the margin.

use arm_dynamics::parse_urdf;
use coop_collision::sweep::{CellState, Sweep};
use coop_collision::{CellModel, Contacts};
use nalgebra::{Isometry3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A three-joint arm of two capsule-like links (a box and a cylinder).
const ARM: &str = r#"<robot name="three">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="turret">
    <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="turret"/><child link="upper"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="upper">
    <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><box size="0.06 0.06 0.4"/></geometry></collision>
  </link>
  <joint name="j3" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="fore">
    <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <joint name="tipj" type="fixed"><parent link="fore"/><child link="tip"/><origin xyz="0 0 0.3"/></joint>
  <link name="tip"/>
</robot>"#;

fn cell() -> CellModel {
    let arm = parse_urdf(ARM, "three.urdf".as_ref(), None, "tip").unwrap();
    CellModel::builder()
        .arm(
            &arm.clone()
                .with_base(Isometry3::translation(0.0, -0.35, 0.0)),
            0.05,
        )
        .arm(&arm.with_base(Isometry3::translation(0.0, 0.35, 0.0)), 0.05)
        .support(
            "table",
            Isometry3::translation(0.4, 0.0, 0.1),
            Vector3::new(0.2, 0.3, 0.1),
        )
        .build()
}

fn random_state(rng: &mut ChaCha8Rng) -> CellState {
    CellState {
        q: (0..2)
            .map(|_| (0..3).map(|_| rng.random_range(-1.6..1.6)).collect())
            .collect(),
        object: None,
    }
}

#[test]
fn the_sweep_misses_nothing_that_dense_sampling_finds() {
    let model = cell();
    let margin = 0.02;
    let mut sweep = Sweep::new(&model, [margin; 4], 0.001);
    let mut dense = Sweep::new(&model, [margin; 4], 0.001);
    let mut rng = ChaCha8Rng::seed_from_u64(24);
    let (mut refused, mut passed, mut conservative) = (0, 0, 0);
    for _ in 0..150 {
        let a = random_state(&mut rng);
        // A short motion from a, so that some pass and some graze.
        let mut b = a.clone();
        for q in b.q.iter_mut().flatten() {
            *q += rng.random_range(-0.4..0.4);
        }
        // Dense: no point travels more than 1 mm between samples (the arm reaches
        // 1 m from its first joint, so 1 mrad of the largest joint step).
        let step =
            a.q.iter()
                .flatten()
                .zip(b.q.iter().flatten())
                .map(|(x, y)| (x - y).abs())
                .fold(0.0_f64, f64::max);
        let n = (step / 1e-3).ceil().max(1.0) as usize;
        let mut closest = f64::INFINITY;
        for k in 0..=n {
            let s = a.lerp(&b, k as f64 / n as f64);
            for c in dense.distances(&s, Contacts::default()) {
                closest = closest.min(c.distance);
            }
        }
        match sweep.check(&a, &b, Contacts::default()) {
            None => {
                passed += 1;
                assert!(
                    closest >= margin,
                    "passed, but a sample came {closest} m close"
                );
            }
            Some(hit) => {
                refused += 1;
                assert!(hit.closest.distance < margin, "{hit:?}");
                if closest >= margin {
                    // Refused at the bound: never more than the tolerance's worth.
                    conservative += 1;
                    assert!(
                        closest < margin + 0.01,
                        "refused a motion {closest} m clear"
                    );
                }
            }
        }
    }
    println!("{passed} passed, {refused} refused ({conservative} within the bound only)");
    assert!(
        passed > 10 && refused > 10,
        "{passed} passed, {refused} refused"
    );
}
