//! The runner's words for moves, used by every part of it: which law drives the arms
//! ([`Law`]), why a move brakes ([`Stop`]), how an interrupted move goes on
//! ([`Resume`]), and what a user asks of the running task ([`Control`]).

use coop_protocol::GripperCommand;
use coop_protocol::task::Phase;
use nalgebra::Isometry3;

use crate::task::plan::Leg;

/// Which law drives the arms this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// Every arm on its own (`arm_law`), toward `TaskRunner::arm_reference`.
    PerArm,
    /// The paper's cooperative law on the supervisor's reference.
    Cooperative,
}

/// What a user asks of the running task (the wire's [`TaskAction`]).
pub use coop_protocol::task::TaskAction as Control;

/// Why a move is braking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// To pause.
    Pause,
    /// To cancel.
    Cancel,
}

/// The move a brake interrupted, and how to go on with it.
#[derive(Debug, Clone, PartialEq)]
pub enum Resume {
    /// Each arm to its target (approach, onto the grasp).
    Arms {
        /// The interrupted phase.
        phase: Phase,
        /// Per arm, the poses its move still passes through, the last where it ends.
        poses: Vec<Vec<Isometry3<f64>>>,
        /// Onto the grasp (it closes after), or to the pre-grasp.
        onto_grasp: bool,
    },
    /// The object along the rest of its carry.
    Carry {
        /// The carry's remaining legs, each as slow as validated.
        legs: Vec<Leg>,
    },
    /// The object down onto its support.
    Lower {
        /// The weight the arms carried when the lowering began, N.
        weight: f64,
    },
}

impl Resume {
    /// The phase it was interrupted in.
    pub fn phase(&self) -> Phase {
        match self {
            Resume::Arms { phase, .. } => *phase,
            Resume::Carry { .. } => Phase::Carry,
            Resume::Lower { .. } => Phase::Place,
        }
    }

    /// The law that drives it.
    pub fn law(&self) -> Law {
        match self {
            Resume::Arms { .. } => Law::PerArm,
            _ => Law::Cooperative,
        }
    }

    /// What the grippers do while it is stopped.
    pub fn gripper(&self) -> GripperCommand {
        match self {
            Resume::Arms { .. } => GripperCommand::Keep,
            _ => GripperCommand::Close,
        }
    }
}
