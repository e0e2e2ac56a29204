//! The clearance monitor over Zenoh: `sim launch` of two-arm-carry with its box's size
//! and a post in the way of its carry — the coordinator, a process of its own, sees
//! the arms only through their states, slows the reference as the box closes in and
//! stops the cell before it touches, in the world's truth (`docs/safety.md`).

use crate::common;

#[test]
fn over_zenoh_a_reference_pushed_at_a_post_is_stopped_before_it_touches() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-clearance");
    std::fs::create_dir_all(&out).unwrap();
    let shipped = common::scenario_path("two-arm-carry");
    let arms = shipped.parent().unwrap().join("../arms/ur5.urdf");
    let text = std::fs::read_to_string(&shipped)
        .unwrap()
        .replace(
            "\"../arms/ur5.urdf\"",
            &format!("{:?}", arms.canonicalize().unwrap()),
        )
        .replace("name = \"two-arm-carry\"", "name = \"two-arm-post\"")
        .replace(
            "pose = { xyz = [0.30, 0.0, 0.35] }",
            "pose = { xyz = [0.30, 0.0, 0.35] }\nsize = [0.3, 0.4, 0.2]",
        );
    let file = out.join("two-arm-post.toml");
    std::fs::write(
        &file,
        format!(
            "{text}\n[[obstacles]]\nname = \"post\"\nshape = \"cylinder\"\nradius = 0.02\n\
             length = 0.6\npose = {{ xyz = [0.74, 0.0, 0.3] }}\n"
        ),
    )
    .unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("launch")
        .arg(&file)
        .args(["--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // A tripped launch says so and fails, its outputs written.
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(
        stderr.contains("the cell tripped (clearance: `post`"),
        "{stderr}"
    );
    let m: sim::launch::LaunchMetrics =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let trip = m.trip.clone().unwrap_or_default();
    println!("trip: {trip}; world: {:?}", m.run.clearance);
    assert!(
        trip.starts_with("clearance:") && trip.contains("`post`"),
        "{trip}"
    );
    let c = m.run.clearance.expect("the world measured clearance");
    assert_eq!(c.collisions, 0, "{c:?}");
    assert!(c.min_clearance_m > 0.0, "{c:?}");
}
