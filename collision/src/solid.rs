//! The primitives of the collision model and the signed distance between two of
//! them, placed in the world. Distances are closed form for balls and capsules (a
//! capsule is a segment with a radius) and wherever the `closed` module proves one
//! (cylinders side to side, anything facing a flat face); parry's GJK/EPA on
//! support maps for the rest (edges, rims, hulls, penetration). A cheap lower bound ([`Placed::lower_bound`]) lets
//! the queries skip the exact distance of pairs that cannot be the closest.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::na as pa;
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SupportMap};

use std::sync::Arc;

use parry3d_f64::shape::ConvexPolyhedron;

use crate::{closed, convert};

/// The convex hull of a set of points (a mesh's vertices), with the ball that holds
/// it.
#[derive(Debug, Clone)]
pub struct Hull {
    /// The points it was made from, its frame.
    pub points: Vec<Point3<f64>>,
    shape: ConvexPolyhedron,
    centre: Point3<f64>,
    radius: f64,
}

impl PartialEq for Hull {
    fn eq(&self, other: &Self) -> bool {
        self.points == other.points
    }
}

impl Hull {
    /// The hull of `points` (None: fewer than four points not all in one plane).
    pub fn new(points: Vec<Point3<f64>>) -> Option<Self> {
        let parry: Vec<_> = points.iter().map(convert::point).collect();
        let shape = ConvexPolyhedron::from_convex_hull(&parry)?;
        let (lo, hi) = points.iter().fold(
            (
                Point3::from(Vector3::repeat(f64::INFINITY)),
                Point3::from(Vector3::repeat(f64::NEG_INFINITY)),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let centre = nalgebra::center(&lo, &hi);
        let radius = points
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.0, f64::max);
        Some(Self {
            points,
            shape,
            centre,
            radius,
        })
    }
}

/// A convex primitive in its own frame.
#[derive(Debug, Clone, PartialEq)]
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
    /// A cylinder about the frame's origin, along its z axis.
    Cylinder {
        /// Half its length, m.
        half_length: f64,
        /// Radius, m.
        radius: f64,
    },
    /// The convex hull of a mesh's vertices (a URDF's collision mesh).
    Hull(Arc<Hull>),
}

impl Solid {
    /// The radius of the smallest ball about [`Self::centre`] that holds it.
    pub fn bound_radius(&self) -> f64 {
        match *self {
            Solid::Ball { radius } => radius,
            Solid::Capsule { a, b, radius } => 0.5 * (b - a).norm() + radius,
            Solid::Cuboid { half } => half.norm(),
            Solid::Cylinder {
                half_length,
                radius,
            } => half_length.hypot(radius),
            Solid::Hull(ref h) => h.radius,
        }
    }

    /// Its centre in its frame.
    pub fn centre(&self) -> Point3<f64> {
        match *self {
            Solid::Capsule { a, b, .. } => nalgebra::center(&a, &b),
            Solid::Hull(ref h) => h.centre,
            _ => Point3::origin(),
        }
    }
}

