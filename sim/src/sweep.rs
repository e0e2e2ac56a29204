//! `sim sweep FILE --delay 0,1,2,5,10 --loss 0,1,5,20 [--jitter MS]`: the robustness
//! map. Every (one-way delay, loss) cell of the grid is run in simulated time through
//! the simulated network, with and without latency compensation, on both cores; the
//! results go to `sweep.csv`, `sweep.md` (tables, and the delay margins that
//! phase-margin reasoning predicts for the scenario's internal-force gains) and
//! `sweep.png` (heat maps, unstable cells marked).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use plotters::prelude::*;

use crate::scenario::{LinkToml, Scenario};
use crate::{Metrics, NoObserver};

/// A run counts as unstable when it diverged, or its internal-force RMS error exceeds
/// this (N), or its absolute position RMS error exceeds [`UNSTABLE_POSITION_M`].
pub const UNSTABLE_FORCE_N: f64 = 5.0;
/// See [`UNSTABLE_FORCE_N`], m.
pub const UNSTABLE_POSITION_M: f64 = 0.01;

/// One cell of the map.
#[derive(Debug, Clone)]
pub struct Cell {
    /// One-way delay, ms.
    pub delay_ms: f64,
    /// Loss, %.
    pub loss_pct: f64,
    /// Latency compensation on.
    pub compensation: bool,
    /// The metrics, or why the run stopped.
    pub result: Result<Metrics, crate::RunError>,
}

impl Cell {
    /// Whether the run stayed stable (see [`UNSTABLE_FORCE_N`]); a service run also
    /// needs every task done and its object left at rest (an aborted task carried
    /// nothing to measure).
    pub fn stable(&self) -> bool {
        matches!(&self.result, Ok(m) if m.internal_force_rms_n < UNSTABLE_FORCE_N
            && m.absolute_position_rms_m < UNSTABLE_POSITION_M
            && m.tasks.iter().all(crate::metrics::TaskMetrics::succeeded))
    }
}

/// The grid of a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// One-way delays, ms (both directions).
    pub delays_ms: Vec<f64>,
    /// Loss probabilities, % (both directions).
    pub losses_pct: Vec<f64>,
    /// Jitter, ms (both directions).
    pub jitter_ms: f64,
    /// Worker threads.
    pub threads: usize,
}

