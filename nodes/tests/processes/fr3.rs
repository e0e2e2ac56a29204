//! One FR3 under `arm-agent` on franka-sim, a server that speaks the robot's own
//! protocol (FCI v10) over a MuJoCo FR3: the agent builds its model from the URDF the
//! robot serves, holds the arm idle (drift over 10 s), goes to safe mode at once on
//! an emergency stop and comes back to the coordinator's word on release. Needs
//! franka-sim's Python (`scripts/franka-sim-test.sh`) and an agent built with the
//! `franka` feature (every test build has it); without the Python the test is
//! skipped and counted in the gate log.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{States, fr3_scenario, free_endpoint, record_states, spawn_agent_of};
use coop_protocol::{AgentMode, ArmState};
use coop_testkit::franka_sim::FrankaSim;

/// One FR3 on its own franka-sim, the agent's scenario written for it, and a
/// watcher recording every state; `None` (the skip logged) without franka-sim.
struct OneFr3 {
    path: std::path::PathBuf,
    cell: String,
    /// Where the agent listens.
    agent_ep: String,
    /// Where the watcher listens (the agent connects to it).
    watch_ep: String,
    states: States,
    _watcher: (zenoh::Session, zenoh::pubsub::Subscriber<()>),
    _sim: FrankaSim,
    _machine: std::sync::MutexGuard<'static, ()>,
}

impl OneFr3 {
    fn start(test: &str, cell: &str) -> Option<Self> {
        let python = coop_testkit::franka_sim::python_or_skip(test, "FR3 agent on franka-sim")?;
        let machine = crate::common::one_cell_at_a_time();
        let sim = FrankaSim::start(&python, &[]);
        let cell = format!("{cell}{}", std::process::id());
        let path = fr3_scenario("two-fr3-carry", &cell, &[sim.address()], |t| t);
        let (watch_ep, agent_ep) = (free_endpoint(), free_endpoint());
        let (watcher, sub, states) = record_states(&cell, &watch_ep);
        Some(Self {
            path,
            cell,
            agent_ep,
            watch_ep,
            states,
            _watcher: (watcher, sub),
            _sim: sim,
            _machine: machine,
        })
    }
}

