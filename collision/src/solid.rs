//! The primitives of the collision model and the signed distance between two of
//! them, placed in the world. Distances are closed form for balls and capsules (a
//! capsule is a segment with a radius) and wherever the `closed` module proves one
//! (cylinders side to side, anything facing a flat face); parry's GJK/EPA on
//! support maps for the rest (edges, rims, hulls, penetration), GJK to
//! [`GJK_TOLERANCE`] and, in the per-cycle queries, starting from the simplex it
//! ended with for the same pair the cycle before. A cheap lower bound
//! ([`Placed::lower_bound`]) lets the queries skip the exact distance of pairs
//! that cannot be the closest.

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
        (
            lower_bound_of(self, &self.swept(), other, &other.swept()),
            exact,
        )
    }

    /// The segment and radius of a capsule that holds it (a box: along its longest
    /// edge, as wide as the diagonal of the other two).
    pub(crate) fn swept(&self) -> Swept {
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
    signed_distance_from(x, y, &mut Hint::default())
}

/// [`signed_distance`], GJK starting from `hint` (what it left there when it last
/// measured the pair, if it did) and leaving its result there.
pub(crate) fn signed_distance_from(
    x: &Placed,
    y: &Placed,
    hint: &mut Hint,
) -> (f64, [Point3<f64>; 2]) {
    match (x.as_segment(), y.as_segment()) {
        (Some(s), Some(t)) => segments(s, t),
        _ => closed::exact(x, y).unwrap_or_else(|| with_box(x, y, hint)),
    }
}

/// A capsule, as its segment's ends and its radius.
pub(crate) type Swept = (Point3<f64>, Point3<f64>, f64);

