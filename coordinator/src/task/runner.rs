//! The task runner: a queue of tasks, each taken through its phases. Each step the
//! core asks it which law drives the arms ([`TaskRunner::law`]: every arm on its own
//! toward [`TaskRunner::arm_reference`], or the cooperative law on the supervisor's
//! reference) and what the grippers do; after the step it checks the phase's end
//! ([`TaskRunner::after_step`]) and moves on, giving the supervisor the next phase's
//! program. Its clock is the supervisor's task time, which stops during holds, so a
//! hold freezes every phase where it is.
//!
//! Stages, in order (phase on the wire in brackets):
//! idle → onto pre-grasp (approach) → onto grasp → close → squeeze (grasp) → carry
//! (carry) → lower until supported → settle (place) → unsqueeze → open → retreat
//! (release) → idle. A task with `place = false` ends holding the object (holding).
//! A calibration (calibrate) runs from idle to idle (wrist) or from holding to
//! holding (bases, payload), through the stops its validation chose.

//! The runner's parts: this file (its types, construction, the core's questions
//! each step, the snapshot and recovery), `phases.rs` (after each step: the stage's
//! end and the next one), `control.rs` (cancel, pause, resume and their brakes),
//! `queue.rs` (submissions, checks run again, ends), `guard.rs` (limits before and
//! during a move), `paths.rs` (per-arm paths), `calibration.rs` (a calibration's
//! moves through its stops and what it gathers); two leaves every part uses,
//! `moves.rs` (the words for moves: `Law`, `Stop`, `Resume`, `Control`) and
//! `programs.rs` (the supervisor's programs and their geometry). It decides the
//! supervisor's programs and the core applies them ([`Decisions`]).

mod calibration;
mod contacts;
mod control;
mod grip;
mod guard;
mod moves;
mod paths;
mod phases;
mod programs;
mod queue;
#[cfg(test)]
mod tests;

use programs::*;

use std::collections::VecDeque;

use coop_protocol::task::{MotionLimits, Phase, Refusal, TaskOutcome, TaskRequest};
use coop_protocol::{CellMode, GripperCommand};
use nalgebra::{Isometry3, Translation3, Vector6};

use crate::core::supervisor::Supervisor;
use crate::law::arm_input::ArmInput;
use crate::law::arm_law::ArmReference;
use crate::law::control_law::Reference;
use crate::law::cooperative_state::{CooperativeState, rotate6};
use crate::law::trajectory::{InternalSchedule, Trajectory};
use crate::task::config::TaskConfig;
use crate::task::contact::ContactWindow;
use crate::task::plan::{Leg, Plan, end_time, legs_path, timed_path};
use crate::task::snapshot::{RunningTask, TaskSnapshot};
use crate::task::validated::Validated;

pub use moves::{Control, Law, Resume, Stop};

/// How many ended tasks the runner remembers (the shell reports each as it ends).
pub const ENDED_KEPT: usize = 1024;

/// A task that ended, for the record.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRecord {
    /// Its id.
    pub id: u64,
    /// How it ended.
    pub outcome: TaskOutcome,
    /// Why, when it did not end `done`.
    pub reason: Option<Refusal>,
    /// The pose it was to place the object at (tasks that place).
    pub place: Option<Isometry3<f64>>,
    /// The coordinator's state of where the object was left (tasks that end
    /// `done`): at rest on its support after a place (from the tools before they
    /// open, corrected for the grasps' deflection and put on the support's top),
    /// or where the arms hold it after a carry.
    pub rest: Option<Isometry3<f64>>,
    /// When it ended (coordinator clock, ns).
    pub at_ns: u64,
    /// What a calibration found (calibrations that end `done`).
    pub calibration: Option<coop_protocol::calibration::CalibrationReport>,
}

