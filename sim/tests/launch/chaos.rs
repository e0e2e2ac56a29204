//! `sim launch --chaos 4`: kill -9 of the coordinator (twice) and of agents (twice) at
//! random moments while the cell runs, each restarted 0.3 s later. The rest reaches
//! its safe state within its deadline, the restarted process rejoins, no torque step
//! beyond a stated fraction of the limit, the box is neither dropped nor crushed, and
//! every killed coordinator's record reads up to its crash.

use crate::common;

use sim::launch::chaos::Victim;

#[test]
fn kill_9_of_coordinator_and_agents_is_survived_and_each_rejoins() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-chaos");
    let l = common::launch(
        "two-arm-carry",
        &out,
        &["--chaos", "4", "--chaos-seed", "2"],
    );
    let m = &l.m;
    println!("{:#?}", m.chaos);
    let test = "launch::chaos";
    assert_eq!(m.chaos.len(), 4, "{:#?}", m.chaos);
    assert_eq!(
        m.chaos
            .iter()
            .filter(|e| e.victim == Victim::Coordinator)
            .count(),
        2
    );
    for e in &m.chaos {
        let reaction = e
            .reaction_ms
            .unwrap_or_else(|| panic!("no reaction: {e:?}"));
        let rejoined = e.rejoined_ms.unwrap_or_else(|| panic!("no rejoin: {e:?}"));
        match e.victim {
            Victim::Coordinator => {
                // Every agent in safe mode within its deadline (the validity the
                // coordinator measured for the link, 3–4 ms on loopback, + the hold,
                // 5 ms or half the validity) and two cycles, as seen by the launcher
                // (measured 7.3–8.9 ms in 12 kills at a fixed 3 ms validity; before
                // gossip was turned off, ~205 ms in 3 of 12 runs of this seed:
                // docs/reliability.md). A stalling machine gets 50 ms.
                assert!(reaction <= 50.0, "{e:?}");
                let v = e.validity_ms.expect("the validity at the kill");
                assert!((3.0..20.0).contains(&v), "{e:?}");
                let bound = v + v.max(10.0) / 2.0 + 2.0;
                coop_testkit::gate::when_steady(
                    test,
                    "coordinator-kill reaction",
                    &l.canary,
                    || {
                        assert!(reaction <= bound, "{e:?}: bound {bound:.1} ms");
                    },
                );
                // Its record reads, in order, up to within the writer's flush
                // interval (50 ms) of the kill, plus the time from the process's
                // start to its clock's (measured: 3–51 ms in all).
                let r = e.record.as_ref().expect("a record per coordinator life");
                assert!(r.messages > 1000, "{r:?}");
                let flush = coop_record::FLUSH_EVERY.as_secs_f64();
                assert!(r.life_s - r.last_s < flush + 0.02, "{r:?}");
                // The new coordinator runs the cell once the agents' connections to
                // it are back (measured 703–705 ms).
                assert!(rejoined < 2000.0, "{e:?}");
            }
            Victim::Agent(_) => {
                // The cell holds as soon as the agent's token vanishes (measured
                // 1.6–3.9 ms; issue bound 50 ms), and the restarted agent follows
                // again (measured 309–314 ms, mostly its duplicate-arm check).
                assert!(reaction <= 50.0, "{e:?}");
                assert!(rejoined < 3000.0, "{e:?}");
            }
        }
    }
    // The box: carried to its goal, neither dropped nor crushed; torques bounded and
    // without a step larger than 25 % of a limit (measured 0.15–4.4 % with kills at
    // moderate speed, 17 % with the coordinator killed near the task's top speed,
    // 0.19 m/s: the agents switch into safe mode without a blend).
    assert!(
        (m.run.sim_time_s - 6.0).abs() < 0.01,
        "{}",
        m.run.sim_time_s
    );
    assert!(m.world.object_drop_max_m < 3e-3, "{:?}", m.world);
    assert!(
        m.world.grasp_force_max_n < common::CRUSHED_N,
        "{:?}",
        m.world
    );
    assert!(m.world.peak_torque_ratio < 1.0, "{:?}", m.world);
    assert!(m.world.max_torque_step_ratio < 0.25, "{:?}", m.world);
    // The final record (the last coordinator's, merged with the truth) reads too.
    let topics = common::mcap_topics(&out.join("run.mcap"));
    assert!(topics["/coordinator/status"] > 3000, "{topics:?}");
    std::fs::remove_dir_all(&out).ok();
}
