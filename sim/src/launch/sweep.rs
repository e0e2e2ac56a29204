//! The robustness map as deployed: `sim sweep --launch` runs `sim launch` (real
//! processes over Zenoh on loopback, in real time) once per one-way delay × drop,
//! one after the other — a real-time cell needs the machine to itself — and writes
//! `launch-sweep.csv` and `launch-sweep.md`. The drop is applied as `--drop-in P
//! --drop-out P` on every agent and the coordinator, so a message is lost with
//! probability 1 − (1 − P)², which the table states.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use coop_protocol::task::TaskOutcome;

use super::LaunchMetrics;
use crate::sweep::{UNSTABLE_FORCE_N, UNSTABLE_POSITION_M};

/// One launch of the map.
#[derive(Debug)]
pub struct LaunchCell {
    /// One-way delay added to every incoming control message, ms.
    pub delay_ms: f64,
    /// Drop probability at each end, %.
    pub drop_pct: f64,
    /// Its metrics, or why the launch failed.
    pub result: Result<LaunchMetrics, String>,
}

/// The probability that one message is lost, %, when each end drops `drop_pct` %.
pub fn per_message_loss_pct(drop_pct: f64) -> f64 {
    let p = drop_pct / 100.0;
    (1.0 - (1.0 - p) * (1.0 - p)) * 100.0
}

impl LaunchCell {
    /// The probability that one of its messages is lost, %.
    pub fn per_message_loss_pct(&self) -> f64 {
        per_message_loss_pct(self.drop_pct)
    }

    /// What the cell did: a service's tasks done of those run, or a scripted carry
    /// `carried` / `unstable`; `tripped` or `failed` first.
    pub fn outcome(&self) -> String {
        let m = match &self.result {
            Ok(m) => m,
            Err(e) => return format!("failed: {e}"),
        };
        if let Some(t) = &m.trip {
            return format!("tripped ({t})");
        }
        if m.run.tasks.is_empty() {
            let unstable = m.run.internal_force_rms_n > UNSTABLE_FORCE_N
                || m.run.absolute_position_rms_m > UNSTABLE_POSITION_M;
            return if unstable { "unstable" } else { "carried" }.into();
        }
        let done = m
            .run
            .tasks
            .iter()
            .filter(|t| t.outcome == TaskOutcome::Done)
            .count();
        let mut s = format!("{done}/{} done", m.run.tasks.len());
        if let Some(t) = m.run.tasks.iter().find(|t| t.outcome != TaskOutcome::Done) {
            let why = t.reason.as_ref().map_or("", |r| r.check.as_str());
            write!(s, " ({why})").ok();
        }
        s
    }
}

/// Runs the grid with `sim` (this executable) and returns every cell, in delay-major
/// order. `duration`: each launch's, s (None: the scenario's); `extra`: more options
/// of every launch (`--schedule`, `--compensation`).
pub fn run(
    scenario: &Path,
    delays_ms: &[f64],
    drops_pct: &[f64],
    duration: Option<f64>,
    extra: &[&str],
    out: &Path,
) -> anyhow::Result<Vec<LaunchCell>> {
    let exe = std::env::current_exe().context("finding the sim executable")?;
    let mut cells = Vec::new();
    for &delay_ms in delays_ms {
        for &drop_pct in drops_pct {
            let dir = out.join(format!("d{delay_ms}ms-p{drop_pct}pct"));
            let mut cmd = std::process::Command::new(&exe);
            cmd.arg("launch")
                .arg(scenario)
                .args(["--quiet", "--no-record", "--out"])
                .arg(&dir)
                .args(["--delay", &delay_ms.to_string()])
                .args(["--drop-in", &(drop_pct / 100.0).to_string()])
                .args(["--drop-out", &(drop_pct / 100.0).to_string()]);
            if let Some(d) = duration {
                cmd.args(["--duration", &d.to_string()]);
            }
            cmd.args(extra);
            let output = cmd.output().context("running sim launch")?;
            let metrics = std::fs::read_to_string(dir.join("metrics.json"))
                .map_err(|e| e.to_string())
                .and_then(|t| serde_json::from_str::<LaunchMetrics>(&t).map_err(|e| e.to_string()));
            let result = match metrics {
                Ok(m) => Ok(m),
                Err(e) => Err(format!(
                    "{e}: {}",
                    String::from_utf8_lossy(&output.stderr)
                        .lines()
                        .last()
                        .unwrap_or("")
                )),
            };
            let cell = LaunchCell {
                delay_ms,
                drop_pct,
                result,
            };
            println!("  {delay_ms} ms, {drop_pct} % each end: {}", cell.outcome());
            cells.push(cell);
        }
    }
    Ok(cells)
}

