//! The cell as a service, in simulated time: tasks submitted while the loop runs, each
//! taken from where the box lies on the table through approach, grasp, carry, place
//! and release; a task queued behind a running one; the checks that refuse a task
//! before anything moves and those that abort one safely while it runs.

use coop_protocol::task::{Phase, ReplyOutcome, TaskOutcome, TaskRequest};
use coop_protocol::{CellMode, Pose};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common;

fn service() -> Scenario {
    common::scenario("two-arm-pick-place")
}

fn run(cl: &mut ClosedLoop, seconds: f64, mut each: impl FnMut(&ClosedLoop)) {
    for _ in 0..(seconds * 1e3).round() as usize {
        cl.cycle(&mut NoObserver).unwrap();
        each(cl);
    }
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_isometry(&Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    ))
}

/// The shipped service scenario: two tasks (the second submitted while the first
/// runs) each pick the box off the table, carry it, place it within 1 mm / 1 mrad of
/// the commanded pose and let go; the internal force follows its ramps; the grasps
/// do not slip; after the release the box stays put and the arms are idle, open.
#[test]
fn pick_carry_place_release_twice() {
    let s = service();
    let mut cl = ClosedLoop::new(&s).unwrap();
    let (mut ramp_error, mut carry_error, mut deflection) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut phases = Vec::new();
    run(&mut cl, s.duration, |cl| {
        let c = &cl.coordinator;
        let phase = c.phase();
        if phases.last() != Some(&phase) {
            phases.push(phase);
        }
        let err = c
            .internal_force_errors()
            .iter()
            .copied()
            .fold(0.0, f64::max);
        match phase {
            Phase::Grasp | Phase::Release if cl.world.engaged.iter().all(|&e| e) => {
                ramp_error = ramp_error.max(err)
            }
            Phase::Carry => {
                carry_error = carry_error.max(err);
                for i in 0..2 {
                    let tip = cl.world.arm_dynamics(i).tip_pose().translation.vector;
                    let g = cl.world.grasp_frame(i).translation.vector;
                    deflection = deflection.max((tip - g).norm());
                }
            }
            _ => {}
        }
    });
    let m = cl.metrics(0.0);
    assert_eq!(m.tasks.len(), 2, "{:?}", m.tasks);
    for t in &m.tasks {
        assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
        let (dp, da) = (
            t.place_position_error_m.unwrap(),
            t.place_orientation_error_rad.unwrap(),
        );
        assert!(
            dp < 1e-3 && da < 1e-3,
            "task {}: placed {dp:.2e} m, {da:.2e} rad off",
            t.id
        );
    }
    use Phase::*;
    let one = [Idle, Approach, Grasp, Carry, Place, Release];
    assert_eq!(&phases[..6], &one, "{phases:?}");
    assert_eq!(
        &phases[6..],
        &[Idle, Approach, Grasp, Carry, Place, Release, Idle],
        "{phases:?}"
    );
    assert!(
        ramp_error < 3.0,
        "internal force off its ramp by {ramp_error:.2} N"
    );
    assert!(
        carry_error < 1.0,
        "internal force off by {carry_error:.2} N while carried"
    );
    assert!(
        deflection < 1e-3,
        "grasp deflected {:.2} mm",
        deflection * 1e3
    );
    // Let go: the box stays on the table, the arms hold themselves, grippers open.
    let rest = cl.world.object.pose;
    run(&mut cl, 1.0, |_| {});
    let moved = (cl.world.object.pose.translation.vector - rest.translation.vector).norm();
    assert!(
        moved < 1e-6,
        "the box moved {moved:.2e} m after the release"
    );
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
    assert!(
        cl.world.engaged.iter().all(|&e| !e),
        "a gripper still holds"
    );
    assert!(cl.world.support_force() > 0.99 * 5.0 * 9.81);
}

