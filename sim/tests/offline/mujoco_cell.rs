//! A scenario's cell as MuJoCo has it (`sim mjcf`): for every shipped scenario with a
//! table, the generated model loads; at the scenario's start each tool is where
//! coop's world has it (1e-9 m and rad: the same true bases, tools and chains); held
//! by exactly its bias forces each arm stays still; and the box, left on its table
//! for a second, stays where the world says it lies (within 1 mm and 1 mrad: it sinks
//! into MuJoCo's soft contact by a fraction of a millimetre). Needs the Python of
//! scripts/franka-sim-test.sh (mujoco, numpy); without it the test is skipped and
//! counted in the gate log.

use std::process::Command;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use crate::common;

#[test]
fn every_cell_with_a_table_loads_in_mujoco_where_coops_world_has_it() {
    let test = "every_cell_with_a_table_loads_in_mujoco_where_coops_world_has_it";
    let Some(python) = common::mujoco_python() else {
        coop_testkit::gate::skip(test, "a cell in MuJoCo", common::NO_MUJOCO);
        return;
    };
    for name in [
        "two-arm-pick-place",
        "three-arm-pick-place",
        "two-arm-obstacle",
        "two-arm-real",
        "two-arm-uncalibrated",
        "two-fr3-service",
    ] {
        let s = common::scenario(name);
        let world = sim::world::World::new(&s);
        let mjcf = sim::mjcf::cell::cell(&s).unwrap();
        let arms: Vec<_> = s
            .arms
            .iter()
            .enumerate()
            .map(|(i, a)| serde_json::json!({"prefix": sim::mjcf::arm::prefix(i), "q": a.q_start}))
            .collect();
        let job = serde_json::json!({"mjcf": mjcf, "arms": arms, "seconds": 1.0});
        let v = common::mujoco_script(&python, "cell_check.py", &[], Some(&job));
        let vec3 = |x: &serde_json::Value| {
            Vector3::from(serde_json::from_value::<[f64; 3]>(x.clone()).unwrap())
        };
        let quat = |x: &serde_json::Value| {
            let q: [f64; 4] = serde_json::from_value(x.clone()).unwrap();
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
        };
        let mut tip_err: f64 = 0.0;
        for (i, t) in v["tips"].as_array().unwrap().iter().enumerate() {
            let mut d = world.arm_dynamics(i).clone();
            d.update_joint_space(&s.arms[i].q_start, &vec![0.0; s.arms[i].q_start.len()])
                .unwrap();
            let ours = d.tip_pose();
            let m: [f64; 9] = serde_json::from_value(t["xmat"].clone()).unwrap();
            let theirs = Matrix3::from_row_slice(&m);
            tip_err = tip_err
                .max((vec3(&t["pos"]) - ours.translation.vector).norm())
                .max((theirs - ours.rotation.to_rotation_matrix().matrix()).norm());
        }
        let (p0, q0) = (
            vec3(&v["object_start"]["pos"]),
            quat(&v["object_start"]["quat"]),
        );
        let (p1, q1) = (
            vec3(&v["object_end"]["pos"]),
            quat(&v["object_end"]["quat"]),
        );
        let truth = &world.object.pose;
        let start_err = (p0 - truth.translation.vector).norm() + q0.angle_to(&truth.rotation);
        let (moved, turned) = ((p1 - p0).norm(), q1.angle_to(&q0));
        let speed = v["arm_speed_max"].as_f64().unwrap();
        println!(
            "{name}: tips {tip_err:.1e} from coop's world; box starts {start_err:.1e} off, rests {:.3} mm / {:.3} mrad from there; arms' fastest joint {speed:.1e} rad/s",
            moved * 1e3,
            turned * 1e3
        );
        assert!(tip_err < 1e-9 && start_err < 1e-9, "{name}");
        assert!(
            moved < 1e-3 && turned < 1e-3,
            "{name}: {moved} m, {turned} rad"
        );
        assert!(speed < 1e-3, "{name}: {speed} rad/s");
    }
}

#[test]
fn sim_mjcf_writes_the_cell_next_to_the_runs_outputs() {
    let out = common::temp_out("mjcf");
    let job_file = common::sim_mjcf("two-arm-pick-place", &out);
    let file = out.join("two-arm-pick-place.xml");
    let written = std::fs::read_to_string(&file).unwrap();
    let s = common::scenario("two-arm-pick-place");
    assert_eq!(written, sim::mjcf::cell::cell(&s).unwrap());
    for part in [
        "<freejoint name=\"object\"/>",
        "name=\"table\"",
        "name=\"arm0_tip\"",
        "name=\"arm1_pad\"",
    ] {
        assert!(written.contains(part), "{part} missing");
    }
    // Beside it, the MuJoCo world's settings.
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&job_file).unwrap()).unwrap();
    assert_eq!(job, sim::mjcf::world_job(&s, "two-arm-pick-place.xml"));
    assert_eq!(job["arms"].as_array().unwrap().len(), 2);
    assert_eq!(job["control_period"].as_f64(), Some(0.001));
    // A scenario that is not there: the file named, nothing written.
    let missing = out.join("nowhere.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "mjcf",
            missing.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("nowhere.toml"));
    std::fs::remove_dir_all(&out).ok();
}

