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

mod control;
#[cfg(test)]
mod tests;

use std::collections::VecDeque;

use coop_protocol::task::{MotionLimits, Phase, Refusal, TaskOutcome, TaskRequest};
use coop_protocol::{CellMode, GripperCommand};
use nalgebra::{Isometry3, Translation3, Vector6};

use crate::core::supervisor::Supervisor;
use crate::law::arm_input::ArmInput;
use crate::law::arm_law::ArmReference;
use crate::law::control_law::Reference;
use crate::law::cooperative_state::{CooperativeState, rotate6};
use crate::law::trajectory::{InternalChange, InternalSchedule, Trajectory};
use crate::task::Validated;
use crate::task::config::TaskConfig;
use crate::task::contact::ContactWindow;
use crate::task::plan::{Plan, end_time, timed_path};

pub use control::{Control, Resume, Stop};

/// How many ended tasks the runner remembers (the shell reports each as it ends).
pub const ENDED_KEPT: usize = 1024;

/// Which law drives the arms this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// Every arm on its own (`arm_law`), toward [`TaskRunner::arm_reference`].
    PerArm,
    /// The paper's cooperative law on the supervisor's reference.
    Cooperative,
}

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
    /// Decelerating to a stop (pause or cancel); per-arm moves brake along `paths`.
    Braking {
        why: control::Stop,
        resume: control::Resume,
        paths: Vec<Trajectory>,
        end: f64,
    },
    /// Stopped by a pause; `resume` continues from here.
    Paused {
        resume: control::Resume,
    },
}

