//! The checks a task passes before it is accepted: the phases it names exist and are
//! in order, its limits are within the cell's, every waypoint is reachable, and along
//! the whole path — pre-grasp, grasp, lift, every carry leg, down below the place
//! pose, sampled every 5 mm and 0.02 rad — every arm has an inverse-kinematics
//! solution continuous with the last, inside its joint limits, away from singular
//! configurations (manipulability √det(J Jᵀ) above a stated bound), with the joint
//! speeds the path asks (q̇ = J⁺ v, `arm_dynamics::min_norm_joint_rates`) within a
//! stated fraction of each joint's limit — a leg timed by the limits is slowed until
//! they are, a leg the task times is refused if they are not —, and the static
//! torques of holding the payload and the squeeze within a stated fraction of each
//! joint's effort. The result says where the task starts (so that the runner can
//! tell when the tasks ahead left the object elsewhere), how each leg is timed, and
//! where the arms end. Pure computation on the arm models: a shell runs it off the
//! control loop's thread and hands the result to the core.

mod clearance;
mod detour;
pub mod survey;

use super::support::{self, SupportTop};
use arm_dynamics::{
    ArmDynamics, ArmModel, IkError, inverse_kinematics, min_jerk, min_norm_joint_rates,
};
use coop_protocol::task::{MotionLimits, Phase, Refusal, TaskRequest};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::law::cooperative_state::rotate6;
use crate::law::grasp::Grasp;
use crate::task::config::CellLimits;
use crate::task::plan::{leg_duration, limits_duration, up};
use crate::task::validated::{Validated, ValidationInput};

/// The checker of one cell (its arms, grasps, object, gravity and limits).
#[derive(Debug, Clone)]
pub struct Validator {
    arms: Vec<ArmDynamics>,
    grasp_offsets: Vec<Isometry3<f64>>,
    grasp: Grasp,
    object_mass: f64,
    gravity: Vector3<f64>,
    approach: f64,
    limits: CellLimits,
    /// The cell's squeeze, for tasks that name none.
    default_squeeze: Vec<Vector6<f64>>,
    /// The lowering: how far below the place pose it searches, and how much slower
    /// than the carry it moves (the runner's `press`, `place_slowdown`).
    press: f64,
    place_slowdown: f64,
    /// The supports a placed object must rest on, their names, and the object's box
    /// (none: place poses are not checked against supports).
    supports: Option<Supports>,
    /// Scratch: one arm's joint rates.
    rates: Vec<f64>,
    /// The cell's collision model and margins (none: clearance is not checked).
    clearance: Option<clearance::ClearanceCheck>,
    /// Each arm's own moves' limits (the runner's `arm_limits`), which time a
    /// calibration's per-arm legs.
    arm_limits: MotionLimits,
}

/// The cell's supports as validation knows them.
#[derive(Debug, Clone)]
struct Supports {
    tops: Vec<SupportTop>,
    names: Vec<String>,
    size: Vector3<f64>,
}

/// The phases a full task runs, in order.
const PHASES: [Phase; 5] = [
    Phase::Approach,
    Phase::Grasp,
    Phase::Carry,
    Phase::Place,
    Phase::Release,
];

/// One leg of the object's path: straight from `from` to `to` about a fixed axis,
/// rest-to-rest.
struct PathLeg {
    from: Isometry3<f64>,
    to: Isometry3<f64>,
    phase: Phase,
    waypoint: Option<u32>,
    /// The task's duration for it (`times`), s.
    given: Option<f64>,
    limits: MotionLimits,
    /// Its squeeze is the one after every change (the lowering).
    after_carry: bool,
}

impl PathLeg {
    fn distance(&self) -> f64 {
        (self.to.translation.vector - self.from.translation.vector).norm()
    }
    fn rotation(&self) -> Vector3<f64> {
        (self.to.rotation * self.from.rotation.inverse()).scaled_axis()
    }
    /// The object's pose at path parameter `s` ∈ [0, 1] (as `Trajectory` moves it).
    fn at(&self, s: f64) -> Isometry3<f64> {
        let p = self.from.translation.vector
            + (self.to.translation.vector - self.from.translation.vector) * s;
        let r = UnitQuaternion::from_scaled_axis(self.rotation() * s) * self.from.rotation;
        Isometry3::from_parts(Translation3::from(p), r)
    }
}

