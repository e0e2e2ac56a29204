//! What the agent estimates and compensates: the wrist sensor's zero (tare and the
//! tool's weight), the momentum observer against a plant that disobeys the model,
//! its compensation, and velocities from encoder positions.

mod common;
use arm_agent::estimation::tool_weight;
use arm_agent::{AgentConfig, AgentCore, EstimationConfig, HoldGains, TorqueConfig};
use arm_dynamics::{ArmDynamics, RigidInertia, load_dh_file};
use common::Feed;
use coop_protocol::{ArmCommand, CommandMode, GripperCommand, PROTOCOL_VERSION};
use nalgebra::{Matrix3, Vector3, Vector6};

const MS: u64 = 1_000_000;
const Q: [f64; 6] = [0.1, -1.2, 1.3, -0.4, 0.9, 0.2];
const G: [f64; 3] = [0.0, 0.0, -9.81];

/// The UR5 with the scenarios' rotor inertia (its bare wrist is too light for a
/// 1 kHz hold: docs/control.md).
fn model() -> arm_dynamics::ArmModel {
    let mut m = load_dh_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/arms/ur5.toml"
    ))
    .unwrap();
    for (j, a) in m.joints.iter_mut().zip([0.4, 0.4, 0.4, 0.2, 0.2, 0.2]) {
        j.armature += a;
    }
    m
}

fn agent(estimation: EstimationConfig) -> AgentCore {
    let m = model();
    let config = AgentConfig {
        arm: 0,
        torque: TorqueConfig {
            effort: m.effort_limits(),
            max_rate: f64::INFINITY,
            null_space_damping: 0.0,
        },
        command_wait_ns: 600_000,
        hold_time_ns: 5 * MS,
        max_validity_ns: 100 * MS,
        hold: HoldGains {
            stiffness: [2000.0, 2000.0, 2000.0, 50.0, 50.0, 50.0],
            damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0],
        },
        gravity: G,
        resume_blend_ns: 0,
        carried_wrench_filter_ns: 0,
        estimation,
    };
    AgentCore::new(m, config).unwrap()
}

fn tool() -> RigidInertia {
    RigidInertia {
        mass: 1.0,
        com: Vector3::new(0.0, 0.0, 0.05),
        inertia: Matrix3::identity() * 2e-3,
    }
}

fn command(seq: u64, state_seq: u64, sample: u64, gripper: GripperCommand) -> ArmCommand {
    ArmCommand {
        version: PROTOCOL_VERSION,
        arm: 0,
        seq,
        state_seq,
        state_sample_time_ns: sample,
        send_time_ns: 0,
        deadline_ns: sample + 3 * MS,
        d: [0.0; 6],
        cancelled: [0.0; 6],
        cancel_age_ns: 0,
        mode: CommandMode::Run,
        gripper,
    }
}

fn world_force(a: &AgentCore) -> Vector3<f64> {
    let w = a.state().wrench;
    Vector3::new(w[0], w[1], w[2])
}

