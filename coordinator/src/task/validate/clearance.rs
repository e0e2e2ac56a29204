//! The validator's clearance check (`docs/safety.md`): every motion of the task —
//! each arm's own moves (approach, onto the grasp, retreat) and the object's path —
//! sampled as the rest of validation samples it, and swept between samples by
//! `coop_collision::sweep`, so no checked pair comes closer than its class's margin
//! anywhere along it, not only at the samples.

use coop_collision::plan::PlanConfig;
use coop_collision::sweep::{CellState, Sweep};
use coop_collision::{CellModel, Contacts, Limits};
use coop_protocol::task::{Phase, Refusal, TaskRequest};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::{PathLeg, Sample, Validator};

/// The cell's collision model and margins, as validation keeps them.
#[derive(Debug, Clone)]
pub(super) struct ClearanceCheck {
    pub model: CellModel,
    pub limits: Limits,
    /// How moves around what is in the way are searched.
    pub plan: PlanConfig,
}

/// Where some moves end: every arm's joints, and per arm the tool poses it passed
/// through on the way (none: straight).
pub(super) type MovesEnd = (Vec<Vec<f64>>, Vec<Vec<Isometry3<f64>>>);

/// One motion of the task, as checked: its samples in order.
pub(super) struct Motion {
    pub phase: Phase,
    pub waypoint: Option<u32>,
    /// The contacts it makes on purpose (`docs/safety.md`, the matrix's rules).
    pub contacts: Contacts,
    pub states: Vec<CellState>,
    /// How long it lasts, s, when validation knows (the object's legs).
    pub duration: Option<f64>,
}

impl Validator {
    /// Each arm's own moves from `seeds` onto its pre-grasp (planned around what is
    /// in the way when the straight move is not clear), then its grasp on the object
    /// at `pick`, sampled into `motions`; the arms' joints at the grasp, and per arm
    /// the tool poses the approach passes through.
    pub(super) fn moves_onto_grasp(
        &mut self,
        pick: &Isometry3<f64>,
        seeds: Vec<Vec<f64>>,
        motions: &mut Vec<Motion>,
    ) -> Result<MovesEnd, Refusal> {
        let grasps: Vec<_> = (0..seeds.len())
            .map(|i| pick * self.grasp_offsets[i])
            .collect();
        let back = Translation3::new(0.0, 0.0, -self.approach);
        let pres: Vec<_> = grasps.iter().map(|g| g * back).collect();
        let free = Contacts {
            gripping: false,
            resting: true,
        };
        let approach = self.arm_moves_around(&seeds, &pres, (Phase::Approach, *pick, free))?;
        let at_pre = approach
            .states
            .last()
            .expect("a move has a start")
            .q
            .clone();
        motions.push(Motion {
            phase: Phase::Approach,
            waypoint: None,
            contacts: free,
            states: approach.states,
            duration: None,
        });
        let onto = self.arm_moves(&at_pre, &grasps, Phase::Grasp, *pick)?;
        let at_grasp = onto.last().expect("a move has a start").q.clone();
        motions.push(Motion {
            phase: Phase::Grasp,
            waypoint: None,
            contacts: Contacts {
                gripping: true,
                resting: true,
            },
            states: onto,
            duration: None,
        });
        Ok((at_grasp, approach.via))
    }

    /// A leg of the object's path as the clearance check takes it: from the arms at
    /// `start` through its samples; the lift (`first`) and the lowering leave the
    /// object touching its support, and the lowering counts only down to the place
    /// pose (it searches `press` below for the support, but the object stops on it).
    pub(super) fn leg_motion(
        &self,
        request: &TaskRequest,
        (leg, first): (&PathLeg, bool),
        start: Vec<Vec<f64>>,
        points: &[Sample],
        duration: f64,
    ) -> Motion {
        let lowering = leg.phase == Phase::Place;
        let on_support = if lowering {
            request.lift / (request.lift + self.press)
        } else {
            1.0
        };
        let mut states = vec![CellState {
            q: start,
            object: Some(leg.from),
        }];
        states.extend(
            points
                .iter()
                .take_while(|p| p.s <= on_support + 1e-9)
                .map(|p| CellState {
                    q: p.q.clone(),
                    object: Some(p.pose),
                }),
        );
        Motion {
            phase: leg.phase,
            waypoint: leg.waypoint,
            contacts: Contacts {
                gripping: true,
                resting: first || lowering,
            },
            states,
            duration: Some(duration),
        }
    }

    /// The retreat after a place: each arm back by `approach` along its tool's z,
    /// from where it let go (the object on the place pose: the last state the
    /// lowering's motion kept, or `seeds`), planned around what is in the way when
    /// clearance is checked, and then sampled into `motions`. The arms' joints at
    /// its end (the next task's seeds) and per arm the tool poses it passes through.
    pub(super) fn retreat(
        &mut self,
        request: &TaskRequest,
        seeds: Vec<Vec<f64>>,
        motions: &mut Vec<Motion>,
    ) -> Result<MovesEnd, Refusal> {
        let from = match motions.last() {
            Some(m) if m.phase == Phase::Place => m.states.last().expect("a start").q.clone(),
            _ => seeds,
        };
        let back = Translation3::new(0.0, 0.0, -self.approach);
        let targets: Vec<_> = (0..from.len())
            .map(|i| self.arms[i].model().forward_kinematics(&from[i]) * back)
            .collect();
        if !self.checks_clearance() {
            let mut end = from;
            for (i, target) in targets.iter().enumerate() {
                end[i] = self.arm_at(i, target, &end[i], Phase::Release, None)?;
            }
            let none = vec![Vec::new(); end.len()];
            return Ok((end, none));
        }
        let last = request.carry.len() - 1;
        let placed = request.carry[last].to_isometry();
        let contacts = Contacts {
            gripping: true,
            resting: true,
        };
        let moved = self.arm_moves_around(&from, &targets, (Phase::Release, placed, contacts))?;
        let end = moved.states.last().expect("a move has a start").q.clone();
        motions.push(Motion {
            phase: Phase::Release,
            waypoint: None,
            contacts,
            states: moved.states,
            duration: None,
        });
        Ok((end, moved.via))
    }

