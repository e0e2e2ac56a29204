//! The world's truth about clearance: the cell's collision model at the arms' true
//! joints and the object's true pose, every observed cycle — the smallest distance of
//! any checked pair, which pair and when, and every collision (a checked pair that
//! starts to penetrate). Which pairs count follows the allowed-collision matrix with
//! the contacts the world sees: a gripper closed or at its grasp (within twice the
//! capture tolerance) touches the object; an object pressing on a support rests.
//! A collision is a checked pair more than [`PENETRATION`] into each other: the
//! world's compliant contacts (grasps, supports) sink by tenths of a millimetre.

use std::collections::BTreeMap;

use coop_collision::{CellModel, Contacts, PairClass, Poses};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

/// How deep two bodies must pass into each other to count as a collision, m.
pub const PENETRATION: f64 = 0.001;

/// The world's clearance over a run, as `metrics.json` has it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClearanceMetrics {
    /// The smallest signed distance of any checked pair, m (negative: penetration).
    pub min_clearance_m: f64,
    /// That pair.
    pub min_pair: [String; 2],
    /// When, s.
    pub min_at_s: f64,
    /// Collisions: times a checked pair started to pass more than [`PENETRATION`]
    /// into another.
    pub collisions: u64,
    /// The first collision, if one: its pair and time (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_collision: Option<([String; 2], f64)>,
    /// Per pair class (`self`, `arms`, `environment`, `object`), its closest checked
    /// pair over the run (a class with no checked pair is left out).
    #[serde(default)]
    pub by_class: BTreeMap<String, ClassClearance>,
}

/// The closest approach of one pair class over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassClearance {
    /// The smallest signed distance, m.
    pub min_m: f64,
    /// That pair.
    pub pair: [String; 2],
    /// When, s.
    pub at_s: f64,
}

/// The accumulator.
#[derive(Debug, Clone)]
pub struct TruthClearance {
    model: CellModel,
    poses: Poses,
    /// Within this of its grasp frame a gripper touches the object, m.
    touch_gap: f64,
    /// Per class, its smallest distance, pair and time (the run's smallest is the
    /// least of them).
    class_min: [Option<(f64, usize, usize, f64)>; 4],
    penetrating: bool,
    collisions: u64,
    first: Option<(usize, usize, f64)>,
}

impl TruthClearance {
    /// The world's clearance of `model`; a gripper within `capture_position` m of its
    /// grasp frame counts as at its grasp.
    pub fn new(model: CellModel, capture_position: f64) -> Self {
        Self {
            poses: model.poses(),
            model,
            touch_gap: 2.0 * capture_position,
            class_min: [None; 4],
            penetrating: false,
            collisions: 0,
            first: None,
        }
    }

    /// The world's clearance of `scenario`'s cell (none: it has no collision model).
    pub fn of(scenario: &coop_scenario::Scenario) -> Option<Self> {
        let model = scenario.collision_model().ok()?;
        Some(Self::new(model, scenario.capture.position))
    }

    /// One cycle at time `t` s: arm i at its true joints `q[i]`, the object at its
    /// true pose, each gripper's `(closed, gap to its grasp frame)`, the object
    /// `resting` on a support. Returns the cycle's smallest distance, m.
    pub fn observe(
        &mut self,
        t: f64,
        q: &[&[f64]],
        object: &Isometry3<f64>,
        grippers: impl Iterator<Item = (bool, f64)>,
        resting: bool,
    ) -> f64 {
        let mut gripping = false;
        for (closed, gap) in grippers {
            gripping |= closed || gap <= self.touch_gap;
        }
        let contacts = Contacts { gripping, resting };
        self.model.place(&mut self.poses, |i| q[i], Some(object));
        let c = self.model.clearance(&mut self.poses, contacts);
        for (best, now) in self.class_min.iter_mut().zip(&c.by_class) {
            if let Some(m) = now
                && best.is_none_or(|(d, ..)| m.distance < d)
            {
                *best = Some((m.distance, m.a, m.b, t));
            }
        }
        let Some(m) = c.min().copied() else {
            return f64::INFINITY;
        };
        let now = m.distance < -PENETRATION;
        if now && !self.penetrating {
            self.collisions += 1;
            self.first.get_or_insert((m.a, m.b, t));
        }
        self.penetrating = now;
        m.distance
    }

    /// The run's figures (none before the first cycle).
    pub fn metrics(&self) -> Option<ClearanceMetrics> {
        let (d, a, b, t) = self
            .class_min
            .iter()
            .flatten()
            .copied()
            .min_by(|x, y| x.0.total_cmp(&y.0))?;
        let name = |i: usize| self.model.bodies()[i].name.clone();
        Some(ClearanceMetrics {
            min_clearance_m: d,
            min_pair: [name(a), name(b)],
            min_at_s: t,
            collisions: self.collisions,
            first_collision: self.first.map(|(a, b, t)| ([name(a), name(b)], t)),
            by_class: PairClass::ALL
                .iter()
                .zip(&self.class_min)
                .filter_map(|(class, m)| {
                    let (d, a, b, t) = (*m)?;
                    let c = ClassClearance {
                        min_m: d,
                        pair: [name(a), name(b)],
                        at_s: t,
                    };
                    Some((class.name().to_string(), c))
                })
                .collect(),
        })
    }
}
