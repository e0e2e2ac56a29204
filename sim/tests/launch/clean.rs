//! `sim launch two-arm-carry`: world, two agents and the coordinator as separate
//! processes over Zenoh on loopback, at 1 kHz in real time.

use crate::common;

#[test]
fn two_arm_carry_as_processes_tracks_and_squeezes_within_bounds() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-clean");
    let m = common::launch("two-arm-carry", &out, &[]);
    // The bounds: absolute position RMS < 1 mm, internal force RMS < 2 N (on
    // a machine that did not stall: no software keeps them through 11 ms stalls of
    // SCHED_FIFO processes); always: the task ran to its end and the box was neither
    // dropped (the static sag on the compliant grasps is about 1.1 mm) nor crushed.
    assert!(!m.interrupted);
    common::assert_carried(&m, common::Carried::clean());
    // Stated small fraction, on a machine that does not stall: at most 5 % of agent
    // cycles without the command of their own state in time (measured 0.3–3 % on a
    // 2-core machine), at most two safe-mode entries (an
    // 8 ms stall each; seen in about one run in five) and a hold for each; at the end every agent obeyed
    // the coordinator's stop.
    let quiet = common::quiet_machine(&m);
    if quiet {
        assert!(
            m.missed_deadline_fraction < 0.05,
            "{}",
            m.missed_deadline_fraction
        );
        assert!(m.holds <= 2, "{}", m.holds);
        assert!(m.safe_entries <= 2, "{}", m.safe_entries);
        assert!(m.agents.iter().all(|a| a.stops == 1), "{:?}", m.agents);
    }
    assert!(m.loop_latency_p50_us > 0.0 && m.loop_latency_p99_us >= m.loop_latency_p50_us);
    assert_eq!(m.dropped_in + m.dropped_out + m.blacked_out, 0);
    // The record: every state and command as the coordinator saw them, its status
    // every cycle, the world's truth every 10 cycles; all readable JSON. (A stalling
    // machine delivers fewer states: once 5002 of ~6000 with 11.8 ms stalls.)
    let most = if quiet { 5500 } else { 4000 };
    let topics = common::mcap_topics(&out.join("run.mcap"));
    for t in [
        "/arm/0/state",
        "/arm/1/state",
        "/arm/0/command",
        "/arm/1/command",
    ] {
        assert!(topics[t] > most, "{t}: {topics:?}");
    }
    assert!(topics["/coordinator/status"] > most, "{topics:?}");
    assert!(topics["/world/truth"] > 550, "{topics:?}");
    assert!(out.join("report.png").metadata().unwrap().len() > 10_000);
    std::fs::remove_dir_all(&out).ok();
}
