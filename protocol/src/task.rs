//! The task interface: what a user's program asks of a cell (a [`TaskRequest`]: take
//! the object from where it lies, carry it through poses, place it, let go) and what
//! the coordinator answers ([`TaskReply`]: accepted with an id, or refused with the
//! check that failed), and the progress it reports in its status ([`TaskProgress`]).
//! CBOR maps with the field names as keys, like every other message (`docs/tasks.md`).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::calibration::{Calibrate, CalibrationReport, Procedure};
use crate::{MessageError, PROTOCOL_VERSION, Pose};

/// Speed and acceleration limits of a carry (and of each arm's approach and retreat),
/// from which the coordinator times its minimum-jerk paths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[serde(default)]
pub struct MotionLimits {
    /// Largest linear speed, m/s.
    pub speed: f64,
    /// Largest linear acceleration, m/s².
    pub acceleration: f64,
    /// Largest angular speed, rad/s.
    pub angular_speed: f64,
    /// Largest angular acceleration, rad/s².
    pub angular_acceleration: f64,
}

impl Default for MotionLimits {
    fn default() -> Self {
        Self {
            speed: 0.15,
            acceleration: 0.3,
            angular_speed: 0.5,
            angular_acceleration: 1.0,
        }
    }
}

/// User → coordinator: one task (`<prefix>/<cell>/task`, a query whose payload is this).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskRequest {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// Where the object lies, world frame (absent: where the cell last put it down).
    #[serde(default)]
    pub pick: Option<Pose>,
    /// Object poses to pass through, world frame, in order; the last is where the
    /// object is placed. At least one, except in a calibration (none: the cell
    /// chooses its poses).
    #[serde(default)]
    pub carry: Vec<Pose>,
    /// Lower the object onto a support at the last pose, let go and retreat (true),
    /// or keep holding it there (false).
    #[serde(default = "yes")]
    pub place: bool,
    /// The squeeze: desired internal wrench ᵃh_rd per pair of arms, object frame
    /// (K − 1 entries; empty: the cell's configured squeeze).
    #[serde(default)]
    pub squeeze: Vec<[f64; 6]>,
    /// Limits of the carry.
    #[serde(default)]
    pub limits: MotionLimits,
    /// How high to lift the object above the pick and place poses before moving
    /// across, m.
    #[serde(default = "default_lift")]
    pub lift: f64,
    /// The phases to run, by name, in order (empty: all five; `approach`, `grasp`,
    /// `carry` alone with `place = false`).
    #[serde(default)]
    pub phases: Vec<String>,
    /// The payload's mass, kg, for the torque check (absent: the cell's object).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// When the object reaches each carry pose, s after the lift (empty: each leg
    /// timed by `limits`); increasing, one per carry pose, every leg within `limits`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub times: Vec<f64>,
    /// Changes of the squeeze while the object is carried, in time order (the last
    /// value is kept through the place).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub squeeze_changes: Vec<SqueezeChange>,
    /// A calibration instead of a carry (`docs/calibration.md`): the cell chooses
    /// the poses; `carry`, `times`, `phases` and `squeeze_changes` stay empty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibrate: Option<Calibrate>,
}

/// From `at` seconds after the carry starts, ramp (minimum-jerk, `ramp` s; 0: a step)
/// the squeeze to `squeeze` (ᵃh_rd per pair, object frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SqueezeChange {
    /// Start, s after the carry starts.
    pub at: f64,
    /// Ramp, s.
    #[serde(default)]
    pub ramp: f64,
    /// The new squeeze, one wrench per pair.
    pub squeeze: Vec<[f64; 6]>,
}

fn yes() -> bool {
    true
}
fn default_lift() -> f64 {
    0.05
}

