//! The collision model of a cell and its per-cycle query: every body's pose from the
//! arms' joints and the object's pose, then the closest pair of each class among the
//! pairs the allowed-collision matrix checks — bounding balls first, exact distances
//! only for the pairs that could beat the best so far.

use arm_dynamics::ArmModel;
use nalgebra::{Isometry3, Point3};

use crate::acm::{Contacts, PairClass, Rule, default_rule};
use crate::arm::{ArmShapes, Chain, ShapeSource};
use crate::body::{Body, BodyKind, Part};
use crate::solid::{
    Hint, Placed, Solid, Swept, lower_bound_of, signed_distance, signed_distance_from,
};

/// Part pairs of one body pair ordered on the stack (more: unordered).
const MAX_PART_PAIRS: usize = 16;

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
    /// `pair_index[a · n + b]` (a < b): the pair's index in `pairs` (u32::MAX: none).
    pair_index: Vec<u32>,
}

/// The closest points of a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// One body.
    pub a: usize,
    /// The other.
    pub b: usize,
    /// Their signed distance, m (negative: penetration depth) — or, when not
    /// [`Self::exact`], a lower bound on it (the pair is beyond the query's horizon).
    pub distance: f64,
    /// Whether `distance` is exact (else a lower bound, and `points` the parts'
    /// centres).
    pub exact: bool,
    /// The closest points, on `a` and on `b`, world.
    pub points: [Point3<f64>; 2],
}

impl Closest {
    /// Bodies `a` and `b` with nothing between them found yet: infinitely apart.
    pub fn none(a: usize, b: usize) -> Self {
        Self {
            a,
            b,
            distance: f64::INFINITY,
            exact: true,
            points: [Point3::origin(); 2],
        }
    }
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
    /// Per part, the capsule that holds it, world (for the part pairs' bounds).
    swept: Vec<Swept>,
    /// Scratch: one arm's body frames.
    frames: Vec<Isometry3<f64>>,
    /// Per class, the closest pair of the last query (it seeds the next: the cell
    /// moves little between cycles, so the bound is tight from the start).
    last: [Option<(usize, usize)>; 4],
    /// Per body, how far any of its points can have moved since these poses were
    /// made, m: the sum of every placement's motion bound (an odometer).
    odometer: Vec<f64>,
    /// Per arm, its joints at the last placement (none before the first).
    last_q: Vec<Vec<f64>>,
    placed_once: bool,
    /// The object's pose at the last placement.
    last_object: Option<Isometry3<f64>>,
    /// Per pair, a lower bound on its distance when it was last looked at, and its
    /// two bodies' odometers then: now it is no closer than that bound less what
    /// both moved since (temporal coherence — most pairs need no query at all).
    bound: Vec<(f64, f64, f64)>,
    /// Per part pair (`i * parts + j`), where GJK left off at the last query,
    /// where the next starts. Made at the
    /// first [`CellModel::clearance_within`]: the per-cycle queries use it.
    hints: Vec<Hint>,
}

impl Poses {
    /// Pair `k` (bodies `a`, `b`) is at least this far apart now.
    fn cached(&self, k: usize, a: usize, b: usize) -> f64 {
        let (lb, oa, ob) = self.bound[k];
        lb - (self.odometer[a] - oa) - (self.odometer[b] - ob)
    }

