//! Commissioning estimators (`docs/calibration.md`): what a cell must measure about
//! itself before its first carry, from data its arms and sensors give.
//!
//! # Layout
//! - [`wrist`]: a wrist force/torque sensor's bias and the tool's mass and centre of
//!   mass beyond it, by linear least squares over static poses; the poses' gravity
//!   directions checked for conditioning first; [`wrist_poses`], the poses that
//!   calibration visits (the last three joints turned, within their limits, the
//!   set checked before the arm moves).
//! - [`bases`]: every arm's base relative to arm 0's, and the grasp between them,
//!   from a jointly held object (the closed chain AZ = XB, Gauss–Newton on SE(3)).
//! - [`payload`]: the object's mass, centre of mass and inertia from the arms'
//!   summed wrenches and its motion while carried (Newton–Euler, linear in ten
//!   parameters).
//! - [`file`]: the calibration file — what was estimated, when, with what residual,
//!   for which arms and tools — and the check that refuses one made for another cell.
//!
//! Everything is plain computation on samples a caller gathered: the task service
//! that moves the arms and averages the readings is an adapter around it.

pub mod bases;
pub mod file;
mod lsq;
pub mod payload;
pub mod wrist;
pub mod wrist_poses;

pub use bases::{BasesEstimate, BasesRefusal, HeldPose, estimate_bases};
pub use payload::{CarriedSample, PayloadEstimate, PayloadRefusal, estimate_payload};
pub use wrist::{StaticSample, WristEstimate, WristRefusal, condition_of, estimate_wrist};
pub use wrist_poses::wrist_poses;
