//! Calibrations as service tasks (`docs/calibration.md`): two-arm-uncalibrated
//! runs `calibrate wrist`, picks the box and holds it, `calibrate bases`,
//! `calibrate payload`, then its two carries — and `metrics.json`'s `calibration`
//! says how each estimate compares with the world's truth. Several seeds: the
//! sensor's noise and drift, the encoders' quantisation differ from run to run.
//! Also what a calibration refuses before anything moves: a wrist set that cannot
//! separate its unknowns, a procedure started with the object in the wrong state,
//! poses given by the request, a pause.

use coop_protocol::calibration::{Calibrate, CalibrationReport, Procedure};
use coop_protocol::task::{TaskOutcome, TaskRequest};
use coordinator::task::ValidationInput;
use sim::NoObserver;

use crate::common::scenario;

/// The goals: bias ≤ 0.1 N and ≤ 0.01 N·m, tool mass within 1 %, centre of
/// mass within 2 mm; bases within 0.5 mm and 1 mrad; payload mass within 1 %,
/// centre of mass within 5 mm, principal inertias within 10 %.
#[test]
fn the_uncalibrated_cell_calibrates_wrists_bases_and_payload_as_tasks_then_carries() {
    for seed in [1, 2, 3] {
        let mut s = scenario("two-arm-uncalibrated");
        s.seed = seed;
        let m = sim::run(&s, &mut NoObserver).unwrap().1;
        assert!(m.trip.is_none(), "seed {seed}: {:?}", m.trip);
        assert_eq!(m.tasks.len(), 6, "seed {seed}: {:?}", m.tasks);
        assert!(
            m.tasks.iter().all(|t| t.outcome == TaskOutcome::Done),
            "seed {seed}: {:?}",
            m.tasks
        );
        let c = m.calibration.expect("the calibrations are reported");
        println!("seed {seed}: {}", serde_json::to_string(&c).unwrap());
        assert_eq!(c.wrist.len(), 2, "both wrists");
        for w in &c.wrist {
            assert!(w.bias_force_error_n <= 0.1, "seed {seed}: {w:?}");
            assert!(w.bias_moment_error_nm <= 0.01, "seed {seed}: {w:?}");
            assert!(w.tool_mass_error_rel <= 0.01, "seed {seed}: {w:?}");
            assert!(w.tool_com_error_m <= 0.002, "seed {seed}: {w:?}");
        }
        assert_eq!(c.bases.len(), 1, "arm 1 relative to arm 0");
        for b in &c.bases {
            assert!(b.position_error_m <= 5e-4, "seed {seed}: {b:?}");
            assert!(b.rotation_error_rad <= 1e-3, "seed {seed}: {b:?}");
        }
        let p = c.payload.expect("the payload");
        assert!(p.mass_error_rel <= 0.01, "seed {seed}: {p:?}");
        assert!(p.com_error_m <= 0.005, "seed {seed}: {p:?}");
        assert!(p.inertia_error_rel <= 0.10, "seed {seed}: {p:?}");
    }
}

/// The calibration request as the validator gets it, from the scenario's start.
fn check(
    s: &sim::Scenario,
    procedure: Procedure,
    holding: bool,
) -> Result<coordinator::task::Validated, coop_protocol::task::Refusal> {
    let mut v = s.task_validator().unwrap();
    let q = s.arms.iter().map(|a| a.q_start.clone()).collect();
    let mut pick = s.object_pose;
    if holding {
        pick.translation.vector.z += 0.05;
    }
    let input = ValidationInput::new(pick, q, holding);
    v.check(TaskRequest::calibration(procedure, Vec::new()), input)
}

