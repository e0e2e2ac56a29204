//! Exact distances in closed form for the cases a cell meets most: two round
//! solids (balls, capsules, cylinders) whose closest points lie on the cylinders'
//! sides, and any solid facing a flat face (a box's, a cylinder's end) that its
//! nearest point projects into. Each is proven exact, not estimated, so the
//! queries use it in place of GJK, which iterates to a tolerance on curved shapes
//! (0.5–1 µs a pair); what it cannot prove is left to GJK (`None`).
//!
//! - Round: a cylinder lies inside the capsule of its axis and radius. When the
//!   axes' closest points are inside both cylinders' lengths, the capsules'
//!   closest points lie on the cylinders' sides, so the capsules' distance is the
//!   cylinders'.
//! - Face: a face's plane separates its solid from the other by the other's
//!   support point along the face's inward normal. When that point projects into
//!   the face, it and its projection realise the separation: the distance.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::solid::Placed;

/// The closest points of segments `p1 q1` and `p2 q2`: their parameters along
/// each (0 at `p`, 1 at `q`). Parallel segments that overlap get the middle of
/// their overlap, so a cylinder beside another counts as side to side.
pub(crate) fn segment_params(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> (f64, f64) {
    const TINY: f64 = 1e-18;
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    if a <= TINY && e <= TINY {
        return (0.0, 0.0);
    }
    if a <= TINY {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= TINY {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let s = if denom > 1e-12 * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        // Parallel: the middle of where the second's ends project on the first.
        let (u, v) = (-c / a, (b - c) / a);
        let (lo, hi) = (u.min(v).max(0.0), u.max(v).min(1.0));
        if lo <= hi { 0.5 * (lo + hi) } else { 0.0 }
    };
    let t = (b * s + f) / e;
    if t < 0.0 {
        (((-c) / a).clamp(0.0, 1.0), 0.0)
    } else if t > 1.0 {
        (((b - c) / a).clamp(0.0, 1.0), 1.0)
    } else {
        (s, t)
    }
}

/// A solid as the closed forms see it: its axes as a matrix (columns: its
/// frame's axes in the world), computed once per query rather than a quaternion
/// turned for every point.
enum View {
    Ball {
        centre: Point3<f64>,
        radius: f64,
    },
    Capsule {
        a: Point3<f64>,
        b: Point3<f64>,
        radius: f64,
    },
    Cuboid {
        centre: Point3<f64>,
        axes: Matrix3<f64>,
        half: Vector3<f64>,
    },
    Cylinder {
        centre: Point3<f64>,
        /// Its axis (the frame's z), world.
        axis: Vector3<f64>,
        half_length: f64,
        radius: f64,
    },
}

impl View {
    /// The view of `p`; none for a hull (GJK's).
    fn of(p: &Placed) -> Option<Self> {
        Some(match *p {
            Placed::Ball { centre, radius } => View::Ball { centre, radius },
            Placed::Capsule { a, b, radius } => View::Capsule { a, b, radius },
            Placed::Cuboid { pose, half } => View::Cuboid {
                centre: Point3::from(pose.translation.vector),
                axes: *pose.rotation.to_rotation_matrix().matrix(),
                half,
            },
            Placed::Cylinder {
                pose,
                half_length,
                radius,
            } => View::Cylinder {
                centre: Point3::from(pose.translation.vector),
                axis: pose.rotation * Vector3::z(),
                half_length,
                radius,
            },
            Placed::Hull { .. } => return None,
        })
    }

    fn centre(&self) -> Point3<f64> {
        match *self {
            View::Ball { centre, .. }
            | View::Cuboid { centre, .. }
            | View::Cylinder { centre, .. } => centre,
            View::Capsule { a, b, .. } => nalgebra::center(&a, &b),
        }
    }

    /// The point furthest along `dir` (one of them, when several are).
    fn support(&self, dir: &Vector3<f64>) -> Point3<f64> {
        match *self {
            View::Ball { centre, radius } => centre + dir.normalize() * radius,
            View::Capsule { a, b, radius } => {
                let end = if (b - a).dot(dir) > 0.0 { b } else { a };
                end + dir.normalize() * radius
            }
            View::Cuboid { centre, axes, half } => {
                let local = axes.tr_mul(dir);
                // Along an axis the direction does not favour, the middle: a face's
                // or an edge's centre, the likeliest to project into a face.
                let tie = 1e-12 * local.norm();
                let pick = |h: f64, l: f64| if l.abs() <= tie { 0.0 } else { h.copysign(l) };
                let corner = Vector3::new(
                    pick(half.x, local.x),
                    pick(half.y, local.y),
                    pick(half.z, local.z),
                );
                centre + axes * corner
            }
            View::Cylinder {
                centre,
                axis,
                half_length,
                radius,
            } => {
                let along = axis.dot(dir);
                let side = dir - axis * along;
                let n = side.norm();
                let rim = if n > 1e-12 * dir.norm() {
                    side * (radius / n)
                } else {
                    Vector3::zeros()
                };
                centre + axis * half_length.copysign(along) + rim
            }
        }
    }

    /// Its flat faces whose planes could separate it from a point at `towards`
    /// (a box's three on that side, a cylinder's end on that side): outward
    /// normal and the face's offset along it from the centre.
    fn faces(&self, towards: &Point3<f64>) -> ([(Vector3<f64>, f64); 3], usize) {
        match *self {
            View::Cuboid { centre, axes, half } => {
                let local = axes.tr_mul(&(towards - centre));
                let face = |k: usize| (axes.column(k) * 1.0_f64.copysign(local[k]), half[k]);
                ([face(0), face(1), face(2)], 3)
            }
            View::Cylinder {
                centre,
                axis,
                half_length,
                ..
            } => {
                let n = axis * 1.0_f64.copysign(axis.dot(&(towards - centre)));
                ([(n, half_length); 3], 1)
            }
            View::Ball { .. } | View::Capsule { .. } => ([(Vector3::zeros(), 0.0); 3], 0),
        }
    }

    /// Whether `p`, on one of its faces' planes, lies within that face.
    fn within_face(&self, p: &Point3<f64>) -> bool {
        match *self {
            View::Cuboid { centre, axes, half } => {
                let l = axes.tr_mul(&(p - centre));
                // The coordinate along the normal is the face's own; the margin
                // absorbs the rounding.
                (0..3).all(|k| l[k].abs() <= half[k] * (1.0 + 1e-12))
            }
            View::Cylinder {
                centre,
                axis,
                radius,
                ..
            } => {
                let r = p - centre;
                (r - axis * axis.dot(&r)).norm() <= radius
            }
            View::Ball { .. } | View::Capsule { .. } => false,
        }
    }
}

/// A round solid as its axis (the capsule [`Placed::swept`] gives, its own for a
/// ball, a capsule or a cylinder), and whether it is a cylinder (whose closest
/// point must then be inside its length).
fn axis(p: &Placed) -> Option<(Point3<f64>, Point3<f64>, f64, bool)> {
    match p {
        Placed::Cuboid { .. } | Placed::Hull { .. } => None,
        _ => {
            let (a, b, r) = p.swept();
            Some((a, b, r, matches!(p, Placed::Cylinder { .. })))
        }
    }
}

/// Two round solids, side to side; `None` unless proven exact and apart.
fn round(x: &Placed, y: &Placed) -> Option<(f64, [Point3<f64>; 2])> {
    let (a1, b1, r1, cyl1) = axis(x)?;
    let (a2, b2, r2, cyl2) = axis(y)?;
    let (s, t) = segment_params(&a1, &b1, &a2, &b2);
    let inside = |u: f64| u > 0.0 && u < 1.0;
    if (cyl1 && !inside(s)) || (cyl2 && !inside(t)) {
        return None;
    }
    let (p, q) = (a1 + (b1 - a1) * s, a2 + (b2 - a2) * t);
    let gap = q - p;
    let d = gap.norm();
    if d <= r1 + r2 {
        return None;
    }
    let u = gap / d;
    Some((d - r1 - r2, [p + u * r1, q - u * r2]))
}

/// The best realised face gap of `x` against `y`: each face's gap to `y`'s
/// support point along its inward normal is a lower bound on the distance, and
/// when the foot of that point on the plane lies within the face, the gap is
/// realised (the point and its foot), so it is the distance. The largest such
/// (gap, foot on `x`, point on `y`).
fn face_gap(x: &View, y: &View) -> Option<(f64, Point3<f64>, Point3<f64>)> {
    let (faces, n) = x.faces(&y.centre());
    let mut best: Option<(f64, Point3<f64>, Point3<f64>)> = None;
    for &(normal, offset) in &faces[..n] {
        let s = y.support(&-normal);
        let gap = normal.dot(&(s - x.centre())) - offset;
        if gap <= 0.0 || best.is_some_and(|b| b.0 >= gap) {
            continue;
        }
        let foot = s - normal * gap;
        if x.within_face(&foot) {
            best = Some((gap, foot, s));
        }
    }
    best
}

/// The exact signed distance of `x` and `y` and their closest points (on `x`, on
/// `y`) when a closed form proves it and they are apart; `None` otherwise.
pub(crate) fn exact(x: &Placed, y: &Placed) -> Option<(f64, [Point3<f64>; 2])> {
    if let Some(r) = round(x, y) {
        return Some(r);
    }
    let (vx, vy) = (View::of(x)?, View::of(y)?);
    // A face whose gap is realised gives the distance (every gap is a lower
    // bound on it, the realising points an upper one): take the larger.
    let on_x = face_gap(&vx, &vy).map(|(g, foot, s)| (g, [foot, s]));
    let on_y = face_gap(&vy, &vx).map(|(g, foot, s)| (g, [s, foot]));
    match (on_x, on_y) {
        (Some(a), Some(b)) => Some(if a.0 >= b.0 { a } else { b }),
        (a, b) => a.or(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solid::parry_distance;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    /// A small deterministic generator (xorshift): the same cases every run.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
        fn pose(&mut self, reach: f64) -> Isometry3<f64> {
            let axis = Vector3::new(
                self.range(-1., 1.),
                self.range(-1., 1.),
                self.range(-1., 1.),
            );
            Isometry3::from_parts(
                Translation3::new(
                    self.range(-reach, reach),
                    self.range(-reach, reach),
                    self.range(-reach, reach),
                ),
                UnitQuaternion::from_scaled_axis(axis * 2.0),
            )
        }
        fn solid(&mut self) -> Placed {
            let pose = self.pose(0.3);
            match (self.next() * 4.0) as usize {
                0 => Placed::Ball {
                    centre: Point3::from(pose.translation.vector),
                    radius: self.range(0.01, 0.1),
                },
                1 => Placed::Capsule {
                    a: pose * Point3::new(0.0, 0.0, -0.1),
                    b: pose * Point3::new(0.0, 0.0, self.range(0.0, 0.2)),
                    radius: self.range(0.01, 0.08),
                },
                2 => Placed::Cuboid {
                    pose,
                    half: Vector3::new(
                        self.range(0.01, 0.2),
                        self.range(0.01, 0.2),
                        self.range(0.01, 0.2),
                    ),
                },
                _ => Placed::Cylinder {
                    pose,
                    half_length: self.range(0.02, 0.2),
                    radius: self.range(0.02, 0.08),
                },
            }
        }
    }

    /// Whatever the closed form proves agrees with GJK (to its tolerance on curved
    /// shapes), its points realise the distance, and it proves most separated pairs.
    #[test]
    fn closed_forms_agree_with_gjk() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let (mut apart, mut proven) = (0, 0);
        for _ in 0..20_000 {
            let (x, y) = (rng.solid(), rng.solid());
            let swept = |p: &Placed| matches!(p, Placed::Ball { .. } | Placed::Capsule { .. });
            if swept(&x) && swept(&y) {
                // Never asked here: `signed_distance` has their own closed form.
                continue;
            }
            // parry's GJK, cold: its distance is realised by points of the two,
            // never below the true one, above it by its tolerance on curved shapes.
            let d = parry_distance(&x, &y);
            if d <= 0.0 {
                assert!(exact(&x, &y).is_none(), "touching: {x:?} {y:?}");
                continue;
            }
            apart += 1;
            let Some((e, [p, q])) = exact(&x, &y) else {
                continue;
            };
            proven += 1;
            assert!(
                e <= d + 1e-9 && d - e < 1e-5,
                "{e} against GJK's {d}: {x:?} {y:?}"
            );
            assert!(((q - p).norm() - e).abs() < 1e-9, "points {p} {q} for {e}");
        }
        // Random poses are the hard case (edges and rims meet as often as faces;
        // 21 % proven, measured); a cell's links, tables and boxes meet side to side
        // and face on far more often.
        assert!(apart > 10_000, "{apart}");
        assert!(proven * 100 > apart * 15, "{proven} of {apart} proven");
    }

    /// Flipping one face's normal would put the gap on the wrong side: pinned.
    #[test]
    fn a_cylinder_standing_on_a_box_and_one_lying_beside_another() {
        let table = Placed::Cuboid {
            pose: Isometry3::translation(0.0, 0.0, -0.5),
            half: Vector3::new(1.0, 1.0, 0.5),
        };
        let post = Placed::Cylinder {
            pose: Isometry3::translation(0.3, 0.2, 0.35),
            half_length: 0.25,
            radius: 0.05,
        };
        let (d, [on_post, on_table]) = exact(&post, &table).unwrap();
        assert!((d - 0.1).abs() < 1e-12, "{d}");
        assert!((on_post.z - 0.1).abs() < 1e-12 && on_table.z.abs() < 1e-12);
        // Two lying cylinders, parallel, 0.3 m between axes: 0.3 − 0.05 − 0.1.
        let lying = |x: f64, y: f64, radius: f64| Placed::Cylinder {
            pose: Isometry3::from_parts(
                Translation3::new(x, y, 1.0),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
            ),
            half_length: 0.4,
            radius,
        };
        let (a, b) = (lying(0.0, 0.0, 0.05), lying(0.2, 0.3, 0.1));
        let (d, _) = exact(&a, &b).unwrap();
        assert!((d - 0.15).abs() < 1e-12, "{d}");
        // End to end along one axis: their ends' faces, 0.2 m apart.
        let c = lying(1.0, 0.0, 0.1);
        let (d, _) = exact(&a, &c).unwrap();
        assert!((d - 0.2).abs() < 1e-12, "{d}");
    }
}
