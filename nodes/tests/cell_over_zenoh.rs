//! The distributed cell on loopback: the simulated world (in this test process), one
//! `arm-agent` process per arm and the `coordinator` process, talking over real Zenoh.
//! two-arm-carry must carry the box its 0.3 m without dropping it.

use std::process::{Command, Stdio};
use std::time::Duration;

use coop_protocol::keys::CellKeys;
use sim::Scenario;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn two_arm_carry_runs_across_processes() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-carry.toml"
    );
    let scenario = Scenario::load(path).unwrap();
    let cell = format!("test{}", std::process::id());
    let (world_port, coord_port) = (free_port(), free_port());
    let world_ep = format!("tcp/127.0.0.1:{world_port}");
    let coord_ep = format!("tcp/127.0.0.1:{coord_port}");
    let options = sim::world_node::WorldOptions {
        keys: CellKeys::new("coop", &cell).unwrap(),
        zenoh: coop_link::ZenohArgs {
            listen: vec![world_ep.clone()],
            mode: "peer".into(),
            ..Default::default()
        },
        duration: scenario.duration + 3.0,
        brake_after: Duration::from_millis(50),
        verbose: false,
    };
    let s2 = scenario.clone();
    let world = std::thread::spawn(move || sim::world_node::run_world(&s2, &options));
    // Listen to the coordinator's status like an operator's tool would.
    let watcher = coop_link::ZenohArgs {
        connect: vec![coord_ep.clone()],
        mode: "peer".into(),
        ..Default::default()
    }
    .open()
    .unwrap();
    let status = zenoh::Wait::wait(
        watcher.declare_subscriber(CellKeys::new("coop", &cell).unwrap().status()),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let coordinator = Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args([
            "--scenario",
            path,
            "--cell",
            &cell,
            "--connect",
            &world_ep,
            "--listen",
            &coord_ep,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let agents: Vec<_> = (0..2)
        .map(|i| {
            Command::new(env!("CARGO_BIN_EXE_arm-agent"))
                .args([
                    "--scenario",
                    path,
                    "--arm",
                    &i.to_string(),
                    "--cell",
                    &cell,
                    "--connect",
                    &world_ep,
                    "--connect",
                    &coord_ep,
                ])
                .args(["--duration", &(scenario.duration + 2.0).to_string()])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let out = coordinator.wait_with_output().unwrap();
    let report = String::from_utf8_lossy(&out.stdout).to_string();
    for mut a in agents {
        a.wait().unwrap();
    }
    let summary = world.join().unwrap().unwrap();
    let mut running = 0;
    while let Ok(Some(sample)) = status.try_recv() {
        let st: coop_protocol::CoordinatorStatus =
            coop_protocol::wire::decode_any(&sample.payload().to_bytes()).unwrap();
        assert_eq!(st.links.len(), 2);
        running += (st.mode == coop_protocol::CellModeWire::Running) as usize;
    }
    assert!(running > 100, "status messages seen in Running: {running}");
    println!("{report}\n{summary:?}");
    assert!(out.status.success(), "coordinator failed: {report}");
    assert!(report.contains("mode Running"), "{report}");
    // The box went its 0.3 m and was neither dropped nor crushed.
    assert!(
        (summary.object_travel_max_m - 0.3).abs() < 0.01,
        "travel {:.4} m",
        summary.object_travel_max_m
    );
    assert!(
        summary.object_drop_max_m < 0.005,
        "dropped {:.4} m",
        summary.object_drop_max_m
    );
    assert!(
        summary.grasp_force_max_n < 60.0,
        "grasp force {:.1} N",
        summary.grasp_force_max_n
    );
}
