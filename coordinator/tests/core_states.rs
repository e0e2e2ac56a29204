//! The coordinator core: it validates state messages, answers each arm on its
//! state's arrival (or every arm at once when all are in, gathered; or at the
//! deadline), and its commands echo the state they answer with a deadline on the
//! agent's clock.

mod common;

use common::{Feed, arm_state, drain, tick, two_arm_config};
use coop_protocol::{ArmState, CommandMode, MessageError};
use coordinator::{
    Answering, CoordinatorCore, Event, InternalSchedule, StateRejected, StepError, Trajectory,
};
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
    core_answering(Answering::OnArrival)
}

fn core_answering(answer: Answering) -> CoordinatorCore {
    let mut config = two_arm_config();
    config.timing.answer = answer;
    let hold = Trajectory::hold(Vector3::new(0.0, 0.0, 0.3), UnitQuaternion::identity());
    CoordinatorCore::new(config, hold, InternalSchedule::new(1, vec![]).unwrap()).unwrap()
}

#[test]
fn gathered_waits_for_every_arm_then_answers_each_state() {
    let mut c = core_answering(Answering::Gathered);
    c.feed_state(0, &state(0, 7, 1_000, -0.2)).unwrap();
    // Arm 1 has not reported: no step, only the deadline to wake at.
    assert!(drain(&mut c).commands.is_empty());
    assert_eq!(c.poll_timeout(), Some(1_500_000));
    c.feed_state(5_000, &state(1, 3, 2_000, 0.2)).unwrap();
    // Every state in: the step is due now, and runs when the shell says so.
    assert_eq!(c.poll_timeout(), Some(5_000));
    assert!(drain(&mut c).commands.is_empty());
    c.feed_timeout(5_000);
    let out = drain(&mut c);
    assert_eq!(
        out.stepped(),
        Some(false),
        "stepped on every state, not the deadline"
    );
    let cmds = out.commands;
    assert_eq!(
        (
            cmds[0].state_seq,
            cmds[0].state_sample_time_ns,
            cmds[0].deadline_ns,
            cmds[0].send_time_ns
        ),
        (7, 1_000, 3_001_000, 5_000)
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
    // One arm of the next period: gathered, it waits for the other.
    assert!(
        tick(&mut c, 6_000, &[state(0, 8, 6_000, -0.2)])
            .commands
            .is_empty()
    );
    let next = tick(&mut c, 6_300, &[state(1, 4, 6_000, 0.2)]);
    assert_eq!(next.commands.len(), 2);
    assert_eq!(next.commands[0].seq, 2);
    assert_eq!((c.stats().steps, c.stats().answers), (2, 0));
}

#[test]
fn on_arrival_each_arm_is_answered_as_its_state_arrives() {
    let mut c = core();
    // The first state alone: the cell cannot start without arm 1 (a failed step).
    c.feed_state(0, &state(0, 7, 1_000, -0.2)).unwrap();
    assert_eq!(c.poll_timeout(), Some(0), "due at once");
    let out = tick(&mut c, 0, &[]);
    assert!(out.commands.is_empty());
    assert_eq!(c.stats().failed_steps, 1);
    // Arm 1's state: the step that starts the cell answers both (arm 0 went
    // unanswered).
    let out = tick(&mut c, 5_000, &[state(1, 3, 2_000, 0.2)]);
    assert_eq!(out.stepped(), Some(false));
    let answered: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(answered, [(0, 7), (1, 3)]);
    // The next period: arm 0 first — a step (it was answered in this cycle), its
    // command at once and to it alone.
    let out = tick(&mut c, 1_005_000, &[state(0, 8, 1_001_000, -0.2)]);
    assert_eq!(out.stepped(), Some(false));
    let first: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(first, [(0, 8)]);
    assert_eq!(out.commands[0].send_time_ns, 1_005_000);
    let first_seq = out.commands[0].seq;
    // Arm 1, 0.3 ms later: an answer within the cycle, no step.
    let out = tick(&mut c, 1_305_000, &[state(1, 4, 1_302_000, 0.2)]);
    assert_eq!(out.stepped(), None, "an answer is not a step");
    let second: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(second, [(1, 4)]);
    assert_eq!(out.commands[0].send_time_ns, 1_305_000);
    assert!(
        out.commands[0].seq > first_seq,
        "sequence numbers still rise"
    );
    // Holding still: d = μ, as a step gives.
    assert!(
        (out.commands[0].d[2] - 9.81).abs() < 1e-9 && out.commands[0].d[0].abs() < 1e-9,
        "{:?}",
        out.commands[0].d
    );
    assert_eq!((c.stats().steps, c.stats().answers), (2, 1));
    // Arm 0 again, and arm 1's next state is lost: a new cycle for arm 0, and arm 1,
    // 1.5 periods after its last command, answered from its latest state moved to
    // then (a deadline answer).
    let out = tick(&mut c, 2_005_000, &[state(0, 9, 2_001_000, -0.2)]);
    let alone: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(alone, [(0, 9)]);
    assert_eq!(
        c.poll_timeout(),
        Some(1_305_000 + 1_500_000),
        "arm 1's deadline"
    );
    let out = tick(&mut c, 2_805_000, &[]);
    assert_eq!(out.stepped(), None, "an answer, not a step");
    let late: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(late, [(1, 4)]);
    assert_eq!(c.stats().deadline_steps, 1);
    // Arm 1's state still counts as not answered in the cycle: when its next one
    // comes it is an answer, and arm 0's next state begins the next cycle.
    let out = tick(&mut c, 2_905_000, &[state(1, 5, 2_902_000, 0.2)]);
    assert_eq!(out.stepped(), None);
    let out = tick(&mut c, 3_005_000, &[state(0, 10, 3_001_000, -0.2)]);
    assert_eq!(out.stepped(), Some(false));
    let first: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
    assert_eq!(first, [(0, 10)]);
}

#[test]
fn without_every_state_the_deadline_step_reports_the_missing_arm() {
    for answer in [Answering::OnArrival, Answering::Gathered] {
        let mut c = core_answering(answer);
        c.feed_state(0, &state(0, 1, 0, -0.2)).unwrap();
        // On arrival the state is answered at once — by a step that cannot start the
        // cell without arm 1; gathered, nothing happens before the deadline.
        let attempts = (answer == Answering::OnArrival) as u64;
        c.feed_timeout(if attempts == 1 { 0 } else { 1_000_000 });
        let early = drain(&mut c).events;
        assert_eq!(c.stats().failed_steps, attempts, "{answer:?}");
        c.feed_timeout(1_500_000);
        let out = drain(&mut c);
        assert!(out.commands.is_empty());
        assert!(
            early.iter().chain(&out.events).any(|e| matches!(
                e,
                Event::StepFailed {
                    error: StepError::Waiting(1),
                    ..
                }
            )),
            "{answer:?}: {early:?} {:?}",
            out.events
        );
        // The same reason is reported once, not every period.
        assert_eq!(c.stats().failed_steps, attempts + 1);
        c.feed_timeout(3_000_000);
        assert!(drain(&mut c).events.is_empty());
        assert_eq!(c.stats().failed_steps, attempts + 2);
    }
}

#[test]
fn bad_states_are_refused_counted_and_do_not_replace_good_ones() {
    let mut c = core();
    c.feed_state(0, &state(0, 5, 0, -0.2)).unwrap();
    assert_eq!(
        c.feed_state(0, &state(4, 1, 0, 0.0)),
        Err(StateRejected::UnknownArm(4))
    );
    assert_eq!(
        c.feed_state(0, &state(0, 5, 0, -0.2)),
        Err(StateRejected::OutOfOrder {
            arm: 0,
            last: 5,
            got: 5
        })
    );
    assert_eq!(
        c.feed_state(0, &state(0, 4, 0, -0.2)),
        Err(StateRejected::OutOfOrder {
            arm: 0,
            last: 5,
            got: 4
        })
    );
    let mut nan = state(0, 6, 0, -0.2);
    nan.mu[1] = f64::NAN;
    assert_eq!(
        c.feed_state(0, &nan),
        Err(StateRejected::Malformed {
            arm: 0,
            error: MessageError::NotFinite { field: "mu" }
        })
    );
    let mut short = state(1, 1, 0, 0.2);
    short.q.pop();
    assert!(matches!(
        c.feed_state(0, &short),
        Err(StateRejected::Malformed {
            arm: 1,
            error: MessageError::Size { field: "q", .. }
        })
    ));
    let mut old = state(1, 1, 0, 0.2);
    old.version = 0;
    assert!(matches!(
        c.feed_state(0, &old),
        Err(StateRejected::Malformed {
            error: MessageError::Version { got: 0 },
            ..
        })
    ));
    assert_eq!(c.stats().states_refused.total(), 6);
    assert_eq!(c.stats().states_refused.get("out_of_order"), 2);
    assert_eq!(c.latest_state(0).unwrap().seq, 5);
    // Each refusal is an event too.
    let refused = drain(&mut c)
        .events
        .iter()
        .filter(|e| matches!(e, Event::StateRefused { .. }))
        .count();
    assert_eq!(refused, 6);
    let mut singular = state(1, 2, 0, 0.2);
    singular.health.singular = true;
    let out = tick(&mut c, 0, &[singular]);
    assert!(out.commands.is_empty());
    assert!(out.events.iter().any(|e| matches!(
        e,
        Event::StepFailed {
            error: StepError::Singular(1),
            ..
        }
    )));
}

/// Every float of a state, set to NaN, +∞ or −∞ in turn: refused with the field named,
/// counted, and the commands keep coming from the last good data, finite.
#[test]
fn a_non_finite_number_in_any_field_is_refused_and_never_reaches_a_command() {
    let mut c = core();
    tick(&mut c, 0, &[state(0, 1, 0, -0.2), state(1, 1, 0, 0.2)]);
    let good = state(0, 1, 0, -0.2);
    let mut now = 0;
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
                now += 2_000_000;
                match c.feed_state(now, &s) {
                    Err(StateRejected::Malformed { arm: 0, error }) => {
                        let text = error.to_string();
                        assert!(text.contains(name), "{name}[{i}] = {bad}: {text}");
                    }
                    other => panic!("{name}[{i}] = {bad}: {other:?}"),
                }
                tried += 1;
                // Arm 1 reports: the step answers it, and arm 0 (which sent nothing
                // usable) from its last good state.
                let out = tick(&mut c, now, &[state(1, seq, now, 0.2)]);
                seq += 1;
                assert_eq!(out.stepped(), Some(false));
                // (Arm 0's last command is 2 ms old: it is overdue.)
                let to: Vec<_> = out.commands.iter().map(|m| (m.arm, m.state_seq)).collect();
                assert_eq!(to, [(0, 1), (1, seq - 1)]);
                assert!(
                    out.commands
                        .iter()
                        .all(|m| m.d.iter().all(|x| x.is_finite()))
                );
            }
        }
    }
    assert_eq!(c.stats().states_refused.total(), tried);
    assert!(tried > 200, "{tried}");
}