/// Refused before anything moves, each naming its check: a malformed request, a
/// task before every arm reported, a full queue; a scripted coordinator takes none.
#[test]
fn refusals_name_their_check_and_move_nothing() {
    let s = service();
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut no_tasks = s.clone();
    no_tasks.tasks.clear();
    let goal = pose(0.5, 0.0, 0.35, 0.0);
    let r = cl.submit(TaskRequest::carry_to(goal));
    assert_eq!(r.outcome, ReplyOutcome::Refused);
    assert_eq!(r.refusal.unwrap().check, "cell_starting");
    let mut cl = ClosedLoop::new(&no_tasks).unwrap();
    run(&mut cl, 0.1, |_| {});
    let mut bad = TaskRequest::carry_to(goal);
    bad.carry[0].position[0] = f64::NAN;
    let r = cl.submit(bad);
    let why = r.refusal.unwrap();
    assert_eq!(why.check, "malformed", "{why}");
    let mut bad = TaskRequest::carry_to(goal);
    bad.squeeze = vec![[0.0; 6]; 3];
    assert_eq!(cl.submit(bad).refusal.unwrap().check, "malformed");
    let mut bad = TaskRequest::carry_to(goal);
    bad.version = 99;
    assert_eq!(cl.submit(bad).refusal.unwrap().check, "malformed");
    for n in 0..8 {
        let r = cl.submit(TaskRequest::carry_to(goal));
        assert_eq!(r.outcome, ReplyOutcome::Accepted, "task {n}");
        assert_eq!(r.queue_position, Some(n));
    }
    let r = cl.submit(TaskRequest::carry_to(goal));
    assert_eq!(r.refusal.unwrap().check, "queue_full");
    let refused = cl
        .coordinator
        .tasks_ended()
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Refused);
    assert_eq!(refused.count(), 4, "each refusal is recorded");
    // A scripted coordinator is not a service.
    let mut scripted = ClosedLoop::new(&common::scenario("two-arm-carry")).unwrap();
    run(&mut scripted, 0.01, |_| {});
    let r = scripted.submit(TaskRequest::carry_to(goal));
    assert_eq!(r.refusal.unwrap().check, "not_a_service");
}

/// Submits `request` to a fresh idle cell of `s`: it must be refused; the arms must
/// not move and the cell stays idle. The refusal.
fn refused(s: &Scenario, request: TaskRequest) -> coop_protocol::task::Refusal {
    let mut s = s.clone();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.05, |_| {});
    let tips: Vec<_> = (0..2)
        .map(|i| *cl.world.arm_dynamics(i).tip_pose())
        .collect();
    let r = cl.submit(request);
    assert_eq!(r.outcome, ReplyOutcome::Refused, "{r:?}");
    run(&mut cl, 0.5, |_| {});
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
    for (i, t) in tips.iter().enumerate() {
        let now = cl.world.arm_dynamics(i).tip_pose();
        let moved = (now.translation.vector - t.translation.vector).norm();
        assert!(moved < 1e-4, "arm {i} moved {moved:.2e} m after a refusal");
    }
    let ended = cl.coordinator.tasks_ended();
    assert_eq!(ended.len(), 1);
    assert_eq!(ended[0].outcome, TaskOutcome::Refused);
    r.refusal.unwrap()
}

fn carry(p: Pose) -> TaskRequest {
    let mut r = TaskRequest::carry_to(p);
    r.place = false;
    r
}