/// Wrist joints limited to ±0.05 rad cannot turn the tool far enough: the pose set
/// is refused before anything moves, naming the arm and why, after every smaller
/// and mirrored set was tried.
#[test]
fn a_wrist_that_cannot_turn_is_refused_naming_the_arm_before_anything_moves() {
    let mut s = scenario("two-arm-uncalibrated");
    for j in &mut s.arms[1].model.joints[3..] {
        j.limits.lower = -0.05;
        j.limits.upper = 0.05;
    }
    // The start must lie within the limits the validator sees.
    for q in &mut s.arms[1].q_start[3..] {
        *q = 0.0;
    }
    let e = check(&s, Procedure::Wrist, false).unwrap_err();
    assert_eq!(e.check, "calibration_poses", "{e}");
    assert_eq!(e.arm, Some(1), "{e}");
    assert!(
        e.detail.contains("cannot separate") && e.detail.contains("down to 50 %"),
        "{e}"
    );
}

/// Each procedure needs the object where it weighs what it measures: the wrist with
/// the tools free, the bases and the payload with the object held.
#[test]
fn a_calibration_in_the_wrong_state_of_the_object_is_refused_saying_what_to_do() {
    let s = scenario("two-arm-uncalibrated");
    let e = check(&s, Procedure::Bases, false).unwrap_err();
    assert_eq!(e.check, "not_holding", "{e}");
    assert!(e.detail.contains("grasp it first"), "{e}");
    let e = check(&s, Procedure::Payload, false).unwrap_err();
    assert_eq!(e.check, "not_holding", "{e}");
    let e = check(&s, Procedure::Wrist, true).unwrap_err();
    assert_eq!(e.check, "holding", "{e}");
    assert!(e.detail.contains("put the object down"), "{e}");
}

/// The cell chooses a calibration's poses: a request that names some, or times,
/// is malformed, and so is one naming an arm the cell lacks.
#[test]
fn a_calibration_that_names_poses_or_a_missing_arm_is_malformed_naming_the_field() {
    let s = scenario("two-arm-uncalibrated");
    let mut v = s.task_validator().unwrap();
    let q: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q_start.clone()).collect();
    let input = || ValidationInput::new(s.object_pose, q.clone(), false);
    let mut r = TaskRequest::calibration(Procedure::Wrist, Vec::new());
    r.carry = vec![coop_protocol::Pose::from_isometry(&s.object_pose)];
    let e = v.check(r, input()).unwrap_err();
    assert!(
        e.check == "malformed" && e.detail.contains("`carry`"),
        "{e}"
    );
    let mut r = TaskRequest::calibration(Procedure::Wrist, Vec::new());
    r.calibrate = Some(Calibrate {
        procedure: Procedure::Wrist,
        arms: vec![2],
    });
    let e = v.check(r, input()).unwrap_err();
    assert!(e.detail.contains("calibrate.arms[0]"), "{e}");
}

/// A wrist calibration checked from the shipped cell's start visits eight poses per
/// arm and comes back to where it started.
#[test]
fn a_wrist_calibration_visits_eight_poses_and_ends_where_it_started() {
    let s = scenario("two-arm-uncalibrated");
    let v = check(&s, Procedure::Wrist, false).unwrap();
    assert_eq!(v.stops().len(), 8);
    assert!(
        v.stops().iter().all(|stop| stop.len() == 2),
        "every arm's pose at each stop"
    );
    for (end, start) in v.end_q().iter().zip(&s.arms) {
        let off = end
            .iter()
            .zip(&start.q_start)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-6, "{off} rad from the start");
    }
}

/// A wrist calibration's legs are timed by the arms' own limits, and slowed where a
/// joint would pass its speed fraction (the rates the runtime guard computes, J⁺ of
/// each leg's direction): slow joints slow the legs, the shipped UR5s do not.
#[test]
fn a_wrist_calibrations_legs_are_slowed_to_its_joints_speed_limits() {
    let s = scenario("two-arm-uncalibrated");
    let v = check(&s, Procedure::Wrist, false).unwrap();
    assert!(v.slowdown().iter().all(|&k| k == 1.0), "{:?}", v.slowdown());
    let mut slow = s.clone();
    for j in &mut slow.arms[0].model.joints {
        j.limits.velocity = 0.1;
    }
    let v = check(&slow, Procedure::Wrist, false).unwrap();
    assert_eq!(v.slowdown().len(), 9, "eight poses and the way back");
    assert!(v.slowdown().iter().any(|&k| k > 2.0), "{:?}", v.slowdown());
}

