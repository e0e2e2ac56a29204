//! Cancel, pause and resume. A request is taken at once (accepted or refused with a
//! reason) and acted on at the next step, in the runner's order: a moving phase
//! brakes to a stop within its deceleration limit (the carry's for the object, the
//! arms' own for their moves), keeping the squeeze; then a pause holds there until
//! resumed (the rest of the move re-planned from where it stopped), and a cancel
//! holds the object where it stopped (or, before the grasp, every arm where it is).
//! A pause asked while nothing moves (closing, squeezing, settling, opening) takes
//! effect when the next move would start.

use coop_protocol::task::{Phase, Refusal, TaskOutcome};
use nalgebra::Isometry3;

use super::moves::{Control, Law, Resume, Stop};
use super::programs::{hold_program, path_ends, paths_end, steady, waypoint_pose};
use super::{Stage, TaskRunner};
use crate::core::supervisor::Supervisor;
use crate::law::arm_input::ArmInput;
use crate::law::cooperative_state::CooperativeState;
use crate::law::trajectory::Trajectory;
use crate::task::plan::{Leg, end_time, legs_path};

/// What a moving stage resumes with, if stopped at stage time `t` (the carry's poses
/// still ahead of `t`); None for a stage that does not move.
pub(super) fn resume_of(stage: &Stage, t: f64) -> Option<Resume> {
    Some(match stage {
        Stage::Approach { paths } => Resume::Arms {
            phase: Phase::Approach,
            poses: poses_ahead(paths, t),
            onto_grasp: false,
        },
        Stage::OntoGrasp { paths } => Resume::Arms {
            phase: Phase::Grasp,
            poses: poses_ahead(paths, t),
            onto_grasp: true,
        },
        Stage::Carry { path, slowdown, .. } => Resume::Carry {
            legs: legs_ahead(path, slowdown, t),
        },
        Stage::Lower { weight, .. } => Resume::Lower { weight: *weight },
        // A calibration only brakes to be cancelled (it cannot pause: it measures
        // on its own timing).
        Stage::Survey {
            path: Some(path),
            slowdown,
            ..
        } => Resume::Carry {
            legs: legs_ahead(path, slowdown, t),
        },
        Stage::Survey { paths, .. } => Resume::Arms {
            phase: Phase::Calibrate,
            poses: poses_ahead(paths, t),
            onto_grasp: false,
        },
        _ => return None,
    })
}

/// The legs of the object's `path` still ahead of stage time `t`, each as slow as
/// its `slowdown`.
fn legs_ahead(path: &Trajectory, slowdown: &[f64], t: f64) -> Vec<Leg> {
    path.waypoints()
        .iter()
        .zip(slowdown)
        .filter(|(w, _)| w.time > t)
        .map(|(w, &slowdown)| Leg {
            to: waypoint_pose(w),
            given: None,
            slowdown,
        })
        .collect()
}

/// Per path, the poses it still passes through after stage time `t` (its end at
/// least): a move planned around something resumes along its plan, not straight.
fn poses_ahead(paths: &[Trajectory], t: f64) -> Vec<Vec<Isometry3<f64>>> {
    paths
        .iter()
        .zip(path_ends(paths))
        .map(|(p, end)| {
            let w = p.waypoints();
            let mut ahead: Vec<_> = w[..w.len() - 1]
                .iter()
                .filter(|w| w.time > t)
                .map(waypoint_pose)
                .collect();
            ahead.push(end);
            ahead
        })
        .collect()
}

