//! The coordinator knows when its commands are not applied: the agents echo the last
//! command they refused, the round trip is measured from it as from an accepted one,
//! the validity follows the measured link, and an arm whose newest commands are
//! refused for a reason of the link makes the cell hold, saying so.

mod common;

use common::{Feed, arm_state, holding_core, tick, two_arm_config};
use coop_protocol::{ArmState, CellMode, CommandEcho, RefusalEcho, RefusalKind};
use coordinator::{CoordinatorCore, Event, Validity};

const MS: u64 = 1_000_000;

fn core(validity: Validity) -> CoordinatorCore {
    let mut config = two_arm_config();
    config.validity = validity;
    holding_core(config, [0.0, 0.0, 0.3])
}

fn state(arm: u16, seq: u64, sample: u64) -> ArmState {
    let y = if arm == 0 { -0.2 } else { 0.2 };
    arm_state(arm, seq, sample, y, 0.0, [0.0; 6], [0.0; 6])
}

const MEASURED: Validity = Validity::Measured {
    min_ns: 3 * MS,
    max_ns: 100 * MS,
};

/// Runs both arms for `periods` at 1 kHz over a link of `one_way` each way; each
/// state echoes the newest command that reached its agent, refused when it arrived
/// past its deadline (as the agent's rule 2 does). Returns every event.
fn run(c: &mut CoordinatorCore, periods: u64, one_way: u64) -> Vec<Event> {
    let mut events = Vec::new();
    // Commands in flight: (arrives at, command).
    let mut flight: Vec<(u64, coop_protocol::ArmCommand)> = Vec::new();
    let mut echo = [CommandEcho::default(); 2];
    let mut refused: [Option<RefusalEcho>; 2] = [None; 2];
    for k in 1..=periods {
        let now = k * MS;
        // Commands that reached their agent by now.
        flight.retain(|(at, cmd)| {
            if *at > now {
                return true;
            }
            let i = cmd.arm as usize;
            if *at > cmd.deadline_ns {
                refused[i] = Some(RefusalEcho {
                    seq: cmd.seq,
                    send_time_ns: cmd.send_time_ns,
                    receive_time_ns: *at,
                    kind: RefusalKind::Expired,
                    late_ns: at.saturating_sub(cmd.deadline_ns),
                });
            } else {
                echo[i] = CommandEcho {
                    seq: cmd.seq,
                    send_time_ns: cmd.send_time_ns,
                    receive_time_ns: *at,
                };
            }
            false
        });
        // One clock for both sides here: the state sampled now arrives one_way later;
        // modelled by handing it over now with its echo, and the command back
        // after 2 × one_way.
        let states: Vec<ArmState> = (0..2u16)
            .map(|i| {
                let mut s = state(i, k, now);
                s.send_time_ns = now;
                s.echo = echo[i as usize];
                s.refused = refused[i as usize];
                s
            })
            .collect();
        let out = tick(c, now + one_way, &states);
        for cmd in out.commands {
            flight.push((now + 2 * one_way, cmd));
        }
        events.extend(out.events);
    }
    events
}

#[test]
fn a_link_slower_than_the_floor_gets_a_validity_from_its_refused_commands() {
    let mut c = core(MEASURED);
    // 2 ms each way: every command valid 3 ms would arrive 1 ms late.
    let events = run(&mut c, 300, 2 * MS);
    let link = c.arms()[0].link;
    let rtt = link
        .rtt_ns
        .expect("a round trip measured from the refusals");
    assert!((3.9e6..4.1e6).contains(&rtt), "{rtt}");
    let v = c.arms()[0].validity_ns;
    assert!(v > 4 * MS && v < 8 * MS, "{v}");
    // The cell never held: the first refusals' trips set the validity within a few
    // periods, well inside the 20 ms a refusal may last.
    assert!(
        !events.iter().any(|e| matches!(
            e,
            Event::ModeChanged {
                to: CellMode::Holding,
                ..
            }
        )),
        "{events:?}"
    );
    assert_eq!(c.mode(), CellMode::Running);
    assert!(c.hold_reason().is_none());
}

#[test]
fn commands_refused_for_longer_than_the_limit_make_the_cell_hold_and_say_why() {
    // Fixed 3 ms over a 4 ms round trip: every command expires.
    let mut c = core(Validity::Fixed(3 * MS));
    let events = run(&mut c, 60, 2 * MS);
    let held_at = events.iter().find_map(|e| match e {
        Event::Held { at_ns, arm, cause } => Some((*at_ns, *arm, *cause)),
        _ => None,
    });
    let (at, arm, cause) = held_at.expect("a hold");
    assert_eq!(arm, 0);
    assert_eq!(cause.code(), "commands_refused");
    // Refused from the first echo (~5 ms) for more than 20 ms.
    assert!((25 * MS..32 * MS).contains(&at), "held at {at}");
    assert_eq!(c.mode(), CellMode::Holding);
    let why = c.hold_reason().unwrap();
    assert!(
        why.starts_with("commands_refused: arm 0, expired, 1.0 ms after their validity"),
        "{why}"
    );
    assert_eq!(c.status(70 * MS).hold.as_deref(), Some(why.as_str()));
    assert_eq!(c.stats().holds_by_cause.get("commands_refused"), 1);
}

