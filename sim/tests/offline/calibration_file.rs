//! The calibration file between runs (`docs/calibration.md`): two-arm-uncalibrated
//! calibrates itself, its reports are written into `<name>.calibration.toml` (which
//! parses back to the same value), and a carry whose controller believes the file —
//! the world unchanged — is measured against the same carry uncalibrated. A file
//! made for another cell, or with a number that is not one, is refused naming the
//! file and the field.

use coop_calibration::file::CalibrationFile;
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common::scenario;

/// two-arm-uncalibrated with its two carries only (no calibration, no hold).
fn carries_only() -> Scenario {
    let mut s = scenario("two-arm-uncalibrated");
    s.tasks
        .retain(|t| t.request.calibrate.is_none() && t.request.place);
    s.duration = 30.0;
    s
}

fn run(world: &Scenario, controller: &Scenario) -> sim::Metrics {
    let mut cl = ClosedLoop::calibrated(world, controller).unwrap();
    for _ in 0..world.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
    }
    cl.metrics(0.0)
}

#[test]
fn a_written_calibration_round_trips_and_the_carry_that_believes_it_is_better() {
    let s = scenario("two-arm-uncalibrated");
    let mut cl = ClosedLoop::new(&s).unwrap();
    for _ in 0..s.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
    }
    assert_eq!(cl.reports.len(), 3, "wrist, bases, payload");
    let mut file = s.empty_calibration();
    for r in &cl.reports {
        s.record_calibration(&mut file, r, 1.8e9);
    }
    assert_eq!((file.wrist.len(), file.bases.len()), (2, 1));
    assert!(file.payload.is_some());
    let text = file.to_text();
    assert_eq!(CalibrationFile::parse(&text).unwrap(), file, "{text}");

    let world = carries_only();
    let mut calibrated = world.clone();
    calibrated
        .apply_calibration(&file, "two-arm-uncalibrated.calibration.toml".as_ref())
        .unwrap();
    // The coordinator says what it believes.
    let status = coordinator::CoordinatorCore::new(
        calibrated.coordinator_config(),
        calibrated.trajectory.clone(),
        calibrated.internal.clone(),
    )
    .unwrap()
    .status(0)
    .calibration
    .expect("a calibrated coordinator's status says so");
    assert_eq!(
        (status.wrist, status.bases, status.payload),
        (vec![0, 1], vec![1], true)
    );
    assert!(world.coordinator_config().calibration.is_none());
    let before = run(&world, &world);
    let after = run(&world, &calibrated);
    let line = |m: &sim::Metrics| {
        format!(
            "absolute RMS {:.4} mm (true {:.4} mm), internal force RMS {:.3} N (true {:.3} N), internal moment RMS {:.3} N·m",
            m.absolute_position_rms_m * 1e3,
            m.object_position_rms_m * 1e3,
            m.internal_force_rms_n,
            m.internal_force_true_rms_n.unwrap_or(f64::NAN),
            m.internal_moment_rms_nm
        )
    };
    println!(
        "uncalibrated: {}\ncalibrated:   {}",
        line(&before),
        line(&after)
    );
    for m in [&before, &after] {
        assert!(m.trip.is_none(), "{:?}", m.trip);
        assert_eq!(m.tasks.len(), 2, "{:?}", m.tasks);
    }
    // What the controller measures: within a tenth of a millimetre once calibrated.
    assert!(after.absolute_position_rms_m < 1e-4, "{}", line(&after));
    assert!(
        after.absolute_position_rms_m < 0.2 * before.absolute_position_rms_m,
        "{}",
        line(&after)
    );
    // The true internal force: the tools' weights and the bases no longer fight.
    let (f0, f1) = (
        before.internal_force_true_rms_n.unwrap(),
        after.internal_force_true_rms_n.unwrap(),
    );
    assert!(f1 < 0.7 * f0, "{f1} N calibrated against {f0} N");
}

