//! The topics a view publishes, their schemas, and a frame's messages encoded for
//! them — one table for the live server and the records.

use std::borrow::Cow;

use foxglove::Encode;
use foxglove::messages::{FrameTransforms, JointStates, SceneUpdate};

use crate::geometry::CellGeometry;
use crate::view_frame::{ViewErrors, ViewFrame};

/// The frame tree.
pub const TF: &str = "/tf";
/// The shapes, arrows, paths and text.
pub const SCENE: &str = "/scene";
/// The errors of the report, for plots.
pub const ERRORS: &str = "/errors";

/// Arm `i`'s joint states (its joint names, positions; efforts in simulation).
pub fn joints_topic(i: usize) -> String {
    format!("/joints/{i}")
}

/// One topic and how its messages are written.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// Its name.
    pub name: String,
    /// Its schema's name (`foxglove.FrameTransforms`, …).
    pub schema_name: String,
    /// How the schema is written (`protobuf`: a FileDescriptorSet; `jsonschema`).
    pub schema_encoding: &'static str,
    /// The schema.
    pub schema: Cow<'static, [u8]>,
    /// How messages are written (`protobuf`, `json`).
    pub message_encoding: &'static str,
}

fn foxglove_topic<T: Encode>(name: String) -> Topic {
    let schema = T::get_schema().expect("Foxglove's well-known types carry their schema");
    Topic {
        name,
        schema_name: schema.name,
        schema_encoding: "protobuf",
        schema: schema.data,
        message_encoding: "protobuf",
    }
}

/// Every topic of `cell`'s view, in the order [`encode`] returns messages for them.
pub fn topics(cell: &CellGeometry) -> Vec<Topic> {
    let mut out = vec![
        foxglove_topic::<FrameTransforms>(TF.into()),
        foxglove_topic::<SceneUpdate>(SCENE.into()),
        Topic {
            name: ERRORS.into(),
            schema_name: "coop.ViewErrors".into(),
            schema_encoding: "jsonschema",
            schema: Cow::Owned(
                serde_json::to_vec(&schemars::schema_for!(ViewErrors)).expect("a schema"),
            ),
            message_encoding: "json",
        },
    ];
    out.extend((0..cell.arms.len()).map(|i| foxglove_topic::<JointStates>(joints_topic(i))));
    out
}

/// A frame's messages as (index into [`topics`], bytes); arms not heard from send
/// no joint states.
pub fn encode(frame: &ViewFrame) -> Vec<(usize, Vec<u8>)> {
    fn proto<T: Encode>(m: &T) -> Vec<u8> {
        let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(1024));
        m.encode(&mut buf).expect("a Vec grows as needed");
        buf
    }
    let mut out = vec![
        (0, proto(&frame.transforms)),
        (1, proto(&frame.scene)),
        (2, serde_json::to_vec(&frame.errors).expect("plain data")),
    ];
    for (i, j) in frame.joints.iter().enumerate() {
        if let Some(j) = j {
            out.push((3 + i, proto(j)));
        }
    }
    out
}
