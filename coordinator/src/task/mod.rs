//! The cell as a service: tasks submitted at run time, each taken through its phases —
//! approach, grasp, carry, place, release — with the law each phase needs (every arm
//! on its own, or the paper's cooperative law) and a bumpless hand-over between them.
//!
//! - [`plan`]: the poses and timing of a task (pre-grasp and grasp poses, the object's
//!   path, the lowering), from the request, the grasp frames and the limits.
//! - [`relax`]: the move that lets go of the fingers' preload on the resting object
//!   before the lift.
//! - [`runner`]: the state machine that runs the queue of tasks, phase by phase, with
//!   the checks that end a phase (arrival, contact, support) or abort the task.
//! - [`validate`]: the checks before acceptance (reachability, joint limits,
//!   singularities, speeds, static torques along the whole path).
//! - [`validated`]: a task as its validation left it, and its record form.
//! - [`journal`]: the accepted tasks' append-only journal (records framed and
//!   checked; the tasks a restarted coordinator still owes).
//! - [`snapshot`]: what a restarted coordinator needs to know of its predecessor's
//!   tasks.
//! - [`survey`]: what a calibration gathers at its stops and the estimate it makes
//!   (`coop_calibration`'s estimators); its stops are chosen by
//!   [`validate::survey`].
//! - [`support`]: whether the object rests on the cell's supports at a pose (a place
//!   pose, or where a scenario puts it).
//! - [`config`]: its parameters.

pub mod config;
pub mod contact;
pub mod journal;
pub mod plan;
pub mod relax;
pub mod runner;
pub mod snapshot;
pub mod support;
pub mod survey;
pub mod validate;
pub mod validated;

pub use config::{CellLimits, TaskConfig};
pub use plan::{Plan, leg_duration};
pub use runner::{Control, Law, TaskRecord, TaskRunner};
pub use snapshot::{RunningTask, TaskSnapshot};
pub use validate::Validator;
pub use validated::{Validated, ValidatedTask, ValidationInput};