/// Each check of the validation refuses its own kind of task, naming the check, the
/// phase, the waypoint and the arm, and nothing moves.
#[test]
fn every_check_refuses_its_task_and_nothing_moves() {
    let s = service();
    let why = refused(&s, carry(pose(0.30, 0.0, 0.9, 0.0)));
    assert_eq!(
        (why.check.as_str(), why.phase, why.waypoint, why.arm),
        ("unreachable", Some(Phase::Carry), Some(0), Some(0)),
        "{why}"
    );
    // Turning the box 1 rad about z takes the right arm through a near-singular wrist.
    let why = refused(&s, carry(pose(0.45, 0.0, 0.35, 1.0)));
    assert_eq!(
        (why.check.as_str(), why.arm),
        ("singular", Some(1)),
        "{why}"
    );
    assert!(why.detail.contains("manipulability"), "{why}");
    // The left arm's base joint held to ±0.1 rad of where it starts: moving the box
    // 0.3 m along x leaves that range.
    let mut tight = s.clone();
    let q0 = tight.arms[0].q_start[0];
    tight.arms[0].model.joints[0].limits.lower = q0 - 0.1;
    tight.arms[0].model.joints[0].limits.upper = q0 + 0.1;
    let why = refused(&tight, carry(pose(0.60, 0.0, 0.35, 0.0)));
    assert_eq!(
        (why.check.as_str(), why.arm),
        ("joint_limits", Some(0)),
        "{why}"
    );
    assert!(why.detail.contains("joint 0"), "{why}");
    let mut fast = carry(pose(0.60, 0.0, 0.35, 0.0));
    fast.limits.speed = 0.8;
    let why = refused(&s, fast);
    assert_eq!(why.check, "too_fast", "{why}");
    assert!(why.detail.contains("limits.speed 0.8"), "{why}");
    let mut heavy = carry(pose(0.45, 0.0, 0.35, 0.0));
    heavy.mass = Some(60.0);
    let why = refused(&s, heavy);
    assert_eq!(why.check, "torque", "{why}");
    assert!(why.detail.contains("holding 60 kg"), "{why}");
    let mut bad = carry(pose(0.45, 0.0, 0.35, 0.0));
    bad.carry[0].orientation = [0.5, 0.0, 0.0, 0.0];
    assert_eq!(refused(&s, bad).check, "malformed");
    let mut dance = TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0));
    dance.phases = vec!["approach".into(), "dance".into()];
    let why = refused(&s, dance);
    assert_eq!(why.check, "unknown_phase", "{why}");
    assert!(why.detail.contains("`dance`"), "{why}");
    let mut backwards = TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0));
    backwards.phases = vec!["carry".into(), "grasp".into()];
    assert_eq!(refused(&s, backwards).check, "phase_order");
}

/// A tripped cell takes no task: the first task trips it (a position bound no loop
/// meets), the next is refused naming the trip.
#[test]
fn a_tripped_cell_refuses_tasks() {
    let mut s = service();
    s.tasks.truncate(1);
    s.trip.enabled = true;
    s.trip.position_error = 1e-9;
    s.trip.after = 0.005;
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 6.0, |_| {});
    assert_eq!(cl.coordinator.mode(), CellMode::Tripped);
    let r = cl.submit(TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0)));
    assert_eq!(r.refusal.unwrap().check, "cell_tripped");
}

/// The box is not where the task says (1 cm off): the grippers close beside their
/// grasp frames and hold nothing; the squeeze finds no contact, the task is aborted
/// as a missed grasp naming the arm, and the arms open and back off. Nothing is
/// carried.
#[test]
fn a_missed_grasp_is_detected_and_the_task_aborted_safely() {
    let mut s = service();
    s.tasks.truncate(1);
    let mut cl = ClosedLoop::new(&s).unwrap();
    cl.world.object.pose.translation.vector.x += 0.01;
    let start = cl.world.object.pose;
    let mut lifted = 0.0_f64;
    run(&mut cl, 10.0, |cl| {
        lifted = lifted.max(cl.world.object.pose.translation.vector.z - start.translation.vector.z);
    });
    let m = cl.metrics(0.0);
    assert_eq!(m.tasks.len(), 1);
    let t = &m.tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Aborted, "{t:?}");
    let why = t.reason.as_ref().unwrap().to_string();
    assert!(why.starts_with("missed_grasp in grasp for arm"), "{why}");
    assert!(lifted < 1e-3, "the box was lifted {lifted:.2e} m");
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
    assert!(cl.world.engaged.iter().all(|&e| !e));
}

