//! A scheduled outage (`--blackout arm=1,at=2.5s,for=100ms`, cut by the coordinator):
//! arm 1's agent goes to its local safe mode, the cell holds, and when the link is back
//! the cell resyncs and finishes the task; the outage is counted.

use crate::common;

#[test]
fn a_100_ms_outage_of_one_arm_holds_the_cell_and_the_task_resumes() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-blackout");
    let l = common::launch(
        "two-arm-carry",
        &out,
        &["--no-record", "--blackout", "arm=1,at=2.5s,for=100ms"],
    );
    let m = &l.m;
    // One hold for the one outage (more only if the machine stalled for 10 ms).
    coop_testkit::gate::when_steady("launch::blackout", "one hold", &l.canary, || {
        assert_eq!(m.holds, 1, "one hold for the one outage");
    });
    assert!(m.holds >= 1, "the outage did not hold the cell");
    let arm1 = &m.agents[1];
    assert!(arm1.stats.safe_entries >= 1, "{arm1:?}");
    assert!(m.blacked_out > 50, "{}", m.blacked_out);
    // The task finished (the task clock stopped during the hold), the agents
    // followed to the end (each obeyed the final stop); neither dropped nor
    // crushed, errors bounded (measured over 5 runs: position RMS 1.08–1.09 mm, max
    // 7.9–8.0 mm, internal force RMS 1.0–1.1 N, max 8.3–10.5 N, from the outage and
    // its resync; bounds with margin: stable and bounded, not accurate).
    common::assert_carried(
        "launch::blackout",
        &l,
        common::Carried {
            task_s: 6.0,
            position_rms_m: 2e-3,
            internal_force_rms_n: 2.0,
            position_max_m: Some(12e-3),
            internal_force_max_n: Some(20.0),
            drop_m: 3e-3,
            accuracy: false,
        },
    );
    std::fs::remove_dir_all(&out).ok();
}
