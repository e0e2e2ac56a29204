//! What `sim run` does: load, run with progress, write metrics, record and report,
//! print a summary table.

use std::path::{Path, PathBuf};

use anyhow::Context;
use coop_link::BadOption;
use indicatif::{ProgressBar, ProgressStyle};

use crate::closed_loop::{ClosedLoop, NoObserver};
use crate::metrics::Metrics;
use crate::record::McapRecorder;
use crate::scenario::Scenario;

/// The scenario of `sim run` with its command-line changes.
fn scenario_for_run(
    path: &Path,
    duration: Option<f64>,
    network: &crate::network_args::NetworkArgs,
) -> anyhow::Result<Scenario> {
    let mut scenario = Scenario::load(path)?;
    network.apply(&mut scenario.network);
    scenario.schedule.enabled |= network.schedule;
    scenario.network.check().map_err(|(field, reason)| {
        let option = format!(
            "--{}",
            field.replace("network.up.", "").replace("network.", "")
        );
        BadOption::new(&option, "", reason)
    })?;
    if let Some(d) = duration {
        scenario.duration = checked_duration(d, &scenario)?;
    }
    Ok(scenario)
}

/// A progress bar for runs long enough to want one.
fn progress_bar(scenario: &Scenario) -> Option<ProgressBar> {
    let cycles = scenario.cycles();
    (cycles >= 2000).then(|| {
        let b = ProgressBar::new(cycles);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} cycles ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b.set_message(scenario.name.clone());
        b
    })
}

/// Every cycle of the run, recorded when asked; the loop and its wall time.
fn run_cycles(
    (scenario, controller): (&Scenario, &Scenario),
    mut recorder: Option<McapRecorder>,
) -> anyhow::Result<(ClosedLoop, f64)> {
    let bar = progress_bar(scenario);
    let started = std::time::Instant::now();
    let mut cl = ClosedLoop::calibrated(scenario, controller)?;
    let result: anyhow::Result<()> = (|| {
        for n in 0..scenario.cycles() {
            match recorder.as_mut() {
                Some(r) => cl.cycle(r)?,
                None => cl.cycle(&mut NoObserver)?,
            }
            if let Some(b) = bar.as_ref().filter(|_| n % 100 == 0) {
                b.set_position(n);
            }
        }
        Ok(())
    })();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(r) = recorder.take() {
        r.finish().context("finishing run.mcap")?;
    }
    result?;
    Ok((cl, started.elapsed().as_secs_f64()))
}

/// The simulated network's row of the summary.
fn print_network(cl: &ClosedLoop) {
    let (mut sent, mut lost, mut outage) = (0, 0, 0);
    let net = &cl.network;
    let down = net.down.iter().map(|l| l.counts);
    for c in net.up.iter().map(|l| l.counts).chain(down) {
        sent += c.sent;
        lost += c.lost;
        outage += c.outage;
    }
    let n = cl.counts();
    println!(
        "  network: {sent} messages, {lost} lost, {outage} in outages; {} late agent cycles, {} coordinator steps at the deadline, {} states and {} commands refused, {} holds, {} local cancellations",
        n.late_cycles,
        n.deadline_steps,
        n.states_refused,
        n.commands_refused,
        cl.coordinator.holds(),
        n.local_cancellations
    );
}

/// `sim run SCENARIO [--out DIR] [--calibration FILE]`: with a calibration file,
/// the controller believes it (the world stays as the scenario writes it); the
/// calibrations the run's tasks make are written to `OUT/<name>.calibration.toml`,
/// over what the file had.
pub fn run_command(
    path: &Path,
    out: Option<PathBuf>,
    record: bool,
    duration: Option<f64>,
    network: &crate::network_args::NetworkArgs,
    calibration: Option<&Path>,
) -> anyhow::Result<()> {
    let scenario = scenario_for_run(path, duration, network)?;
    let mut controller = scenario.clone();
    let mut file = scenario.empty_calibration();
    if let Some(c) = calibration {
        file = controller.load_calibration(c)?;
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let recorder = match record {
        true => Some(McapRecorder::create(&out.join("run.mcap"), &scenario)?),
        false => None,
    };
    let (cl, wall_s) = run_cycles((&scenario, &controller), recorder)?;
    let metrics = cl.metrics(wall_s);
    if !cl.reports.is_empty() {
        let at = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        for r in &cl.reports {
            scenario.record_calibration(&mut file, r, at);
        }
        let path = out.join(format!("{}.calibration.toml", scenario.name));
        std::fs::write(&path, file.to_text())
            .with_context(|| format!("writing {}", path.display()))?;
        println!("  wrote {}", path.display());
    }
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)? + "\n",
    )?;
    crate::report::write_png(&out.join("report.png"), &scenario, &cl.recorder.trace)
        .context("writing report.png")?;
    print_summary(&scenario, &metrics, &out, record);
    if !scenario.network.is_ideal() {
        print_network(&cl);
    }
    Ok(())
}

/// `sim mjcf`: the scenario's cell as MJCF, written to `out/NAME.xml` (default
/// `runs/NAME/`), and beside it `NAME.world.json`, the MuJoCo world's settings.
pub fn mjcf_command(path: &Path, out: Option<PathBuf>) -> anyhow::Result<()> {
    let scenario = Scenario::load(path)?;
    let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let (file, _) = crate::mjcf::write(&scenario, &dir)
        .with_context(|| format!("{}: no MuJoCo model", path.display()))?;
    println!("{}", file.display());
    Ok(())
}