    /// Checks clearance along every task's motions: `model`'s pairs keep `limits`'
    /// margins (a refusal `collision` otherwise); an approach or retreat whose
    /// straight move does not is planned around as `plan` says (`no_path` when that
    /// fails).
    pub fn set_clearance(&mut self, model: CellModel, limits: Limits, plan: PlanConfig) {
        self.clearance = Some(ClearanceCheck {
            model,
            limits,
            plan,
        });
    }

    /// Whether tasks are checked for clearance.
    pub(super) fn checks_clearance(&self) -> bool {
        self.clearance.is_some()
    }

    /// Each arm's own straight move from joints `from[i]` to tool pose `targets[i]`,
    /// all arms together (as the runner times them: each at the same fraction of its
    /// way), sampled every `sample_step` and 0.02 rad of the longest; each sample
    /// reachable, in range, not singular. The first state is `from`.
    pub(super) fn arm_moves(
        &mut self,
        from: &[Vec<f64>],
        targets: &[Isometry3<f64>],
        phase: Phase,
        object: Isometry3<f64>,
    ) -> Result<Vec<CellState>, Refusal> {
        let starts: Vec<Isometry3<f64>> = from
            .iter()
            .enumerate()
            .map(|(i, q)| self.arms[i].model().forward_kinematics(q))
            .collect();
        let mut n = 1usize;
        for (a, b) in starts.iter().zip(targets) {
            let d = (b.translation.vector - a.translation.vector).norm();
            let r = (b.rotation * a.rotation.inverse()).angle();
            n = n.max((d / self.limits.sample_step).max(r / 0.02).ceil() as usize);
        }
        let mut seeds = from.to_vec();
        let mut states = vec![CellState {
            q: seeds.clone(),
            object: Some(object),
        }];
        for k in 1..=n {
            let s = k as f64 / n as f64;
            for (i, seed) in seeds.iter_mut().enumerate() {
                let pose = between(&starts[i], &targets[i], s);
                *seed = self.arm_at(i, &pose, seed, phase, None)?;
            }
            states.push(CellState {
                q: seeds.clone(),
                object: Some(object),
            });
        }
        Ok(states)
    }

    /// Every motion swept: the first pair closer than its margin is the refusal.
    pub(super) fn check_clearance(&self, motions: &[Motion]) -> Result<(), Refusal> {
        let Some(c) = &self.clearance else {
            return Ok(());
        };
        let mut sweep = Sweep::new(&c.model, c.limits.margins, c.limits.tolerance);
        for m in motions {
            let n = m.states.len().saturating_sub(1).max(1) as f64;
            if let Some((k, hit)) = sweep.check_path(&m.states, m.contacts) {
                let s = (k as f64 + hit.at) / n;
                let bodies = c.model.bodies();
                let (a, b) = (&bodies[hit.closest.a].name, &bodies[hit.closest.b].name);
                let class = c
                    .model
                    .pair(hit.closest.a, hit.closest.b)
                    .map(|p| p.class)
                    .expect("a hit is one of the model's pairs");
                let when = match m.duration {
                    Some(t) => format!("{:.0} % of the way ({:.2} s in)", s * 100.0, s * t),
                    None => format!("{:.0} % of the way", s * 100.0),
                };
                let depth = how_close(hit.closest.distance);
                return Err(Refusal {
                    phase: Some(m.phase),
                    waypoint: m.waypoint,
                    arm: bodies[hit.closest.a].kind.arm().map(|i| i as u16),
                    ..Refusal::new(
                        "collision",
                        format!(
                            "`{a}` and `{b}` {depth} at {when}; the {} margin is {:.0} mm",
                            class.name(),
                            c.limits.margin(class) * 1e3
                        ),
                    )
                });
            }
        }
        Ok(())
    }
}

/// How close two bodies at signed distance `d` m come, as a refusal says it.
pub(super) fn how_close(d: f64) -> String {
    if d < 0.0 {
        format!("pass {:.1} mm into each other", -d * 1e3)
    } else {
        format!("come within {:.1} mm", d * 1e3)
    }
}

/// The pose a fraction `s` along the straight path from `a` to `b` (about a fixed
/// axis), as the runner's paths move.
fn between(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let p = a.translation.vector + (b.translation.vector - a.translation.vector) * s;
    let r = UnitQuaternion::from_scaled_axis((b.rotation * a.rotation.inverse()).scaled_axis() * s)
        * a.rotation;
    Isometry3::from_parts(Translation3::from(p), r)
}
