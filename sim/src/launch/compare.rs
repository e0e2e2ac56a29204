//! `sim compare FILE`: one scenario launched in coop's world and then in MuJoCo's,
//! the same table for each (docs/worlds.md). Each launch is a whole `sim launch`
//! (real processes over loopback); a launch that trips still has its metrics, one that
//! fails has its error, and both are shown.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{LaunchMetrics, LaunchOptions};

/// How one world's launch ended.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldRun {
    /// It ran to its end (a trip included: the metrics say so).
    Ran(Box<LaunchMetrics>),
    /// It did not write metrics: why.
    Failed(String),
}

/// `compare.json`: the scenario, the grasp MuJoCo used, and each world's launch.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Comparison {
    /// The scenario's name.
    pub scenario: String,
    /// How MuJoCo's grippers held the object (`contact` or `spring`).
    pub mujoco_grasp: String,
    /// coop's own world (`sim world`).
    pub coop: WorldRun,
    /// MuJoCo's (`worlds/mujoco/world.py`).
    pub mujoco: WorldRun,
}

/// Launches `base`'s scenario in both worlds (`OUT/coop`, `OUT/mujoco`), MuJoCo's
/// run by `python` with `base`'s grasp; writes `OUT/compare.json` and
/// `OUT/compare.md` and returns them.
pub fn compare(base: &LaunchOptions, out: &Path, python: PathBuf) -> anyhow::Result<Comparison> {
    let scenario = crate::scenario::Scenario::load(&base.scenario)?;
    let run = |name: &str, mujoco: Option<PathBuf>| {
        let dir = out.join(name);
        let world = if mujoco.is_some() {
            "MuJoCo"
        } else {
            "coop's world"
        };
        eprintln!(
            "sim compare: {} in {world} → {}",
            scenario.name,
            dir.display()
        );
        launch_one(&LaunchOptions {
            out: Some(dir),
            mujoco,
            ..base.clone()
        })
    };
    let coop = run("coop", None);
    if coop_link::shutdown::requested() {
        anyhow::bail!("interrupted: MuJoCo's launch not started");
    }
    let mujoco = run("mujoco", Some(python));
    let c = Comparison {
        scenario: scenario.name.clone(),
        mujoco_grasp: base.mujoco_grasp.name().into(),
        coop,
        mujoco,
    };
    std::fs::create_dir_all(out)?;
    std::fs::write(
        out.join("compare.json"),
        serde_json::to_string_pretty(&c)? + "\n",
    )?;
    std::fs::write(out.join("compare.md"), c.table())?;
    Ok(c)
}

/// One launch; its metrics even when it tripped (it writes them before it says so).
fn launch_one(options: &LaunchOptions) -> WorldRun {
    let dir = options.out.as_ref().expect("compare names each folder");
    let metrics = dir.join("metrics.json");
    std::fs::remove_file(&metrics).ok();
    match super::launch(options) {
        Ok((m, _)) => WorldRun::Ran(Box::new(m)),
        Err(e) => match std::fs::read_to_string(&metrics)
            .ok()
            .and_then(|t| serde_json::from_str::<LaunchMetrics>(&t).ok())
        {
            Some(m) => WorldRun::Ran(Box::new(m)),
            None => WorldRun::Failed(format!("{e:#}")),
        },
    }
}

impl Comparison {
    /// The side-by-side table (markdown).
    pub fn table(&self) -> String {
        let coop = rows(&self.coop);
        let mujoco = rows(&self.mujoco);
        let mut keys: Vec<&String> = coop.iter().map(|(k, _)| k).collect();
        for (k, _) in &mujoco {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        let cell = |rows: &[(String, String)], k: &str| {
            rows.iter()
                .find(|(key, _)| key == k)
                .map_or("—".to_string(), |(_, v)| v.clone())
        };
        let mut t = format!(
            "| {} | coop's world | MuJoCo ({} grasp) |\n|---|---|---|\n",
            self.scenario, self.mujoco_grasp
        );
        for k in keys {
            let _ = writeln!(t, "| {k} | {} | {} |", cell(&coop, k), cell(&mujoco, k));
        }
        t
    }
}

fn mm(m: f64) -> String {
    format!("{:.3}", m * 1e3)
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|v| v.is_finite()).map_or("—".into(), f)
}

