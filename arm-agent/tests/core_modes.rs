//! The agent core's state machine: the cycle (sample → state → command or the end of
//! the command wait → τ), following valid commands, holding the last one past its
//! deadline, local safe mode, resuming only on the coordinator's word, the refusal of
//! bad commands, and the counters it keeps.

mod common;
use arm_agent::{
    AgentConfig, AgentCore, AgentEvent, CommandRejected, HoldGains, SafeCause, TorqueConfig,
};
use arm_dynamics::load_dh_file;
use common::Feed;
use coop_protocol::{AgentMode, ArmCommand, ArmState, CommandMode, PROTOCOL_VERSION, RefusalKind};

const MS: u64 = 1_000_000;
/// The command wait of these agents.
const WAIT: u64 = 600_000;

fn agent() -> AgentCore {
    agent_with_filter(0)
}

fn agent_with_filter(carried_wrench_filter_ns: u64) -> AgentCore {
    let model = load_dh_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/arms/ur5.toml"
    ))
    .unwrap();
    let config = AgentConfig {
        arm: 1,
        torque: TorqueConfig {
            effort: model.effort_limits(),
            max_rate: f64::INFINITY,
            null_space_damping: 0.0,
        },
        command_wait_ns: WAIT,
        hold_time_ns: 5 * MS,
        max_validity_ns: 100 * MS,
        hold: HoldGains {
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            damping: [50.0, 50.0, 50.0, 1.0, 1.0, 1.0],
        },
        gravity: [0.0, 0.0, -9.81],
        resume_blend_ns: 0,
        carried_wrench_filter_ns,
        estimation: Default::default(),
    };
    AgentCore::new(model, config).unwrap()
}

const Q: [f64; 6] = [0.1, -1.2, 1.3, -0.4, 0.9, 0.2];

