//! Kill one arm-agent mid-run: the coordinator notices at once (its liveliness token
//! goes) and the cell holds; the box is neither dropped nor crushed; a restarted agent
//! rejoins and the task resumes.

use crate::common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::*;
use coop_protocol::{CellMode, CoordinatorStatus};
use sim::Scenario;

#[test]
fn killed_agent_holds_the_cell_and_a_restarted_one_rejoins() {
    let _machine = common::one_cell_at_a_time();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("restart{}", std::process::id());
    let (world_ep, coord_ep) = (free_endpoint(), free_endpoint());
    let world = start_world(&scenario, &cell, &world_ep, 12.0);
    std::thread::sleep(Duration::from_millis(500));
    let mut coordinator = spawn_coordinator(&cell, &world_ep, &coord_ep, Stdio::null());
    let (_watcher, status) = watch_status(&cell, &coord_ep);
    let eps = [world_ep.as_str(), coord_ep.as_str()];
    let a0 = spawn_agent(0, &cell, &eps, 12.0);
    let mut a1 = spawn_agent(1, &cell, &eps, 12.0);
    // Collect status messages with their arrival time.
    let mut seen: Vec<(Instant, CoordinatorStatus)> = Vec::new();
    let collect = |until: Instant, seen: &mut Vec<(Instant, CoordinatorStatus)>| {
        while Instant::now() < until {
            if let Ok(Some(s)) = status.recv_timeout(Duration::from_millis(20)) {
                seen.push((
                    Instant::now(),
                    coop_protocol::wire::decode_any(&s.payload().to_bytes()).unwrap(),
                ));
            }
        }
    };
    collect(Instant::now() + Duration::from_millis(3000), &mut seen);
    assert!(
        seen.iter().any(|(_, s)| s.mode == CellMode::Running),
        "the cell never ran"
    );
    a1.kill().unwrap();
    let killed = Instant::now();
    a1.wait().unwrap();
    collect(Instant::now() + Duration::from_millis(1000), &mut seen);
    let held = seen
        .iter()
        .find(|(t, s)| *t >= killed && s.mode == CellMode::Holding)
        .map(|(t, _)| *t - killed);
    let held = held.expect("the cell did not hold after the agent was killed");
    println!("hold seen {} ms after the kill", held.as_millis());
    assert!(
        held < Duration::from_millis(50),
        "noticed after {} ms",
        held.as_millis()
    );
    let a1b = spawn_agent(1, &cell, &eps, 12.0);
    let restarted = Instant::now();
    collect(Instant::now() + Duration::from_millis(3000), &mut seen);
    let resumed = seen
        .iter()
        .find(|(t, s)| *t >= restarted && s.mode == CellMode::Running);
    assert!(resumed.is_some(), "the restarted agent did not rejoin");
    coordinator.kill().ok();
    coordinator.wait().ok();
    for mut a in [a0, a1b] {
        a.kill().ok();
        a.wait().ok();
    }
    let summary = world.join().unwrap().unwrap();
    println!("{summary:?}");
    assert_box_safe(&summary);
}