/// `f` of every job on `threads` worker threads (at least one), results in the jobs'
/// order: the sweep's grid and the benches' tables of runs.
pub fn map_parallel<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    f: impl Fn(&J) -> R + Sync,
) -> Vec<R> {
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(j) else {
                        break;
                    };
                    let r = f(job);
                    results.lock().expect("no worker panicked")[j] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no worker panicked")
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

/// Runs every cell; results in grid order (delay, loss, compensation off/on).
pub fn run_grid(scenario: &Scenario, o: &SweepOptions) -> Vec<Cell> {
    let mut jobs = Vec::new();
    for &d in &o.delays_ms {
        for &l in &o.losses_pct {
            for comp in [false, true] {
                jobs.push((d, l, comp));
            }
        }
    }
    map_parallel(&jobs, o.threads, |&(d, l, comp)| {
        let mut sc = scenario.clone();
        let link = LinkToml {
            delay: d * 1e-3,
            jitter: o.jitter_ms * 1e-3,
            loss: l * 1e-2,
            ..LinkToml::default()
        };
        sc.network.up = link;
        sc.network.down = link;
        sc.network.compensation = comp;
        // The map measures the control loop's own margins: a trip would stop an
        // unstable run before it showed.
        sc.trip.enabled = false;
        let result = crate::run(&sc, &mut NoObserver).map(|(_, m)| m);
        Cell {
            delay_ms: d,
            loss_pct: l,
            compensation: comp,
            result,
        }
    })
}

pub use coordinator::delay_margin;

/// A mapped quantity: its name and how to read it from a run's metrics.
type Mapped = (&'static str, fn(&Metrics) -> f64);

/// What the map shows.
const METRICS: [Mapped; 2] = [
    ("absolute position RMS, mm", |m| {
        m.absolute_position_rms_m * 1e3
    }),
    ("internal force RMS, N", |m| m.internal_force_rms_n),
];

fn fmt_cell(c: &Cell, f: impl Fn(&Metrics) -> f64) -> String {
    match &c.result {
        Ok(m) if c.stable() => format!("{:.3}", f(m)),
        Ok(m) => format!("{:.3} ×", f(m)),
        Err(_) => "×".into(),
    }
}

/// Writes `sweep.csv`, `sweep.md`, `sweep.png` to `out`.
pub fn write(
    out: &Path,
    scenario: &Scenario,
    o: &SweepOptions,
    cells: &[Cell],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut csv = String::from(
        "delay_ms,loss_pct,jitter_ms,compensation,stable,absolute_position_rms_mm,internal_force_rms_n,internal_force_max_n,error\n",
    );
    for c in cells {
        let (p, f, fm, e) = match &c.result {
            Ok(m) => (
                m.absolute_position_rms_m * 1e3,
                m.internal_force_rms_n,
                m.internal_force_max_n,
                String::new(),
            ),
            Err(e) => (
                f64::NAN,
                f64::NAN,
                f64::NAN,
                e.to_string().replace(',', ";"),
            ),
        };
        writeln!(
            csv,
            "{},{},{},{},{},{p},{f},{fm},{e}",
            c.delay_ms,
            c.loss_pct,
            o.jitter_ms,
            c.compensation,
            c.stable()
        )?;
    }
    std::fs::write(out.join("sweep.csv"), csv)?;
    std::fs::write(out.join("sweep.md"), markdown(scenario, o, cells))?;
    heat_maps(&out.join("sweep.png"), scenario, o, cells)?;
    Ok(())
}

fn markdown(scenario: &Scenario, o: &SweepOptions, cells: &[Cell]) -> String {
    let mut s = format!(
        "# Robustness map: {}\n\nOne-way delay and loss on every link, both directions, jitter {} ms; \
         errors after the settle time. `×`: unstable (diverged, or internal-force RMS > {} N, or \
         position RMS > {} mm). Each cell: without / with latency compensation.\n",
        scenario.name,
        o.jitter_ms,
        UNSTABLE_FORCE_N,
        UNSTABLE_POSITION_M * 1e3
    );
    for (title, f) in METRICS {
        let _ = write!(s, "\n## {title}\n\n| delay \\ loss |");
        for l in &o.losses_pct {
            let _ = write!(s, " {l} % |");
        }
        s.push_str("\n|---|");
        for _ in &o.losses_pct {
            s.push_str("---|");
        }
        s.push('\n');
        for d in &o.delays_ms {
            let _ = write!(s, "| {d} ms |");
            for l in &o.losses_pct {
                let pick = |comp: bool| {
                    cells
                        .iter()
                        .find(|c| c.delay_ms == *d && c.loss_pct == *l && c.compensation == comp)
                        .map_or("—".to_string(), |c| fmt_cell(c, f))
                };
                let _ = write!(s, " {} / {} |", pick(false), pick(true));
            }
            s.push('\n');
        }
    }
    let stiffness = loop_stiffness(scenario);
    let g = &scenario.controller.gains;
    let _ = write!(
        s,
        "\n## Predicted delay margins of the internal-force loop\n\n\
         Per axis, L(s) = (D s + k) e^(−sτ) / (M s²) with k the stiffness the loop sees \
         (`coordinator::internal_stiffness`: two arms, half the grasp stiffness along their line, \
         the two springs of a pair in series); the loop loses stability when its total delay \
         (both links plus about one control period of sampling and hold) reaches PM / ω_c.\n\n\
         | axis | M | D | k | ω_c | phase margin | delay margin |\n|---|---|---|---|---|---|---|\n"
    );
    for (i, axis) in ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z"]
        .iter()
        .enumerate()
    {
        let k = stiffness[i];
        let (w, pm, tau) = delay_margin(g.m[i], g.d[i], k);
        let _ = writeln!(
            s,
            "| {axis} | {} | {} | {k:.0} | {w:.0} rad/s | {:.1}° | {:.2} ms |",
            g.m[i],
            g.d[i],
            pm.to_degrees(),
            tau * 1e3
        );
    }
    s
}

/// The smallest and largest positive value of `f` over the stable cells (at least a
/// decade apart: the colour scale is logarithmic).
fn value_range(cells: &[Cell], f: fn(&Metrics) -> f64) -> (f64, f64) {
    let values: Vec<f64> = cells
        .iter()
        .filter_map(|c| c.result.as_ref().ok().filter(|_| c.stable()).map(f))
        .filter(|v| *v > 0.0)
        .collect();
    let lo = values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .max(1e-6);
    let hi = values.iter().copied().fold(0.0, f64::max).max(lo * 10.0);
    (lo, hi)
}

/// A cell's colour and label: blue (small) to red (large) on a log scale between
/// `lo` and `hi`, grey for an unstable cell.
fn cell_colour(c: &Cell, f: fn(&Metrics) -> f64, (lo, hi): (f64, f64)) -> (HSLColor, String) {
    match &c.result {
        Ok(m) if c.stable() => {
            let v = f(m).max(lo);
            let h = ((v / lo).ln() / (hi / lo).ln()).clamp(0.0, 1.0);
            (
                HSLColor(0.66 * (1.0 - h), 0.75, 0.55),
                format!("{:.3}", f(m)),
            )
        }
        _ => (HSLColor(0.0, 0.0, 0.25), "× unstable".to_string()),
    }
}

/// The robustness map at `path`: per metric and compensation on or off, a panel of
/// delay × loss cells coloured by the metric.
fn heat_maps(
    path: &Path,
    scenario: &Scenario,
    o: &SweepOptions,
    cells: &[Cell],
) -> anyhow::Result<()> {
    crate::report::register_font()?;
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("coop — robustness map, {}", scenario.name),
        ("sans-serif", 24),
    )?;
    let panels = root.split_evenly((2, 2));
    for (p, panel) in panels.iter().enumerate() {
        let (name, f) = METRICS[p / 2];
        let comp = p % 2 == 1;
        let (lo, hi) = value_range(cells, f);
        let (nx, ny) = (o.losses_pct.len(), o.delays_ms.len());
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{name}, compensation {}", if comp { "on" } else { "off" }),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
        // Each cell names its own delay and loss; the axes only say which is which.
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc("loss →")
            .y_desc("one-way delay →")
            .draw()?;
        for (yi, d) in o.delays_ms.iter().enumerate() {
            for (xi, l) in o.losses_pct.iter().enumerate() {
                let Some(c) = cells
                    .iter()
                    .find(|c| c.delay_ms == *d && c.loss_pct == *l && c.compensation == comp)
                else {
                    continue;
                };
                let (x, y) = (xi as f64, yi as f64);
                let (color, label) = cell_colour(c, f, (lo, hi));
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.02, y + 0.02), (x + 0.98, y + 0.98)],
                    color.filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("{d} ms, {l} %"),
                    (x + 0.1, y + 0.85),
                    ("sans-serif", 13).into_font().color(&WHITE),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    label,
                    (x + 0.1, y + 0.5),
                    ("sans-serif", 17).into_font().color(&WHITE),
                )))?;
            }
        }
    }
    root.present()?;
    Ok(())
}

