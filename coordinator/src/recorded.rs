//! The coordinator core's inputs as data: what a record stores so that the same
//! inputs, fed again in the same order with the same times, make the core produce
//! the same commands (`sim replay`). States are recorded on their arms' topics; the
//! other inputs on `/coordinator/input` as [`InputRecord`]s (`docs/recording.md`).

use coop_protocol::Pose;
use coop_protocol::task::{Refusal, TaskAction, TaskRequest};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One input of the coordinator core other than a state (states are recorded as
/// they are, on their arms' topics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
    /// A task's submission as its validation ended (`submit_task`): the request and
    /// where it picks the object, or why it was refused.
    TaskSubmitted {
        /// Accepted by validation: the request and the pick pose.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        task: Option<Box<(TaskRequest, Pose)>>,
        /// Refused by validation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        refusal: Option<Refusal>,
    },
    /// The coordinator took over from a predecessor that died (`recover`).
    Recovered {
        /// What the predecessor left.
        snapshot: crate::task::TaskSnapshot,
    },
    /// A cancel, pause or resume (`control_task`).
    TaskControl {
        /// What.
        action: TaskAction,
        /// Of which task (None: the running one).
        id: Option<u64>,
    },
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
