//! Faults as deployed: the README's fault rehearsal on the main job, through real
//! processes. A link of 2 ms each way gets a command validity measured from its
//! round trip and the gains its delay leaves stable; 20 % loss at each end of each
//! message's way (36 % per message) is carried with few safe entries; a validity
//! forced shorter than the round trip holds the cell saying why, and the round trip
//! is measured from the refused commands.

use coop_protocol::task::TaskOutcome;

use crate::common;

fn both_done(m: &sim::launch::LaunchMetrics) {
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert_eq!(m.run.tasks.len(), 2, "{:#?}", m.run.tasks);
    for t in &m.run.tasks {
        assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    }
}

#[test]
fn the_main_job_over_a_two_millisecond_link_does_both_tasks() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-delay2");
    let l = common::launch("two-arm-pick-place", &out, &["--no-record", "--delay", "2"]);
    let m = &l.m;
    println!(
        "{:#?}\nvalidity {:?} ms, holds {:?}",
        m.run.tasks, m.validity_ms, m.holds_by_cause
    );
    both_done(m);
    // 2 ms each way, measured from the echoes (never the `-0` of an unmeasured one).
    assert!(m.round_trip_p50_us > 3_900.0, "{}", m.round_trip_p50_us);
    // The validity follows: past the round trip, within what the agents accept.
    for v in &m.validity_ms {
        assert!((4.0..100.0).contains(v), "{v} ms");
    }
    common::assert_every_agent_ended_safe(m);
    std::fs::remove_dir_all(&out).ok();
}

/// Measured over 4 launches: 2–6 safe entries and 1–2 holds (a stalled state, not
/// the loss), against 561 and 57 before the validity covered the loss.
const MOST_SAFE_ENTRIES: u64 = 60;

#[test]
fn the_main_job_with_a_fifth_of_every_message_dropped_at_each_end_does_both_tasks() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-drop20");
    let l = common::launch(
        "two-arm-pick-place",
        &out,
        &["--no-record", "--drop-out", "0.2", "--drop-in", "0.2"],
    );
    let m = &l.m;
    println!(
        "{:#?}\nsafe entries {}, holds {:?}, validity {:?} ms",
        m.run.tasks, m.safe_entries, m.holds_by_cause, m.validity_ms
    );
    both_done(m);
    assert!(
        m.safe_entries < MOST_SAFE_ENTRIES,
        "{} safe entries",
        m.safe_entries
    );
    // The loss is the network's between hosts: the world's link to its robots is not
    // the network (every agent saw every sample).
    assert_eq!(m.world.traffic.dropped_in + m.world.traffic.dropped_out, 0);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_validity_shorter_than_the_round_trip_holds_the_cell_saying_why() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-short-validity");
    let l = common::launch(
        "two-arm-pick-place",
        &out,
        &[
            "--no-record",
            "--delay",
            "2",
            "--command-validity",
            "3",
            "--duration",
            "3",
        ],
    );
    let m = &l.m;
    println!(
        "{:#?}\n{:?} {:?}",
        m.run.tasks, m.holds_by_cause, m.last_hold
    );
    assert_eq!(
        m.holds_by_cause.get("commands_refused"),
        Some(&1),
        "{:?}",
        m.holds_by_cause
    );
    let why = m.last_hold.as_deref().unwrap();
    assert!(
        why.starts_with("commands_refused: arm ") && why.contains("expired"),
        "{why}"
    );
    // The task submitted at 0.5 s ends with that reason, not `not_reached`.
    let t = &m.run.tasks[0];
    let r = t.reason.as_ref().expect("a reason");
    assert_eq!(
        (t.outcome, r.check.as_str()),
        (TaskOutcome::Refused, "cell_holding")
    );
    assert!(r.detail.contains("commands_refused"), "{r:?}");
    // Measured from the refused commands' echoes.
    assert!(m.round_trip_p50_us > 3_900.0, "{}", m.round_trip_p50_us);
    std::fs::remove_dir_all(&out).ok();
}