/// What a payload calibration measures is believed at once: the tasks submitted
/// after it are validated with the measured mass (the world's box weighs 20 % more
/// than the scenario's 5 kg), and the status says the payload is measured.
#[test]
fn a_payload_calibration_is_believed_by_the_tasks_after_it() {
    let s = scenario("two-arm-uncalibrated");
    let mut cl = sim::ClosedLoop::new(&s).unwrap();
    let carry = TaskRequest::carry_to(coop_protocol::Pose::from_isometry(&s.object_pose));
    let before = cl.coordinator.validation_input(&carry);
    assert_eq!(before.map(|i| i.payload).ok().flatten(), None);
    // Wrist, pick, bases, payload: within 100 s.
    let payload = loop {
        cl.cycle(&mut NoObserver).unwrap();
        let found = cl.reports.iter().find_map(|r| match r {
            CalibrationReport::Payload(p) => Some(p.mass),
            _ => None,
        });
        if let Some(m) = found {
            break m;
        }
        let t = cl.time_ns() as f64 * 1e-9;
        assert!(t < 100.0, "no payload calibration by {t} s");
    };
    let truth = cl.world.object.mass;
    assert!((truth - 6.0).abs() < 1e-9, "{truth}");
    let input = cl.coordinator.validation_input(&carry).unwrap();
    assert_eq!(input.payload, Some(payload));
    assert!(
        (payload - truth).abs() < 0.01 * truth,
        "{payload} kg, truly {truth}"
    );
    let status = cl.coordinator.status(0);
    assert!(
        status.calibration.as_ref().is_some_and(|c| c.payload),
        "{status:?}"
    );
}

/// A request without its own mass is checked with the payload the validation input
/// carries: 60 kg is more than the arms hold at the pick, 6 kg is not.
#[test]
fn the_validator_checks_a_task_with_the_measured_payload() {
    let s = scenario("two-arm-pick-place");
    let q: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q_start.clone()).collect();
    let to = nalgebra::Isometry3::translation(0.45, 0.0, 0.35);
    let carry = TaskRequest::carry_to(coop_protocol::Pose::from_isometry(&to));
    let mut v = s.task_validator().unwrap();
    let mut input = ValidationInput::new(s.object_pose, q, false);
    input.payload = Some(6.0);
    assert!(v.check(carry.clone(), input.clone()).is_ok());
    input.payload = Some(60.0);
    let why = v.check(carry.clone(), input.clone()).unwrap_err();
    assert_eq!(why.check, "torque", "{why}");
    assert!(why.detail.contains("holding 60 kg"), "{why}");
    // The measured mass stood for that check only.
    input.payload = None;
    assert!(v.check(carry, input).is_ok());
}

/// When (s, simulated) task `id` of a run of `s` has calibrated for `after` s.
fn phase_time(s: &sim::Scenario, id: u64, after: f64) -> f64 {
    let mut cl = sim::ClosedLoop::new(s).unwrap();
    let mut since = None;
    loop {
        cl.cycle(&mut NoObserver).unwrap();
        let t = cl.time_ns() as f64 * 1e-9;
        let calibrating = cl.coordinator.phase() == coop_protocol::task::Phase::Calibrate
            && cl.coordinator.task_progress().is_some_and(|p| p.id == id);
        match (calibrating, since) {
            (true, None) => since = Some(t),
            (true, Some(t0)) if t - t0 >= after => return t,
            _ => {}
        }
        assert!(t < s.duration, "task {id} never calibrated for {after} s");
    }
}

