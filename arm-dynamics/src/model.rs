//! The arm as a serial chain: joints with fixed placements, moving bodies, a tip frame.
//!
//! Every loader (DH table, URDF) produces this one form, so the algorithms have a
//! single input: body `i` is placed at `body(i-1) · origin_i · motion_i(q_i)`, where
//! `motion_i` is a rotation about, or a translation along, the joint axis.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::collision::CollisionShape;
use crate::inertia::RigidInertia;
use crate::visual::Visual;

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis by `q + offset` rad.
    Revolute,
    /// Translation along the axis by `q + offset` m.
    Prismatic,
}

/// Position, velocity and effort bounds of one joint (SI units; ±∞ where unbounded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position bound, rad or m.
    pub lower: f64,
    /// Upper position bound, rad or m.
    pub upper: f64,
    /// Speed bound, rad/s or m/s.
    pub velocity: f64,
    /// Torque or force bound, N·m or N.
    pub effort: f64,
}

impl JointLimits {
    /// No bounds at all.
    pub fn unbounded() -> Self {
        Self {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            effort: f64::INFINITY,
        }
    }
}

/// One movable joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (from the URDF, or `joint<i>` for DH tables).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Placement of the joint frame in the previous body's frame (the base frame for
    /// the first joint).
    pub origin: Isometry3<f64>,
    /// Joint axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Constant added to q before it moves the joint (DH θ or d offset).
    pub offset: f64,
    /// Bounds.
    pub limits: JointLimits,
    /// Reflected rotor inertia (motor inertia × gear ratio²), added to M's diagonal, kg·m².
    pub armature: f64,
}

impl Joint {
    /// The joint's motion `motion(q)` as a rigid transform of the joint frame.
    pub fn motion(&self, q: f64) -> Isometry3<f64> {
        let s = q + self.offset;
        match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, s),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * s),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// A serial arm: `joints[i]` moves `bodies[i]`; the tip frame hangs on the last body.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    /// Model name, for messages.
    pub name: String,
    /// Movable joints, base to tip.
    pub joints: Vec<Joint>,
    /// Inertia of each moving body in its own frame (lumped with everything rigidly
    /// attached to it).
    pub bodies: Vec<RigidInertia>,
    /// Tip (end-effector) frame in the last body's frame.
    pub tip: Isometry3<f64>,
    /// Mounting of the base frame in the world frame. Identity unless the arm is
    /// placed in a cell; all outputs of [`crate::ArmDynamics`] are in the world frame.
    pub base: Isometry3<f64>,
    /// Shapes to draw (a URDF's visual or collision geometry; none from a DH table).
    pub visuals: Vec<Visual>,
    /// The URDF's collision geometry (none from a DH table).
    pub collision: Vec<CollisionShape>,
    /// Each moving body's name: the URDF link a movable joint moves (`link<i>` for a
    /// DH table).
    pub body_names: Vec<String>,
    /// The base link's name (`base` for a DH table).
    pub base_name: String,
}

impl ArmModel {
    /// Number of joints (degrees of freedom).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The same arm mounted at `base` in the world.
    pub fn with_base(mut self, base: Isometry3<f64>) -> Self {
        self.base = base;
        self
    }

    /// The same arm with `tool` lumped into its last body at the tip, in place of
    /// `old` (taken out when the body holds it).
    pub fn with_tool(mut self, old: Option<&RigidInertia>, tool: &RigidInertia) -> Self {
        let tip = self.tip;
        if let Some(body) = self.bodies.last_mut() {
            if let Some(old) = old {
                *body = body.removed(&old.transformed(&tip)).unwrap_or(*body);
            }
            *body = body.combined(&tool.transformed(&tip));
        }
        self
    }

    /// Torque (force) limits of all joints.
    pub fn effort_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.effort).collect()
    }

    /// Tip pose for joint positions `q` (world frame): the plain product of the
    /// chain, used by loaders and tests; the per-cycle path is [`crate::ArmDynamics`].
    pub fn forward_kinematics(&self, q: &[f64]) -> Isometry3<f64> {
        let mut t = self.base;
        for (j, &qi) in self.joints.iter().zip(q) {
            t = t * j.origin * j.motion(qi);
        }
        t * self.tip
    }

    /// Total mass of the moving bodies, kg.
    pub fn moving_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}

/// max_k |τ_k| / limit_k: how near torques `tau` come to their `limits` (1: at one).
pub fn torque_ratio(tau: &[f64], limits: &[f64]) -> f64 {
    tau.iter()
        .zip(limits)
        .map(|(t, l)| t.abs() / l)
        .fold(0.0, f64::max)
}
