//! The emergency stop: an operator's `coop-estop` sends every agent to safe mode at
//! once, they stay there although the coordinator keeps commanding, and after
//! `coop-estop --release` they resume on the coordinator's word.

use crate::common;

use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::common::*;
use coop_protocol::AgentMode;
use sim::Scenario;
use zenoh::Wait;

/// Runs `coop-estop`, connected to the agents and to the watcher (which notes when
/// the first message arrives: the reference time).
fn estop(
    cell: &str,
    endpoints: &[String],
    release: bool,
    heard: &Arc<Mutex<Vec<Instant>>>,
) -> Instant {
    heard.lock().unwrap().clear();
    let mut c = Command::new(env!("CARGO_BIN_EXE_coop-estop"));
    c.args(["--scenario", SCENARIO, "--cell", cell, "--operator", "test"]);
    if release {
        c.arg("--release");
    }
    for e in endpoints {
        c.args(["--connect", e]);
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    *heard
        .lock()
        .unwrap()
        .first()
        .expect("the watcher heard the stop")
}

fn first_after(seen: &Seen, t: Instant, arm: u16, mode: AgentMode) -> Option<Duration> {
    seen.lock()
        .unwrap()
        .iter()
        .find(|(at, a, m)| *at >= t && *a == arm && *m == mode)
        .map(|(at, _, _)| *at - t)
}

#[test]
fn estop_sends_every_agent_safe_and_release_lets_them_resume() {
    let _machine = common::one_cell_at_a_time();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("estop{}", std::process::id());
    let (world_ep, coord_ep, watch_ep) = (free_endpoint(), free_endpoint(), free_endpoint());
    let agent_eps = [free_endpoint(), free_endpoint()];
    let world = start_world(&scenario, &cell, &world_ep, 9.0);
    std::thread::sleep(Duration::from_millis(500));
    let (watcher, _states, seen) = watch_states(&cell, &watch_ep);
    let heard: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let ears = heard.clone();
    let _estops = watcher
        .declare_subscriber(
            coop_protocol::keys::CellKeys::new("coop", &cell)
                .unwrap()
                .estop(),
        )
        .callback(move |_| ears.lock().unwrap().push(Instant::now()))
        .wait()
        .unwrap();
    let mut coordinator = spawn_coordinator(&cell, &world_ep, &coord_ep, Stdio::null());
    // Each agent also listens, for operator tools on its host.
    let mut agents: Vec<_> = (0..2u16)
        .map(|i| {
            coop_nodes::child::die_with_parent(&mut Command::new(env!("CARGO_BIN_EXE_arm-agent")))
                .args([
                    "--scenario",
                    SCENARIO,
                    "--arm",
                    &i.to_string(),
                    "--cell",
                    &cell,
                ])
                .args(["--duration", "8", "--rt-priority", "20"])
                .args(["--listen", &agent_eps[i as usize]])
                .args([
                    "--connect",
                    &world_ep,
                    "--connect",
                    &coord_ep,
                    "--connect",
                    &watch_ep,
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let until = Instant::now() + Duration::from_secs(20);
    while seen
        .lock()
        .unwrap()
        .iter()
        .filter(|(_, _, m)| *m == AgentMode::Following)
        .count()
        < 2000
    {
        assert!(Instant::now() < until, "the agents never followed");
        std::thread::sleep(Duration::from_millis(20));
    }
    let tool_eps = [agent_eps[0].clone(), agent_eps[1].clone(), watch_ep.clone()];
    let sent = estop(&cell, &tool_eps, false, &heard);
    std::thread::sleep(Duration::from_millis(800));
    let period = Duration::from_nanos(scenario.control_period_ns);
    for arm in 0..2 {
        let safe = first_after(&seen, sent, arm, AgentMode::Safe).expect("never safe");
        println!(
            "arm {arm}: safe {:.1} ms after the stop was sent",
            safe.as_secs_f64() * 1e3
        );
        // At once: the next cycle, plus transit and a VM's scheduling (stated 5 ms).
        assert!(safe <= period + Duration::from_millis(5), "{safe:?}");
        // And it stays safe although the coordinator keeps commanding.
        assert!(
            first_after(
                &seen,
                sent + safe + Duration::from_millis(5),
                arm,
                AgentMode::Following
            )
            .is_none(),
            "arm {arm} resumed while stopped"
        );
    }
    let released = estop(&cell, &tool_eps, true, &heard);
    std::thread::sleep(Duration::from_millis(800));
    for arm in 0..2 {
        let back = first_after(&seen, released, arm, AgentMode::Following)
            .expect("did not resume after the release");
        println!(
            "arm {arm}: following {:.1} ms after the release",
            back.as_secs_f64() * 1e3
        );
        assert!(back < Duration::from_millis(200));
    }
    coordinator.kill().ok();
    coordinator.wait().ok();
    for a in &mut agents {
        a.wait().ok();
    }
    let summary = world.join().unwrap().unwrap();
    assert_box_safe(&summary);
    watcher.close().wait().unwrap();
}
