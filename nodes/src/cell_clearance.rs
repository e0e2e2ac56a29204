//! `coop cell clearance FILE`: every pair of the cell's collision model at the start
//! pose — its distance, its class, whether it is checked now and why not — closest
//! first, with how each arm's shapes were made and the margins (`docs/safety.md`).

use std::fmt::Write;

use coop_collision::arm::ShapeSource;
use coop_collision::{BodyKind, Limits, Rule};
use coop_scenario::Scenario;

/// The table, as `coop cell clearance` prints it.
pub fn clearance_table(s: &Scenario) -> Result<String, coop_scenario::ScenarioError> {
    let model = s.collision_model()?;
    let mut poses = model.poses();
    model.place(&mut poses, |i| &s.arms[i].q_start, Some(&s.object_pose));
    let contacts = s.start_contacts();
    let bodies = model.bodies();
    let mut out = String::new();
    let checked = model
        .pairs()
        .iter()
        .filter(|p| contacts.checks(p.rule))
        .count();
    let _ = writeln!(
        out,
        "{}: {} bodies, {} pairs ({checked} checked now, {} ignored), at the start pose",
        s.name,
        bodies.len(),
        model.pairs().len(),
        model.pairs().len() - checked
    );
    for (i, arm) in model.arms().iter().enumerate() {
        let how = match &arm.source {
            ShapeSource::Primitives { hulls: 0 } => "its URDF's collision primitives".to_string(),
            ShapeSource::Primitives { hulls } => {
                format!("its URDF's collision primitives, {hulls} meshes as their convex hulls")
            }
            ShapeSource::JointCapsules {
                radius, meshes: 0, ..
            } => {
                format!(
                    "capsules of {:.0} mm radius between its joints (its model has no collision primitives)",
                    radius * 1e3
                )
            }
            ShapeSource::JointCapsules {
                radius,
                meshes,
                why,
            } => format!(
                "capsules of {:.0} mm radius between its joints ({meshes} collision meshes could not be read; the first: {})",
                radius * 1e3,
                why.as_deref().unwrap_or("?")
            ),
        };
        let _ = writeln!(out, "arm {i} ({}): {how}", s.arms[i].name);
    }
    let limits = s.clearance_limits.unwrap_or_default();
    let _ = writeln!(
        out,
        "{}",
        limits_line(&limits, s.clearance_limits.is_some())
    );
    let _ = writeln!(
        out,
        "contacts now: gripping {}, resting {}",
        yes_no(contacts.gripping),
        yes_no(contacts.resting)
    );
    let mut rows: Vec<_> = model
        .pairs()
        .iter()
        .map(|p| (model.body_distance(&poses, p.a, p.b, f64::INFINITY), p))
        .collect();
    rows.sort_by(|(x, _), (y, _)| x.distance.total_cmp(&y.distance));
    let _ = writeln!(
        out,
        "\n{:>11}  {:<11}  {:<24}  pair",
        "distance", "class", "rule"
    );
    for (c, p) in rows {
        let rule = match p.rule {
            Rule::Checked => "checked".to_string(),
            Rule::Allowed => allowed_why(&bodies[p.a].kind, &bodies[p.b].kind).to_string(),
            Rule::UnlessGripping => format!("unless gripping{}", now(!contacts.gripping)),
            Rule::UnlessResting => format!("unless resting{}", now(!contacts.resting)),
        };
        let mark = if contacts.checks(p.rule) && c.distance < limits.margin(p.class) {
            "  ← within the margin"
        } else {
            ""
        };
        let _ = writeln!(
            out,
            "{:>8.1} mm  {:<11}  {:<24}  {} — {}{mark}",
            c.distance * 1e3,
            p.class.name(),
            rule,
            bodies[p.a].name,
            bodies[p.b].name
        );
    }
    Ok(out)
}

fn limits_line(l: &Limits, enabled: bool) -> String {
    if !enabled {
        return "clearance checks are off ([clearance] enabled = false)".into();
    }
    let m = |i: usize| l.margins[i] * 1e3;
    format!(
        "margins: self {:.0} mm, arms {:.0} mm, environment {:.0} mm, object {:.0} mm; the monitor slows below {:.0} mm ({:.0} mm for one arm's own bodies) and stops below {:.0} mm",
        m(0),
        m(1),
        m(2),
        m(3),
        l.slow_distance[1] * 1e3,
        l.slow_distance[0] * 1e3,
        l.stop_distance * 1e3
    )
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn now(checked: bool) -> &'static str {
    if checked {
        " (checked now)"
    } else {
        " (ignored now)"
    }
}

/// Why an allowed pair is: a joint joins them, or the scenario says so.
fn allowed_why(a: &BodyKind, b: &BodyKind) -> &'static str {
    match (a, b) {
        (BodyKind::Link { arm: x, .. }, BodyKind::Link { arm: y, .. }) if x == y => {
            match coop_collision::acm::default_rule(a, b) {
                Rule::Allowed => "allowed (≤ 2 joints)",
                _ => "allowed (scenario)",
            }
        }
        _ => "allowed (scenario)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_every_pair_closest_first_and_says_why_one_is_ignored() {
        let s = Scenario::load(coop_testkit::paths::scenario("two-arm-pick-place")).unwrap();
        let t = clearance_table(&s).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        assert!(
            lines[0].starts_with("two-arm-pick-place: 16 bodies, 120 pairs"),
            "{t}"
        );
        assert!(
            lines[1].starts_with("arm 0 (left): its URDF's collision primitives"),
            "{t}"
        );
        assert!(t.contains("contacts now: gripping no, resting yes"), "{t}");
        // One row per pair, their distances in increasing order.
        let rows: Vec<&str> = lines
            .iter()
            .copied()
            .filter(|l| l.contains(" mm  "))
            .collect();
        assert_eq!(rows.len(), 120, "{t}");
        let d: Vec<f64> = rows
            .iter()
            .map(|r| r.split_whitespace().next().unwrap().parse().unwrap())
            .collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]), "{d:?}");
        // The box on its table: ignored while it rests; a joint's two bodies: never.
        let row = |pair: &str| rows.iter().find(|r| r.ends_with(pair)).copied().unwrap();
        assert!(
            row("table — object").contains("unless resting (ignored now)"),
            "{t}"
        );
        assert!(
            row("arm 0 base_link — arm 0 shoulder_link").contains("allowed (≤ 2 joints)"),
            "{t}"
        );
        assert!(row("arm 0 wrist_3_link — table").contains("checked"), "{t}");
        assert!(
            t.contains("margins: self 20 mm, arms 20 mm, environment 20 mm, object 10 mm"),
            "{t}"
        );
    }
}