/// A solid placed in the world: a ball's centre, a capsule's ends, a box's pose.
#[derive(Debug, Clone, PartialEq)]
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
    /// A cylinder at `pose`, along its z axis.
    Cylinder {
        /// Its pose in the world.
        pose: Isometry3<f64>,
        /// Half its length.
        half_length: f64,
        /// Radius.
        radius: f64,
    },
    /// A convex hull at `pose`.
    Hull {
        /// Its pose in the world.
        pose: Isometry3<f64>,
        /// The hull, in its own frame.
        hull: Arc<Hull>,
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
            Solid::Cylinder {
                half_length,
                radius,
            } => Placed::Cylinder {
                pose: *pose,
                half_length,
                radius,
            },
            Solid::Hull(ref hull) => Placed::Hull {
                pose: *pose,
                hull: hull.clone(),
            },
        }
    }

    /// A lower bound on the signed distance to `other` and whether it is the exact
    /// distance: the distance of the capsules that hold them (a ball and a capsule
    /// are their own; a cylinder's is as long, a box's lies along its longest edge),
    /// and with a box also the other's bounding ball's distance to the box.
    pub fn lower_bound(&self, other: &Placed) -> (f64, bool) {
        let exact = self.as_segment().is_some() && other.as_segment().is_some();
        let capsules = segments(self.swept(), other.swept()).0;
        let lb = match (self, other) {
            (Placed::Cuboid { .. }, Placed::Cuboid { .. }) => capsules,
            (Placed::Cuboid { .. }, _) => capsules.max(ball_to_box(other.ball(), self)),
            (_, Placed::Cuboid { .. }) => capsules.max(ball_to_box(self.ball(), other)),
            _ => capsules,
        };
        (lb, exact)
    }

    /// The segment and radius of a capsule that holds it (a box: along its longest
    /// edge, as wide as the diagonal of the other two).
    fn swept(&self) -> (Point3<f64>, Point3<f64>, f64) {
        match *self {
            Placed::Cylinder {
                pose,
                half_length,
                radius,
            } => (
                pose * Point3::new(0.0, 0.0, -half_length),
                pose * Point3::new(0.0, 0.0, half_length),
                radius,
            ),
            Placed::Cuboid { pose, half } => {
                let k = half.imax();
                let mut end = Vector3::zeros();
                end[k] = half[k];
                let mut rest = half;
                rest[k] = 0.0;
                (
                    pose * Point3::from(-end),
                    pose * Point3::from(end),
                    rest.norm(),
                )
            }
            Placed::Hull { pose, ref hull } => {
                let c = pose * hull.centre;
                (c, c, hull.radius)
            }
            _ => self.as_segment().expect("a ball or a capsule"),
        }
    }

    /// A ball that holds it.
    fn ball(&self) -> (Point3<f64>, f64) {
        match *self {
            Placed::Ball { centre, radius } => (centre, radius),
            Placed::Capsule { a, b, radius } => {
                (nalgebra::center(&a, &b), 0.5 * (b - a).norm() + radius)
            }
            Placed::Cuboid { pose, half } => (Point3::from(pose.translation.vector), half.norm()),
            Placed::Cylinder {
                pose,
                half_length,
                radius,
            } => (
                Point3::from(pose.translation.vector),
                half_length.hypot(radius),
            ),
            Placed::Hull { pose, ref hull } => (pose * hull.centre, hull.radius),
        }
    }

    /// A ball seen as a capsule of no length: the closed-form cases are one.
    fn as_segment(&self) -> Option<(Point3<f64>, Point3<f64>, f64)> {
        match *self {
            Placed::Ball { centre, radius } => Some((centre, centre, radius)),
            Placed::Capsule { a, b, radius } => Some((a, b, radius)),
            Placed::Cuboid { .. } | Placed::Cylinder { .. } | Placed::Hull { .. } => None,
        }
    }
}

/// The signed distance between two placed solids (negative: their penetration
/// depth) and the closest points (on `x`, on `y`; the deepest ones when they
/// penetrate).
pub fn signed_distance(x: &Placed, y: &Placed) -> (f64, [Point3<f64>; 2]) {
    signed_distance_from(x, y, &mut Vector3::zeros())
}

/// [`signed_distance`], GJK starting along `hint` (world, from `x` towards `y`;
/// zero: from their centres) and leaving there the direction it found. A pair
/// asked again each cycle moves little, and along the last direction GJK's first
/// support points are the closest already (their error is second order in the
/// direction's): one or two iterations, not fifteen.
pub(crate) fn signed_distance_from(
    x: &Placed,
    y: &Placed,
    hint: &mut Vector3<f64>,
) -> (f64, [Point3<f64>; 2]) {
    match (x.as_segment(), y.as_segment()) {
        (Some(s), Some(t)) => segments(s, t),
        _ => closed::exact(x, y).unwrap_or_else(|| {
            let (d, points) = with_box(x, y, hint);
            if d > 0.0 {
                *hint = points[1] - points[0];
            }
            (d, points)
        }),
    }
}

/// From a ball to a box (`b` must be one): the ball's centre's distance to the box,
/// less its radius (a lower bound on the distance of anything inside the ball).
fn ball_to_box((c, r): (Point3<f64>, f64), b: &Placed) -> f64 {
    let Placed::Cuboid { pose, half } = b else {
        unreachable!("called with a box")
    };
    let local = pose.inverse_transform_point(&c);
    let outside = Vector3::new(
        (local.x.abs() - half.x).max(0.0),
        (local.y.abs() - half.y).max(0.0),
        (local.z.abs() - half.z).max(0.0),
    );
    outside.norm() - r
}

