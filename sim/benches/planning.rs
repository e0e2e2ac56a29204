//! Planning an approach around an obstacle: `two-arm-obstacle`'s shipped task, whose
//! left arm starts raised with a camera on its straight way to its pre-grasp,
//! validated with the planner seeded 30 ways (each a different search; the task's
//! whole validation timed, the carry's sweep included), against the same task
//! validated in the same cell without the camera (the approach straight). Per seed:
//! the time, the path's vertices, the left tool's path length against the straight
//! line, and the closest the followed approach keeps to the camera is what the
//! offline test measures in the world.
//!
//! Run: `cargo bench -p sim --bench planning` (prints a table).

use std::time::Instant;

use coop_collision::plan::PlanConfig;
use coop_protocol::task::TaskRequest;
use coordinator::task::ValidationInput;
use nalgebra::{Isometry3, Translation3};
use sim::Scenario;

const SEEDS: u64 = 30;

fn path() -> String {
    format!(
        "{}/../config/scenarios/two-arm-obstacle.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let s = Scenario::load(path()).unwrap();
    let request: TaskRequest = s.tasks[0].request.clone();
    let input = || {
        ValidationInput::new(
            s.object_pose,
            s.arms.iter().map(|a| a.q_start.clone()).collect(),
            false,
        )
    };
    // The left tool's straight way: from its start to its pre-grasp.
    let start = s.arms[0].model.forward_kinematics(&s.arms[0].q_start);
    let approach = s.service.as_ref().unwrap().approach;
    let pre = s.object_pose * s.arms[0].grasp * Translation3::new(0.0, 0.0, -approach);
    let straight = (pre.translation.vector - start.translation.vector).norm();
    let config = s.clearance_config().unwrap();
    let (mut times, mut lengths, mut vertices) = (Vec::new(), Vec::new(), Vec::new());
    let mut refused = 0;
    for seed in 0..SEEDS {
        let mut v = s.task_validator().unwrap();
        let plan = PlanConfig {
            seed,
            ..PlanConfig::default()
        };
        v.set_clearance(config.model.clone(), config.limits, plan);
        let t = Instant::now();
        let checked = v.check(request.clone(), input());
        times.push(t.elapsed().as_secs_f64() * 1e3);
        let Ok(task) = checked else {
            refused += 1;
            continue;
        };
        let via = &task.approach_via()[0];
        let mut poses: Vec<Isometry3<f64>> = vec![start];
        poses.extend(via.iter().copied());
        poses.push(pre);
        let length: f64 = poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum();
        lengths.push(length / straight);
        vertices.push(via.len() as f64 + 2.0);
    }
    // The same task with the camera gone: the approach is straight.
    let text = std::fs::read_to_string(path()).unwrap();
    let cut = text
        .replace("name = \"camera\"", "name = \"far camera\"")
        .replace(
            "pose = { xyz = [0.30, -0.40, 0.60] }",
            "pose = { xyz = [2.0, 2.0, 2.0] }",
        );
    let free = Scenario::parse(&cut, std::path::Path::new(&path())).unwrap();
    let mut plain = Vec::new();
    for _ in 0..SEEDS {
        let mut v = free.task_validator().unwrap();
        let t = Instant::now();
        let task = v.check(request.clone(), input()).unwrap();
        plain.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(task.approach_via().iter().all(Vec::is_empty));
    }
    println!("two-arm-obstacle's task, {SEEDS} planner seeds (validation of the whole task)");
    println!("| | p50 | max |");
    println!("|---|---|---|");
    let row = |name: &str, v: &mut Vec<f64>, unit: &str| {
        println!(
            "| {name} | {:.2} {unit} | {:.2} {unit} |",
            percentile(v, 0.5),
            percentile(v, 1.0)
        );
    };
    row("validated, approach planned", &mut times, "ms");
    row("validated, no camera (straight)", &mut plain, "ms");
    row(
        "left tool's path / straight line",
        &mut lengths,
        &format!("× {straight:.3} m"),
    );
    row("path vertices (ends included)", &mut vertices, "");
    println!("refused: {refused} of {SEEDS}");
}
