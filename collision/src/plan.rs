//! Planning a motion around what is in the way: RRT-Connect (Kuffner & LaValle,
//! ICRA 2000) in the joint space of every arm that moves, then shortcutting.
//!
//! The planner knows nothing of shapes: it asks a `free(a, b)` test whether the
//! straight joint-space motion from `a` to `b` (its ends included) keeps every
//! margin — in coop, [`crate::sweep::Sweep::check`], so an edge accepted here is
//! swept, not sampled. It is deterministic: the same inputs and seed give the same
//! path (validation runs again in `sim replay` and must agree), and its budget is a
//! count of iterations, never a clock.

use std::ops::Range;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the planner searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanConfig {
    /// The longest step of one extension, rad (Euclidean over every joint).
    pub step: f64,
    /// Iterations (samples drawn) before it gives up.
    pub iterations: usize,
    /// Random shortcut attempts on the found path (after one greedy pass).
    pub shortcuts: usize,
    /// Samples are drawn in the box spanned by the start and the goal widened by
    /// this on every joint, rad (and clipped to the joint limits): a detour, not a
    /// tour of the whole joint space.
    pub spread: f64,
    /// The random generator's seed.
    pub seed: u64,
}

impl Default for PlanConfig {
    fn default() -> Self {
        Self {
            step: 0.3,
            iterations: 2000,
            shortcuts: 100,
            spread: 1.2,
            seed: 0x636f_6f70,
        }
    }
}

/// A path found: joint-space vertices from the start to the goal (both included),
/// each straight edge between two free.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The vertices.
    pub path: Vec<Vec<f64>>,
    /// Iterations the search took (0: the straight motion was free).
    pub iterations: usize,
    /// Edges tested, shortcutting included.
    pub edges: usize,
}

impl Planned {
    /// The path's length in joint space, rad.
    pub fn length(&self) -> f64 {
        self.path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
    }
}

/// Why no path was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The start itself does not keep the margins.
    #[error("the start does not keep the margins")]
    StartBlocked,
    /// The goal itself does not keep the margins.
    #[error("the goal does not keep the margins")]
    GoalBlocked,
    /// The budget ran out.
    #[error("none found within {iterations} planner iterations ({edges} motions swept)")]
    Budget {
        /// The iterations spent.
        iterations: usize,
        /// The edges tested.
        edges: usize,
    },
}

/// The space searched: per joint, its lower and upper bound; and the groups of
/// joints that move independently (one per arm), each shortcut on its own too.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    /// Per joint, lower and upper bound.
    pub bounds: Vec<(f64, f64)>,
    /// The joints of each arm, as index ranges (empty: one group).
    pub groups: Vec<Range<usize>>,
}

