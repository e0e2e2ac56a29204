//! The coordinator core's inputs as data: what a record stores so that the same
//! inputs, fed again in the same order with the same times, make the core produce
//! the same commands (`sim replay`). States are recorded on their arms' topics; the
//! other inputs on `/coordinator/input` as [`InputRecord`]s (`docs/recording.md`).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One input of the coordinator core other than a state (states are recorded as
/// they are, on their arms' topics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CoordinatorInput {
    /// An agent's liveliness token appeared (`alive`) or vanished.
    Liveliness {
        /// The arm.
        arm: u16,
        /// Present.
        alive: bool,
    },
    /// The core's timeout came (`handle_timeout`).
    Timeout,
    /// The coordinator began leaving (`handle_close`).
    Close,
}

/// A non-state input with the time it was handled (coordinator clock), as recorded
/// on `/coordinator/input`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct InputRecord {
    /// When the core was given it, ns (coordinator clock).
    pub time_ns: u64,
    /// What it was.
    pub input: CoordinatorInput,
}