/// Where a task is.
#[derive(Debug, Clone)]
enum Stage {
    Idle,
    Approach {
        paths: Vec<Trajectory>,
    },
    OntoGrasp {
        paths: Vec<Trajectory>,
    },
    Close,
    Squeeze,
    /// The contact confirmed, the object still resting: the reference moves to let go
    /// of the fingers' preload (`relax.rs`), ending at stage time `end` at `to`;
    /// round `round` of at most `RELAX_ROUNDS`, at `gain`, against the released
    /// wrench `before` it was planned from. `settled`: the released wrench summed
    /// over the settling after the move, and how many steps (its mean judges the
    /// round: one sample's noise is as large as what is let be).
    Relax {
        end: f64,
        to: Isometry3<f64>,
        round: u32,
        gain: nalgebra::Vector3<f64>,
        before: nalgebra::Vector3<f64>,
        settled: (nalgebra::Vector3<f64>, u32),
    },
    Carry {
        end: f64,
        path: Trajectory,
        /// Per waypoint of `path`, the slowdown its leg was validated with.
        slowdown: Vec<f64>,
    },
    Lower {
        end: f64,
        weight: f64,
        path: Trajectory,
    },
    Settle,
    Unsqueeze,
    Open,
    Retreat {
        paths: Vec<Trajectory>,
    },
    HoldObject,
    /// A calibration through its stops (`calibration.rs`): every arm on its own
    /// along `paths` (wrist), or the object along `path` (bases, payload).
    Survey {
        paths: Vec<Trajectory>,
        path: Option<Trajectory>,
        /// Per waypoint of `path`, the slowdown its leg was validated with.
        slowdown: Vec<f64>,
        end: f64,
    },
    /// Decelerating to a stop (pause or cancel); per-arm moves brake along `paths`.
    Braking {
        why: Stop,
        resume: Resume,
        paths: Vec<Trajectory>,
        end: f64,
    },
    /// Stopped by a pause; `resume` continues from here.
    Paused {
        resume: Resume,
    },
}

impl Stage {
    fn phase(&self) -> Phase {
        match self {
            Stage::Idle => Phase::Idle,
            Stage::Approach { .. } => Phase::Approach,
            Stage::OntoGrasp { .. } | Stage::Close | Stage::Squeeze | Stage::Relax { .. } => {
                Phase::Grasp
            }
            Stage::Carry { .. } => Phase::Carry,
            Stage::Lower { .. } | Stage::Settle => Phase::Place,
            Stage::Unsqueeze | Stage::Open | Stage::Retreat { .. } => Phase::Release,
            Stage::HoldObject => Phase::Holding,
            Stage::Survey { .. } => Phase::Calibrate,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => resume.phase(),
        }
    }

    fn law(&self) -> Law {
        match self {
            Stage::Idle
            | Stage::Approach { .. }
            | Stage::OntoGrasp { .. }
            | Stage::Close
            | Stage::Open
            | Stage::Retreat { .. } => Law::PerArm,
            Stage::Survey { path: None, .. } => Law::PerArm,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => resume.law(),
            _ => Law::Cooperative,
        }
    }
}

/// The task being run.
#[derive(Debug, Clone)]
struct Current {
    id: u64,
    request: TaskRequest,
    plan: Plan,
    squeeze: Vec<Vector6<f64>>,
    /// The squeeze the carry's schedule ends with (kept through the place).
    squeeze_after_carry: Option<Vec<Vector6<f64>>>,
    /// How the task ends when its release is over (an abort releases too).
    outcome: TaskOutcome,
    reason: Option<Refusal>,
    /// Task time spent in earlier stages, s.
    elapsed_before: f64,
    /// Planned duration of the whole task, s.
    planned: f64,
    /// Where validation found it leaves the object and each arm's joints.
    end_pose: Isometry3<f64>,
    end_q: Vec<Vec<f64>>,
    /// A calibration's gathering, and its report once made.
    survey: Option<crate::task::survey::Survey>,
    report: Option<coop_protocol::calibration::CalibrationReport>,
}

