//! Kill the coordinator (SIGKILL: no orderly stop) mid-run: every agent holds its last
//! command for its short hold time past the command's deadline, then goes to its
//! local safe mode — within its deadline plus one cycle — and the object is neither
//! dropped nor crushed.

use crate::common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::*;
use coop_protocol::AgentMode;
use sim::Scenario;
use zenoh::Wait;

#[test]
fn killed_coordinator_sends_every_agent_to_safe_mode_within_its_deadline() {
    let _machine = common::one_cell_at_a_time();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("coordkill{}", std::process::id());
    let (world_ep, coord_ep, watch_ep) = (free_endpoint(), free_endpoint(), free_endpoint());
    let world = start_world(&scenario, &cell, &world_ep, 8.0);
    std::thread::sleep(Duration::from_millis(500));
    // A watcher that every agent also talks to: it sees each state as it is sent.
    // It keeps each as heard (arrival instant, arm, mode) and as the agent stamped it
    // (arm, sample time on the agent's clock, mode): the hold is measured on the
    // agent's clock, which the watcher's arrival times would blur.
    let seen: Seen = Seen::default();
    let stamped = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let (heard, stamps) = (seen.clone(), stamped.clone());
    let (watcher, _states) = on_states(&cell, &watch_ep, move |at, st| {
        heard.lock().unwrap().push((at, st.arm, st.mode));
        stamps
            .lock()
            .unwrap()
            .push((st.arm, st.sample_time_ns, st.mode));
    });
    let mut coordinator = spawn_coordinator(&cell, &world_ep, &coord_ep, Stdio::null());
    // The status says each arm's command validity (measured from its link).
    let (_status_session, status) = watch_status(&cell, &coord_ep);
    let eps = [world_ep.as_str(), coord_ep.as_str(), watch_ep.as_str()];
    let agents: Vec<_> = (0..2).map(|i| spawn_agent(i, &cell, &eps, 7.0)).collect();
    // Let the task run, then kill the coordinator.
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let following = seen
            .lock()
            .unwrap()
            .iter()
            .filter(|(_, _, m)| *m == AgentMode::Following)
            .count();
        if following > 3000 {
            break;
        }
        assert!(Instant::now() < until, "the agents never followed");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The longest validity the coordinator gave lately (its last status is at most
    // ten periods old at the kill).
    let mut validity_ns = 0u64;
    while let Ok(Some(m)) = status.try_recv() {
        let st: coop_protocol::CoordinatorStatus =
            coop_protocol::wire::decode_any(&m.payload().to_bytes()).unwrap();
        validity_ns = st
            .links
            .iter()
            .map(|l| l.validity_ns)
            .fold(validity_ns, u64::max);
    }
    assert!(validity_ns > 0, "the status states the validity");
    coordinator.kill().unwrap();
    let killed = Instant::now();
    coordinator.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    // The validity the coordinator measured for the link (at least the scenario's
    // `command_validity`), and the hold that goes with it (agent rule 4).
    let validity = validity_ns as f64 * 1e-9;
    assert!(validity >= scenario.agent.command_validity - 1e-9);
    let hold = scenario.agent.hold_time.max(validity / 2.0);
    let period = scenario.control_period_ns as f64 * 1e-9;
    println!(
        "validity {:.1} ms, hold {:.1} ms",
        validity * 1e3,
        hold * 1e3
    );
    // Deadline plus one cycle, plus 4 ms for the state to reach the watcher, for
    // the last command's age at the kill and for a VM's scheduling (stated).
    let bound = validity + hold + period + 4e-3;
    let seen = seen.lock().unwrap().clone();
    for arm in 0..2u16 {
        let after: Vec<_> = seen
            .iter()
            .filter(|(t, a, _)| *t >= killed && *a == arm)
            .collect();
        let safe = after
            .iter()
            .find(|(_, _, m)| *m == AgentMode::Safe)
            .map(|(t, _, _)| (*t - killed).as_secs_f64())
            .unwrap_or_else(|| panic!("arm {arm} never went safe"));
        println!("arm {arm}: safe {:.1} ms after the kill", safe * 1e3);
        assert!(safe <= bound, "arm {arm}: safe after {safe} s > {bound} s");
        // It held the last command first (the deadline path, not a guess).
        assert!(
            after.iter().any(|(_, _, m)| *m == AgentMode::HoldingLast),
            "arm {arm} skipped HoldingLast"
        );
        // For its hold time, on its own clock: its entry into HoldingLast lies between
        // the last state that was not and the first that was, its entry into Safe
        // likewise, so the hold lies between the two spans those states bracket (the
        // watcher's arrival times, or one sample arriving late, would blur it).
        // Not from the kill: a host stall just before it can leave the last command
        // already expired at the kill (measured once under load: safe 4.99 ms after).
        let stamps: Vec<(u64, AgentMode)> = stamped
            .lock()
            .unwrap()
            .iter()
            .filter(|(a, _, _)| *a == arm)
            .map(|(_, t, m)| (*t, *m))
            .collect();
        let s = stamps
            .iter()
            .rposition(|(_, m)| *m != AgentMode::Safe)
            .map(|i| i + 1)
            .expect("states before safe mode");
        let mut h = s;
        while h > 0 && stamps[h - 1].1 == AgentMode::HoldingLast {
            h -= 1;
        }
        assert!(h < s && h > 0, "arm {arm}: no HoldingLast between states");
        let ms = |a: usize, b: usize| (stamps[b].0 - stamps[a].0) as f64 * 1e-6;
        let (at_least, at_most) = (ms(h, s - 1), ms(h - 1, s));
        println!("arm {arm}: held its last command {at_least:.1}–{at_most:.1} ms");
        assert!(
            at_most >= scenario.agent.hold_time * 1e3 - 1e-3 && at_least < hold * 1e3 + 1e-3,
            "arm {arm}: held its last command {at_least:.2}–{at_most:.2} ms, not {:.1} ms",
            hold * 1e3
        );
        // And stays safe: nobody commands it any more.
        let last = after.last().unwrap();
        assert_eq!(last.2, AgentMode::Safe);
    }
    for mut a in agents {
        a.wait().ok();
    }
    let summary = world.join().unwrap().unwrap();
    println!("{summary:?}");
    assert_box_safe(&summary);
    watcher.close().wait().unwrap();
}
