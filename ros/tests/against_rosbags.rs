//! Every message type's CDR bytes and type hash, against `rosbags` (an independent
//! ROS 2 serializer, Python): rosbags decodes coop's bytes to the same values,
//! encodes those values to the same bytes, and hashes each type to the same REP-2016
//! hash. Needs a Python with rosbags (`scripts/py-ros.sh` makes `target/py-ros`; CI
//! runs it): without one the check is skipped and the skip counted in the gate log.

use std::io::Write;
use std::process::{Command, Stdio};

use coop_ros::cdr::encode;
use coop_ros::msgs::*;
use coop_ros::types::{self, Definition};
use serde::Serialize;

fn case<T: Serialize>(d: Definition, msg: &T) -> serde_json::Value {
    let hex: String = encode(msg).iter().map(|b| format!("{b:02x}")).collect();
    serde_json::json!({
        "type": d.name,
        "hash": d.rihs01(),
        "cdr": hex,
        "values": serde_json::to_value(msg).unwrap(),
    })
}

fn header(frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: 1_766_400_000,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

fn cases() -> Vec<serde_json::Value> {
    let v = |x, y, z| Vector3 { x, y, z };
    let q = Quaternion {
        x: 0.1,
        y: -0.2,
        z: 0.3,
        w: 0.927,
    };
    let transform = TransformStamped {
        header: header("world"),
        child_frame_id: "arm0/base".into(),
        transform: Transform {
            translation: v(0.5, -0.25, 0.0),
            rotation: q,
        },
    };
    let wrench = Wrench {
        force: v(1.5, -2.0, 30.25),
        torque: v(0.01, 0.0, -0.5),
    };
    let pose = Pose {
        position: Point {
            x: 0.4,
            y: 0.0,
            z: 0.3,
        },
        orientation: q,
    };
    vec![
        case(types::TIME, &header("").stamp),
        case(types::HEADER, &header("odd length")),
        case(
            types::STRING,
            &StringMsg {
                data: "<robot name=\"ur5\"/>".into(),
            },
        ),
        case(
            types::JOINT_STATE,
            &JointState {
                header: header("arm0/base"),
                name: (1..=6).map(|i| format!("arm0/joint{i}")).collect(),
                position: vec![0.0, -1.57, 1.2, -0.5, 1.57, 0.25],
                velocity: vec![],
                effort: vec![0.5; 6],
            },
        ),
        case(types::VECTOR3, &v(1.0, 2.0, 3.0)),
        case(types::QUATERNION, &q),
        case(types::TRANSFORM, &transform.transform),
        case(types::TRANSFORM_STAMPED, &transform),
        case(
            types::TF_MESSAGE,
            &TfMessage {
                transforms: vec![transform.clone(), transform],
            },
        ),
        case(types::WRENCH, &wrench),
        case(
            types::WRENCH_STAMPED,
            &WrenchStamped {
                header: header("world"),
                wrench,
            },
        ),
        case(types::POINT, &pose.position),
        case(types::POSE, &pose),
        case(
            types::POSE_STAMPED,
            &PoseStamped {
                header: header("world"),
                pose,
            },
        ),
        case(
            types::KEY_VALUE,
            &KeyValue {
                key: "rtt_us".into(),
                value: "212".into(),
            },
        ),
        case(
            types::DIAGNOSTIC_ARRAY,
            &DiagnosticArray {
                header: header(""),
                status: vec![
                    DiagnosticStatus {
                        level: DiagnosticStatus::WARN,
                        name: "coop/cell".into(),
                        message: "holding".into(),
                        hardware_id: "two_arm".into(),
                        values: vec![KeyValue {
                            key: "phase".into(),
                            value: "carry".into(),
                        }],
                    },
                    DiagnosticStatus::default(),
                ],
            },
        ),
    ]
}

#[test]
fn every_type_encodes_and_hashes_as_rosbags_does() {
    let all = cases();
    // Every definition is checked, nested ones included.
    assert_eq!(
        all.len(),
        types::ALL.len() - 1,
        "one case per type but DiagnosticStatus (inside the array)"
    );
    let Some(python) = coop_testkit::python::with_modules(&["rosbags", "numpy"]) else {
        coop_testkit::gate::skip(
            "coop-ros::against_rosbags",
            "CDR bytes and type hashes equal rosbags'",
            "no Python with rosbags (scripts/py-ros.sh makes one)",
        );
        return;
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/rosbags_check.py");
    let mut child = Command::new(python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&all).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let told = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{told}");
    assert!(out.status.success(), "{told}");
    assert_eq!(
        told.lines().filter(|l| l.ends_with("equal")).count(),
        all.len(),
        "{told}"
    );
}