/// `--duration`: a number of seconds past the scenario's settle time.
pub fn checked_duration(d: f64, scenario: &Scenario) -> Result<f64, BadOption> {
    if d.is_finite() && d > scenario.settle_time {
        Ok(d)
    } else {
        let reason = format!(
            "must be a number above the settle time {} s",
            scenario.settle_time
        );
        Err(BadOption::new("--duration", d, reason))
    }
}

/// One task's line: how it ended, where it placed the object, why.
fn print_task(t: &crate::metrics::TaskMetrics) {
    let mut how = format!("{:?}", t.outcome).to_lowercase();
    if !t.succeeded() && t.outcome == coop_protocol::task::TaskOutcome::Done {
        how += " by the coordinator, but the truth says the box did not stay where it was placed";
    }
    let placed = match (t.place_position_error_m, t.place_orientation_error_rad) {
        (Some(p), Some(a)) => {
            let after = t
                .moved_after_m
                .map(|m| format!(", then moved {:.3} mm", m * 1e3))
                .unwrap_or_default();
            format!(
                ", placed {:.3} mm / {:.1} µrad off{after}",
                p * 1e3,
                a * 1e6
            )
        }
        _ => String::new(),
    };
    let why = t
        .reason
        .as_ref()
        .map(|r| format!(": {r}"))
        .unwrap_or_default();
    let name = format!("task {}", t.id);
    println!("  {name:<32} {how} at {:.2} s{placed}{why}", t.ended_s);
}

pub(crate) fn print_summary(s: &Scenario, m: &Metrics, out: &Path, record: bool) {
    println!(
        "{} — {} arms, {:.1} s in {:.2} s ({:.1}× real time)",
        s.name,
        s.arms.len(),
        m.sim_time_s,
        m.wall_time_s,
        m.sim_time_s / m.wall_time_s.max(1e-9)
    );
    println!("  (errors after t = {:.2} s)", s.settle_time);
    let rows = [
        (
            "absolute position RMS / max",
            format!(
                "{:.4} / {:.4} mm",
                m.absolute_position_rms_m * 1e3,
                m.absolute_position_max_m * 1e3
            ),
        ),
        (
            "absolute orientation RMS / max",
            format!(
                "{:.4} / {:.4} mrad",
                m.absolute_orientation_rms_rad * 1e3,
                m.absolute_orientation_max_rad * 1e3
            ),
        ),
        (
            "object position RMS (truth)",
            format!("{:.4} mm", m.object_position_rms_m * 1e3),
        ),
        (
            "object tracking std (truth)",
            format!("{:.4} mm", m.object_tracking_std_m * 1e3),
        ),
        (
            "object orientation RMS (truth)",
            format!("{:.4} mrad", m.object_orientation_rms_rad * 1e3),
        ),
        (
            "internal force RMS / max",
            format!(
                "{:.4} / {:.4} N",
                m.internal_force_rms_n, m.internal_force_max_n
            ),
        ),
        (
            "internal force RMS (truth)",
            m.internal_force_true_rms_n
                .map_or("—".into(), |f| format!("{f:.4} N")),
        ),
        (
            "internal moment RMS",
            format!("{:.4} N·m", m.internal_moment_rms_nm),
        ),
        ("peak torque / limit", format!("{:.3}", m.peak_torque_ratio)),
        ("closest approach (truth)", closest_approach(m)),
    ];
    for (k, v) in rows {
        println!("  {k:<32} {v}");
    }
    if let Some(trip) = &m.trip {
        println!("  {:<32} {trip}: every arm stopped", "TRIPPED");
    }
    for t in &m.tasks {
        print_task(t);
    }
    if let Some(c) = &m.calibration {
        print_calibration(c);
    }
    println!(
        "  wrote {}/metrics.json, report.png{}",
        out.display(),
        if record { ", run.mcap" } else { "" }
    );
}

/// Each calibration's estimate against the world's truth, a line each.
fn print_calibration(c: &crate::calibration_truth::CalibrationMetrics) {
    for w in &c.wrist {
        let name = format!("calibrated wrist {} (truth)", w.arm);
        println!(
            "  {name:<32} bias {:.3} N / {:.4} N·m off, tool mass {:.2} % off, centre {:.3} mm off",
            w.bias_force_error_n,
            w.bias_moment_error_nm,
            w.tool_mass_error_rel * 100.0,
            w.tool_com_error_m * 1e3
        );
    }
    for b in &c.bases {
        let name = format!("calibrated base {} (truth)", b.arm);
        println!(
            "  {name:<32} {:.4} mm / {:.4} mrad off",
            b.position_error_m * 1e3,
            b.rotation_error_rad * 1e3
        );
    }
    if let Some(p) = &c.payload {
        println!(
            "  {:<32} mass {:.2} % off, centre {:.2} mm off, principal inertias {:.1} % off",
            "calibrated payload (truth)",
            p.mass_error_rel * 100.0,
            p.com_error_m * 1e3,
            p.inertia_error_rel * 100.0
        );
    }
}

/// The world's closest approach of any checked pair and its collisions, in words.
pub fn closest_approach(m: &Metrics) -> String {
    m.clearance.as_ref().map_or("—".into(), |c| {
        format!(
            "{:.1} mm ({} — {}) at {:.2} s, {} collisions",
            c.min_clearance_m * 1e3,
            c.min_pair[0],
            c.min_pair[1],
            c.min_at_s,
            c.collisions
        )
    })
}
