//! Clearance (`docs/safety.md`): a start that collides is refused naming the pair; a
//! task whose carry rises into an obstacle is refused naming the phase, the pair, the
//! distance and where along it; a scripted reference pushed at an obstacle is slowed
//! and then stopped before anything touches, in the world's truth; every shipped
//! scenario runs without a collision.

use std::path::Path;

use coop_protocol::task::{Phase, ReplyOutcome, TaskOutcome, TaskRequest};
use coop_protocol::{CellMode, Pose};
use coordinator::task::ValidationInput;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common;

/// `name`'s text with `edit` applied, parsed as if it were the shipped file.
fn edited(name: &str, edit: impl Fn(String) -> String) -> Result<Scenario, String> {
    let path = common::scenario_path(name);
    let text = edit(std::fs::read_to_string(&path).unwrap());
    Scenario::parse(&text, Path::new(&path)).map_err(|e| e.to_string())
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_isometry(&Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    ))
}

#[test]
fn a_start_where_a_link_passes_through_a_body_is_refused_naming_the_pair() {
    // A box around the left arm's shoulder (its base is at (0.45, −0.65, 0)).
    let e = edited("two-arm-carry", |t| {
        format!(
            "{t}\n[[obstacles]]\nname = \"crate\"\nshape = \"box\"\nsize = [0.2, 0.2, 0.2]\n\
             pose = {{ xyz = [0.45, -0.65, 0.15] }}\n"
        )
    })
    .unwrap_err();
    assert!(e.contains("field `arms[0]`"), "{e}");
    assert!(e.contains("`arm 0 ") && e.contains("`crate`"), "{e}");
    assert!(e.contains("into each other"), "{e}");
    assert!(e.contains("coop cell clearance"), "{e}");
}

#[test]
fn bad_obstacles_and_rules_are_refused_naming_the_field() {
    let with = |extra: &str| edited("two-arm-pick-place", |t| format!("{t}\n{extra}\n"));
    let e =
        with("[[obstacles]]\nname = \"post\"\nshape = \"cylinder\"\nradius = 0.02").unwrap_err();
    assert!(
        e.contains("field `obstacles[0].length`") && e.contains("needs its length"),
        "{e}"
    );
    let e = with("[[obstacles]]\nname = \"table\"\nshape = \"sphere\"\nradius = 0.1\npose = { xyz = [2, 2, 2] }")
        .unwrap_err();
    assert!(
        e.contains("field `obstacles[0].name`") && e.contains("another body"),
        "{e}"
    );
    // The shipped file has a [clearance] table already: a rule goes into it.
    let e = edited("two-arm-pick-place", |t| {
        t.replace(
            "margins = { object = 0.01 }",
            "margins = { object = 0.01 }\nallow = [[\"arm 0 elbow\", \"table\"]]",
        )
    })
    .unwrap_err();
    assert!(e.contains("field `clearance.allow[0]`"), "{e}");
    assert!(
        e.contains("`arm 0 elbow` is no body") && e.contains("arm 0 forearm_link"),
        "{e}"
    );
    let e = edited("two-arm-pick-place", |t| {
        t.replace(
            "margins = { object = 0.01 }",
            "margins = { object = 0.005 }",
        )
    })
    .unwrap_err();
    assert!(
        e.contains("field `clearance.margins.object`") && e.contains("below stop_distance"),
        "{e}"
    );
}

#[test]
fn a_carry_that_rises_into_the_beam_is_refused_and_one_under_it_is_done() {
    let s = common::scenario("two-arm-obstacle");
    let mut cl = ClosedLoop::new(&s).unwrap();
    for _ in 0..200 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    // Lifted 0.15 m (the box's top to 0.60 m) across the middle: into the beam.
    let mut high = TaskRequest::carry_to(pose(0.60, 0.0, 0.35, 0.0));
    high.carry.insert(0, pose(0.45, 0.0, 0.50, 0.0));
    let r = cl.submit(high);
    assert_eq!(r.outcome, ReplyOutcome::Refused, "{r:?}");
    let refusal = r.refusal.unwrap();
    assert_eq!(refusal.check, "collision", "{refusal:?}");
    assert_eq!(refusal.phase, Some(Phase::Carry), "{refusal:?}");
    assert_eq!(refusal.waypoint, Some(0), "{refusal:?}");
    let d = &refusal.detail;
    println!("refused: {refusal}");
    assert!(d.contains("`beam`"), "{d}");
    assert!(d.contains(" s in)") && d.contains("% of the way"), "{d}");
    assert!(
        d.contains("the object margin is 10 mm") || d.contains("margin is 20 mm"),
        "{d}"
    );
    // The shipped task passes under it and is done; nothing ever touched.
    for _ in 0..24_800 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let m = cl.metrics(0.0);
    let done: Vec<_> = m
        .tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .collect();
    assert_eq!(done.len(), 1, "{:?}", m.tasks);
    let c = m.clearance.unwrap();
    assert_eq!(c.collisions, 0, "{c:?}");
}

