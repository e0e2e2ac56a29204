//! Two "hosts": the coordinator in one network namespace, the world and the agents in
//! another, joined by a veth pair, with real packet loss on the link (nftables drops
//! 2 % of what arrives on each side) and 1 ms of in-app delay each way. Control
//! traffic between the hosts goes over UDP: for latest-value messages a lost packet
//! is better lost than retransmitted behind (TCP stalls the stream for tens of ms).
//!
//! The test makes and removes its namespaces, uses addresses only inside them, and is
//! skipped (with a message) where namespaces cannot be made (not root, no `ip`, no
//! `nft`).

use crate::common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Netns {
    arms: String,
    coordinator: String,
}

fn sh(args: &[&str]) -> Result<String, String> {
    let out = Command::new(args[0])
        .args(&args[1..])
        .output()
        .map_err(|e| format!("{}: {e}", args[0]))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!(
            "{}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Netns {
    /// Two namespaces joined by a veth pair, 10.77.N.1 (arms) and 10.77.N.2
    /// (coordinator).
    fn create(n: u32) -> Result<Self, String> {
        let ns = Netns {
            arms: format!("coop-arms-{n}"),
            coordinator: format!("coop-coord-{n}"),
        };
        let (va, vc) = (format!("cpa{n}"), format!("cpc{n}"));
        sh(&["ip", "netns", "add", &ns.arms])?;
        sh(&["ip", "netns", "add", &ns.coordinator])?;
        sh(&[
            "ip", "link", "add", &va, "type", "veth", "peer", "name", &vc,
        ])?;
        sh(&["ip", "link", "set", &va, "netns", &ns.arms])?;
        sh(&["ip", "link", "set", &vc, "netns", &ns.coordinator])?;
        let sub = n % 250;
        for (space, dev, addr) in [
            (&ns.arms, &va, format!("10.77.{sub}.1/24")),
            (&ns.coordinator, &vc, format!("10.77.{sub}.2/24")),
        ] {
            sh(&["ip", "-n", space, "addr", "add", &addr, "dev", dev])?;
            sh(&["ip", "-n", space, "link", "set", dev, "up"])?;
            sh(&["ip", "-n", space, "link", "set", "lo", "up"])?;
        }
        Ok(ns)
    }

    /// Drops one packet in `modulo` of what arrives on each side's veth, counted.
    fn add_loss(&self, modulo: u32) -> Result<(), String> {
        for space in [&self.arms, &self.coordinator] {
            let dev = if space == &self.arms { "cpa" } else { "cpc" };
            let nft = |rule: &[&str]| {
                let mut a = vec!["ip", "netns", "exec", space, "nft"];
                a.extend_from_slice(rule);
                sh(&a)
            };
            nft(&["add", "table", "inet", "cooploss"])?;
            nft(&[
                "add",
                "chain",
                "inet",
                "cooploss",
                "input",
                "{ type filter hook input priority 0; }",
            ])?;
            let m = modulo.to_string();
            let iif = format!("{dev}*");
            nft(&[
                "add", "rule", "inet", "cooploss", "input", "iifname", &iif, "numgen", "random",
                "mod", &m, "0", "counter", "drop",
            ])?;
        }
        Ok(())
    }

    /// Packets dropped so far by both sides' rules.
    fn dropped(&self) -> u64 {
        [&self.arms, &self.coordinator]
            .iter()
            .filter_map(|space| {
                sh(&[
                    "ip", "netns", "exec", space, "nft", "list", "table", "inet", "cooploss",
                ])
                .ok()
            })
            .filter_map(|text| {
                let i = text.find("packets ")?;
                text[i + 8..].split_whitespace().next()?.parse::<u64>().ok()
            })
            .sum()
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Deleting the namespaces removes the veth pair and the nftables tables.
        let _ = sh(&["ip", "netns", "del", &self.arms]);
        let _ = sh(&["ip", "netns", "del", &self.coordinator]);
    }
}

/// A process in a namespace, killed if the test fails before it ends.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn in_ns(ns: &str, args: &[String], log: &Path) -> Proc {
    let f = std::fs::File::create(log).unwrap();
    Proc(
        Command::new("ip")
            .args(["netns", "exec", ns, env!("CARGO_BIN_EXE_sim")])
            .args(args)
            .stdout(f.try_clone().unwrap())
            .stderr(f)
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

const TEST: &str = "launch::two_hosts";

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn coordinator_on_another_host_over_a_lossy_udp_link_carries_the_object() {
    let _machine = common::one_cell_at_a_time();
    let n = std::process::id() % 10_000;
    let ns = match Netns::create(n) {
        Ok(ns) => ns,
        Err(e) => {
            let why = format!("cannot create network namespaces here ({e})");
            coop_testkit::gate::skip(TEST, "the whole test", &why);
            return;
        }
    };
    if sh(&["nft", "--version"]).is_err() {
        coop_testkit::gate::skip(TEST, "the whole test", "nftables (nft) is not installed");
        return;
    }
    let canary = common::Canary::start();
    let out = common::temp_out("two-hosts");
    let scenario = common::scenario_path("two-arm-carry");
    let scenario = scenario.to_str().unwrap();
    let sub = n % 250;
    let coord_ep = format!("udp/10.77.{sub}.2:7447");
    let world_ep = "tcp/127.0.0.1:7450".to_string();
    let cell = [
        "--scenario",
        scenario,
        "--low-latency",
        "--rt-priority",
        "20",
    ];
    let summary = |name: &str| out.join(format!("{name}.json")).display().to_string();
    let mut world_args = strings(&["world"]);
    world_args.extend(strings(&cell));
    world_args.extend(strings(&["--listen", &world_ep, "--duration", "20"]));
    world_args.extend(["--summary".into(), summary("world")]);
    let mut world = in_ns(&ns.arms, &world_args, &out.join("world.log"));
    let mut coord_args = strings(&["coordinator"]);
    coord_args.extend(strings(&cell));
    // 2 × 1 ms of delay plus the link: a round trip of 2.3 ms (p99 up to 5 ms on a
    // loaded machine) needs more than the scenario's 3 ms of command validity.
    coord_args.extend(strings(&[
        "--listen",
        &coord_ep,
        "--delay",
        "1",
        "--command-validity",
        "6",
    ]));
    coord_args.extend(["--summary".into(), summary("coordinator")]);
    let mut coordinator = in_ns(&ns.coordinator, &coord_args, &out.join("coordinator.log"));
    std::thread::sleep(Duration::from_millis(500));
    let mut agents: Vec<Proc> = (0..2)
        .map(|i| {
            let mut a = strings(&["agent"]);
            a.extend(strings(&cell));
            a.extend(strings(&[
                "--arm",
                &i.to_string(),
                "--connect",
                &world_ep,
                "--connect",
                &coord_ep,
                "--delay",
                "1",
            ]));
            a.extend(["--summary".into(), summary(&format!("agent-{i}"))]);
            in_ns(&ns.arms, &a, &out.join(format!("agent-{i}.log")))
        })
        .collect();
    // Loss on the link from the moment the cell runs (a lost UDP handshake would only
    // delay the start by Zenoh's open timeout, which this test is not about).
    let until = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(out.join("coordinator.log"))
        .unwrap_or_default()
        .contains("→ Running")
    {
        assert!(
            Instant::now() < until,
            "the cell did not start across the link"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    ns.add_loss(50).expect("nftables rules");
    let until = Instant::now() + Duration::from_secs(40);
    let status = loop {
        if let Some(s) = coordinator.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < until, "the coordinator did not finish");
        std::thread::sleep(Duration::from_millis(20));
    };
    let canary = canary.stop();
    let dropped = ns.dropped();
    // `ip netns exec` runs the program in its own process (exec), so these pids are
    // the programs'.
    for a in &mut agents {
        unsafe { libc::kill(a.0.id() as libc::pid_t, libc::SIGTERM) };
        a.0.wait().unwrap();
    }
    unsafe { libc::kill(world.0.id() as libc::pid_t, libc::SIGTERM) };
    world.0.wait().unwrap();
    assert!(status.success(), "{status}");
    let read = |name: &str| -> serde_json::Value {
        coop_testkit::json::read(std::path::Path::new(&summary(name)))
    };
    let c = read("coordinator");
    let w = read("world");
    println!("link dropped {dropped} packets\ncoordinator: {c}\nworld: {w}");
    // Real loss happened on the link, and the task still ran to its end.
    assert!(dropped > 20, "{dropped} packets dropped");
    assert!((c["task_time_s"].as_f64().unwrap() - 6.0).abs() < 0.01);
    assert!(
        (w["object_travel_max_m"].as_f64().unwrap() - 0.3).abs() < 0.005,
        "{w}"
    );
    // Always: neither dropped nor crushed. On a machine the canary found quiet, the
    // accuracy bounds too (measured: tens of µm, < 1 N; under two busy loops without
    // real-time priority 0.1–1.2 mm, 0.5–6 N).
    assert!(w["object_drop_max_m"].as_f64().unwrap() < 3e-3, "{w}");
    assert!(
        w["grasp_force_max_n"].as_f64().unwrap() < common::CRUSHED_N,
        "{w}"
    );
    coop_testkit::gate::when_quiet(TEST, "position and internal force RMS", &canary, || {
        assert!(c["absolute_position_rms_m"].as_f64().unwrap() < 1e-3, "{c}");
        assert!(c["internal_force_rms_n"].as_f64().unwrap() < 2.0, "{c}");
    });
    // The round trip crossed the link with 2 × 1 ms of injected delay.
    let rtt = c["rtt"][0]["p50_us"].as_f64().unwrap();
    assert!(rtt > 2000.0, "round trip {rtt} µs");
    std::fs::remove_dir_all(&out).ok();
}
