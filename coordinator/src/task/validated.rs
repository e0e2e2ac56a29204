//! A task as its validation left it: what the core runs ([`Validated`]), its
//! record form ([`ValidatedTask`], what `/coordinator/input` keeps), and what a
//! check starts from ([`ValidationInput`]).

use coop_protocol::Pose;
use coop_protocol::task::TaskRequest;
use nalgebra::Isometry3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::plan::up;
use crate::core::obstacles::DeclaredObstacle;

/// What a check starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationInput {
    /// Where the task picks the object (or, holding it, where it is held).
    pub pick: Isometry3<f64>,
    /// Every arm's joint positions where the task starts (the inverse kinematics'
    /// seeds: the arms now, or where the tasks ahead leave them).
    pub q: Vec<Vec<f64>>,
    /// The task starts with the object held (no approach or grasp).
    pub holding: bool,
    /// The obstacles declared at run time, checked as the scenario's are.
    pub obstacles: Vec<DeclaredObstacle>,
    /// How many changes of the obstacles the cell has seen: a task validated at an
    /// older count is checked again before it starts.
    pub world: u64,
    /// The payload's mass as this cell measured it since it started (its last
    /// payload calibration), kg: a request without its own `mass` is checked with
    /// it. None: the validator's own (the scenario's, or the calibration file's the
    /// coordinator started with).
    pub payload: Option<f64>,
}

impl ValidationInput {
    /// From `pick`, the arms at `q`, `holding` or not; no obstacle declared at run
    /// time.
    pub fn new(pick: Isometry3<f64>, q: Vec<Vec<f64>>, holding: bool) -> Self {
        Self {
            pick,
            q,
            holding,
            obstacles: Vec::new(),
            world: 0,
            payload: None,
        }
    }
}

/// A task that passed every check (only [`Validator::check`] makes one, and a
/// record's [`Validated::trusted`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Validated {
    pub(crate) request: TaskRequest,
    pub(crate) pick: Isometry3<f64>,
    pub(crate) holding: bool,
    pub(crate) slowdown: Vec<f64>,
    pub(crate) end_q: Vec<Vec<f64>>,
    /// Per arm, the tool poses its approach passes through before its pre-grasp
    /// (none: straight; planned around what is in the way otherwise).
    pub(crate) approach_via: Vec<Vec<Isometry3<f64>>>,
    /// Per arm, the tool poses its retreat passes through, likewise.
    pub(crate) retreat_via: Vec<Vec<Isometry3<f64>>>,
    /// The obstacle changes the cell had seen when it was checked.
    pub(crate) world: u64,
    /// A calibration's stops, in order: per stop every arm's tool pose (wrist), or
    /// the object's pose alone (bases, payload). Empty for a carry.
    pub(crate) stops: Vec<Vec<Isometry3<f64>>>,
}

impl Validated {
    /// A task validated before, as a record holds it (`sim replay`): trusted as such.
    pub fn trusted(record: ValidatedTask) -> Self {
        Self {
            pick: record.pick.to_isometry(),
            request: record.request,
            holding: record.holding,
            slowdown: record.slowdown,
            end_q: record.end_q,
            approach_via: poses_of(&record.approach_via),
            retreat_via: poses_of(&record.retreat_via),
            world: record.world,
            stops: poses_of(&record.stops),
        }
    }

    /// Where it picks the object (or holds it when it starts).
    pub fn pick(&self) -> Isometry3<f64> {
        self.pick
    }

    /// Whether it was validated to start with the object held.
    pub fn holding(&self) -> bool {
        self.holding
    }

    /// Per leg of the object's path (the lift, each carry pose, the lowering of a
    /// task that places), how much longer than its limits' timing the joints need it.
    pub fn slowdown(&self) -> &[f64] {
        &self.slowdown
    }

    /// Per arm, the joints where its path ends — after the retreat, when it places
    /// (the next task's seeds).
    pub fn end_q(&self) -> &[Vec<f64>] {
        &self.end_q
    }

