//! The rigid object's state: what the world integrates and the supports touch.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// The rigid object.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    /// Mass, kg.
    pub mass: f64,
    /// Principal inertia about the centre of mass, body axes.
    pub inertia: Matrix3<f64>,
    /// Pose of the body frame (origin at the centre of mass).
    pub pose: Isometry3<f64>,
    /// Linear velocity of the centre of mass, world frame.
    pub velocity: Vector3<f64>,
    /// Angular velocity, world frame.
    pub angular_velocity: Vector3<f64>,
}
