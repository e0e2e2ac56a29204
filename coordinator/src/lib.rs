//! coop's coordinator: the cooperative kineto-statics and the dynamic force/motion
//! control law of "Dynamic force/motion control of cooperative robot systems"
//! (`docs/paper.md`: the equations as coop uses them, the errata, the signs), and the
//! coordinator's sans-IO core, as plain, I/O-free code.
//!
//! # Layout
//! Three folders, one concern each; each depends only on the ones before it.
//!
//! [`law`] — the paper's mathematics, no state machine:
//! - [`law::grasp`]: W, V, W† / W‡ and U = [W† V] with its inverse by block structure
//!   (eqs. 4–12, 17).
//! - [`law::cooperative_state`]: absolute pose and twist, relative twists, h_a, h_r
//!   and their object-frame forms (eqs. 8, 17, 26), and the output map T, T⁻¹, Ṫv.
//! - [`law::orientation`]: the paper's orientation error (eq. 35, corrected) and the
//!   unit-quaternion error.
//! - [`law::control_law`]: α (eq. 34) and the decoupling action d (eq. 32).
//! - [`law::integral`]: integral action on the absolute and internal errors (not in
//!   the paper), with its stability bounds, anti-windup and modes.
//! - [`law::rpy`]: the same law in roll–pitch–yaw coordinates with E(x) (eqs. 20–24).
//! - [`law::config`]: gains and choices as read from scenario files, with validation.
//! - [`law::arm_input`]: what each arm reports to the control law every cycle.
//! - [`law::trajectory`]: the task — desired absolute motion (waypoints,
//!   minimum-jerk timing) and the desired internal wrenches over time.
//! - [`law::arm_law`]: every arm on its own (single-arm task-space computed torque),
//!   for the phases in which the arms do not hold the object together.
//!
//! [`core`] — the state machine ([`CoordinatorCore`]: one input type in, `poll_*`
//! out; `docs/cores.md`), its files listed in its own map.
//!
//! [`task`] — the service: the queue of tasks and their phases — approach, grasp,
//! carry, place, release — each with its law and the checks that end it.
//!
//! Data flow per cycle: `ArmState` × K → [`StateInputs`] → `ArmInput` × K →
//! [`CooperativeState::update`] → α → [`Controller::step`] → d_i × K →
//! `ArmCommand` × K, which the arm agents turn into τ_i = J_iᵀ d_i.

pub mod core;
pub mod law;
pub mod task;

pub use coop_protocol::CellMode;
pub use core::accuracy::{Accuracy, AccuracySummary, internal_errors};
pub use core::arms::{Arm, ArmLink, Unfit};
pub use core::clearance::ClearanceConfig;
pub use core::events::{CoordinatorStats, Event, ReasonCounts};
pub use core::input::{CoordinatorInput, Handled, InputRecord};
pub use core::prediction::StateInputs;
pub use core::recorded::{InputLog, Recorded};
pub use core::round_trips::{RoundTrips, ValidityShort};
pub use core::schedule::{GainSchedule, ScheduleConfig, delay_margin, internal_stiffness};
pub use core::supervisor::{Supervisor, SupervisorConfig};
pub use core::timing::{Answering, StepClock, TimingConfig};
pub use core::trip::{TripConfig, TripMonitor, TripReason};
pub use core::validity::Validity;
pub use core::{CoordinatorConfig, CoordinatorCore, StateRejected, StepError, Timer};
pub use law::arm_input::ArmInput;
pub use law::config::{ConfigError, ControllerConfig, Formulation, Gains, InverseKind};
pub use law::control_law::{ControlError, Controller, Reference};
pub use law::cooperative_state::CooperativeState;
pub use law::grasp::{Grasp, GraspError, RightInverse, Topology};
pub use law::integral::{IntegralAction, IntegralGains, IntegralMode};
pub use law::orientation::{
    OrientationErrorKind, orientation_error, paper_error, quaternion_error,
};
pub use law::trajectory::{
    InternalChange, InternalSchedule, TaskError, Timing, Trajectory, Waypoint,
};
pub use task::ValidatedTask;
