//! Approaches and retreats planned around what is in the way (`docs/safety.md`).
//! When the arms' straight moves would bring a checked pair closer than its margin,
//! a path in the joint space of every arm is searched (`coop_collision::plan`:
//! RRT-Connect, every edge swept with [`PADDING`] over the margins), then followed
//! as the runner follows it — each arm straight in tool pose between the path's
//! vertices, all arriving together — and that followed motion is what is swept and
//! sampled. An edge whose followed form fails is split at its middle in joint space
//! (the tool's straight line then lies closer to the joints' one), a few times at
//! most; what still fails is refused `no_path`, as is a search that runs out of its
//! budget.

use arm_dynamics::ArmModel;
use coop_collision::Contacts;
use coop_collision::plan::{PlanError, Space, rrt_connect};
use coop_collision::sweep::{CellState, Hit, Sweep};
use coop_protocol::task::{Phase, Refusal};
use nalgebra::Isometry3;

use super::Validator;
use super::clearance::{ClearanceCheck, how_close};

/// How much wider than the margins the search keeps, m: the tool's straight lines
/// between vertices stray from the joints' ones, and the followed motion must still
/// keep the margins.
pub const PADDING: f64 = 0.01;

/// How many times a failing edge of the followed path is split.
const SPLITS: usize = 6;

/// A move as it is to be followed: every sample of it, and per arm the tool poses it
/// passes through before its target (none: straight).
pub(super) struct Followed {
    pub states: Vec<CellState>,
    pub via: Vec<Vec<Isometry3<f64>>>,
}

impl Validator {
    /// Each arm's move from joints `from` to tool pose `targets[i]`, all together,
    /// with the object at `object` and `contacts` made on purpose: straight when
    /// that keeps every margin (or clearance is not checked, or an end itself is too
    /// close: the clearance check refuses that), else planned around.
    pub(super) fn arm_moves_around(
        &mut self,
        from: &[Vec<f64>],
        targets: &[Isometry3<f64>],
        (phase, object, contacts): (Phase, Isometry3<f64>, Contacts),
    ) -> Result<Followed, Refusal> {
        // Taken out while the moves are planned (put back below): not copied.
        let check = self.clearance.take();
        let moved = self.moves_around(from, targets, (phase, object, contacts), check.as_ref());
        self.clearance = check;
        moved
    }

    /// [`Self::arm_moves_around`] with the clearance check `c` (none: not checked).
    fn moves_around(
        &mut self,
        from: &[Vec<f64>],
        targets: &[Isometry3<f64>],
        (phase, object, contacts): (Phase, Isometry3<f64>, Contacts),
        c: Option<&ClearanceCheck>,
    ) -> Result<Followed, Refusal> {
        let straight = self.arm_moves(from, targets, phase, object)?;
        let none = vec![Vec::new(); from.len()];
        let Some(c) = c else {
            return Ok(Followed {
                states: straight,
                via: none,
            });
        };
        let mut sweep = Sweep::new(&c.model, c.limits.margins, c.limits.tolerance);
        let Some((piece, hit)) = sweep.check_path(&straight, contacts) else {
            return Ok(Followed {
                states: straight,
                via: none,
            });
        };
        let goal = straight.last().expect("a move has a start");
        let at_end = sweep.check(goal, goal, contacts).is_some();
        if (piece == 0 && hit.at == 0.0) || at_end {
            return Ok(Followed {
                states: straight,
                via: none,
            });
        }
        let blocked = self.describe(&c.model, &hit, (piece, straight.len()));
        let models: Vec<ArmModel> = self.arms.iter().map(|a| a.model().clone()).collect();
        let shape = Shape::of(&models);
        let padded = c.limits.margins.map(|m| m + PADDING);
        // Split no finer than half the padding: a piece still unsure there counts as
        // blocked (the search is the more cautious for it, never the less).
        let mut wide = Sweep::new(&c.model, padded, c.limits.tolerance.max(0.5 * PADDING));
        let state = |x: &[f64]| CellState {
            q: shape.split(x),
            object: Some(object),
        };
        let free = |a: &[f64], b: &[f64]| wide.check(&state(a), &state(b), contacts).is_none();
        let planned = rrt_connect(
            &shape.join(from),
            &shape.join(&goal.q),
            &shape.space,
            &c.plan,
            free,
        )
        .map_err(|e| {
            let why = match e {
                PlanError::StartBlocked | PlanError::GoalBlocked => {
                    format!("{e} with the planner's {:.0} mm of padding", PADDING * 1e3)
                }
                e => e.to_string(),
            };
            no_path(phase, hit_arm(&c.model, &hit), &blocked, &why)
        })?;
        let mut vertices: Vec<Vec<Vec<f64>>> =
            planned.path.iter().map(|x| shape.split(x)).collect();
        let mut last = String::new();
        for _ in 0..=SPLITS {
            match self.follow(&vertices, targets, (phase, object, contacts), c) {
                Ok(f) => return Ok(f),
                Err((edge, why)) => {
                    let at = |k: usize| CellState {
                        q: vertices[k].clone(),
                        object: None,
                    };
                    let mid = at(edge).lerp(&at(edge + 1), 0.5).q;
                    vertices.insert(edge + 1, mid);
                    last = why;
                }
            }
        }
        Err(no_path(
            phase,
            hit_arm(&c.model, &hit),
            &blocked,
            &format!(
                "the path found in joint space does not hold with the tools moving straight between its {} vertices: {last}",
                vertices.len()
            ),
        ))
    }

