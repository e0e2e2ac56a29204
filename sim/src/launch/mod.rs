//! `sim launch FILE`: the whole cell as separate OS processes over loopback — the world
//! (`sim world`), one agent per arm (`sim agent`, the `arm-agent` code) and the
//! coordinator (`sim coordinator`, the `coordinator` code) — watched by this process,
//! which shows a live status line, stops them all cleanly at the end or on Ctrl-C, and
//! writes `metrics.json`, `run.mcap` and `report.png` like `sim run`, plus the
//! distributed loop's latency and deadline figures.
//!
//! # Layout
//! - `options`: what a launch is asked to do ([`LaunchOptions`], [`Remedies`]).
//! - [`plan`]: every process's command line (topology: the launcher listens on L;
//!   the world listens on W and connects to L; the coordinator listens on C and
//!   connects to L; every agent connects to W, C and L).
//! - [`supervise`]: the processes started in order, watched, stopped in order.
//! - [`watch`]: the launcher's own session: status and truth, the record, the metrics.
//! - [`chaos`]: `--chaos N`, kills and restarts.
//! - [`compare`]: `sim compare FILE`, a launch in each world and one table.
//! - [`summary`]: the summaries collected into `metrics.json`; the printed rows.

pub mod chaos;
mod children;
pub mod compare;
mod options;
mod plan;
mod summary;
mod supervise;
pub mod sweep;
mod tasks;
pub mod true_internal;
mod watch;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use coop_nodes::agent::AgentSummary;
use serde::{Deserialize, Serialize};

pub use children::{Process, free_endpoint};
pub use options::{LaunchOptions, MujocoGrasp, Remedies, mujoco_python};
use plan::Plan;
use supervise::{Cell, Ending};

use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::world_node::WorldSummary;

/// `metrics.json` of a launched run: the metrics of `sim run` (from the coordinator's
/// status at 100 Hz and the world's truth) plus the distributed loop's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LaunchMetrics {
    /// The same fields as `sim run`'s `metrics.json`.
    #[serde(flatten)]
    pub run: Metrics,
    /// State sent → command for that state received, agent clock, median over the
    /// run (worst arm), µs.
    #[serde(deserialize_with = "coop_protocol::latency::nan_if_null")]
    pub loop_latency_p50_us: f64,
    /// Same, 99th percentile (worst arm), µs.
    #[serde(deserialize_with = "coop_protocol::latency::nan_if_null")]
    pub loop_latency_p99_us: f64,
    /// Same, 99.9th percentile (worst arm), µs.
    #[serde(deserialize_with = "coop_protocol::latency::nan_if_null")]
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
    /// The same per cause (`arm_stale`, `arm_safe`, `commands_refused`, …).
    #[serde(default)]
    pub holds_by_cause: std::collections::BTreeMap<String, u64>,
    /// Why the last hold began, in the status's words.
    #[serde(default)]
    pub last_hold: Option<String>,
    /// Per arm, the validity of the coordinator's last command, ms.
    #[serde(default)]
    pub validity_ms: Vec<f64>,
    /// Why the coordinator tripped the cell, if it did.
    #[serde(default)]
    pub trip: Option<String>,
    /// Round trip measured by the coordinator from the echoes, p50 (worst arm), µs.
    #[serde(deserialize_with = "coop_protocol::latency::nan_if_null")]
    pub round_trip_p50_us: f64,
    /// Same, p99 (worst arm), µs.
    #[serde(deserialize_with = "coop_protocol::latency::nan_if_null")]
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
    /// The coordinator's summary (its core's counters and figures; its
    /// `state_path`: a state's path through it, callback → its command published).
    pub coordinator: coop_nodes::coordinator::CoordinatorSummary,
    /// The run was stopped by Ctrl-C before the task's end.
    pub interrupted: bool,
    /// With `--chaos`: every kill and what followed it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub chaos: Vec<chaos::ChaosEvent>,
}