#[test]
fn an_approach_across_the_camera_is_planned_around_and_done_keeping_every_margin() {
    let s = common::scenario("two-arm-obstacle");
    let request = s.tasks[0].request.clone();
    let input = ValidationInput::new(
        s.object_pose,
        s.arms.iter().map(|a| a.q_start.clone()).collect(),
        false,
    );
    // With no budget to plan, the straight approach is refused, naming the camera.
    let unplanned = edited("two-arm-obstacle", |t| {
        t.replace(
            "margins = { object = 0.01 }",
            "margins = { object = 0.01 }\nplan_iterations = 1",
        )
    })
    .unwrap();
    let r = unplanned
        .task_validator()
        .unwrap()
        .check(request.clone(), input.clone())
        .unwrap_err();
    println!("without a plan: {r}");
    assert_eq!(r.check, "no_path", "{r:?}");
    assert_eq!((r.phase, r.arm), (Some(Phase::Approach), Some(0)), "{r:?}");
    assert!(
        r.detail.contains("the straight move: `arm 0 ")
            && r.detail.contains("`camera`")
            && r.detail.contains("within 1 planner iterations"),
        "{}",
        r.detail
    );
    // With it, the left arm's approach passes through poses around the camera; the
    // right arm's follows as the left's legs are timed.
    let task = s
        .task_validator()
        .unwrap()
        .check(request, input)
        .expect("planned around");
    let via = task.approach_via();
    println!("via: {via:?}");
    assert!(
        !via[0].is_empty() && via[0].len() == via[1].len(),
        "{via:?}"
    );
    // The run: done, and in the world's truth every class of pairs that the task
    // never touches on purpose kept its margin (20 mm), the camera's among them.
    let (_, m) = sim::run(&s, &mut NoObserver).unwrap();
    assert_eq!(m.tasks.len(), 1, "{:?}", m.tasks);
    assert_eq!(m.tasks[0].outcome, TaskOutcome::Done, "{:?}", m.tasks);
    let c = m.clearance.unwrap();
    println!("the world: {:?}", c.by_class);
    assert_eq!(c.collisions, 0, "{c:?}");
    for class in ["self", "arms", "environment"] {
        let k = &c.by_class[class];
        assert!(k.min_m >= 0.02, "{class}: {k:?}");
    }
    // The closest of them is the camera, which the approach passed near.
    let near = &c.by_class["environment"];
    assert!(near.pair[1] == "camera" && near.min_m < 0.05, "{near:?}");
}

/// two-arm-carry with its box's size and a post in the way of its carry: the scripted
/// reference pushes the box at it.
fn carry_into_a_post() -> Scenario {
    edited("two-arm-carry", |t| {
        let t = t.replace(
            "pose = { xyz = [0.30, 0.0, 0.35] }",
            "pose = { xyz = [0.30, 0.0, 0.35] }\nsize = [0.3, 0.4, 0.2]",
        );
        // The box's front face would reach x = 0.75 at the end of the carry.
        format!(
            "{t}\n[[obstacles]]\nname = \"post\"\nshape = \"cylinder\"\nradius = 0.02\nlength = 0.6\n\
             pose = {{ xyz = [0.74, 0.0, 0.3] }}\n"
        )
    })
    .unwrap()
}

