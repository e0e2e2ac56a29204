//! The runner's queue: submissions, the checks of queued tasks run again from
//! where the object really is, aborts of every waiting task, and the record of each
//! task that ends.
//!
//! Part of `impl TaskRunner`: `submit`, `abort_all`, `pick_for`, `starts_holding`,
//! `seeds`, `poll_revalidation`, `revalidated`, `note_refused`; inside, `waiting`,
//! `ahead`, `end_refused`, `finish`, `end_record`.

use super::*;

impl TaskRunner {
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
                calibration: None,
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
    pub(super) fn waiting(&self) -> impl Iterator<Item = &(u64, Validated)> {
        self.awaiting.iter().chain(self.queue.iter())
    }

    /// Where the last task ahead of a new one leaves the object (its validated end),
    /// whether it is still held then, and the arms' joints there; None with no task
    /// ahead.
    pub(super) fn ahead(&self) -> Option<Ahead<'_>> {
        if let Some((_, t)) = self.waiting().last() {
            return Some((t.end_pose(), t.request.ends_holding(), &t.end_q));
        }
        self.current
            .as_ref()
            .map(|c| (c.end_pose, c.request.ends_holding(), c.end_q.as_slice()))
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

    /// The obstacles changed (`world` changes seen): every task validated before is
    /// checked again before it starts; how many are waiting.
    pub fn set_world(&mut self, world: u64) -> u32 {
        self.world = world;
        (self.queue.len() + usize::from(self.awaiting.is_some())) as u32
    }

    /// The obstacle changes the cell has seen.
    pub fn world(&self) -> u64 {
        self.world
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
    pub(super) fn end_refused(&mut self, id: u64, reason: Refusal, at_ns: u64) {
        self.end_record(TaskRecord {
            id,
            outcome: TaskOutcome::Refused,
            reason: Some(reason),
            place: None,
            rest: None,
            at_ns,
            calibration: None,
        });
    }

    /// Records a task that never ran (refused at submission): the id it used up.
    pub fn note_refused(&mut self, at_ns: u64, reason: Refusal) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.end_refused(id, reason, at_ns);
        id
    }

    pub(super) fn finish(&mut self, now_ns: u64, outcome: TaskOutcome, reason: Option<Refusal>) {
        let Some(c) = self.current.take() else {
            return;
        };
        let calibrates = c.request.calibrate.is_some();
        let place = (c.request.place && !calibrates).then_some(c.plan.place);
        let rest = self.object.filter(|_| outcome == TaskOutcome::Done);
        let calibration = c.report.filter(|_| outcome == TaskOutcome::Done);
        self.end_record(TaskRecord {
            id: c.id,
            outcome,
            reason,
            place,
            rest,
            at_ns: now_ns,
            calibration,
        });
    }

    pub(super) fn end_record(&mut self, r: TaskRecord) {
        self.news.push_back(TaskNews::Ended(Box::new(r.clone())));
        if self.ended.len() >= ENDED_KEPT {
            self.ended.pop_front();
        }
        self.ended.push_back(r);
    }
}
