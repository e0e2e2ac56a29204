//! Which commands an agent accepts (`docs/protocol.md`, agent rule 2): well-formed,
//! for this arm, newer than the last accepted, answering a state already sent,
//! within its deadline and not valid for longer than any command may be; in safe
//! mode, only one computed after the coordinator saw `safe` (or a stop); never while
//! the emergency stop is engaged.

use coop_protocol::{AgentMode, ArmCommand, CommandMode, MessageError};

/// Why a command was not accepted (the previous one stays in force).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRejected {
    /// Malformed.
    #[error("malformed command: {0}")]
    Malformed(#[from] MessageError),
    /// Not for this arm.
    #[error("command for arm {got}, this is arm {expected}")]
    WrongArm {
        /// This agent's arm.
        expected: u16,
        /// Arm in the command.
        got: u16,
    },
    /// Sequence number not newer than the last accepted one (replay or reordering).
    #[error("command seq {got} is not newer than {last}")]
    OutOfOrder {
        /// Last accepted.
        last: u64,
        /// Received.
        got: u64,
    },
    /// Claims to answer a state this agent has not sent yet.
    #[error("command answers state {got}, newest sent is {newest}")]
    FromTheFuture {
        /// Newest state sequence sent.
        newest: u64,
        /// Claimed.
        got: u64,
    },
    /// Its deadline has already passed.
    #[error("command expired {late_ns} ns ago")]
    Expired {
        /// How late it arrived.
        late_ns: u64,
    },
    /// Its deadline lies further ahead than any command may be valid.
    #[error("command deadline {ahead_ns} ns ahead, at most {max_ns} ns allowed")]
    DeadlineTooFar {
        /// How far ahead.
        ahead_ns: u64,
        /// The bound (`max_validity_ns`).
        max_ns: u64,
    },
    /// The emergency stop is engaged: no command is applied until it is released.
    #[error("emergency stop engaged")]
    EmergencyStop,
    /// The robot stopped itself and has not recovered: no command is applied.
    #[error("the robot reports a fault and takes no torques")]
    RobotFault,
    /// In safe mode, only a command computed after the coordinator saw `Safe` counts.
    #[error("safe mode: command answers state {got}, safe mode was reported from state {since}")]
    NotAcknowledgingSafe {
        /// First state that reported Safe.
        since: u64,
        /// The state the command answers.
        got: u64,
    },
}

impl CommandRejected {
    /// A short, stable name of the reason, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            CommandRejected::Malformed(e) => e.kind(),
            CommandRejected::WrongArm { .. } => "wrong_arm",
            CommandRejected::OutOfOrder { .. } => "out_of_order",
            CommandRejected::FromTheFuture { .. } => "from_the_future",
            CommandRejected::Expired { .. } => "expired",
            CommandRejected::DeadlineTooFar { .. } => "deadline_too_far",
            CommandRejected::EmergencyStop => "emergency_stop",
            CommandRejected::RobotFault => "robot_fault",
            CommandRejected::NotAcknowledgingSafe { .. } => "not_acknowledging_safe",
        }
    }
}

impl CommandRejected {
    /// The reason as the states echo it; None for a command meant for another arm
    /// (nothing of it is this agent's to echo).
    pub fn echoed_kind(&self) -> Option<coop_protocol::RefusalKind> {
        use coop_protocol::RefusalKind as K;
        Some(match self {
            CommandRejected::Malformed(_) => K::Malformed,
            CommandRejected::WrongArm { .. } => return None,
            CommandRejected::OutOfOrder { .. } => K::OutOfOrder,
            CommandRejected::FromTheFuture { .. } => K::FromTheFuture,
            CommandRejected::Expired { .. } => K::Expired,
            CommandRejected::DeadlineTooFar { .. } => K::DeadlineTooFar,
            CommandRejected::EmergencyStop => K::EmergencyStop,
            CommandRejected::RobotFault => K::RobotFault,
            CommandRejected::NotAcknowledgingSafe { .. } => K::NotAcknowledgingSafe,
        })
    }
}

/// What the check needs to know of the agent.
#[derive(Debug, Clone, Copy)]
pub struct Receiver {
    /// This agent's arm.
    pub arm: u16,
    /// The last accepted command's sequence number (None: none yet, or a new
    /// coordinator took over).
    pub last_seq: Option<u64>,
    /// The newest state sent.
    pub newest_state: u64,
    /// The agent's mode.
    pub mode: AgentMode,
    /// First state that reported safe mode (None: not reported yet).
    pub safe_since_seq: Option<u64>,
    /// The emergency stop is engaged.
    pub estopped: bool,
    /// The robot reports a fault.
    pub robot_fault: bool,
    /// A command may be valid for at most this long ahead, ns.
    pub max_validity_ns: u64,
}

/// Checks `cmd` received at `now_ns` (agent clock).
pub fn check(r: &Receiver, now_ns: u64, cmd: &ArmCommand) -> Result<(), CommandRejected> {
    if r.estopped {
        return Err(CommandRejected::EmergencyStop);
    }
    if r.robot_fault {
        return Err(CommandRejected::RobotFault);
    }
    cmd.validate()?;
    if cmd.arm != r.arm {
        return Err(CommandRejected::WrongArm {
            expected: r.arm,
            got: cmd.arm,
        });
    }
    if let Some(last) = r.last_seq.filter(|&l| cmd.seq <= l) {
        return Err(CommandRejected::OutOfOrder { last, got: cmd.seq });
    }
    if cmd.state_seq > r.newest_state {
        return Err(CommandRejected::FromTheFuture {
            newest: r.newest_state,
            got: cmd.state_seq,
        });
    }
    if now_ns > cmd.deadline_ns {
        return Err(CommandRejected::Expired {
            late_ns: now_ns - cmd.deadline_ns,
        });
    }
    if cmd.deadline_ns - now_ns > r.max_validity_ns {
        return Err(CommandRejected::DeadlineTooFar {
            ahead_ns: cmd.deadline_ns - now_ns,
            max_ns: r.max_validity_ns,
        });
    }
    // A stop is always obeyed: in safe mode it only keeps the arm there.
    if r.mode == AgentMode::Safe && cmd.mode != CommandMode::Stop {
        let since = r.safe_since_seq.unwrap_or(u64::MAX);
        if cmd.state_seq < since {
            return Err(CommandRejected::NotAcknowledgingSafe {
                since,
                got: cmd.state_seq,
            });
        }
    }
    Ok(())
}