/// Where a user finds what the launch started: a service's task key, the live view,
/// the ROS 2 bridge.
fn tell_where(options: &LaunchOptions, scenario: &Scenario, plan: &Plan) {
    if scenario.service.is_some() {
        eprintln!(
            "sim launch: a service; its tasks on coop/{}/task: coop task status --scenario {} --connect {}",
            scenario.name,
            scenario.file.display(),
            plan.coordinator_endpoint
        );
    }
    if let Some(port) = options.view {
        eprintln!(
            "sim launch: the live 3D view on ws://127.0.0.1:{port} (Foxglove: Open connection → Foxglove WebSocket; layout docs/foxglove-layout.json)"
        );
    }
    if let Some(port) = options.ros {
        eprintln!(
            "sim launch: the ROS 2 bridge on tcp/127.0.0.1:{port} (ROS 2 over rmw_zenoh: connect there; docs/ros2.md; its node is named in logs/coop-ros.log)"
        );
    }
}

/// `metrics.json` and `report.png` into `out`, and the summary table printed.
fn write_outputs(
    out: &std::path::Path,
    scenario: &Scenario,
    (metrics, recorder): (&LaunchMetrics, &crate::metrics::Recorder),
    recorded: bool,
) -> anyhow::Result<()> {
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(metrics)? + "\n",
    )?;
    crate::report::write_png(&out.join("report.png"), scenario, &recorder.trace)
        .context("writing report.png")?;
    crate::cli::print_summary(scenario, &metrics.run, out, recorded);
    summary::print_launch_rows(metrics);
    Ok(())
}

/// Runs the launch; returns the metrics written to `metrics.json`.
pub fn launch(options: &LaunchOptions) -> anyhow::Result<(LaunchMetrics, PathBuf)> {
    coop_nodes::shutdown::install();
    let mut scenario = Scenario::load(&options.scenario)?;
    crate::world_node::refuse_simulated_robot_sides(&scenario)?;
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
    let plan = Plan::new(options, &scenario, &out)?;
    let keys = coop_protocol::keys::CellKeys::new("coop", &scenario.name)?;
    let mut watch = watch::Watch::open(
        &scenario,
        keys,
        &plan.launcher,
        options.low_latency,
        plan.config_of("operator"),
        options.record.then(|| out.join("run.mcap")).as_deref(),
    )?;
    // A fresh cell: no predecessor to take over from.
    std::fs::remove_file(out.join("coordinator-tasks.json")).ok();
    if options.calibration.is_none() {
        // The launch's own calibration starts empty: a cell calibrates itself anew.
        std::fs::remove_file(plan.calibration_file(options, &scenario)).ok();
    }
    let mut cell = Cell::start(&plan, &exe, &logs)?;
    tell_where(options, &scenario, &plan);
    let started = Instant::now();
    let (ending, chaos) = supervise::supervise(&mut cell, &plan, &mut watch, options, &scenario)?;
    cell.stop(&mut watch);
    let wall = started.elapsed().as_secs_f64();
    let arms = scenario.arms.len();
    let chaos_report = chaos.as_ref().map_or(Vec::new(), |c| c.report(arms));
    // The last life's record is the one that ran to the end: merged into run.mcap.
    let coordinator_record = plan.record_of(chaos.as_ref().map_or(0, |c| c.coordinator_life()));
    drop(chaos);
    let tasks = watch.tasks.ended.clone();
    let unfinished = watch.unfinished();
    let calibration = std::mem::take(&mut watch.calibration);
    let (recorder, _) = watch.finish(options.record.then_some(coordinator_record.as_path()))?;
    if options.record {
        std::fs::remove_file(&coordinator_record).ok();
    }
    if let Ending::Failed(f) = &ending {
        anyhow::bail!("{f}\n(logs in {})", logs.display());
    }
    let interrupted = ending == Ending::Interrupted;
    let metrics = summary::collect(
        &plan,
        arms,
        (&recorder, wall),
        interrupted,
        chaos_report,
        (tasks, unfinished, calibration),
    )?;
    write_outputs(&out, &scenario, (&metrics, &recorder), options.record)?;
    if let Some(trip) = &metrics.trip {
        anyhow::bail!(
            "the cell tripped ({trip}): every arm was stopped in its local safe mode; outputs in {}",
            out.display()
        );
    }
    Ok((metrics, out))
}
