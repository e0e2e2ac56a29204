//! `report.png`: the plots a person looks at after a run — absolute position and
//! orientation error, internal force and moment against desired, torques against
//! their limits — and beside them the object's path from above and from the side,
//! reference against truth. Desired curves are dashed and darker than the measured
//! ones of the same axis, so the two never look alike.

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

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Style {
    /// Measured: solid, the axis's colour.
    Measured,
    /// Desired or reference: dashed, a darker shade of the axis's colour.
    Desired,
    /// A second measurement (the object's truth): dotted.
    Truth,
}

/// A panel's chart: time or a world axis against a value.
type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The chart's legend, in one style for every panel.
fn legend<'a>(chart: &mut Chart<'a, 'a>) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

type Series<'a> = (String, Vec<(f64, f64)>, RGBColor, Style);

fn darker(c: RGBColor) -> RGBColor {
    RGBColor(
        (c.0 as f64 * 0.45) as u8,
        (c.1 as f64 * 0.45) as u8,
        (c.2 as f64 * 0.45) as u8,
    )
}

fn draw(chart: &mut Chart<'_, '_>, (name, pts, color, style): &Series<'_>) -> anyhow::Result<()> {
    let (c, shape) = match style {
        Style::Measured => (*color, color.stroke_width(2)),
        Style::Desired => (darker(*color), darker(*color).stroke_width(2)),
        Style::Truth => (*color, color.stroke_width(1)),
    };
    let drawn = match style {
        Style::Measured => chart.draw_series(LineSeries::new(pts.iter().copied(), shape))?,
        Style::Desired => {
            chart.draw_series(DashedLineSeries::new(pts.iter().copied(), 8, 5, shape))?
        }
        Style::Truth => {
            chart.draw_series(DashedLineSeries::new(pts.iter().copied(), 2, 3, shape))?
        }
    };
    let dashed = *style != Style::Measured;
    drawn.label(name.as_str()).legend(move |(x, y)| {
        let s = c.stroke_width(2);
        if dashed {
            PathElement::new(vec![(x, y), (x + 6, y)], s)
        } else {
            PathElement::new(vec![(x, y), (x + 18, y)], s)
        }
    });
    Ok(())
}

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
    for s in series {
        draw(&mut chart, s)?;
    }
    legend(&mut chart)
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
    let root = BitMapBackend::new(path, (2100, 1800)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("coop — {}", scenario.name), ("sans-serif", 26))?;
    let (left, right) = root.split_horizontally(1400);
    let areas = left.split_evenly((5, 1));
    let views = right.split_evenly((2, 1));
    path_view(&views[0], "object path from above (x–y)", trace, [0, 1])?;
    path_view(&views[1], "object path from the side (x–z)", trace, [0, 2])?;
    let t_end = trace.last().map_or(1.0, |s| s.t).max(1e-3);
    let line = |f: &dyn Fn(&Sample) -> f64| trace.iter().map(|s| (s.t, f(s))).collect::<Vec<_>>();
    let mut pos = Vec::new();
    let mut ori = Vec::new();
    for c in 0..3 {
        pos.push((
            format!("p_ad − p_a, {}", AXES[c]),
            line(&|s| s.position_error[c] * 1e3),
            COLORS[c],
            Style::Measured,
        ));
        pos.push((
            format!("object (truth), {}", AXES[c]),
            line(&|s| s.object_error[c] * 1e3),
            COLORS[c + 3],
            Style::Truth,
        ));
        ori.push((
            format!("e_O, {}", AXES[c]),
            line(&|s| s.orientation_error[c] * 1e3),
            COLORS[c],
            Style::Measured,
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
                Style::Measured,
            ));
            force.push((
                format!("pair {p} f{} desired", AXES[c]),
                line(&|s| s.internal_desired[p][c]),
                color,
                Style::Desired,
            ));
            moment.push((
                format!("pair {p} m{}", AXES[c]),
                line(&|s| s.internal[p][c + 3]),
                color,
                Style::Measured,
            ));
            moment.push((
                format!("pair {p} m{} desired", AXES[c]),
                line(&|s| s.internal_desired[p][c + 3]),
                color,
                Style::Desired,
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
                Style::Measured,
            )
        })
        .collect();
    torque.push((
        "limit".into(),
        vec![(0.0, 1.0), (t_end, 1.0)],
        RGBColor(90, 90, 90),
        Style::Desired,
    ));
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

/// The object's reference path (dashed green) and true path (red) projected on the
/// world axes `[a, b]`, on equal scales.
fn path_view(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    trace: &[Sample],
    [a, b]: [usize; 2],
) -> anyhow::Result<()> {
    let reference: Vec<(f64, f64)> = trace
        .iter()
        .map(|s| (s.reference[a], s.reference[b]))
        .collect();
    let object: Vec<(f64, f64)> = trace.iter().map(|s| (s.object[a], s.object[b])).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &(x, y) in reference.iter().chain(&object) {
        for (k, v) in [x, y].into_iter().enumerate() {
            if v.is_finite() {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
    }
    if !lo[0].is_finite() {
        (lo, hi) = ([-0.5; 2], [0.5; 2]);
    }
    // Equal scales: both axes span the larger extent (the panels are near square).
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.02) * 1.15;
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let axis = |k: usize| (mid[k] - span / 2.0)..(mid[k] + span / 2.0);
    const NAMES: [&str; 3] = ["x [m]", "y [m]", "z [m]"];
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(axis(0), axis(1))?;
    chart
        .configure_mesh()
        .x_desc(NAMES[a])
        .y_desc(NAMES[b])
        .label_style(("sans-serif", 13))
        .draw()?;
    draw(
        &mut chart,
        &(
            "reference p_ad".into(),
            reference,
            RGBColor(40, 170, 70),
            Style::Desired,
        ),
    )?;
    draw(
        &mut chart,
        &(
            "object (truth)".into(),
            object,
            RGBColor(220, 50, 47),
            Style::Measured,
        ),
    )?;
    legend(&mut chart)
}