/// A sensor with a bias and the tool's weight reads zero once tared with the
/// gripper open; closing freezes the zero, so a load then reads as itself.
#[test]
fn the_tare_zeroes_bias_and_tool_weight_while_open_and_freezes_on_close() {
    let mut a = agent(EstimationConfig {
        tool: Some(tool()),
        tare_filter_ns: Some(20 * MS),
        ..EstimationConfig::default()
    });
    let bias = Vector6::new(1.5, -2.0, 3.0, 0.05, -0.08, 0.03);
    let dynamics = {
        let mut d = ArmDynamics::new(model());
        d.set_gravity(Vector3::from(G));
        d.update(&Q, &[0.0; 6]).unwrap();
        d
    };
    let r = dynamics.tip_pose().rotation;
    let raw = bias + tool_weight(&tool(), &r, &Vector3::from(G));
    let raw: [f64; 6] = raw.into();
    let mut seq = 0;
    let mut cycle = |a: &mut AgentCore, k: u64, wrench: &[f64; 6], gripper| {
        a.feed_sample(k * MS, &Q, &[0.0; 6], wrench).unwrap();
        let s = a.poll_state(k * MS).unwrap().seq;
        seq += 1;
        a.feed_command(k * MS + MS / 4, &command(seq, s, k * MS, gripper))
            .unwrap();
    };
    // Not open yet: the tool's weight is subtracted, the bias is still there.
    cycle(&mut a, 0, &raw, GripperCommand::Keep);
    let f = world_force(&a);
    assert!((f - r * bias.fixed_rows::<3>(0)).norm() < 1e-9, "{f}");
    assert!(a.tare_offset().is_none());
    // Open: tared.
    for k in 1..200 {
        cycle(&mut a, k, &raw, GripperCommand::Open);
    }
    assert!(world_force(&a).norm() < 1e-9, "{}", world_force(&a));
    let offset = *a.tare_offset().unwrap();
    assert!(
        (offset - bias).norm() < 1e-9,
        "the zero is the bias: {offset}"
    );
    // Closed on a load of 20 N along the tip's y: it reads 20 N (in the world frame).
    let load = Vector6::new(0.0, 20.0, 0.0, 0.0, 0.0, 0.0);
    let loaded: [f64; 6] = (Vector6::from(raw) + load).into();
    cycle(&mut a, 200, &raw, GripperCommand::Close);
    for k in 201..400 {
        cycle(&mut a, k, &loaded, GripperCommand::Close);
    }
    let f = world_force(&a);
    assert!((f - r * Vector3::new(0.0, 20.0, 0.0)).norm() < 1e-9, "{f}");
    assert_eq!(a.tare_offset(), Some(&offset), "frozen while closed");
}

/// The agent's own hold on a plant that carries an unmodelled joint torque τ_d: the
/// residual converges to τ_d (ṙ = K_O (τ_ext − r)), and cancelling it keeps the
/// arm where the hold anchored it, which without it sags.
#[test]
fn the_observer_finds_an_unmodelled_torque_and_its_compensation_cancels_it() {
    let tau_d = [3.0, -2.0, 1.5, 0.4, -0.3, 0.2];
    let hold_with = |compensate: bool, tau_d: [f64; 6]| {
        let mut a = agent(EstimationConfig {
            observer_gain: Some(100.0),
            observer_compensation: compensate,
            ..EstimationConfig::default()
        });
        let mut plant = ArmDynamics::new(model());
        plant.set_gravity(Vector3::from(G));
        let (mut q, mut qd) = (Q.to_vec(), vec![0.0; 6]);
        let mut tau = [0.0; 6];
        let mut qdd = vec![0.0; 6];
        let dt = 1e-4;
        let start = {
            plant.update(&q, &qd).unwrap();
            *plant.tip_pose()
        };
        for k in 0..2000u64 {
            // The agent at 1 kHz, idle (no command): gravity compensation and its hold.
            a.feed_sample(k * MS, &q, &qd, &[0.0; 6]).unwrap();
            let _ = a.poll_state(k * MS);
            // Its τ takes effect at the end of the command wait, 0.6 ms on.
            let wait_end = a.poll_timeout().unwrap();
            assert_eq!(wait_end, k * MS + 600_000);
            for step in 0..10 {
                if step == 6 {
                    a.feed_timeout(wait_end);
                    tau.copy_from_slice(a.poll_torques().unwrap());
                }
                plant.update(&q, &qd).unwrap();
                let applied: Vec<f64> = tau.iter().zip(&tau_d).map(|(t, d)| t + d).collect();
                plant
                    .forward_dynamics(&applied, &Vector6::zeros(), &mut qdd)
                    .unwrap();
                for j in 0..6 {
                    qd[j] += dt * qdd[j];
                    q[j] += dt * qd[j];
                }
            }
        }
        plant.update(&q, &qd).unwrap();
        let sag = (plant.tip_pose().translation.vector - start.translation.vector).norm();
        (a.observer_residual().unwrap().to_vec(), sag)
    };
    let (_, sag_none) = hold_with(false, [0.0; 6]);
    assert!(sag_none < 1e-5, "the hold itself holds: {sag_none}");
    let (r, sag_plain) = hold_with(false, tau_d);
    let (_, sag_compensated) = hold_with(true, tau_d);
    let error = r
        .iter()
        .zip(&tau_d)
        .map(|(r, d)| (r - d).abs())
        .fold(0.0, f64::max);
    println!("residual {r:?}; sag {sag_plain:.2e} m without, {sag_compensated:.2e} m with");
    assert!(error < 0.01, "residual {r:?} against τ_d {tau_d:?}");
    assert!(sag_plain > 1e-3, "{sag_plain}");
    assert!(sag_compensated < 0.02 * sag_plain, "{sag_compensated}");
}