#[test]
fn leaving_sends_every_arm_that_reported_a_stop_three_times_one_period_apart() {
    let mut c = core();
    tick(&mut c, 0, &[state(0, 1, 0, -0.2), state(1, 1, 0, 0.2)]);
    c.feed_close(1_000_000);
    let first = drain(&mut c).commands;
    assert_eq!(first.len(), 2);
    assert!(
        first
            .iter()
            .all(|m| m.mode == CommandMode::Stop && m.d == [0.0; 6])
    );
    assert_eq!(c.poll_timeout(), Some(2_000_000));
    // States still come in (each stop answers the newest); no step runs.
    c.feed_state(1_500_000, &state(0, 2, 1_400_000, -0.2))
        .unwrap();
    c.feed_state(1_500_000, &state(1, 2, 1_400_000, 0.2))
        .unwrap();
    assert!(drain(&mut c).commands.is_empty());
    c.feed_timeout(2_000_000);
    let second = drain(&mut c).commands;
    assert_eq!(second[0].state_seq, 2);
    assert!(second[0].seq > first[0].seq);
    c.feed_timeout(3_000_000);
    let out = drain(&mut c);
    assert_eq!(out.commands.len(), 2);
    assert!(out.events.iter().any(|e| matches!(e, Event::Closed { .. })));
    assert!(c.is_closed());
    assert_eq!(c.poll_timeout(), None);
    assert_eq!((c.stats().stops, c.stats().steps), (6, 1));
}