/// One checked point of a leg: the object there, its path parameter, each arm's
/// joints.
struct Sample {
    pose: Isometry3<f64>,
    s: f64,
    q: Vec<Vec<f64>>,
}

/// The time along a rest-to-rest minimum-jerk leg of `duration` at which it has gone
/// the fraction `s` of its way.
fn time_at(s: f64, duration: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if min_jerk(mid, 1.0).0 < s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * duration
}

impl Validator {
    /// The validator of arms `models` grasping at `grasp_offsets` a payload of
    /// `object_mass` under `gravity`; `approach` and the default squeeze (per pair,
    /// object frame) as the runner's.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        models: Vec<ArmModel>,
        grasp_offsets: Vec<Isometry3<f64>>,
        grasp: Grasp,
        object_mass: f64,
        gravity: Vector3<f64>,
        approach: f64,
        limits: CellLimits,
        default_squeeze: Vec<Vector6<f64>>,
    ) -> Self {
        let dof = models.iter().map(ArmModel::dof).max().unwrap_or(0);
        let arms = models
            .into_iter()
            .map(|m| {
                let mut d = ArmDynamics::new(m);
                d.set_gravity(gravity);
                d
            })
            .collect();
        let defaults = crate::task::config::TaskConfig::new(Vec::new());
        Self {
            arms,
            grasp_offsets,
            grasp,
            object_mass,
            gravity,
            approach,
            limits,
            default_squeeze,
            press: defaults.press,
            place_slowdown: defaults.place_slowdown,
            supports: None,
            rates: vec![0.0; dof],
            clearance: None,
            arm_limits: defaults.arm_limits,
        }
    }

    /// Each arm's own moves' limits, as the runner's `arm_limits`.
    pub fn set_arm_limits(&mut self, limits: MotionLimits) {
        self.arm_limits = limits;
    }

    /// The lowering as the runner plans it: down to `press` m below the place pose,
    /// `place_slowdown` times slower than the carry.
    pub fn set_lowering(&mut self, press: f64, place_slowdown: f64) {
        self.press = press;
        self.place_slowdown = place_slowdown;
    }

    /// The supports (`(name, top)`) a placing task must put the object on, a box of
    /// edges `size`: a place pose whose bottom corners do not all lie on a support
    /// (within the lowering's `press`) is refused `no_support`.
    pub fn set_supports(&mut self, supports: Vec<(String, SupportTop)>, size: Vector3<f64>) {
        let (names, tops) = supports.into_iter().unzip();
        self.supports = Some(Supports { tops, names, size });
    }

    /// The cell's limits.
    pub fn limits(&self) -> &CellLimits {
        &self.limits
    }

    /// Checks `request` from `input` (where it picks, the arms' joints where it
    /// starts, whether it starts holding). The first failed check is the refusal:
    /// the request's form, its phases, its limits, its times; every waypoint's
    /// reachability; then along the path in order, at each point and for each arm,
    /// reachable, inside the joint limits, away from singularities, the joint speeds;
    /// then the static torques along it.
    pub fn check(
        &mut self,
        request: TaskRequest,
        input: ValidationInput,
    ) -> Result<Validated, Refusal> {
        // The payload the cell measured stands for this check only.
        let believed = self.object_mass;
        if let Some(mass) = input.payload {
            self.object_mass = mass;
        }
        let checked = self.check_in_world(request, input);
        self.object_mass = believed;
        checked
    }

    /// [`Self::check`] with the payload's mass as the validator has it now.
    fn check_in_world(
        &mut self,
        request: TaskRequest,
        input: ValidationInput,
    ) -> Result<Validated, Refusal> {
        let ValidationInput {
            pick,
            q,
            holding,
            obstacles,
            world,
            payload: _,
        } = input;
        if obstacles.is_empty() || self.clearance.is_none() {
            return self.check_from(request, pick, q, holding, world);
        }
        // The obstacles declared at run time join the model for this check only.
        let scenario = self.clearance.clone();
        if let Some(c) = self.clearance.as_mut() {
            for o in &obstacles {
                if let Err(e) = c
                    .model
                    .add_obstacle(&o.name, o.pose.to_isometry(), o.solid())
                {
                    self.clearance = scenario;
                    return Err(Refusal::new("malformed", e.to_string()));
                }
            }
        }
        let checked = self.check_from(request, pick, q, holding, world);
        self.clearance = scenario;
        checked
    }

    /// [`Self::check`] with the model as it is now.
    fn check_from(
        &mut self,
        request: TaskRequest,
        pick: Isometry3<f64>,
        q: Vec<Vec<f64>>,
        holding: bool,
        world: u64,
    ) -> Result<Validated, Refusal> {
        let pairs = self.arms.len() - 1;
        request
            .validate(pairs)
            .map_err(|e| Refusal::new("malformed", e.to_string()))?;
        if let Some(c) = request.calibrate.clone() {
            return self.check_calibration(request, &c, (pick, q, holding, world));
        }
        self.phases(&request)?;
        self.speeds(&request)?;
        self.times(&request, &pick)?;
        let legs = self.legs(&request, &pick);
        self.waypoints_reachable(&legs, &q)?;
        self.place_on_support(&request)?;
        let mut seeds = q;
        let mut motions = Vec::new();
        let swept = self.checks_clearance();
        let none = vec![Vec::new(); seeds.len()];
        let (mut approach_via, mut retreat_via) = (none.clone(), none);
        if swept && !holding {
            // Each arm's own moves, sampled for the clearance check (and planned
            // around what is in the way).
            (seeds, approach_via) = self.moves_onto_grasp(&pick, seeds, &mut motions)?;
        }
        // Each arm's own moves: onto its pre-grasp and grasp poses.
        for (i, seed) in seeds.iter_mut().enumerate().filter(|_| !holding && !swept) {
            let grasp = pick * self.grasp_offsets[i];
            let pre = grasp * Translation3::new(0.0, 0.0, -self.approach);
            for (pose, phase) in [(pre, Phase::Approach), (grasp, Phase::Grasp)] {
                *seed = self.arm_at(i, &pose, seed, phase, None)?;
            }
        }
        // Where the path starts: the grasp (already solved), or the held object.
        for (i, seed) in seeds.iter_mut().enumerate().filter(|_| holding) {
            *seed = self.arm_at(i, &(pick * self.grasp_offsets[i]), seed, Phase::Carry, None)?;
        }
        // The object's path, every arm along it: reachable, singular, joint speeds.
        let mut samples = Vec::with_capacity(legs.len());
        let mut slowdown = Vec::with_capacity(legs.len());
        let mut durations = Vec::with_capacity(legs.len());
        for (n, leg) in legs.iter().enumerate() {
            let start = seeds.clone();
            let (points, duration, factor) = self.walk(leg, &mut seeds)?;
            if swept {
                motions.push(self.leg_motion(&request, (leg, n == 0), start, &points, duration));
            }
            samples.push(points);
            durations.push(duration);
            slowdown.push(factor);
        }
        if request.place {
            (seeds, retreat_via) = self.retreat(&request, seeds, &mut motions)?;
        }
        self.check_clearance(&motions)?;
        // The static torques along it, with the squeeze in effect at each point.
        let mut t0 = 0.0;
        for ((leg, points), duration) in legs.iter().zip(&samples).zip(&durations) {
            for p in points {
                let t = if leg.after_carry {
                    f64::INFINITY
                } else {
                    t0 + time_at(p.s, *duration)
                };
                for (i, q) in p.q.iter().enumerate() {
                    self.static_torques(i, q, &request, &p.pose, t, leg)?;
                }
            }
            t0 += duration;
        }
        Ok(Validated {
            request,
            pick,
            holding,
            slowdown,
            end_q: seeds,
            approach_via,
            retreat_via,
            world,
            stops: Vec::new(),
        })
    }

    /// A task that places puts the object on a support: its place pose rests there
    /// (the lowering searches `press` below it, so within that depth).
    fn place_on_support(&self, request: &TaskRequest) -> Result<(), Refusal> {
        let (Some(s), true) = (&self.supports, request.place) else {
            return Ok(());
        };
        let last = request.carry.len() - 1;
        let place = request.carry[last].to_isometry();
        support::rests_on(&place, &s.size, &s.tops, self.press).map_err(|e| {
            let name = |i: usize| format!("`{}`", s.names[i]);
            Refusal {
                phase: Some(Phase::Place),
                waypoint: Some(last as u32),
                ..Refusal::new(
                    "no_support",
                    format!(
                        "the place pose does not put the object on a support: {}",
                        e.describe(&name, &s.tops)
                    ),
                )
            }
        })
    }

    /// `phases`, when given, must name known phases in order.
    fn phases(&self, request: &TaskRequest) -> Result<(), Refusal> {
        let mut next = 0;
        for name in &request.phases {
            let Some(k) = PHASES.iter().position(|p| p.name() == name) else {
                return Err(Refusal::new(
                    "unknown_phase",
                    format!("`{name}` is not a phase (approach, grasp, carry, place, release)"),
                ));
            };
            if k < next {
                return Err(Refusal::new(
                    "phase_order",
                    format!("`{name}` comes after `{}`", PHASES[next - 1].name()),
                ));
            }
            next = k + 1;
        }
        let names: Vec<_> = request.phases.iter().map(String::as_str).collect();
        let full = ["approach", "grasp", "carry", "place", "release"];
        let holding = &full[..3];
        if !(names.is_empty() || names == full || names == holding) {
            return Err(Refusal::new(
                "unsupported_phases",
                format!("runs all five phases, or approach, grasp, carry; not {names:?}"),
            ));
        }
        if names == holding && request.place {
            return Err(Refusal::new(
                "unsupported_phases",
                "approach, grasp, carry ends holding the object: `place` must be false",
            ));
        }
        Ok(())
    }

    /// The request's limits within the cell's.
    fn speeds(&self, request: &TaskRequest) -> Result<(), Refusal> {
        let (r, c) = (&request.limits, &self.limits);
        for (name, asked, max, unit) in [
            ("speed", r.speed, c.speed, "m/s"),
            ("acceleration", r.acceleration, c.acceleration, "m/s²"),
            ("angular_speed", r.angular_speed, c.angular_speed, "rad/s"),
            (
                "angular_acceleration",
                r.angular_acceleration,
                c.angular_acceleration,
                "rad/s²",
            ),
        ] {
            if asked > max {
                return Err(Refusal {
                    phase: Some(Phase::Carry),
                    ..Refusal::new(
                        "too_fast",
                        format!("limits.{name} {asked} {unit} exceeds the cell's {max} {unit}"),
                    )
                });
            }
        }
        Ok(())
    }

    /// Given times: increasing, and every timed leg within the task's limits.
    fn times(&self, request: &TaskRequest, pick: &Isometry3<f64>) -> Result<(), Refusal> {
        let t = &request.times;
        if t.is_empty() {
            return Ok(());
        }
        let up = |p: &Isometry3<f64>| Translation3::new(0.0, 0.0, request.lift) * p;
        let mut from = up(pick);
        let mut t0 = 0.0;
        for (k, (p, &tk)) in request.carry.iter().zip(t).enumerate() {
            let at = |check: &str, detail: String| Refusal {
                phase: Some(Phase::Carry),
                waypoint: Some(k as u32),
                ..Refusal::new(check, detail)
            };
            if tk <= t0 {
                return Err(at(
                    "malformed",
                    format!("times[{k}] = {tk} s is not after {t0} s"),
                ));
            }
            let to = up(&p.to_isometry());
            let d = (to.translation.vector - from.translation.vector).norm();
            let a = (to.rotation * from.rotation.inverse()).angle();
            let need = limits_duration(d, a, &request.limits);
            if tk - t0 < need - 1e-9 {
                return Err(at(
                    "too_fast",
                    format!(
                        "reaching waypoint {k} {:.3} s after the last needs {need:.3} s within the limits",
                        tk - t0
                    ),
                ));
            }
            from = to;
            t0 = tk;
        }
        Ok(())
    }

    /// The object's path as the runner drives it: up by the lift, through the carry
    /// poses lifted (at the task's times, when given), and for a task that places, down
    /// from above the place pose to `press` below it at the lowering's limits.
    fn legs(&self, request: &TaskRequest, pick: &Isometry3<f64>) -> Vec<PathLeg> {
        let mut from = *pick;
        let mut legs = Vec::with_capacity(request.carry.len() + 2);
        let mut push = |to: Isometry3<f64>, phase, waypoint, given, limits, after_carry| {
            legs.push(PathLeg {
                from,
                to,
                phase,
                waypoint,
                given,
                limits,
                after_carry,
            });
            from = to;
        };
        push(
            up(pick, request.lift),
            Phase::Carry,
            None,
            None,
            request.limits,
            false,
        );
        let timed = request.times.len() == request.carry.len();
        for (w, p) in request.carry.iter().enumerate() {
            let given =
                timed.then(|| request.times[w] - if w > 0 { request.times[w - 1] } else { 0.0 });
            let to = up(&p.to_isometry(), request.lift);
            push(
                to,
                Phase::Carry,
                Some(w as u32),
                given,
                request.limits,
                false,
            );
        }
        if request.place {
            let last = request.carry.len() - 1;
            let to = up(&request.carry[last].to_isometry(), -self.press);
            let slow = MotionLimits {
                speed: request.limits.speed / self.place_slowdown,
                acceleration: request.limits.acceleration / self.place_slowdown,
                ..request.limits
            };
            push(to, Phase::Place, Some(last as u32), None, slow, true);
        }
        legs
    }

    /// Every carry pose and the lowering's end, before the path: reachable by every
    /// arm (the inverse kinematics from the last waypoint's solution converges), so a
    /// target out of reach is `unreachable` at its waypoint, not the first singular
    /// point on the way there. Joint ranges are the path's check.
    fn waypoints_reachable(&mut self, legs: &[PathLeg], q: &[Vec<f64>]) -> Result<(), Refusal> {
        let mut seeds = q.to_vec();
        for leg in legs.iter().filter(|l| l.waypoint.is_some()) {
            for (i, seed) in seeds.iter_mut().enumerate() {
                let tool = leg.to * self.grasp_offsets[i];
                match inverse_kinematics(&mut self.arms[i], &tool, seed) {
                    Ok(q) => *seed = q,
                    Err(IkError::OutOfRange { .. }) => {}
                    Err(e) => {
                        let p = tool.translation.vector;
                        return Err(Refusal {
                            phase: Some(leg.phase),
                            waypoint: leg.waypoint,
                            arm: Some(i as u16),
                            ..Refusal::new(
                                "unreachable",
                                format!(
                                    "no joint solution puts the tool at ({:.3}, {:.3}, {:.3}): {e}",
                                    p.x, p.y, p.z
                                ),
                            )
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Walks `leg` every `sample_step` and 0.02 rad from `seeds` (each arm's joints
    /// at its start; left at its end): each point reachable, in range, not singular,
    /// and the joint speeds. Returns the points, the leg's duration and its slowdown
    /// (duration over its limits' timing).
    ///
    /// At path parameter s the tool of arm i moves along v = [Δp + θ × Rr_i; θ] per
    /// unit of s, so its joints along q' = J⁺ v; on a minimum-jerk leg of duration T,
    /// ṡ ≤ 15/(8T), so a joint's speed is at most |q'| · 15/(8T) — bounded by its
    /// largest |q'| over the leg, which fixes the shortest T the joints allow.
    fn walk(
        &mut self,
        leg: &PathLeg,
        seeds: &mut [Vec<f64>],
    ) -> Result<(Vec<Sample>, f64, f64), Refusal> {
        let d = leg.distance();
        let rot = leg.rotation();
        let angle = rot.norm();
        if d < 1e-9 && angle < 1e-9 {
            return Ok((Vec::new(), 0.0, 1.0));
        }
        let dp = leg.to.translation.vector - leg.from.translation.vector;
        let n = ((d / self.limits.sample_step).max(angle / 0.02).ceil() as usize).max(1);
        let frac = self.limits.joint_speed_fraction;
        // The shortest duration the joints allow, and which joint sets it.
        let mut need = 0.0_f64;
        let mut worst = (0usize, 0usize, 0.0_f64, 0.0_f64);
        let mut points = Vec::with_capacity(n);
        for k in 0..=n {
            let s = k as f64 / n as f64;
            let pose = leg.at(s);
            let mut qs = Vec::with_capacity(seeds.len());
            for (i, seed) in seeds.iter_mut().enumerate() {
                let q = if k == 0 {
                    let zeros = vec![0.0; seed.len()];
                    self.arms[i]
                        .update(seed, &zeros)
                        .map_err(|e| Refusal::new("unreachable", e.to_string()))?;
                    seed.clone()
                } else {
                    let tool = pose * self.grasp_offsets[i];
                    self.arm_at(i, &tool, seed, leg.phase, leg.waypoint)?
                };
                let arm = pose.rotation * self.grasp_offsets[i].translation.vector;
                let v = dp + rot.cross(&arm);
                let dir = Vector6::new(v.x, v.y, v.z, rot.x, rot.y, rot.z);
                let dof = q.len();
                let j = self.arms[i].jacobian();
                let rates = &mut self.rates[..dof];
                if min_norm_joint_rates(dof, |r, c| j[(r, c)], &dir, rates).is_none() {
                    return Err(self.at(
                        leg,
                        i,
                        "singular",
                        "the arm's Jacobian is singular".into(),
                    ));
                }
                for (jk, rate) in rates.iter().enumerate() {
                    let limit = self.arms[i].model().joints[jk].limits.velocity;
                    let t = rate.abs() * 1.875 / (frac * limit);
                    if t > need {
                        need = t;
                        worst = (i, jk, rate.abs(), limit);
                    }
                }
                if k > 0 {
                    *seed = q.clone();
                }
                qs.push(q);
            }
            if k > 0 {
                points.push(Sample { pose, s, q: qs });
            }
        }
        let timed = leg_duration(d, angle, &leg.limits);
        self.timed(leg, points, (timed, need), worst)
    }

    /// The leg's duration: its given one if the joints allow it (`need`, set by
    /// `worst`: arm, joint, rate, limit), else the limits' (`timed`) or the joints'
    /// if longer, with the slowdown that is.
    fn timed(
        &self,
        leg: &PathLeg,
        points: Vec<Sample>,
        (timed, need): (f64, f64),
        worst: (usize, usize, f64, f64),
    ) -> Result<(Vec<Sample>, f64, f64), Refusal> {
        let frac = self.limits.joint_speed_fraction;
        match leg.given {
            Some(given) if need > given + 1e-9 => {
                let (i, jk, rate, limit) = worst;
                Err(self.at(
                    leg,
                    i,
                    "too_fast",
                    format!(
                        "joint {jk} would turn at {:.2} rad/s, above {:.2} ({:.0} % of its {limit:.2}); the leg needs {need:.3} s, not {given:.3}",
                        rate * 1.875 / given,
                        frac * limit,
                        frac * 100.0
                    ),
                ))
            }
            Some(given) => Ok((points, given, 1.0)),
            None => {
                let t = timed.max(need);
                Ok((points, t, t / timed))
            }
        }
    }

    /// A refusal of `check` at `leg` for arm `i`.
    fn at(&self, leg: &PathLeg, i: usize, check: &str, detail: String) -> Refusal {
        Refusal {
            phase: Some(leg.phase),
            waypoint: leg.waypoint,
            arm: Some(i as u16),
            ..Refusal::new(check, detail)
        }
    }

    /// Arm `i`'s joints with its tool at `pose`, from `seed`: reachable, inside its
    /// limits, away from singularities (the arm's model is left at them).
    fn arm_at(
        &mut self,
        i: usize,
        pose: &Isometry3<f64>,
        seed: &[f64],
        phase: Phase,
        waypoint: Option<u32>,
    ) -> Result<Vec<f64>, Refusal> {
        let at = |check: &str, detail: String| Refusal {
            phase: Some(phase),
            waypoint,
            arm: Some(i as u16),
            ..Refusal::new(check, detail)
        };
        let p = pose.translation.vector;
        let where_ = format!("({:.3}, {:.3}, {:.3})", p.x, p.y, p.z);
        let q = inverse_kinematics(&mut self.arms[i], pose, seed).map_err(|e| match e {
            IkError::OutOfRange {
                joint,
                value,
                lower,
                upper,
            } => at(
                "joint_limits",
                format!(
                    "at {where_} joint {joint} would be at {value:.3} rad, outside [{lower:.3}, {upper:.3}]"
                ),
            ),
            e => at("unreachable", format!("no joint solution puts the tool at {where_}: {e}")),
        })?;
        let arm = &mut self.arms[i];
        arm.update(&q, &vec![0.0; q.len()])
            .map_err(|e| at("unreachable", e.to_string()))?;
        let j = arm.jacobian();
        let w = (j * j.transpose()).determinant().max(0.0).sqrt();
        if w < self.limits.min_manipulability {
            return Err(at(
                "singular",
                format!(
                    "at {where_} the arm's manipulability is {w:.2e}, below {:.2e}",
                    self.limits.min_manipulability
                ),
            ));
        }
        Ok(q)
    }

    /// Holding the payload (its weight shared as the controller shares it) and the
    /// squeeze in effect `t` s after the carry began: τ = g(q) − Jᵀ h_i within the
    /// fraction of each joint's effort.
    fn static_torques(
        &mut self,
        i: usize,
        q: &[f64],
        request: &TaskRequest,
        object: &Isometry3<f64>,
        t: f64,
        leg: &PathLeg,
    ) -> Result<(), Refusal> {
        let k = self.arms.len();
        let mass = request.mass.unwrap_or(self.object_mass);
        // Grasp vectors from the object's centre to each tool, world frame.
        let r: Vec<Vector3<f64>> = self
            .grasp_offsets
            .iter()
            .map(|g| object.rotation * g.translation.vector)
            .collect();
        self.grasp.set_vectors(&r);
        let weight = mass * self.gravity;
        // The arms hold the object up: the object's wrench on the arms is its weight.
        let h_a = Vector6::new(weight.x, weight.y, weight.z, 0.0, 0.0, 0.0);
        let mut share = vec![Vector6::zeros(); k];
        self.grasp.distribute(&h_a, &mut share);
        let rot = object.rotation.to_rotation_matrix();
        // The squeeze in effect at this point of the carry (its changes included).
        let mut now: Vec<Vector6<f64>> = if request.squeeze.is_empty() {
            self.default_squeeze.clone()
        } else {
            request.squeeze.iter().map(|s| Vector6::from(*s)).collect()
        };
        for c in request.squeeze_changes.iter().filter(|c| c.at <= t) {
            let x = if c.ramp > 0.0 {
                ((t - c.at) / c.ramp).min(1.0)
            } else {
                1.0
            };
            for (n, w) in now.iter_mut().zip(&c.squeeze) {
                *n += (Vector6::from(*w) - *n) * x;
            }
        }
        let squeeze: Vec<Vector6<f64>> = now.iter().map(|s| rotate6(rot.matrix(), s)).collect();
        let mut internal = vec![Vector6::zeros(); k];
        self.grasp.from_internal(&squeeze, &mut internal);
        let arm = &mut self.arms[i];
        arm.update(q, &vec![0.0; q.len()])
            .map_err(|e| Refusal::new("unreachable", e.to_string()))?;
        let h = share[i] + internal[i];
        let tau = arm.gravity_torques() - arm.jacobian().transpose() * h;
        for (j, (t, joint)) in tau.iter().zip(&arm.model().joints).enumerate() {
            let limit = self.limits.torque_fraction * joint.limits.effort;
            if t.abs() > limit {
                return Err(Refusal {
                    phase: Some(leg.phase),
                    waypoint: leg.waypoint,
                    arm: Some(i as u16),
                    ..Refusal::new(
                        "torque",
                        format!(
                            "holding {mass} kg, joint {j} needs {:.1} N·m, above {:.0} % of its {:.0} N·m",
                            t.abs(),
                            self.limits.torque_fraction * 100.0,
                            joint.limits.effort
                        ),
                    )
                });
            }
        }
        Ok(())
    }
}
