//! The paper's mathematics as coop uses it (`docs/paper.md`): the grasp's maps, the
//! cooperative state, the orientation errors, the control law and its integral
//! action, the RPY formulation, the task's reference and each arm's own law. Plain
//! functions and workspaces; no state machine, no time but what the caller gives.

pub mod arm_input;
pub mod arm_law;
pub mod config;
pub mod control_error;
pub mod control_law;
pub mod cooperative_state;
pub mod grasp;
pub mod integral;
pub mod orientation;
pub mod rpy;
pub mod trajectory;