#[test]
fn the_status_reports_unmeasured_links_with_their_sentinels() {
    let mut c = core();
    c.feed_state(0, &state(0, 1, 0, -0.2)).unwrap();
    let s = c.status(1_000);
    // Arm 1 never reported: age u64::MAX; no echo yet: round trip −1 (a real).
    assert_eq!(s.links[1].age_ns, u64::MAX);
    assert_eq!(s.links[0].rtt_ns, -1.0);
    assert!(s.links[0].age_ns < 1_000_000);
    assert_eq!(s.mode, coop_protocol::CellMode::Starting);
}

/// Both arms' states at one instant, arm 1's tool `dx` along x and on base revision
/// `revision`.
fn pair(seq: u64, t: u64, dx: f64, revision: u32) -> [ArmState; 2] {
    let mut right = state(1, seq, t, 0.2);
    right.pose.position[0] += dx;
    right.base_revision = revision;
    [state(0, seq, t, -0.2), right]
}

/// Absolute x of the reference and of the object's estimate after the states of
/// 5 ms each, arm 1's tool jumping 4 mm along x at 20 ms (`revision`: whether its
/// base revision grows there).
fn jump(revision: u32) -> (Vec<(f64, f64)>, Vec<Event>) {
    let mut c = core_answering(Answering::Gathered);
    let mut trace = Vec::new();
    let mut events = Vec::new();
    for k in 1..=400u64 {
        let t = k * 5_000_000;
        let (dx, r) = if t >= 20_000_000 {
            (0.004, revision)
        } else {
            (0.0, 0)
        };
        let out = tick(&mut c, t, &pair(k, t, dx, r));
        events.extend(out.events);
        let estimate = c.controller().state().absolute_pose().translation.x;
        trace.push((c.reference().position.x, estimate));
    }
    (trace, events)
}

