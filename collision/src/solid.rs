//! The primitives of the collision model and the signed distance between two of
//! them, placed in the world. Distances are parry's: closed form for balls and
//! capsules (a capsule is a segment with a radius), GJK/EPA (`parry3d::query::contact`)
//! when a box takes part.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::na as pa;
use parry3d_f64::query::{self, PointQuery};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Segment, SupportMap};

use crate::convert;

/// A convex primitive in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A sphere about the frame's origin.
    Ball {
        /// Radius, m.
        radius: f64,
    },
    /// The points within `radius` of the segment from `a` to `b`.
    Capsule {
        /// One end of its segment, m.
        a: Point3<f64>,
        /// The other end, m.
        b: Point3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// A box about the frame's origin, axes along the frame's.
    Cuboid {
        /// Half its edges, m.
        half: Vector3<f64>,
    },
}

impl Solid {
    /// The radius of the smallest ball about [`Self::centre`] that holds it.
    pub fn bound_radius(&self) -> f64 {
        match *self {
            Solid::Ball { radius } => radius,
            Solid::Capsule { a, b, radius } => 0.5 * (b - a).norm() + radius,
            Solid::Cuboid { half } => half.norm(),
        }
    }

    /// Its centre in its frame.
    pub fn centre(&self) -> Point3<f64> {
        match *self {
            Solid::Capsule { a, b, .. } => nalgebra::center(&a, &b),
            _ => Point3::origin(),
        }
    }
}

/// A solid placed in the world: a ball's centre, a capsule's ends, a box's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placed {
    /// A ball at `centre`.
    Ball {
        /// Centre, world.
        centre: Point3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// A capsule between world points.
    Capsule {
        /// One end, world.
        a: Point3<f64>,
        /// The other end, world.
        b: Point3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// A box at `pose`.
    Cuboid {
        /// Its pose in the world.
        pose: Isometry3<f64>,
        /// Half its edges.
        half: Vector3<f64>,
    },
}

impl Placed {
    /// `solid` with its frame at `pose` in the world.
    pub fn new(solid: &Solid, pose: &Isometry3<f64>) -> Self {
        match *solid {
            Solid::Ball { radius } => Placed::Ball {
                centre: Point3::from(pose.translation.vector),
                radius,
            },
            Solid::Capsule { a, b, radius } => Placed::Capsule {
                a: pose * a,
                b: pose * b,
                radius,
            },
            Solid::Cuboid { half } => Placed::Cuboid { pose: *pose, half },
        }
    }

    /// A ball seen as a capsule of no length: the closed-form cases are one.
    fn as_segment(&self) -> Option<(Point3<f64>, Point3<f64>, f64)> {
        match *self {
            Placed::Ball { centre, radius } => Some((centre, centre, radius)),
            Placed::Capsule { a, b, radius } => Some((a, b, radius)),
            Placed::Cuboid { .. } => None,
        }
    }
}

/// The signed distance between two placed solids (negative: their penetration
/// depth) and the closest points (on `x`, on `y`; the deepest ones when they
/// penetrate).
pub fn signed_distance(x: &Placed, y: &Placed) -> (f64, [Point3<f64>; 2]) {
    match (x.as_segment(), y.as_segment()) {
        (Some(s), Some(t)) => segments(s, t),
        _ => with_box(x, y),
    }
}

/// Two swept balls (capsules or balls): the segments' closest points, less the radii.
fn segments(
    (a1, b1, r1): (Point3<f64>, Point3<f64>, f64),
    (a2, b2, r2): (Point3<f64>, Point3<f64>, f64),
) -> (f64, [Point3<f64>; 2]) {
    let (p, q) = if a1 == b1 && a2 == b2 {
        (a1, a2)
    } else if a2 == b2 {
        let s = Segment::new(convert::point(&a1), convert::point(&b1));
        let p = s.project_local_point(&convert::point(&a2), true).point;
        (convert::from_point(&p), a2)
    } else if a1 == b1 {
        let s = Segment::new(convert::point(&a2), convert::point(&b2));
        let q = s.project_local_point(&convert::point(&a1), true).point;
        (a1, convert::from_point(&q))
    } else {
        let s1 = Segment::new(convert::point(&a1), convert::point(&b1));
        let s2 = Segment::new(convert::point(&a2), convert::point(&b2));
        let id = parry3d_f64::na::Isometry3::identity();
        match query::closest_points::closest_points_segment_segment(&id, &s1, &s2, f64::MAX) {
            query::ClosestPoints::WithinMargin(p, q) => {
                (convert::from_point(&p), convert::from_point(&q))
            }
            // Crossing segments: any common point.
            _ => (a1, a1),
        }
    };
    let axis = q - p;
    let d = axis.norm();
    let dir = if d > 0.0 { axis / d } else { Vector3::z() };
    (d - r1 - r2, [p + dir * r1, q - dir * r2])
}

/// A placed solid as parry's shape at its pose (no allocation).
enum ParryShape {
    Ball(Ball),
    Capsule(Capsule),
    Cuboid(Cuboid),
}

impl ParryShape {
    fn of(p: &Placed) -> (pa::Isometry3<f64>, Self) {
        match *p {
            Placed::Ball { centre, radius } => (
                pa::Isometry3::translation(centre.x, centre.y, centre.z),
                Self::Ball(Ball::new(radius)),
            ),
            Placed::Capsule { a, b, radius } => (
                pa::Isometry3::identity(),
                Self::Capsule(Capsule::new(convert::point(&a), convert::point(&b), radius)),
            ),
            Placed::Cuboid { pose, half } => (
                convert::iso(&pose),
                Self::Cuboid(Cuboid::new(pa::Vector3::new(half.x, half.y, half.z))),
            ),
        }
    }

    fn support_map(&self) -> &dyn SupportMap {
        match self {
            Self::Ball(b) => b,
            Self::Capsule(c) => c,
            Self::Cuboid(c) => c,
        }
    }
}

/// A pair where a box takes part: GJK on the two support maps for their distance
/// and closest points, EPA for the depth when they penetrate. (Not parry's generic
/// `query::distance`: its closed form for two boxes, 0.25.3, is wrong for turned
/// boxes — 1.97 m for a 0.31 m gap — and its `contact` does not take two boxes;
/// `tests/distances.rs` pins both cases.)
fn with_box(x: &Placed, y: &Placed) -> (f64, [Point3<f64>; 2]) {
    let (p1, s1) = ParryShape::of(x);
    let (p2, s2) = ParryShape::of(y);
    let (g1, g2) = (s1.support_map(), s2.support_map());
    let pos12 = p1.inv_mul(&p2);
    let world = |a: &pa::Point3<f64>, b: &pa::Point3<f64>| {
        [
            convert::from_point(&(p1 * a)),
            convert::from_point(&(p2 * b)),
        ]
    };
    let d = query::details::distance_support_map_support_map(&pos12, g1, g2);
    if d > 0.0 {
        return match query::details::closest_points_support_map_support_map(&pos12, g1, g2, d + 1.0)
        {
            query::ClosestPoints::WithinMargin(a, b) => (d, world(&a, &b)),
            _ => (d, [Point3::origin(); 2]),
        };
    }
    match query::details::contact_support_map_support_map(&pos12, g1, g2, 0.0) {
        Some(c) => (c.dist.min(0.0), world(&c.point1, &c.point2)),
        // Touching exactly, or EPA gave up: at least touching.
        None => (0.0, [Point3::origin(); 2]),
    }
}
