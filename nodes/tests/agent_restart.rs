//! Kill one arm-agent mid-run: the coordinator notices at once (its liveliness token
//! goes) and the cell holds; the box is neither dropped nor crushed; a restarted agent
//! rejoins and the task resumes.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use coop_protocol::keys::CellKeys;
use coop_protocol::{CellModeWire, CoordinatorStatus};
use sim::Scenario;
use zenoh::Wait;

const SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/scenarios/two-arm-carry.toml"
);

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn agent(arm: u16, cell: &str, eps: &[String]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_arm-agent"))
        .args([
            "--scenario",
            SCENARIO,
            "--arm",
            &arm.to_string(),
            "--cell",
            cell,
            "--duration",
            "12",
        ])
        .args(eps.iter().flat_map(|e| ["--connect", e.as_str()]))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn killed_agent_holds_the_cell_and_a_restarted_one_rejoins() {
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("restart{}", std::process::id());
    let world_ep = format!("tcp/127.0.0.1:{}", free_port());
    let coord_ep = format!("tcp/127.0.0.1:{}", free_port());
    let options = sim::world_node::WorldOptions {
        keys: CellKeys::new("coop", &cell).unwrap(),
        zenoh: coop_link::ZenohArgs {
            listen: vec![world_ep.clone()],
            mode: "peer".into(),
            ..Default::default()
        },
        duration: 12.0,
        brake_after: Duration::from_millis(50),
        verbose: false,
    };
    let s2 = scenario.clone();
    let world = std::thread::spawn(move || sim::world_node::run_world(&s2, &options));
    std::thread::sleep(Duration::from_millis(500));
    let mut coordinator = Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args([
            "--scenario",
            SCENARIO,
            "--cell",
            &cell,
            "--connect",
            &world_ep,
            "--listen",
            &coord_ep,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let watcher = coop_link::ZenohArgs {
        connect: vec![coord_ep.clone()],
        mode: "peer".into(),
        ..Default::default()
    }
    .open()
    .unwrap();
    let status = watcher
        .declare_subscriber(CellKeys::new("coop", &cell).unwrap().status())
        .wait()
        .unwrap();
    let eps = [world_ep.clone(), coord_ep.clone()];
    let a0 = agent(0, &cell, &eps);
    let mut a1 = agent(1, &cell, &eps);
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
        seen.iter().any(|(_, s)| s.mode == CellModeWire::Running),
        "the cell never ran"
    );
    a1.kill().unwrap();
    let killed = Instant::now();
    a1.wait().unwrap();
    collect(Instant::now() + Duration::from_millis(1000), &mut seen);
    let held = seen
        .iter()
        .find(|(t, s)| *t >= killed && s.mode == CellModeWire::Holding)
        .map(|(t, _)| *t - killed);
    let held = held.expect("the cell did not hold after the agent was killed");
    println!("hold seen {} ms after the kill", held.as_millis());
    assert!(
        held < Duration::from_millis(50),
        "noticed after {} ms",
        held.as_millis()
    );
    let a1b = agent(1, &cell, &eps);
    let restarted = Instant::now();
    collect(Instant::now() + Duration::from_millis(3000), &mut seen);
    let resumed = seen
        .iter()
        .find(|(t, s)| *t >= restarted && s.mode == CellModeWire::Running);
    assert!(resumed.is_some(), "the restarted agent did not rejoin");
    coordinator.kill().ok();
    coordinator.wait().ok();
    for mut a in [a0, a1b] {
        a.kill().ok();
        a.wait().ok();
    }
    let summary = world.join().unwrap().unwrap();
    println!("{summary:?}");
    assert!(
        summary.object_drop_max_m < 0.005,
        "dropped {:.4} m",
        summary.object_drop_max_m
    );
    assert!(
        summary.grasp_force_max_n < 100.0,
        "crushed: {:.1} N",
        summary.grasp_force_max_n
    );
}
