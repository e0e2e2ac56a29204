//! The world's table and grippers: a box dropped on a support comes to rest on it
//! with the penetration the contact stiffness predicts; a sliding box stops after the
//! Coulomb distance v₀²/(2 μ g) and then does not creep; a gripper captures the object
//! only when it closes within the capture tolerance of its grasp frame, and an open
//! gripper carries no wrench.

use nalgebra::Vector3;
use sim::scenario::SupportToml;
use sim::world::World;

use crate::common;

const G: f64 = 9.81;

/// two-arm-carry's 0.3 × 0.4 × 0.2 m, 5 kg box on a table whose top is `gap` below
/// the box's bottom face, grippers open, arms braked.
fn box_on_table(gap: f64, friction: f64) -> (World, SupportToml) {
    let mut s = common::scenario("two-arm-carry");
    s.object_size = Some(Vector3::new(0.3, 0.4, 0.2));
    let z = s.object_pose.translation.vector.z;
    let table = SupportToml {
        name: Some("table".into()),
        top: z - 0.1 - gap,
        x: [-1.0, 2.0],
        y: [-1.0, 1.0],
        stiffness: 2e5,
        damping: 2e3,
        friction,
        thickness: None,
    };
    s.supports = vec![table.clone()];
    let mut w = World::new(&s);
    for i in 0..w.arms.len() {
        w.arms[i].braked = true;
        w.set_gripper(i, false);
    }
    (w, table)
}

fn run(w: &mut World, seconds: f64) {
    let steps = (seconds * 1e9 / w.step_ns() as f64).round() as usize;
    for _ in 0..steps {
        w.step();
    }
}

/// Dropped from 1 cm, the box rests on its four bottom corners, each sunk
/// m g / (4 k) into the table, the table carrying its weight, level.
#[test]
fn a_dropped_box_comes_to_rest_on_the_table() {
    let (mut w, table) = box_on_table(0.01, 0.5);
    run(&mut w, 1.5);
    let o = &w.object;
    let m = o.mass;
    let sink = m * G / (4.0 * table.stiffness);
    let bottom = o.pose.translation.vector.z - 0.1;
    assert!(
        (table.top - bottom - sink).abs() < 1e-6,
        "sunk {:.3e} m, expected {sink:.3e}",
        table.top - bottom
    );
    assert!(o.velocity.norm() < 1e-5, "still moving: {}", o.velocity);
    assert!((w.support_force() - m * G).abs() < 1e-2 * m * G);
    assert!(o.pose.rotation.angle() < 1e-4, "tilted");
    assert!(
        w.grasp_wrench.iter().all(|h| h.norm() == 0.0),
        "open grippers pull"
    );
}

/// A box resting on the table and pushed at 0.5 m/s slides v₀²/(2 μ g) and stops;
/// at rest, friction holds it exactly: no creep.
#[test]
fn a_sliding_box_stops_after_the_coulomb_distance_and_does_not_creep() {
    let mu = 0.4;
    let (mut w, _) = box_on_table(0.0, mu);
    run(&mut w, 0.5);
    let x0 = w.object.pose.translation.vector.x;
    let v0 = 0.5;
    w.object.velocity.x = v0;
    run(&mut w, 0.5);
    let slid = w.object.pose.translation.vector.x - x0;
    let expected = v0 * v0 / (2.0 * mu * G);
    assert!(
        (slid - expected).abs() < 0.05 * expected,
        "slid {slid:.4} m, Coulomb predicts {expected:.4} m"
    );
    let at_rest = w.object.pose.translation.vector;
    run(&mut w, 1.0);
    let creep = (w.object.pose.translation.vector - at_rest).norm();
    assert!(creep < 1e-7, "crept {creep:.2e} m in 1 s");
}

/// A box resting on the table and pulled sideways (a horizontal component of
/// gravity) by less than μ m g stays where it is (it sticks); by more, it slides.
#[test]
fn friction_holds_below_its_limit_and_gives_above_it() {
    let mu = 0.5;
    for (push, moves) in [(0.8, false), (1.2, true)] {
        let (mut w, _) = box_on_table(0.0, mu);
        run(&mut w, 0.5);
        let x0 = w.object.pose.translation.vector.x;
        w.gravity.x = push * mu * G; // a sideways pull, as a fraction of the limit
        run(&mut w, 0.5);
        let dx = w.object.pose.translation.vector.x - x0;
        if moves {
            assert!(dx > 0.05, "pulled at {push}× the limit, moved {dx:.2e} m");
        } else {
            assert!(
                dx.abs() < 1e-4,
                "pulled at {push}× the limit, moved {dx:.2e} m"
            );
        }
    }
}

/// two-arm-carry starts with the tools on their grasp frames: closing captures, and
/// the grasp is held where it closed (no jump in the wrench). With the box moved by
/// twice the capture tolerance, closing holds nothing.
#[test]
fn grippers_capture_only_within_the_tolerance() {
    let (mut w, _) = box_on_table(0.0, 0.5);
    assert!(w.set_gripper(0, true), "closed on the grasp frame");
    assert!(w.grasp_wrench[0].norm() < 1e-6, "captured with a jump");
    w.set_gripper(0, false);
    assert_eq!(w.grasp_wrench[0].norm(), 0.0, "an open gripper pulls");
    let tolerance = 0.005;
    w.object.pose.translation.vector.x += 2.0 * tolerance;
    assert!(
        !w.set_gripper(0, true),
        "captured 10 mm off the grasp frame"
    );
    assert_eq!(w.grasp_wrench[0].norm(), 0.0);
    w.object.pose.translation.vector.x -= 1.5 * tolerance;
    assert!(w.set_gripper(1, true), "2.5 mm off: within the tolerance");
}