impl Current {
    /// Task `id` as it starts: its request, plan and squeeze, `planned` s of work
    /// ahead, ending with the object at `end_pose` and the arms at `end_q`.
    #[allow(clippy::too_many_arguments)]
    fn new(
        id: u64,
        request: TaskRequest,
        plan: Plan,
        squeeze: Vec<Vector6<f64>>,
        planned: f64,
        end_pose: Isometry3<f64>,
        end_q: Vec<Vec<f64>>,
        survey: Option<crate::task::survey::Survey>,
    ) -> Self {
        Self {
            id,
            request,
            plan,
            squeeze,
            squeeze_after_carry: None,
            outcome: TaskOutcome::Done,
            reason: None,
            elapsed_before: 0.0,
            planned,
            end_pose,
            end_q,
            survey,
            report: None,
        }
    }
}

/// Where the last task ahead leaves the object, whether it still holds it then, and
/// every arm's joints there.
type Ahead<'a> = (Isometry3<f64>, bool, &'a [Vec<f64>]);

/// What the runner tells the core about a task that started, changed phase or ended.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskNews {
    /// A phase began.
    Phase {
        /// The task.
        id: u64,
        /// Its new phase.
        phase: Phase,
    },
    /// A task ended.
    Ended(Box<TaskRecord>),
}

/// The queue of tasks and the one running.
#[derive(Debug, Clone)]
pub struct TaskRunner {
    config: TaskConfig,
    grasp_offsets: Vec<Isometry3<f64>>,
    kp: Vector6<f64>,
    kv: Vector6<f64>,
    stage: Stage,
    current: Option<Current>,
    queue: VecDeque<(u64, Validated)>,
    next_id: u64,
    /// Per arm, the pose each arm holds while its stage holds still.
    holds: Vec<ArmReference>,
    /// Where the object lies (or is held), as last known.
    object: Option<Isometry3<f64>>,
    /// The cooperative state with the grasps' deflection corrected: the object's
    /// pose state where it is left.
    estimator: crate::law::cooperative_state::CooperativeState,
    /// The holds are set (the first step sets them where the arms are).
    holding_set: bool,
    /// A restarted coordinator whose predecessor held the object: the first step
    /// holds it together where the arms have it.
    hold_object_on_start: bool,
    news: VecDeque<TaskNews>,
    /// The last [`ENDED_KEPT`] tasks that ended (a service runs for days).
    ended: VecDeque<TaskRecord>,
    /// Scratch for per-arm wrenches of the squeeze.
    scratch: Vec<Vector6<f64>>,
    internal: Vec<Vector6<f64>>,
    /// A cancel, pause or resume to act on at the next step.
    pending_control: Option<Control>,
    /// Pause when the next move would start.
    pause_pending: bool,
    /// Queued tasks cancelled since the last step (recorded then).
    cancelled_queued: Vec<u64>,
    /// The next task, taken off the queue because the tasks ahead left the object
    /// elsewhere than it was validated from: it waits for its check from here.
    awaiting: Option<(u64, Validated)>,
    /// The check the shell is to run for `awaiting`, until it takes it.
    revalidation: Option<Revalidation>,
    /// The task just checked again: it starts from where it was checked.
    fresh: Option<u64>,
    /// How far the awaiting task's start moved, m and rad.
    moved: (f64, f64),
    /// How many changes of the obstacles the cell has seen: a task validated at an
    /// older count is checked again before it starts.
    world: u64,
    /// The guard found a joint over its speed limit: brake and abort at the step.
    guard_trip: Option<Refusal>,
    /// The cell held (an arm stale or gone) since the last running step: a move it
    /// interrupted goes on re-planned from rest, not at its old speed.
    held: bool,
    /// Scratch for one arm's joint rates.
    rates: Vec<f64>,
    /// The squeeze's contact, over the end of its settle.
    contact: ContactWindow,
    /// Stage time since which a carry's squeeze has been lost (`grip.rs`).
    squeeze_lost_since: Option<f64>,
    /// What it decided at this step, until the core takes it.
    decided: Decisions,
    /// This step's raw wrist readings (tip frame), per arm.
    raw_wrists: Vec<Option<Vector6<f64>>>,
    /// Per arm, what this cell's last wrist calibration found.
    wrists: Vec<Option<crate::task::survey::WristCorrection>>,
}