impl TaskRequest {
    /// A request to carry the object from where it lies to `place` and put it down.
    pub fn carry_to(place: Pose) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            pick: None,
            carry: vec![place],
            place: true,
            squeeze: Vec::new(),
            limits: MotionLimits::default(),
            lift: default_lift(),
            phases: Vec::new(),
            mass: None,
            times: Vec::new(),
            squeeze_changes: Vec::new(),
            calibrate: None,
        }
    }

    /// Whether the cell still holds the object when this task is done: a carry that
    /// does not place, or a calibration of the held object (bases, payload).
    pub fn ends_holding(&self) -> bool {
        match &self.calibrate {
            Some(c) => c.procedure != Procedure::Wrist,
            None => !self.place,
        }
    }

    /// A request to run calibration `procedure` on `arms` (wrist; empty: every arm).
    pub fn calibration(procedure: Procedure, arms: Vec<u16>) -> Self {
        Self {
            carry: Vec::new(),
            place: false,
            calibrate: Some(Calibrate { procedure, arms }),
            ..Self::carry_to(Pose::from_isometry(&nalgebra::Isometry3::identity()))
        }
    }

    /// Checks version, sizes (`pairs` = K − 1), every number (finite; limits and
    /// mass positive; lift, times and squeeze changes' instants not negative; times
    /// increasing) and unit quaternions. The first wrong field is named, with its
    /// index in a list and why (`field \`limits.speed\` is zero; it must be
    /// positive`).
    pub fn validate(&self, pairs: usize) -> Result<(), MessageError> {
        if self.version != PROTOCOL_VERSION {
            return Err(MessageError::Version { got: self.version });
        }
        if let Some(c) = &self.calibrate {
            self.check_calibration(c, pairs + 1)?;
        } else {
            self.check_sizes(pairs)?;
        }
        if let Some(p) = &self.pick {
            pose_in("pick", p)?;
        }
        for (k, p) in self.carry.iter().enumerate() {
            pose_in(&format!("carry[{k}]"), p)?;
        }
        let l = &self.limits;
        for (name, v) in [
            ("limits.speed", l.speed),
            ("limits.acceleration", l.acceleration),
            ("limits.angular_speed", l.angular_speed),
            ("limits.angular_acceleration", l.angular_acceleration),
        ] {
            number(name, v, Sign::Positive)?;
        }
        number("lift", self.lift, Sign::NotNegative)?;
        if let Some(m) = self.mass {
            number("mass", m, Sign::Positive)?;
        }
        self.check_times()?;
        self.check_squeezes(pairs)
    }

    /// A calibration names its arms rightly and leaves the poses and their timing
    /// to the cell.
    fn check_calibration(&self, c: &Calibrate, arms: usize) -> Result<(), MessageError> {
        c.validate(arms)?;
        let chosen = |field: &str| MessageError::Invalid {
            field: field.into(),
            reason: format!(
                "is given; a `{}` calibration chooses its own poses and timing",
                c.procedure.name()
            ),
        };
        if !self.carry.is_empty() {
            return Err(chosen("carry"));
        }
        if !self.times.is_empty() {
            return Err(chosen("times"));
        }
        if !self.phases.is_empty() {
            return Err(chosen("phases"));
        }
        if !self.squeeze_changes.is_empty() {
            return Err(chosen("squeeze_changes"));
        }
        if !self.squeeze.is_empty() && self.squeeze.len() != arms - 1 {
            return Err(MessageError::Size {
                field: "squeeze",
                expected: arms - 1,
                got: self.squeeze.len(),
            });
        }
        Ok(())
    }

    /// The lists' sizes: a carry pose at least, a time per carry pose if any, a
    /// squeeze per pair if any.
    fn check_sizes(&self, pairs: usize) -> Result<(), MessageError> {
        if self.carry.is_empty() {
            return Err(MessageError::Size {
                field: "carry",
                expected: 1,
                got: 0,
            });
        }
        if !self.times.is_empty() && self.times.len() != self.carry.len() {
            return Err(MessageError::Size {
                field: "times",
                expected: self.carry.len(),
                got: self.times.len(),
            });
        }
        if !self.squeeze.is_empty() && self.squeeze.len() != pairs {
            return Err(MessageError::Size {
                field: "squeeze",
                expected: pairs,
                got: self.squeeze.len(),
            });
        }
        Ok(())
    }

    /// The times: positive and increasing.
    fn check_times(&self) -> Result<(), MessageError> {
        let mut last = 0.0;
        for (k, &t) in self.times.iter().enumerate() {
            let field = format!("times[{k}]");
            number(&field, t, Sign::Positive)?;
            if k > 0 && t <= last {
                return Err(MessageError::Invalid {
                    field,
                    reason: format!("is {t} s, not after times[{}] = {last} s", k - 1),
                });
            }
            last = t;
        }
        Ok(())
    }

    /// The squeeze and its changes: a wrench per pair, finite, at instants and
    /// ramps not negative.
    fn check_squeezes(&self, pairs: usize) -> Result<(), MessageError> {
        for (p, w) in self.squeeze.iter().enumerate() {
            for (j, &v) in w.iter().enumerate() {
                number(&format!("squeeze[{p}][{j}]"), v, Sign::Any)?;
            }
        }
        for (c, change) in self.squeeze_changes.iter().enumerate() {
            if change.squeeze.len() != pairs {
                return Err(MessageError::Invalid {
                    field: format!("squeeze_changes[{c}].squeeze"),
                    reason: format!("has {} values, expected {pairs}", change.squeeze.len()),
                });
            }
            number(
                &format!("squeeze_changes[{c}].at"),
                change.at,
                Sign::NotNegative,
            )?;
            number(
                &format!("squeeze_changes[{c}].ramp"),
                change.ramp,
                Sign::NotNegative,
            )?;
            for (p, w) in change.squeeze.iter().enumerate() {
                for (j, &v) in w.iter().enumerate() {
                    number(
                        &format!("squeeze_changes[{c}].squeeze[{p}][{j}]"),
                        v,
                        Sign::Any,
                    )?;
                }
            }
        }
        Ok(())
    }
}