/// A place pose in mid-air is refused at submission, naming the gap to the table.
/// When the table is not where the cell believes (here, lower than its `[[supports]]`
/// say beyond x = 0.46 m), the lowering finds no support within its search: the task
/// is aborted naming the check, and the cell keeps holding the box there (not
/// dropped). A new task carries it on from where it is held, to the table.
#[test]
fn no_support_aborts_holding_the_box_and_a_new_task_carries_on() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    // The world's table steps down 10 cm beyond x = 0.46 m; the cell does not know.
    let mut world = s.clone();
    let mut low = world.supports[0].clone();
    world.supports[0].x = [0.0, 0.46];
    low.x = [0.46, 0.9];
    low.top -= 0.1;
    world.supports.push(low);
    cl.world = sim::world::World::new(&world);
    run(&mut cl, 0.2, |_| {});
    let r = cl.submit(TaskRequest::carry_to(pose(0.45, 0.0, 0.55, 0.0)));
    let refusal = r.refusal.expect("refused");
    assert_eq!(
        (refusal.check.as_str(), refusal.phase),
        ("no_support", Some(Phase::Place))
    );
    assert!(
        refusal.detail.contains("200.0 mm above the top of `table`"),
        "{}",
        refusal.detail
    );
    assert!(r.id.is_some(), "the refusal names the id it used up");
    // Turned 0.2 rad, not square at 0.65 m: there the UR5's first wrist link would
    // pass 9.7 mm from the box it holds (refused `collision`). Here the box lies
    // wholly over the lower table, as there.
    let r = cl.submit(TaskRequest::carry_to(pose(0.66, 0.0, 0.35, 0.2)));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    run(&mut cl, 16.0, |_| {});
    let t = cl.metrics(0.0).tasks.last().cloned().unwrap();
    assert_eq!(t.outcome, TaskOutcome::Aborted, "{t:?}");
    assert!(
        t.reason
            .as_ref()
            .is_some_and(|r| r.check == "no_support" && r.phase == Some(Phase::Place)),
        "{t:?}"
    );
    assert_eq!(cl.coordinator.phase(), Phase::Holding);
    assert_eq!(cl.coordinator.mode(), CellMode::Running);
    let z = cl.world.object.pose.translation.vector.z;
    assert!(z > 0.3, "the box fell to z = {z:.3}");
    assert!(cl.world.engaged.iter().all(|&e| e));
    let table = pose(0.30, 0.0, 0.35, 0.0);
    let r = cl.submit(TaskRequest::carry_to(table));
    assert_eq!(r.outcome, ReplyOutcome::Accepted);
    run(&mut cl, 14.0, |_| {});
    let t = cl.metrics(0.0).tasks.last().cloned().unwrap();
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    assert!(t.place_position_error_m.unwrap() < 1e-3, "{t:?}");
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
}

/// The first task of the service scenario alone, run until its carry is under way and
/// moving at speed (3 s into the carry: mid-way across).
fn mid_carry() -> ClosedLoop {
    let mut s = service();
    s.tasks.truncate(1);
    let mut cl = ClosedLoop::new(&s).unwrap();
    let mut carry_since = None;
    for k in 0..20_000 {
        cl.cycle(&mut NoObserver).unwrap();
        if cl.coordinator.phase() == Phase::Carry {
            let since = *carry_since.get_or_insert(k);
            if k - since >= 3000 {
                return cl;
            }
        }
    }
    panic!("no carry");
}

/// Cancel mid-carry: the box decelerates within the carry's limit and stops within
/// the braking distance 0.75 v²/a, held (neither dropped nor crushed, the squeeze
/// kept); the task is recorded cancelled and the cell holds the box where it stopped.
#[test]
fn cancel_mid_carry_stops_within_the_braking_distance_and_holds() {
    let mut cl = mid_carry();
    let v = cl.coordinator.reference().twist.fixed_rows::<3>(0).norm();
    assert!(v > 0.05, "not moving at speed: {v} m/s");
    let a = coop_protocol::task::MotionLimits::default().acceleration;
    let from = cl.world.object.pose.translation.vector;
    let r = cl.control(coordinator::task::Control::Cancel, None);
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    let (mut peak_force, mut lowest) = (0.0_f64, f64::INFINITY);
    run(&mut cl, 3.0, |cl| {
        let f = cl
            .world
            .grasp_wrench
            .iter()
            .map(|h| h.fixed_rows::<3>(0).norm());
        peak_force = peak_force.max(f.fold(0.0, f64::max));
        lowest = lowest.min(cl.world.object.pose.translation.vector.z);
    });
    let travelled = (cl.world.object.pose.translation.vector - from).norm();
    let bound = 0.75 * v * v / a;
    eprintln!(
        "cancel at {v:.3} m/s: stopped after {:.1} mm (braking distance {:.1} mm), peak grasp force {peak_force:.1} N",
        travelled * 1e3,
        bound * 1e3
    );
    assert!(
        travelled <= bound + 2e-3,
        "stopped after {travelled:.4} m, braking distance {bound:.4} m"
    );
    assert!(cl.world.object.velocity.norm() < 1e-3, "still moving");
    assert_eq!(cl.coordinator.phase(), Phase::Holding);
    let t = &cl.metrics(0.0).tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Cancelled, "{t:?}");
    assert!(cl.world.engaged.iter().all(|&e| e), "dropped");
    assert!(lowest > 0.38, "the box sank to z = {lowest:.3}");
    assert!(
        peak_force < common::CRUSHED_N,
        "a grasp force reached {peak_force:.1} N"
    );
    let errs = cl.coordinator.internal_force_errors();
    assert!(errs.iter().all(|&e| e < 1.0), "squeeze lost: {errs:?}");
}

