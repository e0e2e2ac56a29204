//! `sim launch two-arm-uncalibrated`: the cell calibrates itself over Zenoh, real
//! processes in real time. The launcher submits the scenario's tasks through the
//! task queryable — `calibrate wrist`, a pick that holds the box, `calibrate
//! bases`, `calibrate payload`, two carries — and the launch's `metrics.json`
//! judges each estimate against the world's published truth. Then this test talks
//! to the cell as a user would, with `coop calibrate`: `bases` with nothing held is
//! refused saying why; after `coop task submit --no-place`, `payload --wait` prints
//! its estimate and exits 0. The coordinator wrote every result into the launch's
//! calibration file, and handed each agent its calibrations (its wrist; arm 1 its
//! base), which it believed; the carries after them are measured per task, the
//! grasps' true internal force read from the world's truth.

use std::time::{Duration, Instant};

use coop_protocol::task::TaskOutcome;

use crate::common;

#[test]
fn the_uncalibrated_cell_calibrates_over_zenoh_and_coop_calibrate_reports() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-calibration");
    let scenario = common::scenario_path("two-arm-uncalibrated");
    let canary = common::Canary::start();
    let mut launch = common::spawn_launch(&scenario, &out, &["--no-record", "--duration", "150"]);
    let started = Instant::now();
    let (endpoint, log) = common::coordinator_endpoint(&mut launch);
    let coop_run = common::coop_client(&scenario, &endpoint);
    // The scenario's six tasks take about 110 s (each grasp relaxes the fingers'
    // preload before its lift, 2–3 s): wait for the cell to be idle after.
    std::thread::sleep(Duration::from_secs(100));
    loop {
        let (_, text) = coop_run(&["task", "status"]);
        if text.contains("no task") {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(135),
            "the scenario's tasks did not end: {text}"
        );
        std::thread::sleep(Duration::from_secs(1));
    }
    let (code, text) = coop_run(&["calibrate", "bases"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("refused: not_holding") && text.contains("grasp it first"),
        "{text}"
    );
    let (code, text) = coop_run(&["task", "submit", "--carry-to", "0.30,0,0.35", "--no-place"]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = coop_run(&["calibrate", "payload", "--wait", "25"]);
    println!("{text}");
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("\"done\"") && text.contains("\"payload\"") && text.contains("\"mass\""),
        "{text}"
    );
    let (m, _) = common::finish_launch(launch, log, &out);
    let canary = canary.stop();
    println!("{}", canary.verdict());
    let tasks = &m.run.tasks;
    println!("{tasks:#?}");
    assert!(m.trip.is_none(), "{:?}", m.trip);
    let done = tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .count();
    let refused = tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Refused)
        .count();
    assert_eq!((done, refused), (8, 1), "{tasks:#?}");
    // The estimates against the world's truth: the goals.
    let c = m
        .run
        .calibration
        .as_ref()
        .expect("the calibrations are judged");
    println!("{}", serde_json::to_string(c).unwrap());
    assert_eq!(c.wrist.len(), 2);
    for w in &c.wrist {
        assert!(
            w.bias_force_error_n <= 0.1 && w.bias_moment_error_nm <= 0.01,
            "{w:?}"
        );
        assert!(
            w.tool_mass_error_rel <= 0.01 && w.tool_com_error_m <= 0.002,
            "{w:?}"
        );
    }
    for b in &c.bases {
        assert!(
            b.position_error_m <= 5e-4 && b.rotation_error_rad <= 1e-3,
            "{b:?}"
        );
    }
    let p = c.payload.as_ref().expect("the payload");
    assert!(p.mass_error_rel <= 0.01 && p.com_error_m <= 0.005, "{p:?}");
    assert!(p.inertia_error_rel <= 0.10, "{p:?}");
    // The coordinator wrote every result into the launch's calibration file.
    let path = out.join("two-arm-uncalibrated.calibration.toml");
    let file = coop_calibration::file::CalibrationFile::parse(
        &std::fs::read_to_string(&path).expect("the coordinator wrote the calibration file"),
    )
    .unwrap();
    assert_eq!((file.wrist.len(), file.bases.len()), (2, 1), "{file:?}");
    assert!(file.payload.is_some(), "{file:?}");
    // Each agent believed its calibrations over arm/<i>/calibration when their
    // tasks ended: both wrists, and arm 1's base (arm 0's is the reference); the
    // carries after them ran on the measured tools and the corrected base.
    for a in &m.agents {
        assert_eq!(
            (a.stats.calibrations_applied, a.stats.calibrations_refused),
            (1 + u64::from(a.arm), 0),
            "arm {}: {:?}",
            a.arm,
            a.stats
        );
    }
    // The scenario's two carries after its calibrations (tasks 5 and 6: the box
    // held since the bases, then grasped anew): the coordinator's own absolute error
    // and the grasps' true internal force (the world's truth mapped as the
    // coordinator maps its sensors), per task.
    let carries: Vec<(f64, f64)> = [5, 6]
        .iter()
        .map(|id| {
            let t = tasks.iter().find(|t| t.id == *id).expect("the carry");
            let abs = t.absolute_position_rms_m.expect("carried");
            let internal = t.internal_force_true_rms_n.expect("the truth read");
            println!(
                "carry {id}: absolute RMS {:.3} mm, internal force {:.3} N true",
                abs * 1e3,
                internal
            );
            (abs, internal)
        })
        .collect();
    // The carry after the calibrations meets the goal; the one that grasps
    // anew keeps its lift-off's transient (0.10–0.11 N measured, docs/calibration.md).
    coop_testkit::gate::when_quiet(
        "launch::calibration",
        "the carry after the calibrations within 0.1 mm and 0.1 N true, the next one within 0.1 mm and 0.15 N",
        &canary,
        || {
            let (held, anew) = (carries[0], carries[1]);
            assert!(held.0 < 1e-4 && held.1 < 0.1, "{carries:?}");
            assert!(anew.0 < 1e-4 && anew.1 < 0.15, "{carries:?}");
        },
    );
    common::assert_every_agent_ended_safe(&m);
    std::fs::remove_dir_all(&out).ok();
}