#[test]
fn refusals_that_are_not_the_links_do_not_hold_the_cell() {
    // Safe-mode acknowledgements, the emergency stop and robot faults have rules of
    // their own: a refusal for them is not a sick link.
    let mut c = core(MEASURED);
    run(&mut c, 5, 0);
    for k in 6..60u64 {
        let states: Vec<ArmState> = (0..2u16)
            .map(|i| {
                let mut s = state(i, k, k * MS);
                s.refused = Some(RefusalEcho {
                    seq: 1,
                    send_time_ns: k * MS,
                    receive_time_ns: k * MS,
                    kind: RefusalKind::NotAcknowledgingSafe,
                    late_ns: 0,
                });
                s
            })
            .collect();
        tick(&mut c, k * MS, &states);
    }
    // (The refusals were taken: they are this coordinator's commands.)
    assert!(c.arms()[0].refusal.is_some(), "{:?}", c.arms()[0]);
    assert_eq!(c.mode(), CellMode::Running);
}

#[test]
fn the_timer_table_names_what_the_coordinator_waits_for() {
    use coordinator::Timer;
    let mut c = core(MEASURED);
    assert_eq!(c.next_timer(), None, "nothing before an input");
    run(&mut c, 3, 0);
    // Every arm answered: the next deadline, 1.5 periods past the last command.
    let (timer, at) = c.next_timer().unwrap();
    assert_eq!(timer, Timer::Deadline);
    assert!(at > 3 * MS, "{at}");
    // A state arrives: its arm is pending, due at once.
    let _ = c.feed_state(3 * MS + MS / 2, &state(0, 4, 3 * MS + MS / 2));
    assert_eq!(c.next_timer(), Some((Timer::Answer, 3 * MS + MS / 2)));
    c.feed_timeout(3 * MS + MS / 2);
    // Leaving: the orderly stops, one period apart.
    c.feed_close(4 * MS);
    assert_eq!(c.next_timer(), Some((Timer::Stop, 5 * MS)));
}

#[test]
fn a_fixed_validity_shorter_than_the_round_trip_is_said_once_per_arm_with_its_remedy() {
    let mut c = core(Validity::Fixed(3 * MS));
    // 2 ms each way: a 4 ms round trip against a 3 ms validity.
    let events = run(&mut c, 1600, 2 * MS);
    let said: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            Event::ValidityShort { short, .. } => Some(*short),
            _ => None,
        })
        .collect();
    assert_eq!(said.len(), 2, "{said:?}");
    for (arm, s) in said.iter().enumerate() {
        assert_eq!((s.arm, s.fixed, s.validity_ns), (arm as u16, true, 3 * MS));
        assert!((3.9e6..4.1e6).contains(&(s.p99_ns as f64)), "{s}");
        assert!(s.to_string().contains("--command-validity"), "{s}");
    }
    // Every echoed command's trip is in the core's histograms (refused ones too).
    let trips = c.round_trips().of(0);
    assert!(trips.count() > 1500, "{}", trips.count());
    assert!(
        (trips.summary().p50_us - 4000.0).abs() < 20.0,
        "{:?}",
        trips.summary()
    );
}

#[test]
fn a_measured_validity_that_fits_the_link_is_never_said_short() {
    let mut c = core(MEASURED);
    let events = run(&mut c, 1600, 2 * MS);
    assert!(
        !events
            .iter()
            .any(|e| matches!(e, Event::ValidityShort { .. })),
        "{events:?}"
    );
    assert!(c.round_trips().of(1).count() > 1500);
}

#[test]
fn a_state_on_another_arms_key_is_refused_and_changes_nothing() {
    use coordinator::{CoordinatorInput, StateRejected};
    let mut c = core(MEASURED);
    let impostor = CoordinatorInput::State {
        on: 1,
        state: state(0, 1, MS),
    };
    let handled = c.handle(MS, &impostor);
    let refusal = handled.refusal().expect("refused");
    assert_eq!(refusal.kind(), "arm_mismatch");
    assert!(
        matches!(refusal, StateRejected::WrongKey { on: 1, arm: 0 }),
        "{refusal:?}"
    );
    assert_eq!(refusal.to_string(), "state of arm 0 on arm 1's key");
    assert!(c.latest_state(0).is_none() && c.latest_state(1).is_none());
    assert_eq!(c.stats().states_refused.get("arm_mismatch"), 1);
    assert_eq!(c.stats().states_accepted, 0);
    let events = common::drain(&mut c).events;
    assert!(
        events.iter().any(|e| matches!(
            e,
            Event::StateRefused {
                error: StateRejected::WrongKey { .. },
                ..
            }
        )),
        "{events:?}"
    );
}
