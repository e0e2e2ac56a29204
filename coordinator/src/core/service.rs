//! The core as a service: the task runner after each step, and the task requests
//! and controls a shell hands it (validated off the loop's thread).
//!
//! Part of `impl CoordinatorCore`: for `core.rs`, `run_tasks` (after each step) and
//! the inputs `submit_task`, `control_task`, `revalidated` (reached through
//! `handle`); for a shell, `validation_input` and `poll_revalidation`; inside,
//! `arm_joints` and `drain_task_news`.

use coop_protocol::CellMode;
use coop_protocol::calibration::CalibrationReport;
use coop_protocol::task::{Refusal, TaskReply, TaskRequest};

use super::{CoordinatorCore, EVENT_QUEUE};
use crate::core::arms::Unfit;
use crate::core::events::Event;
use crate::task::runner::TaskNews;

/// Why a coordinator running its scenario's scripted task takes no task requests.
fn not_a_service() -> Refusal {
    Refusal::new(
        "not_a_service",
        "this coordinator runs its scenario's scripted task",
    )
}

impl CoordinatorCore {
    /// After a step: the task runner checks its phase and moves on; its news become
    /// events.
    pub(super) fn run_tasks(&mut self, now_ns: u64) {
        let Some(r) = self.runner.as_mut() else {
            return;
        };
        let running = self.supervisor.mode() == CellMode::Running;
        let t = self.supervisor.task_time();
        if let Some((arm, why @ Unfit::CommandsRefused { for_ns, .. })) = self.unfit
            && !running
        {
            let after = self.config.timing.refused_after_ns as f64 * 1e-9;
            if for_ns as f64 * 1e-9 >= after + r.refused_abort_s() {
                r.abort_all(now_ns, Refusal::new("commands_refused", why.describe(arm)));
            }
        }
        if running {
            let arms = &self.arms;
            r.guard_joints(t, &self.supervisor, arms.len(), |i| {
                arms[i].latest.as_ref().map(|s| s.jacobian.as_slice())
            });
        }
        let arms = &self.arms;
        r.observe_wrists(|i| arms[i].latest.as_ref().and_then(|s| s.wrist));
        let (supervisor, estimate) = (&self.supervisor, self.controller.state());
        r.after_step(
            now_ns,
            t,
            running,
            supervisor,
            estimate,
            self.inputs.inputs(),
        );
        self.apply_decisions(now_ns);
        self.drain_task_news(now_ns);
    }

    /// Applies what the task runner decided: its program to the supervisor (blended
    /// from this evaluation's estimate), whether the envelope is watched.
    pub(super) fn apply_decisions(&mut self, now_ns: u64) {
        let Some(r) = self.runner.as_mut() else {
            return;
        };
        let decided = r.take_decisions();
        if let Some((program, blend_s)) = decided.program {
            let estimate = self.controller.state();
            self.supervisor
                .set_program(now_ns, program, blend_s, estimate);
        }
        if let Some(watching) = decided.watching {
            self.supervisor.set_watching(watching);
        }
    }

    /// Cancel, pause or resume task `id` (None: the running one), asked at `now_ns`:
    /// accepted (it acts at the next step) or refused with why.
    pub(super) fn control_task(
        &mut self,
        _now_ns: u64,
        control: crate::task::Control,
        id: Option<u64>,
    ) -> TaskReply {
        let result = match self.runner.as_mut() {
            Some(r) => r.control(control, id),
            None => Err(not_a_service()),
        };
        let running = self.task_progress().map(|p| p.id);
        match result {
            Ok(()) => TaskReply::accepted(id.or(running), None),
            Err(refusal) => TaskReply::refused(id, refusal),
        }
    }

