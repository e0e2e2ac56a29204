//! coop's coordinator: the cooperative kineto-statics and the dynamic force/motion
//! control law of "Dynamic force/motion control of cooperative robot systems"
//! (`shared/seed-paper.txt`, corrected by `shared/paper-notes.md`), as plain,
//! I/O-free code.
//!
//! # Layout
//! - [`grasp`]: W, V, W† / W‡ and U = [W† V] with its inverse by block structure
//!   (eqs. 4–12, 17).
//! - [`cooperative_state`]: absolute pose and twist, relative twists, h_a, h_r and
//!   their object-frame forms (eqs. 8, 17, 26), and the output map T, T⁻¹, Ṫv.
//! - [`orientation`]: the paper's orientation error (eq. 35, corrected) and the
//!   unit-quaternion error.
//! - [`control_law`]: α (eq. 34) and the decoupling action d (eq. 32).
//! - [`rpy`]: the same law in roll–pitch–yaw coordinates with E(x) (eqs. 20–24).
//! - [`config`]: gains and choices as read from scenario files, with validation.
//! - [`input`]: what each arm reports to the coordinator every cycle.
//! - [`trajectory`]: the task — desired absolute motion (waypoints, minimum-jerk
//!   timing) and the desired internal wrenches over time.
//! - [`core`]: the coordinator's I/O-free state machine around the control law:
//!   state messages and time in, commands out.
//! - [`supervisor`]: per-arm round trip and state age from echoed timestamps,
//!   staleness, the cell's hold and bumpless resync.
//! - [`trip`]: the healthy envelope (internal force and position errors, torque
//!   saturation); outside it for long enough, the cell stops every arm, latched.
//!
//! Data flow per cycle: `ArmInput` × K → [`CooperativeState::update`] → α →
//! [`Controller::step`] → d_i × K, which the arm agents turn into τ_i = J_iᵀ d_i.

pub mod config;
pub mod control_law;
pub mod cooperative_state;
pub mod core;
pub mod grasp;
pub mod input;
pub mod orientation;
pub mod rpy;
pub mod supervisor;
pub mod trajectory;
pub mod trip;

pub use config::{ConfigError, ControllerConfig, Formulation, Gains, InverseKind};
pub use control_law::{ControlError, Controller, Reference};
pub use cooperative_state::CooperativeState;
pub use core::{CoordinatorConfig, CoordinatorCore, StateRejected, StepError};
pub use grasp::{Grasp, GraspError, RightInverse, Topology};
pub use input::ArmInput;
pub use orientation::{OrientationErrorKind, orientation_error, paper_error, quaternion_error};
pub use supervisor::{ArmLink, CellMode, TimingConfig};
pub use trajectory::{InternalChange, InternalSchedule, Timing, Trajectory, Waypoint};
pub use trip::{TripConfig, TripMonitor, TripReason};
