//! `report.png`: the plots a person looks at after a run, over the whole run on its
//! own time with the service's phases shaded and each task's start and end marked —
//! the object's true position, absolute position and orientation error, internal
//! force and moment against desired, the tools' distance to their grasps, the
//! grippers, torques against their limits — and beside them the object's path from above and from the side,
//! reference against truth. Desired curves are dashed and darker than the measured
//! ones of the same axis, so the two never look alike.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, bail};
use plotters::prelude::*;

use coop_protocol::task::Phase;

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

/// Draws one series; `labelled`: it carries the legend entry (a series cut into runs
/// is named once).
fn draw(
    chart: &mut Chart<'_, '_>,
    (name, pts, color, style): &Series<'_>,
    labelled: bool,
) -> anyhow::Result<()> {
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
    if !labelled {
        return Ok(());
    }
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

/// The run's phases and tasks, drawn behind every time panel: each phase a band of
/// its colour, each task's start a dashed and its end a solid vertical line.
struct Timeline {
    /// (from, to, phase) spans, s.
    phases: Vec<(f64, f64, Phase)>,
    /// (start, end, id) of each task seen.
    tasks: Vec<(f64, f64, u64)>,
}

impl Timeline {
    fn of(trace: &[Sample]) -> Self {
        let mut phases: Vec<(f64, f64, Phase)> = Vec::new();
        let mut tasks: Vec<(f64, f64, u64)> = Vec::new();
        for s in trace {
            match phases.last_mut() {
                Some(last) if last.2 == s.phase => last.1 = s.t,
                _ => phases.push((s.t, s.t, s.phase)),
            }
            if let Some(id) = s.task {
                match tasks.last_mut() {
                    Some(last) if last.2 == id => last.1 = s.t,
                    _ => tasks.push((s.t, s.t, id)),
                }
            }
        }
        // Each band reaches the next one's start: no white slivers between them.
        for k in 1..phases.len() {
            phases[k - 1].1 = phases[k].0;
        }
        Self { phases, tasks }
    }

    /// Draws the bands and task lines over `times` × `(lo, hi)`; `named`: with the
    /// phases' and tasks' names (the top panel), each only where it fits before the
    /// panel's right edge.
    fn draw(
        &self,
        chart: &mut Chart<'_, '_>,
        times: (f64, f64),
        (lo, hi): (f64, f64),
        named: bool,
    ) -> anyhow::Result<()> {
        let fits = |a: f64| a <= times.1 - 0.06 * (times.1 - times.0);
        for &(a, b, phase) in &self.phases {
            if let Some(c) = phase_colour(phase) {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b, hi)],
                    c.filled(),
                )))?;
            }
        }
        let grey = RGBColor(60, 60, 60);
        for &(a, b, id) in &self.tasks {
            chart.draw_series(DashedLineSeries::new(
                [(a, lo), (a, hi)],
                6,
                4,
                grey.stroke_width(1),
            ))?;
            chart.draw_series(LineSeries::new([(b, lo), (b, hi)], grey.stroke_width(1)))?;
            if named && fits(a) {
                let label = format!("task {id}");
                chart.draw_series(std::iter::once(Text::new(
                    label,
                    (a, hi),
                    ("sans-serif", 13).into_font().color(&grey),
                )))?;
            }
        }
        if named {
            for &(a, b, phase) in &self.phases {
                if phase_colour(phase).is_some() && b > a && fits(a) {
                    let y = lo + 0.04 * (hi - lo);
                    chart.draw_series(std::iter::once(Text::new(
                        phase.name(),
                        (a, y),
                        ("sans-serif", 11).into_font().color(&RGBColor(90, 90, 90)),
                    )))?;
                }
            }
        }
        Ok(())
    }
}

/// A phase's band colour (none for idle).
fn phase_colour(p: Phase) -> Option<RGBColor> {
    match p {
        Phase::Idle => None,
        Phase::Approach => Some(RGBColor(235, 240, 250)),
        Phase::Grasp => Some(RGBColor(250, 240, 225)),
        Phase::Carry => Some(RGBColor(232, 246, 232)),
        Phase::Place => Some(RGBColor(246, 234, 246)),
        Phase::Release => Some(RGBColor(240, 240, 240)),
        Phase::Holding => Some(RGBColor(226, 242, 242)),
        Phase::Calibrate => Some(RGBColor(250, 250, 222)),
    }
}