fn command(seq: u64, state_seq: u64, sample: u64, valid_for: u64) -> ArmCommand {
    ArmCommand {
        version: PROTOCOL_VERSION,
        arm: 1,
        seq,
        state_seq,
        state_sample_time_ns: sample,
        send_time_ns: 0,
        deadline_ns: sample + valid_for,
        d: [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
        cancelled: [0.0; 6],
        cancel_age_ns: 0,
        mode: CommandMode::Run,
        gripper: Default::default(),
    }
}

/// A sample at `t`: its state message (sent at once).
fn sample(a: &mut AgentCore, t: u64, q: &[f64; 6], wrench: &[f64; 6]) -> ArmState {
    a.feed_sample(t, q, &[0.0; 6], wrench).unwrap();
    a.poll_state(t).unwrap().clone()
}

/// The cycle's τ, waiting for the end of the command wait if it is not due yet.
fn torques(a: &mut AgentCore) -> Vec<f64> {
    if let Some(t) = a.poll_torques() {
        return t.to_vec();
    }
    let end = a.poll_timeout().expect("a cycle waiting for its command");
    a.feed_timeout(end);
    a.poll_torques().expect("τ at the end of the wait").to_vec()
}

fn events(a: &mut AgentCore) -> Vec<AgentEvent> {
    std::iter::from_fn(|| a.poll_event()).collect()
}

fn close(a: &[f64], b: impl IntoIterator<Item = f64>) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

#[test]
fn follows_then_holds_then_goes_safe_and_resumes_only_when_acknowledged() {
    let mut a = agent();
    assert_eq!(sample(&mut a, 0, &Q, &[0.0; 6]).mode, AgentMode::Idle);
    // No command within the wait: idle holds the arm with gravity compensation.
    assert_eq!(a.poll_timeout(), Some(WAIT));
    let tau = torques(&mut a);
    let g = a.dynamics().gravity_torques().clone();
    assert!(
        close(&tau, g.iter().copied()),
        "idle torque is g(q) at the anchor"
    );
    // The command answering the next state: τ = Jᵀ d at once, following.
    sample(&mut a, MS, &Q, &[0.0; 6]);
    a.feed_command(MS + MS / 2, &command(1, 2, MS, 2 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    let expect = a.dynamics().jacobian().transpose()
        * nalgebra::Vector6::from([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
    let tau = a.poll_torques().expect("due on the answer").to_vec();
    assert!(close(&tau, expect.iter().copied()), "τ = Jᵀ d");
    assert_eq!(a.stats().late_cycles, 0);
    // Past the deadline (3 ms): the last command, for hold_time; no answer: late.
    sample(&mut a, 4 * MS, &Q, &[0.0; 6]);
    assert_eq!(a.mode(), AgentMode::HoldingLast);
    assert!(close(&torques(&mut a), expect.iter().copied()));
    assert_eq!(a.stats().expired, 1);
    // Past deadline + hold time: safe mode, reported in the state.
    let s = sample(&mut a, 9 * MS, &Q, &[0.0; 6]);
    assert_eq!(s.mode, AgentMode::Safe);
    assert_eq!(a.stats().safe_entries, 1);
    assert!(events(&mut a).iter().any(|e| matches!(
        e,
        AgentEvent::ModeChanged {
            to: AgentMode::Safe,
            cause: Some(SafeCause::Expired),
            ..
        }
    )));
    let safe_seq = s.seq;
    // A command computed before the coordinator saw Safe does not end it...
    let e = a
        .feed_command(9 * MS, &command(2, safe_seq - 1, 8 * MS, 5 * MS))
        .unwrap_err();
    assert!(
        matches!(e, CommandRejected::NotAcknowledgingSafe { .. }),
        "{e}"
    );
    assert_eq!(a.mode(), AgentMode::Safe);
    // ...one computed from the Safe state does.
    a.feed_command(9 * MS + MS / 2, &command(3, safe_seq, 9 * MS, 5 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn the_timer_table_names_what_the_agent_waits_for() {
    use arm_agent::Timer;
    let mut a = agent();
    assert_eq!(a.next_timer(), None, "nothing before a sample");
    sample(&mut a, 0, &Q, &[0.0; 6]);
    assert_eq!(a.next_timer(), Some((Timer::CommandWait, WAIT)));
    a.feed_command(MS / 2, &command(1, 1, 0, 3 * MS)).unwrap();
    assert!(a.poll_torques().is_some());
    assert_eq!(a.next_timer(), Some((Timer::Deadline, 3 * MS + 1)));
    a.feed_timeout(3 * MS + 1);
    assert_eq!(a.mode(), AgentMode::HoldingLast);
    assert_eq!(a.next_timer(), Some((Timer::Hold, 8 * MS + 1)));
    a.feed_timeout(8 * MS + 1);
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(a.next_timer(), None);
}

#[test]
fn a_long_validity_brings_a_hold_in_proportion_before_safe_mode() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    // Valid 20 ms: the hold after its deadline is 10 ms, not the configured 5.
    let c = command(1, 1, 0, 20 * MS);
    assert_eq!(c.hold_after_deadline_ns(5 * MS), 10 * MS);
    a.feed_command(MS / 2, &c).unwrap();
    sample(&mut a, 21 * MS, &Q, &[0.0; 6]);
    assert_eq!(a.mode(), AgentMode::HoldingLast);
    sample(&mut a, 29 * MS, &Q, &[0.0; 6]);
    assert_eq!(
        a.mode(),
        AgentMode::HoldingLast,
        "5 ms of hold are over, 10 are not"
    );
    sample(&mut a, 31 * MS, &Q, &[0.0; 6]);
    assert_eq!(a.mode(), AgentMode::Safe);
    // A short validity keeps the configured hold.
    assert_eq!(
        command(2, 1, 0, 3 * MS).hold_after_deadline_ns(5 * MS),
        5 * MS
    );
}

#[test]
fn the_mode_changes_at_its_deadline_even_between_samples() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(MS / 2, &command(1, 1, 0, 2 * MS)).unwrap();
    a.poll_torques().unwrap();
    // τ applied: the next wake-up is the instant the command expires.
    assert_eq!(a.poll_timeout(), Some(2 * MS + 1));
    a.feed_timeout(2 * MS + 1);
    assert_eq!(a.mode(), AgentMode::HoldingLast);
    assert_eq!(
        a.poll_timeout(),
        Some(7 * MS + 1),
        "then the end of the hold time"
    );
    a.feed_timeout(7 * MS + 1);
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(
        a.poll_timeout(),
        None,
        "safe mode waits for the coordinator"
    );
    assert_eq!((a.stats().expired, a.stats().safe_entries), (1, 1));
}

#[test]
fn a_cycle_applies_torques_once_on_the_answer_or_at_the_end_of_the_wait() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(MS / 4, &command(1, 1, 0, 3 * MS)).unwrap();
    assert!(a.poll_torques().is_some());
    assert!(a.poll_torques().is_none(), "once per cycle");
    // A second command for the same state is taken but computes no second τ.
    a.feed_command(MS / 2, &command(2, 1, 0, 3 * MS)).unwrap();
    assert!(a.poll_torques().is_none());
    // The next cycle's command is late: τ at the end of the wait, counted late.
    sample(&mut a, MS, &Q, &[0.0; 6]);
    a.feed_timeout(MS + WAIT - 1);
    assert!(a.poll_torques().is_none(), "not before the wait ends");
    a.feed_timeout(MS + WAIT);
    assert!(a.poll_torques().is_some());
    assert_eq!((a.stats().late_cycles, a.stats().cycles), (1, 2));
    // Its command arriving afterwards is accepted, computes nothing.
    a.feed_command(MS + WAIT + 1, &command(3, 2, MS, 3 * MS))
        .unwrap();
    assert!(a.poll_torques().is_none());
    // Answered cycles report their latency (state sent → command received).
    let latencies: Vec<u64> = events(&mut a)
        .iter()
        .filter_map(|e| match e {
            AgentEvent::Answered { latency_ns, .. } => Some(*latency_ns),
            _ => None,
        })
        .collect();
    assert_eq!(latencies, vec![MS / 4]);
    // The core keeps them: the summary's loop latency is its histogram.
    let kept = a.loop_latency().summary();
    assert_eq!(kept.count, 1);
    assert_eq!(kept.max_us, 250.0);
}

#[test]
fn safe_mode_holds_pose_and_carried_wrench() {
    let mut a = agent();
    let carried = [0.0, 0.0, -20.0, 0.0, 0.5, 0.0]; // tip frame
    sample(&mut a, 0, &Q, &carried);
    let tau = torques(&mut a);
    // At the anchor with zero velocity: τ = g − Jᵀ h (the wrench is fed forward).
    let h_world = nalgebra::Vector6::from(a.state().wrench);
    let expect = a.dynamics().gravity_torques() - a.dynamics().jacobian().transpose() * h_world;
    assert!(close(&tau, expect.iter().copied()));
    // Displaced from the anchor, the impedance pulls back.
    let q2 = [0.12, -1.2, 1.3, -0.4, 0.9, 0.2];
    sample(&mut a, MS, &q2, &carried);
    let tau2 = torques(&mut a);
    assert!((tau2[0] - expect[0]).abs() > 1e-3);
}

#[test]
fn a_stop_command_means_safe_mode_at_once_and_resume_needs_a_fresh_answer() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    a.poll_torques().unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    let s = sample(&mut a, MS, &Q, &[0.0; 6]);
    let mut stop = command(2, s.seq, MS, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.feed_command(MS + MS / 2, &stop).unwrap();
    // Safe before the deadline: gravity compensation plus the impedance hold, at once.
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(a.stats().stops, 1);
    assert_eq!(a.stats().safe_entries, 0, "an orderly stop is not a fault");
    let tau = a
        .poll_torques()
        .expect("a stop answering the state is an answer")
        .to_vec();
    let g = a.dynamics().gravity_torques().clone();
    assert!(close(&tau, g.iter().copied()));
    let s = sample(&mut a, 2 * MS, &Q, &[0.0; 6]);
    assert_eq!(s.mode, AgentMode::Safe);
    // A run command computed before the coordinator saw Safe does not resume.
    assert!(matches!(
        a.feed_command(2 * MS, &command(3, 2, MS, 3 * MS)),
        Err(CommandRejected::NotAcknowledgingSafe { .. })
    ));
    a.feed_command(2 * MS, &command(4, 3, 2 * MS, 3 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn the_emergency_stop_latches_safe_mode_until_released_and_acknowledged() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    a.poll_torques().unwrap();
    a.feed_estop(MS / 2, true);
    a.feed_estop(MS / 2, true);
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(
        a.stats().estops,
        1,
        "one engagement, however often it is repeated"
    );
    // While engaged, even a command answering a Safe state is refused.
    let s = sample(&mut a, MS, &Q, &[0.0; 6]);
    assert!(s.health.estopped);
    assert_eq!(
        a.feed_command(MS, &command(2, 2, MS, 3 * MS)),
        Err(CommandRejected::EmergencyStop)
    );
    assert_eq!(a.mode(), AgentMode::Safe);
    assert!(torques(&mut a).iter().all(|t| t.is_finite()));
    // Released: resume only on the coordinator's word, as after any safe mode.
    a.feed_estop(2 * MS, false);
    sample(&mut a, 2 * MS, &Q, &[0.0; 6]);
    a.feed_command(2 * MS, &command(3, 3, 2 * MS, 3 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    assert_eq!(a.stats().safe_entries, 0);
}

#[test]
fn a_robot_fault_means_safe_mode_reported_until_cleared_and_acknowledged() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    a.poll_torques().unwrap();
    events(&mut a);
    let reflex = "Discontinuity: controller_torque_discontinuity".to_string();
    a.feed_fault(MS / 2, Some(reflex.as_str()));
    a.feed_fault(MS / 2, Some(reflex.as_str()));
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(
        a.stats().robot_faults,
        1,
        "one fault, however often it is told"
    );
    assert!(events(&mut a).iter().any(|e| matches!(
        e,
        AgentEvent::ModeChanged {
            cause: Some(SafeCause::RobotFault),
            ..
        }
    )));
    // Reported in every state, and no command is applied while it lasts.
    let s = sample(&mut a, MS, &Q, &[0.0; 6]);
    assert_eq!(s.health.robot_fault.as_deref(), Some(reflex.as_str()));
    assert!(!s.health.estopped);
    assert_eq!(
        a.feed_command(MS, &command(2, 2, MS, 3 * MS)),
        Err(CommandRejected::RobotFault)
    );
    assert!(torques(&mut a).iter().all(|t| t.is_finite()));
    // Cleared (the robot recovered): out of the health, still safe until the
    // coordinator answers a state that reported safe mode.
    a.feed_fault(2 * MS, None);
    let s = sample(&mut a, 2 * MS, &Q, &[0.0; 6]);
    assert!(s.health.robot_fault.is_none());
    assert_eq!(a.mode(), AgentMode::Safe);
    a.feed_command(2 * MS, &command(3, 3, 2 * MS, 3 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn bad_commands_are_refused_and_counted() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(5, 1, 0, 2 * MS)).unwrap();
    let cases: Vec<(ArmCommand, &str)> = vec![
        (command(5, 1, 0, 2 * MS), "not newer"),
        (command(4, 1, 0, 2 * MS), "not newer"),
        (
            ArmCommand {
                arm: 0,
                ..command(6, 1, 0, 2 * MS)
            },
            "for arm 0",
        ),
        (command(7, 9, 0, 2 * MS), "answers state 9"),
        (
            ArmCommand {
                d: [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
                ..command(8, 1, 0, 2 * MS)
            },
            "not finite",
        ),
        (
            ArmCommand {
                version: 9,
                ..command(9, 1, 0, 2 * MS)
            },
            "protocol version 9",
        ),
    ];
    for (c, needle) in &cases {
        let e = a.feed_command(MS, c).unwrap_err().to_string();
        assert!(e.contains(needle), "{e} lacks {needle}");
    }
    let e = a
        .feed_command(5 * MS, &command(10, 1, 0, 2 * MS))
        .unwrap_err();
    assert!(matches!(e, CommandRejected::Expired { .. }));
    let refused = &a.stats().commands_refused;
    assert_eq!(refused.total(), cases.len() as u64 + 1);
    assert_eq!(refused.get("out_of_order"), 2);
    assert_eq!(refused.get("expired"), 1);
    assert_eq!(
        sample(&mut a, 6 * MS, &Q, &[0.0; 6])
            .health
            .rejected_commands,
        cases.len() as u64 + 1
    );
    // A NaN sensor value is refused before it can reach the model or a torque.
    let nan = [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0];
    assert!(a.feed_sample(7 * MS, &Q, &[0.0; 6], &nan).is_err());
    assert!(
        a.poll_state(7 * MS).is_none(),
        "no state for a refused sample"
    );
    assert_eq!(a.stats().samples_refused, 1);
    assert!(torques(&mut a).iter().all(|t| t.is_finite()));
}

/// Every component of d, and the deadline arithmetic's inputs, set to NaN, +∞ or −∞:
/// refused and counted; the torques stay those of the last good command, finite.
#[test]
fn a_non_finite_command_is_refused_and_never_reaches_a_torque() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 30 * MS)).unwrap();
    let good = a.poll_torques().unwrap().to_vec();
    let mut seq = 2;
    for i in 0..6 {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let t = seq * MS;
            sample(&mut a, t, &Q, &[0.0; 6]);
            let mut c = command(seq, seq, t, 3 * MS);
            c.d[i] = bad;
            assert!(matches!(
                a.feed_command(t + MS / 10, &c),
                Err(CommandRejected::Malformed(_))
            ));
            seq += 1;
            let tau = torques(&mut a);
            assert!(tau.iter().all(|t| t.is_finite()));
            assert_eq!(tau, good, "the last good command still rules");
        }
    }
    assert_eq!(a.stats().commands_refused.total(), 18);
}

#[test]
fn a_command_valid_for_longer_than_allowed_is_refused_and_absurd_samples_leave_no_trace() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    // A forged or broken deadline far ahead (100 ms is the bound here).
    let e = a
        .feed_command(MS / 2, &command(1, 1, 0, u64::MAX / 2))
        .unwrap_err();
    assert!(matches!(e, CommandRejected::DeadlineTooFar { .. }), "{e}");
    assert_eq!(e.kind(), "deadline_too_far");
    a.feed_command(MS / 2, &command(2, 1, 0, 100 * MS)).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    let before = a.poll_torques().unwrap().to_vec();
    // A finite but absurd sample (velocity 1e308 rad/s, wrench at f64::MAX) is
    // refused; the torque stays the one of the last good sample.
    let e = a.feed_sample(MS, &Q, &[1e308; 6], &[0.0; 6]).unwrap_err();
    assert!(e.to_string().contains("model terms"), "{e}");
    assert_eq!(torques(&mut a), before);
    let mut wrench = [0.0; 6];
    wrench[2] = f64::MAX;
    wrench[1] = f64::MAX;
    assert!(a.feed_sample(2 * MS, &Q, &[0.0; 6], &wrench).is_err());
    let after = torques(&mut a);
    assert_eq!(before, after);
    assert!(after.iter().all(|t| t.is_finite()));
}

#[test]
fn a_restarted_coordinator_is_followed_although_its_sequence_starts_over() {
    let mut a = agent();
    a.feed_coordinator(0, true);
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(MS / 2, &command(5000, 1, 0, 2 * MS))
        .unwrap();
    // The coordinator dies: safe mode after deadline + hold.
    a.feed_coordinator(3 * MS, false);
    let s = sample(&mut a, 8 * MS, &Q, &[0.0; 6]);
    assert_eq!(s.mode, AgentMode::Safe);
    // A new coordinator counts from 1: refused as a replay until the agent knows.
    let first = command(1, s.seq, 8 * MS, 3 * MS);
    assert!(matches!(
        a.feed_command(8 * MS, &first),
        Err(CommandRejected::OutOfOrder { .. })
    ));
    // Its token appears: the agent forgets the old sequence.
    a.feed_coordinator(8 * MS, true);
    assert!(
        events(&mut a)
            .iter()
            .any(|e| matches!(e, AgentEvent::CoordinatorRestarted { .. }))
    );
    a.feed_command(8 * MS, &first).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    // Replays of its own commands are still refused.
    assert!(matches!(
        a.feed_command(8 * MS, &first),
        Err(CommandRejected::OutOfOrder { .. })
    ));
}

#[test]
fn safe_mode_carries_the_low_passed_wrench_not_the_last_vibration() {
    // 50 ms filter, 1 kHz samples, following commands: a steady 20 N load for
    // 0.5 s, then one 600 N spike (an oscillating loop's peak) in the sample just
    // before a stop sends the arm to safe mode.
    let mut a = agent_with_filter(50 * MS);
    let load = [0.0, 0.0, -20.0, 0.0, 0.0, 0.0];
    for i in 0..500 {
        let s = sample(&mut a, i * MS, &Q, &load).seq;
        a.feed_command(i * MS, &command(s, s, i * MS, 3 * MS))
            .unwrap();
    }
    let spike = [0.0, 0.0, -600.0, 0.0, 0.0, 0.0];
    let s = sample(&mut a, 500 * MS, &Q, &spike).seq;
    let mut stop = command(s, s, 500 * MS, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.feed_command(500 * MS, &stop).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    let tau = a.poll_torques().unwrap().to_vec();
    // Fed forward: the load plus 1 − e^(−1/50) ≈ 2 % of the spike, about 31.5 N.
    let r = a.dynamics().tip_pose().rotation;
    let f = r * nalgebra::Vector3::new(0.0, 0.0, -20.0 - 580.0 * (1.0 - (-1.0_f64 / 50.0).exp()));
    let h = nalgebra::Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    let expect = a.dynamics().gravity_torques() - a.dynamics().jacobian().transpose() * h;
    for (t, e) in tau.iter().zip(expect.iter()) {
        assert!((t - e).abs() < 1e-6, "{tau:?} vs {expect:?}");
    }
}

#[test]
fn a_stop_is_obeyed_in_safe_mode_too() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    let mut stop = command(2, 1, 0, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.feed_command(MS / 2, &stop).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    // A tripped coordinator keeps sending stops, some computed from states sent
    // before this agent reported safe mode: accepted (not refused), still safe.
    let mut again = command(3, 1, 0, 3 * MS);
    again.mode = CommandMode::Stop;
    a.feed_command(MS, &again).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(
        (a.stats().stops, a.stats().commands_refused.total()),
        (1, 0)
    );
}

#[test]
fn a_stop_past_its_deadline_is_refused_and_the_arm_goes_safe_on_its_own() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    a.feed_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    let mut stop = command(2, 1, 0, 3 * MS);
    stop.mode = CommandMode::Stop;
    assert!(matches!(
        a.feed_command(4 * MS, &stop),
        Err(CommandRejected::Expired { .. })
    ));
    assert_eq!(a.stats().stops, 0);
    // The validity and hold time run out: safe mode all the same.
    sample(&mut a, 9 * MS, &Q, &[0.0; 6]);
    assert_eq!(a.mode(), AgentMode::Safe);
}

#[test]
fn a_hold_command_is_applied_like_a_run_command() {
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    let mut hold = command(1, 1, 0, 3 * MS);
    hold.mode = CommandMode::Hold;
    a.feed_command(MS / 2, &hold).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    let expect = a.dynamics().jacobian().transpose() * nalgebra::Vector6::from(hold.d);
    assert!(close(a.poll_torques().unwrap(), expect.iter().copied()));
}

#[test]
fn the_state_echoes_nothing_before_a_command_and_then_the_last_accepted_one() {
    let mut a = agent();
    let s = sample(&mut a, 0, &Q, &[0.0; 6]);
    assert_eq!(
        (s.echo.seq, s.echo.send_time_ns, s.echo.receive_time_ns),
        (0, 0, 0)
    );
    let mut c = command(7, 1, 0, 3 * MS);
    c.send_time_ns = 42;
    a.feed_command(MS / 2, &c).unwrap();
    // A refused one is not echoed as accepted...
    assert!(a.feed_command(MS / 2, &command(3, 1, 0, 3 * MS)).is_err());
    let s = sample(&mut a, MS, &Q, &[0.0; 6]);
    assert_eq!(
        (s.echo.seq, s.echo.send_time_ns, s.echo.receive_time_ns),
        (7, 42, MS / 2)
    );
    assert_eq!(s.health.rejected_commands, 1);
    // ...but as refused, with why: the coordinator learns its commands are not
    // applied, and measures the trip they made.
    let r = s.refused.expect("the refusal echoed");
    assert_eq!((r.seq, r.kind, r.late_ns), (3, RefusalKind::OutOfOrder, 0));
    let mut late = command(8, 2, MS, MS);
    late.send_time_ns = 77;
    assert!(a.feed_command(2 * MS + MS / 4, &late).is_err());
    let s = sample(&mut a, 3 * MS, &Q, &[0.0; 6]);
    let r = s.refused.unwrap();
    assert_eq!(
        (r.seq, r.send_time_ns, r.receive_time_ns, r.kind, r.late_ns),
        (8, 77, 2 * MS + MS / 4, RefusalKind::Expired, MS / 4)
    );
    // The accepted echo is still the last accepted command.
    assert_eq!(s.echo.seq, 7);
    // The peak torque ratio of the state is that of the last torques before it.
    assert!(s.health.peak_torque_ratio > 0.0);
    assert_eq!(s.health.peak_torque_ratio, a.saturation().peak_ratio);
    // A command accepted after it makes the refusal old news: no longer echoed.
    a.feed_command(3 * MS + MS / 4, &command(9, s.seq, 3 * MS, 3 * MS))
        .unwrap();
    let s = sample(&mut a, 4 * MS, &Q, &[0.0; 6]);
    assert_eq!((s.echo.seq, s.refused), (9, None));
}

/// The gripper moves only on an accepted command that asks for a change: once per
/// change, never on a repeat, a refused command, a hold, safe mode or a stop.
#[test]
fn the_gripper_moves_only_on_an_accepted_change() {
    use coop_protocol::GripperCommand::{Close, Keep, Open};
    let mut a = agent();
    sample(&mut a, 0, &Q, &[0.0; 6]);
    let mut c = command(1, 1, 0, 2 * MS);
    c.gripper = Close;
    a.feed_command(MS / 2, &c).unwrap();
    assert_eq!(a.poll_gripper(), Some(Close));
    assert_eq!(a.poll_gripper(), None, "handed over once");
    sample(&mut a, MS, &Q, &[0.0; 6]);
    let mut c = command(2, 2, MS, 2 * MS);
    c.gripper = Close;
    a.feed_command(MS + MS / 2, &c).unwrap();
    assert_eq!(a.poll_gripper(), None, "a repeated close is no change");
    c.gripper = Keep;
    c.seq = 3;
    a.feed_command(MS + MS / 2, &c).unwrap();
    assert_eq!(a.poll_gripper(), None, "keep is no change");
    // A refused command (out of order) asks nothing.
    c.gripper = Open;
    c.seq = 2;
    assert!(a.feed_command(MS + MS / 2, &c).is_err());
    assert_eq!(a.poll_gripper(), None);
    // Past the deadline and the hold: safe mode; the gripper stays closed.
    sample(&mut a, 20 * MS, &Q, &[0.0; 6]);
    torques(&mut a);
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(a.poll_gripper(), None, "safe mode never opens the gripper");
    // A stop does not open it either, even when it says so.
    let s = sample(&mut a, 21 * MS, &Q, &[0.0; 6]);
    let mut stop = command(4, s.seq, 21 * MS, 2 * MS);
    stop.mode = CommandMode::Stop;
    stop.gripper = Open;
    a.feed_command(21 * MS, &stop).unwrap();
    assert_eq!(a.poll_gripper(), None, "a stop leaves the gripper");
    // The coordinator's word, answering a state that reported safe: open.
    let s = sample(&mut a, 22 * MS, &Q, &[0.0; 6]);
    let mut c = command(5, s.seq, 22 * MS, 2 * MS);
    c.gripper = Open;
    a.feed_command(22 * MS, &c).unwrap();
    assert_eq!(a.poll_gripper(), Some(Open));
}
