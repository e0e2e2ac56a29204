//! The coordinator's timing rules, without synchronised clocks: round trip and state
//! age from echoed timestamps, extrapolation of aged states, a hold when an arm goes
//! stale or loses its liveliness token, and a bumpless resync.

mod common;

use common::{Feed, arm_state, tick, two_arm_config};
use coop_protocol::{AgentMode, ArmState, CommandEcho, CommandMode};
use coordinator::{
    CellMode, CoordinatorCore, InternalChange, InternalSchedule, TimingConfig, Trajectory, Waypoint,
};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

const MS: u64 = 1_000_000;

fn state(arm: u16, seq: u64, sample: u64, y: f64, twist_x: f64) -> ArmState {
    let side = if arm == 0 { -1.0 } else { 1.0 };
    arm_state(
        arm,
        seq,
        sample,
        y,
        twist_x,
        [0.0; 6],
        [0.0, 10.0 * side, 0.0, 0.0, 0.0, 0.0],
    )
}

fn core() -> CoordinatorCore {
    let config = two_arm_config();
    let p = Vector3::new(0.0, 0.0, 0.3);
    let q = UnitQuaternion::identity();
    let trajectory = Trajectory::new(
        vec![
            Waypoint {
                time: 0.0,
                position: p,
                orientation: q,
            },
            Waypoint {
                time: 1.0,
                position: p + Vector3::new(0.1, 0.0, 0.0),
                orientation: q,
            },
        ],
        coordinator::Timing::MinimumJerk,
    )
    .unwrap();
    let squeeze = InternalSchedule::new(
        1,
        vec![InternalChange {
            time: 0.0,
            ramp: 0.0,
            pair: None,
            wrench: Vector6::new(0.0, -20.0, 0.0, 0.0, 0.0, 0.0),
        }],
    )
    .unwrap();
    CoordinatorCore::new(config, trajectory, squeeze).unwrap()
}

#[test]
fn round_trip_and_age_need_no_synchronised_clocks() {
    let offset = 5_000_000_000u64; // the agent's clock is 5 s ahead
    let mut c = core();
    let t1 = 10 * MS; // command sent (coordinator clock)
    let out = tick(
        &mut c,
        t1,
        &[
            state(0, 1, offset, -0.2, 0.0),
            state(1, 1, offset, 0.2, 0.0),
        ],
    );
    let cmd = out.commands[0];
    assert_eq!(cmd.send_time_ns, t1);
    // 1 ms out, 0.2 ms until the next sample, 0.1 ms processing, 1 ms back.
    let t2 = t1 + offset + MS; // received, agent clock
    let mut s = state(0, 2, t2 + MS / 5, -0.2, 0.0);
    s.echo = CommandEcho {
        seq: cmd.seq,
        send_time_ns: cmd.send_time_ns,
        receive_time_ns: t2,
    };
    let t4 = s.send_time_ns - offset + MS; // arrival, coordinator clock
    c.feed_state(t4, &s).unwrap();
    let link = c.arms()[0].link;
    assert!(
        (link.rtt_ns.unwrap() - 2.0 * MS as f64).abs() < 1.0,
        "rtt {:?}",
        link.rtt_ns
    );
    assert_eq!(link.age_at(t4), MS / 10 + MS, "processing + one-way delay");
    assert_eq!(link.age_at(t4 + 3 * MS), MS / 10 + MS + 3 * MS);
}

#[test]
fn a_stale_arm_holds_the_cell_and_the_resync_is_bumpless() {
    let mut c = core();
    let mut now = 0;
    let mut seq = 0;
    let feed = |c: &mut CoordinatorCore, now: u64, arms: &[u16], seq: &mut u64| {
        *seq += 1;
        for &a in arms {
            c.feed_state(
                now,
                &state(a, *seq, now, if a == 0 { -0.2 } else { 0.2 }, 0.0),
            )
            .unwrap();
        }
        tick(c, now, &[])
    };
    for _ in 0..100 {
        feed(&mut c, now, &[0, 1], &mut seq);
        now += MS;
    }
    assert_eq!(c.mode(), CellMode::Running);
    let task_before = c.task_time();
    // Arm 1 falls silent: the core steps on each of arm 0's states (on arrival, no
    // wait for the deadline), and once arm 1's state is older than the stale limit
    // (20 ms) the cell holds.
    let mut held_at = None;
    for i in 0..600 {
        let out = feed(&mut c, now, &[0], &mut seq);
        if c.mode() == CellMode::Holding && held_at.is_none() {
            held_at = Some(i);
            assert!(out.commands.iter().all(|c| c.mode == CommandMode::Hold));
            assert_eq!(out.stepped(), Some(false), "a step on arm 0's state");
            assert_eq!(out.commands.len(), 2, "arm 1 answered from its last state");
        }
        now += MS;
    }
    let held_at = held_at.expect("the cell must hold");
    assert!((19..=23).contains(&held_at), "held after {held_at} ms");
    assert!(
        c.task_time() - task_before < 0.03,
        "the task clock stops in a hold"
    );
    // The hold keeps the pose where it was and relaxes the squeeze to half (0.5 s ramp).
    let r = c.reference();
    assert_eq!(r.twist, Vector6::zeros());
    assert!(
        (r.internal[0][1] - (-10.0)).abs() < 1e-9,
        "{}",
        r.internal[0]
    );
    // Arm 1 is back: the reference starts where the cell is (bumpless).
    feed(&mut c, now, &[0, 1], &mut seq);
    assert_eq!(c.mode(), CellMode::Running);
    let abs = *c.controller().state().absolute_pose();
    assert!((c.reference().position - abs.translation.vector).norm() < 1e-9);
    assert!((c.reference().internal[0] - c.controller().state().h_r_object()[0]).norm() < 1e-9);
    // A vanished liveliness token holds the cell at the next step.
    c.feed_liveliness(now, 0, false);
    now += MS;
    feed(&mut c, now, &[0, 1], &mut seq);
    assert_eq!(c.mode(), CellMode::Holding);
    assert_eq!(c.holds(), 2);
    assert_eq!(c.stats().holds, 2);
}