impl TaskRunner {
    /// Asks `control` of task `id` (None: the running one). Accepted: it acts at the
    /// next step; refused: why (nothing changes).
    pub fn control(&mut self, control: Control, id: Option<u64>) -> Result<(), Refusal> {
        let running = self.current.as_ref().map(|c| c.id);
        let id = id.or(running);
        let Some(id) = id else {
            return Err(Refusal::new("nothing_running", "no task is running"));
        };
        if Some(id) != running {
            if control == Control::Cancel && self.awaiting.as_ref().is_some_and(|(a, _)| *a == id) {
                self.awaiting = None;
                self.revalidation = None;
                self.cancelled_queued.push(id);
                return Ok(());
            }
            if control == Control::Cancel
                && let Some(k) = self.queue.iter().position(|(q, _)| *q == id)
            {
                self.queue.remove(k);
                self.cancelled_queued.push(id);
                return Ok(());
            }
            return Err(Refusal::new(
                "unknown_task",
                format!("task {id} is neither running nor queued"),
            ));
        }
        // Paused, braking to pause, or a pause not yet acted on: one pause.
        let paused = self.paused() || self.pending_control == Some(Control::Pause);
        match control {
            Control::Pause if self.current.as_ref().is_some_and(|c| c.survey.is_some()) => {
                return Err(Refusal::new(
                    "not_pausable",
                    format!(
                        "task {id} is a calibration: it measures on its own timing; cancel it and submit it again"
                    ),
                ));
            }
            Control::Pause if paused => {
                return Err(Refusal::new(
                    "already_paused",
                    format!("task {id} is paused"),
                ));
            }
            Control::Resume if self.pending_control == Some(Control::Pause) => {
                // The pause was not acted on yet: the two cancel out.
                self.pending_control = None;
                return Ok(());
            }
            Control::Resume if !paused => {
                return Err(Refusal::new(
                    "not_paused",
                    format!("task {id} is not paused"),
                ));
            }
            Control::Cancel
                if self
                    .current
                    .as_ref()
                    .is_some_and(|c| c.outcome == TaskOutcome::Cancelled) =>
            {
                return Err(Refusal::new(
                    "already_cancelled",
                    format!("task {id} is being cancelled"),
                ));
            }
            _ => {}
        }
        self.pending_control = Some(control);
        Ok(())
    }

    /// The stage's `t` seconds count as done (its time restarts with the brake; a
    /// pause's waiting never counts).
    fn count_done(&mut self, t: f64) {
        if let Some(c) = self.current.as_mut() {
            c.elapsed_before += t;
        }
    }

    /// Whether the running task is paused (or will pause at its next move).
    pub fn paused(&self) -> bool {
        matches!(
            self.stage,
            Stage::Paused { .. }
                | Stage::Braking {
                    why: Stop::Pause,
                    ..
                }
        ) || self.pause_pending
    }

    /// Acts on a pending control at stage time `t`. True: it changed the stage.
    pub(super) fn apply_control(
        &mut self,
        control: Control,
        now_ns: u64,
        t: f64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) -> bool {
        match control {
            Control::Resume => {
                self.pause_pending = false;
                if let Stage::Braking {
                    why: Stop::Pause, ..
                } = self.stage
                {
                    // Still braking to the pause: resume once stopped.
                    self.pending_control = Some(Control::Resume);
                    return false;
                }
                let Stage::Paused { resume } = std::mem::replace(&mut self.stage, Stage::Idle)
                else {
                    return false;
                };
                self.go_on(resume, 0.0, now_ns, supervisor, state, inputs);
                true
            }
            Control::Pause => {
                let braking = self.brake_to_stop(Stop::Pause, now_ns, t, supervisor, state, inputs);
                if !braking {
                    // Nothing moves now: it takes effect when the next move starts.
                    self.pause_pending = true;
                }
                braking
            }
            Control::Cancel => {
                self.pause_pending = false;
                if let Some(c) = self.current.as_mut() {
                    c.outcome = TaskOutcome::Cancelled;
                }
                if self.brake_to_stop(Stop::Cancel, now_ns, t, supervisor, state, inputs) {
                    return true;
                }
                match std::mem::replace(&mut self.stage, Stage::Idle) {
                    Stage::Paused { resume } => {
                        self.stage = Stage::Paused {
                            resume: resume.clone(),
                        };
                        self.stopped(Stop::Cancel, resume, now_ns, supervisor, state, inputs);
                        true
                    }
                    Stage::Close | Stage::Squeeze | Stage::Relax { .. } => {
                        // Not holding yet: let go and back off.
                        self.hold_here(inputs);
                        self.enter(Stage::Open, now_ns, supervisor, state, inputs);
                        true
                    }
                    // Placing or releasing: finish putting it down (the safe end).
                    other => {
                        self.stage = other;
                        false
                    }
                }
            }
        }
    }

