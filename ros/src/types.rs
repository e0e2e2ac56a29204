//! Type names and type hashes. Each message's definition is written once here as its
//! fields (the `.msg` files of ROS 2 Jazzy, constants left out as the hash leaves
//! them out), and its REP-2016 hash (`RIHS01_<sha256>`) is computed from them: the
//! type description — the type and every type it refers to, by name — as JSON in the
//! layout `rosidl` hashes, SHA-256 over it.

use sha2::{Digest, Sha256};

/// A field's element type (`type_interfaces/msg/FieldType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// `int32` (type id 6).
    Int32,
    /// `uint32` (7).
    Uint32,
    /// `float64` (11).
    Float64,
    /// `byte` (16).
    Byte,
    /// `string` (17).
    String,
    /// Another message, by its full name (1).
    Nested(&'static str),
}

impl Element {
    fn type_id(self) -> u8 {
        match self {
            Element::Nested(_) => 1,
            Element::Int32 => 6,
            Element::Uint32 => 7,
            Element::Float64 => 11,
            Element::Byte => 16,
            Element::String => 17,
        }
    }
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    /// One.
    One,
    /// An unbounded sequence (`T[]`: the type id + 144).
    Sequence,
}

/// One field of a message definition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: &'static str,
    /// Its element type.
    pub element: Element,
    /// One or a sequence.
    pub count: Count,
}

const fn one(name: &'static str, element: Element) -> Field {
    Field {
        name,
        element,
        count: Count::One,
    }
}

const fn seq(name: &'static str, element: Element) -> Field {
    Field {
        name,
        element,
        count: Count::Sequence,
    }
}

/// A message definition: its full name (`pkg/msg/Type`) and fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Definition {
    /// `package/msg/Type`.
    pub name: &'static str,
    /// Fields, in order.
    pub fields: &'static [Field],
}

use Element::{Byte, Float64, Int32, Nested, String as Str, Uint32};

/// `builtin_interfaces/msg/Time`.
pub const TIME: Definition = Definition {
    name: "builtin_interfaces/msg/Time",
    fields: &[one("sec", Int32), one("nanosec", Uint32)],
};
/// `std_msgs/msg/Header`.
pub const HEADER: Definition = Definition {
    name: "std_msgs/msg/Header",
    fields: &[
        one("stamp", Nested("builtin_interfaces/msg/Time")),
        one("frame_id", Str),
    ],
};
/// `std_msgs/msg/String`.
pub const STRING: Definition = Definition {
    name: "std_msgs/msg/String",
    fields: &[one("data", Str)],
};
/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: Definition = Definition {
    name: "sensor_msgs/msg/JointState",
    fields: &[
        one("header", Nested("std_msgs/msg/Header")),
        seq("name", Str),
        seq("position", Float64),
        seq("velocity", Float64),
        seq("effort", Float64),
    ],
};
const XYZ: &[Field] = &[one("x", Float64), one("y", Float64), one("z", Float64)];
/// `geometry_msgs/msg/Vector3`.
pub const VECTOR3: Definition = Definition {
    name: "geometry_msgs/msg/Vector3",
    fields: XYZ,
};
/// `geometry_msgs/msg/Point`.
pub const POINT: Definition = Definition {
    name: "geometry_msgs/msg/Point",
    fields: XYZ,
};
/// `geometry_msgs/msg/Quaternion`.
pub const QUATERNION: Definition = Definition {
    name: "geometry_msgs/msg/Quaternion",
    fields: &[
        one("x", Float64),
        one("y", Float64),
        one("z", Float64),
        one("w", Float64),
    ],
};
/// `geometry_msgs/msg/Transform`.
pub const TRANSFORM: Definition = Definition {
    name: "geometry_msgs/msg/Transform",
    fields: &[
        one("translation", Nested("geometry_msgs/msg/Vector3")),
        one("rotation", Nested("geometry_msgs/msg/Quaternion")),
    ],
};
/// `geometry_msgs/msg/TransformStamped`.
pub const TRANSFORM_STAMPED: Definition = Definition {
    name: "geometry_msgs/msg/TransformStamped",
    fields: &[
        one("header", Nested("std_msgs/msg/Header")),
        one("child_frame_id", Str),
        one("transform", Nested("geometry_msgs/msg/Transform")),
    ],
};
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: Definition = Definition {
    name: "tf2_msgs/msg/TFMessage",
    fields: &[seq(
        "transforms",
        Nested("geometry_msgs/msg/TransformStamped"),
    )],
};
/// `geometry_msgs/msg/Wrench`.
pub const WRENCH: Definition = Definition {
    name: "geometry_msgs/msg/Wrench",
    fields: &[
        one("force", Nested("geometry_msgs/msg/Vector3")),
        one("torque", Nested("geometry_msgs/msg/Vector3")),
    ],
};
/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: Definition = Definition {
    name: "geometry_msgs/msg/WrenchStamped",
    fields: &[
        one("header", Nested("std_msgs/msg/Header")),
        one("wrench", Nested("geometry_msgs/msg/Wrench")),
    ],
};
/// `geometry_msgs/msg/Pose`.
pub const POSE: Definition = Definition {
    name: "geometry_msgs/msg/Pose",
    fields: &[
        one("position", Nested("geometry_msgs/msg/Point")),
        one("orientation", Nested("geometry_msgs/msg/Quaternion")),
    ],
};
/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: Definition = Definition {
    name: "geometry_msgs/msg/PoseStamped",
    fields: &[
        one("header", Nested("std_msgs/msg/Header")),
        one("pose", Nested("geometry_msgs/msg/Pose")),
    ],
};
/// `diagnostic_msgs/msg/KeyValue`.
pub const KEY_VALUE: Definition = Definition {
    name: "diagnostic_msgs/msg/KeyValue",
    fields: &[one("key", Str), one("value", Str)],
};
/// `diagnostic_msgs/msg/DiagnosticStatus` (its level constants are not hashed).
pub const DIAGNOSTIC_STATUS: Definition = Definition {
    name: "diagnostic_msgs/msg/DiagnosticStatus",
    fields: &[
        one("level", Byte),
        one("name", Str),
        one("message", Str),
        one("hardware_id", Str),
        seq("values", Nested("diagnostic_msgs/msg/KeyValue")),
    ],
};
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: Definition = Definition {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    fields: &[
        one("header", Nested("std_msgs/msg/Header")),
        seq("status", Nested("diagnostic_msgs/msg/DiagnosticStatus")),
    ],
};

