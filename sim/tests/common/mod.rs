//! Helpers shared by the simulator's tests.
#![allow(dead_code, unused_imports)]

use std::path::PathBuf;

use coordinator::{InternalChange, InternalSchedule, Timing, Trajectory, Waypoint};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use sim::{ClosedLoop, NoObserver, Scenario};

pub use coop_testkit::bounds::CRUSHED_N;
pub use coop_testkit::machine::{Canary, CanaryReport, one_cell_at_a_time};
pub use coop_testkit::paths::temp_out;

/// Path of a shipped scenario.
pub fn scenario_path(name: &str) -> PathBuf {
    coop_testkit::paths::scenario(name)
}

/// `sim launch SCENARIO --quiet --out OUT EXTRA…` started, its stderr piped (read
/// it with [`coordinator_endpoint`]).
pub fn spawn_launch(
    scenario: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("launch")
        .arg(scenario)
        .arg("--quiet")
        .args(extra)
        .arg("--out")
        .arg(out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// A launch started with [`spawn_launch`] waited for: it must succeed; its log (the
/// launcher's stderr, drained by `log`) and its `metrics.json`.
pub fn finish_launch(
    mut launch: std::process::Child,
    log: std::thread::JoinHandle<String>,
    out: &std::path::Path,
) -> (sim::launch::LaunchMetrics, String) {
    let status = launch.wait().unwrap();
    let log = log.join().unwrap();
    assert!(status.success(), "sim launch failed:\n{log}");
    let text = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    (serde_json::from_str(&text).unwrap(), log)
}

/// The `coop` client built beside `sim`.
pub fn coop() -> PathBuf {
    let p = std::path::Path::new(env!("CARGO_BIN_EXE_sim")).with_file_name("coop");
    assert!(
        p.exists(),
        "{} is not built (cargo build --workspace)",
        p.display()
    );
    p
}

/// A `coop` client of the cell of `scenario` at `endpoint`: each call runs `coop
/// ARGS… --scenario … --connect …` and gives its exit code and what it printed
/// (also printed, for a failing test's output).
pub fn coop_client(
    scenario: &std::path::Path,
    endpoint: &str,
) -> impl Fn(&[&str]) -> (Option<i32>, String) {
    let (scenario, endpoint) = (scenario.to_path_buf(), endpoint.to_string());
    move |args: &[&str]| {
        let o = std::process::Command::new(coop())
            .args(args)
            .arg("--scenario")
            .arg(&scenario)
            .args(["--connect", &endpoint])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        println!("coop {args:?}: {text}");
        (o.status.code(), text)
    }
}

/// A running `sim launch`'s coordinator endpoint, read from the launcher's stderr
/// (the line that says where to `--connect`), and the rest of its stderr, drained on a
/// thread meanwhile so the launcher never blocks on it.
pub fn coordinator_endpoint(
    launch: &mut std::process::Child,
) -> (String, std::thread::JoinHandle<String>) {
    use std::io::{BufRead, BufReader};
    let mut stderr = BufReader::new(launch.stderr.take().expect("sim launch's stderr piped"));
    let mut endpoint = None;
    let mut line = String::new();
    while endpoint.is_none() && stderr.read_line(&mut line).unwrap() > 0 {
        endpoint = line
            .split("--connect ")
            .nth(1)
            .map(|e| e.trim().to_string());
        line.clear();
    }
    let endpoint = endpoint.expect("sim launch names the coordinator's endpoint");
    let rest = std::thread::spawn(move || {
        let mut rest = String::new();
        for l in stderr.lines() {
            rest.push_str(&l.unwrap());
            rest.push('\n');
        }
        rest
    });
    (endpoint, rest)
}

/// `sim run` of shipped scenario `name` with `args`, writing into `out`; it must
/// succeed (its stderr is the failure's message). Returns its output.
pub fn sim_run(name: &str, args: &[&str], out: &std::path::Path) -> std::process::Output {
    sim_on("run", name, args, out)
}

/// `sim SUBCOMMAND` of shipped scenario `name` with `args`, writing into `out`; it
/// must succeed (its stderr is the failure's message). Returns its output.
fn sim_on(
    subcommand: &str,
    name: &str,
    args: &[&str],
    out: &std::path::Path,
) -> std::process::Output {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg(subcommand)
        .arg(scenario_path(name))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "sim {subcommand} {name}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    run
}

/// Shipped scenario `name`'s text for a variant called `variant` written anywhere:
/// renamed, its UR5 model's path made absolute. The test edits the rest.
pub fn scenario_variant(name: &str, variant: &str) -> String {
    let shipped = scenario_path(name);
    let arms = shipped.parent().unwrap().join("../arms/ur5.urdf");
    std::fs::read_to_string(&shipped)
        .unwrap()
        .replace(
            "\"../arms/ur5.urdf\"",
            &format!("{:?}", arms.canonicalize().unwrap()),
        )
        .replace(
            &format!("name = \"{name}\""),
            &format!("name = \"{variant}\""),
        )
}

/// A shipped scenario, loaded.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(scenario_path(name)).unwrap()
}

/// A scenario that holds the initial pose, with a set-point step of the absolute pose
/// at `t_step` (position offset and rotation vector), no internal wrench.
pub fn absolute_step(
    mut s: Scenario,
    t_step: f64,
    dp: Vector3<f64>,
    drot: Vector3<f64>,
    omega: f64,
) -> Scenario {
    let p0 = s.object_pose.translation.vector;
    let q0 = s.object_pose.rotation;
    s.trajectory = Trajectory::new(
        vec![
            Waypoint {
                time: 0.0,
                position: p0,
                orientation: q0,
            },
            Waypoint {
                time: t_step,
                position: p0 + dp,
                orientation: UnitQuaternion::from_scaled_axis(drot) * q0,
            },
        ],
        Timing::Step,
    )
    .unwrap();
    s.internal = InternalSchedule::new(s.arms.len() - 1, vec![]).unwrap();
    s.controller.gains.kp = [omega * omega; 6];
    s.controller.gains.kv = [2.0 * omega; 6];
    s
}

/// Holds the initial pose; steps the desired internal wrench of pair 0 to `wrench` at `t_step`.
pub fn internal_step(mut s: Scenario, t_step: f64, wrench: Vector6<f64>) -> Scenario {
    s.trajectory = Trajectory::hold(s.object_pose.translation.vector, s.object_pose.rotation);
    s.internal = InternalSchedule::new(
        s.arms.len() - 1,
        vec![InternalChange {
            time: t_step,
            ramp: 0.0,
            pair: Some(0),
            wrench,
        }],
    )
    .unwrap();
    s
}

/// Runs `s` for its duration, calling `each` after every cycle.
pub fn run_with(s: &Scenario, mut each: impl FnMut(&ClosedLoop)) -> ClosedLoop {
    let mut cl = ClosedLoop::new(s).unwrap();
    for _ in 0..s.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
        each(&cl);
    }
    cl
}

