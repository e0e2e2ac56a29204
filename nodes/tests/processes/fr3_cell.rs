//! Two FR3 arms, each on its own franka-sim server (the robot's own protocol over
//! MuJoCo), under their agents and a coordinator: the service's approach phases move
//! each arm onto its grasp (a commanded Cartesian move); when the coordinator dies,
//! both agents go to their local safe mode long before the robot's communication
//! reflex could fire (the torques never stop) and no robot fault is reported; a new
//! coordinator takes them back. Needs franka-sim's Python
//! (`scripts/franka-sim-test.sh`); skipped and counted without it.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{States, fr3_scenario, free_endpoint, record_states, spawn_agent_of};
use coop_protocol::{AgentMode, ArmState};
use coop_testkit::franka_sim::FrankaSim;
use sim::Scenario;

/// A process's log, kept in the temporary directory for a failure's post-mortem.
fn log(name: &str) -> Stdio {
    let path = std::env::temp_dir().join(format!("coop-fr3-cell-{name}.log"));
    std::fs::File::create(path).unwrap().into()
}

fn coordinator(path: &str, cell: &str, listen: &str, watch: &str) -> Child {
    coop_nodes::child::die_with_parent(&mut Command::new(env!("CARGO_BIN_EXE_coordinator")))
        .args(["--scenario", path, "--cell", cell, "--listen", listen])
        .args(["--connect", watch])
        .stdout(Stdio::null())
        .stderr(log("coordinator"))
        .spawn()
        .unwrap()
}

/// The newest state of each arm.
fn newest(states: &States) -> [Option<ArmState>; 2] {
    let s = states.lock().unwrap();
    std::array::from_fn(|arm| {
        s.iter()
            .rev()
            .find(|(_, st)| st.arm as usize == arm)
            .map(|(_, st)| st.clone())
    })
}

