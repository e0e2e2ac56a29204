//! Ctrl-C during `sim launch`: every process stops cleanly, the outputs are written
//! with what was run, and no process is left behind.

use crate::common;

use std::time::{Duration, Instant};

#[test]
fn an_interrupted_launch_stops_every_process_and_still_writes_its_outputs() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-interrupt");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("launch")
        .arg(common::scenario_path("two-arm-carry"))
        .args(["--quiet", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Interrupt once the task runs (the coordinator writes its status).
    let until = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(out.join("logs/coordinator.log"))
        .unwrap_or_default()
        .contains("→ Running")
    {
        assert!(Instant::now() < until, "the cell did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500));
    // As a terminal's Ctrl-C does: SIGINT to the launcher (its children stop on the
    // launcher's word here, since they are not in a terminal's process group).
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    let m: sim::launch::LaunchMetrics =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(m.interrupted);
    assert!(
        m.run.sim_time_s > 1.0 && m.run.sim_time_s < 5.0,
        "{}",
        m.run.sim_time_s
    );
    // Every process wrote its summary on the way out: none was killed.
    for name in ["world", "coordinator", "agent-0", "agent-1"] {
        assert!(out.join(format!("{name}.json")).exists(), "{name}");
    }
    common::assert_every_agent_ended_safe(&m);
    let topics = common::mcap_topics(&out.join("run.mcap"));
    assert!(topics["/arm/0/state"] > 1000, "{topics:?}");
    // No process of this launch is left.
    let left = std::process::Command::new("pgrep")
        .args(["-f", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        left.stdout.is_empty(),
        "left running: {}",
        String::from_utf8_lossy(&left.stdout)
    );
    std::fs::remove_dir_all(&out).ok();
}