/// The largest cycle-to-cycle change of any arm's commanded torque, as a fraction of
/// that joint's limit (`scenario`'s models), over the cycles `observe` is told to
/// count: how bumpless a transfer was.
pub struct TorqueSteps {
    /// Effort limits per arm and joint.
    pub limits: Vec<Vec<f64>>,
    last: Vec<Vec<f64>>,
    /// The largest step counted so far, fraction of a limit.
    pub largest: f64,
}

impl TorqueSteps {
    /// Starting from the torques `cl` holds now.
    pub fn new(s: &Scenario, cl: &ClosedLoop) -> Self {
        Self {
            limits: s.arms.iter().map(|a| a.model.effort_limits()).collect(),
            last: cl
                .world
                .arms
                .iter()
                .map(|a| a.tau_command.clone())
                .collect(),
            largest: 0.0,
        }
    }

    /// After a cycle: the step since the last one (counted with `count`).
    pub fn observe(&mut self, cl: &ClosedLoop, count: bool) {
        for (i, a) in cl.world.arms.iter().enumerate() {
            if count {
                for (j, tau) in a.tau_command.iter().enumerate() {
                    let step = (tau - self.last[i][j]).abs() / self.limits[i][j];
                    self.largest = self.largest.max(step);
                }
            }
            self.last[i].clone_from(&a.tau_command);
        }
    }
}

/// A launch's metrics, and what the canary saw of the machine meanwhile.
pub struct Launched {
    /// `metrics.json`.
    pub m: sim::launch::LaunchMetrics,
    /// The canary of the test process during the launch.
    pub canary: CanaryReport,
}