/// Default output folder of a sweep.
pub fn default_out(scenario: &Scenario) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-sweep", scenario.name))
}

/// The stiffness the scenario's internal-force loop sees per axis, as the schedule
/// computes it (half the grasp stiffness where the geometry cannot be built).
fn loop_stiffness(scenario: &Scenario) -> nalgebra::Vector6<f64> {
    let c = scenario.coordinator_config();
    let half = nalgebra::Vector6::from_column_slice(&scenario.grasp_stiffness) / 2.0;
    match coordinator::Controller::new(c.controller.clone(), c.grasp_offsets.clone()) {
        Ok(controller) => {
            let mut grasp = controller.state().grasp().clone();
            coordinator::internal_stiffness(&mut grasp, &c.grasp_offsets, &scenario.grasp_stiffness)
        }
        Err(_) => half,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_margin_of_a_known_loop() {
        // M = 1, D = 0, k = 1: ω_c = 1, no phase margin, no delay margin.
        let (w, pm, tau) = delay_margin(1.0, 0.0, 1.0);
        assert!((w - 1.0).abs() < 1e-12 && pm.abs() < 1e-12 && tau.abs() < 1e-12);
        // The margin is where |L| = 1 and the phase is −180°: check on the loop itself.
        let (m, d, k) = (2.0, 443.0, 5.0e4);
        let (w, pm, tau) = delay_margin(m, d, k);
        let mag = (d * d * w * w + k * k).sqrt() / (m * w * w);
        assert!((mag - 1.0).abs() < 1e-9);
        // Phase at ω_c with the marginal delay: −180° exactly.
        let phase = (d * w / k).atan() - std::f64::consts::PI - w * tau;
        assert!((phase + std::f64::consts::PI).abs() < 1e-12 && pm > 1.0);
        assert!(
            (w - 244.0).abs() < 1.0 && (tau * 1e3 - 4.66).abs() < 0.05,
            "{w} {tau}"
        );
    }
}