/// [`Placed::lower_bound`]'s bound of `x` and `y`, their capsules ([`Placed::swept`])
/// given: the queries make them once per placement, not once per pair.
pub(crate) fn lower_bound_of(x: &Placed, sx: &Swept, y: &Placed, sy: &Swept) -> f64 {
    let (u, v) = closed::segment_params(&sx.0, &sx.1, &sy.0, &sy.1);
    let gap = (sx.0 + (sx.1 - sx.0) * u - (sy.0 + (sy.1 - sy.0) * v)).norm();
    let capsules = gap - sx.2 - sy.2;
    match (x, y) {
        (Placed::Cuboid { .. }, Placed::Cuboid { .. }) => capsules,
        (Placed::Cuboid { .. }, _) => capsules.max(ball_to_box(y.ball(), x)),
        (_, Placed::Cuboid { .. }) => capsules.max(ball_to_box(x.ball(), y)),
        _ => capsules,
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
pub(crate) fn with_box(x: &Placed, y: &Placed, hint: &mut Hint) -> (f64, [Point3<f64>; 2]) {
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
    match gjk(&pos12, g1, g2, hint) {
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

/// Where GJK starts for one pair of solids: the directions that gave its last
/// simplex's points, in the first solid's frame (parry's). A pair asked again
/// each cycle moves little: re-evaluated there, that simplex is nearly the
/// final one, and one or two iterations confirm it (from one direction alone,
/// eight or more: the support point of a cylinder's side is an end of a line,
/// never the middle where the closest point lies).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Hint {
    dirs: [pa::Vector3<f64>; 4],
    n: usize,
}

/// The closest points of two separated support maps (each in its own frame), by
/// GJK (parry's simplex, its loop with [`GJK_TOLERANCE`]) from `hint` (or from
/// the first's centre towards the second's), leaving there its final simplex;
/// `None` when they touch or overlap (EPA then answers).
fn gjk(
    pos12: &pa::Isometry3<f64>,
    g1: &dyn SupportMap,
    g2: &dyn SupportMap,
    hint: &mut Hint,
) -> Option<(pa::Point3<f64>, pa::Point3<f64>)> {
    use parry3d_f64::query::gjk::{CSOPoint, VoronoiSimplex};
    // The recent support points and the directions that gave them (a ring): the
    // final simplex's directions are looked up here.
    const RING: usize = 16;
    let mut ring = [(pa::Vector3::zeros(), pa::Vector3::zeros()); RING];
    let mut made = 0usize;
    let mut support = |dir: &pa::Vector3<f64>| {
        let w = CSOPoint::from_shapes(pos12, g1, g2, dir);
        ring[made % RING] = (w.point.coords, *dir);
        made += 1;
        w
    };
    let mut simplex = VoronoiSimplex::new();
    // The set is the first less the second: its point closest to the origin is
    // its support point along the direction from the first to the second.
    let cold = pa::Unit::try_new(pos12.translation.vector, 1e-12).unwrap_or(pa::Vector3::x_axis());
    simplex.reset(support(if hint.n > 0 { &hint.dirs[0] } else { &cold }));
    for d in &hint.dirs[1..hint.n.max(1)] {
        simplex.add_point(support(d));
    }
    let mut upper = f64::MAX;
    for _ in 0..100 {
        let proj = simplex.project_origin_and_reduce();
        if simplex.dimension() == 3 {
            hint.n = 0;
            return None;
        }
        let Some((dir, dist)) = pa::Unit::try_new_and_get(-proj.coords, 1e-12) else {
            hint.n = 0;
            return None;
        };
        if dist >= upper {
            // No progress (rounding): what it has is the answer.
            break;
        }
        upper = dist;
        let w = support(&dir);
        let lower = -dir.dot(&w.point.coords);
        if upper - lower <= GJK_TOLERANCE || !simplex.add_point(w) {
            break;
        }
    }
    let mut p = (pa::Point3::origin(), pa::Point3::origin());
    hint.n = 0;
    for i in 0..=simplex.dimension() {
        let (c, x) = (simplex.proj_coord(i), simplex.point(i));
        p.0 += x.orig1.coords * c;
        p.1 += x.orig2.coords * c;
        let recent = made.saturating_sub(RING)..made;
        if let Some(k) = recent.rev().find(|&k| ring[k % RING].0 == x.point.coords) {
            hint.dirs[hint.n] = ring[k % RING].1;
            hint.n += 1;
        }
    }
    // The second's point in its own frame, as parry's queries give it.
    Some((p.0, pos12.inverse_transform_point(&p.1)))
}

/// parry's own GJK, cold, to its tight relative tolerance: the tests' reference.
#[cfg(test)]
pub(crate) fn parry_distance(x: &Placed, y: &Placed) -> f64 {
    let (p1, s1) = ParryShape::of(x);
    let (p2, s2) = ParryShape::of(y);
    let pos12 = p1.inv_mul(&p2);
    match query::details::closest_points_support_map_support_map(
        &pos12,
        s1.support_map(),
        s2.support_map(),
        f64::MAX,
    ) {
        query::ClosestPoints::WithinMargin(a, b) => (p1 * a - p2 * b).norm(),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use std::f64::consts::FRAC_PI_2;

    /// A cylinder (a forearm) and a short fat one (a wrist) meeting rim to side,
    /// the case no closed form proves, moved a little each step as a carry moves
    /// them, through contact and out again: GJK from the last step's simplex
    /// agrees with parry's cold GJK within its tolerance at every step, and says
    /// so when they overlap.
    #[test]
    fn warm_started_gjk_agrees_with_parrys_cold_one_along_a_motion() {
        // The forearm along x; the wrist above it, its axis tilted off vertical so
        // that its lower rim is nearest, sliding along, turning and dipping into
        // contact at mid-motion.
        let forearm = |t: f64| Placed::Cylinder {
            pose: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2 + 0.05 * t),
            ),
            half_length: 0.196,
            radius: 0.048,
        };
        let wrist = |t: f64| Placed::Cylinder {
            pose: Isometry3::from_parts(
                Translation3::new(
                    -0.1 + 0.2 * t,
                    0.01,
                    0.143 - 0.05 * (std::f64::consts::PI * t).sin(),
                ),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.35 + 0.3 * t),
            ),
            half_length: 0.0495,
            radius: 0.045,
        };
        let mut hint = Hint::default();
        let (mut rim, mut overlapping) = (0, 0);
        for k in 0..=2000 {
            let t = k as f64 / 2000.0;
            let (x, y) = (forearm(t), wrist(t));
            let (d, [p, q]) = signed_distance_from(&x, &y, &mut hint);
            let cold = parry_distance(&x, &y);
            if cold <= 0.0 {
                overlapping += 1;
                assert!(d <= 0.0, "step {k}: {d} while they overlap");
                continue;
            }
            assert!(
                d >= cold - 1e-9 && d - cold <= 2.0 * GJK_TOLERANCE,
                "step {k}: {d} against parry's {cold}"
            );
            assert!(((q - p).norm() - d).abs() < 1e-12, "its points realise it");
            if closed::exact(&x, &y).is_none() {
                rim += 1;
                assert!(hint.n > 0, "step {k}: GJK left no simplex to start from");
            }
        }
        // The motion must be the case it claims: rim to side (874 of the steps),
        // some in contact.
        assert!(rim > 500, "{rim} steps left to GJK");
        assert!(overlapping > 0, "never in contact");
    }
}