/// The MuJoCo world's grasp (`worlds/mujoco/world.py`: coop's spring, held where the
/// tool is when the gripper closes) and its wrist sensor: the box moved 1 mm along y
/// and turned 1 mrad about z after the grippers closed, each tool feels
/// K (p_g − p_e) and K_r θ — what coop's world's spring gives for that move, computed
/// here from coop's own kinematics — and its wrist sensor reads exactly that.
#[test]
fn the_mujoco_worlds_grasp_is_coops_spring_and_its_sensor_reads_it() {
    let test = "the_mujoco_worlds_grasp_is_coops_spring_and_its_sensor_reads_it";
    let Some(python) = common::mujoco_python() else {
        coop_testkit::gate::skip(test, "the MuJoCo world's grasp", common::NO_MUJOCO);
        return;
    };
    let out = common::temp_out("mjcf-grasp");
    let job = common::sim_mjcf("two-arm-pick-place", &out);
    let (dx, dth) = (1e-3, 1e-3);
    let (dx_s, dth_s) = (dx.to_string(), dth.to_string());
    let args = [
        "--job",
        job.to_str().unwrap(),
        "--dx",
        &dx_s,
        "--dth",
        &dth_s,
    ];
    let v = common::mujoco_script(&python, "grasp_check.py", &args, None);
    let s = common::scenario("two-arm-pick-place");
    let world = sim::world::World::new(&s);
    let o = world.object.pose;
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), dth);
    for (i, a) in v["arms"].as_array().unwrap().iter().enumerate() {
        assert_eq!(a["held"].as_bool(), Some(true), "arm {i}");
        let mut d = world.arm_dynamics(i).clone();
        let n = s.arms[i].q_start.len();
        d.update_joint_space(&s.arms[i].q_start, &vec![0.0; n])
            .unwrap();
        let p_e = d.tip_pose().translation.vector;
        // The grasp frame where the tool was, carried by the box's move.
        let p_g =
            o.translation.vector + Vector3::new(0.0, dx, 0.0) + turn * (p_e - o.translation.vector);
        let k = s.grasp_stiffness;
        let f = (p_g - p_e).component_mul(&Vector3::new(k[0], k[1], k[2]));
        let m = Vector3::new(0.0, 0.0, k[5] * dth);
        let six = |x: &serde_json::Value| serde_json::from_value::<[f64; 6]>(x.clone()).unwrap();
        let (spring, sensor) = (six(&a["spring"]), six(&a["sensor"]));
        let ours = [f.x, f.y, f.z, m.x, m.y, m.z];
        println!(
            "arm {i}: MuJoCo's spring {spring:.4?}, coop's {ours:.4?}, the sensor {sensor:.4?}"
        );
        for r in 0..6 {
            // The turn is exact in both (its second order included): 1e-4 N is the
            // rounding of a 1e5 N/m spring's 1e-9 m.
            assert!(
                (spring[r] - ours[r]).abs() < 1e-4,
                "arm {i} row {r}: {spring:?} against {ours:?}"
            );
            // The sensor reads the gripper behind it too, whose weight the world
            // takes out; what is left is its motion on braked arms.
            assert!(
                (sensor[r] - spring[r]).abs() < 1e-4,
                "arm {i} row {r}: {sensor:?} against {spring:?}"
            );
        }
    }
    std::fs::remove_dir_all(&out).ok();
}

/// `sim launch --world mujoco` says what it needs: without a Python that has the
/// MuJoCo world's modules it is refused with the way to make one, and with
/// `--secure` (the MuJoCo world has no TLS configuration yet) refused saying so;
/// nothing is started either way.
#[test]
fn a_mujoco_launch_that_cannot_run_says_why_before_it_starts() {
    let scenario = common::scenario_path("two-arm-pick-place");
    let out = common::temp_out("mujoco-refused");
    let launch = |python: &std::path::Path, extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sim"))
            .args([
                "launch",
                scenario.to_str().unwrap(),
                "--world",
                "mujoco",
                "--quiet",
            ])
            .args(["--out", out.to_str().unwrap()])
            .args(extra)
            .env("COOP_MUJOCO_PYTHON", python)
            .output()
            .unwrap()
    };
    let o = launch(std::path::Path::new("/nonexistent/python"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("/nonexistent/python") && err.contains("scripts/franka-sim-test.sh"),
        "{err}"
    );
    match common::mujoco_world_python() {
        Some(python) => {
            let o = launch(&python, &["--secure"]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success());
            assert!(err.contains("no TLS configuration yet"), "{err}");
            assert!(!out.join("logs/world.log").exists(), "a world was started");
        }
        None => coop_testkit::gate::skip(
            "a_mujoco_launch_that_cannot_run_says_why_before_it_starts",
            "--world mujoco --secure refused",
            common::NO_MUJOCO_WORLD,
        ),
    }
    std::fs::remove_dir_all(&out).ok();
}