    /// What validating `request` needs: where it picks the object, every arm's latest
    /// joint positions (the seeds of the inverse kinematics) and whether it starts
    /// with the object held; or why there is nothing to validate against.
    pub fn validation_input(
        &self,
        request: &TaskRequest,
    ) -> Result<crate::task::ValidationInput, Refusal> {
        let Some(r) = &self.runner else {
            return Err(not_a_service());
        };
        let Some(q) = self.arm_joints() else {
            return Err(Refusal::new(
                "cell_starting",
                "not every arm has reported yet",
            ));
        };
        // Seeded where the tasks ahead leave the arms (their inverse kinematics'
        // branch), else where the arms are.
        let q = r.seeds().unwrap_or(q);
        let pick = r.pick_for(request).ok_or_else(|| {
            Refusal::new(
                "pick_unknown",
                "the request names no pick pose and the cell does not know where the object lies",
            )
        })?;
        Ok(crate::task::ValidationInput {
            pick,
            q,
            holding: r.starts_holding(),
            obstacles: self.obstacles.clone(),
            world: self.world,
            payload: self.measured_payload,
        })
    }

    /// Every arm's latest joint positions (None until every arm reported).
    pub(super) fn arm_joints(&self) -> Option<Vec<Vec<f64>>> {
        self.arms
            .iter()
            .map(|a| a.latest.as_ref().map(|s| s.q.clone()))
            .collect()
    }

    /// A queued task to validate again before it runs, because the tasks ahead left
    /// the object elsewhere than it was checked from (take it once; answer with
    /// [`revalidated`](Self::revalidated)): its id, request and what to check it from
    /// (the object where it is, the arms' joints now).
    pub fn poll_revalidation(
        &mut self,
    ) -> Option<(u64, TaskRequest, crate::task::ValidationInput)> {
        let q = self.arm_joints()?;
        let r = self.runner.as_mut()?.poll_revalidation()?;
        Some((
            r.id,
            r.request,
            crate::task::ValidationInput {
                pick: r.pick,
                q,
                holding: r.holding,
                obstacles: self.obstacles.clone(),
                world: self.world,
                payload: self.measured_payload,
            },
        ))
    }

    /// The new check of queued task `id` at `now_ns` (see
    /// [`poll_revalidation`](Self::poll_revalidation)): accepted, it runs from where
    /// the object is; refused, it ends `refused` (`start_changed`) and the next runs.
    pub(super) fn revalidated(
        &mut self,
        now_ns: u64,
        id: u64,
        task: Result<crate::task::Validated, Refusal>,
    ) {
        if let Some(r) = self.runner.as_mut() {
            r.revalidated(now_ns, id, task);
            self.drain_task_news(now_ns);
        }
    }

    /// The runner's news as events.
    fn drain_task_news(&mut self, now_ns: u64) {
        let Some(r) = self.runner.as_mut() else {
            return;
        };
        while let Some(news) = r.poll_news() {
            let e = match news {
                TaskNews::Phase { id, phase } => Event::TaskPhase {
                    at_ns: now_ns,
                    id,
                    phase,
                },
                TaskNews::Ended(record) => {
                    if let Some(CalibrationReport::Payload(p)) = &record.calibration {
                        self.measured_payload = Some(p.mass);
                    }
                    Event::TaskEnded { record }
                }
            };
            if self.events.len() >= EVENT_QUEUE {
                self.events.pop_front();
                self.stats.events_left_out += 1;
            }
            self.events.push_back(e);
        }
    }

    /// A task submitted at `now_ns`, as its validation ended (see
    /// [`Validator::check`](crate::task::Validator::check), run off the loop's
    /// thread): accepted into the queue with its id, or refused with the check that
    /// failed. A refused task is recorded (`tasks_ended`) and moves nothing.
    pub(super) fn submit_task(
        &mut self,
        now_ns: u64,
        task: Result<crate::task::Validated, Refusal>,
    ) -> TaskReply {
        let mode = self.supervisor.mode();
        let hold = self.hold_reason();
        let result = match (self.runner.as_mut(), task) {
            (Some(r), Ok(t)) => r.submit(t, mode, hold),
            (_, Err(refusal)) => Err(refusal),
            (None, Ok(_)) => Err(not_a_service()),
        };
        match result {
            Ok((id, queue_position)) => TaskReply::accepted(Some(id), Some(queue_position)),
            Err(refusal) => {
                // The refusal uses up an id, announced in its `TaskEnded` and given
                // in the reply.
                let id = self
                    .runner
                    .as_mut()
                    .map(|r| r.note_refused(now_ns, refusal.clone()));
                self.drain_task_news(now_ns);
                TaskReply::refused(id, refusal)
            }
        }
    }
}
