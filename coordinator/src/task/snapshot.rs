//! What a coordinator must remember across a crash so that its successor can say
//! what happened and go on: the last task id it gave, the task that was running (its
//! phase, and whether the arms held the object together), and where the object was
//! last known to lie. The shell writes it whenever it changes (a file, rare writes);
//! a restarted coordinator reads it before its first step
//! ([`CoordinatorCore::recover`](crate::CoordinatorCore::recover)).

use coop_protocol::Pose;
use coop_protocol::task::Phase;
use serde::{Deserialize, Serialize};

/// The task that was running.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RunningTask {
    /// Its id.
    pub id: u64,
    /// Its phase.
    pub phase: Phase,
    /// The grippers were closed on the object (from the grasp's close to the release's
    /// open): the agents hold it in their safe mode meanwhile.
    pub holding: bool,
}

/// The task runner's memory across a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
pub struct TaskSnapshot {
    /// The last task id given (the next coordinator continues after it).
    pub last_id: u64,
    /// The task running, if one.
    pub running: Option<RunningTask>,
    /// The cell holds the object where a task left it (`place = false`, a cancel or
    /// an abort while carrying).
    #[serde(default)]
    pub holding_object: bool,
    /// Where the object was last known to lie.
    pub object: Option<Pose>,
    /// The ids of the tasks waiting in the queue (a successor reports them aborted:
    /// their requests are not kept).
    #[serde(default)]
    pub queued: Vec<u64>,
}