/// Runs `sim launch NAME --quiet --out OUT extra…` with the canary watching; returns
/// its metrics.
pub fn launch(name: &str, out: &std::path::Path, extra: &[&str]) -> Launched {
    let canary = Canary::start();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("launch")
        .arg(scenario_path(name))
        .args(["--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let canary = canary.stop();
    println!("{}", canary.verdict());
    assert!(
        output.status.success(),
        "sim launch failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let m =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    Launched { m, canary }
}

pub use coop_testkit::mutate::mcap_topics;

/// What a launch of `two-arm-carry` must have done, whatever else its test checks:
/// the bounds are each test's own (and say what was measured there).
pub struct Carried {
    /// How long the task ran, s.
    pub task_s: f64,
    /// Absolute position error RMS bound, m.
    pub position_rms_m: f64,
    /// Internal force error RMS bound, N.
    pub internal_force_rms_n: f64,
    /// Absolute position error max bound, m (None: not bounded by this test).
    pub position_max_m: Option<f64>,
    /// Internal force error max bound, N (None: not bounded by this test).
    pub internal_force_max_n: Option<f64>,
    /// How far the object may sag below its path, m.
    pub drop_m: f64,
    /// The error bounds are accuracy, not stability: asserted only on a machine the
    /// canary found quiet (a host that stalled every process for 11 ms at a time gave
    /// a clean launch 3.5 N RMS), the rest always.
    pub accuracy: bool,
}

impl Carried {
    /// The bounds of a clean launch of two-arm-carry: absolute position RMS < 1 mm,
    /// internal force RMS < 2 N (accuracy: on a quiet machine), sag under 2 mm, the
    /// whole 6 s task.
    pub fn clean() -> Self {
        Self {
            task_s: 6.0,
            position_rms_m: 1e-3,
            internal_force_rms_n: 2.0,
            position_max_m: None,
            internal_force_max_n: None,
            drop_m: 2e-3,
            accuracy: true,
        }
    }
}

/// Asserts that the task ran to its end and carried the object its 300 mm within
/// `b`, not crushed ([`CRUSHED_N`]), with torques within their limits, and that
/// every agent ended in safe mode (the final stop). `test` names the test in the gate
/// log.
pub fn assert_carried(test: &str, l: &Launched, b: Carried) {
    let (m, run, world) = (&l.m, &l.m.run, &l.m.world);
    assert_eq!(m.trip, None, "a healthy cell tripped");
    assert!(
        (run.sim_time_s - b.task_s).abs() < 0.01,
        "task time {run:?}"
    );
    assert!(
        (world.object_travel_max_m - 0.3).abs() < 0.005,
        "travel {world:?}"
    );
    assert!(world.object_drop_max_m < b.drop_m, "dropped {world:?}");
    assert!(world.grasp_force_max_n < CRUSHED_N, "crushed {world:?}");
    let errors = || {
        assert!(run.absolute_position_rms_m < b.position_rms_m, "{run:?}");
        assert!(run.internal_force_rms_n < b.internal_force_rms_n, "{run:?}");
        if let Some(max) = b.position_max_m {
            assert!(run.absolute_position_max_m < max, "{run:?}");
        }
        if let Some(max) = b.internal_force_max_n {
            assert!(run.internal_force_max_n < max, "{run:?}");
        }
    };
    if b.accuracy {
        coop_testkit::gate::when_quiet(test, "position and internal force RMS", &l.canary, errors);
    } else {
        errors();
    }
    assert!(run.peak_torque_ratio < 1.0, "{run:?}");
    assert!(world.peak_torque_ratio < 1.0, "{world:?}");
    assert_every_agent_ended_safe(m);
}

/// Every agent ended in safe mode: it obeyed the coordinator's final stop.
pub fn assert_every_agent_ended_safe(m: &sim::launch::LaunchMetrics) {
    assert!(
        m.agents
            .iter()
            .all(|a| a.final_mode == coop_protocol::AgentMode::Safe),
        "{:?}",
        m.agents
    );
}

/// Why a MuJoCo test skips.
pub const NO_MUJOCO: &str =
    "no Python with mujoco and numpy (run scripts/franka-sim-test.sh --install-only)";

/// The Python with mujoco and numpy (scripts/franka-sim-test.sh's venv, or
/// `COOP_FRANKA_PYTHON`), if there is one.
pub fn mujoco_python() -> Option<PathBuf> {
    coop_testkit::python::venv_with(
        "COOP_FRANKA_PYTHON",
        "target/franka-sim",
        &["mujoco", "numpy"],
    )
}

/// Why a test of the MuJoCo world process skips.
pub const NO_MUJOCO_WORLD: &str = "no Python with mujoco, numpy, eclipse-zenoh and cbor2 (run scripts/franka-sim-test.sh --install-only)";

/// The Python that runs the MuJoCo world process (mujoco, numpy, eclipse-zenoh,
/// cbor2): the one `sim launch --world mujoco` finds too.
pub fn mujoco_world_python() -> Option<PathBuf> {
    coop_testkit::python::venv_with(
        "COOP_FRANKA_PYTHON",
        "target/franka-sim",
        &["mujoco", "numpy", "zenoh", "cbor2"],
    )
}

/// `sim mjcf SCENARIO --out OUT`: the cell's MJCF and the MuJoCo world's settings
/// written into `out`; the path of the settings (`NAME.world.json`).
pub fn sim_mjcf(name: &str, out: &std::path::Path) -> PathBuf {
    sim_on("mjcf", name, &[], out);
    out.join(format!("{name}.world.json"))
}

/// Runs `worlds/mujoco/SCRIPT` with `python`, the `args` and `job` (JSON) on its
/// stdin; the JSON it prints. Fails the test, with the script's stderr, when it fails.
pub fn mujoco_script(
    python: &std::path::Path,
    script: &str,
    args: &[&str],
    job: Option<&serde_json::Value>,
) -> serde_json::Value {
    use std::io::Write;
    let mut child = std::process::Command::new(python)
        .arg(
            coop_testkit::paths::root()
                .join("worlds/mujoco")
                .join(script),
        )
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    if let Some(job) = job {
        stdin.write_all(job.to_string().as_bytes()).unwrap();
    }
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}