/// Writes `launch-sweep.csv` and `launch-sweep.md` into `out`.
pub fn write(out: &Path, name: &str, cells: &[LaunchCell]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut csv = String::from(
        "delay_ms,drop_pct_each_end,loss_pct_per_message,outcome,holds,safe_entries,\
         internal_force_rms_n,absolute_position_rms_mm,round_trip_p50_us,validity_ms_max\n",
    );
    for c in cells {
        let (holds, safe, f, p, rtt, v) = match &c.result {
            Ok(m) => (
                m.holds as f64,
                m.safe_entries as f64,
                m.run.internal_force_rms_n,
                m.run.absolute_position_rms_m * 1e3,
                m.round_trip_p50_us,
                m.validity_ms.iter().copied().fold(f64::NAN, f64::max),
            ),
            Err(_) => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN),
        };
        writeln!(
            csv,
            "{},{},{:.2},{},{holds},{safe},{f},{p},{rtt},{v}",
            c.delay_ms,
            c.drop_pct,
            c.per_message_loss_pct(),
            c.outcome().replace(',', ";")
        )?;
    }
    std::fs::write(out.join("launch-sweep.csv"), csv)?;
    std::fs::write(out.join("launch-sweep.md"), markdown(name, cells))?;
    Ok(())
}

fn markdown(name: &str, cells: &[LaunchCell]) -> String {
    let mut drops: Vec<f64> = cells.iter().map(|c| c.drop_pct).collect();
    drops.sort_by(f64::total_cmp);
    drops.dedup();
    let mut delays: Vec<f64> = cells.iter().map(|c| c.delay_ms).collect();
    delays.sort_by(f64::total_cmp);
    delays.dedup();
    let mut s = format!(
        "# Robustness map as deployed: {name}\n\n`sim launch` per cell (real processes over \
         Zenoh on loopback): one-way delay added to every incoming control message, \
         `--drop-in P --drop-out P` on every agent and the coordinator. Each cell: outcome; \
         holds / safe entries; internal force RMS, N; round trip p50, ms; largest command \
         validity, ms.\n\n| delay \\ drop each end (per message) |"
    );
    for d in &drops {
        write!(s, " {d} % ({:.1} %) |", per_message_loss_pct(*d)).ok();
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(drops.len()));
    s.push('\n');
    for delay in &delays {
        write!(s, "| {delay} ms |").ok();
        for d in &drops {
            let cell = cells
                .iter()
                .find(|c| c.delay_ms == *delay && c.drop_pct == *d);
            let text = match cell {
                None => "—".to_string(),
                Some(c) => match &c.result {
                    Ok(m) => format!(
                        "{}; {} / {}; {:.2} N; {:.1} ms; {:.1} ms",
                        c.outcome(),
                        m.holds,
                        m.safe_entries,
                        m.run.internal_force_rms_n,
                        m.round_trip_p50_us * 1e-3,
                        m.validity_ms.iter().copied().fold(f64::NAN, f64::max),
                    ),
                    Err(_) => c.outcome(),
                },
            };
            write!(s, " {text} |").ok();
        }
        s.push('\n');
    }
    s
}

/// `runs/NAME-launch-sweep`.
pub fn default_out(name: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{name}-launch-sweep"))
}