#[test]
fn aged_states_are_extrapolated_but_not_too_far() {
    let mut c = core();
    // Arm 0 moves at 0.1 m/s along x; its state is 4 ms old at the step.
    c.feed_state(0, &state(0, 1, 0, -0.2, 0.1)).unwrap();
    // (Arm 0 alone cannot start the cell: a step that waits for arm 1.)
    tick(&mut c, 2 * MS, &[]);
    // Arm 1's state at 4 ms, arm 0 silent since 0: the step on its arrival, on arm
    // 0's 4 ms old state.
    let out = tick(&mut c, 4 * MS, &[state(1, 1, 4 * MS, 0.2, 0.0)]);
    assert_eq!(out.stepped(), Some(false));
    assert_eq!(out.commands.len(), 2);
    let x = c.controller().state().absolute_pose().translation.x;
    // Age = 4 ms + 0.1 ms processing; the mean of two estimates moves by half of it.
    assert!((x - 0.5 * 0.1 * 4.1e-3).abs() < 1e-9, "{x}");
    // Much older than the extrapolation bound (5 ms): bounded.
    c.feed_state(4 * MS, &state(1, 2, 4 * MS, 0.2, 0.0))
        .unwrap();
    assert_eq!(tick(&mut c, 15 * MS, &[]).stepped(), Some(false));
    let x = c.controller().state().absolute_pose().translation.x;
    assert!((x - 0.5 * 0.1 * 5e-3).abs() < 1e-9, "{x}");
}

#[test]
fn a_restarted_agent_rejoins_with_fresh_sequence_numbers() {
    let mut c = core();
    let mut now = 0;
    for seq in 1..=50 {
        tick(
            &mut c,
            now,
            &[state(0, seq, now, -0.2, 0.0), state(1, seq, now, 0.2, 0.0)],
        );
        now += MS;
    }
    // Arm 1's process dies (token gone): arm 0's state alone makes the cell ready,
    // and it holds at once (no wait for the missing arm).
    c.feed_liveliness(now, 1, false);
    let out = tick(&mut c, now, &[state(0, 51, now, -0.2, 0.0)]);
    assert_eq!(out.stepped(), Some(false));
    assert_eq!(c.mode(), CellMode::Holding);
    // It restarts: a new token, sequence numbers from 1 again. Until it reports, the
    // cell steps on arm 0's states, still holding, and sends arm 1 nothing.
    c.feed_liveliness(now, 1, true);
    now += 2 * MS;
    let out = tick(&mut c, now, &[state(0, 52, now, -0.2, 0.0)]);
    assert_eq!(out.stepped(), Some(false));
    assert_eq!(
        c.mode(),
        CellMode::Holding,
        "still holding until the new agent reports"
    );
    assert_eq!(out.commands.len(), 1);
    assert_eq!((out.commands[0].arm, out.commands[0].state_seq), (0, 52));
    assert_eq!(c.stats().arm_restarts, 1);
    now += MS;
    let out = tick(
        &mut c,
        now,
        &[state(1, 1, now, 0.2, 0.0), state(0, 53, now, -0.2, 0.0)],
    );
    assert_eq!(c.mode(), CellMode::Running);
    assert_eq!(out.commands[1].state_seq, 1);
}

