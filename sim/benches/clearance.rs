//! The clearance monitor's query, per cycle: the cell's collision model placed at the
//! arms' joints (forward kinematics of every body included) and the closest checked
//! pair of every class — two UR5s with the table and the held box
//! (`two-arm-pick-place`), and the eight UR5s of `eight-arm-ring` — cycling through
//! 64 configurations of a carry (the object lifted and turned, the arms at their
//! grasps), jumping from one to the next — and along one second of a steady carry at
//! 1 kHz, as the monitor sees it from cycle to cycle: the monitor's step (exact
//! within its horizon, twice its largest slow-down distance; lower bounds beyond),
//! and the query exact for every class (what `coop cell clearance` and the world's
//! truth compute). And the validation of a 10-waypoint task, its whole path swept,
//! against the same validation without the clearance check.
//!
//! Run: `cargo bench -p sim --bench clearance`.

use std::hint::black_box;

use arm_dynamics::{ArmDynamics, inverse_kinematics};
use coop_collision::Contacts;
use coordinator::core::clearance::{ClearanceMonitor, Object};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::Scenario;

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!(
        "{}/../config/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Every arm at its grasp on the object at each of `objects`, by inverse kinematics
/// from the last (the first from the scenario's seeds).
fn at_grasps(
    s: &Scenario,
    objects: impl Iterator<Item = Isometry3<f64>>,
) -> Vec<(Vec<Vec<f64>>, Isometry3<f64>)> {
    let mut arms: Vec<ArmDynamics> = s
        .arms
        .iter()
        .map(|a| ArmDynamics::new(a.model.clone()))
        .collect();
    let mut seeds: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q0.clone()).collect();
    objects
        .map(|object| {
            for (i, a) in s.arms.iter().enumerate() {
                seeds[i] =
                    inverse_kinematics(&mut arms[i], &(object * a.grasp), &seeds[i]).unwrap();
            }
            (seeds.clone(), object)
        })
        .collect()
}

/// The object where it starts, lifted `lift` and turned `yaw` about z.
fn moved(s: &Scenario, lift: f64, yaw: f64) -> Isometry3<f64> {
    let mut object = Translation3::new(0.0, 0.0, lift) * s.object_pose;
    object.rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * object.rotation;
    object
}

/// `k` configurations of the cell carrying its object: lifted 2–12 cm and turned
/// 0–0.5 rad about z from where it starts, every arm at its grasp (clear: turned
/// the other way, a UR5's wrist_1 housing passes through the box, which validation
/// would refuse).
fn configurations(s: &Scenario, k: usize) -> Vec<(Vec<Vec<f64>>, Isometry3<f64>)> {
    let x = |n: usize| n as f64 / k as f64 * std::f64::consts::TAU;
    at_grasps(
        s,
        (0..k).map(|n| moved(s, 0.07 + 0.05 * x(n).sin(), 0.25 + 0.25 * x(n).cos())),
    )
}

/// One second of a carry as the monitor sees it at 1 kHz: the object lifted 0.15 m
/// and turned 0.5 rad about z at a steady pace (the default limits' speeds), every
/// arm at its grasp; walked forth and back, so no step jumps.
fn carry_at_1khz(s: &Scenario) -> Vec<(Vec<Vec<f64>>, Isometry3<f64>)> {
    let t = |n: usize| n as f64 * 1e-3;
    let forth = at_grasps(
        s,
        (0..1000).map(|n| moved(s, 0.02 + 0.15 * t(n), 0.5 * t(n))),
    );
    let back = forth.iter().rev().cloned();
    forth.iter().cloned().chain(back).collect()
}

fn bench_cell(c: &mut Criterion, name: &str, label: &str) {
    let s = scenario(name);
    let model = s.collision_model().unwrap();
    let mut poses = model.poses();
    let qs = configurations(&s, 64);
    let held = Contacts {
        gripping: true,
        resting: false,
    };
    let mut n = 0;
    let steady = carry_at_1khz(&s);
    c.bench_function(
        &format!("clearance/{label}, the monitor's step, a carry at 1 kHz"),
        |b| {
            let mut monitor = ClearanceMonitor::new(s.clearance_config().unwrap());
            b.iter(|| {
                let (q, object) = &steady[n % steady.len()];
                n += 1;
                black_box(monitor.step(n as u64 * 1_000_000, |i| &q[i], Object::At(object), held))
            })
        },
    );
    c.bench_function(&format!("clearance/{label}, the monitor's step"), |b| {
        let mut monitor = ClearanceMonitor::new(s.clearance_config().unwrap());
        b.iter(|| {
            let (q, object) = &qs[n % qs.len()];
            n += 1;
            black_box(monitor.step(n as u64 * 1_000_000, |i| &q[i], Object::At(object), held))
        })
    });
    c.bench_function(&format!("clearance/{label}, every class exact"), |b| {
        b.iter(|| {
            let (q, object) = &qs[n % qs.len()];
            n += 1;
            model.place(&mut poses, |i| &q[i], Some(object));
            black_box(model.clearance(&mut poses, held))
        })
    });
    let checked = model.pairs().iter().filter(|p| held.checks(p.rule)).count();
    println!(
        "{label}: {} bodies, {} parts, {checked} pairs checked",
        model.bodies().len(),
        model.bodies().iter().map(|b| b.parts.len()).sum::<usize>()
    );
}

/// Validation of a task of 10 carry waypoints (a zig-zag over the table, turning),
/// with and without the clearance check: its whole path swept.
fn bench_validation(c: &mut Criterion) {
    let s = scenario("two-arm-pick-place");
    let carry: Vec<_> = (0..10)
        .map(|k| {
            let x = 0.32 + 0.03 * k as f64;
            let y = if k % 2 == 0 { 0.03 } else { -0.03 };
            let yaw = if k == 9 { 0.0 } else { 0.05 * k as f64 };
            coop_protocol::Pose::from_isometry(&Isometry3::from_parts(
                Translation3::new(x, y, 0.35),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            ))
        })
        .collect();
    let request = coop_protocol::task::TaskRequest {
        carry,
        ..coop_protocol::task::TaskRequest::carry_to(coop_protocol::Pose::from_isometry(
            &s.object_pose,
        ))
    };
    let input = || {
        coordinator::task::ValidationInput::new(
            s.object_pose,
            s.arms.iter().map(|a| a.q_start.clone()).collect(),
            false,
        )
    };
    let mut swept = s.task_validator().unwrap();
    swept
        .check(request.clone(), input())
        .expect("the zig-zag is clear");
    c.bench_function("validation/10 waypoints, swept for clearance", |b| {
        b.iter(|| black_box(swept.check(request.clone(), input()).unwrap()))
    });
    let mut plain = s.clone();
    plain.clearance_limits = None;
    let mut unswept = plain.task_validator().unwrap();
    c.bench_function("validation/10 waypoints, without clearance", |b| {
        b.iter(|| black_box(unswept.check(request.clone(), input()).unwrap()))
    });
}

fn bench(c: &mut Criterion) {
    bench_cell(c, "two-arm-pick-place", "two UR5, table, held box");
    bench_cell(c, "eight-arm-ring", "eight UR5, held box");
    bench_validation(c);
}

criterion_group!(benches, bench);
criterion_main!(benches);
