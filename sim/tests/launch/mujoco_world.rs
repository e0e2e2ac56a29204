//! The MuJoCo world as a process (`worlds/mujoco/world.py`, docs/worlds.md): it
//! serves two-arm-pick-place's arms, as `sim mjcf` models them, to two real
//! `sim agent` processes over Zenoh, exactly as `sim world` would. With no coordinator
//! the agents hold their arms where they start against gravity (tens of N·m at the
//! shoulders); MuJoCo and the agents' model agree, so the arms stay within 1 mrad,
//! every torque is taken and none refused, at 1 kHz. And a whole service carries
//! in it; a weak grip slips; and `sim compare` carries two-arm-real in both worlds.
//! Needs the Python of scripts/franka-sim-test.sh (mujoco, eclipse-zenoh, cbor2);
//! without it the test is skipped and counted in the gate log.

use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common;

#[test]
fn the_mujoco_world_serves_a_cells_arms_to_their_agents() {
    let test = "the_mujoco_world_serves_a_cells_arms_to_their_agents";
    let Some(python) = common::mujoco_world_python() else {
        coop_testkit::gate::skip(test, "the MuJoCo world over Zenoh", common::NO_MUJOCO_WORLD);
        return;
    };
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("mujoco-world");
    let scenario = common::scenario_path("two-arm-pick-place");
    let sim = env!("CARGO_BIN_EXE_sim");
    let job = common::sim_mjcf("two-arm-pick-place", &out);
    let cell = format!("mj{}", std::process::id());
    let endpoint = coop_testkit::ports::free_endpoint();
    let world = Command::new(&python)
        .arg(coop_testkit::paths::root().join("worlds/mujoco/world.py"))
        .args(["--job", job.to_str().unwrap()])
        .args(["--cell", &cell, "--listen", &endpoint, "--seconds", "7"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let agents: Vec<_> = (0..2)
        .map(|i| {
            Command::new(sim)
                .args(["agent", "--scenario", scenario.to_str().unwrap()])
                .args(["--arm", &i.to_string(), "--cell", &cell])
                .args(["--connect", &endpoint, "--duration", "4"])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for (i, a) in agents.into_iter().enumerate() {
        let o = a.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "agent {i}: {err}");
        assert!(err.contains("driven by Zenoh driver"), "agent {i}: {err}");
    }
    let o = world.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    println!("mujoco world: {v}");
    let s = common::scenario("two-arm-pick-place");
    for (i, a) in v["arms"].as_array().unwrap().iter().enumerate() {
        let torques = a["torques"].as_u64().unwrap();
        // 4 s of an agent at 1 kHz, less its start.
        assert!(torques > 3000, "arm {i}: {torques} torques");
        assert_eq!(a["refused"].as_u64(), Some(0), "arm {i}");
        // What held it: the agent's torques against gravity (the shoulder's tens of
        // N·m), not the world's brakes.
        let peak = a["peak_applied_nm"].as_f64().unwrap();
        assert!(peak > 10.0, "arm {i}: {peak} N·m at most");
        let q: Vec<f64> = serde_json::from_value(a["q"].clone()).unwrap();
        let off = q
            .iter()
            .zip(&s.arms[i].q_start)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("arm {i}: {off:.2e} rad from where it started");
        assert!(off < 1e-3, "arm {i}: {off} rad");
    }
    assert_eq!(v["torques_refused"].as_u64(), Some(0));
    assert!(v["cycles"].as_u64().unwrap() > 5000, "{v}");
    std::fs::remove_dir_all(&out).ok();
}

/// The Python that runs a real-time MuJoCo world for `test` (`what` it checks), or
/// None with the skip counted: the Python must have its packages, and SCHED_FIFO be
/// permitted — the world keeps 1 kHz only on it, as sim launch runs it (at normal
/// priority 4 of 6 carries tripped, docs/worlds.md).
fn real_time_world(test: &str, what: &str) -> Option<std::path::PathBuf> {
    // sim finds the same Python (COOP_FRANKA_PYTHON, or target/franka-sim).
    let Some(python) = common::mujoco_world_python() else {
        coop_testkit::gate::skip(test, what, common::NO_MUJOCO_WORLD);
        return None;
    };
    let rt = Command::new(&python)
        .args([
            "-c",
            "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !rt {
        coop_testkit::gate::skip(test, what, "SCHED_FIFO is not permitted here");
        return None;
    }
    Some(python)
}

/// The agents' missed-deadline fraction up to which a MuJoCo launch's accuracy is
/// asserted.
const MISSED_FOR_ACCURACY: f64 = 0.02;

/// `check` (`what` a MuJoCo launch achieved) for a launch whose agents missed at
/// most [`MISSED_FOR_ACCURACY`] of their deadlines (`missed`) on a machine the
/// `canary` found quiet; skipped and counted otherwise. The MuJoCo world's results
/// follow its timing (docs/worlds.md): on a machine busy from outside, which the
/// canary inside does not always see, its agents miss 4–11 % of their deadlines.
fn when_kept_deadlines(
    what: &str,
    missed: f64,
    canary: &coop_testkit::machine::CanaryReport,
    check: impl FnOnce(),
) {
    println!(
        "MuJoCo: the agents missed {:.2} % of their deadlines",
        missed * 1e2
    );
    if missed > MISSED_FOR_ACCURACY {
        coop_testkit::gate::skip(
            "launch::mujoco",
            what,
            &format!(
                "the agents missed {:.1} % of their deadlines (asserted up to {:.0} %)",
                missed * 1e2,
                MISSED_FOR_ACCURACY * 1e2
            ),
        );
    } else {
        coop_testkit::gate::when_quiet("launch::mujoco", what, canary, check);
    }
}

/// `sim launch two-arm-pick-place --world mujoco`: the whole service — approach,
/// grasp, squeeze, carry, place, release, both tasks — with MuJoCo as the world,
/// through the real agents and coordinator. Both tasks end `done`, the box placed
/// within 1 mm where it was asked (the truth: MuJoCo's), no trip; on a quiet machine
/// the true internal force (from MuJoCo's contact forces on the pads) within 0.5 N
/// RMS and the coordinator's absolute error within 0.5 mm (measured 0.094 N and
/// 0.045 mm, docs/worlds.md), when the agents missed at most 2 % of their
/// deadlines. The grippers hold the box by their fingers' friction; MuJoCo reports
/// no slip and no collision.
#[test]
fn two_arm_pick_place_carries_in_mujoco() {
    let test = "two_arm_pick_place_carries_in_mujoco";
    if real_time_world(test, "a service in MuJoCo").is_none() {
        return;
    }
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("mujoco-launch");
    let l = common::launch(
        "two-arm-pick-place",
        &out,
        &["--world", "mujoco", "--no-record", "--duration", "30"],
    );
    assert!(l.m.trip.is_none(), "{:?}", l.m.trip);
    let m = &l.m.run;
    assert!(
        out.join("two-arm-pick-place.xml").is_file(),
        "the model beside the outputs"
    );
    assert_eq!(m.tasks.len(), 2, "{:?}", m.tasks);
    for t in &m.tasks {
        let off = t.place_position_error_m.expect("placed");
        println!(
            "task {}: {:?}, placed {:.3} mm off",
            t.id,
            t.outcome,
            off * 1e3
        );
        assert!(t.succeeded(), "{t:?}");
        assert!(off < 1e-3, "task {}: {off} m", t.id);
    }
    let internal = m.internal_force_true_rms_n.expect("the truth read");
    println!(
        "in MuJoCo: absolute RMS {:.3} mm, internal force {internal:.3} N true",
        m.absolute_position_rms_m * 1e3
    );
    // The accuracy follows the Python world's timing: the agents' missed deadlines
    // (1.4 % at 0.045 mm, 4–7 % at 0.2–1 mm on a machine busy from outside, which the
    // canary inside does not see). The bound holds for a launch that kept them.
    let what = "two-arm-pick-place in MuJoCo within 0.5 N true and 0.5 mm";
    when_kept_deadlines(what, l.m.missed_deadline_fraction, &l.canary, || {
        assert!(
            internal < 0.5 && m.absolute_position_rms_m < 5e-4,
            "{internal} N, {} m",
            m.absolute_position_rms_m
        )
    });
    // MuJoCo's contacts: the fingers held the box without slipping (what the
    // tools moved on it: the pads' compliance, 0.4 mm measured), and it only ever
    // touched the table and the pads.
    let world = &l.m.world;
    assert_eq!(world.grasp, "contact");
    assert_eq!(world.slip_max_m.len(), 2);
    for (i, slip) in world.slip_max_m.iter().enumerate() {
        assert!(*slip < 1e-3, "arm {i} slipped {slip} m");
    }
    assert!(world.collisions.is_empty(), "{:?}", world.collisions);
    common::assert_every_agent_ended_safe(&l.m);
    std::fs::remove_dir_all(&out).ok();
}

/// A grip too weak for the box (8 N a finger, under the 12.3 N Coulomb limit of
/// `the_fingers_hold_the_box_above_the_coulomb_limit_and_it_slips_below`): the squeeze
/// slides the box through the fingers once the grasp is confirmed. The coordinator
/// notices — the carry's task ends `grasp_slipped` naming the squeeze it holds —
/// rather than carrying on as if it held, and holds with what the grasp holds (no
/// trip, no collision); MuJoCo measures the slip (3.6 and 5.4 mm measured).
#[test]
fn a_grip_too_weak_slips_in_mujoco_and_the_coordinator_notices() {
    let test = "a_grip_too_weak_slips_in_mujoco_and_the_coordinator_notices";
    let Some(_python) = common::mujoco_world_python() else {
        coop_testkit::gate::skip(test, "a weak grip in MuJoCo", common::NO_MUJOCO_WORLD);
        return;
    };
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("mujoco-weak");
    std::fs::create_dir_all(&out).unwrap();
    let capture = "capture = { position = 0.005, angle = 0.05 }";
    let text = common::scenario_variant("two-arm-pick-place", "two-arm-weak-grip").replacen(
        capture,
        &format!("{capture}\nfingers = {{ grip_force = 8.0 }}"),
        1,
    );
    assert!(
        text.contains("grip_force = 8.0"),
        "the variant grips weakly"
    );
    let file = out.join("two-arm-weak-grip.toml");
    std::fs::write(&file, text).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("launch")
        .arg(&file)
        .args([
            "--world",
            "mujoco",
            "--quiet",
            "--no-record",
            "--duration",
            "12",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let m: sim::launch::LaunchMetrics =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
            .unwrap_or_else(|e| panic!("{e}: {stderr}"));
    let task = m.run.tasks.first().expect("task 1 ran");
    println!(
        "task 1: {:?} {:?}; trip {:?}; slip {:?} m",
        task.outcome, task.reason, m.trip, m.world.slip_max_m
    );
    assert!(!task.succeeded(), "{task:?}");
    let reason = task.reason.as_ref().expect("a reason");
    assert_eq!(reason.check, "grasp_slipped", "{reason:?}");
    assert!(
        reason.detail.contains("of its 20.0 N squeeze"),
        "{reason:?}"
    );
    assert!(
        m.world.slip_max_m.iter().any(|s| *s > 2e-3),
        "MuJoCo saw it slip: {:?}",
        m.world.slip_max_m
    );
    assert!(m.trip.is_none(), "held, not tripped: {:?}", m.trip);
    assert!(m.world.collisions.is_empty(), "{:?}", m.world.collisions);
    std::fs::remove_dir_all(&out).ok();
}

/// `sim compare two-arm-real`: the real-arm cell — mass and tool errors, joint
/// friction, actuator lag and ripple, a biased, drifting, lagging wrist sensor — with
/// every remedy of its agents on (friction feed-forward, the disturbance observer,
/// tare and tool weight), launched in coop's world and then in MuJoCo's, where the
/// friction is the scenario's law applied by the world as an implicit damping, in
/// place of the model's `frictionloss`, and the grasp is by the
/// fingers. The task is done in coop's world, the box placed within 1 mm (truth);
/// nothing collides in MuJoCo's, and there, for a launch whose agents kept their
/// deadlines on a quiet machine, the task is done and the box placed within 2 mm.
/// The table prints both columns (docs/worlds.md has the figures).
#[test]
fn two_arm_real_with_its_remedies_is_done_in_both_worlds() {
    let test = "two_arm_real_with_its_remedies_is_done_in_both_worlds";
    if real_time_world(test, "two-arm-real in both worlds").is_none() {
        return;
    }
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("compare-real");
    let canary = common::Canary::start();
    let o = Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("compare")
        .arg(common::scenario_path("two-arm-real"))
        .args(["--duration", "20", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let canary = canary.stop();
    println!("{}", canary.verdict());
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("{stdout}");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("| two-arm-real | coop's world | MuJoCo (contact grasp) |"));
    // MuJoCo's arms have the plant's friction (the model's own approximation; the
    // world applies the law the job carries).
    let model = std::fs::read_to_string(out.join("mujoco/two-arm-real.xml")).unwrap();
    assert!(
        model.contains("damping=\"10.0\" frictionloss=\"7.0\""),
        "the shoulder's friction"
    );
    let job: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("mujoco/two-arm-real.world.json")).unwrap(),
    )
    .unwrap();
    let law = &job["arms"][0]["friction"];
    assert_eq!(law["coulomb"][0].as_f64(), Some(7.0), "{law}");
    assert_eq!(law["stiction"][0].as_f64(), Some(1.5), "{law}");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let ran = |world: &str| -> sim::launch::LaunchMetrics {
        serde_json::from_value(c[world]["ran"].clone())
            .unwrap_or_else(|e| panic!("{world}: {e}: {}", c[world]))
    };
    let done_in = |world: &str, m: &sim::launch::LaunchMetrics, bound: f64| {
        assert!(m.trip.is_none(), "{world}: {:?}", m.trip);
        assert_eq!(m.run.tasks.len(), 1, "{world}: {:?}", m.run.tasks);
        let t = &m.run.tasks[0];
        assert!(t.succeeded(), "{world}: {t:?}");
        let off = t.place_position_error_m.expect("placed");
        println!("{world}: placed {:.3} mm off", off * 1e3);
        assert!(off < bound, "{world}: placed {off} m off");
        let phases: Vec<_> = t.phases.iter().map(|p| p.phase.name()).collect();
        assert_eq!(
            phases,
            ["approach", "grasp", "carry", "place", "release"],
            "{world}"
        );
    };
    done_in("coop", &ran("coop"), 1e-3);
    // MuJoCo's run: launched to its end, and nothing collided.
    let m = ran("mujoco");
    assert!(m.world.collisions.is_empty(), "{:?}", m.world.collisions);
    // Its outcome follows the Python world's timing: on a machine busy from outside,
    // its squeeze has tripped the grasp (55–68 N) where a quiet one carries. Done,
    // and placed within 2 mm (its place has ended early enough to leave the box
    // 1.6 mm off once in six, 0.12–0.21 mm in the others), for a launch whose agents
    // kept their deadlines on a quiet machine; skipped and counted otherwise.
    when_kept_deadlines(
        "two-arm-real done in MuJoCo",
        m.missed_deadline_fraction,
        &canary,
        || done_in("mujoco", &m, 2e-3),
    );
    std::fs::remove_dir_all(&out).ok();
}