#[test]
fn a_safe_mode_blip_does_not_hold_the_cell_but_a_long_one_an_emergency_stop_or_a_robot_fault_does()
{
    let mut c = core();
    let grace = TimingConfig::default().safe_grace_ns;
    let mut now = 0;
    let mut seq = 0;
    // Arm 1 reports safe mode (or an emergency stop) from `safe_from` on.
    let mut run = |c: &mut CoordinatorCore, ms: u64, safe: bool, estop: bool, fault: bool| {
        for _ in 0..ms {
            seq += 1;
            for a in [0u16, 1] {
                let mut s = state(a, seq, now, if a == 0 { -0.2 } else { 0.2 }, 0.0);
                if a == 1 && safe {
                    s.mode = AgentMode::Safe;
                    s.health.estopped = estop;
                    s.health.robot_fault = fault.then(|| "Collision: joint_reflex".into());
                }
                c.feed_state(now, &s).unwrap();
            }
            tick(c, now, &[]);
            now += MS;
        }
    };
    run(&mut c, 100, false, false, false);
    assert_eq!(c.mode(), CellMode::Running);
    // Safe for less than the grace, then following again: the task goes on.
    run(&mut c, grace / MS - 1, true, false, false);
    run(&mut c, 5, false, false, false);
    assert_eq!((c.mode(), c.holds()), (CellMode::Running, 0));
    // Safe past the grace: the cell holds, and resumes when the arm follows again.
    run(&mut c, grace / MS + 2, true, false, false);
    assert_eq!((c.mode(), c.holds()), (CellMode::Holding, 1));
    run(&mut c, 1, false, false, false);
    assert_eq!(c.mode(), CellMode::Running);
    // An emergency stop holds the cell on its first report.
    run(&mut c, 1, true, true, false);
    assert_eq!((c.mode(), c.holds()), (CellMode::Holding, 2));
    // So does the robot's own fault (its reflex stopped it), on its first report.
    run(&mut c, 1, false, false, false);
    assert_eq!(c.mode(), CellMode::Running);
    run(&mut c, 1, true, false, true);
    assert_eq!((c.mode(), c.holds()), (CellMode::Holding, 3));
}

#[test]
fn a_coordinator_started_on_a_cell_away_from_the_task_start_starts_from_where_it_is() {
    // Task starts at (0, 0, 0.3); the arms hold the object 0.12 m along x from there
    // (a coordinator restarted after a crash mid-task).
    let mut c = core();
    for arm in 0..2u16 {
        let mut s = state(arm, 1, 0, if arm == 0 { -0.2 } else { 0.2 }, 0.0);
        s.pose.position[0] = 0.12;
        c.feed_state(0, &s).unwrap();
    }
    tick(&mut c, 0, &[]);
    let abs = *c.controller().state().absolute_pose();
    assert!((abs.translation.x - 0.12).abs() < 1e-9);
    assert!(
        (c.reference().position - abs.translation.vector).norm() < 1e-9,
        "no jump: {} vs {}",
        c.reference().position,
        abs.translation.vector
    );
    // At the task's start pose (a normal start) the reference is the task's own.
    let mut c = core();
    for arm in 0..2u16 {
        let s = state(arm, 1, 0, if arm == 0 { -0.2 } else { 0.2 }, 0.0);
        c.feed_state(0, &s).unwrap();
    }
    tick(&mut c, 0, &[]);
    assert!((c.reference().position - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
}

#[test]
fn on_arrival_the_other_arms_states_are_moved_to_the_arriving_ones_instant() {
    for answer in [
        coordinator::Answering::OnArrival,
        coordinator::Answering::Gathered,
    ] {
        let mut config = two_arm_config();
        config.timing.answer = answer;
        let hold = Trajectory::hold(Vector3::new(0.0, 0.0, 0.3), UnitQuaternion::identity());
        let mut c =
            CoordinatorCore::new(config, hold, InternalSchedule::new(1, vec![]).unwrap()).unwrap();
        // Both arms sampled at 0 moving along x at 0.1 m/s, each state received at its
        // sample time (the agents' clocks: 0.1 ms processing, i.e. 0.1 ms ahead).
        tick(
            &mut c,
            0,
            &[state(0, 1, 0, -0.2, 0.1), state(1, 1, 0, 0.2, 0.1)],
        );
        let a1 = c.controller().accelerations()[1].x;
        // Arm 0's next state, sampled 0.6 ms later and 60 µm further: on arrival,
        // arm 1's state is moved by 0.6 ms, along its twist and the acceleration it
        // was commanded; gathered, nothing is evaluated until arm 1 reports too.
        let mut s = state(0, 2, 600_000, -0.2, 0.1);
        s.pose.position[0] = 0.1 * 0.6e-3;
        let out = tick(&mut c, 600_000, &[s]);
        let x = c.controller().state().absolute_pose().translation.x;
        match answer {
            coordinator::Answering::OnArrival => {
                assert_eq!(out.commands.len(), 1);
                let dt = 0.6e-3;
                let moved = 0.1 * dt + a1 * dt * dt / 2.0;
                let expected = 0.5 * (0.1 * dt + moved);
                assert!((x - expected).abs() < 1e-12, "{x} vs {expected}");
                // Not moved, the estimate would lag by half the arm's travel.
                assert!((x - 0.5 * 0.1 * dt).abs() > 2.9e-5);
            }
            coordinator::Answering::Gathered => {
                assert!(out.commands.is_empty());
                assert!(x.abs() < 1e-12, "the step at 0 is the last evaluation");
            }
        }
    }
}
