//! coop's ROS 2 bridge: a cell seen and commanded from ROS 2 tools over rmw_zenoh's
//! key layout and encoding, without ROS installed (`docs/ros2.md`).
//!
//! # Map
//! - [`msgs`]: the ROS 2 messages spoken, as structs in their `.msg` field order.
//! - [`types`]: their definitions, DDS names and REP-2016 type hashes (computed).
//! - [`cdr`]: CDR bodies with their encapsulation header.
//! - [`graph`]: rmw_zenoh's keys — data keys, liveliness tokens of the node and its
//!   publishers and subscriptions, QoS strings, the per-message attachment, ROS names
//!   from cell names.

pub mod cdr;
pub mod graph;
pub mod msgs;
pub mod types;