#[test]
fn a_reference_pushed_at_a_post_is_slowed_then_stopped_before_it_touches() {
    let s = carry_into_a_post();
    let mut cl = ClosedLoop::new(&s).unwrap();
    // The closest object pair's distance when the monitor first slowed the cell, and
    // the smallest speed factor before the trip.
    let mut slowed_at: Option<f64> = None;
    let mut slowest = 1.0_f64;
    for _ in 0..s.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
        if cl.coordinator.mode() == CellMode::Tripped {
            break;
        }
        if let Some(c) = cl.coordinator.status(cl.time_ns()).clearance {
            slowest = slowest.min(c.speed);
            let object = c.pairs.iter().find(|p| p.class == "object").unwrap();
            if c.speed < 0.99 && slowed_at.is_none() {
                slowed_at = Some(object.distance);
            }
        }
    }
    let (_, reason) = cl.coordinator.trip().expect("the monitor stopped the cell");
    let why = reason.to_string();
    assert!(
        why.starts_with("clearance: `post` and `object`") || why.contains("`post`"),
        "{why}"
    );
    let slowed_at = slowed_at.expect("slowed before it stopped");
    println!(
        "slowed from {:.1} mm, down to {slowest:.3} of its speed; {why}",
        slowed_at * 1e3
    );
    assert!(slowed_at < 0.05 && slowed_at > 0.01, "{slowed_at}");
    assert!(slowest < 0.5, "{slowest}");
    // The world: the arms stopped, nothing touched.
    for _ in 0..1000 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let c = cl.metrics(0.0).clearance.unwrap();
    println!("the world: {c:?}");
    assert_eq!(c.collisions, 0, "{c:?}");
    assert!(c.min_clearance_m > 0.0, "{c:?}");
}

#[test]
fn every_shipped_scenario_runs_without_a_collision() {
    let dir = common::scenario_path("two-arm-carry");
    let dir = dir.parent().unwrap();
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    names.sort();
    assert!(names.len() >= 12, "{names:?}");
    for name in names {
        let s = common::scenario(&name);
        let (_, m) = sim::run(&s, &mut NoObserver).unwrap();
        let c = m
            .clearance
            .as_ref()
            .expect("every shipped cell has a collision model");
        println!(
            "{name}: closest {:.1} mm ({} — {}) at {:.2} s, {} collisions",
            c.min_clearance_m * 1e3,
            c.min_pair[0],
            c.min_pair[1],
            c.min_at_s,
            c.collisions
        );
        assert_eq!(c.collisions, 0, "{name}: {c:?}");
        assert!(m.trip.is_none(), "{name}: {:?}", m.trip);
        assert!(
            m.tasks.iter().all(|t| t.outcome == TaskOutcome::Done),
            "{name}: {:?}",
            m.tasks
        );
    }
}

#[test]
fn random_tasks_accepted_under_the_beam_never_collide_in_the_world() {
    use rand::{RngExt, SeedableRng};
    let s = common::scenario("two-arm-obstacle");
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
    let (mut accepted, mut refused) = (0, Vec::new());
    for _ in 0..1000 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    for _ in 0..12 {
        // Wait for the cell to be idle (the shipped task first).
        for _ in 0..20_000 {
            if cl.coordinator.phase() == Phase::Idle && cl.coordinator.task_progress().is_none() {
                break;
            }
            cl.cycle(&mut NoObserver).unwrap();
        }
        // A carry over the table, at heights that pass under the beam or rise into it.
        let via = pose(
            rng.random_range(0.38..0.52),
            rng.random_range(-0.04..0.04),
            rng.random_range(0.35..0.45),
            rng.random_range(-0.15..0.15),
        );
        let back = [0.30, 0.45, 0.60][rng.random_range(0..3)];
        let mut request = TaskRequest::carry_to(pose(back, 0.0, 0.35, 0.0));
        request.carry.insert(0, via);
        let r = cl.submit(request);
        match r.outcome {
            ReplyOutcome::Accepted => accepted += 1,
            _ => {
                let why = r.refusal.unwrap();
                println!("refused: {why}");
                refused.push(why.check);
            }
        }
        for _ in 0..200 {
            cl.cycle(&mut NoObserver).unwrap();
        }
    }
    for _ in 0..20_000 {
        if cl.coordinator.task_progress().is_none() {
            break;
        }
        cl.cycle(&mut NoObserver).unwrap();
    }
    let m = cl.metrics(0.0);
    let c = m.clearance.clone().unwrap();
    println!("{accepted} accepted, refused {refused:?}; the world: {c:?}");
    assert!(
        accepted >= 3 && !refused.is_empty(),
        "{accepted} accepted, {refused:?}"
    );
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert_eq!(c.collisions, 0, "{c:?}");
    assert!(
        m.tasks
            .iter()
            .filter(|t| t.outcome == TaskOutcome::Done)
            .count()
            == accepted + 1,
        "{:?}",
        m.tasks
    );
}

