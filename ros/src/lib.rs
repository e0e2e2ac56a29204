//! coop's ROS 2 bridge: a cell seen and commanded from ROS 2 tools over rmw_zenoh's
//! key layout and encoding, without ROS installed (`docs/ros2.md`).
//!
//! # Map
//! - [`msgs`]: the ROS 2 messages spoken, as structs in their `.msg` field order.
//! - [`types`]: their definitions, DDS names and REP-2016 type hashes (computed).
//! - [`cdr`]: CDR bodies with their encapsulation header.
//! - [`translate`]: the cell's status (and, in simulation, its truth) as joint states,
//!   `/tf`, wrenches and diagnostics; a ROS goal pose as a task.
//! - [`description`]: each arm's `robot_description` (URDF from the model it runs).
//! - [`graph`]: rmw_zenoh's keys — data keys, liveliness tokens of the node and its
//!   publishers and subscriptions, QoS strings, the per-message attachment, ROS names
//!   from cell names.
//! - [`bridge`]: the Zenoh shell (`coop-ros`): follows the cell, publishes, takes
//!   goals and cancels.

pub mod bridge;
pub mod cdr;
pub mod description;
pub mod graph;
pub mod msgs;
pub mod translate;
pub mod types;
