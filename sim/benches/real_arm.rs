//! Real arms against the model: every imperfection of `two-arm-real` alone and all
//! together, with no remedy, each remedy alone and all of them; then today's
//! `two-arm-model-error` with and without the remedies, and a few sensitivities.
//! Prints the tables of docs/control.md ("Real arms"). Simulated time, deterministic:
//! `cargo bench -p sim --bench real_arm`.

use sim::Scenario;
use sim::real_arm::{Imperfection, Remedy, variant};

/// One run's numbers: absolute position RMS (mm), orientation RMS (mrad), true and
/// measured internal force RMS (N), or why the task did not carry.
enum Outcome {
    Carried {
        position_mm: f64,
        orientation_mrad: f64,
        force_true_n: f64,
        force_measured_n: f64,
        placed_mm: Option<f64>,
    },
    Failed(String),
}

fn run(s: &Scenario) -> Outcome {
    match sim::run(s, &mut sim::NoObserver) {
        Err(e) => Outcome::Failed(format!("error: {e}")),
        Ok((_, m)) => {
            if let Some(trip) = &m.trip {
                return Outcome::Failed(format!("tripped ({trip})"));
            }
            let done = m
                .tasks
                .iter()
                .all(|t| t.outcome == coop_protocol::task::TaskOutcome::Done);
            if !done || m.cycles == 0 {
                // The phase that failed ("approach"), or the check.
                let short = m
                    .tasks
                    .iter()
                    .find_map(|t| t.reason.as_ref())
                    .map_or("no carry".into(), |r| {
                        r.phase.map_or(r.check.clone(), |p| p.name().to_string())
                    });
                return Outcome::Failed(short);
            }
            Outcome::Carried {
                position_mm: m.absolute_position_rms_m * 1e3,
                orientation_mrad: m.absolute_orientation_rms_rad * 1e3,
                force_true_n: m.internal_force_true_rms_n.unwrap_or(f64::NAN),
                force_measured_n: m.internal_force_rms_n,
                placed_mm: m
                    .tasks
                    .iter()
                    .find_map(|t| t.place_position_error_m)
                    .map(|e| e * 1e3),
            }
        }
    }
}

/// Runs every scenario on two threads, in order.
fn run_all(scenarios: Vec<Scenario>) -> Vec<Outcome> {
    sim::sweep::map_parallel(&scenarios, 2, run)
}

fn cell(o: &Outcome, pick: fn(&Outcome) -> Option<String>) -> String {
    match o {
        Outcome::Failed(why) => format!("× {why}"),
        c => pick(c).unwrap_or_default(),
    }
}

fn table(
    title: &str,
    rows: &[String],
    cols: &[String],
    out: &[Outcome],
    pick: fn(&Outcome) -> Option<String>,
) {
    println!("\n{title}\n");
    println!("| | {} |", cols.join(" | "));
    println!("|---|{}", "---|".repeat(cols.len()));
    for (r, name) in rows.iter().enumerate() {
        let cells: Vec<String> = (0..cols.len())
            .map(|c| cell(&out[r * cols.len() + c], pick))
            .collect();
        println!("| {name} | {} |", cells.join(" | "));
    }
}