    /// The guard found the reference over a limit at stage time `t`: the task brakes
    /// to a stop as a cancel would (the object held where it stops) and ends
    /// `aborted` with `reason`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn abort_braking(
        &mut self,
        reason: Refusal,
        now_ns: u64,
        t: f64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        self.pause_pending = false;
        if let Some(c) = self.current.as_mut() {
            c.outcome = TaskOutcome::Aborted;
            c.reason = Some(reason.clone());
        }
        if !self.brake_to_stop(Stop::Cancel, now_ns, t, supervisor, state, inputs) {
            self.abort(now_ns, t, reason, supervisor, state, inputs);
        }
    }

    /// Brakes the moving stage at stage time `t` to a stop for `why` (the object
    /// held where it stops); false when nothing moves.
    fn brake_to_stop(
        &mut self,
        why: Stop,
        now_ns: u64,
        t: f64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) -> bool {
        let Some((resume, paths, end)) = self.interrupt(why, t, supervisor) else {
            return false;
        };
        self.count_done(t);
        self.brake(why, resume, paths, end, now_ns, supervisor, state, inputs);
        true
    }

    /// The braking of the moving stage at `t`: what to resume, the per-arm braking
    /// paths (empty: the object brakes), and the brake's end. None if nothing moves.
    fn interrupt(
        &self,
        why: Stop,
        t: f64,
        supervisor: &Supervisor,
    ) -> Option<(Resume, Vec<Trajectory>, f64)> {
        let arm_brakes = |paths: &[Trajectory]| -> Vec<Trajectory> {
            (0..paths.len())
                .map(|i| {
                    let r = self.arm_reference(i, t);
                    let l = &self.config.arm_limits;
                    Trajectory::braking(
                        r.pose.translation.vector,
                        r.pose.rotation,
                        r.twist,
                        l.acceleration,
                        l.angular_acceleration,
                    )
                })
                .collect()
        };
        if let (
            Stage::Braking {
                resume, paths, end, ..
            },
            Stop::Cancel,
        ) = (&self.stage, why)
        {
            // A cancel while braking to pause turns into a cancel of the same stop.
            return Some((resume.clone(), paths.clone(), *end - t.min(*end)));
        }
        let resume = resume_of(&self.stage, t)?;
        match &self.stage {
            Stage::Approach { paths }
            | Stage::OntoGrasp { paths }
            | Stage::Survey {
                paths, path: None, ..
            } => {
                let brakes = arm_brakes(paths);
                let end = paths_end(&brakes);
                Some((resume, brakes, end))
            }
            _ => Some((resume, Vec::new(), self.object_brake_end(supervisor))),
        }
    }
    /// How long the object's brake from the reference now takes.
    fn object_brake_end(&self, supervisor: &Supervisor) -> f64 {
        end_time(&self.object_brake(supervisor))
    }

    fn object_brake(&self, supervisor: &Supervisor) -> Trajectory {
        // Braked from the reference of the step (no program decided before it).
        debug_assert!(self.decided.program.is_none());
        let r = supervisor.reference();
        let l = self
            .current
            .as_ref()
            .map_or(self.config.arm_limits, |c| c.request.limits);
        Trajectory::braking(
            r.position,
            r.orientation,
            r.twist,
            l.acceleration,
            l.angular_acceleration,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn brake(
        &mut self,
        why: Stop,
        resume: Resume,
        paths: Vec<Trajectory>,
        end: f64,
        now_ns: u64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        if paths.is_empty() {
            // The squeeze in effect now is kept (a schedule's later changes dropped).
            debug_assert!(self.decided.program.is_none());
            let squeeze = supervisor.reference().internal.clone();
            if let Some(c) = self.current.as_mut() {
                c.squeeze = squeeze.clone();
                c.squeeze_after_carry = None;
            }
            let program = (self.object_brake(supervisor), steady(&squeeze));
            self.decide(program, 0.0);
        }
        let stage = Stage::Braking {
            why,
            resume,
            paths,
            end,
        };
        self.enter(stage, now_ns, supervisor, state, inputs);
    }

    /// A brake has stopped: pause there, or end the cancelled task holding.
    pub(super) fn stopped(
        &mut self,
        why: Stop,
        resume: Resume,
        now_ns: u64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        let law = resume.law();
        if law == Law::PerArm {
            self.hold_here_on_reference(inputs);
        } else {
            let stop = self.reference_pose(supervisor);
            let program = hold_program(&stop, steady(&self.squeeze_now()));
            self.decide(program, 0.0);
        }
        match why {
            Stop::Pause => self.enter(Stage::Paused { resume }, now_ns, supervisor, state, inputs),
            Stop::Cancel => {
                // A cancel, or an abort by the guard (which brakes like one).
                let (outcome, reason) = self
                    .current
                    .as_ref()
                    .map_or((TaskOutcome::Cancelled, None), |c| {
                        (c.outcome, c.reason.clone())
                    });
                self.finish(now_ns, outcome, reason);
                let next = if law == Law::Cooperative {
                    Stage::HoldObject
                } else {
                    Stage::Idle
                };
                self.enter(next, now_ns, supervisor, state, inputs);
            }
        }
    }

    /// The arms hold where their braking ended (their references, not the measured
    /// poses: no jump).
    fn hold_here_on_reference(&mut self, inputs: &[ArmInput]) {
        let t_end = match &self.stage {
            Stage::Braking { end, .. } => *end,
            _ => 0.0,
        };
        let refs: Vec<_> = (0..inputs.len())
            .map(|i| self.arm_reference(i, t_end + 1.0))
            .collect();
        for (h, r) in self.holds.iter_mut().zip(refs) {
            *h = crate::law::arm_law::ArmReference::at(r.pose);
        }
    }

    /// Resumes a paused move from where it stopped.
    /// `blend_s` > 0 (coming back from a hold): the desired internal wrench starts at
    /// the measured one and blends into the squeeze over that time, as the hold's own
    /// rejoin would.
    pub(super) fn go_on(
        &mut self,
        resume: Resume,
        blend_s: f64,
        now_ns: u64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        let next = match resume {
            Resume::Arms {
                poses, onto_grasp, ..
            } => {
                let paths = self.arm_paths_from_holds(&poses);
                if onto_grasp {
                    Stage::OntoGrasp { paths }
                } else {
                    Stage::Approach { paths }
                }
            }
            Resume::Carry { legs } => {
                let c = self.current.as_ref().expect("a task");
                let from = self.reference_pose(supervisor);
                let (path, slowdown) = legs_path(&from, &legs, &c.request.limits);
                let end = end_time(&path);
                let program = (path.clone(), steady(&c.squeeze));
                self.decide(program, blend_s);
                Stage::Carry {
                    end,
                    path,
                    slowdown,
                }
            }
            Resume::Lower { weight } => {
                let c = self.current.as_ref().expect("a task");
                let from = self.reference_pose(supervisor);
                let lower = c.plan.lowering(&from);
                let end = end_time(&lower);
                let program = (lower.clone(), steady(&c.squeeze));
                self.decide(program, blend_s);
                Stage::Lower {
                    end,
                    weight,
                    path: lower,
                }
            }
        };
        self.enter(next, now_ns, supervisor, state, inputs);
    }

    /// Per arm, a path from its hold through `poses[i]`, the arms together.
    fn arm_paths_from_holds(&self, poses: &[Vec<Isometry3<f64>>]) -> Vec<Trajectory> {
        let from: Vec<_> = self.holds.iter().map(|h| h.pose).collect();
        self.paths_through(&from, poses)
    }
}
