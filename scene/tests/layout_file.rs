//! `docs/foxglove-layout.json` opens panels on what the view really publishes: every
//! topic it names is one of the view's, and every plotted field exists in `/errors`.

use coop_scene::topics::{ERRORS, topics};
use coop_scene::{CellGeometry, ViewErrors};

fn strings<'a>(v: &'a serde_json::Value, key: &str, out: &mut Vec<&'a str>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str() == key, x.as_str()) {
                    (true, Some(s)) => out.push(s),
                    _ => strings(x, key, out),
                }
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| strings(x, key, out)),
        _ => {}
    }
}

#[test]
fn the_layout_names_only_the_views_topics_and_fields() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let text = std::fs::read_to_string(format!("{root}/docs/foxglove-layout.json")).unwrap();
    let layout: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
    let scenario =
        coop_scenario::Scenario::load(format!("{root}/config/scenarios/two-arm-carry.toml"))
            .unwrap();
    let names: Vec<String> = topics(&CellGeometry::from_scenario(&scenario))
        .into_iter()
        .map(|t| t.name)
        .collect();
    // A full /errors message of that cell (simulation: every optional field present).
    let errors = serde_json::to_value(ViewErrors {
        task_time: 1.0,
        position_error_mm: [0.0; 3],
        orientation_error_mrad: [0.0; 3],
        object_error_mm: Some([0.0; 3]),
        internal: vec![[0.0; 6]],
        internal_desired: vec![[0.0; 6]],
        torque_ratio: Some(vec![0.0; 2]),
    })
    .unwrap();
    let (mut paths, mut topics_named) = (Vec::new(), Vec::new());
    strings(&layout["configById"], "value", &mut paths);
    strings(&layout["configById"], "topicPath", &mut topics_named);
    assert!(paths.len() >= 10, "{paths:?}");
    for p in paths {
        let (topic, field) = p.split_once('.').expect("topic.field");
        assert_eq!(topic, ERRORS, "{p}");
        // `a.b[0][1]` → the JSON pointer `/a/b/0/1`.
        let pointer = format!(
            "/{}",
            field.replace('[', "/").replace(']', "").replace('.', "/")
        );
        assert!(
            errors.pointer(&pointer).is_some(),
            "{p}: no {pointer} in {errors}"
        );
    }
    for t in topics_named {
        assert!(names.iter().any(|n| n == t), "{t} is not one of {names:?}");
    }
    let three_d = &layout["configById"]["3D!coopcell"]["topics"];
    for t in ["/tf", "/scene"] {
        assert_eq!(three_d[t]["visible"], true, "{t}");
    }
}
