//! A cell on loopback for the multi-process tests: the world in the test process, the
//! agents and the coordinator as child processes.
#![allow(dead_code)]

use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::Duration;

use coop_protocol::keys::CellKeys;
use sim::Scenario;
use sim::world_node::WorldSummary;
use zenoh::Wait;

/// The scenario every multi-process test runs.
pub const SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/scenarios/two-arm-carry.toml"
);

pub use coop_testkit::bounds::CRUSHED_N;
pub use coop_testkit::machine::{Canary, one_cell_at_a_time};
pub use coop_testkit::ports::free_endpoint;

/// Runs the simulated world on a thread, listening on `endpoint`, for `duration` s, on
/// SCHED_FIFO 20 as `sim world` runs in a launched cell (at normal priority the
/// cell's real-time processes would delay it, and the physics with it).
pub fn start_world(
    scenario: &Scenario,
    cell: &str,
    endpoint: &str,
    duration: f64,
) -> JoinHandle<anyhow::Result<WorldSummary>> {
    let options = sim::world_node::WorldOptions {
        keys: CellKeys::new("coop", cell).unwrap(),
        zenoh: coop_link::ZenohArgs {
            listen: vec![endpoint.to_string()],
            mode: Some("peer".into()),
            ..Default::default()
        },
        duration,
        brake_after: Duration::from_millis(50),
        verbose: false,
        faults: Default::default(),
    };
    let scenario = scenario.clone();
    std::thread::spawn(move || {
        coop_nodes::realtime::elevate("world", Some(20));
        sim::world_node::run_world(&scenario, &options)
    })
}

