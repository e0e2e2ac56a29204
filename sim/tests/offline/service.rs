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
    let r = cl.coordinator.submit_task(0, TaskRequest::carry_to(goal));
    assert_eq!(r.outcome, ReplyOutcome::Refused);
    assert_eq!(r.refusal.unwrap().check, "cell_starting");
    let mut cl = ClosedLoop::new(&no_tasks).unwrap();
    run(&mut cl, 0.1, |_| {});
    let mut bad = TaskRequest::carry_to(goal);
    bad.carry[0].position[0] = f64::NAN;
    let r = cl.coordinator.submit_task(cl.time_ns(), bad);
    let why = r.refusal.unwrap();
    assert_eq!(why.check, "malformed", "{why}");
    let mut bad = TaskRequest::carry_to(goal);
    bad.squeeze = vec![[0.0; 6]; 3];
    assert_eq!(
        cl.coordinator
            .submit_task(cl.time_ns(), bad)
            .refusal
            .unwrap()
            .check,
        "malformed"
    );
    let mut bad = TaskRequest::carry_to(goal);
    bad.version = 99;
    assert_eq!(
        cl.coordinator
            .submit_task(cl.time_ns(), bad)
            .refusal
            .unwrap()
            .check,
        "malformed"
    );
    for n in 0..8 {
        let r = cl
            .coordinator
            .submit_task(cl.time_ns(), TaskRequest::carry_to(goal));
        assert_eq!(r.outcome, ReplyOutcome::Accepted, "task {n}");
        assert_eq!(r.queue_position, n);
    }
    let r = cl
        .coordinator
        .submit_task(cl.time_ns(), TaskRequest::carry_to(goal));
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
    let r = scripted
        .coordinator
        .submit_task(scripted.time_ns(), TaskRequest::carry_to(goal));
    assert_eq!(r.refusal.unwrap().check, "not_a_service");
}

/// A refused task moves nothing: the arms keep holding where they are.
#[test]
fn a_refused_task_moves_nothing() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.3, |_| {});
    let tips: Vec<_> = (0..2)
        .map(|i| *cl.world.arm_dynamics(i).tip_pose())
        .collect();
    let mut bad = TaskRequest::carry_to(pose(0.5, 0.0, 0.35, 0.0));
    bad.lift = -1.0;
    let r = cl.coordinator.submit_task(cl.time_ns(), bad);
    assert_eq!(r.outcome, ReplyOutcome::Refused);
    run(&mut cl, 1.0, |_| {});
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
    for (i, t) in tips.iter().enumerate() {
        let now = cl.world.arm_dynamics(i).tip_pose();
        let moved = (now.translation.vector - t.translation.vector).norm();
        assert!(moved < 1e-4, "arm {i} moved {moved:.2e} m");
    }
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
    let why = t.reason.as_deref().unwrap();
    assert!(why.starts_with("missed_grasp in grasp for arm"), "{why}");
    assert!(lifted < 1e-3, "the box was lifted {lifted:.2e} m");
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
    assert!(cl.world.engaged.iter().all(|&e| !e));
}

/// A place pose in mid-air: the lowering finds no support within its search, the task
/// is aborted naming the check, and the cell keeps holding the box there (not
/// dropped). A new task carries it on from where it is held, to the table.
#[test]
fn no_support_aborts_holding_the_box_and_a_new_task_carries_on() {
    let mut s = service();
    s.tasks.clear();
    let mut cl = ClosedLoop::new(&s).unwrap();
    run(&mut cl, 0.2, |_| {});
    let high = pose(0.45, 0.0, 0.55, 0.0);
    let r = cl
        .coordinator
        .submit_task(cl.time_ns(), TaskRequest::carry_to(high));
    assert_eq!(r.outcome, ReplyOutcome::Accepted);
    run(&mut cl, 16.0, |_| {});
    let t = &cl.metrics(0.0).tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Aborted, "{t:?}");
    assert!(
        t.reason
            .as_deref()
            .unwrap()
            .starts_with("no_support in place"),
        "{t:?}"
    );
    assert_eq!(cl.coordinator.phase(), Phase::Holding);
    assert_eq!(cl.coordinator.mode(), CellMode::Running);
    let z = cl.world.object.pose.translation.vector.z;
    assert!(z > 0.5, "the box fell to z = {z:.3}");
    assert!(cl.world.engaged.iter().all(|&e| e));
    let table = pose(0.40, 0.0, 0.35, 0.2);
    let r = cl
        .coordinator
        .submit_task(cl.time_ns(), TaskRequest::carry_to(table));
    assert_eq!(r.outcome, ReplyOutcome::Accepted);
    run(&mut cl, 14.0, |_| {});
    let t = &cl.metrics(0.0).tasks[1];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    assert!(t.place_position_error_m.unwrap() < 1e-3, "{t:?}");
    assert_eq!(cl.coordinator.phase(), Phase::Idle);
}