/// What the runner decided at a step, for the core to apply to the supervisor
/// ([`TaskRunner::take_decisions`]): the runner reads the supervisor and the object
/// state, and changes neither.
#[derive(Debug, Clone, Default)]
pub struct Decisions {
    /// A new program (the reference's trajectory and internal schedule from task time
    /// 0), with the internal wrench's blend from the measured one, s (0: none). Of
    /// several in one step the last stands (each replaces the one before whole).
    pub program: Option<((Trajectory, InternalSchedule), f64)>,
    /// Whether the trip monitor watches the cooperative envelope from now on.
    pub watching: Option<bool>,
}

/// A queued task to validate again from where the object really is.
#[derive(Debug, Clone, PartialEq)]
pub struct Revalidation {
    /// Its id.
    pub id: u64,
    /// Its request.
    pub request: TaskRequest,
    /// Where it now starts.
    pub pick: Isometry3<f64>,
    /// It now starts with the object held.
    pub holding: bool,
    /// How far that is from where it was validated, m and rad.
    pub moved: (f64, f64),
}

/// A start this close to the validated one runs as validated (m, rad): it changes the
/// joints' speeds by a fraction of a percent, which the guard's margin covers.
const START_TOLERANCE: (f64, f64) = (0.003, 0.01);

/// The refusal of check `check`, with details.
impl TaskRunner {
    /// A runner for arms grasping at `grasp_offsets`, moving on their own with the
    /// absolute loop's gains `kp`, `kv`; `state` is the control law's cooperative
    /// state (its grasp geometry, for the object's state).
    pub fn new(
        config: TaskConfig,
        grasp_offsets: Vec<Isometry3<f64>>,
        (kp, kv): (Vector6<f64>, Vector6<f64>),
        state: &crate::law::cooperative_state::CooperativeState,
    ) -> Self {
        let k = grasp_offsets.len();
        let mut estimator = state.clone();
        estimator.set_grasp_stiffness(config.grasp_stiffness.as_deref());
        Self {
            estimator,
            object: config.initial_object,
            holding_set: false,
            hold_object_on_start: false,
            config,
            grasp_offsets,
            kp,
            kv,
            stage: Stage::Idle,
            current: None,
            queue: VecDeque::new(),
            next_id: 1,
            holds: vec![ArmReference::at(Isometry3::identity()); k],
            news: VecDeque::new(),
            ended: VecDeque::new(),
            scratch: vec![Vector6::zeros(); k],
            internal: vec![Vector6::zeros(); k.saturating_sub(1)],
            pending_control: None,
            pause_pending: false,
            cancelled_queued: Vec::new(),
            awaiting: None,
            revalidation: None,
            fresh: None,
            moved: (0.0, 0.0),
            world: 0,
            guard_trip: None,
            held: false,
            contact: ContactWindow::new(k),
            squeeze_lost_since: None,
            decided: Decisions::default(),
            rates: Vec::new(),
            raw_wrists: vec![None; k],
            wrists: vec![None; k],
        }
    }

    // ---- what the core asks each step ----

    /// What the runner decided since the core last asked (at `prepare` and
    /// `after_step`), for the core to apply.
    pub fn take_decisions(&mut self) -> Decisions {
        std::mem::take(&mut self.decided)
    }

    /// Decides a new program (`blend_s`: the internal wrench's blend from the
    /// measured one).
    fn decide(&mut self, program: (Trajectory, InternalSchedule), blend_s: f64) {
        self.decided.program = Some((program, blend_s));
    }