#[test]
fn a_calibration_for_another_cell_or_with_a_bad_number_is_refused_naming_the_field() {
    let s = scenario("two-arm-uncalibrated");
    let dir = crate::common::temp_out("calibration-file");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.calibration.toml");
    let mut other = s.clone();
    other.name = "another-cell".into();
    std::fs::write(&path, other.empty_calibration().to_text()).unwrap();
    let e = s.clone().load_calibration(&path).unwrap_err().to_string();
    assert!(
        e.contains("bad.calibration.toml") && e.contains("scenario") && e.contains("another-cell"),
        "{e}"
    );
    let text = "version = 1\nscenario = \"two-arm-uncalibrated\"\n\n[[wrist]]\narm = 0\nat = 1.8e9\n\
                model = \"UR5\"\nnominal_tool = { mass = 1.0, com = [0.0, 0.0, 0.05] }\n\
                bias = [0.0, 0.0, nan, 0.0, 0.0, 0.0]\nmass = 1.1\ncom = [0.0, 0.0, 0.05]\n\
                residual = [0.01, 0.001]\n";
    std::fs::write(&path, text).unwrap();
    let e = s.clone().load_calibration(&path).unwrap_err().to_string();
    assert!(
        e.contains("wrist[0].bias[2]") && e.contains("not a finite"),
        "{e}"
    );
    let missing = dir.join("none.calibration.toml");
    let e = s
        .clone()
        .load_calibration(&missing)
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.calibration.toml"), "{e}");
    // A coordinator handed one for another cell does not start, and says why.
    let mut other = scenario("two-arm-pick-place").empty_calibration();
    other.scenario = "two-arm-uncalibrated".into();
    std::fs::write(&path, other.to_text()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("coordinator")
        .arg("--scenario")
        .arg(crate::common::scenario_path("two-arm-pick-place"))
        .arg("--calibration")
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("scenario") && err.contains("two-arm-uncalibrated"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Every calibration is believed at once, in the run that made it: each agent takes
/// its wrist (the measured tool, the zero from the measured bias, taring on from it
/// while the gripper is open) and arm 1's agent its base correction when the task
/// ends; the coordinator sees arm 1's states come on the corrected base and
/// re-anchors its reference once; the payload's mass stands for the checks. The
/// carries after the calibrations, in the same run, are measured per task against
/// the same carries uncalibrated (printed; docs/calibration.md): both within the
/// issue's 0.1 mm and 0.1 N true.
#[test]
fn every_calibration_is_believed_at_once_by_the_carries_after_it() {
    let s = scenario("two-arm-uncalibrated");
    let mut cl = ClosedLoop::new(&s).unwrap();
    for _ in 0..s.cycles() {
        cl.cycle(&mut NoObserver).unwrap();
    }
    let after = cl.metrics(0.0);
    assert!(after.trip.is_none(), "{:?}", after.trip);
    assert!(
        after.tasks.len() == 6
            && after
                .tasks
                .iter()
                .all(|t| t.outcome == coop_protocol::task::TaskOutcome::Done),
        "{:?}",
        after.tasks
    );
    for (i, agent) in cl.agents.iter().enumerate() {
        // Arm 0: its wrist; arm 1: its wrist and its base (arm 0's is the reference).
        assert_eq!(agent.stats().calibrations_applied, 1 + i as u64, "arm {i}");
        assert_eq!(agent.stats().calibrations_refused, 0, "arm {i}");
        // The zero follows the sensor's drift while the tool is free: at the end
        // (the arms free) it is the sensor's true zero within the noise.
        let zero = agent.tare_offset().expect("a zero");
        let truth = cl.sensors.zero(i);
        let off = (zero - truth).fixed_rows::<3>(0).norm();
        println!("arm {i}: zero {:.4} N from the truth", off);
        assert!(off < 0.05, "arm {i}: {zero} against {truth}");
    }
    assert_eq!(cl.coordinator.stats().base_corrections, 1);
    let status = cl.coordinator.status(0).calibration.expect("calibrated");
    assert_eq!((status.bases, status.payload), (vec![1], true));
    // The two carries after the calibrations (tasks 5 and 6), against the same two
    // carries of the cell uncalibrated.
    let before = run(&carries_only(), &carries_only());
    let figures = |m: &sim::Metrics, ids: [u64; 2]| {
        ids.map(|id| {
            let t = m.tasks.iter().find(|t| t.id == id).expect("the carry");
            (
                t.absolute_position_rms_m.expect("carried"),
                t.internal_force_true_rms_n.expect("the truth"),
            )
        })
    };
    let (b, a) = (figures(&before, [1, 2]), figures(&after, [5, 6]));
    for (k, (b, a)) in b.iter().zip(&a).enumerate() {
        println!(
            "carry {}: uncalibrated {:.3} mm, {:.3} N true; after the calibrations {:.3} mm, {:.3} N true",
            k + 1,
            b.0 * 1e3,
            b.1,
            a.0 * 1e3,
            a.1
        );
        assert!(a.0 < 1e-4, "absolute RMS {} m", a.0);
        // The goal, and below what the loops (the squeeze's integral too)
        // leave of the uncalibrated cell.
        assert!(
            a.1 < 0.1 && a.1 < 0.7 * b.1,
            "true internal force {} → {} N",
            b.1,
            a.1
        );
    }
}
