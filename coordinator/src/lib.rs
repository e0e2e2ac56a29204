//! coop's coordinator: the cooperative kineto-statics and the dynamic force/motion
//! control law of "Dynamic force/motion control of cooperative robot systems"
//! (`docs/paper.md`: the equations as coop uses them, the errata, the signs), and the
//! coordinator's sans-IO core, as plain, I/O-free code.
//!
//! # Layout
//! The physics:
//! - [`grasp`]: W, V, W† / W‡ and U = [W† V] with its inverse by block structure
//!   (eqs. 4–12, 17).
//! - [`cooperative_state`]: absolute pose and twist, relative twists, h_a, h_r and
//!   their object-frame forms (eqs. 8, 17, 26), and the output map T, T⁻¹, Ṫv.
//! - [`orientation`]: the paper's orientation error (eq. 35, corrected) and the
//!   unit-quaternion error.
//! - [`control_law`]: α (eq. 34) and the decoupling action d (eq. 32).
//! - [`integral`]: integral action on the absolute and internal errors (not in the
//!   paper), with its stability bounds, anti-windup and modes.
//! - [`rpy`]: the same law in roll–pitch–yaw coordinates with E(x) (eqs. 20–24).
//! - [`config`]: gains and choices as read from scenario files, with validation.
//! - [`input`]: what each arm reports to the control law every cycle.
//! - [`trajectory`]: the task — desired absolute motion (waypoints, minimum-jerk
//!   timing) and the desired internal wrenches over time.
//!
//! The core (`handle_*` inputs, `poll_*` outputs; see [`CoordinatorCore`]):
//! - [`core`]: the state machine — states, liveliness, timeouts in; stamped
//!   commands, events, the next wake-up out.
//! - [`timing`]: the timing rules — when to step, staleness, extrapolation, blends.
//! - [`cycle`]: rule 0 — who is answered when: steps that begin a cycle, answers on
//!   arrival within it, the deadline step.
//! - [`links`]: each arm's latest state, round trip and age from echoed timestamps,
//!   liveliness, safe-mode spell; whether it lets the cell run.
//! - [`state_input`]: a state message → the control law's input, moved over its age.
//! - [`supervisor`]: the cell's modes (starting, running, holding, tripped), the task
//!   clock, the reference of every step, hold, resync and bumpless blends.
//! - [`schedule`]: the gains scheduled on the measured round trip (the delay-margin
//!   rule), bounded below, bumpless.
//! - [`trip`]: the healthy envelope; outside it for long enough, the cell stops
//!   every arm, latched.
//! - [`status`]: the status message built from the core's parts.
//! - [`events`]: the events the core reports and the counters it keeps.
//! - [`core::input`]: the core's one input type ([`CoordinatorInput`]), what it made
//!   of one ([`Handled`]), and [`Recorded`], the core that logs each input first.
//!
//! The service (tasks at run time, see [`task`]):
//! - [`task`]: the queue of tasks and their phases — approach, grasp, carry, place,
//!   release — each with its law and the checks that end it.
//! - [`arm_law`]: every arm on its own (single-arm task-space computed torque), for
//!   the phases in which the arms do not hold the object together.
//!
//! Data flow per cycle: `ArmState` × K → [`StateInputs`] → `ArmInput` × K →
//! [`CooperativeState::update`] → α → [`Controller::step`] → d_i × K →
//! `ArmCommand` × K, which the arm agents turn into τ_i = J_iᵀ d_i.

pub mod arm_law;
pub mod config;
pub mod control_law;
pub mod cooperative_state;
pub mod core;
pub mod cycle;
pub mod events;
pub mod grasp;
pub mod input;
pub mod integral;
pub mod links;
pub mod orientation;
pub mod rpy;
pub mod schedule;
pub mod state_input;
pub mod status;
pub mod supervisor;
pub mod task;
pub mod timing;
pub mod trajectory;
pub mod trip;
pub mod validity;

pub use config::{ConfigError, ControllerConfig, Formulation, Gains, InverseKind};
pub use control_law::{ControlError, Controller, Reference};
pub use coop_protocol::CellMode;
pub use cooperative_state::CooperativeState;
pub use core::input::{CoordinatorInput, Handled, InputLog, InputRecord, Recorded};
pub use core::{CoordinatorConfig, CoordinatorCore, StateRejected, StepError, Timer};
pub use events::{CoordinatorStats, Event, ReasonCounts};
pub use grasp::{Grasp, GraspError, RightInverse, Topology};
pub use input::ArmInput;
pub use integral::{IntegralAction, IntegralGains, IntegralMode};
pub use links::{Arm, ArmLink, Unfit};
pub use orientation::{OrientationErrorKind, orientation_error, paper_error, quaternion_error};
pub use schedule::{GainSchedule, ScheduleConfig, delay_margin, internal_stiffness};
pub use state_input::StateInputs;
pub use supervisor::{Supervisor, SupervisorConfig};
pub use task::ValidatedTask;
pub use timing::{Answering, StepClock, TimingConfig};
pub use trajectory::{InternalChange, InternalSchedule, TaskError, Timing, Trajectory, Waypoint};
pub use trip::{TripConfig, TripMonitor, TripReason};
pub use validity::Validity;
