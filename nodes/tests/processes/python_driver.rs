//! The out-of-process hardware boundary from another language: the Python driver of
//! `examples/python-driver/` (written from docs/hardware.md alone: CBOR maps over
//! Zenoh) serves an FR3 simulated by MuJoCo, with gravity, to an `arm-agent` that
//! knows it only as `driver = "sim"`. The agent's torques hold the arm up (it would
//! fall otherwise), every one of them is taken, none refused. Needs the Python of
//! `scripts/franka-sim-test.sh` (mujoco, eclipse-zenoh, cbor2); without it the test is
//! skipped and counted in the gate log.

use std::process::{Command, Stdio};

use crate::common::{free_endpoint, spawn_agent_of};

#[test]
fn a_python_driver_written_from_the_doc_serves_an_arm_to_its_agent() {
    let test = "a_python_driver_written_from_the_doc_serves_an_arm_to_its_agent";
    let Some(python) = coop_testkit::python::venv_with(
        "COOP_FRANKA_PYTHON",
        "target/franka-sim",
        &["mujoco", "zenoh", "cbor2"],
    ) else {
        coop_testkit::gate::skip(
            test,
            "Python driver over Zenoh",
            "no Python with mujoco, eclipse-zenoh and cbor2 (run scripts/franka-sim-test.sh)",
        );
        return;
    };
    let _machine = crate::common::one_cell_at_a_time();
    let root = coop_testkit::paths::root();
    let cell = format!("py{}", std::process::id());
    let scenario = crate::common::fr3_scenario("two-fr3-carry", &cell, &[], |t| t);
    let endpoint = free_endpoint();
    let q0 = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785];
    let q0_arg = q0.map(|x| x.to_string()).join(",");
    // The agent first: the driver's "robot" keeps its brakes on until torques come.
    let driver = Command::new(&python)
        .arg(root.join("examples/python-driver/driver.py"))
        .args(["--cell", &cell, "--arm", "0", "--listen", &endpoint])
        .args(["--seconds", "8", "--q0", &q0_arg])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let args = ["--duration", "5", "--connect", &endpoint];
    let agent = spawn_agent_of(scenario.to_str().unwrap(), 0, &cell, &args, Stdio::piped())
        .wait_with_output()
        .unwrap();
    let err = String::from_utf8_lossy(&agent.stderr);
    assert!(agent.status.success(), "{err}");
    assert!(err.contains("driven by Zenoh driver"), "{err}");
    let out = driver.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("python driver: {s}");
    let torques = s["torques"].as_u64().unwrap();
    assert!(torques > 3000, "{torques} torques in 5 s");
    assert_eq!(s["refused"], 0, "{s}");
    // Gravity is real in the driver's MuJoCo: the agent's torques carry the arm.
    assert!(s["peak_tau"].as_f64().unwrap() > 5.0, "{s}");
    let q: Vec<f64> = serde_json::from_value(s["q"].clone()).unwrap();
    let worst = q
        .iter()
        .zip(&q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("held within {worst:.2e} rad of where it started");
    assert!(worst < 5e-3, "the arm sagged {worst} rad");
}