/// An arm whose states come on a corrected base (`base_revision` grew: its agent
/// believes a bases calibration) moves the object's estimate without moving the
/// object. The core re-anchors: that step's reference is the new estimate (no step
/// in the error), then it blends back onto the task (minimum jerk, the resync's
/// 0.5 s), said once as `BaseCorrected` and counted. The same jump without a new
/// revision is an error of the loop from its first step (the reference stays).
#[test]
fn a_corrected_base_re_anchors_the_reference_where_the_object_is_estimated() {
    let (trace, events) = jump(1);
    let at = 3; // the step of 20 ms
    let (r, e) = trace[at];
    assert!((e - 0.002).abs() < 1e-9, "the estimate moves by half: {e}");
    assert!(
        (r - e).abs() < 1e-9,
        "the reference starts at it: {r} vs {e}"
    );
    let corrected: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            Event::BaseCorrected { arm, revision, .. } => Some((*arm, *revision)),
            _ => None,
        })
        .collect();
    assert_eq!(corrected, [(1, 1)]);
    // Back on the task (x = 0) once the blend is over, smoothly: no step of more
    // than a minimum-jerk's over one period.
    let worst = trace[at..]
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.002 * 1.875 * 0.005 / 0.5 * 1.01, "step {worst}");
    let (r_end, _) = trace[at + 110];
    assert!(r_end.abs() < 1e-12, "back on the task: {r_end}");

    let (trace, events) = jump(0);
    assert_eq!(
        trace[at].0, 0.0,
        "without a new revision the reference stays"
    );
    assert!(
        !events
            .iter()
            .any(|e| matches!(e, Event::BaseCorrected { .. }))
    );
}
