//! A body of the cell: a rigid set of solids that moves as one (an arm's link, its
//! base, the object, a support, an obstacle), with a bounding ball for the broad phase.

use nalgebra::{Isometry3, Point3};

use crate::solid::Solid;

/// What a body is, for the allowed-collision matrix and for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// A body of arm `arm`: its base (`link: None`) or moving body `link`.
    Link {
        /// The arm, 0-based.
        arm: usize,
        /// The moving body (0-based, as the arm's joints move them), or the base.
        link: Option<usize>,
        /// Whether it carries the tip (the gripper rides on it).
        gripper: bool,
    },
    /// The carried object.
    Object,
    /// A support (`[[supports]]`, index).
    Support(usize),
    /// An obstacle (`[[obstacles]]`, index).
    Obstacle(usize),
}

impl BodyKind {
    /// The arm it belongs to, if one.
    pub fn arm(&self) -> Option<usize> {
        match *self {
            BodyKind::Link { arm, .. } => Some(arm),
            _ => None,
        }
    }

    /// A support or an obstacle: fixed in the cell.
    pub fn is_environment(&self) -> bool {
        matches!(self, BodyKind::Support(_) | BodyKind::Obstacle(_))
    }
}

/// One solid of a body, at its frame in the body's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The solid's frame in the body's frame.
    pub origin: Isometry3<f64>,
    /// The solid.
    pub solid: Solid,
}

impl Part {
    /// The part's centre in the body's frame and its bounding radius.
    pub fn bound(&self) -> (Point3<f64>, f64) {
        (self.origin * self.solid.centre(), self.solid.bound_radius())
    }
}

/// A rigid body of the collision model.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Its name in messages (`arm 0 forearm_link`, `table`, `object`).
    pub name: String,
    /// What it is.
    pub kind: BodyKind,
    /// Its solids.
    pub parts: Vec<Part>,
    /// A ball that holds every part: centre in the body's frame, radius.
    pub bound: (Point3<f64>, f64),
}

impl Body {
    /// A body of `parts` (its bounding ball computed from them).
    pub fn new(name: impl Into<String>, kind: BodyKind, parts: Vec<Part>) -> Self {
        let bound = bounding_ball(&parts);
        Self {
            name: name.into(),
            kind,
            parts,
            bound,
        }
    }
}

/// A ball about the parts' bounding-box centre that holds every part's ball.
fn bounding_ball(parts: &[Part]) -> (Point3<f64>, f64) {
    if parts.is_empty() {
        return (Point3::origin(), 0.0);
    }
    let mut lo = Point3::from([f64::INFINITY; 3]);
    let mut hi = Point3::from([f64::NEG_INFINITY; 3]);
    for p in parts {
        let (c, r) = p.bound();
        for k in 0..3 {
            lo[k] = lo[k].min(c[k] - r);
            hi[k] = hi[k].max(c[k] + r);
        }
    }
    let centre = nalgebra::center(&lo, &hi);
    let radius = parts
        .iter()
        .map(|p| {
            let (c, r) = p.bound();
            (c - centre).norm() + r
        })
        .fold(0.0, f64::max);
    (centre, radius)
}
