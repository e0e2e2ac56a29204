//! coop's per-arm agent. One agent runs beside each arm: it reads the arm, computes
//! the arm's own model terms with `arm-dynamics`, and turns the coordinator's
//! task-space command d_i into bounded joint torques.
//!
//! # Layout
//! - [`core`]: the agent's sans-IO state machine ([`AgentCore`]): one input type in
//!   (`handle`); `poll_state`, `poll_torques`, `poll_gripper`, `poll_timeout`,
//!   `poll_event`, `stats` out. Modes: following, holding the last command, local
//!   safe mode.
//! - [`input`]: that input type ([`AgentInput`]: a sample, a command, the e-stop, a
//!   robot fault, the coordinator's liveliness, the timeout, a calibration) and
//!   what the core made of one ([`AgentHandled`]).
//! - [`driven`]: the core joined to its arm's `coop_hardware::Driver` ([`DrivenAgent`]):
//!   the fault report before each sample, the outputs to the driver, the e-stop
//!   release that asks a faulted robot to recover.
//! - [`claim`]: one agent per arm — the claim an agent makes before it declares its
//!   arm's token (queries, the coordinator's view), as a machine of its own.
//! - [`driver_fit`]: whether a driver fits the agent before it gets torques — a
//!   wrench or its estimate, and a robot-served model that is the scenario's arm.
//! - [`cancellation`]: the wrench cancellation of eq. (32) at a bounded age — the
//!   agent's own wrench instead of a command's that a slow link made too old.
//! - [`command_check`]: which commands are accepted (agent rule 2) and why others
//!   are refused ([`CommandRejected`]).
//! - [`estimation`]: what a real arm does not tell the agent — q̇ from encoders, the
//!   unmodelled joint torques (momentum observer), the wrist sensor's zero (tare,
//!   tool weight) — and the friction fed forward.
//! - [`estimator`]: those estimators as the one part the core calls each cycle
//!   ([`Estimator`]): q̇, the wrist wrench, the observer, the joint bias, the torque
//!   believed applied.
//! - [`events`]: the events the core reports and the counters it keeps.
//! - [`calibration_check`]: whether a calibration handed to the agent (its wrist, its
//!   base) is believed ([`CalibrationRefused`] when not).
//! - [`torque`]: τ = J_iᵀ d_i (eq. 38), null-space damping for redundant arms, torque
//!   and torque-rate bounds, refusal of non-finite commands.

pub mod calibration_check;
pub mod cancellation;
pub mod claim;
pub mod command_check;
pub mod core;
pub mod driven;
pub mod driver_fit;
pub mod estimation;
pub mod estimator;
pub mod events;
pub mod input;
pub mod torque;

pub use calibration_check::CalibrationRefused;
pub use command_check::CommandRejected;
pub use core::{AgentConfig, AgentCore, HoldGains, Timer};
pub use driven::DrivenAgent;
pub use estimation::{
    AppliedTorque, EstimationConfig, MomentumObserver, SensorLead, VelocityEstimator, WrenchSource,
};
pub use estimator::Estimator;
pub use events::{AgentEvent, AgentStats, SafeCause};
pub use input::{AgentHandled, AgentInput};
pub use torque::{Saturation, TorqueConfig, TorqueError, TorqueOutput};
