//! Loop latency over Zenoh on loopback: an agent's state → the coordinator's command
//! for that state, through `sim launch` (separate processes: world, K agents,
//! coordinator), side by side with a bare Zenoh ping-pong between two processes with
//! the same payloads (state out, command back), both at 1 kHz.
//!
//! `cargo bench -p sim --bench loop_latency [-- --samples N --arms 2,4,8 --duration S
//! --low-latency --no-rt --gathered --breakdown --hub]` prints p50 / p99 / p99.9 of each and their
//! ratio to the bare ping-pong (`--hub`: also the bare ping-pong with K clients on one
//! pong, each at 1 kHz — the cell's traffic without coop — and coop's ratio to it;
//! `--gathered`: the coordinator answers every arm at once, as
//! before it answered each on arrival; `--breakdown`: where each launch's loop
//! latency went, from the processes' own path timing; `--view`: each cell also run with
//! the live 3D view attached — `sim launch --view` and a WebSocket client subscribed
//! to every topic, as the Foxglove app would be; needs `cargo build --release -p
//! coop-view`; `--ros`: likewise with the ROS 2 bridge attached — `sim launch --ros` and
//! a Zenoh subscriber on its ROS side taking every topic, as a ROS 2 graph would; needs
//! `cargo build --release -p coop-ros`). Both sides use the same transport (`--low-latency`: Zenoh's low-latency
//! one for both); the cell runs on SCHED_FIFO 20 unless `--no-rt`.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use arm_agent::{AgentCore, AgentInput};
use coop_protocol::wire::encode;
use coop_protocol::{ArmCommand, CommandMode, PROTOCOL_VERSION};
use sim::Scenario;
use zenoh::Wait;

const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenarios");

fn payload_sizes() -> (usize, usize) {
    let s = Scenario::load(format!("{SCENARIOS}/two-arm-carry.toml")).unwrap();
    let spec = &s.arms[0];
    let mut agent = AgentCore::new(spec.model.clone(), s.agent_config(0)).unwrap();
    let q = spec.q0.clone();
    agent
        .handle(
            0,
            AgentInput::Sample {
                q: &q,
                qd: &vec![0.0; q.len()],
                wrench: &[0.0; 6],
            },
        )
        .sample_result()
        .unwrap();
    let mut buf = Vec::new();
    encode(agent.poll_state(0).unwrap(), &mut buf);
    let state_len = buf.len();
    encode(
        &ArmCommand {
            version: PROTOCOL_VERSION,
            arm: 0,
            seq: 1_000_000,
            state_seq: 1_000_000,
            state_sample_time_ns: 123_456_789_012,
            send_time_ns: 123_456_789_012,
            deadline_ns: 123_456_789_012,
            d: [0.123456789; 6],
            cancelled: [0.0; 6],
            cancel_age_ns: 0,
            mode: CommandMode::Run,
            gripper: Default::default(),
        },
        &mut buf,
    );
    (state_len, buf.len())
}

/// `--gathered`: the coordinator answers every arm at once (rule 0's old form).
fn gathered() -> bool {
    std::env::args().any(|a| a == "--gathered")
}

fn low_latency() -> bool {
    std::env::var("COOP_BENCH_LOW_LATENCY").is_ok()
}

fn session(listen: Option<&str>, connect: Option<&str>) -> zenoh::Session {
    coop_link::ZenohArgs {
        low_latency: low_latency(),
        listen: listen.into_iter().map(String::from).collect(),
        connect: connect.into_iter().map(String::from).collect(),
        mode: Some("peer".into()),
        ..Default::default()
    }
    .open()
    .unwrap()
}

/// The pong process: listens on `endpoint` and answers every ping on
/// `bench/ping/<i>` with a command-sized payload on `bench/pong/<i>`.
fn pong(endpoint: &str, reply_len: usize) {
    let s = session(Some(endpoint), None);
    let sub = s.declare_subscriber("bench/ping/*").wait().unwrap();
    let mut publishers = std::collections::HashMap::new();
    let reply = vec![0x5au8; reply_len];
    while let Ok(Some(ping)) = sub.recv_timeout(Duration::from_secs(5)) {
        let id = ping
            .key_expr()
            .as_str()
            .rsplit('/')
            .next()
            .unwrap()
            .to_string();
        // As `coop_link::control_publisher` declares them (its key is borrowed).
        let p = publishers.entry(id).or_insert_with_key(|id| {
            s.declare_publisher(format!("bench/pong/{id}"))
                .express(true)
                .priority(zenoh::qos::Priority::RealTime)
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .wait()
                .unwrap()
        });
        p.put(reply.clone()).wait().unwrap();
    }
}

