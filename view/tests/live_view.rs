//! The live view end to end: a status published on Zenoh reaches a WebSocket client
//! of the view's Foxglove server, whose frames put every link where forward
//! kinematics (the arm model's own per-cycle path) puts it.

use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use arm_dynamics::ArmDynamics;
use coop_link::ZenohArgs;
use coop_protocol::keys::CellKeys;
use coop_protocol::{ArmStatus, CoordinatorStatus, Pose};
use coop_scene::CellGeometry;
use coop_scene::frames::{WORLD, link_frame, tool_frame};
use foxglove::Decode;
use foxglove::messages::{FrameTransform, FrameTransforms, SceneUpdate};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use zenoh::Wait;

type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

fn status_with(q: &[Vec<f64>]) -> CoordinatorStatus {
    let pose = Pose::from_isometry(&Isometry3::translation(0.3, 0.0, 0.35));
    CoordinatorStatus {
        version: coop_protocol::PROTOCOL_VERSION,
        time_ns: 1,
        task_time: 0.5,
        mode: coop_protocol::CellMode::Running,
        holds: 0,
        links: Vec::new(),
        absolute_pose: pose,
        reference_pose: pose,
        e_a: [0.0; 6],
        v_a: [0.0; 6],
        y: Vec::new(),
        h_r_object: vec![[0.0, -20.0, 0.0, 0.0, 0.0, 0.0]],
        h_r_desired: vec![[0.0, -20.0, 0.0, 0.0, 0.0, 0.0]],
        alpha: Vec::new(),
        traffic: Default::default(),
        trip: None,
        hold: None,
        phase: coop_protocol::task::Phase::Carry,
        task: None,
        gains: None,
        arms: q
            .iter()
            .map(|q| {
                Some(ArmStatus {
                    q: q.clone(),
                    wrench: [0.0, 10.0, 0.0, 0.0, 0.0, 0.0],
                    mode: coop_protocol::AgentMode::Following,
                    pose: None,
                })
            })
            .collect(),
        clearance: None,
        calibration: None,
    }
}

fn connect(port: u16) -> Socket {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).expect("the view's server accepts a client");
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    }
    ws
}

/// Reads the server's advertisements until `topics` are all known: topic → channel id.
fn advertised(ws: &mut Socket, topics: &[&str]) -> HashMap<String, u64> {
    let mut ids = HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while topics.iter().any(|t| !ids.contains_key(*t)) {
        assert!(Instant::now() < deadline, "advertised so far: {ids:?}");
        if let Message::Text(t) = ws.read().expect("the server talks") {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    ids.insert(
                        c["topic"].as_str().unwrap().to_string(),
                        c["id"].as_u64().unwrap(),
                    );
                }
            }
        }
    }
    ids
}

