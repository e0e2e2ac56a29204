//! coop's per-arm agent. One agent runs beside each arm: it reads the arm, computes
//! the arm's own model terms with `arm-dynamics`, and turns the coordinator's
//! task-space command d_i into bounded joint torques.
//!
//! # Layout
//! - [`torque`]: τ = J_iᵀ d_i (eq. 38), null-space damping for redundant arms, torque
//!   and torque-rate bounds, refusal of non-finite commands.
//!
//! The agent's state machine (deadlines, safe hold) and its Zenoh shell come with the
//! closed-loop and distribution work; see `docs/architecture.md`.

pub mod torque;

pub use torque::{Saturation, TorqueConfig, TorqueError, TorqueOutput};
