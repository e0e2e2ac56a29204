//! The continuous check of a motion: between two configurations of the cell (every
//! arm's joints, the object's pose), no checked pair comes closer than its class's
//! margin — not only at the two ends.
//!
//! The motion is taken as linear in each joint (and in the object's position and
//! rotation angle). A point of body b then moves at most δ_b over the motion
//! ([`crate::arm::Chain::motion_bound`]), and over any part [0, t] of it at most t·δ_b;
//! a pair at distances d₀, d₁ at the ends is never closer than (d₀ + d₁ − δ_a − δ_b)/2
//! in between. Where that bound is not above the margin, the motion is split in two
//! and each half checked, until it is, or an end is closer than the margin (a hit),
//! or the halves move less than `tolerance` (a hit at the bound: refused, never
//! missed).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::acm::Contacts;
use crate::cell::{CellModel, Closest, Poses};

/// How far beyond the largest margin distances are computed exactly, m: further,
/// a lower bound certifies as well (a pair that far needs no split to stay clear).
const HORIZON: f64 = 0.1;

/// One configuration of the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellState {
    /// Every arm's joints.
    pub q: Vec<Vec<f64>>,
    /// The object's pose (none: where the model's poses last had it).
    pub object: Option<Isometry3<f64>>,
}

impl CellState {
    /// The state a fraction `s` of the way from `self` to `to`.
    pub fn lerp(&self, to: &CellState, s: f64) -> CellState {
        let q = self
            .q
            .iter()
            .zip(&to.q)
            .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect())
            .collect();
        let object = match (self.object, to.object) {
            (Some(a), Some(b)) => Some(Isometry3::from_parts(
                Translation3::from(
                    a.translation.vector + (b.translation.vector - a.translation.vector) * s,
                ),
                UnitQuaternion::from_scaled_axis(
                    (b.rotation * a.rotation.inverse()).scaled_axis() * s,
                ) * a.rotation,
            )),
            (a, _) => a,
        };
        CellState { q, object }
    }
}

/// A checked pair closer than its margin somewhere along a motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// The pair and its distance there (a lower bound, when the split stopped at the
    /// tolerance).
    pub closest: Closest,
    /// Where along the motion, 0 … 1.
    pub at: f64,
}

/// The checker of motions of one cell.
#[derive(Debug, Clone)]
pub struct Sweep<'m> {
    model: &'m CellModel,
    poses: Poses,
    /// Per class, the margin, m.
    margins: [f64; 4],
    /// The smallest motion split further, m.
    tolerance: f64,
    /// Pairs further than this need only a lower bound, m.
    horizon: f64,
    /// Splits made by the last check (for benchmarks).
    pub splits: usize,
}

impl<'m> Sweep<'m> {
    /// A checker of `model`'s motions keeping `margins` (per class, m); a motion is
    /// split down to `tolerance` m.
    pub fn new(model: &'m CellModel, margins: [f64; 4], tolerance: f64) -> Self {
        Self {
            model,
            poses: model.poses(),
            margins,
            tolerance,
            horizon: margins.iter().fold(0.0_f64, |m, x| m.max(*x)) + HORIZON,
            splits: 0,
        }
    }

    /// Every checked pair's distance at `state` (in [`CellModel::pairs`] order;
    /// pairs not checked under `contacts` are +∞; beyond the horizon, lower
    /// bounds).
    pub fn distances(&mut self, state: &CellState, contacts: Contacts) -> Vec<Closest> {
        let m = self.model;
        m.place(&mut self.poses, |i| &state.q[i], state.object.as_ref());
        m.pairs()
            .iter()
            .map(|p| {
                if contacts.checks(p.rule) {
                    m.body_distance_within(&self.poses, p.a, p.b, f64::INFINITY, self.horizon)
                } else {
                    Closest::none(p.a, p.b)
                }
            })
            .collect()
    }

    /// The first point of the motion `from` → `to` where a checked pair is closer
    /// than its margin, if there is one.
    pub fn check(&mut self, from: &CellState, to: &CellState, contacts: Contacts) -> Option<Hit> {
        self.check_path(&[from.clone(), to.clone()], contacts)
            .map(|(_, h)| h)
    }

    /// The first point of the path through `states` — each piece between two of them
    /// swept as [`Self::check`] sweeps it — where a checked pair is closer than its
    /// margin: the piece's index and the hit in it. Each state's distances are
    /// computed once (a piece's end is the next one's start). A path of fewer than
    /// two states does not move and is not checked.
    pub fn check_path(&mut self, states: &[CellState], contacts: Contacts) -> Option<(usize, Hit)> {
        self.splits = 0;
        if states.len() < 2 {
            return None;
        }
        let mut d0 = self.distances(&states[0], contacts);
        if let Some(h) = self.first_below(&d0, 0.0) {
            return Some((0, h));
        }
        for (k, piece) in states.windows(2).enumerate() {
            let d1 = self.distances(&piece[1], contacts);
            let hit = self.interval(&piece[0], &piece[1], (0.0, 1.0), (d0, d1.clone()), contacts);
            if let Some(h) = hit {
                return Some((k, h));
            }
            d0 = d1;
        }
        None
    }