/// A path from `start` to `goal` inside `space` whose every edge `free` accepts;
/// shortcut. `free(a, a)` tests a single state.
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    space: &Space,
    config: &PlanConfig,
    free: impl FnMut(&[f64], &[f64]) -> bool,
) -> Result<Planned, PlanError> {
    let bounds = &space.bounds;
    let mut search = Search {
        free,
        edges: 0,
        step: config.step,
    };
    if !search.test(start, start) {
        return Err(PlanError::StartBlocked);
    }
    if !search.test(goal, goal) {
        return Err(PlanError::GoalBlocked);
    }
    if search.test(start, goal) {
        return Ok(Planned {
            path: vec![start.to_vec(), goal.to_vec()],
            iterations: 0,
            edges: search.edges,
        });
    }
    let region: Vec<(f64, f64)> = bounds
        .iter()
        .zip(start.iter().zip(goal))
        .map(|(&(lo, hi), (&a, &b))| {
            (
                (a.min(b) - config.spread).max(lo),
                (a.max(b) + config.spread).min(hi),
            )
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut trees = [Tree::rooted(start), Tree::rooted(goal)];
    // trees[0] grows towards samples and trees[1] towards it; they swap each time.
    let mut from_start = true;
    for iteration in 1..=config.iterations {
        let sample: Vec<f64> = region
            .iter()
            .map(|&(lo, hi)| {
                if hi > lo {
                    rng.random_range(lo..hi)
                } else {
                    lo
                }
            })
            .collect();
        let [a, b] = &mut trees;
        if let Some(new) = search.extend(a, &sample).node() {
            let target = a.nodes[new].q.clone();
            if let Extend::Reached(met) = search.connect(b, &target) {
                let (s, g) = if from_start { (new, met) } else { (met, new) };
                let (ts, tg) = if from_start { (&*a, &*b) } else { (&*b, &*a) };
                let mut path = ts.branch(s);
                path.reverse();
                path.extend(tg.branch(g).into_iter().skip(1));
                let path = search.shortcut(path, &space.groups, config, &mut rng);
                return Ok(Planned {
                    path,
                    iterations: iteration,
                    edges: search.edges,
                });
            }
        }
        trees.swap(0, 1);
        from_start = !from_start;
    }
    Err(PlanError::Budget {
        iterations: config.iterations,
        edges: search.edges,
    })
}

/// The Euclidean distance of two joint vectors.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

struct Node {
    q: Vec<f64>,
    parent: usize,
}

struct Tree {
    nodes: Vec<Node>,
}

impl Tree {
    fn rooted(q: &[f64]) -> Self {
        Self {
            nodes: vec![Node {
                q: q.to_vec(),
                parent: 0,
            }],
        }
    }

    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = distance(&n.q, q);
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    /// The vertices from node `i` back to the root.
    fn branch(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.nodes[i].q.clone()];
        while i != 0 {
            i = self.nodes[i].parent;
            out.push(self.nodes[i].q.clone());
        }
        out
    }
}

enum Extend {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

impl Extend {
    fn node(&self) -> Option<usize> {
        match *self {
            Extend::Reached(i) | Extend::Advanced(i) => Some(i),
            Extend::Trapped => None,
        }
    }
}

struct Search<F> {
    free: F,
    edges: usize,
    step: f64,
}

impl<F: FnMut(&[f64], &[f64]) -> bool> Search<F> {
    fn test(&mut self, a: &[f64], b: &[f64]) -> bool {
        self.edges += 1;
        (self.free)(a, b)
    }

    /// One step of `tree` towards `target`.
    fn extend(&mut self, tree: &mut Tree, target: &[f64]) -> Extend {
        let near = tree.nearest(target);
        let from = tree.nodes[near].q.clone();
        let d = distance(&from, target);
        let reached = d <= self.step;
        let new: Vec<f64> = if reached {
            target.to_vec()
        } else {
            let s = self.step / d;
            from.iter()
                .zip(target)
                .map(|(a, b)| a + (b - a) * s)
                .collect()
        };
        if !self.test(&from, &new) {
            return Extend::Trapped;
        }
        tree.nodes.push(Node {
            q: new,
            parent: near,
        });
        let i = tree.nodes.len() - 1;
        if reached {
            Extend::Reached(i)
        } else {
            Extend::Advanced(i)
        }
    }

    /// Steps of `tree` towards `target` until it is reached or blocked.
    fn connect(&mut self, tree: &mut Tree, target: &[f64]) -> Extend {
        loop {
            match self.extend(tree, target) {
                Extend::Advanced(_) => continue,
                other => return other,
            }
        }
    }

    /// The path with detours cut: a greedy pass (each vertex joined to the furthest
    /// later one it reaches straight); then `config.shortcuts` random attempts, each
    /// either joining two points of the path straight or — one arm at a time —
    /// straightening one arm's joints between two vertices while the others keep
    /// theirs (a partial shortcut: an arm that only had to wait for another does
    /// not wander); then each arm straightened over the whole path, and the greedy
    /// pass again.
    fn shortcut(
        &mut self,
        path: Vec<Vec<f64>>,
        groups: &[Range<usize>],
        config: &PlanConfig,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Vec<f64>> {
        let mut path = self.greedy(path);
        for n in 0..config.shortcuts {
            if path.len() < 3 {
                break;
            }
            let i = rng.random_range(0..path.len() - 2);
            let j = rng.random_range(i + 2..path.len());
            if n % 2 == 1 && groups.len() > 1 {
                let g = groups[rng.random_range(0..groups.len())].clone();
                self.partial(&mut path, g, (i, j));
                continue;
            }
            // A point along each edge, not only the vertices: cuts corners.
            let (si, sj) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            let a = lerp(&path[i], &path[i + 1], si);
            let b = lerp(&path[j - 1], &path[j], sj);
            if self.test(&a, &b) {
                let mut cut = path[..=i].to_vec();
                cut.push(a);
                cut.push(b);
                cut.extend_from_slice(&path[j..]);
                path = cut;
            }
        }
        // Each arm straight over the whole path, where that stays free.
        for g in groups {
            if path.len() > 2 {
                let last = path.len() - 1;
                self.partial(&mut path, g.clone(), (0, last));
            }
        }
        path.dedup_by(|a, b| distance(a, b) < 1e-12);
        self.greedy(path)
    }

    /// Each vertex joined to the furthest later one it reaches straight.
    fn greedy(&mut self, path: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let mut out = vec![path[0].clone()];
        let mut i = 0;
        while i + 1 < path.len() {
            let mut j = path.len() - 1;
            while j > i + 1 && !self.test(&path[i], &path[j]) {
                j -= 1;
            }
            out.push(path[j].clone());
            i = j;
        }
        out
    }

    /// The joints `g` of vertices i < k < j moved onto the straight line from vertex
    /// i's to vertex j's, if every edge from i to j stays free.
    fn partial(&mut self, path: &mut Vec<Vec<f64>>, g: Range<usize>, (i, j): (usize, usize)) {
        let mut cand = path.clone();
        for (k, v) in cand.iter_mut().enumerate().take(j).skip(i + 1) {
            let s = (k - i) as f64 / (j - i) as f64;
            for d in g.clone() {
                v[d] = path[i][d] + (path[j][d] - path[i][d]) * s;
            }
        }
        if (i..j).all(|k| self.test(&cand[k], &cand[k + 1])) {
            *path = cand;
        }
    }
}

fn lerp(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A free test in the plane: a wall x ∈ [0.4, 0.6] for y < 0.8, edges checked
    /// every millimetre (this test's own sampling, not coop's sweep).
    fn wall(a: &[f64], b: &[f64]) -> bool {
        let n = (distance(a, b) / 1e-3).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = lerp(a, b, k as f64 / n as f64);
            !(p[0] > 0.4 && p[0] < 0.6 && p[1] < 0.8)
        })
    }

    fn space(bounds: [(f64, f64); 2]) -> Space {
        Space {
            bounds: bounds.to_vec(),
            groups: Vec::new(),
        }
    }

    const BOX: [(f64, f64); 2] = [(-1.0, 2.0), (-1.0, 2.0)];

    #[test]
    fn a_free_straight_motion_is_the_path() {
        let p = rrt_connect(
            &[0.0, 0.9],
            &[1.0, 0.9],
            &space(BOX),
            &PlanConfig::default(),
            wall,
        )
        .unwrap();
        assert_eq!(p.path, vec![vec![0.0, 0.9], vec![1.0, 0.9]]);
        assert_eq!(p.iterations, 0);
    }

    #[test]
    fn a_wall_is_gone_around_and_every_edge_is_free() {
        let (start, goal) = ([0.0, 0.0], [1.0, 0.0]);
        let p = rrt_connect(&start, &goal, &space(BOX), &PlanConfig::default(), wall).unwrap();
        assert_eq!(p.path.first().unwrap(), &start.to_vec());
        assert_eq!(p.path.last().unwrap(), &goal.to_vec());
        assert!(p.iterations > 0);
        for e in p.path.windows(2) {
            assert!(
                wall(&e[0], &e[1]),
                "{:?} → {:?} crosses the wall",
                e[0],
                e[1]
            );
        }
        // Over the top of the wall (y ≥ 0.8) and back: at least 2 × 0.8 + 1.
        let over = 2.0 * 0.8 + 0.2;
        assert!(p.length() >= over, "{}", p.length());
        // Shortcut: not much longer than the shortest detour (1.99, by the corners).
        assert!(p.length() < 3.0, "{}", p.length());
        // The same inputs, the same path.
        let again = rrt_connect(&start, &goal, &space(BOX), &PlanConfig::default(), wall).unwrap();
        assert_eq!(p, again);
    }

    #[test]
    fn an_arm_that_is_not_in_the_way_moves_straight() {
        // Two points in the plane, joints 0–1 and 2–3: the first must go round the
        // wall, the second is free everywhere.
        let first = |a: &[f64], b: &[f64]| wall(&a[..2], &b[..2]);
        let two = Space {
            bounds: [BOX, BOX].concat(),
            groups: vec![0..2, 2..4],
        };
        let (start, goal) = ([0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.5]);
        let p = rrt_connect(&start, &goal, &two, &PlanConfig::default(), first).unwrap();
        assert!(p.path.len() > 2);
        for v in &p.path {
            // On the second's segment from (0, 0) to (1, 0.5): y = x / 2.
            assert!((v[3] - 0.5 * v[2]).abs() < 1e-9, "{v:?}");
        }
        for e in p.path.windows(2) {
            assert!(first(&e[0], &e[1]));
        }
    }

    #[test]
    fn a_blocked_end_and_an_exhausted_budget_are_told_apart() {
        let c = PlanConfig::default();
        assert_eq!(
            rrt_connect(&[0.5, 0.0], &[1.0, 0.0], &space(BOX), &c, wall),
            Err(PlanError::StartBlocked)
        );
        assert_eq!(
            rrt_connect(&[0.0, 0.0], &[0.5, 0.5], &space(BOX), &c, wall),
            Err(PlanError::GoalBlocked)
        );
        // The wall reaches the top of the box: no way round.
        let closed = [(-1.0, 2.0), (-1.0, 0.7)];
        let small = PlanConfig {
            iterations: 200,
            ..c
        };
        match rrt_connect(&[0.0, 0.0], &[1.0, 0.0], &space(closed), &small, wall) {
            Err(PlanError::Budget { iterations, edges }) => {
                assert_eq!(iterations, 200);
                assert!(edges > 200);
            }
            other => panic!("{other:?}"),
        }
    }
}
