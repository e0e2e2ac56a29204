//! The coordinator core: it validates state messages, waits for every arm, and its
//! commands echo the state they answer with a deadline on the agent's clock.

mod common;

use common::{arm_state, two_arm_config};
use coop_protocol::{ArmState, MessageError};
use coordinator::{CoordinatorCore, InternalSchedule, StateRejected, StepError, Trajectory};
use nalgebra::{UnitQuaternion, Vector3};

fn state(arm: u16, seq: u64, sample: u64, y: f64) -> ArmState {
    let mut s = arm_state(
        arm,
        seq,
        sample,
        y,
        0.0,
        [0.0, 0.0, 9.81, 0.0, 0.0, 0.0],
        [0.0; 6],
    );
    s.send_time_ns = sample;
    s
}

fn core() -> CoordinatorCore {
    let config = two_arm_config();
    let hold = Trajectory::hold(Vector3::new(0.0, 0.0, 0.3), UnitQuaternion::identity());
    CoordinatorCore::new(config, hold, InternalSchedule::new(1, vec![]).unwrap()).unwrap()
}

#[test]
fn waits_for_every_arm_then_answers_each_state() {
    let mut c = core();
    c.handle_state(0, &state(0, 7, 1_000, -0.2)).unwrap();
    assert_eq!(c.step(0).unwrap_err(), StepError::Waiting(1));
    c.handle_state(0, &state(1, 3, 2_000, 0.2)).unwrap();
    let cmds = c.step(5_000).unwrap().to_vec();
    assert_eq!(
        (
            cmds[0].state_seq,
            cmds[0].state_sample_time_ns,
            cmds[0].deadline_ns
        ),
        (7, 1_000, 3_001_000)
    );
    assert_eq!(
        (
            cmds[1].state_seq,
            cmds[1].state_sample_time_ns,
            cmds[1].deadline_ns
        ),
        (3, 2_000, 3_002_000)
    );
    assert_eq!(cmds[0].seq, 1);
    // Holding still at the reference: d = μ (gravity only), nothing else.
    assert!(
        (cmds[0].d[2] - 9.81).abs() < 1e-9 && cmds[0].d[0].abs() < 1e-9,
        "{:?}",
        cmds[0].d
    );
    assert_eq!(c.step(6_000).unwrap()[0].seq, 2);
}

#[test]
fn bad_states_are_refused_counted_and_do_not_replace_good_ones() {
    let mut c = core();
    c.handle_state(0, &state(0, 5, 0, -0.2)).unwrap();
    assert_eq!(
        c.handle_state(0, &state(4, 1, 0, 0.0)),
        Err(StateRejected::UnknownArm(4))
    );
    assert_eq!(
        c.handle_state(0, &state(0, 5, 0, -0.2)),
        Err(StateRejected::OutOfOrder {
            arm: 0,
            last: 5,
            got: 5
        })
    );
    assert_eq!(
        c.handle_state(0, &state(0, 4, 0, -0.2)),
        Err(StateRejected::OutOfOrder {
            arm: 0,
            last: 5,
            got: 4
        })
    );
    let mut nan = state(0, 6, 0, -0.2);
    nan.mu[1] = f64::NAN;
    assert_eq!(
        c.handle_state(0, &nan),
        Err(StateRejected::Malformed {
            arm: 0,
            error: MessageError::NotFinite { field: "mu" }
        })
    );
    let mut short = state(1, 1, 0, 0.2);
    short.q.pop();
    assert!(matches!(
        c.handle_state(0, &short),
        Err(StateRejected::Malformed {
            arm: 1,
            error: MessageError::Size { field: "q", .. }
        })
    ));
    let mut old = state(1, 1, 0, 0.2);
    old.version = 0;
    assert!(matches!(
        c.handle_state(0, &old),
        Err(StateRejected::Malformed {
            error: MessageError::Version { got: 0 },
            ..
        })
    ));
    assert_eq!(c.rejected_states(), 6);
    assert_eq!(c.latest_states()[0].as_ref().unwrap().seq, 5);
    let mut singular = state(1, 2, 0, 0.2);
    singular.health.singular = true;
    c.handle_state(0, &singular).unwrap();
    assert_eq!(c.step(0).unwrap_err(), StepError::Singular(1));
}

/// Every float of a state, set to NaN, +∞ or −∞ in turn: refused with the field named,
/// counted, and the commands keep coming from the last good data, finite.
#[test]
fn a_non_finite_number_in_any_field_is_refused_and_never_reaches_a_command() {
    let mut c = core();
    c.handle_state(0, &state(0, 1, 0, -0.2)).unwrap();
    c.handle_state(0, &state(1, 1, 0, 0.2)).unwrap();
    c.step(0).unwrap();
    let good = state(0, 1, 0, -0.2);
    type Field = (&'static str, fn(&mut ArmState) -> &mut [f64]);
    let fields: [Field; 9] = [
        ("q", |s| &mut s.q[..]),
        ("qd", |s| &mut s.qd[..]),
        ("pose", |s| &mut s.pose.position[..]),
        ("pose", |s| &mut s.pose.orientation[..]),
        ("twist", |s| &mut s.twist[..]),
        ("jacobian", |s| &mut s.jacobian[..]),
        ("lambda", |s| &mut s.lambda[..]),
        ("mu", |s| &mut s.mu[..]),
        ("wrench", |s| &mut s.wrench[..]),
    ];
    let mut seq = 2;
    let mut tried = 0u64;
    for (name, field) in fields {
        let n = field(&mut good.clone()).len();
        for i in 0..n {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut s = good.clone();
                s.seq = seq;
                seq += 1;
                field(&mut s)[i] = bad;
                match c.handle_state(1_000, &s) {
                    Err(StateRejected::Malformed { arm: 0, error }) => {
                        let text = error.to_string();
                        assert!(text.contains(name), "{name}[{i}] = {bad}: {text}");
                    }
                    other => panic!("{name}[{i}] = {bad}: {other:?}"),
                }
                tried += 1;
                let cmds = c.step(1_000).unwrap();
                assert!(cmds.iter().all(|m| m.d.iter().all(|x| x.is_finite())));
            }
        }
    }
    assert_eq!(c.rejected_states(), tried);
    assert!(tried > 200, "{tried}");
}
