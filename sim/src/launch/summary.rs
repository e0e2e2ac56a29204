//! A launch's outputs: the processes' summaries collected into `metrics.json`, and
//! the rows `sim launch` prints.

use std::path::Path;

use anyhow::Context;
use coop_nodes::agent::AgentSummary;
use coop_nodes::coordinator::CoordinatorSummary;
use serde::Deserialize;

use super::LaunchMetrics;
use super::plan::Plan;
use crate::metrics::Recorder;
use crate::world_node::WorldSummary;

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The launch's metrics: `run` (from the status and truth the launcher watched) and
/// every process's summary.
pub fn collect(
    plan: &Plan,
    arms: usize,
    (recorder, wall_s): (&Recorder, f64),
    interrupted: bool,
    chaos: Vec<super::chaos::ChaosEvent>,
    (tasks, unfinished, calibration): (
        Vec<crate::metrics::TaskMetrics>,
        Vec<u64>,
        crate::calibration_truth::CalibrationMetrics,
    ),
) -> anyhow::Result<LaunchMetrics> {
    let world: WorldSummary = read_json(&plan.summary_of("world"))?;
    let coord: CoordinatorSummary = read_json(&plan.summary_of("coordinator"))?;
    let mut run = recorder.metrics(coord.task_time_s, wall_s);
    run.tasks = tasks;
    recorder.task_accuracy(&mut run.tasks);
    run.interrupted_tasks = unfinished;
    run.calibration = (calibration != Default::default()).then_some(calibration);
    let agents: Vec<AgentSummary> = (0..arms)
        .map(|i| read_json(&plan.summary_of(&format!("agent-{i}"))))
        .collect::<anyhow::Result<_>>()?;
    // The world sees every cycle's torques; the status stream only every tenth.
    run.peak_torque_ratio = world.peak_torque_ratio;
    let worst = |f: &dyn Fn(&AgentSummary) -> f64| agents.iter().map(f).fold(f64::NAN, f64::max);
    let agent_cycles: u64 = agents.iter().map(|a| a.stats.cycles).sum();
    let missed: u64 = agents.iter().map(|a| a.stats.late_cycles).sum();
    let traffic = std::iter::once(world.traffic)
        .chain(std::iter::once(coord.traffic))
        .chain(agents.iter().map(|a| a.traffic));
    let (mut dropped_in, mut dropped_out, mut blacked_out, mut refused) = (0, 0, 0, 0);
    for t in traffic {
        dropped_in += t.dropped_in;
        dropped_out += t.dropped_out;
        blacked_out += t.blacked_out;
        refused += t.refused;
    }
    let mut refused_by_reason = coord.refused_by_reason.clone();
    for a in &agents {
        for (k, n) in &a.refused_by_reason {
            *refused_by_reason.entry(k.clone()).or_default() += n;
        }
    }
    Ok(LaunchMetrics {
        run,
        loop_latency_p50_us: worst(&|a| a.loop_latency.p50_us),
        loop_latency_p99_us: worst(&|a| a.loop_latency.p99_us),
        loop_latency_p999_us: worst(&|a| a.loop_latency.p999_us),
        missed_deadlines: missed,
        missed_deadline_fraction: missed as f64 / agent_cycles.max(1) as f64,
        agent_cycles,
        coordinator_deadline_steps: coord.stats.deadline_steps,
        expired_commands: agents.iter().map(|a| a.stats.expired).sum(),
        safe_entries: agents.iter().map(|a| a.stats.safe_entries).sum(),
        holds: coord.stats.holds,
        holds_by_cause: coord
            .stats
            .holds_by_cause
            .iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect(),
        last_hold: coord.last_hold.clone(),
        validity_ms: coord.validity_ms.clone(),
        trip: coord.trip.clone(),
        round_trip_p50_us: coord.rtt.iter().map(|r| r.p50_us).fold(f64::NAN, f64::max),
        round_trip_p99_us: coord.rtt.iter().map(|r| r.p99_us).fold(f64::NAN, f64::max),
        dropped_in,
        dropped_out,
        blacked_out,
        refused,
        refused_by_reason,
        world,
        agents,
        coordinator: coord,
        interrupted,
        chaos,
    })
}

/// The rows: name, value.
fn launch_rows(m: &LaunchMetrics) -> [(&'static str, String); 11] {
    [
        (
            "loop latency p50 / p99 / p99.9",
            if m.loop_latency_p50_us.is_finite() {
                format!(
                    "{:.0} / {:.0} / {:.0} µs",
                    m.loop_latency_p50_us, m.loop_latency_p99_us, m.loop_latency_p999_us
                )
            } else {
                // Counted on commands that answer the agent's newest state within
                // its wait: a round trip longer than the period leaves none.
                "— (no command arrived within its cycle)".into()
            },
        ),
        (
            "round trip p50 / p99",
            format!("{:.0} / {:.0} µs", m.round_trip_p50_us, m.round_trip_p99_us),
        ),
        (
            "command validity",
            format!(
                "[{}] ms",
                joined(m.validity_ms.iter().map(|v| format!("{v:.1}")), " ")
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
        (
            "holds by cause",
            if m.holds_by_cause.is_empty() {
                "—".to_string()
            } else {
                joined(
                    m.holds_by_cause.iter().map(|(k, n)| format!("{k} {n}")),
                    ", ",
                )
            },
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
        (
            "closest approach (truth)",
            crate::cli::closest_approach(&m.run),
        ),
        ("world contacts", world_contacts(&m.world)),
    ]
}

/// The world's grasp, its slip and its unmeant contacts, in one line.
fn world_contacts(w: &WorldSummary) -> String {
    let slip = if w.slip_max_m.is_empty() {
        String::new()
    } else {
        format!(
            ", slip [{}] mm",
            joined(w.slip_max_m.iter().map(|s| format!("{:.2}", s * 1e3)), " ")
        )
    };
    let collisions = if w.collisions.is_empty() {
        "no collision".to_string()
    } else {
        joined(
            w.collisions.iter().map(|c| {
                format!(
                    "{} — {} at {:.2} s ({} periods, {:.1} N)",
                    c.a, c.b, c.first_s, c.periods, c.max_normal_n
                )
            }),
            "; ",
        )
    };
    format!("{} grasp{slip}, {collisions}", w.grasp)
}

/// `items` separated by `sep`.
fn joined(items: impl Iterator<Item = String>, sep: &str) -> String {
    items.collect::<Vec<_>>().join(sep)
}

/// The distributed loop's rows of the summary table.
pub fn print_launch_rows(m: &LaunchMetrics) {
    for (k, v) in launch_rows(m) {
        println!("  {k:<32} {v}");
    }
    // Missed deadlines count only cycles of an agent that follows: one whose every
    // command arrives expired never follows, and would show none.
    let expired = m.refused_by_reason.get("expired").copied().unwrap_or(0);
    if expired * 10 > m.agent_cycles {
        println!(
            "  {:<32} {expired} commands arrived past their deadline: the round trip does not fit the command validity (a fixed --command-validity too short, or the measured one at agent.max_command_validity)",
            "WARNING"
        );
    }
    if m.interrupted {
        println!("  (interrupted by Ctrl-C)");
    }
}
