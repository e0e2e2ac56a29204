//! The cell as a service, measured (a table, not a test):
//! 1. validating a 10-waypoint task — inverse kinematics every 5 mm along the whole
//!    path for both arms, joint limits, manipulability, joint speeds, static torques —
//!    on one thread (the coordinator runs it on its validation thread, off the loop);
//! 2. 200 consecutive tasks in simulated time (pick, carry, place, release, and the
//!    next brings the box back): outcomes, placement error at the start and at the
//!    end of the run (drift), resident memory along the run (flat; the simulator's
//!    own per-cycle trace for `report.png` is restarted with every task).
//!
//! `cargo bench -p sim --bench service [-- --tasks N]`

use std::time::Instant;

use coop_protocol::Pose;
use coop_protocol::task::{Phase, TaskOutcome, TaskRequest};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::{ClosedLoop, NoObserver, Scenario};

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_isometry(&Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    ))
}

fn scenario() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-pick-place.toml"
    );
    let mut s = Scenario::load(path).unwrap();
    s.tasks.clear();
    s
}

/// Resident memory of this process, kB.
fn rss_kb() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4
}

fn validation() {
    let s = scenario();
    let mut cl = ClosedLoop::new(&s).unwrap();
    for _ in 0..50 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let mut v = s.task_validator().unwrap();
    // A tour of ten waypoints over the table, turning up to ±0.4 rad, the last on
    // the table, square to it (the place pose must rest the box on it).
    let mut request = TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0));
    request.carry = (0..10)
        .map(|k| {
            let a = k as f64 * 0.6;
            let (z, yaw) = if k == 9 {
                (0.35, 0.0)
            } else {
                (0.40, 0.4 * a.sin())
            };
            pose(0.45 + 0.12 * a.cos(), 0.05 * a.sin(), z, yaw)
        })
        .collect();
    let mut times = Vec::new();
    for _ in 0..30 {
        let input = cl.coordinator.validation_input(&request).unwrap();
        let t = Instant::now();
        let r = v.check(request.clone(), input);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(r.is_ok(), "{:?}", r.err());
    }
    times.sort_by(f64::total_cmp);
    println!("validating a 10-waypoint task (2 arms, every 5 mm / 0.02 rad), 30 runs:");
    println!(
        "  p50 {:.1} ms   p90 {:.1} ms   max {:.1} ms",
        times[15], times[27], times[29]
    );
}

fn many_tasks(n: usize) {
    let s = scenario();
    let mut cl = ClosedLoop::new(&s).unwrap();
    let far = pose(0.60, 0.0, 0.35, 0.5235987755982988);
    let home = pose(0.30, 0.0, 0.35, 0.0);
    let started = Instant::now();
    let mut memory = vec![(0, rss_kb())];
    let mut submitted = 0;
    while cl.tasks.ended.len() < n {
        cl.cycle(&mut NoObserver).unwrap();
        let ended = cl.tasks.ended.len();
        if cl.coordinator.phase() == Phase::Idle && submitted == ended && submitted < n {
            let to = if submitted % 2 == 0 { far } else { home };
            cl.submit(TaskRequest::carry_to(to));
            submitted += 1;
            // The run's trace (for report.png) grows with every carried cycle: it is
            // the simulator's, not the service's; started afresh so that what is
            // measured is the cores, the world and the network.
            cl.recorder = sim::metrics::Recorder::new(0.0);
            if submitted % 50 == 0 || submitted == 1 {
                memory.push((submitted, rss_kb()));
            }
        }
    }
    memory.push((n, rss_kb()));
    let tasks = &cl.tasks.ended;
    let done: Vec<_> = tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .collect();
    let err = |ts: &[&sim::metrics::TaskMetrics]| {
        let e: Vec<f64> = ts.iter().filter_map(|t| t.place_position_error_m).collect();
        let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
        (mean * 1e3, e.iter().copied().fold(0.0, f64::max) * 1e3)
    };
    let k = (done.len() / 10).max(1);
    let (first, last) = (err(&done[..k]), err(&done[done.len() - k..]));
    let all = err(&done);
    let angle = done
        .iter()
        .filter_map(|t| t.place_orientation_error_rad)
        .fold(0.0, f64::max);
    println!(
        "\n{n} consecutive tasks in simulated time ({:.0} s simulated in {:.0} s):",
        cl.time_ns() as f64 * 1e-9,
        started.elapsed().as_secs_f64()
    );
    println!(
        "  done {} of {n}; others: {:?}",
        done.len(),
        tasks
            .iter()
            .filter(|t| t.outcome != TaskOutcome::Done)
            .map(|t| (t.id, t.outcome, t.reason.clone()))
            .collect::<Vec<_>>()
    );
    println!(
        "  placement error mean / max: all {:.3} / {:.3} mm, first {k} {:.3} / {:.3} mm, last {k} {:.3} / {:.3} mm; orientation max {:.3} mrad",
        all.0,
        all.1,
        first.0,
        first.1,
        last.0,
        last.1,
        angle * 1e3
    );
    let mem: Vec<String> = memory
        .iter()
        .map(|(t, kb)| format!("after {t}: {:.1} MB", *kb as f64 / 1024.0))
        .collect();
    println!("  resident memory: {}", mem.join(", "));
}

fn main() {
    let n = std::env::args()
        .skip_while(|a| a != "--tasks")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    validation();
    many_tasks(n);
}
