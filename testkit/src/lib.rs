//! coop's test helpers, one place for every suite.
//!
//! # Layout
//! - [`bounds`]: bounds every test shares (when a box counts as crushed).
//! - [`paths`]: the shipped configs (`config/…`), temporary output folders.
//! - [`ports`]: loopback endpoints on free ports.
//! - [`children`]: child processes that die with the test, each with its log file.
//! - [`machine`]: [`machine::one_cell_at_a_time`] (real-time cells take the machine in
//!   turn) and the [`machine::Canary`]: a real-time thread of the test harness that
//!   measures how late its own 1 ms timer wakes, the evidence (independent of the
//!   code under test) of whether the host stalled.
//! - [`gate`]: accuracy bounds asserted only on a machine the canary found quiet;
//!   every such assertion is logged, asserted or skipped with its reason, for
//!   `.ci/run` to list.
//! - [`states`]: `ArmState` builders.
//! - [`mutate`]: mutations of text files (scenarios, arm models) for fuzzing loaders,
//!   and of MCAP records (one message altered) for the replay tool.
//! - [`json`]: reading a process's JSON summary.
//! - [`python`]: the Python of test-time helpers (ROS 2 tools that are not ours).

pub mod bounds;
pub mod children;
pub mod franka_sim;
pub mod gate;
pub mod json;
pub mod machine;
pub mod mutate;
pub mod paths;
pub mod ports;
pub mod python;
pub mod states;
