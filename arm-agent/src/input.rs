//! The agent core's one input type: what [`AgentCore::handle`](crate::AgentCore::handle)
//! takes with the time, borrowed from the shell (a sample's vectors stay where the
//! driver wrote them: no copy, no allocation per cycle), and what it made of it.

use arm_dynamics::StateError;
use coop_protocol::ArmCommand;
use coop_protocol::calibration::ArmCalibration;

use crate::command_check::CommandRejected;

/// One input of the agent core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AgentInput<'a> {
    /// A sensor sample: joint positions and velocities (empty: estimated from the
    /// positions) and the wrist wrench `[f; m]` the object exerts on the
    /// end-effector, in the end-effector frame (as a wrist sensor reports it).
    Sample {
        /// Joint positions, rad.
        q: &'a [f64],
        /// Joint velocities, rad/s (empty: encoders only).
        qd: &'a [f64],
        /// Wrist wrench, end-effector frame.
        wrench: &'a [f64; 6],
    },
    /// A command from the coordinator.
    Command(&'a ArmCommand),
    /// The emergency stop was engaged (`true`) or released.
    EmergencyStop(bool),
    /// The robot reports a fault (`Some`: the driver's words) or none; told every
    /// cycle, the same report again changes nothing.
    RobotFault(Option<&'a str>),
    /// The coordinator's liveliness token appeared (`true`) or vanished.
    CoordinatorLiveliness(bool),
    /// The instant `poll_timeout` gave has come.
    Timeout,
    /// A calibration of this arm from the coordinator (`arm/<i>/calibration`: its
    /// wrist or its base): believed from now on, or refused with the reason.
    Calibration(&'a ArmCalibration),
}

/// What the agent core made of an input.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentHandled {
    /// Taken in.
    Taken,
    /// A sample refused (non-finite, or absurd enough to overflow the model): no
    /// state this cycle; counted and reported as an event.
    SampleRefused(StateError),
    /// A command refused: counted, reported, echoed when the coordinator should know.
    CommandRefused(CommandRejected),
    /// A wrist calibration refused: counted, reported.
    CalibrationRefused(crate::calibration_check::CalibrationRefused),
}

impl AgentHandled {
    /// Whether the input was taken in.
    pub fn is_taken(&self) -> bool {
        matches!(self, AgentHandled::Taken)
    }

    /// A sample's outcome as a result (any other input: `Ok`).
    pub fn sample_result(self) -> Result<(), StateError> {
        match self {
            AgentHandled::SampleRefused(e) => Err(e),
            _ => Ok(()),
        }
    }

    /// A command's outcome as a result (any other input: `Ok`).
    pub fn command_result(self) -> Result<(), CommandRejected> {
        match self {
            AgentHandled::CommandRefused(e) => Err(e),
            _ => Ok(()),
        }
    }
}