/// Encoders only: the state's q̇ is estimated from the positions, and a refused
/// sample (NaN) leaves the estimate as it was.
#[test]
fn velocities_are_estimated_from_positions_and_a_bad_sample_loses_nothing() {
    let mut a = agent(EstimationConfig {
        velocity_filter_hz: 100.0,
        ..EstimationConfig::default()
    });
    let rate = [0.2, -0.1, 0.05, 0.3, -0.2, 0.1];
    let at = |k: u64| -> Vec<f64> {
        Q.iter()
            .zip(&rate)
            .map(|(q, v)| q + v * k as f64 * 1e-3)
            .collect()
    };
    for k in 0..100 {
        a.feed_sample(k * MS, &at(k), &[], &[0.0; 6]).unwrap();
    }
    let qd = a.state().qd.clone();
    assert!(
        qd.iter().zip(&rate).all(|(e, v)| (e - v).abs() < 1e-6),
        "{qd:?}"
    );
    let mut bad = at(100);
    bad[2] = f64::NAN;
    assert!(a.feed_sample(100 * MS, &bad, &[], &[0.0; 6]).is_err());
    a.feed_sample(101 * MS, &at(101), &[], &[0.0; 6]).unwrap();
    let qd = a.state().qd.clone();
    assert!(
        qd.iter().zip(&rate).all(|(e, v)| (e - v).abs() < 1e-3),
        "after the refused sample: {qd:?}"
    );
}

#[test]
fn bad_estimation_settings_are_refused_by_name() {
    let m = model();
    let mut config = agent(EstimationConfig::default()).config().clone();
    config.estimation.observer_gain = Some(f64::NAN);
    let e = AgentCore::new(m.clone(), config.clone()).unwrap_err();
    assert!(e.to_string().contains("observer gain"), "{e}");
    config.estimation.observer_gain = None;
    config.estimation.friction = Some(arm_dynamics::JointFriction::none(5));
    let e = AgentCore::new(m, config).unwrap_err();
    assert!(e.to_string().contains("friction.viscous"), "{e}");
}

/// The UR5 carrying `tool` in its last body, as a scenario builds an arm's model.
fn model_with(tool: &RigidInertia) -> arm_dynamics::ArmModel {
    let mut m = model();
    let tip = m.tip;
    let last = m.bodies.last_mut().unwrap();
    *last = last.combined(&tool.transformed(&tip));
    m
}

fn agent_with_tool(tool: RigidInertia) -> AgentCore {
    let mut a = agent(EstimationConfig {
        tool: Some(tool),
        tare_filter_ns: Some(50 * MS),
        ..EstimationConfig::default()
    });
    // Rebuilt on the model that carries the tool.
    let config = a.config().clone();
    a = AgentCore::new(model_with(&tool), config).unwrap();
    a
}

fn report(arm: u16, mass: f64, bias: [f64; 6]) -> coop_protocol::calibration::WristReport {
    coop_protocol::calibration::WristReport {
        arm,
        bias,
        tool_mass: mass,
        tool_com: [0.004, -0.002, 0.055],
        std: [0.0; 4],
        residual: [0.0; 2],
        poses: 8,
        condition: 2.0,
    }
}

