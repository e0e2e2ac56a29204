//! The agent core's state machine: following valid commands, holding the last one past
//! its deadline, local safe mode, resuming only on the coordinator's word, and the
//! refusal of bad commands.

use arm_agent::{AgentConfig, AgentCore, CommandRejected, HoldGains, TorqueConfig};
use arm_dynamics::load_dh_file;
use coop_protocol::{AgentMode, ArmCommand, CommandMode, PROTOCOL_VERSION};

const MS: u64 = 1_000_000;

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
        hold_time_ns: 5 * MS,
        max_validity_ns: 100 * MS,
        hold: HoldGains {
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            damping: [50.0, 50.0, 50.0, 1.0, 1.0, 1.0],
        },
        gravity: [0.0, 0.0, -9.81],
        resume_blend_ns: 0,
        carried_wrench_filter_ns,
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
        mode: CommandMode::Run,
    }
}

#[test]
fn follows_then_holds_then_goes_safe_and_resumes_only_when_acknowledged() {
    let mut a = agent();
    assert_eq!(
        a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap().mode,
        AgentMode::Idle
    );
    // Idle holds the arm with gravity compensation.
    let tau = a.torques(0).to_vec();
    let g = a.dynamics().gravity_torques().clone();
    assert!(
        tau.iter().zip(g.iter()).all(|(t, g)| (t - g).abs() < 1e-9),
        "idle torque is g(q) at the anchor"
    );
    a.handle_command(MS / 2, &command(1, 1, 0, 2 * MS)).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    let tau = a.torques(MS).to_vec();
    let expect = a.dynamics().jacobian().transpose()
        * nalgebra::Vector6::from([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
    assert!(
        tau.iter()
            .zip(expect.iter())
            .all(|(t, e)| (t - e).abs() < 1e-9),
        "τ = Jᵀ d"
    );
    // Past the deadline: the last command, for hold_time.
    a.sample(3 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    assert_eq!(a.mode(), AgentMode::HoldingLast);
    assert!(
        a.torques(3 * MS)
            .iter()
            .zip(expect.iter())
            .all(|(t, e)| (t - e).abs() < 1e-9)
    );
    // Past deadline + hold time: safe mode, reported in the state.
    let s = a.sample(8 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap().clone();
    assert_eq!(s.mode, AgentMode::Safe);
    let safe_seq = s.seq;
    // A command computed before the coordinator saw Safe does not end it...
    let e = a
        .handle_command(8 * MS, &command(2, safe_seq - 1, 7 * MS, 5 * MS))
        .unwrap_err();
    assert!(
        matches!(e, CommandRejected::NotAcknowledgingSafe { .. }),
        "{e}"
    );
    assert_eq!(a.mode(), AgentMode::Safe);
    // ...one computed from the Safe state does.
    a.handle_command(9 * MS, &command(3, safe_seq, 8 * MS, 5 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn safe_mode_holds_pose_and_carried_wrench() {
    let mut a = agent();
    let carried = [0.0, 0.0, -20.0, 0.0, 0.5, 0.0]; // tip frame
    a.sample(0, &Q, &[0.0; 6], &carried).unwrap();
    let tau = a.torques(0).to_vec();
    // At the anchor with zero velocity: τ = g − Jᵀ h (the wrench is fed forward).
    let h_world = nalgebra::Vector6::from(a.state().wrench);
    let expect = a.dynamics().gravity_torques() - a.dynamics().jacobian().transpose() * h_world;
    assert!(
        tau.iter()
            .zip(expect.iter())
            .all(|(t, e)| (t - e).abs() < 1e-9)
    );
    // Displaced from the anchor, the impedance pulls back.
    let q2 = [0.12, -1.2, 1.3, -0.4, 0.9, 0.2];
    a.sample(MS, &q2, &[0.0; 6], &carried).unwrap();
    let tau2 = a.torques(MS);
    assert!((tau2[0] - expect[0]).abs() > 1e-3);
}

#[test]
fn a_stop_command_means_safe_mode_at_once_and_resume_needs_a_fresh_answer() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    a.torques(0);
    assert_eq!(a.mode(), AgentMode::Following);
    let mut stop = command(2, 1, 0, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.handle_command(MS / 2, &stop).unwrap();
    // Safe before the deadline: gravity compensation plus the impedance hold.
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!(a.stops(), 1);
    let tau = a.torques(MS / 2).to_vec();
    let g = a.dynamics().gravity_torques().clone();
    assert!(tau.iter().zip(g.iter()).all(|(t, g)| (t - g).abs() < 1e-9));
    let s = a.sample(MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    assert_eq!(s.mode, AgentMode::Safe);
    // A run command computed before the coordinator saw Safe does not resume.
    assert!(matches!(
        a.handle_command(MS, &command(3, 1, 0, 3 * MS)),
        Err(CommandRejected::NotAcknowledgingSafe { .. })
    ));
    a.handle_command(MS, &command(4, 2, MS, 3 * MS)).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn the_emergency_stop_latches_safe_mode_until_released_and_acknowledged() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    a.torques(0);
    a.emergency_stop(true);
    assert_eq!(a.mode(), AgentMode::Safe);
    // While engaged, even a command answering a Safe state is refused.
    a.sample(MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    assert_eq!(
        a.handle_command(MS, &command(2, 2, MS, 3 * MS)),
        Err(CommandRejected::EmergencyStop)
    );
    assert_eq!(a.mode(), AgentMode::Safe);
    let tau = a.torques(MS).to_vec();
    assert!(tau.iter().all(|t| t.is_finite()));
    // Released: resume only on the coordinator's word, as after any safe mode.
    a.emergency_stop(false);
    a.sample(2 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(2 * MS, &command(3, 3, 2 * MS, 3 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
}

#[test]
fn bad_commands_are_refused_and_counted() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(0, &command(5, 1, 0, 2 * MS)).unwrap();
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
        let e = a.handle_command(MS, c).unwrap_err().to_string();
        assert!(e.contains(needle), "{e} lacks {needle}");
    }
    let e = a
        .handle_command(5 * MS, &command(10, 1, 0, 2 * MS))
        .unwrap_err();
    assert!(matches!(e, CommandRejected::Expired { .. }));
    assert_eq!(a.rejected_commands(), cases.len() as u64 + 1);
    assert_eq!(
        a.sample(6 * MS, &Q, &[0.0; 6], &[0.0; 6])
            .unwrap()
            .health
            .rejected_commands,
        cases.len() as u64 + 1
    );
    // A NaN sensor value is refused before it can reach the model or a torque.
    assert!(
        a.sample(7 * MS, &Q, &[0.0; 6], &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
            .is_err()
    );
    assert!(a.last_torques().iter().all(|t| t.is_finite()));
}

/// Every component of d, and the deadline arithmetic's inputs, set to NaN, +∞ or −∞:
/// refused and counted; the torques stay those of the last good command, finite.
#[test]
fn a_non_finite_command_is_refused_and_never_reaches_a_torque() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    let good = a.torques(0).to_vec();
    let mut seq = 2;
    for i in 0..6 {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut c = command(seq, 1, 0, 3 * MS);
            seq += 1;
            c.d[i] = bad;
            assert!(matches!(
                a.handle_command(MS / 10, &c),
                Err(CommandRejected::Malformed(_))
            ));
            let tau = a.torques(MS / 10).to_vec();
            assert!(tau.iter().all(|t| t.is_finite()));
            assert_eq!(tau, good, "the last good command still rules");
        }
    }
    assert_eq!(a.rejected_commands(), 18);
}

#[test]
fn a_command_valid_for_longer_than_allowed_is_refused_and_absurd_samples_leave_no_trace() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    // A forged or broken deadline far ahead (100 ms is the bound here).
    let e = a
        .handle_command(MS / 2, &command(1, 1, 0, u64::MAX / 2))
        .unwrap_err();
    assert!(matches!(e, CommandRejected::DeadlineTooFar { .. }), "{e}");
    assert_eq!(e.kind(), "deadline_too_far");
    a.handle_command(MS / 2, &command(2, 1, 0, 100 * MS))
        .unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    // A finite but absurd sample (velocity 1e308 rad/s, wrench at f64::MAX) is
    // refused; the torque stays the one of the last good sample.
    let before = a.torques(MS).to_vec();
    let e = a.sample(MS, &Q, &[1e308; 6], &[0.0; 6]).unwrap_err();
    assert!(e.to_string().contains("model terms"), "{e}");
    let mut wrench = [0.0; 6];
    wrench[2] = f64::MAX;
    wrench[1] = f64::MAX;
    assert!(a.sample(MS, &Q, &[0.0; 6], &wrench).is_err());
    let after = a.torques(MS).to_vec();
    assert_eq!(before, after);
    assert!(after.iter().all(|t| t.is_finite()));
}

#[test]
fn a_restarted_coordinator_is_followed_although_its_sequence_starts_over() {
    let mut a = agent();
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(MS / 2, &command(5000, 1, 0, 2 * MS))
        .unwrap();
    // The coordinator dies: safe mode after deadline + hold.
    let s = a.sample(8 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap().clone();
    assert_eq!(s.mode, AgentMode::Safe);
    // A new coordinator counts from 1: refused as a replay until the agent knows.
    let first = command(1, s.seq, 8 * MS, 3 * MS);
    assert!(matches!(
        a.handle_command(8 * MS, &first),
        Err(CommandRejected::OutOfOrder { .. })
    ));
    a.coordinator_restarted();
    a.handle_command(8 * MS, &first).unwrap();
    assert_eq!(a.mode(), AgentMode::Following);
    // Replays of its own commands are still refused.
    assert!(matches!(
        a.handle_command(8 * MS, &first),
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
        let s = a.sample(i * MS, &Q, &[0.0; 6], &load).unwrap().seq;
        a.handle_command(i * MS, &command(s, s, i * MS, 3 * MS))
            .unwrap();
    }
    let spike = [0.0, 0.0, -600.0, 0.0, 0.0, 0.0];
    let s = a.sample(500 * MS, &Q, &[0.0; 6], &spike).unwrap().seq;
    let mut stop = command(s, s, 500 * MS, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.handle_command(500 * MS, &stop).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    let tau = a.torques(500 * MS).to_vec();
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
    a.sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    a.handle_command(0, &command(1, 1, 0, 3 * MS)).unwrap();
    let mut stop = command(2, 1, 0, 3 * MS);
    stop.mode = CommandMode::Stop;
    a.handle_command(MS / 2, &stop).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    // A tripped coordinator keeps sending stops, some computed from states sent
    // before this agent reported safe mode: accepted (not refused), still safe.
    let mut again = command(3, 1, 0, 3 * MS);
    again.mode = CommandMode::Stop;
    a.handle_command(MS, &again).unwrap();
    assert_eq!(a.mode(), AgentMode::Safe);
    assert_eq!((a.stops(), a.rejected_commands()), (1, 0));
}
