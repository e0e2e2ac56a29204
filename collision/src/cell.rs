//! The collision model of a cell and its per-cycle query: every body's pose from the
//! arms' joints and the object's pose, then the closest pair of each class among the
//! pairs the allowed-collision matrix checks — bounding balls first, exact distances
//! only for the pairs that could beat the best so far.

use arm_dynamics::ArmModel;
use nalgebra::{Isometry3, Point3};

use crate::acm::{Contacts, PairClass, Rule, default_rule};
use crate::arm::{ArmShapes, Chain, ShapeSource};
use crate::body::{Body, BodyKind, Part};
use crate::solid::{Placed, Solid, signed_distance};

/// A pair of bodies the model knows, its class and its rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// One body (index into [`CellModel::bodies`]).
    pub a: usize,
    /// The other.
    pub b: usize,
    /// Its class.
    pub class: PairClass,
    /// When it is checked.
    pub rule: Rule,
}

/// One arm's place in the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmEntry {
    /// Its chain.
    pub chain: Chain,
    /// The index of its base's body, if the base has shapes.
    pub base_body: Option<usize>,
    /// The index of its first moving body (the others follow in order).
    pub first_body: usize,
    /// Where its shapes came from.
    pub source: ShapeSource,
}

/// The cell's bodies, its arms' chains and its pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct CellModel {
    bodies: Vec<Body>,
    arms: Vec<ArmEntry>,
    object: Option<usize>,
    pairs: Vec<Pair>,
    /// Body b's parts are `part_start[b]..part_start[b + 1]` of all parts.
    part_start: Vec<usize>,
    /// Every part's bounding radius.
    part_radius: Vec<f64>,
}

/// The closest points of a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// One body.
    pub a: usize,
    /// The other.
    pub b: usize,
    /// Their signed distance, m (negative: penetration depth).
    pub distance: f64,
    /// The closest points, on `a` and on `b`, world.
    pub points: [Point3<f64>; 2],
}

/// The closest checked pair of each class at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Clearance {
    /// Per [`PairClass::index`]: the closest pair of that class (none: no checked
    /// pair of that class).
    pub by_class: [Option<Closest>; 4],
}

impl Clearance {
    /// The closest checked pair of all.
    pub fn min(&self) -> Option<&Closest> {
        self.by_class
            .iter()
            .flatten()
            .min_by(|x, y| x.distance.total_cmp(&y.distance))
    }
}

/// Every body's pose and its parts placed in the world, for one configuration.
#[derive(Debug, Clone)]
pub struct Poses {
    /// Per body, its pose.
    pub body: Vec<Isometry3<f64>>,
    /// Per body, its bounding ball's centre, world.
    centres: Vec<Point3<f64>>,
    /// Per body, its parts placed (in body order, `part_start[b]..part_start[b+1]`).
    placed: Vec<Placed>,
    /// Per part, its bounding ball's centre, world.
    part_centres: Vec<Point3<f64>>,
    /// Scratch: one arm's body frames.
    frames: Vec<Isometry3<f64>>,
}

impl CellModel {
    /// Starts a model with no bodies.
    pub fn builder() -> CellBuilder {
        CellBuilder::default()
    }

    /// The bodies.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The arms.
    pub fn arms(&self) -> &[ArmEntry] {
        &self.arms
    }

    /// Every pair of bodies that can move relative to each other, with its rule.
    pub fn pairs(&self) -> &[Pair] {
        &self.pairs
    }

    /// The object's body, if the cell has one.
    pub fn object(&self) -> Option<usize> {
        self.object
    }

    /// The body named `name`.
    pub fn body_named(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// A workspace of poses for this model.
    pub fn poses(&self) -> Poses {
        let parts: usize = self.bodies.iter().map(|b| b.parts.len()).sum();
        let dof = self.arms.iter().map(|a| a.chain.dof()).max().unwrap_or(0);
        let mut p = Poses {
            body: vec![Isometry3::identity(); self.bodies.len()],
            centres: vec![Point3::origin(); self.bodies.len()],
            placed: Vec::with_capacity(parts),
            part_centres: Vec::with_capacity(parts),
            frames: vec![Isometry3::identity(); dof],
        };
        self.place_parts(&mut p);
        p
    }

    /// Places every body: arm `i` at joints `q(i)`, the object at `object`.
    pub fn place<'q>(
        &self,
        poses: &mut Poses,
        q: impl Fn(usize) -> &'q [f64],
        object: Option<&Isometry3<f64>>,
    ) {
        for (i, arm) in self.arms.iter().enumerate() {
            let n = arm.chain.dof();
            arm.chain.frames(q(i), &mut poses.frames[..n]);
            poses.body[arm.first_body..arm.first_body + n].copy_from_slice(&poses.frames[..n]);
            if let Some(b) = arm.base_body {
                poses.body[b] = arm.chain.base;
            }
        }
        if let (Some(o), Some(pose)) = (self.object, object) {
            poses.body[o] = *pose;
        }
        self.place_parts(poses);
    }