    /// The reference's pose as the step left it, or as the program decided in this
    /// step starts (the supervisor will sample it at task time 0: what it sets is
    /// what a later decision of the same step builds on).
    fn reference_pose(&self, supervisor: &Supervisor) -> Isometry3<f64> {
        match &self.decided.program {
            Some(((trajectory, _), _)) => {
                let mut r = supervisor.reference().clone();
                trajectory.sample_into(0.0, &mut r);
                reference_pose(&r)
            }
            None => reference_pose(supervisor.reference()),
        }
    }

    /// Before the first step (call before the supervisor's step): the arms hold
    /// where they are, or — after a restart with the object held — the object is held
    /// together where the arms have it, the squeeze blending in from the measured one.
    pub fn prepare(&mut self, state: &CooperativeState, inputs: &[ArmInput]) {
        if self.holding_set {
            return;
        }
        self.holding_set = true;
        self.hold_here(inputs);
        if self.hold_object_on_start {
            let pose = *state.absolute_pose();
            self.object = Some(self.estimate(inputs));
            let program = hold_program(&pose, steady(&self.config.default_squeeze));
            let blend = self.config.squeeze_ramp_s;
            self.decide(program, blend);
            self.decided.watching = Some(true);
        }
    }

    /// Where the object is, from the arms' tools corrected for the grasps' deflection.
    fn estimate(&mut self, inputs: &[ArmInput]) -> Isometry3<f64> {
        self.estimator.update(inputs);
        *self.estimator.absolute_pose()
    }

    /// An object just put down on a support rests on it: its height is the support's
    /// top plus the box's half extent along world z in the estimated attitude.
    fn on_support(&self, mut e: Isometry3<f64>) -> Isometry3<f64> {
        let Some(size) = self.config.object_size else {
            return e;
        };
        let p = e.translation.vector;
        let under = self
            .config
            .supports
            .iter()
            .find(|(_, x, y)| (x[0]..=x[1]).contains(&p.x) && (y[0]..=y[1]).contains(&p.y));
        if let Some((top, _, _)) = under {
            let r = e.rotation.to_rotation_matrix();
            let half: f64 = (0..3).map(|j| r[(2, j)].abs() * size[j] / 2.0).sum();
            e.translation.vector.z = top + half;
        }
        e
    }

    /// The running task's squeeze now (none without a task).
    fn squeeze_now(&self) -> Vec<Vector6<f64>> {
        self.current
            .as_ref()
            .map_or_else(Vec::new, |c| c.squeeze.clone())
    }

    /// What a successor must know if this coordinator dies now.
    pub fn snapshot(&self) -> TaskSnapshot {
        TaskSnapshot {
            last_id: self.next_id - 1,
            running: self.current.as_ref().map(|c| RunningTask {
                id: c.id,
                phase: self.phase(),
                holding: self.gripper() == GripperCommand::Close,
            }),
            holding_object: matches!(self.stage, Stage::HoldObject),
            object: self.object.map(|o| coop_protocol::Pose::from_isometry(&o)),
            queued: self.waiting().map(|(id, _)| *id).collect(),
        }
    }

    /// Takes over from a coordinator that died (before the first step): its running
    /// task is recorded aborted; the cell starts holding the object together if the
    /// grippers had it, else idle.
    pub fn recover(&mut self, saved: &TaskSnapshot, now_ns: u64) {
        self.next_id = self.next_id.max(saved.last_id + 1);
        self.object = saved.object.map(|p| p.to_isometry()).or(self.object);
        let mut holding = saved.holding_object;
        if let Some(t) = saved.running {
            holding |= t.holding;
            self.end_record(TaskRecord {
                id: t.id,
                outcome: TaskOutcome::Aborted,
                reason: Some(Refusal {
                    phase: Some(t.phase),
                    ..Refusal::new(
                        "coordinator_restarted",
                        format!(
                            "the coordinator restarted during {}; the cell {}",
                            t.phase.name(),
                            if holding {
                                "holds the object where the arms have it"
                            } else {
                                "is idle"
                            }
                        ),
                    )
                }),
                place: None,
                rest: None,
                at_ns: now_ns,
                calibration: None,
            });
        }
        for &id in &saved.queued {
            self.end_record(TaskRecord {
                id,
                outcome: TaskOutcome::Aborted,
                reason: Some(Refusal::new(
                    "coordinator_restarted",
                    "the coordinator restarted while the task waited in its queue; submit it again",
                )),
                place: None,
                rest: None,
                at_ns: now_ns,
                calibration: None,
            });
        }
        self.hold_object_on_start = holding;
        self.stage = if holding {
            Stage::HoldObject
        } else {
            Stage::Idle
        };
    }