    /// Per arm, the tool poses its approach passes through before its pre-grasp
    /// (empty: straight).
    pub fn approach_via(&self) -> &[Vec<Isometry3<f64>>] {
        &self.approach_via
    }

    /// Per arm, the tool poses its retreat passes through (empty: straight).
    pub fn retreat_via(&self) -> &[Vec<Isometry3<f64>>] {
        &self.retreat_via
    }

    /// The obstacle changes the cell had seen when it was checked.
    pub fn world(&self) -> u64 {
        self.world
    }

    /// Where the task leaves the object if it runs as planned: on the place pose,
    /// held lifted above the last carry pose, or (a calibration) where it started.
    pub fn end_pose(&self) -> Isometry3<f64> {
        // A calibration ends where it started.
        if self.request.calibrate.is_some() {
            return self.pick;
        }
        let last = self
            .request
            .carry
            .last()
            .expect("validated: one pose at least")
            .to_isometry();
        if self.request.place {
            last
        } else {
            up(&last, self.request.lift)
        }
    }

    /// As a record stores it.
    pub fn to_record(&self) -> ValidatedTask {
        ValidatedTask {
            request: self.request.clone(),
            pick: Pose::from_isometry(&self.pick),
            holding: self.holding,
            slowdown: self.slowdown.clone(),
            end_q: self.end_q.clone(),
            approach_via: records_of(&self.approach_via),
            retreat_via: records_of(&self.retreat_via),
            world: self.world,
            stops: self
                .stops
                .iter()
                .map(|s| s.iter().map(Pose::from_isometry).collect())
                .collect(),
        }
    }

    /// The request.
    pub fn request(&self) -> &TaskRequest {
        &self.request
    }

    /// A calibration's stops (empty for a carry): per stop every arm's tool pose
    /// (wrist) or the object's pose (bases, payload).
    pub fn stops(&self) -> &[Vec<Isometry3<f64>>] {
        &self.stops
    }
}

/// A task as its validation left it (`coordinator::task::Validated`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ValidatedTask {
    /// The request.
    pub request: TaskRequest,
    /// Where it picks the object (or holds it when it starts).
    pub pick: Pose,
    /// It starts with the object held.
    #[serde(default)]
    pub holding: bool,
    /// Per leg of the object's path (the lift, each carry pose, the lowering), how
    /// much longer than its limits' timing the joints' speed limits need it.
    #[serde(default)]
    pub slowdown: Vec<f64>,
    /// Per arm, the joints where its path ends (after the retreat, when it places).
    #[serde(default)]
    pub end_q: Vec<Vec<f64>>,
    /// Per arm, the tool poses its approach passes through before its pre-grasp,
    /// planned around what is in the way (left out: every approach straight).
    #[serde(default, skip_serializing_if = "straight")]
    pub approach_via: Vec<Vec<Pose>>,
    /// Per arm, the tool poses its retreat passes through (left out: straight).
    #[serde(default, skip_serializing_if = "straight")]
    pub retreat_via: Vec<Vec<Pose>>,
    /// The obstacle changes the cell had seen when it was checked (left out: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub world: u64,
    /// A calibration's stops: per stop every arm's tool pose (wrist) or the
    /// object's pose (bases, payload); left out for a carry.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stops: Vec<Vec<Pose>>,
}

fn is_zero(x: &u64) -> bool {
    *x == 0
}

/// Every arm's move is straight.
fn straight(via: &[Vec<Pose>]) -> bool {
    via.iter().all(Vec::is_empty)
}

fn records_of(via: &[Vec<Isometry3<f64>>]) -> Vec<Vec<Pose>> {
    if via.iter().all(Vec::is_empty) {
        return Vec::new();
    }
    via.iter()
        .map(|arm| arm.iter().map(Pose::from_isometry).collect())
        .collect()
}

fn poses_of(via: &[Vec<Pose>]) -> Vec<Vec<Isometry3<f64>>> {
    via.iter()
        .map(|arm| arm.iter().map(Pose::to_isometry).collect())
        .collect()
}