    fn place_parts(&self, poses: &mut Poses) {
        poses.placed.clear();
        poses.part_centres.clear();
        for (b, body) in self.bodies.iter().enumerate() {
            let pose = poses.body[b];
            poses.centres[b] = pose * body.bound.0;
            for part in &body.parts {
                let at = pose * part.origin;
                poses.placed.push(Placed::new(&part.solid, &at));
                poses.part_centres.push(at * part.solid.centre());
            }
        }
    }

    /// The closest checked pair of each class, at `poses`, under `contacts`.
    pub fn clearance(&self, poses: &Poses, contacts: Contacts) -> Clearance {
        let mut best: [Option<Closest>; 4] = [None; 4];
        let checked = || self.pairs.iter().filter(|p| contacts.checks(p.rule));
        // Seed each class with its pair of the smallest lower bound …
        let mut seed: [Option<(f64, Pair)>; 4] = [None; 4];
        for p in checked() {
            let lb = self.lower_bound(poses, p.a, p.b);
            let s = &mut seed[p.class.index()];
            if s.is_none_or(|(l, _)| lb < l) {
                *s = Some((lb, *p));
            }
        }
        for (b, s) in best.iter_mut().zip(seed) {
            *b = s.map(|(_, p)| self.body_distance(poses, p.a, p.b, f64::INFINITY));
        }
        // … then every pair whose bound could beat the class's best.
        for p in checked() {
            let c = p.class.index();
            let bound = best[c].map_or(f64::INFINITY, |x| x.distance);
            if self.lower_bound(poses, p.a, p.b) < bound
                && !best[c].is_some_and(|x| (x.a, x.b) == (p.a, p.b))
            {
                let d = self.body_distance(poses, p.a, p.b, bound);
                if d.distance < bound {
                    best[c] = Some(d);
                }
            }
        }
        Clearance { by_class: best }
    }

    /// The bounding balls' gap: no part of the two bodies is closer.
    fn lower_bound(&self, poses: &Poses, a: usize, b: usize) -> f64 {
        (poses.centres[a] - poses.centres[b]).norm()
            - self.bodies[a].bound.1
            - self.bodies[b].bound.1
    }

    /// The exact distance of bodies `a` and `b` (their closest parts), skipping
    /// part pairs whose bounding balls are `cutoff` or further apart.
    pub fn body_distance(&self, poses: &Poses, a: usize, b: usize, cutoff: f64) -> Closest {
        let (ra, rb) = (self.part_range(a), self.part_range(b));
        let mut best = Closest {
            a,
            b,
            distance: f64::INFINITY,
            points: [Point3::origin(); 2],
        };
        for i in ra {
            let (ri, ci) = (self.part_radius[i], poses.part_centres[i]);
            for j in rb.clone() {
                let lb = (ci - poses.part_centres[j]).norm() - ri - self.part_radius[j];
                if lb >= best.distance.min(cutoff) {
                    continue;
                }
                let (d, points) = signed_distance(&poses.placed[i], &poses.placed[j]);
                if d < best.distance {
                    best.distance = d;
                    best.points = points;
                }
            }
        }
        best
    }

    /// The indices of body `b`'s parts among all parts.
    fn part_range(&self, b: usize) -> std::ops::Range<usize> {
        self.part_start[b]..self.part_start[b + 1]
    }
}

/// Builds a [`CellModel`]: arms, supports, obstacles, the object, then the
/// scenario's changes to the default rules.
#[derive(Debug, Clone, Default)]
pub struct CellBuilder {
    bodies: Vec<Body>,
    arms: Vec<ArmEntry>,
    object: Option<usize>,
    supports: usize,
    obstacles: usize,
    overrides: Vec<(usize, usize, Rule)>,
}

/// A name the scenario's rules use that is no body of the cell.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{name}` is no body of the cell (known: {known})")]
pub struct UnknownBody {
    /// The name asked for.
    pub name: String,
    /// The bodies there are.
    pub known: String,
}

