//! rmw_zenoh's graph on the wire (ros2/rmw_zenoh `docs/design.md`, and its
//! `liveliness_utils.cpp`, `qos.cpp`, `attachment_helpers.cpp`):
//! - data key: `<domain>/<topic without its leading slash>/<DDS type>/<type hash>`;
//! - each entity's liveliness token: `@ros2_lv/<domain>/<session id>/<node id>/<entity
//!   id>/<NN|MP|MS|SS|SC>/<enclave>/<namespace>/<node name>` and, for a topic's
//!   endpoint, `/<topic>/<DDS type>/<type hash>/<QoS>`, with `/` inside a name
//!   replaced by `%` (so `/` alone is `%`);
//! - QoS: `reliability:durability:history,depth:deadline s,ns:lifespan s,ns:liveliness,
//!   lease s,ns`, each field left empty when it is rmw_zenoh's default (reliable,
//!   volatile, keep-last 42, infinite durations, automatic liveliness);
//! - a publication's attachment: sequence number (i64 LE), source timestamp (i64 LE,
//!   ns), the publisher's GID as a length-prefixed byte string (16 bytes: XXH3-128 of
//!   its liveliness key, low half first).

use crate::types::{Definition, HashConvention};

/// The liveliness tokens' admin space.
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// `/` inside a name becomes `%` in a key chunk.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// A ROS-valid name token from a coop name: letters, digits and single underscores,
/// not starting with a digit (`two-arm carry` → `two_arm_carry`, `7a` → `cell_7a`).
pub fn ros_token(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for c in name.chars() {
        let c = if c.is_ascii_alphanumeric() { c } else { '_' };
        if !(c == '_' && out.ends_with('_')) {
            out.push(c);
        }
    }
    let out = out.trim_matches('_').to_string();
    match out.chars().next() {
        None => "cell".into(),
        Some(c) if c.is_ascii_digit() => format!("cell_{out}"),
        Some(_) => out,
    }
}

/// Durability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Only to subscribers present (rmw's `VOLATILE` = 2, the default).
    Volatile,
    /// Kept for late subscribers (rmw's `TRANSIENT_LOCAL` = 1).
    TransientLocal,
}

/// The part of a QoS profile the bridge sets; the rest is rmw_zenoh's default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (rmw's 1, the default) or best effort (2).
    pub reliable: bool,
    /// Durability.
    pub durability: Durability,
    /// Keep-last depth (default 42).
    pub depth: usize,
}

impl Qos {
    /// Reliable, volatile, keep last `depth`: ROS 2's default profile for topics.
    pub fn default_with(depth: usize) -> Self {
        Self {
            reliable: true,
            durability: Durability::Volatile,
            depth,
        }
    }

    /// Reliable, transient local, keep last 1: a latched topic (`/robot_description`).
    pub fn latched() -> Self {
        Self {
            reliable: true,
            durability: Durability::TransientLocal,
            depth: 1,
        }
    }

    /// The token's QoS chunk.
    pub fn key_chunk(&self) -> String {
        let reliability = if self.reliable { "" } else { "2" };
        let durability = match self.durability {
            Durability::Volatile => "",
            Durability::TransientLocal => "1",
        };
        let depth = if self.depth == 42 {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{reliability}:{durability}:,{depth}:,:,:,,")
    }
}

/// The kind of a graph entity, as its token names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl EntityKind {
    fn chunk(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// A ROS 2 node as rmw_zenoh places it in the graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// The domain id (`ROS_DOMAIN_ID`, 0 by default).
    pub domain: u32,
    /// The Zenoh session's id, as its `Display` writes it.
    pub zid: String,
    /// The node's id within its session.
    pub id: u32,
    /// Its namespace (`/` for none, else `/a/b`).
    pub namespace: String,
    /// Its name.
    pub name: String,
    /// The type-hash convention of the ROS side.
    pub hashes: HashConvention,
}

/// A topic endpoint of a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    /// Publisher or subscription.
    pub kind: EntityKind,
    /// Its id within the session.
    pub id: u32,
    /// The fully qualified topic (`/tf`, `/cell/arm0/joint_states`).
    pub topic: String,
    /// Its message type.
    pub definition: Definition,
    /// Its QoS.
    pub qos: Qos,
}

impl Node {
    fn prefix(&self, entity_id: u32, kind: EntityKind) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/%/{}/{}",
            self.domain,
            self.zid,
            self.id,
            kind.chunk(),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own token.
    pub fn token(&self) -> String {
        self.prefix(self.id, EntityKind::Node)
    }

    /// The data key of `topic` with messages of `d`.
    pub fn data_key(&self, topic: &str, d: &Definition) -> String {
        format!(
            "{}/{}/{}/{}",
            self.domain,
            topic.trim_matches('/'),
            d.dds_name(),
            self.hashes.hash(d)
        )
    }

    /// An endpoint's token.
    pub fn endpoint_token(&self, e: &Endpoint) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.prefix(e.id, e.kind),
            mangle(&e.topic),
            e.definition.dds_name(),
            self.hashes.hash(&e.definition),
            e.qos.key_chunk()
        )
    }
}