/// Pause mid-carry, then resume: the box brakes, waits, and goes on to finish the
/// task; the commands do not jump at the resume (bumpless) and the box is placed as
/// well as without the pause.
#[test]
fn a_paused_carry_resumes_bumplessly_and_finishes() {
    let mut cl = mid_carry();
    let pause = coordinator::task::Control::Pause;
    assert_eq!(cl.control(pause, None).outcome, ReplyOutcome::Accepted);
    run(&mut cl, 2.0, |_| {});
    assert!(cl.coordinator.task_progress().unwrap().paused);
    assert_eq!(cl.coordinator.phase(), Phase::Carry);
    let held = cl.world.object.pose.translation.vector;
    run(&mut cl, 0.5, |_| {});
    let drift = (cl.world.object.pose.translation.vector - held).norm();
    assert!(drift < 1e-4, "moved {drift:.2e} m while paused");
    let again = cl.control(pause, None);
    assert_eq!(again.refusal.unwrap().check, "already_paused");
    let resume = coordinator::task::Control::Resume;
    assert_eq!(cl.control(resume, None).outcome, ReplyOutcome::Accepted);
    let mut last: Option<Vec<[f64; 6]>> = None;
    let mut jump = 0.0_f64;
    let mut k = 0;
    run(&mut cl, 12.0, |cl| {
        let d: Vec<[f64; 6]> = cl.coordinator.commands().iter().map(|c| c.d).collect();
        if k < 200
            && let Some(l) = &last
        {
            for (a, b) in l.iter().zip(&d) {
                let step = (0..3).map(|j| (a[j] - b[j]).abs()).fold(0.0, f64::max);
                jump = jump.max(step);
            }
        }
        last = Some(d);
        k += 1;
    });
    eprintln!("resume: largest one-cycle change of a command force {jump:.3} N");
    assert!(
        jump < 2.0,
        "a command force jumped {jump:.2} N in one cycle at the resume"
    );
    let t = &cl.metrics(0.0).tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    assert!(t.place_position_error_m.unwrap() < 1e-3, "{t:?}");
}