/// Every definition this crate knows, for resolving nested names.
pub const ALL: &[Definition] = &[
    TIME,
    HEADER,
    STRING,
    JOINT_STATE,
    VECTOR3,
    POINT,
    QUATERNION,
    TRANSFORM,
    TRANSFORM_STAMPED,
    TF_MESSAGE,
    WRENCH,
    WRENCH_STAMPED,
    POSE,
    POSE_STAMPED,
    KEY_VALUE,
    DIAGNOSTIC_STATUS,
    DIAGNOSTIC_ARRAY,
];

fn lookup(name: &str) -> &'static Definition {
    ALL.iter()
        .find(|d| d.name == name)
        .unwrap_or_else(|| panic!("{name} is referred to but not defined in coop_ros::types"))
}

impl Definition {
    /// The DDS type name rmw_zenoh puts in keys: `pkg::msg::dds_::Type_`.
    pub fn dds_name(&self) -> String {
        let mut parts = self.name.split('/');
        let (pkg, kind, ty) = (
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
        );
        format!("{pkg}::{kind}::dds_::{ty}_")
    }

    /// Every type this one refers to, directly or not, sorted by name.
    pub fn referenced(&self) -> Vec<&'static Definition> {
        let mut out: Vec<&'static Definition> = Vec::new();
        let mut todo: Vec<&'static str> = self.nested().collect();
        while let Some(name) = todo.pop() {
            if out.iter().any(|d| d.name == name) {
                continue;
            }
            let d = lookup(name);
            todo.extend(d.nested());
            out.push(d);
        }
        out.sort_by_key(|d| d.name);
        out
    }

    fn nested(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.fields.iter().filter_map(|f| match f.element {
            Nested(n) => Some(n),
            _ => None,
        })
    }

    /// The type description as `rosidl` hashes it: JSON, `", "` and `": "` separators,
    /// keys in the message's order, the fields' default values left out.
    pub fn hashable_json(&self) -> String {
        let described = |d: &Definition| -> String {
            let fields: Vec<String> = d
                .fields
                .iter()
                .map(|f| {
                    let id = f.element.type_id()
                        + match f.count {
                            Count::One => 0,
                            Count::Sequence => 144,
                        };
                    let nested = match f.element {
                        Nested(n) => n,
                        _ => "",
                    };
                    format!(
                        "{{\"name\": \"{}\", \"type\": {{\"type_id\": {id}, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}",
                        f.name
                    )
                })
                .collect();
            format!(
                "{{\"type_name\": \"{}\", \"fields\": [{}]}}",
                d.name,
                fields.join(", ")
            )
        };
        let referenced: Vec<String> = self.referenced().into_iter().map(described).collect();
        format!(
            "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
            described(self),
            referenced.join(", ")
        )
    }

    /// The REP-2016 type hash, `RIHS01_` and 64 hex digits.
    pub fn rihs01(&self) -> String {
        let digest = Sha256::digest(self.hashable_json().as_bytes());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("RIHS01_{hex}")
    }
}

/// Which type-hash convention the ROS side speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HashConvention {
    /// Jazzy and later (the current LTS): REP-2016 hashes, computed.
    #[default]
    Rihs01,
    /// Humble: no type hashes; rmw_zenoh writes `TypeHashNotSupported`.
    Humble,
}

impl HashConvention {
    /// The hash part of a key for `d`.
    pub fn hash(self, d: &Definition) -> String {
        match self {
            HashConvention::Rihs01 => d.rihs01(),
            HashConvention::Humble => "TypeHashNotSupported".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_rmw_zenoh() {
        assert_eq!(
            JOINT_STATE.dds_name(),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert_eq!(TF_MESSAGE.dds_name(), "tf2_msgs::msg::dds_::TFMessage_");
    }

    #[test]
    fn references_are_transitive_sorted_and_unique() {
        let names: Vec<&str> = TF_MESSAGE.referenced().iter().map(|d| d.name).collect();
        assert_eq!(
            names,
            [
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/Transform",
                "geometry_msgs/msg/TransformStamped",
                "geometry_msgs/msg/Vector3",
                "std_msgs/msg/Header",
            ]
        );
    }

    /// Hashes that ROS 2 Jazzy systems put in their keys, as seen in public code that
    /// talks to rmw_zenoh (a ROS 2 graph's liveliness tokens): the computed ones must
    /// equal them. (The other types are checked against `rosbags` in
    /// `tests/against_rosbags.rs`.)
    #[test]
    fn computed_hashes_equal_those_jazzy_publishes() {
        assert_eq!(
            STRING.rihs01(),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            VECTOR3.rihs01(),
            "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"
        );
    }

    #[test]
    fn humble_has_no_hash() {
        assert_eq!(
            HashConvention::Humble.hash(&JOINT_STATE),
            "TypeHashNotSupported"
        );
    }
}