/// `pts` cut into the runs of points inside `x` × `y` (non-finite values, outside
/// the cooperative phases, and anything beyond the panel end a run): a line never
/// leaves its chart.
fn clipped(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |&(a, b): &(f64, f64)| {
        a.is_finite() && b.is_finite() && (x.0..=x.1).contains(&a) && (y.0..=y.1).contains(&b)
    };
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for p in pts {
        if inside(p) {
            if !open {
                runs.push(Vec::new());
                open = true;
            }
            runs.last_mut().expect("just pushed").push(*p);
        } else {
            open = false;
        }
    }
    runs
}

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    (title, unit): (&str, &str),
    times: (f64, f64),
    timeline: &Timeline,
    series: &[Series<'_>],
    named: bool,
) -> anyhow::Result<()> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts, _, _) in series {
        for &(_, y) in pts.iter().filter(|(_, y)| y.is_finite()) {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    let y = (lo - pad, hi + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(MARGIN)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(times.0..times.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc("t [s] (run time)")
        .y_desc(unit)
        .label_style(("sans-serif", 13))
        .draw()?;
    timeline.draw(&mut chart, times, y, named)?;
    for (name, pts, colour, style) in series {
        for (k, run) in clipped(pts, times, y).into_iter().enumerate() {
            draw(&mut chart, &(name.clone(), run, *colour, *style), k == 0)?;
        }
    }
    legend(&mut chart)
}

/// Blank margin around every panel, px: the gutters between panels, where nothing is
/// drawn (a test checks).
pub const MARGIN: u32 = 10;
/// The report's size, px, and the width of its time panels' column.
pub const SIZE: (u32, u32) = (2100, 2400);
/// The width of the time panels' column, px.
pub const LEFT: u32 = 1400;
/// The time panels, top to bottom.
pub const PANELS: usize = 9;
/// Height of the title band above the panels, px (as plotters' `titled` leaves it).
const TITLE: u32 = 26;

const AXES: [&str; 3] = ["x", "y", "z"];
const COLORS: [RGBColor; 6] = [
    RGBColor(220, 50, 47),
    RGBColor(38, 139, 210),
    RGBColor(133, 153, 0),
    RGBColor(211, 54, 130),
    RGBColor(42, 161, 152),
    RGBColor(181, 137, 0),
];

/// The time span of a trace: its first to its last sample.
fn span(trace: &[Sample]) -> (f64, f64) {
    let a = trace.first().map_or(0.0, |s| s.t);
    let b = trace.last().map_or(1.0, |s| s.t);
    (a, if b > a { b } else { a + 1e-3 })
}

/// Draws the report of a run from its trace: the whole run on the run's time, its
/// phases shaded and its tasks marked.
pub fn write_png(path: &Path, scenario: &Scenario, trace: &[Sample]) -> anyhow::Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    let names: Vec<String> = scenario.arms.iter().map(|a| a.name.clone()).collect();
    render(&root, &scenario.name, &names, trace)?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The pixel rectangles (x range, y range) of the time panels, top to bottom.
pub type PanelRects = Vec<(std::ops::Range<i32>, std::ops::Range<i32>)>;

/// Draws the report on `root` (any bitmap: a file, or memory in tests); returns where
/// the time panels are.
pub fn render(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    arm_names: &[String],
    trace: &[Sample],
) -> anyhow::Result<PanelRects> {
    root.fill(&WHITE)?;
    let root = root.titled(&format!("coop — {title}"), ("sans-serif", TITLE))?;
    let (left, right) = root.split_horizontally(LEFT);
    let areas = left.split_evenly((PANELS, 1));
    let rects = areas.iter().map(|a| a.get_pixel_range()).collect();
    let views = right.split_evenly((2, 1));
    path_view(&views[0], "object path from above (x–y)", trace, [0, 1])?;
    path_view(&views[1], "object path from the side (x–z)", trace, [0, 2])?;
    let times = span(trace);
    let timeline = Timeline::of(trace);
    let (truth, pos, ori) = motion_series(trace);
    let draw_panel = |i: usize, label: (&str, &str), series: &[Series<'_>]| {
        panel(&areas[i], label, times, &timeline, series, i == 0)
    };
    draw_panel(
        0,
        ("object position (truth) and reference, whole run", "m"),
        &truth,
    )?;
    draw_panel(
        1,
        (
            "absolute position error (controlled, and object truth), while carried",
            "mm",
        ),
        &pos,
    )?;
    draw_panel(
        2,
        ("absolute orientation error, while carried", "mrad"),
        &ori,
    )?;
    let (force, moment) = internal_series(trace);
    draw_panel(
        3,
        ("internal force ᵃf_r (object frame) against desired", "N"),
        &force,
    )?;
    draw_panel(
        4,
        ("internal moment ᵃm_r (object frame) against desired", "N·m"),
        &moment,
    )?;
    let (gaps, grippers, torque) = arm_series(trace, arm_names, times);
    draw_panel(
        5,
        ("tools' distance to their grasp frames (truth)", "mm"),
        &gaps,
    )?;
    draw_panel(
        6,
        ("grippers: arm i at i (open) or i + 0.7 (closed)", "arm"),
        &grippers,
    )?;
    draw_panel(7, ("joint torques against limits", "ratio"), &torque)?;
    draw_panel(
        8,
        (
            "smallest clearance of any checked pair (truth, docs/safety.md)",
            "mm",
        ),
        &clearance_series(trace, times),
    )?;
    Ok(rects)
}

/// The world's smallest clearance against time, and the line of contact.
fn clearance_series<'a>(trace: &[Sample], times: (f64, f64)) -> Vec<Series<'a>> {
    vec![
        (
            "closest checked pair".into(),
            line(trace, &|s| s.clearance * 1e3),
            COLORS[4],
            Style::Measured,
        ),
        (
            "contact".into(),
            vec![(times.0, 0.0), (times.1, 0.0)],
            RGBColor(90, 90, 90),
            Style::Desired,
        ),
    ]
}

/// `f` of every sample against its time.
fn line(trace: &[Sample], f: &dyn Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    trace.iter().map(|s| (s.t, f(s))).collect()
}

/// The object's motion: its true position and the reference, the absolute position
/// error (controlled and true), the orientation error.
fn motion_series(trace: &[Sample]) -> (Vec<Series<'_>>, Vec<Series<'_>>, Vec<Series<'_>>) {
    let line = |f: &dyn Fn(&Sample) -> f64| line(trace, f);
    let mut truth = Vec::new();
    let mut pos = Vec::new();
    let mut ori = Vec::new();
    for c in 0..3 {
        truth.push((
            format!("object (truth), {}", AXES[c]),
            line(&|s| s.object[c]),
            COLORS[c],
            Style::Measured,
        ));
        truth.push((
            format!("p_ad, {}", AXES[c]),
            line(&|s| s.reference[c]),
            COLORS[c],
            Style::Desired,
        ));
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
    (truth, pos, ori)
}

/// Every pair's internal force and moment against their desired values.
fn internal_series(trace: &[Sample]) -> (Vec<Series<'_>>, Vec<Series<'_>>) {
    let line = |f: &dyn Fn(&Sample) -> f64| line(trace, f);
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
    (force, moment)
}

/// Per arm: its tool's distance to its grasp frame, its gripper, its torques against
/// their limits (over `times`).
#[allow(clippy::type_complexity)]
fn arm_series<'a>(
    trace: &[Sample],
    arm_names: &[String],
    times: (f64, f64),
) -> (Vec<Series<'a>>, Vec<Series<'a>>, Vec<Series<'a>>) {
    let line = |f: &dyn Fn(&Sample) -> f64| line(trace, f);
    let arms = trace.first().map_or(0, |s| s.torque_ratio.len());
    let name = |a: usize| arm_names.get(a).cloned().unwrap_or(format!("arm {a}"));
    let gaps: Vec<Series<'_>> = (0..arms)
        .map(|a| {
            (
                format!("{}: tool to grasp frame", name(a)),
                line(&|s| s.grasp_gap.get(a).map_or(f64::NAN, |g| g * 1e3)),
                COLORS[a % 6],
                Style::Measured,
            )
        })
        .collect();
    let grippers: Vec<Series<'_>> = (0..arms)
        .map(|a| {
            let closed = |s: &Sample| s.gripper_closed.get(a).copied().unwrap_or(false);
            (
                format!("{} (raised: closed)", name(a)),
                line(&|s| a as f64 + if closed(s) { 0.7 } else { 0.0 }),
                COLORS[a % 6],
                Style::Measured,
            )
        })
        .collect();
    let mut torque: Vec<Series<'_>> = (0..arms)
        .map(|a| {
            (
                format!("{}: max |τ|/limit", name(a)),
                line(&|s| s.torque_ratio[a]),
                COLORS[a % 6],
                Style::Measured,
            )
        })
        .collect();
    torque.push((
        "limit".into(),
        vec![(times.0, 1.0), (times.1, 1.0)],
        RGBColor(90, 90, 90),
        Style::Desired,
    ));
    (gaps, grippers, torque)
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
    let range = |k: usize| (axis(k).start, axis(k).end);
    for (name, pts, colour, style) in [
        (
            "reference p_ad",
            reference,
            RGBColor(40, 170, 70),
            Style::Desired,
        ),
        (
            "object (truth)",
            object,
            RGBColor(220, 50, 47),
            Style::Measured,
        ),
    ] {
        for (k, run) in clipped(&pts, range(0), range(1)).into_iter().enumerate() {
            draw(&mut chart, &(name.into(), run, colour, style), k == 0)?;
        }
    }
    legend(&mut chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two tasks of a service run: approach, carry, place, release, with NaN errors
    /// outside the carry and a burst far beyond the others in one panel.
    fn two_tasks() -> Vec<Sample> {
        let mut trace = Vec::new();
        for k in 0..4000 {
            let t = k as f64 * 0.0025;
            let (task, local) = if t < 5.0 {
                (Some(1), t)
            } else {
                (Some(2), t - 5.0)
            };
            let phase = match local {
                l if l < 1.0 => Phase::Approach,
                l if l < 3.0 => Phase::Carry,
                l if l < 4.0 => Phase::Place,
                l if l < 4.6 => Phase::Release,
                _ => Phase::Idle,
            };
            let carried = phase == Phase::Carry;
            let e = if carried {
                1e-3 * (t * 3.0).sin()
            } else {
                f64::NAN
            };
            // One cycle of a huge orientation error: its panel's range takes it in.
            let burst = if k == 900 { 5.0 } else { e };
            trace.push(Sample {
                t,
                phase,
                task: task.filter(|_| phase != Phase::Idle),
                carried,
                grasp_gap: vec![0.1 * (1.0 - local / 5.0); 2],
                gripper_closed: vec![(1.0..4.0).contains(&local); 2],
                position_error: [e; 3],
                orientation_error: [burst, e, e],
                object_error: [e; 3],
                reference: if carried {
                    [0.3 + 0.01 * local, 0.0, 0.4]
                } else {
                    [f64::NAN; 3]
                },
                object: [0.3 + 0.01 * local, 0.0, 0.35 + 0.01 * local.min(2.0)],
                internal: vec![[if carried { 20.0 } else { f64::NAN }; 6]],
                internal_desired: vec![[if carried { 20.0 } else { f64::NAN }; 6]],
                torque_ratio: vec![0.3, 0.4],
                clearance: 0.1 - 0.01 * local,
            });
        }
        trace
    }

    #[test]
    fn the_trace_spans_both_tasks_and_nothing_is_drawn_in_the_gutters() {
        if let Err(e) = register_font() {
            let test = "report::the_trace_spans_both_tasks_and_nothing_is_drawn_in_the_gutters";
            coop_testkit::gate::skip(test, "the whole test", &e.to_string());
            return;
        }
        let trace = two_tasks();
        assert!(trace.windows(2).all(|w| w[1].t > w[0].t));
        let timeline = Timeline::of(&trace);
        let ids: Vec<u64> = timeline.tasks.iter().map(|t| t.2).collect();
        assert_eq!(ids, [1, 2]);
        assert!(
            timeline.tasks[0].1 < timeline.tasks[1].0,
            "{:?}",
            timeline.tasks
        );
        let (w, h) = SIZE;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let rects = {
            let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
            let rects = render(&root, "test", &["a".into(), "b".into()], &trace).unwrap();
            root.present().unwrap();
            rects
        };
        assert_eq!(rects.len(), PANELS);
        let white = |x: i32, y: i32| {
            let i = ((y as u32 * w + x as u32) * 3) as usize;
            buf[i..i + 3] == [255, 255, 255]
        };
        let m = MARGIN as i32;
        // Between two time panels: the lower margin of one and the upper of the next.
        for pair in rects.windows(2) {
            let seam = pair[0].1.end;
            for y in seam - m + 1..seam + m - 1 {
                for x in pair[0].0.clone() {
                    assert!(white(x, y), "drawn at ({x}, {y}), between two panels");
                }
            }
        }
        // Between the time panels and the path views, below the title.
        let top = rects[0].1.start;
        let bottom = rects[PANELS - 1].1.end;
        for x in LEFT as i32 - m + 1..LEFT as i32 + m - 1 {
            for y in top..bottom {
                assert!(white(x, y), "drawn at ({x}, {y}), between the columns");
            }
        }
        // Something was drawn inside each panel (the test can fail the other way).
        for (xs, ys) in &rects {
            let inked = ys.clone().any(|y| xs.clone().any(|x| !white(x, y)));
            assert!(inked, "an empty panel at {xs:?} × {ys:?}");
        }
    }

    #[test]
    fn clipping_cuts_lines_at_gaps_and_at_the_panel_edge() {
        let pts = [
            (0.0, 0.0),
            (1.0, f64::NAN),
            (2.0, 1.0),
            (3.0, 1.5),
            (4.0, 9.0),
            (5.0, 1.0),
        ];
        let runs = clipped(&pts, (0.0, 5.0), (-1.0, 2.0));
        assert_eq!(
            runs,
            vec![
                vec![(0.0, 0.0)],
                vec![(2.0, 1.0), (3.0, 1.5)],
                vec![(5.0, 1.0)]
            ]
        );
    }
}
