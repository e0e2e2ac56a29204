//! The closest checked pair in the picture: the status's clearance becomes a segment
//! between its closest points with its label, and a line of the status text.

use coop_protocol::CoordinatorStatus;
use coop_scene::{CellGeometry, Scene};

fn status() -> CoordinatorStatus {
    let identity =
        serde_json::json!({ "position": [0.3, 0.0, 0.35], "orientation": [1.0, 0.0, 0.0, 0.0] });
    serde_json::from_value(serde_json::json!({
        "version": 1, "time_ns": 5, "task_time": 0.0, "mode": "running", "holds": 0,
        "links": [], "absolute_pose": identity, "reference_pose": identity,
        "e_a": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "v_a": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "y": [], "h_r_object": [], "h_r_desired": [], "alpha": [],
        "clearance": { "speed": 0.4, "pairs": [
            { "class": "arms", "distance": 0.3, "exact": false, "a": "arm 0 wrist_3_link",
              "b": "arm 1 wrist_3_link", "points": [[0.3, -0.2, 0.35], [0.3, 0.2, 0.35]] },
            { "class": "environment", "distance": 0.0312, "exact": true, "a": "arm 0 wrist_3_link",
              "b": "table", "points": [[0.27, -0.22, 0.2812], [0.27, -0.22, 0.25]] }
        ] }
    }))
    .unwrap()
}

#[test]
fn the_closest_pair_is_drawn_between_its_points_and_named() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-pick-place.toml"
    );
    let scenario = coop_scenario::Scenario::load(path).unwrap();
    let mut scene = Scene::new(CellGeometry::from_scenario(&scenario));
    let frame = scene.frame(5, &status(), None);
    let e = frame
        .scene
        .entities
        .iter()
        .find(|e| e.id == "clearance")
        .expect("a clearance entity");
    let points: Vec<[f64; 3]> = e.lines[0].points.iter().map(|p| [p.x, p.y, p.z]).collect();
    assert_eq!(points, [[0.27, -0.22, 0.2812], [0.27, -0.22, 0.25]]);
    assert_eq!(e.texts[0].text, "arm 0 wrist_3_link — table: 31.2 mm");
    let text = &frame
        .scene
        .entities
        .iter()
        .find(|e| e.id == "status")
        .unwrap()
        .texts[0]
        .text;
    assert!(
        text.contains("closest: arm 0 wrist_3_link — table: 31.2 mm, speed 40 %"),
        "{text}"
    );
}
