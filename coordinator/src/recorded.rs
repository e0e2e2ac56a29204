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
    /// A task's submission as its validation ended (`submit_task`): the task as
    /// validated, or why it was refused.
    TaskSubmitted {
        /// Accepted by validation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        task: Option<Box<ValidatedTask>>,
        /// Refused by validation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        refusal: Option<Refusal>,
    },
    /// A queued task validated again from where the tasks ahead really left the
    /// object (`revalidated`): the task as validated now, or why it is refused.
    TaskRevalidated {
        /// The task's id.
        id: u64,
        /// Accepted again.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        task: Option<Box<ValidatedTask>>,
        /// Refused from the new start.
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

/// A task as its validation left it (`coordinator::task::Validated`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ValidatedTask {
    /// The request.
    pub request: TaskRequest,
    /// Where it picks the object (or holds it when it starts).
    pub pick: Pose,
    /// It starts with the object held.
    #[serde(default)]
    pub holding: bool,
    /// Per leg of the object's path (the lift, each carry pose, the lowering), how
    /// much longer than its limits' timing the joints' speed limits need it.
    #[serde(default)]
    pub slowdown: Vec<f64>,
    /// Per arm, the joints where its path ends.
    #[serde(default)]
    pub end_q: Vec<Vec<f64>>,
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
