//! `sim run` writes metrics.json, a readable run.mcap and report.png; bad scenario
//! files fail with the file, the field and the reason.

use std::collections::BTreeMap;
use std::process::Command;

use crate::common;
use crate::common::*;
use sim::Scenario;

#[test]
fn sim_run_writes_metrics_record_and_report() {
    let out = std::env::temp_dir().join(format!("coop-sim-run-{}", std::process::id()));
    let status = common::sim_run("two-arm-carry", &["--duration", "1.2"], &out);
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("internal force RMS"), "{stdout}");
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    for key in [
        "absolute_position_rms_m",
        "absolute_position_max_m",
        "absolute_orientation_rms_rad",
        "absolute_orientation_max_rad",
        "object_position_rms_m",
        "internal_force_rms_n",
        "internal_force_max_n",
        "internal_moment_rms_nm",
        "peak_torque_ratio",
        "cycles",
        "sim_time_s",
        "wall_time_s",
    ] {
        assert!(metrics[key].is_number(), "metrics.json lacks {key}");
    }
    assert_eq!(metrics["cycles"], 1200);
    let png = std::fs::read(out.join("report.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // The MCAP record: every channel has a schema; the coordinator's and the world's
    // have one JSON message per cycle (the 3D view's protobuf ones: record_3d.rs).
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        if schema.encoding == "protobuf" {
            continue;
        }
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(message.channel.message_encoding, "json");
        let v: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        assert!(v.is_object());
        *counts.entry(message.channel.topic.clone()).or_default() += 1;
    }
    for topic in [
        "/arm/0/state",
        "/arm/1/state",
        "/arm/0/command",
        "/arm/1/command",
        "/coordinator/status",
        "/world/truth",
    ] {
        assert_eq!(counts.get(topic), Some(&1200), "{topic}: {counts:?}");
    }
    std::fs::remove_dir_all(&out).ok();
}

fn error_of(edit: impl Fn(String) -> String) -> String {
    let path = scenario_path("two-arm-carry");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    Scenario::parse(&text, &path).unwrap_err().to_string()
}

