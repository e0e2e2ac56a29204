//! The object resting on horizontal support surfaces (tables): penalty contact at the
//! box's eight corners, with Coulomb friction that sticks.
//!
//! A corner below a support's top, over its extent, gets a normal force
//! f_n = max(0, k δ − c ż) (δ the penetration). Friction is a tangential spring to an
//! anchor where the corner first touched, f_t = −k_t (p − a) − c_t ṗ_t, as long as
//! |f_t| ≤ μ f_n (it sticks: no creep under any load below the limit); beyond, the
//! corner slides with |f_t| = μ f_n and its anchor is dragged along. The wrench acts
//! on the object about its centre of mass.
//!
//! A support is a surface, not a solid: a corner touches it only by coming down onto
//! it. A corner that is below a support's top without touching it — it went over the
//! edge, or the box tipped beside the table — and then moves in under the surface
//! from the side gets no force: a penalty there would push it up by its whole depth
//! at once, adding energy the box never had (a released box tipping over an edge was
//! flung a metre high that way).

use nalgebra::{Vector2, Vector3, Vector6};

use crate::body::Body;

/// A horizontal support surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    /// Height of its top, world z, m.
    pub top: f64,
    /// Its extent along world x, m (low, high).
    pub x: (f64, f64),
    /// Its extent along world y, m.
    pub y: (f64, f64),
    /// Normal stiffness per corner, N/m.
    pub stiffness: f64,
    /// Normal damping per corner, N·s/m.
    pub damping: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

impl Support {
    /// Whether the world point `p` lies over the surface.
    fn covers(&self, p: &Vector3<f64>) -> bool {
        (self.x.0..=self.x.1).contains(&p.x) && (self.y.0..=self.y.1).contains(&p.y)
    }
}

/// The contact between the box and the supports.
#[derive(Debug, Clone)]
pub struct Contact {
    supports: Vec<Support>,
    /// The box's corners in the object frame.
    corners: [Vector3<f64>; 8],
    /// Per corner, its friction anchor (world x, y) while in contact.
    anchors: [Option<Vector2<f64>>; 8],
    /// Per corner, the normal force of the last step, N.
    normal: [f64; 8],
    /// Per corner, its height at the last step (+∞ before the first): a corner meets
    /// a support only coming from above its top, or already touching it.
    last_z: [f64; 8],
}

impl Contact {
    /// Contact of a box of edges `size` (object x, y, z; centred on the object
    /// frame) with `supports`.
    pub fn new(size: Vector3<f64>, supports: Vec<Support>) -> Self {
        let h = size / 2.0;
        let mut corners = [Vector3::zeros(); 8];
        for (k, c) in corners.iter_mut().enumerate() {
            let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
            *c = Vector3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z);
        }
        Self {
            supports,
            corners,
            anchors: [None; 8],
            normal: [0.0; 8],
            last_z: [f64::INFINITY; 8],
        }
    }

    /// The supports' wrench on `o`, [force; moment about its centre of mass]. With
    /// `advance`, the friction anchors follow (a physics step); without, nothing
    /// changes (for the initial equilibrium's search).
    pub fn wrench(&mut self, o: &Body, advance: bool) -> Vector6<f64> {
        let p_o = o.pose.translation.vector;
        let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
        for k in 0..8 {
            let r = o.pose.rotation * self.corners[k];
            let p = p_o + r;
            let v = o.velocity + o.angular_velocity.cross(&r);
            let touching = self.anchors[k].is_some();
            let from_above = |s: &&Support| touching || self.last_z[k] >= s.top;
            let on = (self.supports.iter())
                .find(|s| s.covers(&p) && p.z < s.top)
                .filter(from_above);
            if advance {
                self.last_z[k] = p.z;
            }
            let Some(s) = on else {
                if advance {
                    self.anchors[k] = None;
                    self.normal[k] = 0.0;
                }
                continue;
            };
            let f_n = (s.stiffness * (s.top - p.z) - s.damping * v.z).max(0.0);
            let here = Vector2::new(p.x, p.y);
            let anchor = self.anchors[k].unwrap_or(here);
            // The tangential spring: as stiff as the normal one, critically damped
            // against the box's share of the mass.
            let (k_t, c_t) = (s.stiffness, s.damping);
            let mut f_t = -k_t * (here - anchor) - c_t * Vector2::new(v.x, v.y);
            let limit = s.friction * f_n;
            let slipping = f_t.norm() > limit;
            if slipping {
                f_t *= limit / f_t.norm();
            }
            if advance {
                self.anchors[k] = Some(if slipping {
                    // Dragged so that the spring alone carries the sliding force.
                    here + f_t / k_t
                } else {
                    anchor
                });
                self.normal[k] = f_n;
            }
            let f = Vector3::new(f_t.x, f_t.y, f_n);
            force += f;
            moment += r.cross(&f);
        }
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// The total normal force the supports carried at the last step, N.
    pub fn normal_force(&self) -> f64 {
        self.normal.iter().sum()
    }

    /// Whether any corner touches a support.
    pub fn touching(&self) -> bool {
        self.normal.iter().any(|&f| f > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Matrix3};

    fn body_at(x: f64, z: f64) -> Body {
        Body {
            mass: 5.0,
            inertia: Matrix3::identity() * 0.1,
            pose: Isometry3::translation(x, 0.0, z),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    }

    fn table() -> Support {
        Support {
            top: 0.25,
            x: (0.0, 1.0),
            y: (-0.5, 0.5),
            stiffness: 2e5,
            damping: 2e3,
            friction: 0.5,
        }
    }

    #[test]
    fn a_corner_meets_a_support_only_from_above() {
        let size = Vector3::new(0.2, 0.2, 0.2);
        // Beside the table, its bottom 50 mm below the top, then moved in under it.
        let mut c = Contact::new(size, vec![table()]);
        assert_eq!(c.wrench(&body_at(1.2, 0.30), true), Vector6::zeros());
        assert_eq!(c.wrench(&body_at(0.9, 0.30), true), Vector6::zeros());
        assert!(!c.touching());
        // Lowered onto it from above: pushed up by its penetration.
        let mut c = Contact::new(size, vec![table()]);
        assert_eq!(c.wrench(&body_at(0.5, 0.36), true), Vector6::zeros());
        let w = c.wrench(&body_at(0.5, 0.349), true);
        assert!((w[2] - 4.0 * 2e5 * 0.001).abs() < 1e-6, "{w}");
        // Once touching, it keeps touching as it sinks further.
        let w = c.wrench(&body_at(0.5, 0.345), true);
        assert!((w[2] - 4.0 * 2e5 * 0.005).abs() < 1e-6, "{w}");
    }
}
