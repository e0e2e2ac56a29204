//! What the coordinator core reports besides its commands: events as they happen
//! ([`Event`], drained with `poll_event`) and the counters it keeps itself
//! ([`CoordinatorStats`]); a shell only reads them.

use coop_protocol::CellMode;
pub use coop_protocol::counts::ReasonCounts;

use crate::core::errors::{StateRejected, StepError};
use crate::core::trip::TripReason;

/// Something the core did or saw, at `at_ns` (coordinator clock).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A step ran and its commands are ready (`deadline`: without every live arm's
    /// fresh state, at the step deadline).
    Stepped {
        /// When.
        at_ns: u64,
        /// Taken at the deadline.
        deadline: bool,
    },
    /// The cell's mode changed.
    ModeChanged {
        /// When.
        at_ns: u64,
        /// Before.
        from: CellMode,
        /// After.
        to: CellMode,
    },
    /// The cell tripped (latched): every arm is told to stop.
    Tripped {
        /// When.
        at_ns: u64,
        /// The first bound exceeded for long enough.
        reason: TripReason,
    },
    /// A state was refused (it changed nothing).
    StateRefused {
        /// When.
        at_ns: u64,
        /// Why.
        error: StateRejected,
    },
    /// A step could not run (an arm has not reported, is singular, or the control
    /// law refused its inputs). Reported when the reason changes, not every period.
    StepFailed {
        /// When.
        at_ns: u64,
        /// Why.
        error: StepError,
    },
    /// An arm's liveliness token came back: a new agent process, forgotten until it
    /// reports.
    ArmRestarted {
        /// When.
        at_ns: u64,
        /// The arm.
        arm: u16,
    },
    /// The running task entered a phase.
    TaskPhase {
        /// When.
        at_ns: u64,
        /// The task.
        id: u64,
        /// The phase.
        phase: coop_protocol::task::Phase,
    },
    /// A task ended (done, refused, cancelled or aborted).
    TaskEnded {
        /// Its record (when, how, why).
        record: Box<crate::task::TaskRecord>,
    },
    /// The gain schedule moved the loops' bandwidth (its smallest scale changed by
    /// more than 5 % since the last such event).
    GainsScheduled {
        /// When.
        at_ns: u64,
        /// The smallest bandwidth fraction σ over every axis of both loops.
        scale: f64,
        /// The loop delay it was scheduled for, ns.
        loop_delay_ns: u64,
    },
    /// The cell began to hold because an arm does not let it run.
    Held {
        /// When.
        at_ns: u64,
        /// The first such arm.
        arm: u16,
        /// Why.
        cause: crate::core::arms::Unfit,
    },
    /// An arm's round trip p99 leaves less than a period of its commands' validity:
    /// its agent will keep refusing them as expired (said once per arm, after a
    /// second of round trips; `round_trips.rs`).
    ValidityShort {
        /// When.
        at_ns: u64,
        /// The arm, its round trip, the validity and what to do.
        short: crate::core::round_trips::ValidityShort,
    },
    /// An arm's states are in a corrected base frame from this step on (their
    /// `base_revision` grew: its agent believes a bases calibration): the reference
    /// starts again at the object as now estimated and blends back onto the task,
    /// as after a hold.
    BaseCorrected {
        /// When.
        at_ns: u64,
        /// The arm.
        arm: u16,
        /// Its states' `base_revision` now.
        revision: u32,
    },
    /// The orderly stop has been sent its last time: the core is done.
    Closed {
        /// When.
        at_ns: u64,
    },
}

/// The coordinator core's own counters (a shell's summary writes them as they are).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoordinatorStats {
    /// Steps (each begins a cycle) that produced commands.
    pub steps: u64,
    /// Steps and answers taken at a deadline: without every live arm's fresh state
    /// (gathered), or for an arm whose state did not come within 1.5 periods of its
    /// last command (on arrival); not counting the start, when some arm had never
    /// reported.
    pub deadline_steps: u64,
    /// Answers within a cycle: commands computed on an arm's arrival after the
    /// cycle's step (coordinator rule 0, on arrival).
    pub answers: u64,
    /// Step and answer attempts that produced nothing (an arm missing at the start, singular,
    /// refused inputs).
    pub failed_steps: u64,
    /// Holds entered.
    pub holds: u64,
    /// Holds entered, per cause (`Unfit::code`: `arm_stale`, `arm_safe`,
    /// `commands_refused`, …).
    pub holds_by_cause: ReasonCounts,
    /// Commands produced (stops included).
    pub commands: u64,
    /// Of those, orderly stops (`mode = stop`: leaving, or tripped).
    pub stops: u64,
    /// States accepted.
    pub states_accepted: u64,
    /// States refused, per reason (`StateRejected::kind`).
    pub states_refused: ReasonCounts,
    /// Agents that came back (their token reappeared).
    pub arm_restarts: u64,
    /// Base corrections the reference was re-anchored to (`Event::BaseCorrected`).
    #[serde(default)]
    pub base_corrections: u64,
    /// Events left out because nobody drained them (the queue holds 256).
    pub events_left_out: u64,
}
