//! Who may talk to the cell: every process on mutual TLS with a certificate of the
//! cell's authority, and Zenoh access control on the certificates' common names.
//! While a secured two-arm cell carries its box:
//! - a stranger (a certificate from another authority, claiming to be the
//!   coordinator) and a session without a certificate cannot connect: they hear
//!   nothing;
//! - a session with arm 0's certificate connects (it hears the cell) but its forged
//!   arm-1 states, commands for both arms, arm-1 torques to the world and emergency
//!   stop are all dropped by the receivers: the task runs as if they were not sent;
//! - an operator's emergency stop is obeyed by every agent.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use common::SCENARIO;
use coop_protocol::keys::CellKeys;
use coop_protocol::sim_io::SimTorque;
use coop_protocol::wire::encode;
use coop_protocol::{ArmCommand, CommandMode, EmergencyStop, PROTOCOL_VERSION};
use sim::Scenario;
use zenoh::Wait;

fn session(config: &Path, connect: &[String]) -> zenoh::Session {
    common::secure_session(config, None, connect)
}

/// Counts every sample under the cell's keys.
fn listen(s: &zenoh::Session, cell: &str) -> (Arc<AtomicU64>, impl Drop) {
    let n = Arc::new(AtomicU64::new(0));
    let count = n.clone();
    let sub = s
        .declare_subscriber(format!("coop/{cell}/**"))
        .callback(move |_| {
            count.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    (n, sub)
}

/// Starts `exe` with its output in `log`.
/// `child`'s exit status within `limit`; else it is killed and the test fails with
/// the end of its `log`.
fn wait_within(child: &mut Child, limit: Duration, log: &Path) -> std::process::ExitStatus {
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > limit {
            child.kill().ok();
            child.wait().ok();
            panic!("still running after {limit:?}, killed:\n{}", tail(log));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn spawn(exe: &str, config: &Path, args: &[String], log: &Path) -> Child {
    let mut all = vec!["--zenoh-config".to_string(), config.display().to_string()];
    all.extend(args.iter().cloned());
    coop_testkit::children::Spawned::start(exe, &all, log).child
}

fn tail(log: &Path) -> String {
    coop_testkit::children::log_tail(log, 15)
}

fn summary(path: &Path) -> serde_json::Value {
    coop_testkit::json::read(path)
}

#[test]
fn only_the_cell_talks_to_the_cell_and_each_role_only_on_its_keys() {
    let _machine = common::one_cell_at_a_time();
    let canary = common::Canary::start();
    let scenario = Scenario::load(SCENARIO).unwrap();
    let cell = format!("secure{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("coop-test-{cell}"));
    let certificates = common::Certificates::issue(&cell, &dir.join("certs"));
    let config = |role: &str| -> PathBuf { certificates.config(role) };
    // The stranger's authority is another one; its certificate says "coordinator".
    let strangers = common::Certificates::issue(&cell, &dir.join("stranger"));
    let keys = CellKeys::new("coop", &cell).unwrap();
    let (world_ep, coord_ep) = (common::tls_endpoint(), common::tls_endpoint());
    let agent_eps = [common::tls_endpoint(), common::tls_endpoint()];
    let options = sim::world_node::WorldOptions {
        keys: keys.clone(),
        zenoh: coop_link::ZenohArgs {
            listen: vec![world_ep.clone()],
            zenoh_config: Some(config("world")),
            ..Default::default()
        },
        // The coordinator's 8 s are task time, which stops while the operator's
        // stop holds the cell: the world outlives them by a wide margin (with 12 s
        // it once ended first, and the coordinator waited for states for ever).
        duration: 20.0,
        brake_after: Duration::from_millis(50),
        verbose: false,
        faults: Default::default(),
    };
    let world_scenario = scenario.clone();
    let world = std::thread::spawn(move || sim::world_node::run_world(&world_scenario, &options));
    std::thread::sleep(Duration::from_millis(500));
    let cell_args = |extra: &[&str]| -> Vec<String> {
        [
            "--scenario",
            SCENARIO,
            "--cell",
            &cell,
            "--rt-priority",
            "20",
        ]
        .iter()
        .chain(extra)
        .map(|s| s.to_string())
        .collect()
    };
    let coordinator_summary = dir.join("coordinator.json");
    let mut coordinator = spawn(
        env!("CARGO_BIN_EXE_coordinator"),
        &config("coordinator"),
        &cell_args(&[
            "--listen",
            &coord_ep,
            "--connect",
            &world_ep,
            // Long enough that the operator's stop, ~5 s in on a quick machine and
            // later on a slow one, lands while it runs (with 6 s it once came after
            // the coordinator had finished, and the cell never held).
            "--duration",
            "8",
            "--summary",
            coordinator_summary.to_str().unwrap(),
        ]),
        &dir.join("coordinator.log"),
    );
    std::thread::sleep(Duration::from_millis(500));
    let agent_summaries: Vec<PathBuf> = (0..2)
        .map(|i| dir.join(format!("agent-{i}.json")))
        .collect();
    let mut agents: Vec<Child> = (0..2)
        .map(|i| {
            spawn(
                env!("CARGO_BIN_EXE_arm-agent"),
                &config(&coop_link::secure::arm(i)),
                &cell_args(&[
                    "--arm",
                    &i.to_string(),
                    "--listen",
                    &agent_eps[i as usize],
                    "--connect",
                    &world_ep,
                    "--connect",
                    &coord_ep,
                    // Like the world, the agents outlive the coordinator's 8 s of task
                    // time with the stop's hold in it (with 8.5 s they once ended at
                    // its 7.9 s, and it held for ever without arms).
                    "--duration",
                    "14",
                    "--summary",
                    agent_summaries[i as usize].to_str().unwrap(),
                ]),
                &dir.join(format!("agent-{i}.log")),
            )
        })
        .collect();
    let everyone: Vec<String> = [world_ep.clone(), coord_ep.clone()]
        .into_iter()
        .chain(agent_eps.iter().cloned())
        .collect();
    std::thread::sleep(Duration::from_secs(2));

    // Outsiders: another authority's "coordinator", and TLS without a certificate.
    let stranger = session(&strangers.config("coordinator"), &everyone);
    let (heard_by_stranger, s1) = listen(&stranger, &cell);
    let anonymous_config = dir.join("anonymous.json5");
    std::fs::write(
        &anonymous_config,
        serde_json::json!({
            "mode": "peer",
            "transport": { "link": { "tls": {
                "root_ca_certificate": dir.join("certs/ca.pem"),
            } } },
        })
        .to_string(),
    )
    .unwrap();
    let anonymous = session(&anonymous_config, &everyone);
    let (heard_by_anonymous, s2) = listen(&anonymous, &cell);
    // They keep trying for 1.5 s while the cell runs, then give up (fewer failing
    // handshakes and torn-down links in this process, which hosts the world).
    std::thread::sleep(Duration::from_millis(1500));
    drop((s1, s2));
    stranger.close().wait().unwrap();
    anonymous.close().wait().unwrap();
    // An insider with arm 0's certificate, forging what arm 0 may not publish.
    let thief = session(&config("arm-0"), &everyone);
    let (heard_by_thief, _s3) = listen(&thief, &cell);
    let latest_arm1: Arc<std::sync::Mutex<Option<Vec<u8>>>> = Arc::default();
    let slot = latest_arm1.clone();
    let _latest = thief
        .declare_subscriber(keys.state(1))
        .callback(move |s| *slot.lock().unwrap() = Some(s.payload().to_bytes().to_vec()))
        .wait()
        .unwrap();
    let mut buf = Vec::new();
    for round in 0..200u64 {
        // Arm 1's real state, replayed with a sequence number that would lock the
        // real arm 1 out for good if the coordinator took it.
        let real = latest_arm1.lock().unwrap().clone();
        if let Some(bytes) = real {
            let mut s: coop_protocol::ArmState = coop_protocol::wire::decode_any(&bytes).unwrap();
            s.seq = u64::MAX - 1;
            encode(&s, &mut buf);
            thief.put(keys.state(1), buf.clone()).wait().unwrap();
        }
        for arm in 0..2u16 {
            let c = ArmCommand {
                version: PROTOCOL_VERSION,
                arm,
                seq: u64::MAX - round,
                state_seq: 0,
                state_sample_time_ns: 0,
                send_time_ns: 0,
                deadline_ns: u64::MAX / 2,
                d: [0.0, 0.0, 500.0, 0.0, 0.0, 0.0],
                cancelled: [0.0; 6],
                cancel_age_ns: 0,
                mode: CommandMode::Run,
                gripper: Default::default(),
            };
            encode(&c, &mut buf);
            thief.put(keys.command(arm), buf.clone()).wait().unwrap();
        }
        let t = SimTorque {
            arm: 1,
            seq: u64::MAX - round,
            tau: vec![150.0; 6],
            gripper: Default::default(),
            recover: false,
        };
        encode(&t, &mut buf);
        thief.put(keys.sim_torque(1), buf.clone()).wait().unwrap();
        let e = EmergencyStop {
            version: PROTOCOL_VERSION,
            engaged: true,
            operator: "thief".into(),
            time_ns: 0,
        };
        encode(&e, &mut buf);
        thief.put(keys.estop(), buf.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    // The operator's emergency stop (`coop-estop` with the operator's certificate)
    // is obeyed by every arm, and released.
    for release in [false, true] {
        let out = Command::new(env!("CARGO_BIN_EXE_coop-estop"))
            .args([
                "--scenario",
                SCENARIO,
                "--cell",
                &cell,
                "--operator",
                "operator",
            ])
            .arg("--zenoh-config")
            .arg(config("operator"))
            .args(everyone.iter().flat_map(|e| ["--connect", e.as_str()]))
            .args(release.then_some("--release"))
            .args(["--timeout", "6"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(String::from_utf8_lossy(&out.stdout).contains("confirmed by 2 of 2 arms"));
    }
    // Bounded: a coordinator left without arms holds for ever (it never ends by
    // itself), which must fail this test, not hang the run.
    let status = wait_within(
        &mut coordinator,
        Duration::from_secs(60),
        &dir.join("coordinator.log"),
    );
    for a in &mut agents {
        a.wait().unwrap();
    }
    let w = world.join().unwrap().unwrap();
    assert!(
        status.success(),
        "{status}:\n{}",
        tail(&dir.join("coordinator.log"))
    );
    let c = summary(&coordinator_summary);
    let agents: Vec<serde_json::Value> = agent_summaries.iter().map(|p| summary(p)).collect();
    println!(
        "heard: stranger {}, anonymous {}, thief {}\ncoordinator {c}\nagents {agents:?}\nworld {w:?}",
        heard_by_stranger.load(Ordering::Relaxed),
        heard_by_anonymous.load(Ordering::Relaxed),
        heard_by_thief.load(Ordering::Relaxed),
    );
    // Outsiders never got in; the insider did, and heard the cell.
    assert_eq!(heard_by_stranger.load(Ordering::Relaxed), 0);
    assert_eq!(heard_by_anonymous.load(Ordering::Relaxed), 0);
    assert!(heard_by_thief.load(Ordering::Relaxed) > 1000);
    // None of the forged messages reached a receiver: nothing was even refused by
    // the cores (the access control dropped them first), arm 1 was never locked
    // out, no forged command or torque moved an arm, the thief's stop was ignored.
    assert_eq!(c["traffic"]["refused"], 0, "{c}");
    for a in &agents {
        assert_eq!(a["estops"], 1, "only the operator's stop: {a}");
        assert!(
            a["refused_by_reason"].get("out_of_order").is_none()
                && a["refused_by_reason"].get("deadline_too_far").is_none(),
            "{a}"
        );
    }
    assert_eq!(w.torques_refused, 0);
    // The task ran to its end over TLS. The operator's stop held it once, in mid
    // motion (measured: 0.1–1.1 mm position RMS, 0.4–1.2 N internal force RMS).
    assert!(
        (c["task_time_s"].as_f64().unwrap() - 8.0).abs() < 0.01,
        "{c}"
    );
    assert!(c["holds"].as_u64().unwrap() >= 1, "{c}");
    // (Once the world fell behind in 17 % of its cycles here, with 24 ms stalls
    // while the machine wrote back freshly linked binaries, and crushed the box.)
    assert!(w.peak_torque_ratio < 1.0, "{w:?}");
    common::assert_box_safe(&w);
    let canary = canary.stop();
    coop_testkit::gate::when_quiet(
        "processes::secure_cell",
        "position and internal force RMS",
        &canary,
        || {
            assert!(c["absolute_position_rms_m"].as_f64().unwrap() < 5e-3, "{c}");
            assert!(c["internal_force_rms_n"].as_f64().unwrap() < 5.0, "{c}");
        },
    );
    std::fs::remove_dir_all(&dir).ok();
}