/// Starts the coordinator, connected to the world and listening for agents.
pub fn spawn_coordinator(cell: &str, world: &str, listen: &str, stdout: Stdio) -> Child {
    coop_nodes::child::die_with_parent(&mut Command::new(env!("CARGO_BIN_EXE_coordinator")))
        .args([
            "--scenario",
            SCENARIO,
            "--cell",
            cell,
            "--connect",
            world,
            "--listen",
            listen,
            "--rt-priority",
            "20",
        ])
        .stdout(stdout)
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Starts arm `arm`'s agent for `duration` s, connected to `endpoints`.
pub fn spawn_agent(arm: u16, cell: &str, endpoints: &[&str], duration: f64) -> Child {
    let duration = duration.to_string();
    let mut args = vec!["--duration", &duration, "--rt-priority", "20"];
    args.extend(endpoints.iter().flat_map(|e| ["--connect", e]));
    spawn_agent_of(SCENARIO, arm, cell, &args, Stdio::null())
}

/// Starts arm `arm`'s agent of the scenario file `scenario` in `cell`, with `args`
/// after those; its standard output discarded, its standard error to `stderr`.
pub fn spawn_agent_of(scenario: &str, arm: u16, cell: &str, args: &[&str], stderr: Stdio) -> Child {
    coop_nodes::child::die_with_parent(&mut Command::new(env!("CARGO_BIN_EXE_arm-agent")))
        .args([
            "--scenario",
            scenario,
            "--arm",
            &arm.to_string(),
            "--cell",
            cell,
        ])
        .args(args)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// A session subscribed to the coordinator's status, as an operator's tool would be.
pub fn watch_status(
    cell: &str,
    coordinator: &str,
) -> (
    zenoh::Session,
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
) {
    let session = peer_session(None, &[coordinator]);
    let status = session
        .declare_subscriber(CellKeys::new("coop", cell).unwrap().status())
        .wait()
        .unwrap();
    (session, status)
}

/// Every state an arm sends, with when it was heard.
pub type States =
    std::sync::Arc<std::sync::Mutex<Vec<(std::time::Instant, coop_protocol::ArmState)>>>;

/// A session listening on `endpoint` that the agents also talk to: it keeps each
/// state whole (for what [`watch_states`] leaves out: poses, health). Keep the
/// subscriber while watching.
pub fn record_states(
    cell: &str,
    endpoint: &str,
) -> (zenoh::Session, zenoh::pubsub::Subscriber<()>, States) {
    let states = States::default();
    let sink = states.clone();
    let (watcher, sub) = on_states(cell, endpoint, move |at, st| {
        sink.lock().unwrap().push((at, st));
    });
    (watcher, sub, states)
}

/// Shipped FR3 scenario `name` (`two-fr3-*`) for a test, written to a temporary file
/// named after `cell`: its model path made absolute, its first `franka.len()` arms on
/// the FR3s at those addresses (franka-sim: no real-time kernel) with the agent's
/// momentum observer as their wrench (an FR3 has no wrist sensor), then `edit`.
pub fn fr3_scenario(
    name: &str,
    cell: &str,
    franka: &[String],
    edit: impl FnOnce(String) -> String,
) -> std::path::PathBuf {
    let root = coop_testkit::paths::root();
    let mut text = std::fs::read_to_string(coop_testkit::paths::scenario(name)).unwrap();
    let urdf = root.join("config/arms/fr3.urdf");
    text = text.replace(
        "\"../arms/fr3.urdf\"",
        &format!("{:?}", urdf.display().to_string()),
    );
    for a in franka {
        // One arm at a time: the first `base_link` line not yet followed by a driver.
        text = text.replacen(
            "base_link = \"base\"\ntip",
            &format!(
                "base_link = \"base\"\ndriver = \"franka\"\naddress = \"{a}\"\nrealtime = false\ntip"
            ),
            1,
        );
    }
    if !franka.is_empty() {
        text = text.replace(
            "[agent]\n",
            "[agent.estimation]\nwrench_source = \"observer\"\nobserver_gain = 300.0\n\n[agent]\n",
        );
    }
    let path = std::env::temp_dir().join(format!("coop-{cell}.toml"));
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// The box was neither dropped (sagged under 5 mm) nor crushed ([`CRUSHED_N`]):
/// asserted whatever the machine.
pub fn assert_box_safe(w: &WorldSummary) {
    assert!(w.object_drop_max_m < 0.005, "dropped: {w:?}");
    assert!(w.grasp_force_max_n < CRUSHED_N, "crushed: {w:?}");
}

/// Every state's (arrival, arm, mode), as a watcher saw it.
pub type Seen =
    std::sync::Arc<std::sync::Mutex<Vec<(std::time::Instant, u16, coop_protocol::AgentMode)>>>;

/// A session listening on `endpoint` that every agent also talks to: it notes each
/// state as it is sent. Keep the subscriber while watching.
pub fn watch_states(
    cell: &str,
    endpoint: &str,
) -> (zenoh::Session, zenoh::pubsub::Subscriber<()>, Seen) {
    let seen: Seen = Seen::default();
    let sink = seen.clone();
    let (watcher, states) = on_states(cell, endpoint, move |at, st| {
        sink.lock().unwrap().push((at, st.arm, st.mode));
    });
    (watcher, states, seen)
}

/// A session listening on `endpoint` that hands `keep` every state of `cell`'s arms
/// with the instant it was heard. Keep the subscriber while watching.
pub fn on_states(
    cell: &str,
    endpoint: &str,
    keep: impl Fn(std::time::Instant, coop_protocol::ArmState) + Send + Sync + 'static,
) -> (zenoh::Session, zenoh::pubsub::Subscriber<()>) {
    let watcher = peer_session(Some(endpoint), &[]);
    let sub = watcher
        .declare_subscriber(CellKeys::new("coop", cell).unwrap().all_states())
        .callback(move |s| {
            let at = std::time::Instant::now();
            let st: coop_protocol::ArmState =
                coop_protocol::wire::decode_any(&s.payload().to_bytes()).unwrap();
            keep(at, st);
        })
        .wait()
        .unwrap();
    (watcher, sub)
}

/// A peer session on loopback, listening on `listen` (if any), connected to `connect`.
pub fn peer_session(listen: Option<&str>, connect: &[&str]) -> zenoh::Session {
    coop_link::ZenohArgs {
        listen: listen.into_iter().map(String::from).collect(),
        connect: connect.iter().map(|s| s.to_string()).collect(),
        mode: Some("peer".into()),
        ..Default::default()
    }
    .open()
    .unwrap()
}

/// A free loopback endpoint on TLS (certificates name `localhost`).
pub fn tls_endpoint() -> String {
    free_endpoint().replace("tcp/127.0.0.1", "tls/localhost")
}

/// A Zenoh session on a secured cell's configuration file.
pub fn secure_session<S: AsRef<str>>(
    config: &std::path::Path,
    listen: Option<&str>,
    connect: &[S],
) -> zenoh::Session {
    coop_link::ZenohArgs {
        listen: listen.into_iter().map(String::from).collect(),
        connect: connect.iter().map(|s| s.as_ref().to_string()).collect(),
        zenoh_config: Some(config.to_path_buf()),
        ..Default::default()
    }
    .open()
    .unwrap()
}

/// A two-arm cell's certificates (one operator) from a fresh authority under `dir`,
/// with each role's Zenoh configuration.
pub struct Certificates(Vec<(String, std::path::PathBuf)>);

impl Certificates {
    /// Issues the authority and a certificate per role of `cell` under `dir`.
    pub fn issue(cell: &str, dir: &std::path::Path) -> Self {
        let members = coop_link::secure::Cell {
            prefix: "coop".into(),
            cell: cell.to_string(),
            arms: 2,
            operators: vec!["operator".into()],
        };
        Self(members.generate(dir, &[]).unwrap())
    }

    /// The Zenoh configuration of `role` ("coordinator", "world", "arm-0", …).
    pub fn config(&self, role: &str) -> std::path::PathBuf {
        let found = self.0.iter().find(|(r, _)| r == role);
        found.unwrap_or_else(|| panic!("no role {role}")).1.clone()
    }
}