/// When (s, simulated) the arms of a run of `s`, having moved after `after` s, have
/// been still (every joint under 1 mrad/s) for `still` s.
fn still_time(s: &sim::Scenario, after: f64, still: f64) -> f64 {
    let mut cl = sim::ClosedLoop::new(s).unwrap();
    let (mut moved, mut since) = (false, None);
    loop {
        cl.cycle(&mut NoObserver).unwrap();
        let t = cl.time_ns() as f64 * 1e-9;
        if t < after {
            continue;
        }
        let fastest = cl
            .world
            .arms
            .iter()
            .flat_map(|a| a.qd.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        moved |= fastest > 0.01;
        match (moved && fastest < 1e-3, since) {
            (true, None) => since = Some(t),
            (true, Some(t0)) if t - t0 >= still => return t,
            (false, _) => since = None,
            _ => {}
        }
        assert!(t < s.duration, "the arms never rested after {after} s");
    }
}

/// A hold during a calibration at rest voids only the pose it fell in: a 30 ms
/// outage of arm 1's link in the middle of `calibrate wrist` holds the cell, and the
/// calibration still ends `done`, from the poses it kept, within its goals. A hold
/// during the payload's excitation breaks the motion it measures: that one ends
/// `aborted` (`calibration_interrupted`) and says why.
#[test]
fn a_hold_voids_a_pose_at_rest_but_aborts_the_payloads_excitation() {
    use coop_scenario::OutageToml;
    let mut s = scenario("two-arm-uncalibrated");
    s.tasks.truncate(1);
    s.duration = 70.0;
    // Holds in a move (nothing gathered to void) and in a pose's measuring (the
    // arms still for 0.75 s: its settling is 0.5 s, its measuring the next 0.5 s).
    let moving = phase_time(&s, 1, 20.0);
    let measuring = still_time(&s, moving, 0.75);
    let mut kept = Vec::new();
    for at in [moving, measuring] {
        let mut s = s.clone();
        s.network.outages.push(OutageToml {
            arm: 1,
            at,
            duration: 0.03,
        });
        let mut cl = sim::ClosedLoop::new(&s).unwrap();
        for _ in 0..s.cycles() {
            cl.cycle(&mut NoObserver).unwrap();
        }
        let m = cl.metrics(0.0);
        assert!(cl.coordinator.holds() >= 1, "the outage held the cell");
        assert_eq!(m.tasks.len(), 1);
        assert_eq!(m.tasks[0].outcome, TaskOutcome::Done, "{:?}", m.tasks[0]);
        let Some(CalibrationReport::Wrist(arms)) = cl.reports.first() else {
            panic!("{:?}", cl.reports);
        };
        let poses: Vec<u32> = arms.iter().map(|a| a.poses).collect();
        println!("held at {at:.3} s; poses kept {poses:?}");
        for w in &m.calibration.expect("judged").wrist {
            assert!(
                w.bias_force_error_n <= 0.1 && w.tool_mass_error_rel <= 0.01,
                "{w:?}"
            );
        }
        kept.push(poses);
    }
    assert_eq!(
        kept[0],
        [8, 8],
        "a hold away from a pose's measuring voids nothing"
    );
    assert_eq!(
        kept[1],
        [7, 7],
        "a hold in a pose's measuring voids that pose"
    );

    // Pick, hold, payload: the outage one second into the excitation.
    let mut s = scenario("two-arm-uncalibrated");
    s.tasks.retain(|t| {
        t.request
            .calibrate
            .as_ref()
            .is_none_or(|c| c.procedure == Procedure::Payload)
    });
    s.tasks.truncate(2);
    assert!(!s.tasks[0].request.place, "the pick holds the box");
    s.duration = 40.0;
    let at = phase_time(&s, 2, 1.0);
    s.network.outages.push(OutageToml {
        arm: 0,
        at,
        duration: 0.03,
    });
    let m = sim::run(&s, &mut NoObserver).unwrap().1;
    let t = m
        .tasks
        .iter()
        .find(|t| t.id == 2)
        .expect("the payload task");
    assert_eq!(t.outcome, TaskOutcome::Aborted, "{t:?}");
    let r = t.reason.as_ref().unwrap();
    assert!(
        r.check == "calibration_interrupted" && r.detail.contains("excitation"),
        "{r:?}"
    );
}