/// A ping-pong client `id` at 1 kHz against the pong at `endpoint`: until `samples`
/// round trips are measured, or for `for_ms` when it only loads the pong (`None`).
fn ping(
    endpoint: &str,
    id: usize,
    ping_len: usize,
    samples: Option<usize>,
    for_ms: u64,
) -> Vec<f64> {
    let s = session(None, Some(endpoint));
    let sub = s
        .declare_subscriber(format!("bench/pong/{id}"))
        .wait()
        .unwrap();
    let key = format!("bench/ping/{id}");
    let p = coop_link::control_publisher(&s, &key).unwrap();
    let ping = vec![0xa5u8; ping_len];
    // Warm up until the pong answers.
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        p.put(ping.clone()).wait().unwrap();
        if sub
            .recv_timeout(Duration::from_millis(50))
            .unwrap()
            .is_some()
        {
            break;
        }
        assert!(Instant::now() < until, "the pong process did not answer");
    }
    std::thread::sleep(Duration::from_millis(200));
    while let Ok(Some(_)) = sub.try_recv() {}
    let mut rtt = Vec::with_capacity(samples.unwrap_or(0));
    // Every client pings on the same 1 ms grid of the wall clock, as the world
    // samples every arm at once: the pong gets the cell's bursts, not a spread.
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    let to_grid = Duration::from_nanos(1_000_000 - (since_epoch.as_nanos() % 1_000_000) as u64);
    let started = Instant::now() + to_grid;
    let mut next = started - Duration::from_millis(1);
    let done = |rtt: &Vec<f64>| match samples {
        Some(n) => rtt.len() >= n,
        None => started.elapsed() >= Duration::from_millis(for_ms),
    };
    while !done(&rtt) {
        next += Duration::from_millis(1);
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let t0 = Instant::now();
        p.put(ping.clone()).wait().unwrap();
        if sub
            .recv_timeout(Duration::from_millis(100))
            .unwrap()
            .is_some()
            && samples.is_some()
        {
            rtt.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    drop(p);
    s.close().wait().unwrap();
    rtt
}

struct Dist {
    p50: f64,
    p99: f64,
    p999: f64,
}

fn dist(mut v: Vec<f64>) -> Dist {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() as f64 * p).ceil() as usize).clamp(1, v.len()) - 1];
    Dist {
        p50: q(0.5),
        p99: q(0.99),
        p999: q(0.999),
    }
}

/// The bare ping-pong: one pong process and `clients` pinging processes at 1 kHz each
/// (this one measures; the others load the pong as the cell's other arms load the
/// coordinator), every client connected to the pong, as agents to the coordinator.
fn bare(clients: usize, samples: usize, ping_len: usize, pong_len: usize) -> Dist {
    let endpoint = sim::launch::free_endpoint().unwrap();
    let spawn = |vars: &[(&str, String)]| {
        let mut c = Command::new(std::env::current_exe().unwrap());
        for (k, v) in vars {
            c.env(k, v);
        }
        c.stdout(Stdio::null()).spawn().unwrap()
    };
    let mut pong = spawn(&[
        ("COOP_BENCH_PONG", endpoint.clone()),
        ("COOP_BENCH_PONG_LEN", pong_len.to_string()),
    ]);
    std::thread::sleep(Duration::from_millis(300));
    // The loaders run a little longer than the measurement (warm-up included).
    let for_ms = samples as u64 + 2_000;
    let mut loaders: Vec<_> = (1..clients)
        .map(|id| {
            spawn(&[
                ("COOP_BENCH_PING", endpoint.clone()),
                ("COOP_BENCH_PING_ID", id.to_string()),
                ("COOP_BENCH_PING_LEN", ping_len.to_string()),
                ("COOP_BENCH_PING_MS", for_ms.to_string()),
            ])
        })
        .collect();
    let rtt = ping(&endpoint, 0, ping_len, Some(samples), 0);
    for l in &mut loaders {
        let _ = l.wait();
    }
    let _ = pong.wait();
    dist(rtt)
}

struct Loop {
    d: Dist,
    missed: f64,
    cycles: u64,
}

