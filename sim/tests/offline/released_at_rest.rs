//! A placed object stays where it was put: after the release nothing in the world
//! adds energy to it. Checked for two, three and four grasps (the two-arm and
//! three-arm pick-place services, and the four-arm ring made a service), and for a box
//! left overhanging a table's edge, which tips off it without ever rising (it was
//! flung a metre high: corners that went below the table's top beside it got the
//! whole penetration's force when they swung back under it).

use std::path::Path;

use coop_protocol::task::TaskOutcome;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::world::World;
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common;

/// Runs `s` until its tasks ended, then `after` s more: the first task's metrics, and
/// how far the object moved (m, rad) and how fast it went (m/s) after it ended.
fn after_release(s: &Scenario, after: f64) -> (sim::metrics::TaskMetrics, f64, f64, f64) {
    let mut cl = ClosedLoop::new(s).unwrap();
    let mut steps = 0;
    while cl.metrics(0.0).tasks.len() < s.tasks.len() {
        cl.cycle(&mut NoObserver).unwrap();
        steps += 1;
        assert!(steps < 60_000, "the tasks did not end in 60 s");
    }
    let rest = cl.world.object.pose;
    let (mut moved, mut turned, mut fastest) = (0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..(after * 1e3) as usize {
        cl.cycle(&mut NoObserver).unwrap();
        let o = &cl.world.object;
        moved = moved.max((o.pose.translation.vector - rest.translation.vector).norm());
        turned = turned.max(o.pose.rotation.angle_to(&rest.rotation));
        fastest = fastest.max(o.velocity.norm());
    }
    let task = cl.metrics(0.0).tasks[0].clone();
    (task, moved, turned, fastest)
}

/// What the run's metrics say the box did after the release.
fn cl_moved(task: &sim::metrics::TaskMetrics) -> f64 {
    task.moved_after_m
        .expect("a placed task's drift is measured")
}

fn assert_stays(name: &str, s: &Scenario) {
    let (task, moved, turned, fastest) = after_release(s, 4.0);
    assert_eq!(task.outcome, TaskOutcome::Done, "{name}: {task:?}");
    let placed = task.place_position_error_m.unwrap();
    assert!(placed < 1e-3, "{name}: placed {:.3} mm off", placed * 1e3);
    let estimated = task
        .estimated_place_error
        .expect("the coordinator's estimate");
    assert!(estimated.position < 1e-3, "{name}: {estimated:?}");
    let after = cl_moved(&task);
    assert!(
        after < 2e-5,
        "{name}: metrics.json says it moved {:.3} mm",
        after * 1e3
    );
    assert!(
        moved < 2e-5 && turned < 1e-4 && fastest < 1e-3,
        "{name}: after the release the box moved {:.3} mm, turned {:.2} mrad, at up to {:.2} mm/s",
        moved * 1e3,
        turned * 1e3,
        fastest * 1e3
    );
}

#[test]
fn a_box_released_by_two_grasps_stays_where_it_was_placed() {
    let mut s = common::scenario("two-arm-pick-place");
    s.tasks.truncate(1);
    assert_stays("two grasps", &s);
}

#[test]
fn a_box_released_by_three_grasps_stays_where_it_was_placed() {
    assert_stays("three grasps", &common::scenario("three-arm-pick-place"));
}

/// The four-arm ring (`four-arm-carry.toml`) as a service: the same disc as a
/// 0.4 × 0.4 × 0.15 m box on a table, one task turning it 0.2 rad in place.
fn four_arm_service() -> Scenario {
    let path = common::scenario_path("four-arm-carry");
    let text = std::fs::read_to_string(&path).unwrap();
    let ring = text.split("[task]").next().unwrap().replace(
        "pose = { xyz = [0.45, 0.0, 0.35] }",
        "size = [0.4, 0.4, 0.15]\nshape = \"cylinder\"\npose = { xyz = [0.45, 0.0, 0.325] }",
    );
    let service = r#"
[[supports]]
name = "table"
top = 0.25
x = [0.15, 0.8]
y = [-0.3, 0.3]

[service]
start_clearance = 0.12
approach = 0.08
squeeze = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]

[[tasks]]
at = 0.5
carry = [{ xyz = [0.45, 0.0, 0.325], rpy = [0.0, 0.0, 0.2] }]

# As in three-arm-pick-place: the grippers close 1.5 cm above the table.
[clearance]
margins = { environment = 0.01 }
slow_distance = 0.012
stop_distance = 0.005
"#;
    let text = format!("{ring}\n[grasp.capture]\nposition = 0.005\nangle = 0.05\n{service}");
    Scenario::parse(&text, Path::new(&path)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_box_released_by_four_grasps_stays_where_it_was_placed() {
    assert_stays("four grasps", &four_arm_service());
}

/// The issue's three-arm table (0.5 × 0.5 m) with the box turned 0.2 rad at x = 0.5:
/// one corner 36 mm beyond the edge. Released there at rest, it tips about its other
/// corners and falls off the table, and its energy never grows.
#[test]
fn a_box_overhanging_the_edge_tips_off_without_gaining_energy() {
    let mut s = common::scenario("three-arm-pick-place");
    s.supports[0].x = [0.2, 0.7];
    s.supports[0].y = [-0.25, 0.25];
    let mut w = World::new(&s);
    for a in &mut w.arms {
        a.braked = true;
    }
    w.object.pose = Isometry3::from_parts(
        Translation3::new(0.5, 0.0, 0.325),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2),
    );
    let energy = |w: &World| {
        let o = &w.object;
        let r = o.pose.rotation.to_rotation_matrix();
        let i = r.matrix() * o.inertia * r.matrix().transpose();
        0.5 * o.mass * o.velocity.norm_squared()
            + 0.5 * o.angular_velocity.dot(&(i * o.angular_velocity))
            - o.mass * w.gravity.dot(&o.pose.translation.vector)
    };
    let (e0, z0) = (energy(&w), w.object.pose.translation.vector.z);
    let (mut highest, mut most) = (z0, e0);
    // 3 s of physics at 0.2 ms.
    for _ in 0..15_000 {
        w.step();
        highest = highest.max(w.object.pose.translation.vector.z);
        most = most.max(energy(&w));
    }
    let z = w.object.pose.translation.vector.z;
    assert!(
        z < 0.2,
        "the overhanging box stayed on the table (z = {z:.3})"
    );
    assert!(
        highest < z0 + 1e-3,
        "it rose {:.1} mm",
        (highest - z0) * 1e3
    );
    assert!(most < e0 + 0.05, "its energy grew by {:.3} J", most - e0);
}