    /// The move through `vertices` (per vertex, every arm's joints; the first is
    /// where it starts) as the runner drives it, ending at `targets`; swept with the
    /// margins. An edge that fails: its index and why.
    fn follow(
        &mut self,
        vertices: &[Vec<Vec<f64>>],
        targets: &[Isometry3<f64>],
        (phase, object, contacts): (Phase, Isometry3<f64>, Contacts),
        c: &ClearanceCheck,
    ) -> Result<Followed, (usize, String)> {
        let arms = targets.len();
        let mut via = vec![Vec::new(); arms];
        let mut seeds = vertices[0].clone();
        let mut states = vec![CellState {
            q: seeds.clone(),
            object: Some(object),
        }];
        // Where each edge's samples end in `states`.
        let mut ends = Vec::with_capacity(vertices.len());
        for (k, v) in vertices.iter().enumerate().skip(1) {
            let goals: Vec<Isometry3<f64>> = if k + 1 == vertices.len() {
                targets.to_vec()
            } else {
                (0..arms)
                    .map(|i| self.arms[i].model().forward_kinematics(&v[i]))
                    .collect()
            };
            let leg = self
                .arm_moves(&seeds, &goals, phase, object)
                .map_err(|r| (k - 1, r.detail))?;
            seeds = leg.last().expect("a move has a start").q.clone();
            states.extend(leg.into_iter().skip(1));
            ends.push(states.len() - 1);
            if k + 1 < vertices.len() {
                for (i, g) in goals.into_iter().enumerate() {
                    via[i].push(g);
                }
            }
        }
        let mut sweep = Sweep::new(&c.model, c.limits.margins, c.limits.tolerance);
        if let Some((piece, hit)) = sweep.check_path(&states, contacts) {
            let edge = ends
                .iter()
                .position(|&e| piece < e)
                .unwrap_or(ends.len() - 1);
            let bodies = c.model.bodies();
            let why = format!(
                "`{}` and `{}` {}",
                bodies[hit.closest.a].name,
                bodies[hit.closest.b].name,
                how_close(hit.closest.distance)
            );
            return Err((edge, why));
        }
        Ok(Followed { states, via })
    }

    /// What blocked the straight move: the pair, how close, where along it.
    fn describe(
        &self,
        model: &coop_collision::CellModel,
        hit: &Hit,
        (piece, samples): (usize, usize),
    ) -> String {
        let bodies = model.bodies();
        let s = (piece as f64 + hit.at) / (samples.saturating_sub(1).max(1) as f64);
        let how = how_close(hit.closest.distance);
        format!(
            "the straight move: `{}` and `{}` {how} at {:.0} % of the way",
            bodies[hit.closest.a].name,
            bodies[hit.closest.b].name,
            s * 100.0
        )
    }
}

/// The arm a hit's first body belongs to.
fn hit_arm(model: &coop_collision::CellModel, hit: &Hit) -> Option<u16> {
    model.bodies()[hit.closest.a].kind.arm().map(|i| i as u16)
}

fn no_path(phase: Phase, arm: Option<u16>, blocked: &str, why: &str) -> Refusal {
    Refusal {
        phase: Some(phase),
        arm,
        ..Refusal::new(
            "no_path",
            format!("{blocked}; no path around it: {why} (docs/safety.md)"),
        )
    }
}

/// Every arm's joints as one vector (the planner's space) and back.
struct Shape {
    dofs: Vec<usize>,
    space: Space,
}

impl Shape {
    fn of(models: &[ArmModel]) -> Self {
        let dofs: Vec<usize> = models.iter().map(ArmModel::dof).collect();
        let mut at = 0;
        let groups = dofs
            .iter()
            .map(|n| {
                at += n;
                at - n..at
            })
            .collect();
        Self {
            dofs,
            space: Space {
                bounds: models
                    .iter()
                    .flat_map(|m| m.joints.iter().map(|j| (j.limits.lower, j.limits.upper)))
                    .collect(),
                groups,
            },
        }
    }

    fn join(&self, q: &[Vec<f64>]) -> Vec<f64> {
        q.iter().flatten().copied().collect()
    }

    fn split(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(self.dofs.len());
        let mut at = 0;
        for &n in &self.dofs {
            out.push(x[at..at + n].to_vec());
            at += n;
        }
        out
    }
}
