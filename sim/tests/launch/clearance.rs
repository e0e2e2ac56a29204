//! The clearance monitor over Zenoh: `sim launch` of two-arm-carry with its box's size
//! and a post in the way of its carry — the coordinator, a process of its own, sees
//! the arms only through their states, slows the reference as the box closes in (its
//! recorded status says how much) and stops the cell before it touches, in the
//! world's truth (`docs/safety.md`). And an obstacle declared at run time with `coop
//! obstacle` against a launched service: answered, checked, recorded.

use coop_protocol::task::TaskOutcome;

use crate::common;

/// Per message of `topic` in the record at `path`, its JSON.
fn messages(path: &std::path::Path, topic: &str) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

#[test]
fn over_zenoh_a_reference_pushed_at_a_post_is_stopped_before_it_touches() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-clearance");
    std::fs::create_dir_all(&out).unwrap();
    let text = common::scenario_variant("two-arm-carry", "two-arm-post").replace(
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
    // Before it stopped, it slowed: the speed factor in the coordinator's statuses.
    let speeds: Vec<f64> = messages(&out.join("run.mcap"), "/coordinator/status")
        .iter()
        .filter_map(|s| s["clearance"]["speed"].as_f64())
        .collect();
    let slowest = speeds.iter().copied().fold(1.0, f64::min);
    println!(
        "{} statuses with clearance, slowest {slowest:.3}",
        speeds.len()
    );
    assert!(speeds.len() > 100, "{}", speeds.len());
    assert!(slowest < 0.5, "{slowest}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn over_zenoh_an_obstacle_declared_at_run_time_is_answered_checked_and_recorded() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-obstacle");
    let scenario = common::scenario_path("two-arm-pick-place");
    let mut launch = common::spawn_launch(&scenario, &out, &[]);
    let (endpoint, log) = common::coordinator_endpoint(&mut launch);
    let coop = common::coop_client(&scenario, &endpoint);
    std::thread::sleep(std::time::Duration::from_secs(5));
    // A crate high over the middle of the table, out of the shipped tasks' way.
    let declare = [
        "obstacle",
        "declare",
        "crate",
        "--box",
        "0.1,0.1,0.1",
        "--at",
        "0.45,0,0.68",
    ];
    let (code, text) = coop(&declare);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("accepted, closest `") && text.contains("[\"crate\"]"),
        "{text}"
    );
    // A carry that would rise into it is refused, naming it.
    let (code, text) = coop(&["task", "submit", "--carry-to", "0.45,0,0.55", "--no-place"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("collision") && text.contains("`crate`"),
        "{text}"
    );
    let (code, text) = coop(&[
        "obstacle", "declare", "flat", "--box", "0,1,1", "--at", "1,1,1",
    ]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("malformed") && text.contains("size"),
        "{text}"
    );
    let (code, text) = coop(&["obstacle", "remove", "crate"]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = coop(&["obstacle", "remove", "crate"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("no obstacle `crate` was declared"), "{text}");
    let (m, _) = common::finish_launch(launch, log, &out);
    let done = m
        .run
        .tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .count();
    assert_eq!(done, 2, "{:?}", m.run.tasks);
    // The coordinator recorded each declaration as an input (what `sim replay` feeds).
    let inputs = messages(&out.join("run.mcap"), "/coordinator/input");
    let declared = inputs
        .iter()
        .filter(|i| i.to_string().contains("\"obstacle\""))
        .count();
    assert_eq!(declared, 4, "{inputs:?}");
    std::fs::remove_dir_all(&out).ok();
}