#[test]
fn an_obstacle_declared_at_run_time_is_watched_checked_and_answered() {
    use coop_protocol::obstacle::{ObstacleRequest, ObstacleShape};
    let s = common::scenario("two-arm-pick-place");
    let mut cl = ClosedLoop::new(&s).unwrap();
    for _ in 0..200 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let cube = |edge: f64| ObstacleShape::Box {
        size: [edge, edge, edge],
    };
    // Refused, naming why; nothing changes.
    let nan = ObstacleShape::Sphere { radius: f64::NAN };
    for (request, why) in [
        (
            ObstacleRequest::declare("ball", nan, pose(0.5, 0.0, 0.8, 0.0)),
            "malformed: field `radius` is not finite",
        ),
        (
            ObstacleRequest::declare("table", cube(0.1), pose(0.5, 0.0, 0.8, 0.0)),
            "`table` is a body of the scenario",
        ),
        (
            ObstacleRequest::remove("crate"),
            "no obstacle `crate` was declared",
        ),
    ] {
        let r = cl.obstacle(request);
        assert_eq!(r.outcome, ReplyOutcome::Refused, "{r:?}");
        assert!(r.reason.as_ref().unwrap().contains(why), "{r:?}");
    }
    // A post beside the left arm's tool: the monitor's closest environment pair from
    // the next cycle on, at the distance the reply gave.
    let tool = s.arms[0].model.forward_kinematics(&s.arms[0].q_start);
    let p = tool.translation.vector;
    let near = ObstacleRequest::declare(
        "post",
        ObstacleShape::Sphere { radius: 0.01 },
        pose(p.x - 0.1, p.y, p.z, 0.0),
    );
    let r = cl.obstacle(near);
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    let (body, d) = r.closest.clone().unwrap();
    println!("post: closest {body} at {:.1} mm", d * 1e3);
    cl.cycle(&mut NoObserver).unwrap();
    let status = cl.coordinator.status(cl.time_ns()).clearance.unwrap();
    let env = status
        .pairs
        .iter()
        .find(|p| p.class == "environment")
        .unwrap();
    assert!(env.b == "post" && env.a == body, "{env:?}");
    assert!((env.distance - d).abs() < 1e-6, "{env:?} against {d}");
    assert_eq!(
        cl.obstacle(ObstacleRequest::remove("post")).outcome,
        ReplyOutcome::Accepted
    );
    // The shipped first task runs; one queued behind it rises high in the middle of
    // its carry. A crate declared there: that task is checked again before it starts
    // and refused, naming the crate; the shipped second task still runs.
    for _ in 0..800 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let mut high = TaskRequest::carry_to(pose(0.60, 0.0, 0.35, 0.0));
    high.carry.insert(0, pose(0.45, 0.0, 0.55, 0.0));
    let queued = cl.submit(high.clone());
    assert_eq!(queued.outcome, ReplyOutcome::Accepted, "{queued:?}");
    assert_eq!(queued.queue_position, Some(1), "{queued:?}");
    let r = cl.obstacle(ObstacleRequest::declare(
        "crate",
        cube(0.1),
        pose(0.45, 0.0, 0.68, 0.0),
    ));
    println!("crate: {r:?}");
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    assert_eq!(
        (r.rechecked, r.declared.clone()),
        (1, vec!["crate".to_string()])
    );
    // Submitted now, the same task is refused at once.
    let now = cl.submit(high);
    let refusal = now.refusal.expect("refused");
    println!("submitted after the crate: {refusal}");
    assert_eq!(refusal.check, "collision", "{refusal:?}");
    assert!(refusal.detail.contains("`crate`"), "{refusal:?}");
    let m = loop {
        cl.cycle(&mut NoObserver).unwrap();
        let m = cl.metrics(0.0);
        if m.tasks.len() >= 4 || cl.time_ns() > 40_000_000_000 {
            break m;
        }
    };
    let outcomes: Vec<_> = m.tasks.iter().map(|t| (t.id, t.outcome)).collect();
    println!("{outcomes:?}");
    let rechecked = m
        .tasks
        .iter()
        .find(|t| Some(t.id) == queued.id)
        .expect("the queued task ended");
    assert_eq!(rechecked.outcome, TaskOutcome::Refused, "{rechecked:?}");
    let why = rechecked.reason.as_ref().unwrap();
    assert_eq!(why.check, "start_changed", "{why:?}");
    assert!(why.detail.contains("`crate`"), "{why:?}");
    let done = m
        .tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .count();
    assert_eq!(done, 2, "{outcomes:?}");
    assert_eq!(m.clearance.unwrap().collisions, 0);
}