/// An entity's GID: XXH3-128 of its liveliness key, the low 64 bits first, each
/// half little-endian (as rmw_zenoh derives it).
pub fn gid(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut out = [0u8; 16];
    out[..8].copy_from_slice(&(h as u64).to_le_bytes());
    out[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    out
}

/// A publication's attachment.
pub fn attachment(sequence: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> [u8; 33] {
    let mut out = [0u8; 33];
    out[..8].copy_from_slice(&sequence.to_le_bytes());
    out[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    out[16] = 16; // the GID's length, a one-byte LEB128
    out[17..].copy_from_slice(gid);
    out
}

/// The fields of an attachment, or why it is not one.
pub fn read_attachment(bytes: &[u8]) -> Result<(i64, i64, Vec<u8>), String> {
    if bytes.len() < 17 {
        return Err(format!(
            "attachment of {} bytes: at least 17 expected",
            bytes.len()
        ));
    }
    let n = bytes[16] as usize;
    if n >= 0x80 || bytes.len() != 17 + n {
        return Err(format!(
            "attachment of {} bytes with a GID of {n}",
            bytes.len()
        ));
    }
    let word = |i: usize| i64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    Ok((word(0), word(8), bytes[17..].to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{JOINT_STATE, STRING, TF_MESSAGE};

    fn node(hashes: HashConvention) -> Node {
        Node {
            domain: 0,
            zid: "9af1aafc781a8c4dadfc184b7a33bf2c".into(),
            id: 0,
            namespace: "/two_arm".into(),
            name: "coop_bridge".into(),
            hashes,
        }
    }

    #[test]
    fn names_ros_refuses_are_mapped() {
        assert_eq!(ros_token("two-arm-carry"), "two_arm_carry");
        assert_eq!(ros_token("a--b  c"), "a_b_c");
        assert_eq!(ros_token("7cell"), "cell_7cell");
        assert_eq!(ros_token("-"), "cell");
        assert_eq!(mangle("/"), "%");
        assert_eq!(mangle("/a/b"), "%a%b");
    }

    /// The QoS chunks of rmw_zenoh's tokens: `::,10:,:,:,,` for ROS 2's default
    /// topic profile, `:1:,1:,:,:,,` for a latched map (transient local, depth 1),
    /// `::,:,:,:,,` for rmw_zenoh's own default depth of 42.
    #[test]
    fn qos_chunks_leave_defaults_empty() {
        assert_eq!(Qos::default_with(10).key_chunk(), "::,10:,:,:,,");
        assert_eq!(Qos::latched().key_chunk(), ":1:,1:,:,:,,");
        assert_eq!(Qos::default_with(42).key_chunk(), "::,:,:,:,,");
        let best_effort = Qos {
            reliable: false,
            ..Qos::default_with(5)
        };
        assert_eq!(best_effort.key_chunk(), "2::,5:,:,:,,");
    }

    #[test]
    fn keys_and_tokens_follow_the_design_document() {
        let n = node(HashConvention::Rihs01);
        assert_eq!(
            n.token(),
            "@ros2_lv/0/9af1aafc781a8c4dadfc184b7a33bf2c/0/0/NN/%/%two_arm/coop_bridge"
        );
        let e = Endpoint {
            kind: EntityKind::Publisher,
            id: 3,
            topic: "/two_arm/arm0/joint_states".into(),
            definition: JOINT_STATE,
            qos: Qos::default_with(10),
        };
        let hash = JOINT_STATE.rihs01();
        assert_eq!(
            n.endpoint_token(&e),
            format!(
                "@ros2_lv/0/9af1aafc781a8c4dadfc184b7a33bf2c/0/3/MP/%/%two_arm/coop_bridge/%two_arm%arm0%joint_states/sensor_msgs::msg::dds_::JointState_/{hash}/::,10:,:,:,,"
            )
        );
        assert_eq!(
            n.data_key("/tf", &TF_MESSAGE),
            format!(
                "0/tf/tf2_msgs::msg::dds_::TFMessage_/{}",
                TF_MESSAGE.rihs01()
            )
        );
        let humble = node(HashConvention::Humble);
        assert_eq!(
            humble.data_key("/chatter", &STRING),
            "0/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"
        );
    }

    #[test]
    fn attachments_round_trip_and_bad_ones_are_named() {
        let g = gid("@ros2_lv/0/x/0/1/MP/%/%/n/%t/std_msgs::msg::dds_::String_/h/::,10:,:,:,,");
        let a = attachment(7, 1_700_000_000_000_000_000, &g);
        assert_eq!(a.len(), 33);
        assert_eq!(&a[..8], &7i64.to_le_bytes());
        assert_eq!(
            read_attachment(&a).unwrap(),
            (7, 1_700_000_000_000_000_000, g.to_vec())
        );
        assert!(read_attachment(&a[..20]).unwrap_err().contains("GID of 16"));
        assert!(read_attachment(&[0; 3]).unwrap_err().contains("3 bytes"));
    }

    /// XXH3-128 of the empty input is 99aa06d3014798d86001c324468d497f (the
    /// algorithm's published test vector); the GID is its low half, then its high
    /// half, each little-endian.
    #[test]
    fn gids_are_the_tokens_xxh3_128_low_half_first() {
        let g = gid("");
        let h: u128 = 0x99aa06d3014798d86001c324468d497f;
        assert_eq!(&g[..8], &(h as u64).to_le_bytes());
        assert_eq!(&g[8..], &((h >> 64) as u64).to_le_bytes());
        assert_ne!(gid("a"), gid("b"));
    }
}
