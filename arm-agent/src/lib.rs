//! coop's per-arm agent. One agent runs beside each arm: it reads the arm, computes
//! the arm's own model terms with `arm-dynamics`, and turns the coordinator's
//! task-space command d_i into bounded joint torques.
//!
//! # Layout
//! - [`core`]: the agent's I/O-free state machine ([`AgentCore`]): sensor sample →
//!   state message; command → validity checks; time → mode (following, holding the
//!   last command, local safe mode) → joint torques.
//! - [`torque`]: τ = J_iᵀ d_i (eq. 38), null-space damping for redundant arms, torque
//!   and torque-rate bounds, refusal of non-finite commands.

pub mod core;
pub mod torque;

pub use core::{AgentConfig, AgentCore, CommandRejected, HoldGains};
pub use torque::{Saturation, TorqueConfig, TorqueError, TorqueOutput};