/// A wrist calibration handed to a running agent is believed at once: a raw reading
/// that is the measured bias plus the measured tool's weight reads zero, and the
/// model's gravity torques are those of an agent built with the measured tool. It
/// is refused, saying why, for another arm, a NaN, a tool 60 % off the configured
/// one, or a closed gripper — the zero and the model then stay as they were.
#[test]
fn a_wrist_calibration_is_believed_while_running_or_refused_saying_why() {
    use arm_agent::AgentInput;
    use arm_agent::CalibrationRefused;
    use coop_protocol::calibration::ArmCalibration::Wrist;
    let bias = [1.5, -2.0, 3.0, 0.05, -0.08, 0.03];
    let measured = RigidInertia {
        mass: 1.1,
        com: Vector3::new(0.004, -0.002, 0.055),
        inertia: tool().inertia,
    };
    let mut a = agent_with_tool(tool());
    a.feed_sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    let before = a.dynamics().gravity_torques().clone();
    let refusals = [
        (report(1, 1.1, bias), "arm 1"),
        (report(0, f64::NAN, bias), "tool_mass"),
        (report(0, 1.6, bias), "more than 50 % off"),
    ];
    for (r, why) in &refusals {
        let handled = a.handle(MS, AgentInput::Calibration(&Wrist(r.clone())));
        let arm_agent::AgentHandled::CalibrationRefused(e) = handled else {
            panic!("{handled:?}");
        };
        assert!(e.to_string().contains(why), "{e}");
        assert_eq!(a.dynamics().gravity_torques(), &before, "the model stays");
    }
    // A closed gripper: the sensor carries what it holds.
    a.handle(
        MS,
        AgentInput::Command(&command(1, 1, 0, GripperCommand::Close)),
    );
    let handled = a.handle(
        2 * MS,
        AgentInput::Calibration(&Wrist(report(0, 1.1, bias))),
    );
    assert_eq!(
        handled,
        arm_agent::AgentHandled::CalibrationRefused(CalibrationRefused::GripperClosed)
    );
    a.handle(
        3 * MS,
        AgentInput::Command(&command(2, 1, 0, GripperCommand::Open)),
    );
    let handled = a.handle(
        4 * MS,
        AgentInput::Calibration(&Wrist(report(0, 1.1, bias))),
    );
    assert!(handled.is_taken(), "{handled:?}");
    assert_eq!(a.stats().calibrations_applied, 1);
    assert_eq!(a.stats().calibrations_refused, 4);
    // The model: as if built with the measured tool.
    let mut fresh = agent_with_tool(measured);
    fresh.feed_sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    let diff = (a.dynamics().gravity_torques() - fresh.dynamics().gravity_torques()).norm();
    assert!(diff < 1e-9, "gravity torques {diff} off");
    assert!((a.dynamics().gravity_torques() - &before).norm() > 0.05);
    // The zero: bias plus the measured tool's weight reads nothing, here and turned
    // (the gripper closed: the tare holds still).
    a.handle(
        5 * MS,
        AgentInput::Command(&command(3, 1, 4 * MS, GripperCommand::Close)),
    );
    let raw_at = |a: &mut AgentCore, t: u64, q: &[f64; 6], extra: Vector6<f64>| {
        a.feed_sample(t, q, &[0.0; 6], &[0.0; 6]).unwrap();
        let r_tip = a.dynamics().tip_pose().rotation;
        let raw = Vector6::from(bias) + tool_weight(&measured, &r_tip, &Vector3::from(G)) + extra;
        a.feed_sample(t + MS / 2, q, &[0.0; 6], raw.as_ref())
            .unwrap();
        Vector6::from(a.state().wrench)
    };
    for (k, q) in [Q, [0.4, -1.0, 1.1, -1.6, 0.3, 1.0]].iter().enumerate() {
        let h = raw_at(&mut a, (10 + k as u64) * MS, q, Vector6::zeros());
        assert!(h.norm() < 1e-9, "pose {k}: {h}");
    }
    // Open, the tare goes on from the measured bias: a drift of the sensor's zero
    // is followed (the tare's 50 ms low-pass), with the measured tool's weight off.
    a.handle(
        20 * MS,
        AgentInput::Command(&command(4, 1, 19 * MS, GripperCommand::Open)),
    );
    let drift = Vector6::new(0.2, -0.1, 0.05, 0.004, 0.0, -0.002);
    a.feed_sample(25 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    let r_tip = a.dynamics().tip_pose().rotation;
    let raw = Vector6::from(bias) + tool_weight(&measured, &r_tip, &Vector3::from(G)) + drift;
    for k in 0..40u64 {
        a.feed_sample((30 + 25 * k) * MS, &Q, &[0.0; 6], raw.as_ref())
            .unwrap();
    }
    let h = Vector6::from(a.state().wrench);
    assert!(h.norm() < 1e-6, "the drift is followed: {h}");
    let zero = a.tare_offset().unwrap();
    assert!((zero - Vector6::from(bias) - drift).norm() < 1e-6, "{zero}");
}

fn base_report(
    arm: u16,
    xyz: [f64; 3],
    rpy: [f64; 3],
) -> coop_protocol::calibration::ArmCalibration {
    let x = arm_dynamics::dh::pose_from_xyz_rpy(xyz, rpy);
    coop_protocol::calibration::ArmCalibration::Base(coop_protocol::calibration::BaseReport {
        arm,
        correction: coop_protocol::Pose::from_isometry(&x),
        std: [1e-5, 1e-5],
        residual: [1e-5, 1e-5],
        poses: 12,
    })
}

/// A base correction handed to a running agent is believed at once, the gripper
/// closed or not (the bases calibration ends holding the object): from the next
/// state on, the tool's pose is X · the one before, the Jacobian and the gravity
/// torques are those of an agent built on the corrected base, and `base_revision`
/// says so (the state sampled before the report keeps the old revision). Refused,
/// saying why and changing nothing, for another arm, a NaN, or a correction beyond
/// `BASE_DOUBT` (30 mm, 0.1 rad).
#[test]
fn a_base_correction_is_believed_while_running_or_refused_saying_why() {
    use arm_agent::AgentInput;
    let mut a = agent(EstimationConfig::default());
    a.feed_sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    let before = (
        *a.dynamics().tip_pose(),
        a.dynamics().gravity_torques().clone(),
    );
    assert_eq!(a.state().base_revision, 0);
    let refusals = [
        (base_report(1, [0.002, 0.0, 0.0], [0.0; 3]), "arm 1"),
        (base_report(0, [f64::NAN, 0.0, 0.0], [0.0; 3]), "correction"),
        (
            base_report(0, [0.03, 0.0, 0.0], [0.0; 3]),
            "more than 0.025 m",
        ),
        (base_report(0, [0.0; 3], [0.0, 0.1, 0.0]), "0.060 rad"),
    ];
    for (r, why) in &refusals {
        let handled = a.handle(MS, AgentInput::Calibration(r));
        let arm_agent::AgentHandled::CalibrationRefused(e) = handled else {
            panic!("{handled:?}");
        };
        assert!(e.to_string().contains(why), "{e}");
        assert_eq!(a.dynamics().tip_pose(), &before.0, "the model stays");
    }
    // Closed: believed all the same.
    a.handle(
        MS,
        AgentInput::Command(&command(1, 1, 0, GripperCommand::Close)),
    );
    let (xyz, rpy) = ([0.004, -0.012, 0.002], [0.002, -0.001, 0.02]);
    let handled = a.handle(2 * MS, AgentInput::Calibration(&base_report(0, xyz, rpy)));
    assert!(handled.is_taken(), "{handled:?}");
    assert_eq!(a.stats().calibrations_applied, 1);
    assert_eq!(a.stats().calibrations_refused, 4);
    // The state sampled before the report is still the old frame's.
    assert_eq!(a.state().base_revision, 0);
    a.feed_sample(3 * MS, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    assert_eq!(a.state().base_revision, 1);
    let x = arm_dynamics::dh::pose_from_xyz_rpy(xyz, rpy);
    let moved = x * before.0;
    let got = a.state().pose.to_isometry();
    assert!((got.translation.vector - moved.translation.vector).norm() < 1e-9);
    assert!(got.rotation.angle_to(&moved.rotation) < 1e-9);
    // As if built on the corrected base.
    let mut m = model();
    m.base = x * m.base;
    let mut fresh = AgentCore::new(m, a.config().clone()).unwrap();
    fresh.feed_sample(0, &Q, &[0.0; 6], &[0.0; 6]).unwrap();
    assert_eq!(fresh.state().jacobian, a.state().jacobian);
    let diff = (a.dynamics().gravity_torques() - fresh.dynamics().gravity_torques()).norm();
    assert!(diff < 1e-9, "gravity torques {diff} off");
    assert!((a.dynamics().gravity_torques() - &before.1).norm() > 1e-3);
}