/// One world's rows, in the table's order.
fn rows(run: &WorldRun) -> Vec<(String, String)> {
    let m = match run {
        WorldRun::Ran(m) => m,
        WorldRun::Failed(e) => {
            let first = e.lines().next().unwrap_or(e);
            return vec![("outcome".into(), format!("failed: {first}"))];
        }
    };
    let r = &m.run;
    let tasks = r.tasks.len() + r.interrupted_tasks.len();
    // A launch's trip is the coordinator's (`LaunchMetrics::trip`).
    let outcome = match (&m.trip, tasks) {
        (Some(trip), _) => format!("tripped: {trip}"),
        (None, 0) => "carried".into(),
        (None, _) => {
            let done = r.tasks.iter().filter(|t| t.succeeded()).count();
            let mut o = format!("{done} of {tasks} tasks done");
            if !r.interrupted_tasks.is_empty() {
                let _ = write!(o, ", {} not ended", r.interrupted_tasks.len());
            }
            o
        }
    };
    let w = &m.world;
    let mut rows = vec![
        ("outcome".to_string(), outcome),
        (
            "absolute position RMS / max (mm)".into(),
            format!(
                "{} / {}",
                mm(r.absolute_position_rms_m),
                mm(r.absolute_position_max_m)
            ),
        ),
        (
            "absolute orientation RMS (mrad)".into(),
            format!("{:.3}", r.absolute_orientation_rms_rad * 1e3),
        ),
        (
            "object position RMS, truth (mm)".into(),
            mm(r.object_position_rms_m),
        ),
        (
            "internal force RMS, measured / true (N)".into(),
            format!(
                "{:.3} / {}",
                r.internal_force_rms_n,
                opt(r.internal_force_true_rms_n, |v| format!("{v:.3}"))
            ),
        ),
        (
            "internal force max, measured (N)".into(),
            format!("{:.2}", r.internal_force_max_n),
        ),
        (
            "peak torque / limit".into(),
            format!("{:.3}", r.peak_torque_ratio),
        ),
        (
            "loop latency p50 / p99 (µs)".into(),
            format!(
                "{} / {}",
                opt(Some(m.loop_latency_p50_us), |v| format!("{v:.0}")),
                opt(Some(m.loop_latency_p99_us), |v| format!("{v:.0}"))
            ),
        ),
        (
            "missed deadlines (agents)".into(),
            m.missed_deadlines.to_string(),
        ),
        ("world periods late".into(), w.late_cycles.to_string()),
        ("world brake events".into(), w.brake_events.to_string()),
    ];
    if !w.grasp.is_empty() {
        let slip = w.slip_max_m.iter().copied().fold(f64::NAN, f64::max);
        rows.push((
            "grasp; slip max (mm); collisions".into(),
            format!(
                "{}; {}; {}",
                w.grasp,
                opt(Some(slip), mm),
                w.collisions.len()
            ),
        ));
    }
    for t in &r.tasks {
        let mut v = format!("{:?} at {:.2} s", t.outcome, t.ended_s).to_lowercase();
        if let Some(reason) = &t.reason {
            let _ = write!(v, " ({})", reason.check);
        }
        if let Some(p) = t.place_position_error_m {
            let _ = write!(v, ", placed {} mm off", mm(p));
        }
        if let Some(a) = t.absolute_position_rms_m {
            let _ = write!(v, "; absolute RMS {} mm", mm(a));
        }
        if let Some(f) = t.internal_force_true_rms_n {
            let _ = write!(v, ", internal force {f:.3} N true");
        }
        rows.push((format!("task {}", t.id), v));
        let phases: Vec<String> = t
            .phases
            .iter()
            .map(|p| format!("{} {:.2}", p.phase.name(), p.duration_s))
            .collect();
        if !phases.is_empty() {
            rows.push((format!("task {} phases (s)", t.id), phases.join(" · ")));
        }
    }
    for id in &r.interrupted_tasks {
        rows.push((
            format!("task {id}"),
            "not ended when the run stopped".into(),
        ));
    }
    rows
}