/// A Foxglove client of the view on `port` until `stop`: subscribes to every topic
/// advertised and counts the messages that arrive.
fn view_client(port: u16, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> u64 {
    use tungstenite::Message;
    use tungstenite::client::IntoClientRequest;
    let until = Instant::now() + Duration::from_secs(20);
    let mut ws = loop {
        let mut req = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        match tungstenite::connect(req) {
            Ok((ws, _)) => break ws,
            Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("the view did not accept a client: {e}"),
        }
    };
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
    }
    let (mut next_id, mut messages) = (1, 0);
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                if v["op"] == "advertise" {
                    let subscriptions: Vec<_> = v["channels"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|c| {
                            next_id += 1;
                            serde_json::json!({"id": next_id, "channelId": c["id"]})
                        })
                        .collect();
                    let sub =
                        serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
                    ws.send(Message::Text(sub.to_string().into())).unwrap();
                }
            }
            Ok(Message::Binary(_)) => messages += 1,
            Ok(_) => {}
            // The read timeout (nothing sent meanwhile), or the view ending.
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => break,
        }
    }
    messages
}

/// What is attached to a launched cell besides its own processes.
#[derive(Clone, Copy, PartialEq)]
enum Attached {
    Nothing,
    /// The live 3D view on this port, with a Foxglove client.
    View(u16),
    /// The ROS 2 bridge with its ROS side on this port, with a subscriber to it all.
    Ros(u16),
}

