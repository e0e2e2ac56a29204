//! The `arm-model` binary: JSON shape and values, readable output, one-line errors
//! with exit code 2.

mod common;

use std::process::Command;

use common::*;
use serde_json::Value;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_arm-model"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn path(name: &str) -> String {
    config(name).to_string_lossy().into_owned()
}

#[test]
fn json_output_has_the_documented_shape_and_the_library_values() {
    let q = "0.1,-1.2,1.3,-0.4,0.9,0.2";
    let (code, out, err) = run(&[
        "--urdf",
        &path("ur5.urdf"),
        "--tip",
        "tool0",
        "--q",
        q,
        "--qd",
        "0.1,0,0,0,0.2,0",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["dof"], 6);
    assert_eq!(v["pose"]["position"].as_array().unwrap().len(), 3);
    assert_eq!(v["pose"]["rotation"].as_array().unwrap().len(), 3);
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(v["jacobian"][0].as_array().unwrap().len(), 6);
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 6);
    assert_eq!(v["lambda"].as_array().unwrap().len(), 6);
    let arm = updated(
        &ur5_urdf(),
        &[0.1, -1.2, 1.3, -0.4, 0.9, 0.2],
        &[0.1, 0.0, 0.0, 0.0, 0.2, 0.0],
    );
    for i in 0..6 {
        assert!((v["gravity"][i].as_f64().unwrap() - arm.gravity_torques()[i]).abs() < 1e-12);
        assert!((v["coriolis"][i].as_f64().unwrap() - arm.coriolis_torques()[i]).abs() < 1e-12);
        for j in 0..6 {
            assert!((v["jacobian"][i][j].as_f64().unwrap() - arm.jacobian()[(i, j)]).abs() < 1e-12);
            assert!(
                (v["mass_matrix"][i][j].as_f64().unwrap() - arm.mass_matrix()[(i, j)]).abs()
                    < 1e-12
            );
        }
    }
    let r = arm.tip_pose().rotation.to_rotation_matrix();
    assert!(
        (v["pose"]["rotation"][0][1].as_f64().unwrap() - r[(0, 1)]).abs() < 1e-12,
        "row-major"
    );
}

#[test]
fn singular_configuration_prints_null_lambda() {
    let (code, out, _) = run(&[
        "--arm",
        &path("ur5.toml"),
        "--q",
        "0,-1,1.2,0,0,0",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(v["lambda"].is_null());
}

#[test]
fn readable_output_names_every_section() {
    let (code, out, _) = run(&["--arm", &path("panda.toml"), "--q", "0,0,0,-1.5,0,1.5,0"]);
    assert_eq!(code, 0);
    for section in [
        "tip position",
        "jacobian",
        "mass matrix",
        "gravity torques",
        "coriolis torques",
        "task-space inertia",
    ] {
        assert!(out.contains(section), "missing {section}:\n{out}");
    }
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let (code, out, err) = run(args);
    assert_eq!(code, 2, "exit code for {args:?}: stdout {out} stderr {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(needle), "`{needle}` not in: {err}");
}

#[test]
fn bad_arguments_give_one_line_errors_and_exit_code_2() {
    assert_one_line_error(
        &["--arm", &path("ur5.toml"), "--q", "0,0,0"],
        "UR5 has 6 joints, got 3 values",
    );
    assert_one_line_error(
        &["--arm", &path("ur5.toml"), "--q", "0,0,0,0,0,x"],
        "`x` is not a finite number",
    );
    assert_one_line_error(
        &[
            "--arm",
            &path("ur5.toml"),
            "--q",
            "0,0,0,0,0,0",
            "--qd",
            "1",
        ],
        "--qd",
    );
    assert_one_line_error(
        &[
            "--urdf",
            &path("ur5.urdf"),
            "--tip",
            "hand",
            "--q",
            "0,0,0,0,0,0",
        ],
        "unknown link `hand`",
    );
    assert_one_line_error(
        &["--arm", "no/such/file.toml", "--q", "0"],
        "no/such/file.toml",
    );
    assert_one_line_error(
        &["--urdf", &path("puma560.toml"), "--tip", "x", "--q", "0"],
        "not a valid URDF",
    );
    assert_one_line_error(&["--arm", &path("ur5.urdf"), "--q", "0"], "ur5.urdf");
    assert_one_line_error(&["--q", "0"], "required");
    assert_one_line_error(
        &["--urdf", &path("ur5.urdf"), "--q", "0,0,0,0,0,0"],
        "--tip",
    );
}