    /// A pair of `d` closer than its margin, at `at`.
    fn first_below(&self, d: &[Closest], at: f64) -> Option<Hit> {
        d.iter()
            .zip(self.model.pairs())
            .filter(|(c, p)| closer(c.distance, self.margins[p.class.index()]))
            .min_by(|(x, _), (y, _)| x.distance.total_cmp(&y.distance))
            .map(|(c, _)| Hit { closest: *c, at })
    }

    /// Checks the piece (s0, s1) of the motion `a` → `b`, its ends' distances known.
    fn interval(
        &mut self,
        a: &CellState,
        b: &CellState,
        (s0, s1): (f64, f64),
        (d0, d1): (Vec<Closest>, Vec<Closest>),
        contacts: Contacts,
    ) -> Option<Hit> {
        let pairs: Vec<(usize, Closest, Closest)> = (0..d0.len())
            .filter(|&k| contacts.checks(self.model.pairs()[k].rule))
            .map(|k| (k, d0[k], d1[k]))
            .collect();
        self.unsure(a, b, (s0, s1), pairs)
    }

    /// The pairs of `pairs` (each with its distances at s0 and s1) that the motion
    /// bound cannot prove clear over (s0, s1) are split there, and only they: a pair
    /// proven clear over a piece is clear over both its halves.
    fn unsure(
        &mut self,
        a: &CellState,
        b: &CellState,
        (s0, s1): (f64, f64),
        pairs: Vec<(usize, Closest, Closest)>,
    ) -> Option<Hit> {
        let x = a.lerp(b, s0);
        let y = a.lerp(b, s1);
        let moved = self.motion_bounds(&x, &y);
        let longest = moved.iter().fold(0.0_f64, |m, v| m.max(*v));
        let all = self.model.pairs();
        let open: Vec<(usize, Closest, Closest)> = pairs
            .into_iter()
            .filter(|(k, c0, c1)| {
                let p = &all[*k];
                let low = 0.5 * (c0.distance + c1.distance - moved[p.a] - moved[p.b]);
                closer(low, self.margins[p.class.index()])
            })
            .collect();
        let (k, c0, c1) = *open.first()?;
        if longest < self.tolerance {
            let p = &all[k];
            let low = 0.5 * (c0.distance + c1.distance - moved[p.a] - moved[p.b]);
            let near = if c0.distance < c1.distance { c0 } else { c1 };
            return Some(Hit {
                closest: Closest {
                    distance: low,
                    ..near
                },
                at: 0.5 * (s0 + s1),
            });
        }
        self.splits += 1;
        let mid = 0.5 * (s0 + s1);
        let m = a.lerp(b, mid);
        let model = self.model;
        model.place(&mut self.poses, |i| &m.q[i], m.object.as_ref());
        let mut left = Vec::with_capacity(open.len());
        let mut right = Vec::with_capacity(open.len());
        let mut worst: Option<Closest> = None;
        for (k, c0, c1) in open {
            let p = &all[k];
            let cm = model.body_distance_within(&self.poses, p.a, p.b, f64::INFINITY, self.horizon);
            if closer(cm.distance, self.margins[p.class.index()])
                && worst.is_none_or(|w| cm.distance < w.distance)
            {
                worst = Some(cm);
            }
            left.push((k, c0, cm));
            right.push((k, cm, c1));
        }
        if let Some(closest) = worst {
            return Some(Hit { closest, at: mid });
        }
        self.unsure(a, b, (s0, mid), left)
            .or_else(|| self.unsure(a, b, (mid, s1), right))
    }

    /// Per body, a bound on how far any of its points moves from `x` to `y`.
    fn motion_bounds(&self, x: &CellState, y: &CellState) -> Vec<f64> {
        let m = self.model;
        let mut out = vec![0.0; m.bodies().len()];
        for (i, arm) in m.arms().iter().enumerate() {
            for b in 0..arm.chain.dof() {
                out[arm.first_body + b] = arm.chain.motion_bound(b, &x.q[i], &y.q[i]);
            }
        }
        if let (Some(o), Some(p), Some(q)) = (m.object(), x.object, y.object) {
            let body = &m.bodies()[o];
            let reach = body.bound.0.coords.norm() + body.bound.1;
            out[o] = (q.translation.vector - p.translation.vector).norm()
                + (q.rotation * p.rotation.inverse()).angle() * reach;
        }
        out
    }
}

/// `d` is closer than `margin` (a NaN distance is: it proves nothing).
fn closer(d: f64, margin: f64) -> bool {
    d.is_nan() || d < margin
}
