//! `sim launch two-arm-carry`: world, two agents and the coordinator as separate
//! processes over Zenoh on loopback, at 1 kHz in real time.

use crate::common;

const TEST: &str = "launch::clean";

#[test]
fn two_arm_carry_as_processes_tracks_and_squeezes_within_bounds() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-clean");
    let l = common::launch("two-arm-carry", &out, &[]);
    let m = &l.m;
    // The bounds: absolute position RMS < 1 mm, internal force RMS < 2 N (on
    // a machine the canary found quiet: no software keeps them through 11 ms stalls
    // of SCHED_FIFO processes); always: the task ran to its end and the box was
    // neither dropped (the static sag on the compliant grasps is about 1.1 mm) nor
    // crushed.
    assert!(!m.interrupted);
    common::assert_carried(TEST, &l, common::Carried::clean());
    // Always, whatever the machine: the medians, which a few stalled cycles barely
    // move, within about 5.5× of what a clean launch measures (position 1.65–1.85 µm,
    // internal force 0.0140–0.0148 N, the same on a quiet machine and on one loaded
    // by a release build on both cores, where one run's world stalled 19 ms): a 10×
    // regression of the loop fails here on any machine.
    assert!(m.run.absolute_position_p50_m < 10e-6, "{:?}", m.run);
    assert!(m.run.internal_force_p50_n < 0.08, "{:?}", m.run);
    // Stated small fraction, on a quiet machine: at most 5 % of agent cycles without
    // the command of their own state in time (measured 0.02–3 % on a 2-core
    // machine), at most two safe-mode entries (an 8 ms stall each) and a hold for
    // each; at the end every agent obeyed the coordinator's stop.
    coop_testkit::gate::when_steady(
        TEST,
        "missed deadlines, holds, safe entries",
        &l.canary,
        || {
            assert!(
                m.missed_deadline_fraction < 0.05,
                "{}",
                m.missed_deadline_fraction
            );
            assert!(m.holds <= 2, "{} holds: {:?}", m.holds, m.agents);
            assert!(m.safe_entries <= 2, "{}", m.safe_entries);
            assert!(
                m.agents.iter().all(|a| a.stats.stops == 1),
                "{:?}",
                m.agents
            );
        },
    );
    assert!(m.loop_latency_p50_us > 0.0 && m.loop_latency_p99_us >= m.loop_latency_p50_us);
    assert_eq!(m.dropped_in + m.dropped_out + m.blacked_out, 0);
    // The record: every state and command as the coordinator saw them, its status
    // every cycle, the world's truth every 10 cycles; all readable JSON. (A stalling
    // machine delivers fewer states: once 5002 of ~6000 with 11.8 ms stalls.)
    let topics = common::mcap_topics(&out.join("run.mcap"));
    let enough = |most: u64| {
        for t in [
            "/arm/0/state",
            "/arm/1/state",
            "/arm/0/command",
            "/arm/1/command",
            "/coordinator/status",
        ] {
            assert!(topics[t] > most, "{t}: {topics:?}");
        }
    };
    enough(4000);
    coop_testkit::gate::when_steady(TEST, "every cycle recorded", &l.canary, || enough(5500));
    assert!(topics["/world/truth"] > 550, "{topics:?}");
    // The 3D view at 25 Hz of the run (6 s), from the statuses paired with the truth.
    let frames = topics.get("/tf").copied().unwrap_or(0);
    assert!(frames > 100, "{topics:?}");
    for t in ["/scene", "/errors", "/joints/0", "/joints/1"] {
        assert_eq!(topics.get(t), Some(&frames), "{t}: {topics:?}");
    }
    assert!(out.join("report.png").metadata().unwrap().len() > 10_000);
    std::fs::remove_dir_all(&out).ok();
}