/// What a number may be besides finite.
#[derive(Clone, Copy)]
enum Sign {
    Any,
    Positive,
    NotNegative,
}

/// `v` of field `field`: finite, and of the sign asked; else why not, in words.
fn number(field: &str, v: f64, sign: Sign) -> Result<(), MessageError> {
    let reason = if v.is_nan() {
        Some("is NaN; it must be a finite number".to_string())
    } else if v.is_infinite() {
        Some(format!("is {v}; it must be a finite number"))
    } else {
        match sign {
            Sign::Positive if v == 0.0 => Some("is zero; it must be positive".to_string()),
            Sign::Positive if v < 0.0 => Some(format!("is negative ({v}); it must be positive")),
            Sign::NotNegative if v < 0.0 => {
                Some(format!("is negative ({v}); it must be zero or more"))
            }
            _ => None,
        }
    };
    match reason {
        Some(reason) => Err(MessageError::Invalid {
            field: field.into(),
            reason,
        }),
        None => Ok(()),
    }
}

/// A pose of field `field`: finite, with a unit quaternion.
fn pose_in(field: &str, p: &Pose) -> Result<(), MessageError> {
    for (k, &v) in p.position.iter().enumerate() {
        number(&format!("{field}.position[{k}]"), v, Sign::Any)?;
    }
    for (k, &v) in p.orientation.iter().enumerate() {
        number(&format!("{field}.orientation[{k}]"), v, Sign::Any)?;
    }
    let norm = p.orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-6 {
        return Err(MessageError::Invalid {
            field: format!("{field}.orientation"),
            reason: format!("is not a unit quaternion (norm {norm:.6})"),
        });
    }
    Ok(())
}

/// What a user asks of a task that runs or waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TaskAction {
    /// Stop it for good (brake, keep the squeeze, hold); a queued task leaves the queue.
    Cancel,
    /// Stop (brake, hold) until a resume.
    Pause,
    /// Go on after a pause.
    Resume,
}

/// User → coordinator: a cancel, pause or resume (`<prefix>/<cell>/task/control`, a
/// query whose payload is this; the reply is a [`TaskReply`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskControl {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// What to do.
    pub action: TaskAction,
    /// The task (absent: the running one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
}

/// Coordinator → user: the answer to a [`TaskRequest`] or a [`TaskControl`] (the
/// query's reply).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskReply {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// `accepted` or `refused`.
    pub outcome: ReplyOutcome,
    /// The task's id (accepted), unique for the coordinator's run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
    /// Why it was refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refusal: Option<Refusal>,
    /// Where an accepted task is: 0 = runs now, n = n tasks before it (absent from
    /// a refusal and from a control's reply).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub queue_position: Option<u32>,
}

/// Accepted or refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ReplyOutcome {
    /// Queued or running.
    Accepted,
    /// Not taken; nothing moved.
    Refused,
}

/// Why a task was refused or aborted: the check, and where it failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Refusal {
    /// The check that failed, a stable name (`docs/tasks.md` lists them).
    pub check: String,
    /// The phase it concerns (`approach`, `grasp`, `carry`, `place`, `release`), if one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Phase>,
    /// The waypoint (index into `carry`), if one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoint: Option<u32>,
    /// The arm, if one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<u16>,
    /// In words, with the numbers.
    pub detail: String,
}

impl Refusal {
    /// A refusal by `check` that names no phase, waypoint or arm (set those with
    /// struct update syntax where they apply).
    pub fn new(check: &str, detail: impl Into<String>) -> Self {
        Self {
            check: check.into(),
            phase: None,
            waypoint: None,
            arm: None,
            detail: detail.into(),
        }
    }
}

