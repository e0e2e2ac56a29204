//! The distributed cell on loopback: the simulated world (in this test process), one
//! `arm-agent` process per arm and the `coordinator` process, talking over real Zenoh.
//! two-arm-carry must carry the box its 0.3 m without dropping it.

use crate::common;

use std::process::Stdio;
use std::time::Duration;

use crate::common::*;
use sim::Scenario;

#[test]
fn two_arm_carry_runs_across_processes() {
    let _machine = common::one_cell_at_a_time();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("test{}", std::process::id());
    let (world_ep, coord_ep) = (free_endpoint(), free_endpoint());
    let world = start_world(&scenario, &cell, &world_ep, scenario.duration + 3.0);
    let (_watcher, status) = watch_status(&cell, &coord_ep);
    std::thread::sleep(Duration::from_millis(500));
    let coordinator = spawn_coordinator(&cell, &world_ep, &coord_ep, Stdio::piped());
    let agents: Vec<_> = (0..2)
        .map(|i| spawn_agent(i, &cell, &[&world_ep, &coord_ep], scenario.duration + 2.0))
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
        running += (st.mode == coop_protocol::CellMode::Running) as usize;
    }
    println!("{report}\n{summary:?}");
    assert!(running > 100, "status messages seen in Running: {running}");
    assert!(out.status.success(), "coordinator failed: {report}");
    assert!(report.contains("mode Running"), "{report}");
    // The box went its 0.3 m and was neither dropped nor crushed.
    assert!(
        (summary.object_travel_max_m - 0.3).abs() < 0.01,
        "travel {:.4} m",
        summary.object_travel_max_m
    );
    assert_box_safe(&summary);
}