impl CellBuilder {
    /// Adds arm `model` (mounted at its base), named `arm <i>` in messages; `radius`
    /// is its capsules' when its file has no usable collision primitives.
    pub fn arm(mut self, model: &ArmModel, radius: f64) -> Self {
        let i = self.arms.len();
        let shapes = ArmShapes::of(model, radius);
        let chain = Chain::new(model, &shapes.bodies);
        let base_body = (!shapes.base.is_empty()).then(|| {
            self.bodies.push(Body::new(
                format!("arm {i} {}", model.base_name),
                BodyKind::Link {
                    arm: i,
                    link: None,
                    gripper: false,
                },
                shapes.base.clone(),
            ));
            self.bodies.len() - 1
        });
        let first_body = self.bodies.len();
        let last = model.dof() - 1;
        for (b, parts) in shapes.bodies.iter().enumerate() {
            self.bodies.push(Body::new(
                format!("arm {i} {}", model.body_names[b]),
                BodyKind::Link {
                    arm: i,
                    link: Some(b),
                    gripper: b == last,
                },
                parts.clone(),
            ));
        }
        self.arms.push(ArmEntry {
            chain,
            base_body,
            first_body,
            source: shapes.source,
        });
        self
    }

    /// Adds a support: a box of half edges `half` at `pose` (world).
    pub fn support(
        mut self,
        name: impl Into<String>,
        pose: Isometry3<f64>,
        half: nalgebra::Vector3<f64>,
    ) -> Self {
        let kind = BodyKind::Support(self.supports);
        self.supports += 1;
        self.bodies.push(Body::new(
            name,
            kind,
            vec![Part {
                origin: pose,
                solid: Solid::Cuboid { half },
            }],
        ));
        self
    }

    /// Adds an obstacle: `solid` at `pose` (world).
    pub fn obstacle(mut self, name: impl Into<String>, pose: Isometry3<f64>, solid: Solid) -> Self {
        let kind = BodyKind::Obstacle(self.obstacles);
        self.obstacles += 1;
        self.bodies.push(Body::new(
            name,
            kind,
            vec![Part {
                origin: pose,
                solid,
            }],
        ));
        self
    }

    /// Adds the object: a box of half edges `half` about its frame.
    pub fn object(mut self, half: nalgebra::Vector3<f64>) -> Self {
        self.object = Some(self.bodies.len());
        self.bodies.push(Body::new(
            "object",
            BodyKind::Object,
            vec![Part {
                origin: Isometry3::identity(),
                solid: Solid::Cuboid { half },
            }],
        ));
        self
    }

    /// Sets the rule of the pair named `a`, `b` (a scenario's `allow` or `check`).
    pub fn rule(mut self, a: &str, b: &str, rule: Rule) -> Result<Self, UnknownBody> {
        let find = |name: &str| {
            self.bodies
                .iter()
                .position(|x| x.name == name)
                .ok_or_else(|| UnknownBody {
                    name: name.to_string(),
                    known: self
                        .bodies
                        .iter()
                        .map(|x| x.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        };
        let (x, y) = (find(a)?, find(b)?);
        self.overrides.push((x.min(y), x.max(y), rule));
        Ok(self)
    }

    /// The model: every pair of bodies that can move relative to each other, with
    /// its default rule or the scenario's.
    pub fn build(self) -> CellModel {
        let mut pairs = Vec::new();
        for a in 0..self.bodies.len() {
            for b in a + 1..self.bodies.len() {
                let (ka, kb) = (&self.bodies[a].kind, &self.bodies[b].kind);
                let Some(class) = PairClass::of(ka, kb) else {
                    continue;
                };
                let rule = self
                    .overrides
                    .iter()
                    .rev()
                    .find(|(x, y, _)| (*x, *y) == (a, b))
                    .map_or_else(|| default_rule(ka, kb), |(_, _, r)| *r);
                pairs.push(Pair { a, b, class, rule });
            }
        }
        let mut part_start = vec![0];
        let mut part_radius = Vec::new();
        for body in &self.bodies {
            part_start.push(part_start.last().unwrap() + body.parts.len());
            part_radius.extend(body.parts.iter().map(|p| p.solid.bound_radius()));
        }
        CellModel {
            bodies: self.bodies,
            arms: self.arms,
            object: self.object,
            pairs,
            part_start,
            part_radius,
        }
    }
}