fn main() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenarios/");
    let real = Scenario::load(format!("{root}two-arm-real.toml")).expect("two-arm-real loads");
    let started = std::time::Instant::now();

    // Imperfections (rows) × remedies (columns).
    let mut rows: Vec<(String, Vec<Imperfection>)> = Imperfection::ALL
        .iter()
        .map(|i| (i.name().to_string(), vec![*i]))
        .collect();
    rows.push(("all together".into(), Imperfection::ALL.to_vec()));
    let mut cols: Vec<(String, Vec<Remedy>)> = vec![("no remedy".into(), vec![])];
    cols.extend(Remedy::ALL.iter().map(|r| (r.name().to_string(), vec![*r])));
    cols.push(("all remedies".into(), Remedy::ALL.to_vec()));
    let mut scenarios = Vec::new();
    for (_, imps) in &rows {
        for (name, rems) in &cols {
            // "All remedies" feeds friction forward only where the arms have friction
            // (elsewhere the configured model would be a 100 % error: the friction ff
            // column shows what that costs).
            let mut rems = rems.clone();
            if name == "all remedies" && !imps.contains(&Imperfection::Friction) {
                rems.retain(|r| *r != Remedy::FrictionFeedForward);
            }
            scenarios.push(variant(&real, imps, &rems));
        }
    }
    let out = run_all(scenarios);
    let row_names: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    let col_names: Vec<String> = cols.iter().map(|c| c.0.clone()).collect();
    println!(
        "two-arm-real, errors while carried (`× approach`: an arm stopped short of its \
         pre-grasp pose and the task was aborted; `× tripped`: the cell tripped)"
    );
    table(
        "Absolute position RMS, mm",
        &row_names,
        &col_names,
        &out,
        |o| match o {
            Outcome::Carried { position_mm, .. } => Some(format!("{position_mm:.4}")),
            _ => None,
        },
    );
    table(
        "Absolute orientation RMS, mrad",
        &row_names,
        &col_names,
        &out,
        |o| match o {
            Outcome::Carried {
                orientation_mrad, ..
            } => Some(format!("{orientation_mrad:.4}")),
            _ => None,
        },
    );
    table(
        "Internal force RMS, N: true (the grasps' real wrenches) / measured (what the sensors report)",
        &row_names,
        &col_names,
        &out,
        |o| match o {
            Outcome::Carried {
                force_true_n,
                force_measured_n,
                ..
            } => Some(format!("{force_true_n:.4} / {force_measured_n:.3}")),
            _ => None,
        },
    );
    table(
        "Placement error of the object, mm",
        &row_names,
        &col_names,
        &out,
        |o| match o {
            Outcome::Carried { placed_mm, .. } => placed_mm.map(|p| format!("{p:.3}")),
            _ => None,
        },
    );

    // Today's model-error scenario (links +10 %, box +20 %), remedies added.
    let me = Scenario::load(format!("{root}two-arm-model-error.toml")).expect("model error loads");
    let with = |observer: bool, integral: bool| {
        let mut s = me.clone();
        if observer {
            s.agent.estimation.observer_gain = real.agent.estimation.observer_gain;
            s.agent.estimation.observer_compensation = true;
        }
        if integral {
            s.controller.integral = real.controller.integral;
        }
        s
    };
    let me_cases = [
        ("none", with(false, false)),
        ("observer", with(true, false)),
        ("integral", with(false, true)),
        ("observer + integral", with(true, true)),
    ];
    let me_out = run_all(me_cases.iter().map(|c| c.1.clone()).collect());
    println!("\ntwo-arm-model-error (links +10 %, box +20 %; scripted carry, errors after 1 s)\n");
    println!(
        "| remedies | position RMS, mm | orientation RMS, mrad | internal force RMS, N (true) |"
    );
    println!("|---|---|---|---|");
    for ((name, _), o) in me_cases.iter().zip(&me_out) {
        match o {
            Outcome::Carried {
                position_mm,
                orientation_mrad,
                force_true_n,
                ..
            } => println!(
                "| {name} | {position_mm:.4} | {orientation_mrad:.4} | {force_true_n:.4} |"
            ),
            Outcome::Failed(w) => println!("| {name} | × {w} | | |"),
        }
    }

    // Sensitivities of two-arm-real with every remedy on.
    let mut sens: Vec<(&str, Scenario)> = Vec::new();
    sens.push(("as shipped", real.clone()));
    let mut s = real.clone();
    s.sensors.force_drift = [
        s.sensors.force_drift[0] * 4.0,
        s.sensors.force_drift[1] * 4.0,
    ];
    sens.push(("wrist drift ×4 (0.02 N/√s)", s));
    let mut s = real.clone();
    s.agent.estimation.wrist_bandwidth = 100.0;
    sens.push(("sensor-lag lead on (100 Hz)", s));
    let mut s = real.clone();
    s.sensors.encoder_resolution = 1.2e-5;
    sens.push(("encoders 1.2e-5 rad (19-bit output side)", s));
    let mut s = real.clone();
    s.agent.estimation.velocity_model = false;
    sens.push(("velocity: filtered difference, not the tracker", s));
    let mut s = real.clone();
    s.agent.estimation.velocity_filter = 25.0;
    s.agent.estimation.velocity_model = false;
    sens.push(("velocity: filtered difference at 25 Hz", s));
    let mut s = real.clone();
    for a in &mut s.arms {
        a.friction = a.friction.as_ref().map(|f| f.scaled(1.25));
    }
    sens.push(("friction model exact (not 20 % low)", s));
    let mut s = real.clone();
    s.agent.estimation.observer_gain = 100.0;
    sens.push(("observer gain 100 /s", s));
    let sens_out = run_all(sens.iter().map(|c| c.1.clone()).collect());
    println!("\ntwo-arm-real, every remedy on: sensitivities\n");
    println!(
        "| change | position RMS, mm | orientation RMS, mrad | internal force RMS true / measured, N | placed, mm |"
    );
    println!("|---|---|---|---|---|");
    for ((name, _), o) in sens.iter().zip(&sens_out) {
        match o {
            Outcome::Carried {
                position_mm,
                orientation_mrad,
                force_true_n,
                force_measured_n,
                placed_mm,
            } => println!(
                "| {name} | {position_mm:.4} | {orientation_mrad:.4} | {force_true_n:.4} / {force_measured_n:.3} | {} |",
                placed_mm.map_or("—".into(), |p| format!("{p:.3}"))
            ),
            Outcome::Failed(w) => println!("| {name} | × {w} | | | |"),
        }
    }
    println!(
        "\n({} runs in {:.1} s)",
        42 + 4 + sens.len(),
        started.elapsed().as_secs_f64()
    );
}
