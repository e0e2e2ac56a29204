//! `sim launch FILE`: the whole cell as separate OS processes over loopback — the world
//! (`sim world`), one agent per arm (`sim agent`, the `arm-agent` code) and the
//! coordinator (`sim coordinator`, the `coordinator` code) — watched by this process,
//! which shows a live status line, stops them all cleanly at the end or on Ctrl-C, and
//! writes `metrics.json`, `run.mcap` and `report.png` like `sim run`, plus the
//! distributed loop's latency and deadline figures.
//!
//! Topology (peers do not relay for each other): the launcher listens on L; the world
//! listens on W and connects to L; the coordinator listens on C and connects to L;
//! every agent connects to W, C and L.

pub mod chaos;
mod children;
mod watch;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use coop_link::FaultArgs;
use coop_nodes::agent::AgentSummary;
use coop_nodes::coordinator::CoordinatorSummary;
use serde::{Deserialize, Serialize};

pub use children::{Process, free_endpoint};

use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::world_node::WorldSummary;

/// What `sim launch` is asked to do.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output folder (default `runs/NAME-launch`).
    pub out: Option<PathBuf>,
    /// Override of the scenario's duration, s.
    pub duration: Option<f64>,
    /// Write `run.mcap`.
    pub record: bool,
    /// Faults applied by every process to its own traffic (each with its own seed);
    /// outages go to the coordinator.
    pub faults: FaultArgs,
    /// Show the live status line.
    pub live: bool,
    /// Every session on Zenoh's low-latency transport.
    pub low_latency: bool,
    /// SCHED_FIFO priority of the launched processes (None: normal priority).
    pub rt_priority: Option<i32>,
    /// Every session on mutual TLS with the cell's access control
    /// (`coop_link::secure`; certificates made in `OUT/certs`).
    pub secure: bool,
    /// kill -9 of the coordinator and agents at random moments, each restarted.
    pub chaos: Option<chaos::ChaosOptions>,
}

/// `metrics.json` of a launched run: the metrics of `sim run` (from the coordinator's
/// status at 100 Hz and the world's truth) plus the distributed loop's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LaunchMetrics {
    /// The same fields as `sim run`'s `metrics.json`.
    #[serde(flatten)]
    pub run: Metrics,
    /// State sent → command for that state received, agent clock, median over the
    /// run (worst arm), µs.
    pub loop_latency_p50_us: f64,
    /// Same, 99th percentile (worst arm), µs.
    pub loop_latency_p99_us: f64,
    /// Same, 99.9th percentile (worst arm), µs.
    pub loop_latency_p999_us: f64,
    /// Agent cycles whose command did not arrive within the command wait while
    /// following (τ came from the previous command), all arms.
    pub missed_deadlines: u64,
    /// `missed_deadlines` over all agent cycles.
    pub missed_deadline_fraction: f64,
    /// Agent cycles, all arms.
    pub agent_cycles: u64,
    /// Coordinator steps taken at the deadline without every live arm's fresh state.
    pub coordinator_deadline_steps: u64,
    /// Commands whose validity ran out while an agent followed them.
    pub expired_commands: u64,
    /// Entries of agents into safe mode for lack of commands.
    pub safe_entries: u64,
    /// Holds of the cell.
    pub holds: u64,
    /// Why the coordinator tripped the cell, if it did.
    #[serde(default)]
    pub trip: Option<String>,
    /// Round trip measured by the coordinator from the echoes, p50 (worst arm), µs.
    pub round_trip_p50_us: f64,
    /// Same, p99 (worst arm), µs.
    pub round_trip_p99_us: f64,
    /// Messages dropped by `--drop-in`, all processes.
    pub dropped_in: u64,
    /// Messages dropped by `--drop-out`, all processes.
    pub dropped_out: u64,
    /// Messages dropped by outages.
    pub blacked_out: u64,
    /// Messages refused (decoding, validation, out of order, expired…), all processes.
    pub refused: u64,
    /// The same per reason (`out_of_order`, `expired`, `not_finite`, …).
    pub refused_by_reason: std::collections::BTreeMap<String, u64>,
    /// What the world saw (late physics cycles, drop of the object, brakes).
    pub world: WorldSummary,
    /// Per-agent summaries.
    pub agents: Vec<AgentSummary>,
    /// The run was stopped by Ctrl-C before the task's end.
    pub interrupted: bool,
    /// With `--chaos`: every kill and what followed it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub chaos: Vec<chaos::ChaosEvent>,
}