/// The fingers that grasp by contact (`sim/src/mjcf/fingers.rs`) against Coulomb's
/// law: two-arm-carry's 5 kg box held in the air by four fingers, each pad pressing
/// with the grip force, slips unless 4 μ F ≥ m g. Measured with the arms braked
/// (`worlds/mujoco/slip_check.py`, 1 s): a grip 10 % under the limit lets the box
/// slide out of the fingers, one 25 % over it holds the box within a millimetre.
#[test]
fn the_fingers_hold_the_box_above_the_coulomb_limit_and_it_slips_below() {
    let test = "the_fingers_hold_the_box_above_the_coulomb_limit_and_it_slips_below";
    let Some(python) = common::mujoco_python() else {
        coop_testkit::gate::skip(test, "the fingers' slip limit", common::NO_MUJOCO);
        return;
    };
    let out = common::temp_out("mjcf-slip");
    let job = common::sim_mjcf("two-arm-carry", &out);
    let s = common::scenario("two-arm-carry");
    let fingers = 2 * s.arms.len();
    let limit = s.object_mass * s.gravity.norm() / (fingers as f64 * s.fingers.friction);
    let (under, over) = ((0.9 * limit).to_string(), (1.25 * limit).to_string());
    let args = ["--job", job.to_str().unwrap(), "--grip", &under, &over];
    let v = common::mujoco_script(&python, "slip_check.py", &args, None);
    println!("{v}");
    let theory = v["theory_n"].as_f64().unwrap();
    assert!((theory - limit).abs() < 1e-9, "{theory} against {limit}");
    let runs = v["runs"].as_array().unwrap();
    let (slip_under, slip_over) = (
        runs[0]["slip_m"].as_f64().unwrap(),
        runs[1]["slip_m"].as_f64().unwrap(),
    );
    assert!(slip_under > 0.05, "{under} N held: slid {slip_under} m");
    assert!(slip_over < 1e-3, "{over} N slipped: {slip_over} m");
    std::fs::remove_dir_all(&out).ok();
}

/// The arms collide in MuJoCo by coop's own collision model (`sim/src/mjcf/shapes.rs`)
/// and the world reports it (`worlds/mujoco/contact_check.py` reads the contacts as
/// `world.py` does): two-arm-pick-place's arms where they start touch nothing — not
/// the floor they stand on, not each other, not themselves; arm 0 with its shoulder
/// 0.5 rad lower drives its wrist into the table, and each of its three links is
/// reported against it, by name.
#[test]
fn an_arm_driven_into_the_table_is_a_collision_mujoco_reports() {
    let test = "an_arm_driven_into_the_table_is_a_collision_mujoco_reports";
    let Some(python) = common::mujoco_python() else {
        coop_testkit::gate::skip(test, "MuJoCo's collisions", common::NO_MUJOCO);
        return;
    };
    let out = common::temp_out("mjcf-collide");
    let job = common::sim_mjcf("two-arm-pick-place", &out);
    let s = common::scenario("two-arm-pick-place");
    let start: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q_start.clone()).collect();
    let collisions = |q: &Vec<Vec<f64>>| -> Vec<(String, String)> {
        let v = common::mujoco_script(
            &python,
            "contact_check.py",
            &["--job", job.to_str().unwrap()],
            Some(&serde_json::json!({ "q": q })),
        );
        v["collisions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["a"].as_str().unwrap().to_string(),
                    c["b"].as_str().unwrap().to_string(),
                )
            })
            .collect()
    };
    assert_eq!(collisions(&start), Vec::<(String, String)>::new());
    let mut low = start.clone();
    low[0][1] += 0.5;
    let hit = collisions(&low);
    println!("{hit:?}");
    for link in ["wrist_1_link", "wrist_2_link", "wrist_3_link"] {
        assert!(
            hit.iter()
                .any(|(a, b)| a.starts_with(&format!("arm0_{link}")) && b == "table"),
            "{link} against the table: {hit:?}"
        );
    }
    assert!(
        hit.iter()
            .all(|(a, b)| a.starts_with("arm0_") && !b.starts_with("arm")),
        "only arm 0, against the cell: {hit:?}"
    );
    std::fs::remove_dir_all(&out).ok();
}
