//! Commissioning estimators (`docs/calibration.md`): what a cell must measure about
//! itself before its first carry, from data its arms and sensors give.
//!
//! # Layout
//! - [`wrist`]: a wrist force/torque sensor's bias and the tool's mass and centre of
//!   mass beyond it, by linear least squares over static poses; the poses' gravity
//!   directions checked for conditioning first.
//!
//! Everything is plain computation on samples a caller gathered: the task service
//! that moves the arms and averages the readings is an adapter around it.

pub mod wrist;

pub use wrist::{StaticSample, WristEstimate, WristRefusal, estimate_wrist};
