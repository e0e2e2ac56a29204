//! Why the coordinator core refused a state ([`StateRejected`]) and why a step
//! produced no commands ([`StepError`]).

use coop_protocol::MessageError;

use crate::law::control_error::ControlError;

/// Why a state message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateRejected {
    /// Malformed (version, sizes, NaN).
    #[error("arm {arm}: malformed state: {error}")]
    Malformed {
        /// Arm the message claims.
        arm: u16,
        /// The defect.
        error: MessageError,
    },
    /// Not an arm of this cell.
    #[error("state from unknown arm {0}")]
    UnknownArm(u16),
    /// Not newer than the state already held (replay or reordering).
    #[error("arm {arm}: state seq {got} is not newer than {last}")]
    OutOfOrder {
        /// Arm.
        arm: u16,
        /// Held sequence.
        last: u64,
        /// Received.
        got: u64,
    },
    /// A state naming arm `arm` on arm `on`'s key.
    #[error("state of arm {arm} on arm {on}'s key")]
    WrongKey {
        /// The arm whose key it came on.
        on: u16,
        /// The arm it names.
        arm: u16,
    },
}

impl StateRejected {
    /// A short, stable name of the reason, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            StateRejected::Malformed { error, .. } => error.kind(),
            StateRejected::UnknownArm(_) => "unknown_arm",
            StateRejected::OutOfOrder { .. } => "out_of_order",
            StateRejected::WrongKey { .. } => "arm_mismatch",
        }
    }
}

/// Why a step produced no commands.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Some arm has never reported.
    #[error("no state yet from arm {0}")]
    Waiting(u16),
    /// Some arm is at a kinematic singularity (no Λ).
    #[error("arm {0} reports a singular Jacobian")]
    Singular(u16),
    /// The control law refused the inputs.
    #[error(transparent)]
    Control(#[from] ControlError),
}