/// The coordinator dies mid-carry (both links cut for 0.2 s: the agents' commands
/// expire, they hold the box in their safe mode), and a new coordinator takes over
/// from its predecessor's snapshot: it reports the interrupted task aborted, holds
/// the box together where the arms have it (idle-holding), and a new task carries it
/// from the measured pose to the table.
#[test]
fn a_restarted_coordinator_reports_the_task_aborted_holds_the_box_and_takes_a_new_task() {
    let mut s = service();
    s.tasks.truncate(1);
    let (kill, gap) = (7.0, 0.2);
    for arm in 0..2 {
        s.network.outages.push(sim::scenario::OutageToml {
            arm,
            at: kill,
            duration: gap,
        });
    }
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, kill, |_| {});
    assert_eq!(cl.coordinator.phase(), Phase::Carry);
    let saved = cl.coordinator.task_snapshot().unwrap();
    assert!(
        saved
            .running
            .is_some_and(|r| r.holding && r.phase == Phase::Carry),
        "{saved:?}"
    );
    let mut lowest = f64::INFINITY;
    run(&mut cl, gap, |cl| {
        lowest = lowest.min(cl.world.object.pose.translation.vector.z)
    });
    assert!(
        cl.agents
            .iter()
            .all(|a| a.mode() == coop_protocol::AgentMode::Safe)
    );
    // The successor: a new core from the same configuration, told what its
    // predecessor left; the agents see the old token go and a new one come (the
    // simulated loop has no tokens: told here as the Zenoh shell would).
    let now = cl.time_ns();
    let mut next = coordinator::CoordinatorCore::new(
        s.coordinator_config(),
        s.trajectory.clone(),
        s.internal.clone(),
    )
    .unwrap();
    let recovered = coordinator::CoordinatorInput::Recovered {
        snapshot: saved.clone(),
    };
    next.handle(now, &recovered);
    cl.coordinator = next;
    for a in &mut cl.agents {
        for alive in [true, false, true] {
            a.handle(now, arm_agent::AgentInput::CoordinatorLiveliness(alive));
        }
    }
    let held = cl.world.object.pose.translation.vector;
    run(&mut cl, 2.0, |cl| {
        lowest = lowest.min(cl.world.object.pose.translation.vector.z)
    });
    let t = &cl.coordinator.tasks_ended()[0];
    assert_eq!((t.id, t.outcome), (1, TaskOutcome::Aborted), "{t:?}");
    assert_eq!(t.reason.as_ref().unwrap().check, "coordinator_restarted");
    assert_eq!(cl.coordinator.phase(), Phase::Holding);
    assert_eq!(cl.coordinator.mode(), CellMode::Running);
    let moved = (cl.world.object.pose.translation.vector - held).norm();
    assert!(
        moved < 3e-3,
        "the held box moved {moved:.2e} m after the takeover"
    );
    assert!(
        lowest > 0.39,
        "the box sank to z = {lowest:.3} during the gap"
    );
    assert!(cl.world.engaged.iter().all(|&e| e), "dropped");
    // A new task, from where the box is held, to the table.
    let r = cl.submit(TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0)));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    assert_eq!(r.id, Some(2), "ids continue after the predecessor's");
    run(&mut cl, 10.0, |_| {});
    let t = cl.coordinator.tasks_ended().back().unwrap().clone();
    assert_eq!((t.id, t.outcome), (2, TaskOutcome::Done), "{t:?}");
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
}

/// A carry with waypoint times: the object reaches its carry pose when the task says
/// (6 s after the lift, slower than the limits would), and times the limits cannot
/// meet are refused naming the waypoint.
#[test]
fn a_timed_carry_keeps_its_times_and_too_short_times_are_refused() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.1, |_| {});
    let mut hurried = TaskRequest::carry_to(pose(0.60, 0.0, 0.35, 0.0));
    hurried.times = vec![0.5];
    let r = cl.submit(hurried);
    let why = r.refusal.unwrap();
    assert_eq!(
        (why.check.as_str(), why.waypoint),
        ("too_fast", Some(0)),
        "{why}"
    );
    let mut timed = TaskRequest::carry_to(pose(0.60, 0.0, 0.35, 0.0));
    timed.times = vec![6.0];
    assert_eq!(cl.submit(timed).outcome, ReplyOutcome::Accepted);
    let (mut carry_start, mut carry_end) = (None, None);
    run(&mut cl, 20.0, |cl| {
        let t = cl.time_ns() as f64 * 1e-9;
        match cl.coordinator.phase() {
            Phase::Carry => {
                carry_start.get_or_insert(t);
            }
            Phase::Place => {
                carry_end.get_or_insert(t);
            }
            _ => {}
        }
    });
    let carry = carry_end.unwrap() - carry_start.unwrap();
    // The lift (0.05 m within the limits: about 0.9 s), 6 s, and the settling (0.3 s).
    assert!((carry - 7.2).abs() < 0.3, "the carry lasted {carry:.2} s");
    let t = &cl.metrics(0.0).tasks[1];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
}

