//! `run.mcap` replays in 3D: the view's channels carry Foxglove's schemas
//! (FileDescriptorSets), their messages decode with those schemas alone, one
//! transform per link and frame, at the stated rate, and each arm's tool sits on its
//! grasp of the estimated object.

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use prost_reflect::{DescriptorPool, DynamicMessage, ReflectMessage, Value};

use crate::common::*;

fn field<'a>(m: &'a DynamicMessage, name: &str) -> std::borrow::Cow<'a, Value> {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("{} has no field {name}", m.descriptor().full_name()))
}

fn f64_of(m: &DynamicMessage, name: &str) -> f64 {
    field(m, name).as_f64().unwrap()
}

fn message_of(m: &DynamicMessage, name: &str) -> DynamicMessage {
    field(m, name).as_message().unwrap().clone()
}

fn isometry(t: &DynamicMessage) -> Isometry3<f64> {
    let (v, r) = (message_of(t, "translation"), message_of(t, "rotation"));
    Isometry3::from_parts(
        Translation3::new(f64_of(&v, "x"), f64_of(&v, "y"), f64_of(&v, "z")),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f64_of(&r, "w"),
            f64_of(&r, "x"),
            f64_of(&r, "y"),
            f64_of(&r, "z"),
        )),
    )
}

#[test]
fn the_record_carries_the_3d_view_decodable_with_its_own_schemas() {
    let out = temp_out("record-3d");
    sim_run("two-arm-carry", &["--duration", "2"], &out);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut frames: BTreeMap<String, Vec<(u64, DynamicMessage)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        if schema.encoding != "protobuf" {
            continue;
        }
        assert_eq!(m.channel.message_encoding, "protobuf");
        // Only what the file holds: the schema's descriptor set, and its name.
        let pool = DescriptorPool::decode(schema.data.as_ref()).expect("a FileDescriptorSet");
        let d = pool
            .get_message_by_name(&schema.name)
            .unwrap_or_else(|| panic!("{} is not in its own schema", schema.name));
        let msg = DynamicMessage::decode(d, m.data.as_ref()).expect("decodes with its schema");
        frames
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, msg));
    }
    let scenario = sim::Scenario::load(scenario_path("two-arm-carry")).unwrap();
    let topics: Vec<&str> = frames.keys().map(|s| s.as_str()).collect();
    assert_eq!(topics, ["/joints/0", "/joints/1", "/scene", "/tf"]);
    let schema_of = |topic: &str| frames[topic][0].1.descriptor().full_name().to_string();
    assert_eq!(schema_of("/tf"), "foxglove.FrameTransforms");
    assert_eq!(schema_of("/scene"), "foxglove.SceneUpdate");
    assert_eq!(schema_of("/joints/0"), "foxglove.JointStates");

    // The stated rate: 25 frames per second of the cell's time, 40 ms apart.
    let tf = &frames["/tf"];
    assert!((49..=51).contains(&tf.len()), "{} frames in 2 s", tf.len());
    for w in tf.windows(2) {
        let dt = w[1].0 - w[0].0;
        assert!(
            (39_000_000..=41_000_000).contains(&dt),
            "frames {dt} ns apart"
        );
    }

    // One transform per link and frame, every frame.
    let mut expected: Vec<String> = ["object/estimated", "object/reference", "object/true"]
        .map(String::from)
        .to_vec();
    for a in &scenario.arms {
        expected.push(format!("{}/base", a.name));
        expected.extend((1..=a.model.dof()).map(|i| format!("{}/link{i}", a.name)));
        expected.push(format!("{}/tool", a.name));
        expected.push(format!("{}/grasp", a.name));
    }
    expected.sort();
    for (t, msg) in tf {
        let transforms = field(msg, "transforms");
        let list = transforms.as_list().unwrap();
        let mut children: Vec<String> = list
            .iter()
            .map(|t| {
                field(t.as_message().unwrap(), "child_frame_id")
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .collect();
        children.sort();
        assert_eq!(children, expected, "at {t} ns");
        // Each tool on its grasp of the estimated object (within the grasps' give).
        let mut world: HashMap<String, Isometry3<f64>> =
            HashMap::from([("world".to_string(), Isometry3::identity())]);
        for _ in 0..list.len() {
            for t in list {
                let t = t.as_message().unwrap();
                let parent = field(t, "parent_frame_id").as_str().unwrap().to_string();
                let child = field(t, "child_frame_id").as_str().unwrap().to_string();
                if let Some(p) = world.get(&parent).copied() {
                    world.entry(child).or_insert(p * isometry(t));
                }
            }
        }
        for a in &scenario.arms {
            let (tool, grasp) = (
                world[&format!("{}/tool", a.name)],
                world[&format!("{}/grasp", a.name)],
            );
            let gap = (tool.translation.vector - grasp.translation.vector).norm();
            assert!(
                gap < 2e-3,
                "{}: tool {gap} m from its grasp at {t} ns",
                a.name
            );
        }
    }

    // The scene: shapes on every body and the base, the object three ways, forces.
    let (_, scene) = &frames["/scene"][frames["/scene"].len() / 2];
    let entities = field(scene, "entities");
    let ids: Vec<String> = entities
        .as_list()
        .unwrap()
        .iter()
        .map(|e| {
            field(e.as_message().unwrap(), "id")
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    for a in &scenario.arms {
        for b in 1..=a.model.dof() {
            let id = format!("{}/link{b}/shapes", a.name);
            assert!(ids.contains(&id), "{id} in {ids:?}");
        }
    }
    for id in [
        "object/true",
        "object/estimated",
        "object/reference",
        "forces",
        "paths",
        "status",
    ] {
        assert!(ids.iter().any(|i| i == id), "{id} in {ids:?}");
    }
    // The plots' channel is JSON beside them, at the same rate.
    let errors = mcap::MessageStream::new(&bytes)
        .unwrap()
        .filter_map(|m| m.ok())
        .filter(|m| m.channel.topic == "/errors")
        .count();
    assert_eq!(errors, tf.len());
    std::fs::remove_dir_all(&out).ok();
}
