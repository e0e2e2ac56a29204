//! Calibrations as validation checks them (`docs/calibration.md`): the poses each
//! procedure visits are chosen here, from where the task starts, and every move
//! between them passes the checks any task's moves pass.
//! - `wrist`: the object not held; each named arm's last three joints turned to the
//!   orientations [`coop_calibration::wrist_poses`] chooses (refused when they would
//!   not separate the unknowns), every arm's own moves there and back sampled,
//!   reachable, in range, not singular, clear of everything.
//! - `bases`, `payload`: the object held; its poses about where it is held are
//!   checked as a carry through them and back (reachability, joint speeds, static
//!   torques, clearance).
//!
//! The cell chooses these poses, so it chooses them with room: every margin at
//! least [`ROOM`] beyond the distance at which the monitor stops the cell, and when
//! a set does not fit (a collision, a singularity, a joint limit) the same set
//! turned the other way about some axis, then scaled down ([`SCALES`]), is tried
//! before the task is refused.
//!
//! Part of `impl Validator`: `check_calibration`.

use coop_collision::Contacts;
use coop_protocol::calibration::{Calibrate, Procedure};
use coop_protocol::task::{Phase, Refusal, TaskRequest};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

use super::Validator;
use super::clearance::Motion;
use crate::task::validated::Validated;

/// How far beyond the monitor's stop distance a calibration's moves keep every pair,
/// m (tracking and the object's estimate move a few tenths of a millimetre).
pub const ROOM: f64 = 0.003;

/// The scales of a procedure's poses tried in turn, largest first.
pub const SCALES: [f64; 3] = [1.0, 0.7, 0.5];