    /// Pair `k` (bodies `a`, `b`) is at least `lb` apart now.
    fn remember(&mut self, k: usize, a: usize, b: usize, lb: f64) {
        self.bound[k] = (lb, self.odometer[a], self.odometer[b]);
    }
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
            swept: Vec::with_capacity(parts),
            frames: vec![Isometry3::identity(); dof],
            last: [None; 4],
            odometer: vec![0.0; self.bodies.len()],
            last_q: self.arms.iter().map(|a| vec![0.0; a.chain.dof()]).collect(),
            placed_once: false,
            last_object: None,
            bound: vec![(f64::NEG_INFINITY, 0.0, 0.0); self.pairs.len()],
            hints: Vec::new(),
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
            let qi = q(i);
            if poses.placed_once {
                for b in 0..n {
                    poses.odometer[arm.first_body + b] +=
                        arm.chain.motion_bound(b, &poses.last_q[i], qi);
                }
            }
            poses.last_q[i].copy_from_slice(&qi[..n]);
            arm.chain.frames(qi, &mut poses.frames[..n]);
            poses.body[arm.first_body..arm.first_body + n].copy_from_slice(&poses.frames[..n]);
            if let Some(b) = arm.base_body {
                poses.body[b] = arm.chain.base;
            }
        }
        if let (Some(o), Some(pose)) = (self.object, object) {
            if let Some(last) = poses.last_object {
                let body = &self.bodies[o];
                let reach = body.bound.0.coords.norm() + body.bound.1;
                poses.odometer[o] += (pose.translation.vector - last.translation.vector).norm()
                    + (pose.rotation * last.rotation.inverse()).angle() * reach;
            }
            poses.last_object = Some(*pose);
            poses.body[o] = *pose;
        }
        poses.placed_once = true;
        self.place_parts(poses);
    }

    fn place_parts(&self, poses: &mut Poses) {
        poses.placed.clear();
        poses.part_centres.clear();
        poses.swept.clear();
        for (b, body) in self.bodies.iter().enumerate() {
            let pose = poses.body[b];
            poses.centres[b] = pose * body.bound.0;
            for part in &body.parts {
                let at = pose * part.origin;
                let placed = Placed::new(&part.solid, &at);
                poses.swept.push(placed.swept());
                poses.placed.push(placed);
                poses.part_centres.push(at * part.solid.centre());
            }
        }
    }

    /// The closest checked pair of each class, at `poses`, under `contacts`. Each
    /// class starts from its closest pair of the last query on these poses (when it
    /// is still checked); a pair whose bounding balls are further apart than the
    /// class's best is skipped, and within a pair every part pair whose lower bound
    /// is ([`Placed::lower_bound`]).
    pub fn clearance(&self, poses: &mut Poses, contacts: Contacts) -> Clearance {
        self.clearance_within(poses, contacts, f64::INFINITY)
    }

    /// [`Self::clearance`], exact only within `horizon` m: a class whose pairs are
    /// all further gets its closest lower bound, not exact (the monitor's query: it
    /// decides nothing beyond its slow-down distance).
    pub fn clearance_within(
        &self,
        poses: &mut Poses,
        contacts: Contacts,
        horizon: f64,
    ) -> Clearance {
        let mut best: [Option<Closest>; 4] = [None; 4];
        let parts = poses.placed.len();
        let mut store = std::mem::take(&mut poses.hints);
        store.resize(parts * parts, Hint::default());
        let hints = &mut store[..];
        for (c, last) in poses.last.iter().enumerate() {
            let Some((a, b)) = *last else { continue };
            if let Some(p) = self.pair(a, b).filter(|p| contacts.checks(p.rule)) {
                debug_assert_eq!(p.class.index(), c);
                let (d, _) = self.body_floor(poses, a, b, f64::INFINITY, horizon, Some(hints));
                best[c] = Some(d);
            }
        }
        for (k, p) in self.pairs.iter().enumerate() {
            if !contacts.checks(p.rule) {
                continue;
            }
            let c = p.class.index();
            let bound = best[c].map_or(f64::INFINITY, |x| x.distance);
            if poses.cached(k, p.a, p.b) >= bound
                || best[c].is_some_and(|x| (x.a, x.b) == (p.a, p.b))
            {
                continue;
            }
            let balls = self.lower_bound(poses, p.a, p.b);
            if balls >= bound {
                poses.remember(k, p.a, p.b, balls);
                continue;
            }
            let (d, floor) = self.body_floor(poses, p.a, p.b, bound, horizon, Some(hints));
            poses.remember(k, p.a, p.b, floor.max(balls));
            if d.distance < bound {
                best[c] = Some(d);
            }
        }
        for (last, b) in poses.last.iter_mut().zip(&best) {
            *last = b.map(|x| (x.a, x.b));
        }
        poses.hints = store;
        Clearance { by_class: best }
    }

    /// Adds an obstacle declared at run time: `solid` at `pose` (world), its pairs
    /// under the default rules; its body's index. Refused when the name is taken.
    /// Poses made before no longer fit: make new ones ([`Self::poses`]).
    pub fn add_obstacle(
        &mut self,
        name: &str,
        pose: Isometry3<f64>,
        solid: Solid,
    ) -> Result<usize, NameTaken> {
        if self.body_named(name).is_some() {
            return Err(NameTaken(name.to_string()));
        }
        let k = self
            .bodies
            .iter()
            .filter(|b| matches!(b.kind, BodyKind::Obstacle(_)))
            .count();
        let kind = BodyKind::Obstacle(k);
        let b = self.bodies.len();
        for (a, other) in self.bodies.iter().enumerate() {
            if let Some(class) = PairClass::of(&other.kind, &kind) {
                let rule = default_rule(&other.kind, &kind);
                self.pairs.push(Pair { a, b, class, rule });
            }
        }
        self.bodies.push(obstacle_body(name, kind, pose, solid));
        self.reindex();
        Ok(b)
    }

    /// Removes the obstacle named `name` (its pairs with it; the other pairs keep
    /// their rules); whether there was one. Poses made before no longer fit.
    pub fn remove_obstacle(&mut self, name: &str) -> bool {
        let Some(r) = self
            .body_named(name)
            .filter(|&i| matches!(self.bodies[i].kind, BodyKind::Obstacle(_)))
        else {
            return false;
        };
        self.bodies.remove(r);
        let shift = |i: usize| if i > r { i - 1 } else { i };
        self.pairs.retain(|p| p.a != r && p.b != r);
        for p in &mut self.pairs {
            (p.a, p.b) = (shift(p.a), shift(p.b));
        }
        if let Some(o) = self.object.as_mut() {
            *o = shift(*o);
        }
        for arm in &mut self.arms {
            arm.first_body = shift(arm.first_body);
            arm.base_body = arm.base_body.map(shift);
        }
        self.reindex();
        true
    }

    /// The per-part tables and the pair index, from the bodies and pairs.
    fn reindex(&mut self) {
        self.part_start = vec![0];
        self.part_radius.clear();
        for body in &self.bodies {
            let next = self.part_start.last().unwrap() + body.parts.len();
            self.part_start.push(next);
            self.part_radius
                .extend(body.parts.iter().map(|p| p.solid.bound_radius()));
        }
        let n = self.bodies.len();
        self.pair_index = vec![u32::MAX; n * n];
        for (i, p) in self.pairs.iter().enumerate() {
            self.pair_index[p.a * n + p.b] = i as u32;
        }
    }

    /// The pair of bodies `a` and `b`, if they can move relative to each other.
    pub fn pair(&self, a: usize, b: usize) -> Option<&Pair> {
        let n = self.bodies.len();
        let i = *self.pair_index.get(a.min(b) * n + a.max(b))?;
        self.pairs.get(i as usize)
    }

    /// The bounding balls' gap: no part of the two bodies is closer.
    fn lower_bound(&self, poses: &Poses, a: usize, b: usize) -> f64 {
        (poses.centres[a] - poses.centres[b]).norm()
            - self.bodies[a].bound.1
            - self.bodies[b].bound.1
    }

    /// The exact distance of bodies `a` and `b` (their closest parts), skipping
    /// part pairs whose lower bound is `cutoff` or more.
    pub fn body_distance(&self, poses: &Poses, a: usize, b: usize, cutoff: f64) -> Closest {
        self.body_distance_within(poses, a, b, cutoff, f64::INFINITY)
    }

    /// [`Self::body_distance`], exact only within `horizon`: a pair whose parts'
    /// lower bounds are all `horizon` or more gets the smallest bound, not exact.
    pub fn body_distance_within(
        &self,
        poses: &Poses,
        a: usize,
        b: usize,
        cutoff: f64,
        horizon: f64,
    ) -> Closest {
        self.body_floor(poses, a, b, cutoff, horizon, None).0
    }

    /// [`Self::body_distance_within`], and a lower bound on the pair's distance
    /// however it ended: the distance found, or the smallest bound of the part
    /// pairs it cut off. With `hints` (per part pair, see [`Poses`]), GJK starts
    /// where it ended last time.
    fn body_floor(
        &self,
        poses: &Poses,
        a: usize,
        b: usize,
        cutoff: f64,
        horizon: f64,
        mut hints: Option<&mut [Hint]>,
    ) -> (Closest, f64) {
        let (ra, rb) = (self.part_range(a), self.part_range(b));
        let mut best = Closest::none(a, b);
        let mut floor = f64::INFINITY;
        // Every part pair's lower bound first (bodies have a few parts: on the
        // stack), then the exact distances in the order of their bounds, until no
        // bound can beat the best.
        let mut bounds = [(0.0_f64, 0usize, 0usize); MAX_PART_PAIRS];
        let mut n = 0;
        for i in ra.clone() {
            let (ri, ci) = (self.part_radius[i], poses.part_centres[i]);
            for j in rb.clone() {
                let lb = (ci - poses.part_centres[j]).norm() - ri - self.part_radius[j];
                if lb >= cutoff {
                    floor = floor.min(lb);
                    continue;
                }
                let (x, y) = (&poses.placed[i], &poses.placed[j]);
                let lb = lb.max(lower_bound_of(x, &poses.swept[i], y, &poses.swept[j]));
                if lb >= cutoff {
                    floor = floor.min(lb);
                    continue;
                }
                if n == MAX_PART_PAIRS {
                    // A body of many parts: no ordering, every pair exact.
                    let d = self.body_distance_unordered(poses, a, b, cutoff);
                    return (d, f64::NEG_INFINITY);
                }
                bounds[n] = (lb, i, j);
                n += 1;
            }
        }
        let bounds = &mut bounds[..n];
        // A few entries: insertion sort beats the library's general one here.
        for k in 1..n {
            let mut m = k;
            while m > 0 && bounds[m - 1].0 > bounds[m].0 {
                bounds.swap(m - 1, m);
                m -= 1;
            }
        }
        for &(lb, i, j) in bounds.iter() {
            if lb >= best.distance.min(cutoff) {
                floor = floor.min(lb);
                break;
            }
            if lb >= horizon {
                // Beyond the horizon: what is known is that it is no closer.
                let c = Closest {
                    a,
                    b,
                    distance: lb,
                    exact: false,
                    points: [poses.part_centres[i], poses.part_centres[j]],
                };
                return (c, lb.min(floor));
            }
            let (x, y) = (&poses.placed[i], &poses.placed[j]);
            let (d, points) = match hints.as_deref_mut() {
                Some(h) => signed_distance_from(x, y, &mut h[i * poses.placed.len() + j]),
                None => signed_distance(x, y),
            };
            if d < best.distance {
                best.distance = d;
                best.points = points;
            }
        }
        let floor = floor.min(best.distance);
        (best, floor)
    }

    /// [`Self::body_distance`] for bodies with more part pairs than the stack holds.
    fn body_distance_unordered(&self, poses: &Poses, a: usize, b: usize, cutoff: f64) -> Closest {
        let mut best = Closest::none(a, b);
        for i in self.part_range(a) {
            for j in self.part_range(b) {
                let (x, y) = (&poses.placed[i], &poses.placed[j]);
                let lb = lower_bound_of(x, &poses.swept[i], y, &poses.swept[j]);
                if lb >= best.distance.min(cutoff) {
                    continue;
                }
                let (d, points) = signed_distance(x, y);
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

/// A fixed body of one solid at `pose` (world).
fn obstacle_body(
    name: impl Into<String>,
    kind: BodyKind,
    pose: Isometry3<f64>,
    solid: Solid,
) -> Body {
    Body::new(
        name,
        kind,
        vec![Part {
            origin: pose,
            solid,
        }],
    )
}

/// A body of that name is already in the cell.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{0}` is already a body of the cell")]
pub struct NameTaken(pub String);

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
        self.bodies.push(obstacle_body(name, kind, pose, solid));
        self
    }

    /// Adds the object: `solid` about its frame.
    pub fn object(mut self, solid: Solid) -> Self {
        self.object = Some(self.bodies.len());
        self.bodies.push(Body::new(
            "object",
            BodyKind::Object,
            vec![Part {
                origin: Isometry3::identity(),
                solid,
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
        let n = self.bodies.len();
        let mut pair_index = vec![u32::MAX; n * n];
        for (i, p) in pairs.iter().enumerate() {
            pair_index[p.a * n + p.b] = i as u32;
        }
        CellModel {
            pair_index,
            bodies: self.bodies,
            arms: self.arms,
            object: self.object,
            pairs,
            part_start,
            part_radius,
        }
    }
}
