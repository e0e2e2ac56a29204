//! Two agents that claim the same arm: the second is refused (exit code 2, a message
//! naming the arm), the first keeps control.

use crate::common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::*;
use coop_protocol::{CellMode, CoordinatorStatus};
use sim::Scenario;

#[test]
fn a_second_agent_for_an_arm_is_refused_and_the_first_keeps_control() {
    let _machine = common::one_cell_at_a_time();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("dup{}", std::process::id());
    let (world_ep, coord_ep) = (free_endpoint(), free_endpoint());
    let world = start_world(&scenario, &cell, &world_ep, 8.0);
    std::thread::sleep(Duration::from_millis(500));
    let mut coordinator = spawn_coordinator(&cell, &world_ep, &coord_ep, Stdio::null());
    let (_watcher, status) = watch_status(&cell, &coord_ep);
    let eps = [world_ep.as_str(), coord_ep.as_str()];
    let mut first = [
        spawn_agent(0, &cell, &eps, 7.0),
        spawn_agent(1, &cell, &eps, 7.0),
    ];
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        if let Ok(Some(s)) = status.recv_timeout(Duration::from_millis(50)) {
            let s: CoordinatorStatus =
                coop_protocol::wire::decode_any(&s.payload().to_bytes()).unwrap();
            if s.mode == CellMode::Running && s.task_time > 1.0 {
                break;
            }
        }
        assert!(Instant::now() < until, "the cell never ran");
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arm-agent"))
        .args([
            "--scenario",
            SCENARIO,
            "--arm",
            "1",
            "--cell",
            &cell,
            "--duration",
            "3",
        ])
        .args(["--connect", &world_ep, "--connect", &coord_ep])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("arm 1 already has an agent"), "{err}");
    // The first agent is still there and the cell still runs the task.
    assert!(
        first[1].try_wait().unwrap().is_none(),
        "the first agent died"
    );
    // (A safe-mode blip of a stalled machine may hold the cell for a moment; it must
    // be running again and arm 1's first agent still alive.)
    let (mut running, mut alive) = (false, false);
    let until = Instant::now() + Duration::from_millis(2000);
    while Instant::now() < until {
        if let Ok(Some(s)) = status.recv_timeout(Duration::from_millis(50)) {
            let s: CoordinatorStatus =
                coop_protocol::wire::decode_any(&s.payload().to_bytes()).unwrap();
            running |= s.mode == CellMode::Running;
            alive = s.links[1].alive;
        }
    }
    assert!(running && alive, "running {running}, arm 1 alive {alive}");
    coordinator.kill().ok();
    coordinator.wait().ok();
    for a in &mut first {
        a.wait().ok();
    }
    world.join().unwrap().unwrap();
}