#[test]
fn bad_scenarios_name_file_field_and_reason() {
    let e = error_of(|t| t.replacen("kp = [400.0", "kp = [-400.0", 1));
    assert!(
        e.contains("two-arm-carry.toml")
            && e.contains("controller.gains.kp[0]")
            && e.contains("positive definite"),
        "{e}"
    );
    let e = error_of(|t| t.replacen("../arms/ur5.urdf", "../arms/ur6.urdf", 1));
    assert!(e.contains("arms[0].model") && e.contains("ur6.urdf"), "{e}");
    let e = error_of(|t| {
        t.replacen(
            "q0 = [2.84, -1.654, 1.828, -0.174, 1.269, 3.142]",
            "q0 = [2.84, -1.654]",
            1,
        )
    });
    assert!(
        e.contains("arms[0].q0") && e.contains("2 values for a 6-joint arm"),
        "{e}"
    );
    let e = error_of(|t| t.replacen("xyz = [0.0, -0.2, 0.0]", "xyz = [0.0, -2.0, 0.0]", 1));
    assert!(
        e.contains("arms[0].grasp") && e.contains("cannot reach"),
        "{e}"
    );
    let e = error_of(|t| t.replacen("physics_step = 0.0002", "physics_step = 0.0003", 1));
    assert!(e.contains("physics_step") && e.contains("divide"), "{e}");
    // Positive yet below the cores' 1 ns clock tick (found by the fuzz_config proptest).
    let e = error_of(|t| t.replacen("control_period = 0.001", "control_period = 1e-301", 1));
    assert!(e.contains("control_period") && e.contains("1 ns"), "{e}");
    let e = error_of(|t| t.replacen("mass = 5.0", "mass = 0.0", 1));
    assert!(e.contains("object.mass"), "{e}");
    let e = error_of(|t| t.replacen("duration = 6.0\n", "", 1));
    assert!(
        e.contains("two-arm-carry.toml") && e.contains("duration"),
        "{e}"
    );
    let e = error_of(|t| t.replacen("[grasp]", "[grasp]\ncolour = \"red\"", 1));
    assert!(e.contains("colour"), "{e}");
    let e = error_of(|t| {
        t.replacen(
            "{ at = 0.1, ramp = 0.5, wrench",
            "{ at = 0.1, ramp = 0.5, pair = 3, wrench",
            1,
        )
    });
    assert!(e.contains("task.internal") && e.contains("pair 3"), "{e}");
    let e = error_of(|t| t + "\n[agent]\nmax_command_validity = 0.001\n");
    assert!(
        e.contains("agent.max_command_validity") && e.contains("at least agent.command_validity"),
        "{e}"
    );
    let e = error_of(|t| t + "\n[trip]\ninternal_force_error = -5.0\n");
    assert!(
        e.contains("trip.internal_force_error") && e.contains("positive"),
        "{e}"
    );
    let e = error_of(|t| t + "\n[schedule]\nenabled = true\ncancellation_age = 0.5\n");
    assert!(
        e.contains("schedule.cancellation_age") && e.contains("[0, 0.1]"),
        "{e}"
    );
    let e = error_of(|t| t + "\n[agent]\ncarried_wrench_filter = -0.1\n");
    assert!(e.contains("agent.carried_wrench_filter"), "{e}");
    let table = "\n[[supports]]\ntop = 0.25\nx = [0.0, 1.0]\ny = [-0.5, 0.5]\n";
    let e = error_of(|t| t + table);
    assert!(
        e.contains("object.size") && e.contains("supports need"),
        "{e}"
    );
    let sized = |t: String| t.replacen("mass = 5.0", "mass = 5.0\nsize = [0.3, 0.4, 0.2]", 1);
    let e = error_of(|t| sized(t) + &table.replace("[0.0, 1.0]", "[1.0, 0.0]"));
    assert!(
        e.contains("supports[0].x") && e.contains("low < high"),
        "{e}"
    );
    let e = error_of(|t| sized(t) + table + "friction = -0.5\n");
    assert!(e.contains("supports[0].friction"), "{e}");
    let e = error_of(|t| t.replacen("mass = 5.0", "mass = 5.0\nsize = [0.3, 0.0, 0.2]", 1));
    assert!(e.contains("object.size[1]"), "{e}");
    let e = Scenario::load("no/such/scenario.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("no/such/scenario.toml: cannot read"), "{e}");
}

/// A service whose object lies on no support is refused at load, naming the corner
/// and the supports (the box fell through the table as the run started, z = −95 m).
#[test]
fn a_service_object_on_no_support_is_refused_at_load() {
    let path = scenario_path("three-arm-pick-place");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(Scenario::parse(&text, &path).is_ok());
    let small = text.replacen("x = [0.15, 0.8]", "x = [0.3, 0.6]", 1);
    let e = Scenario::parse(&small, &path).unwrap_err().to_string();
    assert!(
        e.contains("three-arm-pick-place.toml")
            && e.contains("object.pose")
            && e.contains("rests on no support")
            && e.contains("(0.250, -0.200)")
            && e.contains("`table` (supports[0]) x [0.300, 0.600]"),
        "{e}"
    );
    let above = text.replacen("xyz = [0.45, 0.0, 0.325]", "xyz = [0.45, 0.0, 0.345]", 1);
    let e = Scenario::parse(&above, &path).unwrap_err().to_string();
    assert!(e.contains("20.0 mm above the top of `table`"), "{e}");
}

/// `[[arms]] driver`: what an FR3 needs, and what only an FR3 takes, named.
#[test]
fn bad_driver_settings_name_the_field() {
    let tip = "tip = \"tool0\"\n";
    let e = error_of(|t| t.replacen(tip, "tip = \"tool0\"\ndriver = \"franka\"\n", 1));
    assert!(
        e.contains("arms[0].address") && e.contains("needs the robot's address"),
        "{e}"
    );
    let e = error_of(|t| t.replacen(tip, "tip = \"tool0\"\naddress = \"172.16.0.2\"\n", 1));
    assert!(
        e.contains("arms[0].driver") && e.contains("for driver = \"franka\""),
        "{e}"
    );
    let e = error_of(|t| {
        t.replacen(
            tip,
            "tip = \"tool0\"\ndriver = \"franka\"\naddress = \"172.16.0.2\"\n",
            1,
        )
    });
    assert!(
        e.contains("arms[0].model") && e.contains("7 joints, the model has 6"),
        "{e}"
    );
    let e = error_of(|t| t.replacen(tip, "tip = \"tool0\"\ndriver = \"ur\"\n", 1));
    assert!(
        e.contains("two-arm-carry.toml") && e.contains("driver"),
        "{e}"
    );
    // Accepted: an FR3 cell with its robots' addresses.
    let path = scenario_path("two-fr3-service");
    let text = std::fs::read_to_string(&path).unwrap().replacen(
        "tip = \"link8\"\n",
        "tip = \"link8\"\ndriver = \"franka\"\naddress = \"172.16.0.2\"\nrobot_wrench = true\n",
        1,
    );
    let s = Scenario::parse(&text, &path).unwrap();
    assert_eq!(
        s.arms[0].driver,
        coop_scenario::DriverSpec::Franka {
            address: "172.16.0.2".into(),
            realtime: true,
            robot_wrench: true
        }
    );
    assert_eq!(s.arms[1].driver, coop_scenario::DriverSpec::Sim);
}

#[test]
fn sim_exits_with_code_2_on_a_bad_scenario() {
    let dir = std::env::temp_dir().join(format!("coop-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["run", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.toml"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A grasp the arm reaches only at a kinematic singularity (its last two joints
/// coaxial, so its Jacobian never has full rank): refused at load, naming the field.
#[test]
fn a_grasp_reached_only_at_a_singularity_is_refused_with_the_field_named() {
    let dir = std::env::temp_dir().join(format!("coop-singular-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The UR5 with wrist_2 turned coaxial with wrist_3 (alpha 0, no offset).
    let ur5 = std::fs::read_to_string(
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/arms/ur5.toml"),
    )
    .unwrap();
    let degenerate = ur5.replacen(
        "alpha = -1.5707963267948966\nd = 0.09465",
        "alpha = 0.0\nd = 0.09465",
        1,
    );
    assert_ne!(degenerate, ur5);
    let arm_file = dir.join("coaxial.toml");
    std::fs::write(&arm_file, &degenerate).unwrap();
    // Each arm's grasp is exactly where its tip is at q0: reachable, but singular.
    let model = arm_dynamics::load_dh_file(&arm_file).unwrap();
    let mut arm = arm_dynamics::ArmDynamics::new(model);
    let q0 = [0.3, -1.2, 1.4, -0.6, 1.1, 0.4];
    arm.update(&q0, &[0.0; 6]).unwrap();
    assert!(arm.task_space().is_err(), "the model must be singular");
    let tip = *arm.tip_pose();
    let object = nalgebra::Vector3::new(0.3, 0.0, 0.35);
    let p = tip.translation.vector - object;
    let (r, pi, y) = tip.rotation.euler_angles();
    let grasp = format!(
        "{{ xyz = [{:?}, {:?}, {:?}], rpy = [{r:?}, {pi:?}, {y:?}] }}",
        p.x, p.y, p.z
    );
    let q0s = format!("{q0:?}");
    let arms: String = (0..2)
        .map(|_| {
            format!(
                "[[arms]]\nmodel = {:?}\nbase = {{ xyz = [0.0, 0.0, 0.0] }}\nq0 = {q0s}\ngrasp = {grasp}\n\n",
                arm_file.display().to_string()
            )
        })
        .collect();
    let text = format!(
        "name = \"singular\"\nduration = 2.0\ncontrol_period = 0.001\nphysics_step = 0.0002\n\n\
         [object]\nmass = 1.0\ninertia = [0.01, 0.01, 0.01]\npose = {{ xyz = [0.3, 0.0, 0.35] }}\n\n\
         [grasp]\nstiffness = [1.0e5, 1.0e5, 1.0e5, 1.0e3, 1.0e3, 1.0e3]\n\
         damping = [50.0, 50.0, 50.0, 0.5, 0.5, 0.5]\n\n{arms}\
         [controller.gains]\nkp = [400.0, 400.0, 400.0, 400.0, 400.0, 400.0]\n\
         kv = [40.0, 40.0, 40.0, 40.0, 40.0, 40.0]\nm = [8.0, 2.0, 8.0, 0.2, 0.2, 0.2]\n\
         d = [396.0, 443.0, 396.0, 14.0, 14.0, 14.0]\n\n\
         [task]\nwaypoints = [ {{ at = 0.0, xyz = [0.3, 0.0, 0.35] }} ]\n"
    );
    let path = dir.join("singular.toml");
    std::fs::write(&path, &text).unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("singular.toml")
            && e.contains("arms[0].grasp")
            && e.contains("singular configuration"),
        "{e}\n{text}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["run", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

/// `sim replay` of a `sim run` record through a lossy, delayed network with an outage:
/// every command again, bit for bit (exit 0); an altered record differs (exit 1, the
/// first difference named); a file that is no coordinator record is bad input (2).
#[test]
fn sim_replay_reproduces_a_run_and_names_the_first_difference_of_an_altered_one() {
    let out = common::temp_out("replay");
    let sim = env!("CARGO_BIN_EXE_sim");
    let args = [
        "--duration",
        "2",
        "--delay",
        "1ms",
        "--jitter",
        "0.5ms",
        "--loss",
        "5%",
    ];
    let outage = ["--outage", "arm=1,at=1.2s,for=40ms"];
    common::sim_run("two-arm-carry", &[&args[..], &outage].concat(), &out);
    let replay = |file: &std::path::Path| {
        std::process::Command::new(sim)
            .arg("replay")
            .arg(file)
            .output()
            .unwrap()
    };
    let record = out.join("run.mcap");
    let ok = replay(&record);
    let text = String::from_utf8_lossy(&ok.stdout);
    assert_eq!(ok.status.code(), Some(0), "{text}");
    assert!(
        text.starts_with("replayed ") && text.contains(" commands, 0 differ"),
        "{text}"
    );
    let altered = out.join("altered.mcap");
    coop_testkit::mutate::alter_record(&record, &altered, "/arm/1/state", 700, |s| {
        let x = s["pose"]["position"][0].as_f64().unwrap();
        s["pose"]["position"][0] = serde_json::json!(x + 1e-6);
    });
    let bad = replay(&altered);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&bad.stdout),
        String::from_utf8_lossy(&bad.stderr),
    );
    assert_eq!(bad.status.code(), Some(1), "{stdout}{stderr}");
    assert!(!stdout.contains(" 0 differ"), "{stdout}");
    assert!(stderr.contains("first difference: command "), "{stderr}");
    // The metrics file is no record at all.
    let not_a_record = replay(&out.join("metrics.json"));
    assert_eq!(not_a_record.status.code(), Some(2));
    std::fs::remove_dir_all(&out).ok();
}

/// A service run records its task submissions with the other inputs: `sim replay`
/// reproduces every command of a pick-and-place through a lossy network.
#[test]
fn sim_replay_reproduces_a_service_run_with_its_tasks() {
    let out = common::temp_out("replay-service");
    let sim = env!("CARGO_BIN_EXE_sim");
    let args = ["--duration", "14", "--delay", "0.5ms", "--loss", "2%"];
    common::sim_run("two-arm-pick-place", &args, &out);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["tasks"][0]["outcome"], "done", "{m}");
    let replay = std::process::Command::new(sim)
        .arg("replay")
        .arg(out.join("run.mcap"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success() && text.contains(" commands, 0 differ"),
        "{text}"
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn bad_real_arm_settings_name_the_field() {
    let cases: [(&str, &str); 12] = [
        (
            "\n[[plant.robot_faults]]\narm = 2\nat = 1.0\nkind = \"collision\"\n",
            "plant.robot_faults[0].arm",
        ),
        (
            "\n[[plant.robot_faults]]\narm = 0\nat = -1.0\nkind = \"collision\"\n",
            "plant.robot_faults[0].at",
        ),
        (
            "\n[[plant.robot_faults]]\narm = 0\nat = 1.0\nkind = \"gremlins\"\n",
            "plant.robot_faults[0].kind",
        ),
        (
            "\n[agent.estimation]\nfriction_feedforward = true\n",
            "arms[0].friction",
        ),
        (
            "\n[agent.estimation]\nobserver_compensation = true\n",
            "agent.estimation.observer_compensation",
        ),
        (
            "\n[agent.estimation]\nwrench_source = \"observer\"\n",
            "agent.estimation.wrench_source",
        ),
        (
            "\n[agent.estimation]\nvelocity_filter = -1.0\n",
            "agent.estimation.velocity_filter",
        ),
        ("\n[plant]\ntorque_ripple = 1.5\n", "plant.torque_ripple"),
        ("\n[plant]\nactuator_lag = -0.001\n", "plant.actuator_lag"),
        (
            "\n[plant]\nfriction = { viscous = [1.0, 1.0], coulomb = [1.0, 1.0] }\n",
            "plant.friction.viscous",
        ),
        ("\n[sensors]\nencoder_resolution = -1e-6\n", "sensors"),
        (
            "\n[controller.integral]\nabsolute = [20000.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
            "integral.absolute[0]",
        ),
    ];
    for (section, field) in cases {
        let e = error_of(|t| t + section);
        assert!(
            e.contains("two-arm-carry.toml") && e.contains(field),
            "{section}: {e}"
        );
    }
    // An arm's friction model of the wrong size names the arm.
    let e = error_of(|t| {
        t.replacen(
            "armature = [0.4, 0.4, 0.4, 0.2, 0.2, 0.2]",
            "armature = [0.4, 0.4, 0.4, 0.2, 0.2, 0.2]\nfriction = { viscous = [1.0], coulomb = [1.0] }",
            1,
        )
    });
    assert!(e.contains("arms[0].friction.viscous"), "{e}");
}