impl Stage {
    fn phase(&self) -> Phase {
        match self {
            Stage::Idle => Phase::Idle,
            Stage::Approach { .. } => Phase::Approach,
            Stage::OntoGrasp { .. } | Stage::Close | Stage::Squeeze => Phase::Grasp,
            Stage::Carry { .. } => Phase::Carry,
            Stage::Lower { .. } | Stage::Settle => Phase::Place,
            Stage::Unsqueeze | Stage::Open | Stage::Retreat { .. } => Phase::Release,
            Stage::HoldObject => Phase::Holding,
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
    /// The guard found a joint over its speed limit: brake and abort at the step.
    guard_trip: Option<Refusal>,
    /// The cell held (an arm stale or gone) since the last running step: a move it
    /// interrupted goes on re-planned from rest, not at its old speed.
    held: bool,
    /// Scratch for one arm's joint rates.
    rates: Vec<f64>,
    /// The squeeze's contact, over the end of its settle.
    contact: ContactWindow,
    /// What it decided at this step, until the core takes it.
    decided: Decisions,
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
            guard_trip: None,
            held: false,
            contact: ContactWindow::new(k),
            decided: Decisions::default(),
            rates: Vec::new(),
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
    pub fn snapshot(&self) -> super::TaskSnapshot {
        super::TaskSnapshot {
            last_id: self.next_id - 1,
            running: self.current.as_ref().map(|c| super::RunningTask {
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
    pub fn recover(&mut self, saved: &super::TaskSnapshot, now_ns: u64) {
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
            | Stage::Carry { .. }
            | Stage::Lower { .. }
            | Stage::Settle
            | Stage::Unsqueeze
            | Stage::HoldObject => GripperCommand::Close,
            // Open on the way to a grasp: the agents tare their wrist sensors then.
            Stage::Open
            | Stage::Retreat { .. }
            | Stage::Approach { .. }
            | Stage::OntoGrasp { .. } => GripperCommand::Open,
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

    // ---- submission ----

    /// Takes a validated task into the queue (it runs when the cell is idle and the
    /// tasks before it are done): its id and the number of tasks before it, or why
    /// it was refused (nothing moves then). `mode` is the cell's mode now, `hold`
    /// why it holds (the status's words), if it does.
    pub fn submit(
        &mut self,
        task: Validated,
        mode: CellMode,
        hold: Option<String>,
    ) -> Result<(u64, u32), Refusal> {
        match mode {
            CellMode::Tripped => {
                return Err(Refusal::new(
                    "cell_tripped",
                    "the cell tripped; restart the coordinator",
                ));
            }
            CellMode::Holding => {
                let why = hold.unwrap_or_else(|| "an arm is stale or gone".into());
                return Err(Refusal::new(
                    "cell_holding",
                    format!("the cell holds ({why})"),
                ));
            }
            CellMode::Starting => {
                return Err(Refusal::new(
                    "cell_starting",
                    "not every arm has reported yet",
                ));
            }
            CellMode::Running => {}
        }
        let waiting = self.waiting().count();
        if waiting >= self.config.queue {
            return Err(Refusal::new(
                "queue_full",
                format!("{waiting} tasks are waiting already"),
            ));
        }
        let id = self.next_id;
        self.next_id += 1;
        let position = waiting as u32 + self.current.is_some() as u32;
        self.queue.push_back((id, task));
        Ok((id, position))
    }

    /// The cell cannot move its arms and will not by waiting (the agents refuse its
    /// commands): the running task and every queued one end aborted with `reason`;
    /// the cell then holds the object where the arms have it if the grippers had it,
    /// else stays idle, once it runs again.
    pub fn abort_all(&mut self, now_ns: u64, reason: Refusal) {
        if self.current.is_none() && self.awaiting.is_none() && self.queue.is_empty() {
            return;
        }
        let holding = self.gripper() == GripperCommand::Close;
        let phase = self.phase();
        if self.current.is_some() {
            let why = Refusal {
                phase: Some(phase),
                ..reason.clone()
            };
            self.finish(now_ns, TaskOutcome::Aborted, Some(why));
        }
        let queued: Vec<u64> = self.waiting().map(|(id, _)| *id).collect();
        self.awaiting = None;
        self.revalidation = None;
        self.queue.clear();
        for id in queued {
            self.end_record(TaskRecord {
                id,
                outcome: TaskOutcome::Aborted,
                reason: Some(reason.clone()),
                place: None,
                rest: None,
                at_ns: now_ns,
            });
        }
        self.stage = if holding {
            Stage::HoldObject
        } else {
            Stage::Idle
        };
        // Where the arms are when the cell runs again.
        self.holding_set = false;
        self.hold_object_on_start = holding;
    }

    /// The tasks waiting, in the order they will run (one awaiting its new check
    /// first).
    fn waiting(&self) -> impl Iterator<Item = &(u64, Validated)> {
        self.awaiting.iter().chain(self.queue.iter())
    }

    /// Where the last task ahead of a new one leaves the object (its validated end),
    /// whether it is still held then, and the arms' joints there; None with no task
    /// ahead.
    fn ahead(&self) -> Option<Ahead<'_>> {
        if let Some((_, t)) = self.waiting().last() {
            return Some((t.end_pose(), !t.request.place, &t.end_q));
        }
        self.current
            .as_ref()
            .map(|c| (c.end_pose, !c.request.place, c.end_q.as_slice()))
    }

    /// Where a new task would pick the object: the request's pose, or where the last
    /// task ahead of it leaves it (a place pose, or held lifted over its last carry
    /// pose), or with nothing ahead where the cell holds it or last put it down.
    pub fn pick_for(&self, request: &TaskRequest) -> Option<Isometry3<f64>> {
        if let Some(p) = request.pick {
            return Some(p.to_isometry());
        }
        match self.ahead() {
            Some((end, _, _)) => Some(end),
            None => self.object,
        }
    }

    /// Whether a task submitted now will start with the object already held (the
    /// last task ahead of it keeps holding, or with none ahead the cell holds it).
    pub fn starts_holding(&self) -> bool {
        match self.ahead() {
            Some((_, held, _)) => held,
            None => matches!(self.stage, Stage::HoldObject),
        }
    }

    /// Every arm's joints where the tasks ahead leave them (None: nothing ahead, or
    /// not known; the arms' joints now are the seeds then).
    pub fn seeds(&self) -> Option<Vec<Vec<f64>>> {
        let (_, _, q) = self.ahead()?;
        (q.len() == self.grasp_offsets.len()).then(|| q.to_vec())
    }

    /// The check the shell is to run again for the next task (take it once).
    pub fn poll_revalidation(&mut self) -> Option<Revalidation> {
        self.revalidation.take()
    }

    /// The next task's check from where the object now is: accepted, it runs from
    /// there; refused, it ends `refused` with check `start_changed`, its detail naming
    /// the check that failed. An answer for a task no longer waiting (cancelled) is
    /// dropped.
    pub fn revalidated(&mut self, now_ns: u64, id: u64, result: Result<Validated, Refusal>) {
        if self.awaiting.as_ref().is_none_or(|(a, _)| *a != id) {
            return;
        }
        self.awaiting = None;
        self.revalidation = None;
        let (d, a) = self.moved;
        match result {
            Ok(task) => {
                self.fresh = Some(id);
                self.queue.push_front((id, task));
            }
            Err(r) => {
                let reason = Refusal {
                    phase: r.phase,
                    waypoint: r.waypoint,
                    arm: r.arm,
                    ..Refusal::new(
                        "start_changed",
                        format!(
                            "the tasks ahead left the object {:.1} mm and {:.3} rad from where this task was checked from; from where it is now, check `{}` fails: {}",
                            d * 1e3,
                            a,
                            r.check,
                            r.detail
                        ),
                    )
                };
                self.end_refused(id, reason, now_ns);
            }
        }
    }

    /// Task `id` ends refused, for `reason`.
    fn end_refused(&mut self, id: u64, reason: Refusal, at_ns: u64) {
        self.end_record(TaskRecord {
            id,
            outcome: TaskOutcome::Refused,
            reason: Some(reason),
            place: None,
            rest: None,
            at_ns,
        });
    }

    /// Records a task that never ran (refused at submission): the id it used up.
    pub fn note_refused(&mut self, at_ns: u64, reason: Refusal) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.end_refused(id, reason, at_ns);
        id
    }

    // ---- the phases ----

    /// After the step at `now_ns` (stage time `t`, s; `running`: the cell runs, not
    /// holds): checks the stage's end and enters the next one.
    pub fn after_step(
        &mut self,
        now_ns: u64,
        t: f64,
        running: bool,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        for id in std::mem::take(&mut self.cancelled_queued) {
            self.end_record(TaskRecord {
                id,
                outcome: TaskOutcome::Cancelled,
                reason: None,
                place: None,
                rest: None,
                at_ns: now_ns,
            });
        }
        if !running {
            self.held = true;
            return;
        }
        let was_held = std::mem::take(&mut self.held);
        if was_held
            && matches!(self.stage, Stage::Carry { .. } | Stage::Lower { .. })
            && let Some(resume) = control::resume_of(&self.stage, t)
        {
            // The hold stopped the reference where the object was; the move's rest
            // goes on from there, from rest and within its limits (the plan's
            // timing would restart it at the speed it had), the internal wrench
            // blending back from the measured one as after any hold.
            if let Some(c) = self.current.as_mut() {
                c.elapsed_before += t;
            }
            let blend = supervisor.resync_blend_s();
            return self.go_on(resume, blend, now_ns, supervisor, state, inputs);
        }
        if let Some(reason) = self.guard_trip.take() {
            return self.abort_braking(reason, now_ns, t, supervisor, state, inputs);
        }
        if let Some(c) = self.pending_control.take()
            && self.apply_control(c, now_ns, t, supervisor, state, inputs)
        {
            return;
        }
        let next = match &self.stage {
            Stage::Idle | Stage::HoldObject => (!self.queue.is_empty()).then_some(Ok(())),
            Stage::Approach { paths } | Stage::OntoGrasp { paths } | Stage::Retreat { paths } => {
                self.arrived(paths, t, inputs)
            }
            Stage::Close => (t >= self.config.gripper_time_s).then_some(Ok(())),
            Stage::Squeeze => self.contact(t, state, inputs),
            Stage::Carry { end, .. } => (t >= end + self.config.settle_s).then_some(Ok(())),
            // A hold during a brake of the object stopped it where it was: the brake
            // is over (its timing would restart it at the speed it had).
            Stage::Braking { end, resume, .. } => {
                (t >= *end || (was_held && resume.law() == Law::Cooperative)).then_some(Ok(()))
            }
            Stage::Paused { .. } => None,
            Stage::Lower { end, weight, .. } => {
                let load = carried_weight(inputs);
                if load < self.config.support_fraction * weight {
                    Some(Ok(()))
                } else if t >= end + self.config.settle_s {
                    Some(Err(Refusal {
                        phase: Some(Phase::Place),
                        ..Refusal::new(
                            "no_support",
                            format!(
                                "the arms still carry {load:.1} N of {weight:.1} N {:.0} mm below the place pose",
                                self.config.press * 1e3
                            ),
                        )
                    }))
                } else {
                    None
                }
            }
            Stage::Settle => (t >= self.config.settle_s).then_some(Ok(())),
            Stage::Unsqueeze => (t >= self.config.squeeze_ramp_s).then_some(Ok(())),
            Stage::Open => (t >= self.config.gripper_time_s).then_some(Ok(())),
        };
        match next {
            None => {}
            Some(Ok(())) => self.advance(now_ns, t, supervisor, state, inputs),
            Some(Err(reason)) => self.abort(now_ns, t, reason, supervisor, state, inputs),
        }
    }

    /// Whether every arm reached its path's end (after the path's time and the
    /// settling); past the arrival timeout, the arm that did not.
    fn arrived(
        &self,
        paths: &[Trajectory],
        t: f64,
        inputs: &[ArmInput],
    ) -> Option<Result<(), Refusal>> {
        let end = paths.iter().map(end_time).fold(0.0, f64::max);
        if t < end + self.config.settle_s {
            return None;
        }
        let off = |i: usize| {
            let w = paths[i].waypoints().last().expect("a waypoint");
            (w.position - inputs[i].pose.translation.vector).norm()
        };
        let worst = (0..paths.len()).max_by(|&a, &b| off(a).total_cmp(&off(b)))?;
        if off(worst) <= self.config.reach_tolerance {
            return Some(Ok(()));
        }
        if t < end + self.config.arrive_timeout_s {
            return None;
        }
        Some(Err(Refusal {
            phase: Some(self.phase()),
            arm: Some(worst as u16),
            ..Refusal::new(
                "not_reached",
                format!(
                    "arm {worst} is {:.1} mm from its pose {:.1} s after its move",
                    off(worst) * 1e3,
                    t - end
                ),
            )
        }))
    }

    /// The squeeze is up: over the end of its settle, every arm must feel its share
    /// of it, else the grasp missed (`contact.rs`). None until the settle is over.
    fn contact(
        &mut self,
        t: f64,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) -> Option<Result<(), Refusal>> {
        let end = self.config.squeeze_ramp_s + self.config.settle_s;
        let window = self.config.contact_window_s.min(self.config.settle_s);
        let c = self.current.as_ref()?;
        if t < end - window {
            self.contact.clear();
            return None;
        }
        let r = state.absolute_pose().rotation.to_rotation_matrix();
        for (w, s) in self.internal.iter_mut().zip(&c.squeeze) {
            *w = rotate6(r.matrix(), s);
        }
        state
            .grasp()
            .from_internal(&self.internal, &mut self.scratch);
        for (i, (share, input)) in self.scratch.iter().zip(inputs).enumerate() {
            let expected = share.fixed_rows::<3>(0).norm();
            let measured = input.wrench.fixed_rows::<3>(0).norm();
            self.contact
                .note(i, measured, expected, self.config.contact_fraction);
        }
        if t < end {
            return None;
        }
        let missing = self.contact.missing();
        self.contact.clear();
        Some(match missing {
            None => Ok(()),
            Some((i, measured, expected)) => Err(Refusal {
                phase: Some(Phase::Grasp),
                arm: Some(i as u16),
                ..Refusal::new(
                    "missed_grasp",
                    format!(
                        "arm {i} feels {measured:.1} N of the {expected:.1} N the squeeze puts on it \
                         (mean over the last {:.0} ms of the settle)",
                        window * 1e3
                    ),
                )
            }),
        })
    }

    /// The current stage is done: enter the next.
    fn advance(
        &mut self,
        now_ns: u64,
        t: f64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        if let Some(c) = self.current.as_mut()
            && !matches!(self.stage, Stage::Braking { .. } | Stage::Paused { .. })
        {
            c.elapsed_before += t;
            // The lowering found the support before the end of its search: the rest
            // of the search was planned and will not run.
            if let Stage::Lower { end, .. } = &self.stage {
                c.planned -= (end + self.config.settle_s - t).max(0.0);
            }
        }
        let stage = std::mem::replace(&mut self.stage, Stage::Idle);
        let next = match stage {
            Stage::Braking {
                why,
                resume,
                end,
                paths,
            } => {
                self.stage = Stage::Braking {
                    why,
                    resume: resume.clone(),
                    end,
                    paths,
                };
                return self.stopped(why, resume, now_ns, supervisor, state, inputs);
            }
            Stage::Paused { resume } => Stage::Paused { resume },
            Stage::Idle => return self.begin(now_ns, false, supervisor, state, inputs),
            Stage::HoldObject => return self.begin(now_ns, true, supervisor, state, inputs),
            Stage::Approach { .. } => {
                let c = self.current.as_ref().expect("a task");
                Stage::OntoGrasp {
                    paths: self.arm_paths(inputs, &c.plan.grasp),
                }
            }
            Stage::OntoGrasp { .. } => {
                self.hold_here(inputs);
                Stage::Close
            }
            Stage::Close => {
                let c = self.current.as_ref().expect("a task");
                let pose = *state.absolute_pose();
                let program =
                    hold_program(&pose, squeeze_up(&c.squeeze, self.config.squeeze_ramp_s));
                self.decide(program, 0.0);
                Stage::Squeeze
            }
            Stage::Squeeze => self.carry_stage(supervisor),
            Stage::Carry { .. } => {
                if let Some(c) = self.current.as_mut()
                    && let Some(s) = c.squeeze_after_carry.take()
                {
                    c.squeeze = s;
                }
                let c = self.current.as_ref().expect("a task");
                if !c.request.place {
                    self.object = Some(self.estimate(inputs));
                    self.finish(now_ns, TaskOutcome::Done, None);
                    Stage::HoldObject
                } else {
                    let from = self.reference_pose(supervisor);
                    let lower = c.plan.lowering(&from);
                    let end = end_time(&lower);
                    let program = (lower.clone(), steady(&c.squeeze));
                    self.decide(program, 0.0);
                    Stage::Lower {
                        end,
                        weight: carried_weight(inputs),
                        path: lower,
                    }
                }
            }
            Stage::Lower { .. } => {
                let c = self.current.as_ref().expect("a task");
                let pose = *state.absolute_pose();
                let program = hold_program(&pose, steady(&c.squeeze));
                self.decide(program, 0.0);
                Stage::Settle
            }
            Stage::Settle => {
                let c = self.current.as_ref().expect("a task");
                let pose = self.reference_pose(supervisor);
                let program =
                    hold_program(&pose, squeeze_down(&c.squeeze, self.config.squeeze_ramp_s));
                self.decide(program, 0.0);
                Stage::Unsqueeze
            }
            Stage::Unsqueeze => {
                let e = self.estimate(inputs);
                self.object = Some(self.on_support(e));
                self.hold_here(inputs);
                Stage::Open
            }
            Stage::Open => {
                let back = Translation3::new(0.0, 0.0, -self.config.approach);
                let targets: Vec<_> = inputs.iter().map(|i| i.pose * back).collect();
                Stage::Retreat {
                    paths: self.arm_paths(inputs, &targets),
                }
            }
            Stage::Retreat { .. } => {
                let (outcome, reason) = self
                    .current
                    .as_ref()
                    .map_or((TaskOutcome::Done, None), |c| (c.outcome, c.reason.clone()));
                self.finish(now_ns, outcome, reason);
                self.hold_here(inputs);
                Stage::Idle
            }
        };
        self.enter(next, now_ns, supervisor, state, inputs);
    }

    /// The carry: from the reference where the grasp left it, up, through the carry
    /// poses lifted, to above the place pose.
    fn carry_stage(&mut self, supervisor: &Supervisor) -> Stage {
        let c = self.current.as_ref().expect("a task");
        let from = self.reference_pose(supervisor);
        let (path, slowdown) = c.plan.carry_from(&c.request, &from);
        let end = end_time(&path);
        let schedule = carry_schedule(&c.squeeze, &c.request.squeeze_changes);
        let mut after = c.squeeze.clone();
        schedule.sample_into(end + 1e3, &mut after);
        let program = (path.clone(), schedule);
        self.decide(program, 0.0);
        if let Some(c) = self.current.as_mut() {
            c.squeeze_after_carry = Some(after);
        }
        Stage::Carry {
            end,
            path,
            slowdown,
        }
    }

    /// Starts the next queued task from idle, or from holding the object (`holding`:
    /// it is carried on from where it is held).
    fn begin(
        &mut self,
        now_ns: u64,
        holding: bool,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        // Until a task starts, the cell stays as it was: idle, or holding the object.
        let waiting = if holding {
            Stage::HoldObject
        } else {
            Stage::Idle
        };
        let Some((id, task)) = self.queue.pop_front() else {
            self.stage = waiting;
            return;
        };
        let pick = if holding {
            *state.absolute_pose()
        } else {
            // Without a pick pose of its own, where the cell measured it last (the
            // task before may have placed it a little off its commanded pose).
            match task.request.pick {
                Some(_) => task.pick,
                None => self.object.unwrap_or(task.pick),
            }
        };
        // Checked from elsewhere (the tasks ahead ended off their plan): checked again
        // from here before anything moves.
        let moved = start_offset(&task.pick, &pick);
        let fresh = self.fresh.take() == Some(id);
        if !fresh
            && (holding != task.holding
                || moved.0 > START_TOLERANCE.0
                || moved.1 > START_TOLERANCE.1)
        {
            self.moved = moved;
            self.revalidation = Some(Revalidation {
                id,
                request: task.request.clone(),
                pick,
                holding,
                moved,
            });
            self.awaiting = Some((id, task));
            self.stage = waiting;
            return;
        }
        let end_pose = task.end_pose();
        let Validated {
            request,
            slowdown,
            end_q,
            ..
        } = task;
        let cfg = &self.config;
        let plan = Plan::new(
            &request,
            pick,
            &self.grasp_offsets,
            (cfg.approach, cfg.press, cfg.place_slowdown),
            &slowdown,
        );
        let squeeze = if request.squeeze.is_empty() {
            self.config.default_squeeze.clone()
        } else {
            request.squeeze.iter().map(|s| Vector6::from(*s)).collect()
        };
        let approach = self.arm_paths(inputs, &plan.pre_grasp);
        let onto = timed_path(
            &plan.pre_grasp[0],
            &[plan.grasp[0]],
            &self.config.arm_limits,
        );
        // The phases it runs, each move with its settling: onto the pre-grasp and the
        // grasp, close, squeeze (not when it starts holding); the carry; the lowering,
        // the settling, the unsqueeze, the opening and the retreat (when it places).
        let cfg = &self.config;
        let grasp = paths_end(&approach)
            + end_time(&onto)
            + 2.0 * cfg.settle_s
            + cfg.gripper_time_s
            + cfg.squeeze_ramp_s
            + cfg.settle_s;
        let carry = end_time(&plan.carry) + cfg.settle_s;
        let place = end_time(&plan.lower)
            + cfg.settle_s
            + cfg.squeeze_ramp_s
            + cfg.gripper_time_s
            + end_time(&onto)
            + cfg.settle_s;
        let planned =
            if holding { 0.0 } else { grasp } + carry + if request.place { place } else { 0.0 };
        self.current = Some(Current {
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
        });
        if holding {
            let carry = self.carry_stage(supervisor);
            self.enter(carry, now_ns, supervisor, state, inputs);
        } else {
            let approach = Stage::Approach { paths: approach };
            self.enter(approach, now_ns, supervisor, state, inputs);
        }
    }

    /// Aborts the running task safely: an object held together is kept held where it
    /// is (the cell then holds it); a grasp that missed lets go and retreats.
    fn abort(
        &mut self,
        now_ns: u64,
        t: f64,
        reason: Refusal,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        if let Some(c) = self.current.as_mut() {
            c.elapsed_before += t;
            c.outcome = TaskOutcome::Aborted;
            c.reason = Some(reason.clone());
        }
        match self.stage.law() {
            Law::Cooperative if reason.check != "missed_grasp" => {
                let pose = *state.absolute_pose();
                let program = hold_program(&pose, steady(&self.squeeze_now()));
                self.decide(program, 0.0);
                self.finish(now_ns, TaskOutcome::Aborted, Some(reason));
                self.enter(Stage::HoldObject, now_ns, supervisor, state, inputs);
            }
            Law::Cooperative => {
                // Nothing is held together: open and back off.
                self.hold_here(inputs);
                self.enter(Stage::Open, now_ns, supervisor, state, inputs);
            }
            Law::PerArm => {
                self.finish(now_ns, TaskOutcome::Aborted, Some(reason));
                self.hold_here(inputs);
                self.enter(Stage::Idle, now_ns, supervisor, state, inputs);
            }
        }
    }

    fn enter(
        &mut self,
        stage: Stage,
        now_ns: u64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        let law = stage.law();
        if law == Law::PerArm {
            // The supervisor's clock restarts for the stage; its reference is unused.
            let pose = *state.absolute_pose();
            let program = hold_program(&pose, steady(&vec![Vector6::zeros(); self.internal.len()]));
            self.decide(program, 0.0);
        }
        self.decided.watching = Some(law == Law::Cooperative);
        let over = self.over_limits(&stage);
        let stage = match stage {
            s if self.pause_pending && over.is_none() => self.pause_at_start(s, supervisor, inputs),
            s => s,
        };
        self.stage = stage;
        if let Some(reason) = over {
            // Before the first step of the move: nothing has moved along it.
            return self.abort(now_ns, 0.0, reason, supervisor, state, inputs);
        }
        if let Some(c) = &self.current {
            self.news.push_back(TaskNews::Phase {
                id: c.id,
                phase: self.stage.phase(),
            });
        }
    }

    /// A pause asked while nothing moved: a move about to start is paused at its
    /// start instead (at rest: nothing to brake).
    fn pause_at_start(
        &mut self,
        stage: Stage,
        supervisor: &Supervisor,
        inputs: &[ArmInput],
    ) -> Stage {
        // At a move's start nothing of it is behind (t = 0).
        let Some(resume) = control::resume_of(&stage, 0.0) else {
            return stage;
        };
        self.pause_pending = false;
        if resume.law() == Law::Cooperative {
            let here = self.reference_pose(supervisor);
            let program = hold_program(&here, steady(&self.squeeze_now()));
            self.decide(program, 0.0);
        } else {
            self.hold_here(inputs);
        }
        Stage::Paused { resume }
    }

    fn finish(&mut self, now_ns: u64, outcome: TaskOutcome, reason: Option<Refusal>) {
        let Some(c) = self.current.take() else {
            return;
        };
        let place = c.request.place.then_some(c.plan.place);
        let rest = self.object.filter(|_| outcome == TaskOutcome::Done);
        self.end_record(TaskRecord {
            id: c.id,
            outcome,
            reason,
            place,
            rest,
            at_ns: now_ns,
        });
    }

    fn end_record(&mut self, r: TaskRecord) {
        self.news.push_back(TaskNews::Ended(Box::new(r.clone())));
        if self.ended.len() >= ENDED_KEPT {
            self.ended.pop_front();
        }
        self.ended.push_back(r);
    }

    /// The guard of a moving stage about to start, independent of validation: its
    /// reference within the task's and the cell's bounds (the object), or the arms'
    /// own (each arm's move); the reason to abort if not.
    fn over_limits(&self, stage: &Stage) -> Option<Refusal> {
        let c = self.current.as_ref()?;
        let cell = &self.config.cell_limits;
        let (paths, limits, arm) = match stage {
            Stage::Carry { path, .. } => (
                std::slice::from_ref(path),
                tighter(&c.request.limits, cell),
                false,
            ),
            Stage::Lower { path, .. } => (
                std::slice::from_ref(path),
                tighter(&c.plan.slow, cell),
                false,
            ),
            Stage::Approach { paths } | Stage::OntoGrasp { paths } | Stage::Retreat { paths } => {
                (paths.as_slice(), self.config.arm_limits, true)
            }
            _ => return None,
        };
        paths.iter().enumerate().find_map(|(i, p)| {
            let why = broken_bound(p, &limits)?;
            Some(Refusal {
                phase: Some(stage.phase()),
                arm: arm.then_some(i as u16),
                ..Refusal::new(
                    "over_limit",
                    if arm {
                        format!("arm {i}'s planned move: {why}")
                    } else {
                        format!("the object's planned path: {why}")
                    },
                )
            })
        })
    }

    /// The guard each step, before [`after_step`](Self::after_step): the joint
    /// speeds this step's reference asks of every arm — q̇ = J⁺ v for its tool's
    /// reference twist v (the object's reference moved to the grasp, or the arm's
    /// own), J its latest Jacobian (`jacobians(i)`: 6 × n, row-major) — within each
    /// joint's limit (`TaskConfig::joint_speed_limits`). Over one, the task brakes to
    /// a stop and is aborted `over_limit`, naming the arm and joint. A brake, a hold
    /// or a singular J (the supervisor's business) is not checked.
    pub fn guard_joints<'a>(
        &mut self,
        t: f64,
        supervisor: &Supervisor,
        arms: usize,
        jacobians: impl Fn(usize) -> Option<&'a [f64]>,
    ) {
        if self.guard_trip.is_some()
            || self.current.is_none()
            || self.config.joint_speed_limits.len() != arms
        {
            return;
        }
        let moving = matches!(
            self.stage,
            Stage::Approach { .. }
                | Stage::OntoGrasp { .. }
                | Stage::Retreat { .. }
                | Stage::Carry { .. }
                | Stage::Lower { .. }
        );
        if !moving {
            return;
        }
        let r = supervisor.reference();
        let rot = r.orientation;
        for i in 0..arms {
            let Some(jac) = jacobians(i) else {
                continue;
            };
            let twist = if self.stage.law() == Law::PerArm {
                self.arm_reference(i, t).twist
            } else {
                let w = r.twist.fixed_rows::<3>(3).into_owned();
                let arm = rot * self.grasp_offsets[i].translation.vector;
                let v = r.twist.fixed_rows::<3>(0) + w.cross(&arm);
                Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
            };
            let limits = &self.config.joint_speed_limits[i];
            let n = limits.len();
            if jac.len() != 6 * n {
                continue;
            }
            self.rates.resize(n, 0.0);
            if arm_dynamics::min_norm_joint_rates(
                n,
                |row, k| jac[row * n + k],
                &twist,
                &mut self.rates,
            )
            .is_none()
            {
                continue;
            }
            let over = (0..n).find(|&k| self.rates[k].abs() > limits[k] * (1.0 + 1e-9));
            if let Some(k) = over {
                self.guard_trip = Some(Refusal {
                    phase: Some(self.phase()),
                    arm: Some(i as u16),
                    ..Refusal::new(
                        "over_limit",
                        format!(
                            "the reference would turn arm {i}'s joint {k} at {:.3}, above its limit {:.3}",
                            self.rates[k].abs(),
                            limits[k]
                        ),
                    )
                });
                return;
            }
        }
    }

    /// Every arm holds where it is now.
    fn hold_here(&mut self, inputs: &[ArmInput]) {
        for (h, i) in self.holds.iter_mut().zip(inputs) {
            *h = ArmReference::at(i.pose);
        }
    }

    /// Per arm, a path from where it is to `targets[i]`, all lasting as long as the
    /// longest (the arms arrive together).
    fn arm_paths(&self, inputs: &[ArmInput], targets: &[Isometry3<f64>]) -> Vec<Trajectory> {
        let from: Vec<_> = inputs.iter().map(|i| i.pose).collect();
        self.paths_between(&from, targets)
    }

    /// Per arm, a path from `from[i]` to `targets[i]`, all as long as the longest.
    fn paths_between(
        &self,
        from: &[Isometry3<f64>],
        targets: &[Isometry3<f64>],
    ) -> Vec<Trajectory> {
        let paths: Vec<_> = from
            .iter()
            .zip(targets)
            .map(|(f, g)| timed_path(f, &[*g], &self.config.arm_limits))
            .collect();
        let end = paths_end(&paths);
        paths
            .into_iter()
            .map(|p| {
                let mut w = p.waypoints().to_vec();
                if let Some(last) = w.last_mut().filter(|_| end > 0.0) {
                    last.time = end;
                }
                if w.len() == 1 {
                    w[0].time = 0.0;
                }
                Trajectory::new(w, crate::law::trajectory::Timing::MinimumJerk)
                    .expect("times increase")
            })
            .collect()
    }
}

/// How far `b` is from `a`: distance, m, and angle, rad.
fn start_offset(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = coop_protocol::task::PlaceError::of(a, b);
    (d.position, d.angle)
}

/// The smaller of two limits, bound by bound.
fn tighter(a: &MotionLimits, b: &MotionLimits) -> MotionLimits {
    MotionLimits {
        speed: a.speed.min(b.speed),
        acceleration: a.acceleration.min(b.acceleration),
        angular_speed: a.angular_speed.min(b.angular_speed),
        angular_acceleration: a.angular_acceleration.min(b.angular_acceleration),
    }
}

/// The first bound `path`'s reference would break, in words (a relative margin of
/// 1e-9 absorbs rounding).
fn broken_bound(path: &Trajectory, limits: &MotionLimits) -> Option<String> {
    let peaks = path.peak_rates();
    let bounds = [
        ("speed", limits.speed, "m/s"),
        ("acceleration", limits.acceleration, "m/s²"),
        ("angular speed", limits.angular_speed, "rad/s"),
        (
            "angular acceleration",
            limits.angular_acceleration,
            "rad/s²",
        ),
    ];
    peaks
        .iter()
        .zip(bounds)
        // NaN is over every bound.
        .find(|(p, (_, b, _))| {
            !matches!(
                (**p).partial_cmp(&(b * (1.0 + 1e-9))),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            )
        })
        .map(|(p, (name, b, unit))| format!("its {name} would reach {p:.3} {unit}, above {b:.3}"))
}

/// The longest of `paths`, s.
fn paths_end(paths: &[Trajectory]) -> f64 {
    paths.iter().map(end_time).fold(0.0, f64::max)
}

/// Holding `pose` while the internal wrench follows `internal`: a supervisor program.
fn hold_program(
    pose: &Isometry3<f64>,
    internal: InternalSchedule,
) -> (Trajectory, InternalSchedule) {
    (
        Trajectory::hold(pose.translation.vector, pose.rotation),
        internal,
    )
}

/// A waypoint's pose.
fn waypoint_pose(w: &crate::law::trajectory::Waypoint) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(w.position), w.orientation)
}

/// Where each of `paths` ends.
fn path_ends(paths: &[Trajectory]) -> Vec<Isometry3<f64>> {
    paths
        .iter()
        .map(|p| waypoint_pose(p.waypoints().last().expect("a waypoint")))
        .collect()
}

fn reference_pose(r: &Reference) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(r.position), r.orientation)
}