#[test]
fn an_fr3_on_franka_sim_holds_idle_and_obeys_the_emergency_stop() {
    let test = "an_fr3_on_franka_sim_holds_idle_and_obeys_the_emergency_stop";
    let Some(fr3) = OneFr3::start(test, "fr3") else {
        return;
    };
    let OneFr3 {
        path,
        cell,
        agent_ep,
        watch_ep,
        states,
        ..
    } = &fr3;
    let summary = std::env::temp_dir().join(format!("coop-fr3-{}.json", std::process::id()));
    let summary_path = summary.to_str().unwrap();
    let args = [
        "--duration",
        "16",
        "--summary",
        summary_path,
        "--listen",
        agent_ep,
        "--connect",
        watch_ep,
    ];
    let mut agent = spawn_agent_of(path.to_str().unwrap(), 0, cell, &args, Stdio::piped());
    let started = Instant::now();
    let wait_states = |n: usize, within: Duration| {
        let until = Instant::now() + within;
        while states.lock().unwrap().len() < n {
            assert!(
                Instant::now() < until,
                "fewer than {n} states from the FR3's agent"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    wait_states(1000, Duration::from_secs(20));
    // Idle hold: the tip over 10 s, from 1 s after the first state.
    std::thread::sleep(Duration::from_secs(1));
    let first = states.lock().unwrap().last().unwrap().1.clone();
    std::thread::sleep(Duration::from_secs(10));
    let last = states.lock().unwrap().last().unwrap().1.clone();
    let drift = ((0..3)
        .map(|k| (last.pose.position[k] - first.pose.position[k]).powi(2))
        .sum::<f64>())
    .sqrt();
    let joints = first
        .q
        .iter()
        .zip(&last.q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "idle hold over 10 s: tip drift {:.3} mm, joints {:.2e} rad",
        drift * 1e3,
        joints
    );
    assert_eq!(
        last.mode,
        AgentMode::Idle,
        "no coordinator: the agent idles"
    );
    assert!(
        last.health.robot_fault.is_none(),
        "{:?}",
        last.health.robot_fault
    );
    assert!(drift < 1e-3, "the idle FR3 drifted {drift} m in 10 s");
    // The emergency stop: safe at once, and still holding.
    let sent = Instant::now();
    let out = estop(path, cell, agent_ep, false);
    // Arm 1 has no agent here: the stop is confirmed by the FR3's alone.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("arms [1] did not report"), "{err}");
    std::thread::sleep(Duration::from_millis(500));
    let safe_after = states
        .lock()
        .unwrap()
        .iter()
        .find(|(at, s)| *at >= sent && s.mode == AgentMode::Safe && s.health.estopped)
        .map(|(at, _)| *at - sent)
        .expect("the FR3's agent went safe on the stop");
    let held = states.lock().unwrap().last().unwrap().1.clone();
    let moved = ((0..3)
        .map(|k| (held.pose.position[k] - last.pose.position[k]).powi(2))
        .sum::<f64>())
    .sqrt();
    println!(
        "safe {:.1} ms after coop-estop started; tip moved {:.3} mm",
        safe_after.as_secs_f64() * 1e3,
        moved * 1e3
    );
    assert!(moved < 1e-3, "the stopped FR3 moved {moved} m");
    let status = agent.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(agent.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(err.contains("Franka FR3 at"), "{err}");
    assert!(err.contains("model from the URDF the FR3"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let cycles = s["cycles"].as_u64().unwrap();
    let seconds = started.elapsed().as_secs_f64();
    println!(
        "{cycles} agent cycles in {seconds:.1} s; late {}",
        s["late_cycles"]
    );
    assert!(
        cycles as f64 > 0.8 * 1000.0 * 14.0,
        "{cycles} cycles: the robot did not pace the agent at 1 kHz"
    );
}

/// The robot's own communication reflex: the agent's process is frozen (SIGSTOP) for
/// 100 ms, so the robot misses its torque commands and aborts the motion
/// (`communication_constraints_violation`, enforced by the simulator as by the
/// robot). Thawed, the agent reports the fault in its state's health, in safe mode;
/// the operator's release of the stop has the robot recover, and the fault clears.
#[test]
fn the_robots_communication_reflex_is_reported_and_recovered_on_release() {
    let test = "the_robots_communication_reflex_is_reported_and_recovered_on_release";
    let Some(fr3) = OneFr3::start(test, "fr3c") else {
        return;
    };
    let OneFr3 {
        path,
        cell,
        agent_ep,
        watch_ep,
        states,
        ..
    } = &fr3;
    let args = [
        "--duration",
        "12",
        "--listen",
        agent_ep,
        "--connect",
        watch_ep,
    ];
    let mut agent = spawn_agent_of(path.to_str().unwrap(), 0, cell, &args, Stdio::piped());
    let wait = |what: &str, ok: &dyn Fn(&ArmState) -> bool| {
        let until = Instant::now() + Duration::from_secs(10);
        loop {
            if states.lock().unwrap().last().is_some_and(|(_, s)| ok(s)) {
                return;
            }
            assert!(Instant::now() < until, "{what} within 10 s");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    wait("the FR3's agent idling", &|s| s.mode == AgentMode::Idle);
    std::thread::sleep(Duration::from_secs(1));
    let pid = agent.id() as i32;
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(100));
    unsafe { libc::kill(pid, libc::SIGCONT) };
    wait("the fault in the state's health", &|s| {
        s.health.robot_fault.is_some()
    });
    let faulted = states.lock().unwrap().last().unwrap().1.clone();
    let fault = faulted.health.robot_fault.clone().unwrap();
    println!("reported: {fault} (mode {:?})", faulted.mode);
    assert!(fault.starts_with("Communication"), "{fault}");
    assert_eq!(faulted.mode, AgentMode::Safe);
    // The operator's release: the robot recovers and the fault clears.
    let out = estop(path, cell, agent_ep, true);
    drop(out); // arm 1 has no agent here: coop-estop says so and exits 1
    wait("the fault cleared", &|s| s.health.robot_fault.is_none());
    let err = {
        agent.kill().unwrap();
        let out = agent.wait_with_output().unwrap();
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(err.contains("asking the robot to recover"), "{err}");
    assert!(err.contains("the robot recovered"), "{err}");
}

/// `coop-estop` engaged (or released) by operator "test" on the agent at `endpoint`.
fn estop(scenario: &std::path::Path, cell: &str, endpoint: &str, release: bool) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coop-estop"))
        .args(["--scenario", scenario.to_str().unwrap(), "--cell", cell])
        .args(["--operator", "test", "--connect", endpoint])
        .args(release.then_some("--release"))
        .output()
        .unwrap()
}
