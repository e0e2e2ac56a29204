//! The clearance monitor (`docs/safety.md`): every step, the cell's collision model
//! placed at the arms' latest joints and the object where it is (the estimate while
//! held, its resting pose otherwise); the closest checked pair of each class; the
//! reference's speed factor and the stop below `stop_distance`.
//!
//! Speed and separation: each class's closest pair may close in no faster than
//! [`Limits::allowed_closing`] of its distance; the factor is what brings the
//! fastest-closing pair down to that (a pair that keeps its distance, or moves
//! away, slows nothing). It moves towards its target smoothly (first order,
//! [`FACTOR_RATE`]): the reference's speed changes without a step.

use coop_collision::{CellModel, Clearance, Contacts, Limits, PairClass, Poses};
use coop_protocol::{ClearanceStatus, PairClearance};
use nalgebra::Isometry3;

/// The cell's collision model and the distances it keeps.
#[derive(Debug, Clone)]
pub struct ClearanceConfig {
    /// The model (arms, supports, obstacles, the object).
    pub model: CellModel,
    /// The margins, the slow and the stop distances.
    pub limits: Limits,
}

/// How fast the speed factor follows its target, 1/s: from 1 to 0 in about 0.1 s,
/// smoothly (first order), so the reference's speed changes without a step.
const FACTOR_RATE: f64 = 30.0;

/// Closing faster than this counts as closing in, m/s (slower is noise of the
/// joint positions).
const CLOSING_SPEED: f64 = 0.002;

/// The closing speed is filtered over this, s (a distance differenced over one
/// period carries the joint positions' noise).
const CLOSING_FILTER_S: f64 = 0.01;

/// The factor the closing speed is taken to scale from at least (a cell slowed
/// to a stop closes in at the speed of whatever still moves it).
const MIN_FACTOR: f64 = 0.05;

/// Where the object is, for the monitor.
#[derive(Debug, Clone, Copy)]
pub enum Object<'a> {
    /// Here: its pairs are watched.
    At(&'a Isometry3<f64>),
    /// Believed here, but not known relative to the arms (a squeeze finding it):
    /// its pairs are reported, not watched.
    Believed(&'a Isometry3<f64>),
}

/// The monitor's verdict for one step.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Keep going at this fraction of the reference's speed.
    Go(f64),
    /// Stop: `a` and `b` are `distance` m apart, below the stop distance.
    Stop {
        /// One body.
        a: String,
        /// The other.
        b: String,
        /// Their distance, m.
        distance: f64,
    },
}

/// The monitor's state between steps.
#[derive(Debug, Clone)]
pub struct ClearanceMonitor {
    config: ClearanceConfig,
    poses: Poses,
    latest: Option<Clearance>,
    /// The last step's time, and each class's smallest distance then (for the
    /// closing speed).
    last_ns: Option<u64>,
    last_distance: [Option<f64>; 4],
    /// Per class, how fast its closest pair closes in, filtered, m/s.
    closing: [f64; 4],
    factor: f64,
}

impl ClearanceMonitor {
    /// A monitor of `config`.
    pub fn new(config: ClearanceConfig) -> Self {
        Self {
            poses: config.model.poses(),
            config,
            latest: None,
            last_ns: None,
            last_distance: [None; 4],
            closing: [0.0; 4],
            factor: 1.0,
        }
    }