/// The weight the arms carry: the downward pull of the object on them, N.
fn carried_weight(inputs: &[ArmInput]) -> f64 {
    -inputs.iter().map(|i| i.wrench[2]).sum::<f64>()
}

/// The squeeze held constant.
fn steady(squeeze: &[Vector6<f64>]) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .map(|p| change(p, 0.0, squeeze[p]))
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// The carry's internal schedule: the squeeze, then the task's changes.
fn carry_schedule(
    squeeze: &[Vector6<f64>],
    changes: &[coop_protocol::task::SqueezeChange],
) -> InternalSchedule {
    let mut all: Vec<InternalChange> = (0..squeeze.len())
        .map(|p| change(p, 0.0, squeeze[p]))
        .collect();
    for c in changes {
        for (p, w) in c.squeeze.iter().enumerate() {
            all.push(InternalChange {
                time: c.at,
                ramp: c.ramp,
                pair: Some(p),
                wrench: Vector6::from(*w),
            });
        }
    }
    InternalSchedule::new(squeeze.len(), all).expect("validated: pairs in range")
}

/// From zero up to the squeeze over `ramp_s`.
fn squeeze_up(squeeze: &[Vector6<f64>], ramp_s: f64) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .map(|p| change(p, ramp_s, squeeze[p]))
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// From the squeeze down to zero over `ramp_s`.
fn squeeze_down(squeeze: &[Vector6<f64>], ramp_s: f64) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .flat_map(|p| {
            [
                change(p, 0.0, squeeze[p]),
                change(p, ramp_s, Vector6::zeros()),
            ]
        })
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// Pair `pair`'s internal wrench to `wrench` over `ramp` from stage time 0.
fn change(pair: usize, ramp: f64, wrench: Vector6<f64>) -> InternalChange {
    InternalChange {
        time: 0.0,
        ramp,
        pair: Some(pair),
        wrench,
    }
}