/// A squeeze schedule along the carry: 20 N, then from 1.5 s into the carry a 0.5 s
/// ramp to 35 N. The desired internal force follows it, the measured one follows the
/// desired within 1 N, and 35 N is kept through the place; the task ends done.
#[test]
fn the_squeeze_follows_its_schedule_during_the_carry() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.1, |_| {});
    let mut task = TaskRequest::carry_to(pose(0.60, 0.0, 0.35, 0.0));
    task.squeeze_changes = vec![coop_protocol::task::SqueezeChange {
        at: 1.5,
        ramp: 0.5,
        squeeze: vec![[0.0, -35.0, 0.0, 0.0, 0.0, 0.0]],
    }];
    assert_eq!(cl.submit(task).outcome, ReplyOutcome::Accepted);
    let (mut before, mut after, mut placing, mut worst) = (None, None, None, 0.0_f64);
    let mut carry_t = 0.0;
    run(&mut cl, 15.0, |cl| {
        let c = &cl.coordinator;
        let desired = -c.reference().internal[0][1];
        match c.phase() {
            Phase::Carry => {
                carry_t += 1e-3;
                worst = worst.max(c.internal_force_errors()[0]);
                if (1.0..1.4).contains(&carry_t) {
                    before = Some(desired);
                }
                if carry_t > 2.2 {
                    after = Some(desired);
                }
            }
            Phase::Place => placing = Some(desired),
            _ => {}
        }
    });
    assert!((before.unwrap() - 20.0).abs() < 1e-9, "{before:?}");
    assert!((after.unwrap() - 35.0).abs() < 1e-9, "{after:?}");
    assert!((placing.unwrap() - 35.0).abs() < 1e-9, "{placing:?}");
    assert!(
        worst < 1.0,
        "the internal force left its schedule by {worst:.2} N"
    );
    let t = &cl.metrics(0.0).tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
}

/// The 7-joint arm turning the box in place (0.1 rad, and 0.3 rad with a 0.1 m move)
/// was refused `too_fast` (joint 0 at 2.75 rad/s of 2.62): the minimum-norm joint
/// speeds the turn asks at the task's 0.5 rad/s are well within the FR3's, and a leg
/// the joints cannot follow is timed slower instead of refused. Both are done, and
/// no joint of the world's arms ever turns faster than its limit.
#[test]
fn the_fr3_cell_turns_the_box_in_place() {
    let mut s = common::scenario("two-fr3-service");
    s.tasks.clear();
    let limits: Vec<Vec<f64>> = s
        .arms
        .iter()
        .map(|a| a.model.joints.iter().map(|j| j.limits.velocity).collect())
        .collect();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.2, |_| {});
    let mut fastest = 0.0_f64;
    for (x, yaw) in [(0.45, 0.1), (0.55, 0.3)] {
        let r = cl.submit(TaskRequest::carry_to(pose(x, 0.0, 0.70, yaw)));
        assert_eq!(r.outcome, ReplyOutcome::Accepted, "{x}, {yaw}: {r:?}");
        run(&mut cl, 20.0, |c| {
            for (a, l) in c.world.arms.iter().zip(&limits) {
                for (v, lim) in a.qd.iter().zip(l) {
                    fastest = fastest.max(v.abs() / lim);
                }
            }
        });
    }
    let tasks = cl.metrics(0.0).tasks;
    assert_eq!(tasks.len(), 2, "{tasks:?}");
    for t in &tasks {
        assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
        assert!(t.place_position_error_m.unwrap() < 1e-3, "{t:?}");
    }
    println!("fastest joint: {fastest:.3} of its limit");
    assert!(
        fastest < 1.0,
        "a joint turned at {:.2} of its limit",
        fastest
    );
}

/// A run that stops while a task runs and another waits lists both in
/// `interrupted_tasks` (metrics.json), by id.
#[test]
fn tasks_running_or_queued_when_the_run_stops_are_listed() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.2, |_| {});
    let a = cl.submit(TaskRequest::carry_to(pose(0.6, 0.0, 0.35, 0.0)));
    let b = cl.submit(TaskRequest::carry_to(pose(0.3, 0.0, 0.35, 0.0)));
    run(&mut cl, 2.0, |_| {});
    let m = cl.metrics(0.0);
    assert!(m.tasks.is_empty(), "{:?}", m.tasks);
    assert_eq!(m.interrupted_tasks, vec![a.id.unwrap(), b.id.unwrap()]);
    let json = serde_json::to_value(&m).unwrap();
    assert_eq!(json["interrupted_tasks"], serde_json::json!([a.id, b.id]));
}

