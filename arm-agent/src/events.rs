//! What the agent core reports besides its state and torques: events as they happen
//! ([`AgentEvent`], drained with `poll_event`) and the counters it keeps itself
//! ([`AgentStats`]); a shell only reads them.

use arm_dynamics::StateError;
use coop_protocol::AgentMode;
use coop_protocol::counts::ReasonCounts;

use crate::command_check::CommandRejected;

/// Why the agent entered its local safe mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeCause {
    /// Its last command's deadline and hold time ran out (a fault).
    Expired,
    /// The coordinator's orderly stop (`mode = stop`).
    Stop,
    /// The emergency stop.
    EmergencyStop,
    /// The robot stopped itself (an error or reflex of its own, `handle_robot_fault`).
    RobotFault,
}

/// Something the agent core did or saw, at `at_ns` (agent clock).
#[derive(Debug, Clone, PartialEq)]
pub enum AgentEvent {
    /// The mode changed (`cause` says why, when the new mode is `safe`).
    ModeChanged {
        /// When.
        at_ns: u64,
        /// Before.
        from: AgentMode,
        /// After.
        to: AgentMode,
        /// Why, for an entry into safe mode.
        cause: Option<SafeCause>,
    },
    /// The command computed from this cycle's state arrived.
    Answered {
        /// When.
        at_ns: u64,
        /// State sent → its command received, ns (agent clock).
        latency_ns: u64,
    },
    /// A command was refused (the previous one stays in force).
    CommandRefused {
        /// When.
        at_ns: u64,
        /// Why.
        error: CommandRejected,
    },
    /// A sensor sample was refused (no state sent; τ from the last good sample).
    SampleRefused {
        /// When.
        at_ns: u64,
        /// Why.
        error: StateError,
    },
    /// A new coordinator process took over: the accepted sequence is forgotten.
    CoordinatorRestarted {
        /// When.
        at_ns: u64,
    },
    /// The emergency stop was engaged (`true`) or released.
    EmergencyStop {
        /// When.
        at_ns: u64,
        /// Engaged.
        engaged: bool,
    },
    /// The robot reported a fault of its own (`Some`: its words) or cleared it.
    RobotFault {
        /// When.
        at_ns: u64,
        /// The fault, or `None` once cleared.
        detail: Option<String>,
    },
    /// A wrist calibration is believed from now on (its tool's mass, kg).
    WristCalibrated {
        /// When.
        at_ns: u64,
        /// The measured tool's mass, kg.
        mass: f64,
    },
    /// A base correction is believed from now on: the states from the next one on
    /// are in the corrected frame (their `base_revision` is `revision`).
    BaseCorrected {
        /// When.
        at_ns: u64,
        /// Its translation, m.
        position: f64,
        /// Its rotation angle, rad.
        angle: f64,
        /// The states' `base_revision` from now on.
        revision: u32,
    },
    /// A calibration was refused (the zero, tool and base stay as they were).
    CalibrationRefused {
        /// When.
        at_ns: u64,
        /// Why.
        error: crate::calibration_check::CalibrationRefused,
    },
}

/// The agent core's own counters (a shell's summary writes them as they are).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentStats {
    /// Samples taken in (cycles), refused ones included.
    pub cycles: u64,
    /// Cycles whose command did not arrive within the command wait while the agent
    /// was following: τ came from the previous command (a missed deadline).
    pub late_cycles: u64,
    /// Times a command's validity ran out while following (following → holding_last).
    pub expired: u64,
    /// Entries into safe mode because commands stopped coming (not orderly stops,
    /// not emergency stops).
    pub safe_entries: u64,
    /// Orderly stops obeyed (entries into safe mode by `mode = stop`).
    pub stops: u64,
    /// Emergency stops engaged.
    pub estops: u64,
    /// Robot-side faults reported by the driver (errors, reflexes).
    pub robot_faults: u64,
    /// Commands accepted.
    pub commands_accepted: u64,
    /// Commands refused, per reason (`CommandRejected::kind`).
    pub commands_refused: ReasonCounts,
    /// Sensor samples refused (non-finite or absurd readings).
    pub samples_refused: u64,
    /// Largest |τ|/limit over joints and the run.
    pub peak_torque_ratio: f64,
    /// Events left out because nobody drained them (the queue holds 64).
    pub events_left_out: u64,
    /// Torques computed with the agent's own wrench cancelled instead of the
    /// command's, which was older than the command allowed (`cancellation.rs`).
    pub local_cancellations: u64,
    /// Calibrations believed while running (wrists and bases).
    #[serde(default)]
    pub calibrations_applied: u64,
    /// Calibrations refused.
    #[serde(default)]
    pub calibrations_refused: u64,
}
