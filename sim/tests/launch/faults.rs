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

/// The map as deployed: one launch per cell, the outcome of each in its table. Without
/// a remedy two-arm-carry is carried at 0 ms and trips at 2 ms one way, as in
/// simulated time (docs/robustness.md, "The map as deployed").
#[test]
fn the_launch_sweep_maps_each_cell_through_real_processes() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-sweep");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "sweep",
            "--launch",
            "--delay",
            "0,2",
            "--loss",
            "20",
            "--duration",
            "3",
        ])
        .arg(common::scenario_path("two-arm-carry"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let csv = std::fs::read_to_string(out.join("launch-sweep.csv")).unwrap();
    println!("{csv}");
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    // 20 % at each end: 36 % of the messages.
    assert_eq!((rows[0][0], rows[0][1], rows[0][2]), ("0", "20", "36.00"));
    assert_eq!(rows[0][3], "carried", "{csv}");
    assert!(rows[1][3].starts_with("tripped"), "{csv}");
    let md = std::fs::read_to_string(out.join("launch-sweep.md")).unwrap();
    assert!(md.contains("| 2 ms | tripped"), "{md}");
    std::fs::remove_dir_all(&out).ok();
}