/// A subscriber to every ROS topic on the bridge's ROS side at `port`, until `stop`:
/// the samples it took.
fn ros_client(port: u16, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> u64 {
    let session = coop_link::ZenohArgs {
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    }
    .open()
    .unwrap();
    let n = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let count = n.clone();
    let _sub = session
        .declare_subscriber("*/**")
        .callback(move |_| {
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
    }
    n.load(std::sync::atomic::Ordering::Relaxed)
}

fn coop(k: usize, duration: f64, attached: Attached) -> (Loop, Option<u64>) {
    let scenario = match k {
        2 => "two-arm-carry.toml",
        3 => "three-arm-carry.toml",
        4 => "four-arm-carry.toml",
        8 => "eight-arm-ring.toml",
        _ => panic!("no scenario with {k} arms"),
    };
    let out = std::env::temp_dir().join(format!("coop-bench-latency-{k}-{}", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "launch",
            &format!("{SCENARIOS}/{scenario}"),
            "--quiet",
            "--no-record",
        ])
        .args(["--duration", &duration.to_string()])
        .args((!low_latency()).then_some("--standard-transport"))
        .args(
            std::env::args()
                .any(|a| a == "--no-rt")
                .then_some("--no-rt"),
        )
        .args(gathered().then_some("--gathered"))
        .args(match attached {
            Attached::Nothing => None,
            Attached::View(p) => Some(format!("--view={p}")),
            Attached::Ros(p) => Some(format!("--ros={p}")),
        })
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let client = match attached {
        Attached::Nothing => None,
        Attached::View(port) => {
            let stop = stop.clone();
            Some(std::thread::spawn(move || view_client(port, stop)))
        }
        Attached::Ros(port) => {
            let stop = stop.clone();
            Some(std::thread::spawn(move || ros_client(port, stop)))
        }
    };
    let mut status = status;
    let status = status.wait().unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let received = client.map(|c| c.join().unwrap());
    assert!(status.success(), "sim launch {scenario} failed");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let f = |k: &str| m[k].as_f64().unwrap();
    let r = Loop {
        d: Dist {
            p50: f("loop_latency_p50_us"),
            p99: f("loop_latency_p99_us"),
            p999: f("loop_latency_p999_us"),
        },
        missed: f("missed_deadline_fraction"),
        cycles: m["agent_cycles"].as_u64().unwrap(),
    };
    if std::env::args().any(|a| a == "--breakdown") {
        print_breakdown(&m);
    }
    std::fs::remove_dir_all(&out).ok();
    (r, received)
}

/// Where a state's loop latency went (medians, µs): in the agent (the sample's
/// hand-off, the core and encoding, the publication), in the coordinator (decoding
/// and the hand-off, the core and encoding — waiting for the period's last arm too
/// when gathered —, the publication), the command's hand-off back in the agent
/// (with its decoding), and the rest (both Zenoh hops) by difference of the medians.
fn print_breakdown(m: &serde_json::Value) {
    let p50 = |v: &serde_json::Value| v["p50_us"].as_f64().unwrap_or(f64::NAN);
    let c = &m["coordinator"]["state_path"];
    let a = &m["agents"][0];
    let s = &a["sample_path"];
    let loop_p50 = p50(&a["loop_latency"]);
    let parts = [
        ("agent: sample hand-off", p50(&s["hand_off"])),
        ("agent: core + encode", p50(&s["compute"])),
        ("agent: publish state", p50(&s["publish"])),
        ("coordinator: decode + hand-off", p50(&c["hand_off"])),
        ("coordinator: core + encode", p50(&c["compute"])),
        ("coordinator: publish command", p50(&c["publish"])),
        ("agent: command hand-off", p50(&a["command_hand_off"])),
    ];
    // The loop latency starts at the state's stamp, after the agent's core: only
    // the publication (and the encoding, in `compute`) lies inside it.
    let inside = parts[2].1 + parts[3].1 + parts[4].1 + parts[5].1 + parts[6].1;
    for (name, v) in parts {
        println!("    {name:<40} {v:>7.1} µs");
    }
    println!(
        "    {:<40} {:>7.1} µs  (loop p50 {loop_p50:.0} µs of arm 0 less the parts inside it)",
        "both Zenoh hops (by difference)",
        loop_p50 - inside
    );
}

fn main() {
    let var = |k: &str| std::env::var(k).unwrap();
    if let Ok(endpoint) = std::env::var("COOP_BENCH_PONG") {
        pong(&endpoint, var("COOP_BENCH_PONG_LEN").parse().unwrap());
        return;
    }
    if let Ok(endpoint) = std::env::var("COOP_BENCH_PING") {
        let n = |k: &str| var(k).parse::<usize>().unwrap();
        let ms = n("COOP_BENCH_PING_MS") as u64;
        ping(
            &endpoint,
            n("COOP_BENCH_PING_ID"),
            n("COOP_BENCH_PING_LEN"),
            None,
            ms,
        );
        return;
    }
    let args: Vec<String> = std::env::args().collect();
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let samples: usize = opt("--samples").map_or(5000, |v| v.parse().unwrap());
    let duration: f64 = opt("--duration").map_or(6.0, |v| v.parse().unwrap());
    let arms: Vec<usize> = opt("--arms").map_or(vec![2, 4, 8], |v| {
        v.split(',').map(|x| x.parse().unwrap()).collect()
    });
    if args.iter().any(|a| a == "--low-latency") {
        // SAFETY: single-threaded here; the pong process inherits it.
        unsafe { std::env::set_var("COOP_BENCH_LOW_LATENCY", "1") };
    }
    // The bare ping-pong runs at normal priority: measured, that is its best
    // (SCHED_FIFO made it slower here, 156 → 225 µs p50), while the launched cell is
    // best on SCHED_FIFO 20, its default. Each side at its best.
    let (state_len, command_len) = payload_sizes();
    println!(
        "loop latency on loopback, 1 kHz, {} transport, answers {}; payloads: state {state_len} B, command {command_len} B",
        if low_latency() {
            "low-latency"
        } else {
            "default"
        },
        if gathered() { "gathered" } else { "on arrival" }
    );
    let hub = args.iter().any(|a| a == "--hub");
    let b = bare(1, samples, state_len, command_len);
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>8} {:>8} {:>9}",
        "", "p50 µs", "p99 µs", "p99.9 µs", "×p50", "×p99", "missed"
    );
    let row = |name: String, d: &Dist, to: &Dist, missed: String| {
        println!(
            "{name:<28} {:>9.0} {:>9.0} {:>9.0} {:>8.2} {:>8.2} {missed:>9}",
            d.p50,
            d.p99,
            d.p999,
            d.p50 / to.p50,
            d.p99 / to.p99
        );
    };
    row(format!("bare ping-pong ({samples})"), &b, &b, "-".into());
    let view = args.iter().any(|a| a == "--view");
    let ros = args.iter().any(|a| a == "--ros");
    for k in arms {
        let (l, _) = coop(k, duration, Attached::Nothing);
        let missed = format!("{:.2}%", l.missed * 100.0);
        row(
            format!("coop K={k} ({} cycles)", l.cycles),
            &l.d,
            &b,
            missed.clone(),
        );
        // Each attachment asked for, in its own run beside the plain one.
        let attachments = [
            (view, Attached::View(18765), "the view", "the view's client"),
            (
                ros,
                Attached::Ros(18748),
                "the bridge",
                "the ROS side's subscriber",
            ),
        ];
        for (_, attached, name, client) in attachments.into_iter().filter(|a| a.0) {
            let (a, received) = coop(k, duration, attached);
            let received = received.unwrap_or(0);
            assert!(received > 0, "{client} received nothing");
            row(
                format!("  with {name} ({received} msgs)"),
                &a.d,
                &b,
                format!("{:.2}%", a.missed * 100.0),
            );
            row(format!("  with {name} ÷ without"), &a.d, &l.d, "-".into());
        }
        if hub {
            // The same traffic through bare Zenoh: K clients on one pong, each
            // at 1 kHz, on the same two cores.
            let h = bare(k, samples, state_len, command_len);
            row(format!("  bare, {k} clients on one"), &h, &b, "-".into());
            row(format!("  coop K={k} against it"), &l.d, &h, missed);
        }
    }
}
