//! The coordinator core's one input type, and the wrapper that writes each input
//! before the core handles it. An input is data: fed again in the same order with
//! the same times, the same inputs make the core produce the same commands (`sim
//! replay`). A record keeps states on their arms' topics and the other inputs on
//! `/coordinator/input` as [`InputRecord`]s (`docs/recording.md`).
//! A shell that records holds its core as a `Recorded` (`recorded.rs`).

use coop_protocol::ArmState;
use coop_protocol::obstacle::{ObstacleReply, ObstacleRequest};
use coop_protocol::task::{Refusal, TaskAction, TaskReply};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::core::errors::StateRejected;
use crate::task::{Validated, ValidatedTask};

/// One input of the coordinator core, as [`CoordinatorCore::handle`] takes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
// A state is moved in and out of the input, never copied: boxing it would allocate
// once per state, which the cycle may not (tests/tests/no_allocation.rs).
#[allow(clippy::large_enum_variant)]
pub enum CoordinatorInput {
    /// An arm's state message arrived on arm `on`'s key (`/arm/<on>/state`): a state
    /// that names another arm is refused (`arm_mismatch`: a confused or hostile
    /// sender). A record keeps it on that topic, never on `/coordinator/input`.
    #[serde(skip)]
    State {
        /// The arm whose key it came on.
        on: u16,
        /// The message.
        state: ArmState,
    },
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
    /// An obstacle declared or removed at run time (`declare_obstacle`).
    Obstacle {
        /// The request as it came.
        request: ObstacleRequest,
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

impl CoordinatorInput {
    /// A state that came on its own arm's key.
    pub fn state(state: ArmState) -> Self {
        Self::State {
            on: state.arm,
            state,
        }
    }

    /// A submission as its validation ended: the task as validated, or why not.
    pub fn submitted(result: &Result<Validated, Refusal>) -> Self {
        CoordinatorInput::TaskSubmitted {
            task: result.as_ref().ok().map(|v| Box::new(v.to_record())),
            refusal: result.as_ref().err().cloned(),
        }
    }

    /// Queued task `id` checked again (`CoordinatorCore::poll_revalidation`).
    pub fn revalidated(id: u64, result: &Result<Validated, Refusal>) -> Self {
        CoordinatorInput::TaskRevalidated {
            id,
            task: result.as_ref().ok().map(|v| Box::new(v.to_record())),
            refusal: result.as_ref().err().cloned(),
        }
    }

    /// The validation an input carries, as the core takes it (None: neither a task
    /// nor a refusal, which no writer makes).
    pub(crate) fn validation(
        task: &Option<Box<ValidatedTask>>,
        refusal: &Option<Refusal>,
    ) -> Option<Result<Validated, Refusal>> {
        match (task, refusal) {
            (Some(t), _) => Some(Ok(Validated::trusted((**t).clone()))),
            (None, Some(r)) => Some(Err(r.clone())),
            (None, None) => None,
        }
    }
}

/// What the core made of an input.
#[derive(Debug, Clone, PartialEq)]
pub enum Handled {
    /// Taken in (a state accepted, a timer handled, a liveliness change, …).
    Taken,
    /// A state refused: counted, and reported as an event ([`Event::StateRefused`]).
    Refused(StateRejected),
    /// The answer to a task's submission or control, for whoever asked.
    Reply(TaskReply),
    /// The answer to an obstacle's declaration, for whoever asked.
    Obstacle(ObstacleReply),
}

impl Handled {
    /// The state's refusal, if it was one.
    pub fn refusal(&self) -> Option<&StateRejected> {
        match self {
            Handled::Refused(e) => Some(e),
            _ => None,
        }
    }

    /// The obstacle reply of an obstacle's declaration (the core answers every one).
    pub fn obstacle_reply(self) -> ObstacleReply {
        match self {
            Handled::Obstacle(r) => r,
            _ => panic!("the core answers every obstacle's declaration"),
        }
    }

    /// The task reply, if the input was a submission or a control.
    pub fn into_reply(self) -> Option<TaskReply> {
        match self {
            Handled::Reply(r) => Some(r),
            _ => None,
        }
    }

    /// The answer to a `TaskSubmitted` or `TaskControl` input, which the core gives
    /// to every one (any other input has none: asking is the caller's error).
    pub fn task_reply(self) -> TaskReply {
        self.into_reply()
            .expect("the core answers every submission and control")
    }

    /// A state's outcome as a result (any other input: `Ok`).
    pub fn state_result(self) -> Result<(), StateRejected> {
        match self {
            Handled::Refused(e) => Err(e),
            _ => Ok(()),
        }
    }
}