    /// The step at `now_ns`: arm i at joints `q(i)` (every arm must have some), the
    /// object at `object` (`Object::Believed`: where it is relative to the arms is
    /// not known — its pairs are reported from there, and neither slow nor stop the
    /// cell), the task's `contacts`.
    pub fn step<'q>(
        &mut self,
        now_ns: u64,
        q: impl Fn(usize) -> &'q [f64],
        object: Object<'_>,
        contacts: Contacts,
    ) -> Verdict {
        let model = &self.config.model;
        let (pose, watched) = match object {
            Object::At(p) => (p, true),
            Object::Believed(p) => (p, false),
        };
        model.place(&mut self.poses, q, Some(pose));
        // Exact within twice the slow-down distance: beyond, nothing is decided.
        let horizon = 2.0 * self.config.limits.horizon();
        let mut c = model.clearance_within(&mut self.poses, contacts, horizon);
        self.latest = Some(c);
        if !watched {
            c.by_class[PairClass::Object.index()] = None;
        }
        let by_class = c.by_class;
        let Some(min) = c.min().copied() else {
            return Verdict::Go(1.0);
        };
        let l = &self.config.limits;
        if min.distance.is_nan() || min.distance < l.stop_distance {
            let bodies = model.bodies();
            return Verdict::Stop {
                a: bodies[min.a].name.clone(),
                b: bodies[min.b].name.clone(),
                distance: min.distance,
            };
        }
        let dt = self
            .last_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_ns = Some(now_ns);
        // Per class, how fast its closest pair closes in (filtered); the factor
        // that would bring that to what its distance allows — the closing speed
        // scales with the factor, so at full speed it would be ḋ / factor.
        let mut target: f64 = 1.0;
        let keep = (-dt / CLOSING_FILTER_S).exp();
        for class in PairClass::ALL {
            let c = class.index();
            let Some(x) = by_class[c] else {
                self.last_distance[c] = None;
                continue;
            };
            if let Some(d) = self.last_distance[c].filter(|_| dt > 0.0) {
                let rate = (d - x.distance) / dt;
                self.closing[c] = keep * self.closing[c] + (1.0 - keep) * rate;
            }
            self.last_distance[c] = Some(x.distance);
            let closing = self.closing[c];
            if closing > CLOSING_SPEED {
                let allowed = l.allowed_closing(class, x.distance);
                target = target.min((self.factor.max(MIN_FACTOR) * allowed / closing).min(1.0));
            }
        }
        let a = 1.0 - (-FACTOR_RATE * dt).exp();
        self.factor += (target - self.factor) * a;
        Verdict::Go(self.factor)
    }

    /// The model it watches.
    pub fn model(&self) -> &CellModel {
        &self.config.model
    }

    /// The model, to change (then [`Self::refresh`]).
    pub fn model_mut(&mut self) -> &mut CellModel {
        &mut self.config.model
    }

    /// After the model changed: its poses made anew, and no closing speed taken
    /// from a distance to a body that was not there before.
    pub fn refresh(&mut self) {
        self.poses = self.config.model.poses();
        self.latest = None;
        self.last_distance = [None; 4];
    }

    /// The body closest to body `b` — over every pair with it, whatever its rule —
    /// with the arms at `q` and the object at `object`, and how far, m.
    pub fn closest_to<'q>(
        &mut self,
        b: usize,
        q: impl Fn(usize) -> &'q [f64],
        object: Object<'_>,
    ) -> Option<(String, f64)> {
        let (Object::At(pose) | Object::Believed(pose)) = object;
        let model = &self.config.model;
        model.place(&mut self.poses, q, Some(pose));
        model
            .pairs()
            .iter()
            .filter(|p| p.a == b || p.b == b)
            .map(|p| model.body_distance(&self.poses, p.a, p.b, f64::INFINITY))
            .min_by(|x, y| x.distance.total_cmp(&y.distance))
            .map(|c| {
                let other = if c.a == b { c.b } else { c.a };
                (model.bodies()[other].name.clone(), c.distance)
            })
    }

    /// The last step's closest pairs and speed factor, for the status.
    pub fn status(&self) -> Option<ClearanceStatus> {
        let c = self.latest.as_ref()?;
        let bodies = self.config.model.bodies();
        Some(ClearanceStatus {
            speed: self.factor,
            pairs: coop_collision::PairClass::ALL
                .iter()
                .filter_map(|class| {
                    let x = c.by_class[class.index()]?;
                    Some(PairClearance {
                        class: class.name().to_string(),
                        distance: x.distance,
                        exact: x.exact,
                        a: bodies[x.a].name.clone(),
                        b: bodies[x.b].name.clone(),
                        points: [x.points[0].coords.into(), x.points[1].coords.into()],
                    })
                })
                .collect(),
        })
    }

    /// The last step's clearance.
    pub fn latest(&self) -> Option<&Clearance> {
        self.latest.as_ref()
    }

    /// The configuration.
    pub fn config(&self) -> &ClearanceConfig {
        &self.config
    }
}

impl crate::core::CoordinatorCore {
    /// The monitor's step at `now_ns`, before the supervision's (once every arm has
    /// reported): the speed factor for the step's reference, or the stop.
    pub(super) fn watch_clearance(&mut self, now_ns: u64) {
        let Some(monitor) = self.clearance.as_mut() else {
            return;
        };
        if self.arms.iter().any(|a| a.latest.is_none()) {
            return;
        }
        let (contacts, object, known) = match &self.runner {
            Some(r) => {
                let t = self.supervisor.task_time();
                let held = r.holds_object() || r.object().is_none();
                let object = if held {
                    *self.controller.state().absolute_pose()
                } else {
                    r.object().expect("checked above")
                };
                (r.contacts(t, &object), object, r.object_known())
            }
            // A scripted task holds the object from the start, in the air.
            None => (
                Contacts {
                    gripping: true,
                    resting: false,
                },
                *self.controller.state().absolute_pose(),
                true,
            ),
        };
        let object = if known {
            Object::At(&object)
        } else {
            Object::Believed(&object)
        };
        let arms = &self.arms;
        let verdict = monitor.step(
            now_ns,
            |i| &arms[i].latest.as_ref().expect("checked above").q,
            object,
            contacts,
        );
        match verdict {
            Verdict::Go(speed) => self.supervisor.set_speed(speed),
            Verdict::Stop { a, b, distance } => {
                self.supervisor.set_speed(0.0);
                self.supervisor.stop_now(
                    now_ns,
                    crate::core::trip::TripReason::Clearance {
                        a,
                        b,
                        distance_m: distance,
                    },
                );
            }
        }
    }
}