fn wait_for(what: &str, within: Duration, mut ok: impl FnMut() -> bool) {
    let until = Instant::now() + within;
    while !ok() {
        assert!(Instant::now() < until, "{what} within {within:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn two_fr3_on_franka_sim_approach_their_grasps_hold_when_commands_stop_and_rejoin() {
    let test = "two_fr3_on_franka_sim_approach_their_grasps_hold_when_commands_stop_and_rejoin";
    let Some(python) = coop_testkit::franka_sim::python_or_skip(test, "two FR3s on franka-sim")
    else {
        return;
    };
    let _machine = crate::common::one_cell_at_a_time();
    let shipped = Scenario::load(coop_testkit::paths::scenario("two-fr3-service")).unwrap();
    for a in &shipped.arms {
        println!(
            "{}: q_start {:.3?}, q at the grasp {:.3?}",
            a.name, a.q_start, a.q0
        );
    }
    let sims: Vec<FrankaSim> = shipped
        .arms
        .iter()
        .map(|a| {
            let q0 = a
                .q_start
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",");
            // `=`: the first value may be negative.
            FrankaSim::start(&python, &[&format!("--q0={q0}")])
        })
        .collect();
    let grasps: Vec<_> = shipped
        .arms
        .iter()
        .map(|a| (shipped.object_pose * a.grasp).translation.vector)
        .collect();
    let cell = format!("fr3cell{}", std::process::id());
    let addresses: Vec<String> = sims.iter().map(|s| s.address()).collect();
    // franka-sim's arm has Menagerie's 0.195 kg·m² of armature on every joint (the
    // motors' reflected inertia), which the URDF the robot serves does not carry.
    let path = fr3_scenario("two-fr3-service", &cell, &addresses, |t| {
        t.replace(
            "tip = \"link8\"\n",
            "tip = \"link8\"\narmature = [0.195, 0.195, 0.195, 0.195, 0.195, 0.195, 0.195]\n",
        )
    });
    let path = path.to_str().unwrap().to_string();
    let (watch_ep, coord_ep) = (free_endpoint(), free_endpoint());
    let (_watcher, _sub, states) = record_states(&cell, &watch_ep);
    let mut coord = coordinator(&path, &cell, &coord_ep, &watch_ep);
    let restarts = std::cell::Cell::new(0);
    let spawn_agent = |arm: u16| -> Child {
        restarts.set(restarts.get() + 1);
        let args = [
            "--duration",
            "40",
            "--connect",
            &coord_ep,
            "--connect",
            &watch_ep,
        ];
        let stderr = log(&format!("agent{arm}-{}", restarts.get()));
        spawn_agent_of(&path, arm, &cell, &args, stderr)
    };
    let mut agents: Vec<Child> = (0..2u16).map(spawn_agent).collect();
    let following = |states: &States| {
        newest(states)
            .iter()
            .all(|s| s.as_ref().is_some_and(|s| s.mode == AgentMode::Following))
    };
    wait_for(
        "both FR3s following the coordinator",
        Duration::from_secs(30),
        || following(&states),
    );
    let tip = |s: &ArmState| nalgebra::Vector3::from(s.pose.position);
    let start: Vec<f64> = newest(&states)
        .iter()
        .zip(&grasps)
        .map(|(s, g)| (tip(s.as_ref().unwrap()) - g).norm())
        .collect();
    // The service's task: its approach and onto-grasp phases are per-arm Cartesian moves.
    let out = Command::new(env!("CARGO_BIN_EXE_coop"))
        .args(["task", "submit", "--carry-to", "0.45,0,0.45", "--no-place"])
        .args(["--scenario", &path, "--cell", &cell, "--connect", &coord_ep])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut closest = [f64::INFINITY; 2];
    let until = Instant::now() + Duration::from_secs(15);
    while Instant::now() < until && closest.iter().any(|d| *d > 3e-3) {
        for (k, s) in newest(&states).iter().enumerate() {
            closest[k] = closest[k].min((tip(s.as_ref().unwrap()) - grasps[k]).norm());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "approach: from {:.1} / {:.1} mm to {:.2} / {:.2} mm of the grasps",
        start[0] * 1e3,
        start[1] * 1e3,
        closest[0] * 1e3,
        closest[1] * 1e3
    );
    for k in 0..2 {
        assert!(
            start[k] > 0.1,
            "arm {k} started {} m from its grasp",
            start[k]
        );
        assert!(
            closest[k] < 5e-3,
            "arm {k} came {} m close to its grasp",
            closest[k]
        );
    }
    // Commands stop: the coordinator dies. Each agent holds itself in safe mode, and
    // the robots, which still get torques every millisecond, report nothing.
    coord.kill().unwrap();
    let killed = Instant::now();
    coord.wait().unwrap();
    wait_for("both agents safe", Duration::from_secs(2), || {
        newest(&states)
            .iter()
            .all(|s| s.as_ref().is_some_and(|s| s.mode == AgentMode::Safe))
    });
    let safe_after = killed.elapsed();
    std::thread::sleep(Duration::from_secs(1));
    let faults: Vec<_> = states
        .lock()
        .unwrap()
        .iter()
        .filter(|(at, s)| *at >= killed && s.health.robot_fault.is_some())
        .map(|(_, s)| s.health.robot_fault.clone())
        .collect();
    println!(
        "safe {:.0} ms after the coordinator was killed",
        safe_after.as_secs_f64() * 1e3
    );
    assert!(faults.is_empty(), "the robots reported {faults:?}");
    // A new coordinator: the agents follow it again.
    let mut coord = coordinator(&path, &cell, &coord_ep, &watch_ep);
    let back = Instant::now();
    wait_for(
        "both FR3s back under a new coordinator",
        Duration::from_secs(20),
        || following(&states),
    );
    println!(
        "rejoined {:.1} s after the new coordinator started",
        back.elapsed().as_secs_f64()
    );
    // An agent dies and restarts: it connects to its robot again, builds its model
    // from the URDF the robot serves, and the cell takes it back.
    agents[0].kill().unwrap();
    agents[0].wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    states.lock().unwrap().clear();
    agents[0] = spawn_agent(0);
    let restarted = Instant::now();
    wait_for(
        "the restarted agent following again",
        Duration::from_secs(20),
        || following(&states),
    );
    let faults: Vec<_> = states
        .lock()
        .unwrap()
        .iter()
        .filter_map(|(_, s)| s.health.robot_fault.clone())
        .collect();
    println!(
        "agent 0 restarted: following again {:.1} s later; robot faults {faults:?}",
        restarted.elapsed().as_secs_f64()
    );
    coord.kill().unwrap();
    coord.wait().unwrap();
    for a in &mut agents {
        a.kill().unwrap();
        a.wait().unwrap();
    }
    drop(sims);
}