/// Two swept balls (capsules or balls): the segments' closest points, less the radii.
fn segments(
    (a1, b1, r1): (Point3<f64>, Point3<f64>, f64),
    (a2, b2, r2): (Point3<f64>, Point3<f64>, f64),
) -> (f64, [Point3<f64>; 2]) {
    let (u, v) = closed::segment_params(&a1, &b1, &a2, &b2);
    let (p, q) = (a1 + (b1 - a1) * u, a2 + (b2 - a2) * v);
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
    Cylinder(Cylinder),
    Hull(Arc<Hull>),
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
            // parry's cylinders stand along y: turn z onto y.
            Placed::Cylinder {
                pose,
                half_length,
                radius,
            } => (
                convert::iso(&pose)
                    * pa::UnitQuaternion::from_axis_angle(
                        &pa::Vector3::x_axis(),
                        std::f64::consts::FRAC_PI_2,
                    ),
                Self::Cylinder(Cylinder::new(half_length, radius)),
            ),
            Placed::Hull { pose, ref hull } => (convert::iso(&pose), Self::Hull(hull.clone())),
        }
    }

    fn support_map(&self) -> &dyn SupportMap {
        match self {
            Self::Ball(b) => b,
            Self::Capsule(c) => c,
            Self::Cuboid(c) => c,
            Self::Cylinder(c) => c,
            Self::Hull(h) => &h.shape,
        }
    }
}

/// A pair where a box or a cylinder takes part: GJK on the two support maps for
/// their closest points (their distance), EPA for the depth when they penetrate.
/// (Not parry's generic `query::distance`: its closed form for two boxes, 0.25.3, is
/// wrong for turned boxes — 1.97 m for a 0.31 m gap — and its `contact` does not
/// take two boxes; `tests/distances.rs` pins both cases.)
pub(crate) fn with_box(x: &Placed, y: &Placed, hint: &Vector3<f64>) -> (f64, [Point3<f64>; 2]) {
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
    let start = if *hint == Vector3::zeros() {
        pos12.translation.vector
    } else {
        p1.inverse_transform_vector(&convert::vector(hint))
    };
    match gjk(&pos12, g1, g2, &start) {
        Some((a, b)) => {
            let points = world(&a, &b);
            ((points[1] - points[0]).norm(), points)
        }
        _ => match query::details::contact_support_map_support_map(&pos12, g1, g2, 0.0) {
            Some(c) => (c.dist.min(0.0), world(&c.point1, &c.point2)),
            // Touching exactly, or EPA gave up: at least touching.
            None => (0.0, [Point3::origin(); 2]),
        },
    }
}

/// GJK stops once its bounds on the distance are this close, m: a micrometre
/// is far below anything the margins decide, and on two curved surfaces
/// parry's relative 5e-8 takes twice the iterations.
pub const GJK_TOLERANCE: f64 = 1e-7;

/// The closest points of two separated support maps (each in its own frame), by
/// GJK (parry's simplex, its loop with [`GJK_TOLERANCE`]) from direction `start`
/// (the first's frame, towards the second); `None` when they touch or overlap
/// (EPA then answers).
fn gjk(
    pos12: &pa::Isometry3<f64>,
    g1: &dyn SupportMap,
    g2: &dyn SupportMap,
    start: &pa::Vector3<f64>,
) -> Option<(pa::Point3<f64>, pa::Point3<f64>)> {
    use parry3d_f64::query::gjk::{CSOPoint, VoronoiSimplex};
    // The set is the first less the second: its point closest to the origin is
    // its support point along the direction from the first to the second.
    let start = pa::Unit::try_new(*start, 1e-12).unwrap_or(pa::Vector3::x_axis());
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CSOPoint::from_shapes(pos12, g1, g2, &start));
    let mut upper = f64::MAX;
    for _ in 0..100 {
        let proj = simplex.project_origin_and_reduce();
        if simplex.dimension() == 3 {
            return None;
        }
        let (dir, dist) = pa::Unit::try_new_and_get(-proj.coords, 1e-12)?;
        if dist >= upper {
            // No progress (rounding): what it has is the answer.
            break;
        }
        upper = dist;
        let w = CSOPoint::from_shapes(pos12, g1, g2, &dir);
        let lower = -dir.dot(&w.point.coords);
        if upper - lower <= GJK_TOLERANCE || !simplex.add_point(w) {
            break;
        }
        if lower <= 0.0 && upper <= GJK_TOLERANCE {
            return None;
        }
    }
    let mut p = (pa::Point3::origin(), pa::Point3::origin());
    for i in 0..=simplex.dimension() {
        let (c, x) = (simplex.proj_coord(i), simplex.point(i));
        p.0 += x.orig1.coords * c;
        p.1 += x.orig2.coords * c;
    }
    // The second's point in its own frame, as parry's queries give it.
    Some((p.0, pos12.inverse_transform_point(&p.1)))
}