/// The refusals docs/tasks.md shows are the cell's, word for word where it quotes
/// them: reachability is checked before anything else along the path (a target 3 m
/// away is `unreachable`, not the first singular point on the way; so is 0.95 m up),
/// a place pose in mid-air is `no_support`, and 60 kg is too heavy for the UR5s'
/// shoulders.
#[test]
fn the_refusals_the_docs_show_are_the_cells() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.2, |_| {});
    let why = |cl: &mut ClosedLoop, r: TaskRequest| cl.submit(r).refusal.expect("refused");
    let far = why(&mut cl, TaskRequest::carry_to(pose(3.3, 0.0, 0.35, 0.0)));
    assert_eq!(far.check, "unreachable", "{far}");
    let high = why(&mut cl, TaskRequest::carry_to(pose(0.3, 0.0, 0.9, 0.0)));
    assert!(
        high.to_string().starts_with(
            "unreachable in carry at waypoint 0 for arm 0: no joint solution puts the tool at (0.300, -0.200, 0.950)"
        ),
        "{high}"
    );
    let air = why(&mut cl, TaskRequest::carry_to(pose(0.45, 0.0, 0.55, 0.0)));
    assert_eq!(
        air.to_string(),
        "no_support in place at waypoint 0: the place pose does not put the object on a support: its corner at (0.300, -0.200, 0.450) is 200.0 mm above the top of `table` (z = 0.250)"
    );
    let mut heavy = TaskRequest::carry_to(pose(0.6, 0.0, 0.35, 0.0));
    heavy.mass = Some(60.0);
    let heavy = why(&mut cl, heavy);
    assert_eq!(
        heavy.to_string(),
        "torque in carry for arm 0: holding 60 kg, joint 1 needs 210.0 N·m, above 80 % of its 150 N·m"
    );
}

/// A task carried on from the hold counts only the phases it runs: its first
/// `time_left` is the time it then takes (within the lowering's search, which may end
/// early), and its `fraction` reaches 1 as it ends (it reported 11.9 s for 7.0 s of
/// work and ended at 0.59).
#[test]
fn progress_counts_only_the_phases_a_task_runs() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.2, |_| {});
    let mut hold = TaskRequest::carry_to(pose(0.45, 0.0, 0.35, 0.0));
    hold.place = false;
    assert_eq!(cl.submit(hold).outcome, ReplyOutcome::Accepted);
    run(&mut cl, 14.0, |_| {});
    assert_eq!(cl.coordinator.phase(), Phase::Holding);
    let r = cl.submit(TaskRequest::carry_to(pose(0.6, 0.0, 0.35, 0.3)));
    let id = r.id.unwrap();
    let (mut first, mut last, mut took) = (None, 0.0_f64, 0.0);
    for _ in 0..20_000 {
        cl.cycle(&mut NoObserver).unwrap();
        match cl.coordinator.task_progress() {
            Some(p) if p.id == id => {
                first.get_or_insert(p.time_left);
                last = p.fraction;
                took += 1e-3;
            }
            _ if first.is_some() => break,
            _ => {}
        }
    }
    let first = first.expect("the task ran");
    let tasks = cl.metrics(0.0).tasks;
    assert_eq!(
        tasks.last().unwrap().outcome,
        TaskOutcome::Done,
        "{tasks:?}"
    );
    assert!(
        (first - took).abs() < 0.1 * took,
        "it said {first:.2} s left and took {took:.2} s"
    );
    assert!(last > 0.95, "it ended at fraction {last:.2}");
}

/// The trace behind report.png runs on the run's time through both tasks of the
/// shipped service: its times increase, it covers the whole run (idle, approach,
/// carry, place, release), and it names both tasks.
#[test]
fn the_report_trace_runs_on_the_runs_time_through_both_tasks() {
    let s = service();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, s.duration, |_| {});
    let trace = &cl.recorder.trace;
    assert!(
        trace.windows(2).all(|w| w[1].t > w[0].t),
        "the trace's times go back"
    );
    assert!(trace[0].t < 0.01 && trace.last().unwrap().t > s.duration - 0.01);
    let mut tasks: Vec<u64> = trace.iter().filter_map(|x| x.task).collect();
    tasks.dedup();
    assert_eq!(tasks, [1, 2]);
    for phase in [
        Phase::Idle,
        Phase::Approach,
        Phase::Carry,
        Phase::Place,
        Phase::Release,
    ] {
        assert!(
            trace.iter().any(|x| x.phase == phase),
            "no {phase:?} in the trace"
        );
    }
    // The errors are defined exactly while the box is carried together.
    assert!(
        trace
            .iter()
            .all(|x| x.carried == x.position_error[0].is_finite())
    );
}