impl TaskReply {
    /// Accepted: task `id`, `queue_position` tasks before it.
    pub fn accepted(id: Option<u64>, queue_position: Option<u32>) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            outcome: ReplyOutcome::Accepted,
            id,
            refusal: None,
            queue_position,
        }
    }

    /// Refused, with why (`id`: the task the refused control named, if any).
    pub fn refused(id: Option<u64>, refusal: Refusal) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            outcome: ReplyOutcome::Refused,
            id,
            refusal: Some(refusal),
            queue_position: None,
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.check)?;
        if let Some(p) = self.phase {
            write!(f, " in {}", p.name())?;
        }
        if let Some(w) = self.waypoint {
            write!(f, " at waypoint {w}")?;
        }
        if let Some(a) = self.arm {
            write!(f, " for arm {a}")?;
        }
        write!(f, ": {}", self.detail)
    }
}

/// What the cell is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// No task: every arm holds itself where it is.
    #[default]
    Idle,
    /// Each arm moves on its own to its pre-grasp pose.
    Approach,
    /// Onto the grasp frames, close, confirm contact, ramp the squeeze.
    Grasp,
    /// The object along its path (lift, across).
    Carry,
    /// Lowering onto the support until it takes the weight.
    Place,
    /// Squeeze to zero, open, retreat.
    Release,
    /// The task is done and the object held where it was carried (`place = false`).
    Holding,
    /// A calibration: the arms (wrist) or the held object (bases, payload) through
    /// the poses the cell chose, at rest at each while it measures.
    Calibrate,
}

impl Phase {
    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Idle => "idle",
            Phase::Approach => "approach",
            Phase::Grasp => "grasp",
            Phase::Carry => "carry",
            Phase::Place => "place",
            Phase::Release => "release",
            Phase::Holding => "holding",
            Phase::Calibrate => "calibrate",
        }
    }
}

/// How a task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TaskOutcome {
    /// Every phase done.
    Done,
    /// Refused at submission.
    Refused,
    /// Cancelled by the user.
    Cancelled,
    /// Stopped by a check that failed while it ran (a missed grasp, no support, …),
    /// or by a coordinator restart.
    Aborted,
}

/// The running task, in the coordinator's status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskProgress {
    /// Its id.
    pub id: u64,
    /// Its phase.
    pub phase: Phase,
    /// Fraction of its planned time done, 0–1.
    pub fraction: f64,
    /// Planned time left, s (the place phase's search counts as planned).
    pub time_left: f64,
    /// Tasks waiting after it.
    pub queued: u32,
    /// It is paused (or pauses at its next move).
    #[serde(default)]
    pub paused: bool,
}

/// Coordinator → anyone: a task ended (`<prefix>/<cell>/task/events`, published once
/// per task, refused ones included).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskEnded {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// The task's id.
    pub id: u64,
    /// How it ended.
    pub outcome: TaskOutcome,
    /// Why, when not done.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Refusal>,
    /// The pose it was to place the object at (tasks that place).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place: Option<Pose>,
    /// The coordinator's estimate of where it left the object (tasks that end
    /// `done`): after a place, at rest on its support, from the tools just before the
    /// grippers open; after a carry, where the arms hold it. It cannot see the object
    /// once the grippers are open: a simulation's truth is in its metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest: Option<Pose>,
    /// How far `rest` is from `place` (placing tasks that end `done`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place_error: Option<PlaceError>,
    /// What a calibration task found (calibrations that end `done`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationReport>,
    /// When, coordinator clock, ns.
    pub time_ns: u64,
}

/// How far the object was left from where a task was to place it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlaceError {
    /// Distance between the positions, m.
    pub position: f64,
    /// Angle of the rotation between the orientations, rad.
    pub angle: f64,
}

impl PlaceError {
    /// The error of `rest` from `place`.
    pub fn between(place: &Pose, rest: &Pose) -> Self {
        Self::of(&place.to_isometry(), &rest.to_isometry())
    }

    /// The same, of two nalgebra poses.
    pub fn of(place: &nalgebra::Isometry3<f64>, rest: &nalgebra::Isometry3<f64>) -> Self {
        Self {
            position: (rest.translation.vector - place.translation.vector).norm(),
            angle: place.rotation.angle_to(&rest.rotation),
        }
    }
}