/// The turns' signs tried at each scale, per axis (the object's x, y, z; a wrist's
/// first two joints): where one way is in the way, the other may not be.
const SIGNS: [[f64; 3]; 8] = [
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [1.0, -1.0, -1.0],
    [-1.0, 1.0, 1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [-1.0, -1.0, -1.0],
];

/// Refusals a smaller set of poses, or one turned the other way, may avoid.
const GEOMETRIC: [&str; 5] = [
    "collision",
    "singular",
    "joint_limits",
    "unreachable",
    "calibration_poses",
];

/// How far a bases calibration lifts the object above where it is held before it
/// turns it, m (its corners clear of the support as it turns).
pub const BASES_LIFT: f64 = 0.10;

/// The object poses a bases calibration visits about `held`: twelve, lifted
/// [`BASES_LIFT`], moved up to 3 cm and turned up to 0.15 rad about each axis, one
/// way (`signs`), so that the closed chain sees every direction of both unknown
/// transforms; the moves and turns times `scale`.
pub fn bases_stops(held: &Isometry3<f64>, scale: f64, signs: [f64; 3]) -> Vec<Isometry3<f64>> {
    (0..12)
        .map(|k| {
            let t = k as f64 / 12.0 * std::f64::consts::TAU;
            let shift = Vector3::new(0.03 * t.sin(), 0.02 * (2.0 * t).cos(), 0.015 * t.cos())
                * scale
                + Vector3::new(0.0, 0.0, BASES_LIFT);
            // Each turn from 0 to its amplitude, out of step with the others.
            let one_way = Vector3::new(
                0.15 * (1.0 + (t + 0.5).sin()) / 2.0,
                0.12 * (1.0 + (2.0 * t).sin()) / 2.0,
                0.15 * (1.0 + t.cos()) / 2.0,
            );
            let turn = one_way.component_mul(&Vector3::from(signs)) * scale;
            Isometry3::from_parts(
                Translation3::from(held.translation.vector + shift),
                UnitQuaternion::from_scaled_axis(turn) * held.rotation,
            )
        })
        .collect()
}

/// The object poses of a payload calibration's excitation about `held`: turned
/// 0.08 rad about x, then about y, then about z while back about x, then back
/// (`signs`: which way about each axis), moved a few millimetres at each. A closed
/// loop of three legs would turn about two independent axes only (its turns sum
/// to none); four rest-to-rest legs reach all three, so that every inertia is
/// excited; the changing attitude separates the centre of mass. About 3 s of
/// motion at the default limits. The moves and turns times `scale`.
pub fn payload_stops(held: &Isometry3<f64>, scale: f64, signs: [f64; 3]) -> Vec<Isometry3<f64>> {
    let sign = Vector3::from(signs);
    let at = |shift: Vector3<f64>, turn: Vector3<f64>| {
        Isometry3::from_parts(
            Translation3::from(held.translation.vector + shift * scale),
            UnitQuaternion::from_scaled_axis(turn.component_mul(&sign) * scale) * held.rotation,
        )
    };
    vec![
        at(
            Vector3::new(0.008, 0.0, 0.008),
            Vector3::new(0.08, 0.0, 0.0),
        ),
        at(
            Vector3::new(0.0, 0.008, 0.008),
            Vector3::new(0.08, 0.08, 0.0),
        ),
        at(Vector3::new(0.008, 0.0, 0.0), Vector3::new(0.0, 0.08, 0.08)),
    ]
}

impl Validator {
    /// A calibration task from where it starts (`pick`, every arm at `q`, the
    /// object `holding` or not): the poses it visits, each move checked.
    pub(super) fn check_calibration(
        &mut self,
        request: TaskRequest,
        calibrate: &Calibrate,
        (pick, q, holding, world): (Isometry3<f64>, Vec<Vec<f64>>, bool, u64),
    ) -> Result<Validated, Refusal> {
        let procedure = calibrate.procedure;
        let needs_hold = procedure != Procedure::Wrist;
        if needs_hold != holding {
            let why = if holding {
                "a wrist calibration weighs the tools alone: put the object down first".to_string()
            } else {
                format!(
                    "a `{}` calibration moves the object held: grasp it first (a task with place = false)",
                    procedure.name()
                )
            };
            let check = if holding { "holding" } else { "not_holding" };
            return Err(Refusal {
                phase: Some(Phase::Calibrate),
                ..Refusal::new(check, why)
            });
        }
        // Room beyond the monitor's stop distance, for these checks only.
        let scenario = self.clearance.clone();
        if let Some(c) = self.clearance.as_mut() {
            let least = c.limits.stop_distance + ROOM;
            c.limits.margins = c.limits.margins.map(|m| m.max(least));
        }
        let k = self.arms.len();
        // The wrist: each arm turns its own way (the refusal names the arm in the
        // way); the object: one way for the whole cell.
        let mut ways = vec![0usize; k];
        let mut last = None;
        'scales: for scale in SCALES {
            ways.iter_mut().for_each(|w| *w = 0);
            for _ in 0..SIGNS.len() * k {
                let start = (pick, q.clone(), world);
                let checked = match procedure {
                    Procedure::Wrist => {
                        let gains: Vec<[f64; 3]> = ways
                            .iter()
                            .map(|&w| [SIGNS[w][0] * scale, SIGNS[w][1] * scale, scale])
                            .collect();
                        self.check_wrist(request.clone(), calibrate, start, &gains)
                    }
                    Procedure::Bases => {
                        let stops = bases_stops(&pick, scale, SIGNS[ways[0]]);
                        self.check_object_stops(request.clone(), stops, start)
                    }
                    Procedure::Payload => {
                        let stops = payload_stops(&pick, scale, SIGNS[ways[0]]);
                        self.check_object_stops(request.clone(), stops, start)
                    }
                };
                match checked {
                    Err(r) if GEOMETRIC.contains(&r.check.as_str()) => {
                        // The wrist's ways are four (its first two joints' signs).
                        let (arm, ways_of) = match procedure {
                            Procedure::Wrist => (r.arm.map_or(0, usize::from).min(k - 1), 4),
                            _ => (0, SIGNS.len()),
                        };
                        last = Some((r, scale));
                        ways[arm] += 1;
                        if ways[arm] == ways_of {
                            continue 'scales;
                        }
                    }
                    done => {
                        self.clearance = scenario;
                        return done;
                    }
                }
            }
        }
        self.clearance = scenario;
        let (r, scale) = last.expect("a scale was tried");
        Err(Refusal {
            detail: format!(
                "{} (the poses tried turned either way and down to {:.0} % of their size)",
                r.detail,
                scale * 100.0
            ),
            ..r
        })
    }

    /// The object through `stops` and back to `pick`, checked as a carry is.
    fn check_object_stops(
        &mut self,
        request: TaskRequest,
        stops: Vec<Isometry3<f64>>,
        (pick, q, world): (Isometry3<f64>, Vec<Vec<f64>>, u64),
    ) -> Result<Validated, Refusal> {
        let mut carry: Vec<_> = stops
            .iter()
            .map(coop_protocol::Pose::from_isometry)
            .collect();
        carry.push(coop_protocol::Pose::from_isometry(&pick));
        let as_carry = TaskRequest {
            carry,
            place: false,
            lift: 0.0,
            phases: Vec::new(),
            calibrate: None,
            ..request.clone()
        };
        let checked = self
            .check_from(as_carry, pick, q, true, world)
            .map_err(|r| Refusal {
                phase: Some(Phase::Calibrate),
                ..r
            })?;
        Ok(Validated {
            request,
            stops: stops.into_iter().map(|s| vec![s]).collect(),
            ..checked
        })
    }

    /// How much slower than the arms' limits time it (the runner's `slowest`) a leg
    /// of a wrist calibration from tool poses `from` to `to` must run so that no
    /// joint exceeds its speed fraction along its sampled `states`: the rates are
    /// the guard's (the minimum-norm q̇ = J⁺ v of the leg's direction at each
    /// sample, `arm_dynamics::min_norm_joint_rates`), and a minimum-jerk leg of
    /// duration T moves at most 15/8 of its mean rate.
    fn wrist_leg_slowdown(
        &mut self,
        from: &[Isometry3<f64>],
        to: &[Isometry3<f64>],
        states: &[coop_collision::sweep::CellState],
    ) -> Result<f64, Refusal> {
        let timed = crate::task::plan::slowest_leg(from, to, &self.arm_limits);
        let frac = self.limits.joint_speed_fraction;
        let mut need = 0.0_f64;
        for state in states {
            for (i, q) in state.q.iter().enumerate() {
                let (a, b) = (&from[i], &to[i]);
                // The leg's direction per unit of its path (a straight move about a
                // fixed axis, as the runner's paths move).
                let v = b.translation.vector - a.translation.vector;
                let w = (b.rotation * a.rotation.inverse()).scaled_axis();
                let dir = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
                let arm = &mut self.arms[i];
                arm.update(q, &vec![0.0; q.len()])
                    .map_err(|e| Refusal::new("unreachable", e.to_string()))?;
                let j = arm.jacobian();
                let rates = &mut self.rates[..q.len()];
                if arm_dynamics::min_norm_joint_rates(q.len(), |r, c| j[(r, c)], &dir, rates)
                    .is_none()
                {
                    return Err(Refusal {
                        phase: Some(Phase::Calibrate),
                        arm: Some(i as u16),
                        ..Refusal::new("singular", "the arm's Jacobian is singular")
                    });
                }
                for (k, rate) in rates.iter().enumerate() {
                    let limit = self.arms[i].model().joints[k].limits.velocity;
                    need = need.max(rate.abs() * 1.875 / (frac * limit));
                }
            }
        }
        Ok((need / timed.max(1e-9)).max(1.0))
    }

    /// Each named arm's wrist through its poses and back, every arm's moves sampled
    /// and swept for clearance (the object where it lies, the tools open).
    fn check_wrist(
        &mut self,
        request: TaskRequest,
        calibrate: &Calibrate,
        (pick, q, world): (Isometry3<f64>, Vec<Vec<f64>>, u64),
        gains: &[[f64; 3]],
    ) -> Result<Validated, Refusal> {
        let k = self.arms.len();
        let arms = calibrate.wrist_arms(k);
        let mut joints: Vec<Vec<Vec<f64>>> = vec![Vec::new(); k];
        for &i in &arms {
            joints[i] =
                coop_calibration::wrist_poses(&mut self.arms[i], &q[i], &self.gravity, gains[i])
                    .map_err(|e| Refusal {
                        phase: Some(Phase::Calibrate),
                        arm: Some(i as u16),
                        ..Refusal::new("calibration_poses", e.to_string())
                    })?;
        }
        let home: Vec<Isometry3<f64>> = (0..k)
            .map(|i| self.arms[i].model().forward_kinematics(&q[i]))
            .collect();
        let count = joints.iter().map(Vec::len).max().unwrap_or(0);
        let mut stops: Vec<Vec<Isometry3<f64>>> = (0..count)
            .map(|s| {
                (0..k)
                    .map(|i| match joints[i].get(s) {
                        Some(p) => self.arms[i].model().forward_kinematics(p),
                        None => home[i],
                    })
                    .collect()
            })
            .collect();
        let free = Contacts {
            gripping: false,
            resting: true,
        };
        let mut seeds = q;
        let mut motions = Vec::new();
        let mut slowdown = Vec::with_capacity(stops.len() + 1);
        stops.push(home);
        for (s, targets) in stops.iter().enumerate() {
            let from: Vec<Isometry3<f64>> = (0..k)
                .map(|i| self.arms[i].model().forward_kinematics(&seeds[i]))
                .collect();
            let states = self
                .arm_moves(&seeds, targets, Phase::Calibrate, pick)
                .map_err(|r| Refusal {
                    waypoint: Some(s as u32),
                    ..r
                })?;
            slowdown.push(self.wrist_leg_slowdown(&from, targets, &states)?);
            seeds = states.last().expect("a move has a start").q.clone();
            motions.push(Motion {
                phase: Phase::Calibrate,
                waypoint: Some(s as u32),
                contacts: free,
                states,
                duration: None,
            });
        }
        self.check_clearance(&motions)?;
        stops.pop();
        let none = vec![Vec::new(); k];
        Ok(Validated {
            request,
            pick,
            holding: false,
            slowdown,
            end_q: seeds,
            approach_via: none.clone(),
            retreat_via: none,
            world,
            stops,
        })
    }
}