fn iso(t: &FrameTransform) -> Isometry3<f64> {
    let (v, r) = (t.translation.unwrap(), t.rotation.unwrap());
    Isometry3::from_parts(
        Translation3::new(v.x, v.y, v.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// Every frame's world pose, composed from the parent → child transforms.
fn world_poses(tf: &FrameTransforms) -> HashMap<String, Isometry3<f64>> {
    let mut out = HashMap::from([(WORLD.to_string(), Isometry3::identity())]);
    for _ in 0..tf.transforms.len() {
        for t in &tf.transforms {
            if let Some(parent) = out.get(&t.parent_frame_id).copied() {
                out.entry(t.child_frame_id.clone())
                    .or_insert(parent * iso(t));
            }
        }
    }
    out
}

#[test]
fn a_websocket_client_sees_every_link_where_forward_kinematics_puts_it() {
    let scenario =
        coop_scenario::Scenario::load(coop_testkit::paths::config("scenarios/two-arm-carry.toml"))
            .unwrap();
    let cell = CellGeometry::from_scenario(&scenario);
    let server = coop_view::ViewServer::start(&cell, "127.0.0.1", 0).unwrap();
    let port = server.port();
    let endpoint = coop_testkit::ports::free_endpoint();
    let zenoh = |listen: bool| ZenohArgs {
        listen: if listen {
            vec![endpoint.clone()]
        } else {
            vec![]
        },
        connect: if listen {
            vec![]
        } else {
            vec![endpoint.clone()]
        },
        ..ZenohArgs::default()
    };
    let view_session = zenoh(true).open().unwrap();
    let keys = CellKeys::new("coop", &scenario.name).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stats = std::thread::scope(|s| {
        let (k, st, session, server, cell) = (
            keys.clone(),
            stop.clone(),
            &view_session,
            &server,
            cell.clone(),
        );
        let view = s.spawn(move || {
            coop_view::run(
                session,
                &k,
                cell,
                server,
                50.0,
                Some(Duration::from_secs(30)),
                move || st.load(std::sync::atomic::Ordering::Relaxed),
            )
        });
        let mut ws = connect(port);
        let ids = advertised(&mut ws, &["/tf", "/scene", "/errors", "/joints/0"]);
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": ids["/tf"]}, {"id": 2, "channelId": ids["/scene"]}]});
        ws.send(Message::Text(sub.to_string().into())).unwrap();

        // The coordinator's side: two configurations, published like its status.
        let coordinator = zenoh(false).open().unwrap();
        let publisher = coordinator.declare_publisher(keys.status()).wait().unwrap();
        let configurations = [
            vec![scenario.arms[0].q0.clone(), scenario.arms[1].q0.clone()],
            vec![
                vec![0.3, -1.2, 1.5, -0.4, 1.0, 2.0],
                vec![-0.5, -1.9, 2.1, 0.2, 1.4, -0.3],
            ],
        ];
        let mut checked = 0;
        let mut scene_seen = false;
        for q in &configurations {
            let mut buf = Vec::new();
            coop_protocol::wire::encode(&status_with(q), &mut buf);
            let deadline = Instant::now() + Duration::from_secs(20);
            let mut matched = false;
            while !matched {
                assert!(Instant::now() < deadline, "no frame of configuration {q:?}");
                publisher.put(buf.clone()).wait().unwrap();
                let Message::Binary(b) = ws.read().expect("frames arrive") else {
                    continue;
                };
                // Foxglove's message data: op 1, subscription id, log time, payload.
                assert_eq!(b[0], 1, "message data");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let payload = &b[13..];
                if sub == 2 {
                    let scene = SceneUpdate::decode(payload).expect("a SceneUpdate");
                    assert!(scene.entities.iter().any(|e| e.id == "left/link2/shapes"));
                    assert!(scene.entities.iter().any(|e| e.id == "object/estimated"));
                    scene_seen = true;
                    continue;
                }
                let tf = FrameTransforms::decode(payload).expect("FrameTransforms");
                let poses = world_poses(&tf);
                let mut all = true;
                for (arm, q) in scenario.arms.iter().zip(q) {
                    let mut d = ArmDynamics::new(arm.model.clone());
                    d.update(q, &vec![0.0; q.len()]).unwrap();
                    for i in 0..q.len() {
                        let p = poses[&link_frame(&arm.name, i)];
                        let fk = d.body_pose(i);
                        all &= (p.translation.vector - fk.translation.vector).norm() < 1e-9
                            && p.rotation.angle_to(&fk.rotation) < 1e-9;
                    }
                    let tool = poses[&tool_frame(&arm.name)];
                    all &=
                        (tool.translation.vector - d.tip_pose().translation.vector).norm() < 1e-9;
                }
                // An earlier configuration's frame may still be in flight: wait for this one.
                matched = all;
            }
            checked += 1;
        }
        assert!(scene_seen, "the scene topic was delivered too");
        assert_eq!(server.clients(), 1);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let stats = view.join().unwrap().unwrap();
        coordinator.close().wait().unwrap();
        (checked, stats)
    });
    assert_eq!(stats.0, 2);
    assert!(
        stats.1.frames >= 2 && stats.1.undecodable == 0,
        "{:?}",
        stats.1
    );
    view_session.close().wait().unwrap();
}
