//! The cell from ROS 2: `sim launch two-arm-pick-place` with `coop-ros` attached, and
//! a ROS 2 node that is not ours (`zenoh-ros2-sdk`, Python, no ROS install) on the
//! bridge's ROS side. The node hears each arm's joint states (named as the robot
//! descriptions name them) and `/tf`, sees the arms move, publishes a goal pose for
//! the object, and the cell carries the box there: the task is accepted, ends done,
//! and the estimated object ends at the goal; a second goal, queued, is cancelled from
//! ROS by its id; a transient-local subscriber joining
//! late still gets an arm's robot description. Needs the Python of
//! `scripts/py-ros.sh`; without it the test is skipped and counted in the gate log.

use std::process::Command;

use crate::common;

/// A binary built beside `sim`.
fn beside_sim(name: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_BIN_EXE_sim")).with_file_name(name);
    assert!(
        p.exists(),
        "{} is not built (cargo build --workspace)",
        p.display()
    );
    p
}

#[test]
fn a_ros2_node_sees_the_cell_and_sends_it_a_goal() {
    let Some(python) = coop_testkit::python::with_modules(&["rosbags", "zenoh_ros2_sdk"]) else {
        coop_testkit::gate::skip(
            "launch::ros2",
            "a ROS 2 node hears the cell and its goal is carried out",
            "no Python with zenoh-ros2-sdk (scripts/py-ros.sh makes one)",
        );
        return;
    };
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-ros2");
    let scenario = common::scenario_path("two-arm-pick-place");
    let mut launch = common::spawn_launch(&scenario, &out, &["--no-record", "--duration", "40"]);
    let (endpoint, log) = common::coordinator_endpoint(&mut launch);
    let ros_side = coop_testkit::ports::free_endpoint();
    let port = ros_side.rsplit(':').next().unwrap().to_string();
    let bridge_log = out.join("coop-ros.log");
    let mut bridge = coop_testkit::children::Spawned::start(
        beside_sim("coop-ros").to_str().unwrap(),
        &[
            "--scenario".into(),
            scenario.display().to_string(),
            "--connect".into(),
            endpoint,
            "--low-latency".into(),
            "--ros-listen".into(),
            ros_side,
            "--duration".into(),
            "45".into(),
        ],
        &bridge_log,
    );
    // The goal: the box moved 15 cm along x on the table, from where the scenario's
    // second task puts it down (x = 0.30).
    let node = Command::new(python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../ros/tests/py/ros_node.py"
        ))
        .args([
            port.as_str(),
            "/two_arm_pick_place",
            "left,right",
            "0.45,0.0,0.35",
            "38",
        ])
        .arg(out.join("msg"))
        .output()
        .unwrap();
    let told = String::from_utf8_lossy(&node.stdout).to_string();
    let status = launch.wait().unwrap();
    bridge.child.kill().ok();
    bridge.child.wait().ok();
    let log = log.join().unwrap();
    println!("node: {told}\n{}", String::from_utf8_lossy(&node.stderr));
    assert!(status.success(), "sim launch failed:\n{log}");
    let heard: serde_json::Value = serde_json::from_str(told.trim()).unwrap_or_else(|e| {
        panic!(
            "{e}: {told}\n{}",
            coop_testkit::children::log_tail(&bridge_log, 20)
        )
    });
    for arm in ["left", "right"] {
        let j = &heard["joint_states"][arm];
        assert!(j["count"].as_u64().unwrap() > 100, "{j}");
        assert_eq!(j["names"][0], format!("{arm}/shoulder_pan_joint"), "{j}");
        // The arms moved the box: each joint state differs from the first heard.
        assert!(j["moved_rad"].as_f64().unwrap() > 0.1, "{j}");
    }
    assert!(heard["tf"].as_u64().unwrap() > 100, "{heard}");
    assert_eq!(heard["goal_sent"], true, "{heard}");
    let outcomes = heard["outcomes"].as_array().unwrap();
    let id = outcomes
        .iter()
        .find_map(|o| {
            (o["goal"]["outcome"] == "accepted").then(|| o["goal"]["id"].as_u64().unwrap())
        })
        .unwrap_or_else(|| panic!("the goal was not accepted: {outcomes:?}"));
    let ended = outcomes
        .iter()
        .find(|o| o["ended"]["id"] == id)
        .unwrap_or_else(|| panic!("task {id} did not end in time: {outcomes:?}"));
    assert_eq!(ended["ended"]["outcome"], "done", "{ended}");
    // A second goal, queued behind the first, cancelled from ROS by its id.
    let second = outcomes
        .iter()
        .filter(|o| o["goal"]["outcome"] == "accepted")
        .map(|o| o["goal"]["id"].as_u64().unwrap())
        .nth(1)
        .unwrap_or_else(|| panic!("the second goal was not accepted: {outcomes:?}"));
    assert!(
        outcomes
            .iter()
            .any(|o| o["cancel"]["outcome"] == "accepted"),
        "{outcomes:?}"
    );
    let cancelled = outcomes
        .iter()
        .find(|o| o["ended"]["id"] == second)
        .unwrap_or_else(|| panic!("task {second} did not end: {outcomes:?}"));
    assert_eq!(cancelled["ended"]["outcome"], "cancelled", "{cancelled}");
    // Joining long after the bridge told it once, a transient-local subscriber still
    // gets the left arm's robot description (from the publisher's cache).
    let d = &heard["late_description"];
    assert!(
        d["head"]
            .as_str()
            .is_some_and(|h| h.contains("<robot name=\"left\">")),
        "{d}"
    );
    assert!(d["chars"].as_u64().unwrap() > 1000, "{d}");
    let at: Vec<f64> = serde_json::from_value(heard["object"].clone()).unwrap();
    let miss = ((at[0] - 0.45).powi(2) + at[1].powi(2) + (at[2] - 0.35).powi(2)).sqrt();
    assert!(
        miss < 0.01,
        "the object ended at {at:?}, {miss} m from the goal"
    );
}