fn fault_args(f: &FaultArgs, seed_offset: u64, with_blackout: bool) -> Vec<String> {
    let mut a = vec![
        "--drop-out".into(),
        f.drop_out.to_string(),
        "--drop-in".into(),
        f.drop_in.to_string(),
        "--delay".into(),
        f.delay.to_string(),
        "--jitter".into(),
        f.jitter.to_string(),
        "--fault-seed".into(),
        (f.fault_seed.wrapping_add(seed_offset)).to_string(),
    ];
    if with_blackout {
        for b in &f.blackout {
            a.push("--blackout".into());
            a.push(format!(
                "arm={},at={}s,for={}s",
                b.arm,
                b.at.as_secs_f64(),
                b.duration.as_secs_f64()
            ));
        }
    }
    a
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

fn wait_listening(endpoint: &str, child: &mut Process, timeout: Duration) -> anyhow::Result<()> {
    let addr = endpoint
        .trim_start_matches("tcp/")
        .trim_start_matches("tls/");
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if std::net::TcpStream::connect(addr).is_ok() {
            return Ok(());
        }
        if child.poll().is_some() {
            anyhow::bail!(
                "{} exited during start-up:\n{}",
                child.name,
                child.log_tail(10)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    anyhow::bail!(
        "{} did not listen on {endpoint} within {timeout:?}",
        child.name
    )
}

/// Runs the launch; returns the metrics written to `metrics.json`.
pub fn launch(options: &LaunchOptions) -> anyhow::Result<(LaunchMetrics, PathBuf)> {
    coop_nodes::shutdown::install();
    let mut scenario = Scenario::load(&options.scenario)?;
    if let Some(d) = options.duration {
        scenario.duration = crate::cli::checked_duration(d, &scenario)?;
    }
    coop_link::Faults::new(options.faults.clone())?;
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-launch", scenario.name)));
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let exe = std::env::current_exe().context("finding the sim executable")?;
    let keys = coop_protocol::keys::CellKeys::new("coop", &scenario.name)?;
    let watch_keys = keys.clone();
    let endpoint = || -> anyhow::Result<String> {
        let e = free_endpoint()?;
        Ok(if options.secure {
            e.replace("tcp/127.0.0.1", "tls/localhost")
        } else {
            e
        })
    };
    let (w, c, l) = (endpoint()?, endpoint()?, endpoint()?);
    let secure: Option<Vec<(String, PathBuf)>> = if options.secure {
        let cell = coop_link::secure::Cell {
            prefix: "coop".into(),
            cell: scenario.name.clone(),
            arms: scenario.arms.len() as u16,
            operators: vec!["operator".into()],
        };
        Some(cell.generate(&out.join("certs"), &[])?)
    } else {
        None
    };
    let config_of = |role: &str| -> Option<PathBuf> {
        secure
            .as_ref()
            .and_then(|c| c.iter().find(|(r, _)| r == role).map(|(_, p)| p.clone()))
    };
    let mut watch = watch::Watch::open(
        &scenario,
        keys,
        &l,
        options.low_latency,
        config_of("operator"),
        options.record.then(|| out.join("run.mcap")).as_deref(),
    )?;
    let file = options.scenario.display().to_string();
    let common = |sub: &str, role: &str| -> Vec<String> {
        let mut v: Vec<String> = vec![
            sub.into(),
            "--scenario".into(),
            file.clone(),
            "--cell".into(),
            scenario.name.clone(),
        ];
        if let Some(p) = config_of(role) {
            v.extend(["--zenoh-config".into(), p.display().to_string()]);
        }
        if options.low_latency {
            v.push("--low-latency".into());
        }
        if let Some(p) = options.rt_priority {
            v.extend(["--rt-priority".into(), p.to_string()]);
        }
        v
    };
    let summary_of = |name: &str| out.join(format!("{name}.json"));
    let mut world_args = common("world", coop_link::secure::WORLD);
    world_args.extend([
        "--listen".into(),
        w.clone(),
        "--connect".into(),
        l.clone(),
        "--duration".into(),
        (scenario.duration + 120.0).to_string(),
        "--summary".into(),
        summary_of("world").display().to_string(),
    ]);
    world_args.extend(fault_args(&options.faults, 0, false));
    let mut world = Process::spawn("world", &exe, &world_args, &logs)?;
    let mut coord_args = common("coordinator", coop_link::secure::COORDINATOR);
    coord_args.extend([
        "--listen".into(),
        c.clone(),
        "--connect".into(),
        l.clone(),
        "--summary".into(),
        summary_of("coordinator").display().to_string(),
        "--duration".into(),
        scenario.duration.to_string(),
    ]);
    // Each life of the coordinator (a restart after a kill) records to its own file.
    let record_of = {
        let out = out.clone();
        move |life: u32| {
            out.join(if life == 0 {
                "coordinator.mcap".to_string()
            } else {
                format!("coordinator-life{life}.mcap")
            })
        }
    };
    let mut coordinator_record = record_of(0);
    coord_args.extend(fault_args(&options.faults, 1, true));
    let coordinator_args = |life: u32| -> Vec<String> {
        let mut a = coord_args.clone();
        if options.record {
            a.extend(["--record".into(), record_of(life).display().to_string()]);
        }
        a
    };
    let mut coordinator = Process::spawn("coordinator", &exe, &coordinator_args(0), &logs)?;
    wait_listening(&w, &mut world, Duration::from_secs(20))?;
    wait_listening(&c, &mut coordinator, Duration::from_secs(20))?;
    let mut agents = Vec::new();
    let mut agent_args = Vec::new();
    for i in 0..scenario.arms.len() {
        let mut a = common("agent", &coop_link::secure::arm(i as u16));
        a.extend([
            "--arm".into(),
            i.to_string(),
            "--connect".into(),
            w.clone(),
            "--connect".into(),
            c.clone(),
            "--connect".into(),
            l.clone(),
            "--summary".into(),
            summary_of(&format!("agent-{i}")).display().to_string(),
        ]);
        a.extend(fault_args(&options.faults, 2 + i as u64, false));
        agents.push(Process::spawn(&format!("agent-{i}"), &exe, &a, &logs)?);
        agent_args.push(a);
    }
    let started = Instant::now();
    let mut give_up = started + Duration::from_secs_f64(scenario.duration + 90.0);
    let mut chaos = match &options.chaos {
        Some(o) => {
            let modes = chaos::ModeWatch::open(watch.session(), &watch_keys, scenario.arms.len())?;
            let plan = chaos::plan(o, scenario.arms.len(), scenario.duration);
            let records: Option<Box<dyn Fn(u32) -> PathBuf>> = options
                .record
                .then(|| Box::new(record_of.clone()) as Box<dyn Fn(u32) -> PathBuf>);
            Some(chaos::Chaos::new(plan, o, started, modes, records))
        }
        None => None,
    };
    let mut respawn = |v: chaos::Victim, life: u32| -> anyhow::Result<Process> {
        match v {
            chaos::Victim::Coordinator => Process::spawn(
                &format!("coordinator-life{life}"),
                &exe,
                &coordinator_args(life),
                &logs,
            ),
            chaos::Victim::Agent(i) => Process::spawn(
                &format!("agent-{i}-life{life}"),
                &exe,
                &agent_args[i],
                &logs,
            ),
        }
    };
    let tty = options.live && std::io::stderr().is_terminal();
    let mut last_line = Instant::now() - Duration::from_secs(10);
    let mut interrupted = false;
    let mut failure: Option<String> = None;
    let mut tripped_since: Option<Instant> = None;
    loop {
        watch.poll();
        let tripped = watch
            .last_status
            .as_ref()
            .is_some_and(|s| s.mode == coop_protocol::CellMode::Tripped);
        // A tripped cell stays stopped until its coordinator restarts: show a second
        // of the agents' safe hold, then end the run (and report it).
        if tripped
            && tripped_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1)
        {
            break;
        }
        if options.live && last_line.elapsed() > Duration::from_millis(if tty { 200 } else { 1000 })
        {
            last_line = Instant::now();
            let line = watch.status_line(scenario.duration);
            if tty {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        }
        if coop_nodes::shutdown::requested() {
            interrupted = true;
            break;
        }
        if let Some(c) = chaos.as_mut() {
            let kills = c.coordinator_kills();
            c.tick(&mut coordinator, &mut agents, &mut respawn)?;
            if c.coordinator_kills() > kills {
                // A restarted coordinator runs the task again from its start.
                give_up += Duration::from_secs_f64(scenario.duration + 5.0);
            }
        }
        let down = |v: chaos::Victim| chaos.as_ref().is_some_and(|c| c.is_down(v));
        if down(chaos::Victim::Coordinator) {
            // Killed on purpose; restarted by the next ticks.
        } else if let Some(s) = coordinator.poll() {
            if !s.success() {
                failure = Some(format!(
                    "the coordinator failed ({s}):\n{}",
                    coordinator.log_tail(10)
                ));
            }
            break;
        }
        if let Some(p) = std::iter::once(&mut world)
            .chain(
                agents
                    .iter_mut()
                    .enumerate()
                    .filter(|(i, _)| !down(chaos::Victim::Agent(*i)))
                    .map(|(_, a)| a),
            )
            .find_map(|p| p.poll().is_some().then_some(p))
        {
            failure = Some(format!(
                "{} ended before the task did:\n{}",
                p.name,
                p.log_tail(10)
            ));
            break;
        }
        if Instant::now() > give_up {
            failure = Some("the task did not finish in time".into());
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if tty {
        eprintln!();
    }
    // Stop in order: the coordinator (it tells the agents to go safe), the agents, the
    // world; each writes its summary.
    coordinator.terminate();
    coordinator.wait(Duration::from_secs(5));
    for a in &mut agents {
        a.terminate();
    }
    for a in &mut agents {
        a.wait(Duration::from_secs(5));
    }
    let t_end = Instant::now();
    while t_end.elapsed() < Duration::from_millis(50) {
        watch.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    world.terminate();
    world.wait(Duration::from_secs(5));
    watch.poll();
    let wall = started.elapsed().as_secs_f64();
    let chaos_report = chaos
        .as_ref()
        .map_or(Vec::new(), |c| c.report(scenario.arms.len()));
    if let Some(c) = &chaos {
        // The last life's record is the one that ran to the end: merged below.
        coordinator_record = record_of(c.coordinator_life());
    }
    drop(chaos);
    let (recorder, _) = watch.finish(options.record.then_some(coordinator_record.as_path()))?;
    if options.record {
        // Merged into run.mcap.
        std::fs::remove_file(&coordinator_record).ok();
    }
    if let Some(f) = failure {
        anyhow::bail!("{f}\n(logs in {})", logs.display());
    }
    let world_summary: WorldSummary = read_json(&summary_of("world"))?;
    let coord: CoordinatorSummary = read_json(&summary_of("coordinator"))?;
    let agent_summaries: Vec<AgentSummary> = (0..scenario.arms.len())
        .map(|i| read_json(&summary_of(&format!("agent-{i}"))))
        .collect::<anyhow::Result<_>>()?;
    let mut run = recorder.metrics(coord.task_time_s, wall);
    // The world sees every cycle's torques; the status stream only every tenth.
    run.peak_torque_ratio = world_summary.peak_torque_ratio;
    let worst =
        |f: &dyn Fn(&AgentSummary) -> f64| agent_summaries.iter().map(f).fold(f64::NAN, f64::max);
    let agent_cycles: u64 = agent_summaries.iter().map(|a| a.cycles).sum();
    let missed: u64 = agent_summaries.iter().map(|a| a.late_cycles).sum();
    let traffic = std::iter::once(world_summary.traffic)
        .chain(std::iter::once(coord.traffic))
        .chain(agent_summaries.iter().map(|a| a.traffic));
    let (mut dropped_in, mut dropped_out, mut blacked_out, mut refused) = (0, 0, 0, 0);
    for t in traffic {
        dropped_in += t.dropped_in;
        dropped_out += t.dropped_out;
        blacked_out += t.blacked_out;
        refused += t.refused;
    }
    let mut refused_by_reason = coord.refused_by_reason.clone();
    for a in &agent_summaries {
        for (k, n) in &a.refused_by_reason {
            *refused_by_reason.entry(k.clone()).or_default() += n;
        }
    }
    let metrics = LaunchMetrics {
        run,
        loop_latency_p50_us: worst(&|a| a.loop_latency.p50_us),
        loop_latency_p99_us: worst(&|a| a.loop_latency.p99_us),
        loop_latency_p999_us: worst(&|a| a.loop_latency.p999_us),
        missed_deadlines: missed,
        missed_deadline_fraction: missed as f64 / agent_cycles.max(1) as f64,
        agent_cycles,
        coordinator_deadline_steps: coord.deadline_steps,
        expired_commands: agent_summaries.iter().map(|a| a.expired).sum(),
        safe_entries: agent_summaries.iter().map(|a| a.safe_entries).sum(),
        holds: coord.holds,
        trip: coord.trip.clone(),
        round_trip_p50_us: coord.rtt.iter().map(|r| r.p50_us).fold(f64::NAN, f64::max),
        round_trip_p99_us: coord.rtt.iter().map(|r| r.p99_us).fold(f64::NAN, f64::max),
        dropped_in,
        dropped_out,
        blacked_out,
        refused,
        refused_by_reason,
        world: world_summary,
        agents: agent_summaries,
        interrupted,
        chaos: chaos_report,
    };
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)? + "\n",
    )?;
    crate::report::write_png(&out.join("report.png"), &scenario, &recorder.trace)
        .context("writing report.png")?;
    crate::cli::print_summary(&scenario, &metrics.run, &out, options.record);
    print_launch_rows(&metrics);
    if let Some(trip) = &metrics.trip {
        anyhow::bail!(
            "the cell tripped ({trip}): every arm was stopped in its local safe mode; outputs in {}",
            out.display()
        );
    }
    Ok((metrics, out))
}

fn print_launch_rows(m: &LaunchMetrics) {
    let rows = [
        (
            "loop latency p50 / p99 / p99.9",
            format!(
                "{:.0} / {:.0} / {:.0} µs",
                m.loop_latency_p50_us, m.loop_latency_p99_us, m.loop_latency_p999_us
            ),
        ),
        (
            "missed deadlines",
            format!(
                "{} of {} agent cycles ({:.3} %)",
                m.missed_deadlines,
                m.agent_cycles,
                m.missed_deadline_fraction * 100.0
            ),
        ),
        (
            "holds / safe entries / expired",
            format!("{} / {} / {}", m.holds, m.safe_entries, m.expired_commands),
        ),
        ("tripped", m.trip.clone().unwrap_or_else(|| "no".into())),
        (
            "dropped in / out / outage",
            format!("{} / {} / {}", m.dropped_in, m.dropped_out, m.blacked_out),
        ),
        (
            "object drop / grasp force max",
            format!(
                "{:.2} mm / {:.1} N",
                m.world.object_drop_max_m * 1e3,
                m.world.grasp_force_max_n
            ),
        ),
    ];
    for (k, v) in rows {
        println!("  {k:<32} {v}");
    }
    // Missed deadlines count only cycles of an agent that follows: one whose every
    // command arrives expired never follows, and would show none.
    let expired = m.refused_by_reason.get("expired").copied().unwrap_or(0);
    if expired * 10 > m.agent_cycles {
        println!(
            "  {:<32} {expired} commands arrived past their deadline: the round trip does not fit the command validity (raise agent.command_validity, or --command-validity on the coordinator)",
            "WARNING"
        );
    }
    if m.interrupted {
        println!("  (interrupted by Ctrl-C)");
    }
}
