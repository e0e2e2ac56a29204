//! `report.png`: the plots a person looks at after a run — absolute position and
//! orientation error, internal force and moment against desired, torques against
//! their limits.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, bail};
use plotters::prelude::*;

use crate::metrics::Sample;
use crate::scenario::Scenario;

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers DejaVu Sans as plotters' sans-serif (once per process).
pub(crate) fn register_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        FONT_PATHS.iter().any(|p| match std::fs::read(p) {
            // plotters keeps fonts for the life of the process.
            Ok(bytes) => plotters::style::register_font(
                "sans-serif",
                FontStyle::Normal,
                Box::leak(bytes.into_boxed_slice()),
            )
            .is_ok(),
            Err(_) => false,
        })
    });
    if ok {
        Ok(())
    } else {
        bail!("no DejaVuSans.ttf found (install fonts-dejavu-core); looked in {FONT_PATHS:?}")
    }
}

type Series<'a> = (String, Vec<(f64, f64)>, RGBColor, bool);

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    unit: &str,
    t_end: f64,
    series: &[Series<'_>],
) -> anyhow::Result<()> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts, _, _) in series {
        for &(_, y) in pts {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(unit)
        .label_style(("sans-serif", 13))
        .draw()?;
    for (name, pts, color, dashed) in series {
        let style = color.stroke_width(if *dashed { 1 } else { 2 });
        let drawn = chart.draw_series(LineSeries::new(pts.iter().copied(), style))?;
        let c = *color;
        drawn
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

const AXES: [&str; 3] = ["x", "y", "z"];
const COLORS: [RGBColor; 6] = [
    RGBColor(220, 50, 47),
    RGBColor(38, 139, 210),
    RGBColor(133, 153, 0),
    RGBColor(211, 54, 130),
    RGBColor(42, 161, 152),
    RGBColor(181, 137, 0),
];

/// Draws the report of a run from its trace.
pub fn write_png(path: &Path, scenario: &Scenario, trace: &[Sample]) -> anyhow::Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, (1400, 1800)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("coop — {}", scenario.name), ("sans-serif", 26))?;
    let areas = root.split_evenly((5, 1));
    let t_end = trace.last().map_or(1.0, |s| s.t).max(1e-3);
    let line = |f: &dyn Fn(&Sample) -> f64| trace.iter().map(|s| (s.t, f(s))).collect::<Vec<_>>();
    let mut pos = Vec::new();
    let mut ori = Vec::new();
    for c in 0..3 {
        pos.push((
            format!("p_ad − p_a, {}", AXES[c]),
            line(&|s| s.position_error[c] * 1e3),
            COLORS[c],
            false,
        ));
        pos.push((
            format!("object (truth), {}", AXES[c]),
            line(&|s| s.object_error[c] * 1e3),
            COLORS[c + 3],
            true,
        ));
        ori.push((
            format!("e_O, {}", AXES[c]),
            line(&|s| s.orientation_error[c] * 1e3),
            COLORS[c],
            false,
        ));
    }
    panel(
        &areas[0],
        "absolute position error (controlled, and object truth)",
        "mm",
        t_end,
        &pos,
    )?;
    panel(&areas[1], "absolute orientation error", "mrad", t_end, &ori)?;
    let pairs = trace.first().map_or(0, |s| s.internal.len());
    let mut force = Vec::new();
    let mut moment = Vec::new();
    for p in 0..pairs {
        for c in 0..3 {
            let color = COLORS[(p * 3 + c) % 6];
            force.push((
                format!("pair {p} f{}", AXES[c]),
                line(&|s| s.internal[p][c]),
                color,
                false,
            ));
            force.push((
                format!("pair {p} f{} desired", AXES[c]),
                line(&|s| s.internal_desired[p][c]),
                color,
                true,
            ));
            moment.push((
                format!("pair {p} m{}", AXES[c]),
                line(&|s| s.internal[p][c + 3]),
                color,
                false,
            ));
            moment.push((
                format!("pair {p} m{} desired", AXES[c]),
                line(&|s| s.internal_desired[p][c + 3]),
                color,
                true,
            ));
        }
    }
    panel(
        &areas[2],
        "internal force ᵃf_r (object frame) against desired",
        "N",
        t_end,
        &force,
    )?;
    panel(
        &areas[3],
        "internal moment ᵃm_r (object frame) against desired",
        "N·m",
        t_end,
        &moment,
    )?;
    let arms = trace.first().map_or(0, |s| s.torque_ratio.len());
    let mut torque: Vec<Series<'_>> = (0..arms)
        .map(|a| {
            (
                format!("{}: max |τ|/limit", scenario.arms[a].name),
                line(&|s| s.torque_ratio[a]),
                COLORS[a % 6],
                false,
            )
        })
        .collect();
    torque.push(("limit".into(), vec![(0.0, 1.0), (t_end, 1.0)], BLACK, true));
    panel(
        &areas[4],
        "joint torques against limits",
        "ratio",
        t_end,
        &torque,
    )?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