    /// How long a `commands_refused` hold lasts before it ends the tasks, s.
    pub fn refused_abort_s(&self) -> f64 {
        self.config.refused_abort_s
    }

    /// The law of this step.
    pub fn law(&self) -> Law {
        self.stage.law()
    }

    /// The phase the cell is in.
    pub fn phase(&self) -> Phase {
        self.stage.phase()
    }

    /// Gains of the per-arm law.
    pub fn gains(&self) -> (&Vector6<f64>, &Vector6<f64>) {
        (&self.kp, &self.kv)
    }

    /// Arm `i`'s reference at stage time `t` (per-arm stages).
    pub fn arm_reference(&self, i: usize, t: f64) -> ArmReference {
        let paths = match &self.stage {
            Stage::Approach { paths }
            | Stage::OntoGrasp { paths }
            | Stage::Retreat { paths }
            | Stage::Survey { paths, .. }
            | Stage::Braking { paths, .. }
                if !paths.is_empty() =>
            {
                paths
            }
            _ => return self.holds[i],
        };
        let mut r = Reference::hold(&Isometry3::identity(), Vec::new());
        paths[i].sample_into(t, &mut r);
        ArmReference {
            pose: Isometry3::from_parts(Translation3::from(r.position), r.orientation),
            twist: r.twist,
            acceleration: r.acceleration,
        }
    }

    /// What the grippers are asked this step.
    pub fn gripper(&self) -> GripperCommand {
        match &self.stage {
            Stage::Close
            | Stage::Squeeze
            | Stage::Relax { .. }
            | Stage::Carry { .. }
            | Stage::Lower { .. }
            | Stage::Settle
            | Stage::Unsqueeze
            | Stage::HoldObject
            | Stage::Survey { path: Some(_), .. } => GripperCommand::Close,
            // Open on the way to a grasp: the agents tare their wrist sensors then.
            Stage::Open
            | Stage::Retreat { .. }
            | Stage::Approach { .. }
            | Stage::OntoGrasp { .. }
            | Stage::Survey { path: None, .. } => GripperCommand::Open,
            Stage::Idle => GripperCommand::Keep,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => resume.gripper(),
        }
    }

    /// The running task's id, phase, fraction done and time left at stage time `t`.
    pub fn progress(&self, t: f64) -> Option<coop_protocol::task::TaskProgress> {
        let c = self.current.as_ref()?;
        // Only the planned work counts: not a pause's wait, nor a brake.
        let now = match self.stage {
            Stage::Paused { .. } | Stage::Braking { .. } => 0.0,
            _ => t,
        };
        let done = (c.elapsed_before + now).min(c.planned);
        Some(coop_protocol::task::TaskProgress {
            id: c.id,
            phase: self.phase(),
            fraction: if c.planned > 0.0 {
                done / c.planned
            } else {
                0.0
            },
            time_left: c.planned - done,
            queued: self.waiting().count() as u32,
            paused: self.paused(),
        })
    }

    /// Where the object lies, as last known.
    pub fn object(&self) -> Option<Isometry3<f64>> {
        self.object
    }

    /// What happened since the last call, oldest first.
    pub fn poll_news(&mut self) -> Option<TaskNews> {
        self.news.pop_front()
    }

    /// The tasks that ended, oldest first (the last [`ENDED_KEPT`]).
    pub fn ended(&self) -> &VecDeque<TaskRecord> {
        &self.ended
    }
}
