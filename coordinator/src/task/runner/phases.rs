//! The runner's phases: after each step, whether the stage is over, and the next
//! one entered with its program (decided, for the core to apply).
//!
//! Part of `impl TaskRunner`: `after_step`; inside, `arrived`, `contact`,
//! `advance`, `carry_stage`, `begin`, `abort`, `enter`, `pause_at_start`.

use super::*;

/// A round of relaxing that is over: its round, its gain, the released wrench it
/// was planned from, and the mean of what the support held while it settled.
type RoundOver = (
    u32,
    nalgebra::Vector3<f64>,
    nalgebra::Vector3<f64>,
    Option<nalgebra::Vector3<f64>>,
);

impl TaskRunner {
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
                calibration: None,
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
        if matches!(self.stage, Stage::Survey { .. }) {
            let survey = self.current.as_mut().and_then(|c| c.survey.as_mut());
            let moving = survey
                .as_ref()
                .is_none_or(|s| s.procedure() == coop_protocol::calibration::Procedure::Payload);
            if was_held && moving {
                let reason = Refusal {
                    phase: Some(Phase::Calibrate),
                    ..Refusal::new(
                        "calibration_interrupted",
                        "the cell held during the payload's excitation (an arm stale or \
                         gone): the motion it measures was broken; submit it again",
                    )
                };
                return self.abort(now_ns, t, reason, supervisor, state, inputs);
            }
            // At rest, a hold voids only the pose it fell in: what that pose gathered
            // before it, and nothing until the resync is over.
            if was_held && let Some(s) = survey {
                s.void_at(t);
            }
            if !supervisor.resyncing() {
                self.gather(t, inputs);
            }
        }
        if let Stage::Relax {
            end, to, settled, ..
        } = &mut self.stage
            && t >= *end
        {
            settled.0 += crate::task::relax::released(to, inputs);
            settled.1 += 1;
        }
        let next = self.stage_over(t, was_held, supervisor, state, inputs);
        match next {
            None => {}
            Some(Ok(())) => self.advance(now_ns, t, supervisor, state, inputs),
            Some(Err(reason)) => self.abort(now_ns, t, reason, supervisor, state, inputs),
        }
    }

    /// Whether the stage is over at stage time `t` (`was_held`: the cell held since
    /// the last running step): `Ok` to go on, an error to abort with, None to stay.
    fn stage_over(
        &mut self,
        t: f64,
        was_held: bool,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) -> Option<Result<(), Refusal>> {
        if was_held {
            // A hold's resync disturbs the squeeze; a slip is judged afresh after it.
            self.squeeze_lost_since = None;
        }
        match &self.stage {
            Stage::Idle | Stage::HoldObject => (!self.queue.is_empty()).then_some(Ok(())),
            Stage::Approach { paths } | Stage::OntoGrasp { paths } | Stage::Retreat { paths } => {
                self.arrived(paths, t, inputs)
            }
            Stage::Close => (t >= self.config.gripper_time_s).then_some(Ok(())),
            Stage::Squeeze => self.contact(t, state, inputs),
            Stage::Relax { end, .. } => (t >= end + self.config.settle_s).then_some(Ok(())),
            Stage::Carry { end, .. } => {
                let end = *end;
                let desired = &supervisor.reference().internal;
                match self.grip_held(t, state.h_r_object(), desired) {
                    Some(slipped) => Some(Err(slipped)),
                    None => (t >= end + self.config.settle_s).then_some(Ok(())),
                }
            }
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
            Stage::Survey { paths, end, .. } => {
                if paths.is_empty() {
                    (t >= end + self.config.settle_s).then_some(Ok(()))
                } else {
                    self.arrived(paths, t, inputs)
                }
            }
            Stage::Unsqueeze => (t >= self.config.squeeze_ramp_s).then_some(Ok(())),
            Stage::Open => (t >= self.config.gripper_time_s).then_some(Ok(())),
        }
    }

    /// Whether every arm reached its path's end (after the path's time and the
    /// settling); past the arrival timeout, the arm that did not.
    pub(super) fn arrived(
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
    pub(super) fn contact(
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
    pub(super) fn advance(
        &mut self,
        now_ns: u64,
        t: f64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) {
        self.count_stage_time(t);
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
            Stage::Idle => return self.begin(now_ns, false, supervisor, state, inputs),
            Stage::HoldObject => return self.begin(now_ns, true, supervisor, state, inputs),
            done => self.after_stage(done, now_ns, supervisor, state, inputs),
        };
        self.enter(next, now_ns, supervisor, state, inputs);
    }

    /// The stage time `t` of the stage that ended counts for the task (a brake's or
    /// a pause's does not: the move it stopped goes on).
    fn count_stage_time(&mut self, t: f64) {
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
    }

    /// The stage after `done`, a stage of the task's own sequence, with its program
    /// decided (a pause stays paused; the brake's end and the idle's next task are
    /// `advance`'s).
    fn after_stage(
        &mut self,
        done: Stage,
        now_ns: u64,
        supervisor: &Supervisor,
        state: &CooperativeState,
        inputs: &[ArmInput],
    ) -> Stage {
        match done {
            Stage::Approach { .. } => {
                let c = self.current.as_ref().expect("a task");
                Stage::OntoGrasp {
                    paths: self.arm_paths(inputs, &[], &c.plan.grasp),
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
            Stage::Squeeze => self.relax_stage(supervisor, inputs, None),
            Stage::Relax {
                round,
                gain,
                before,
                settled: (sum, n),
                ..
            } => {
                let mean = (n > 0).then(|| sum / f64::from(n));
                self.relax_stage(supervisor, inputs, Some((round, gain, before, mean)))
            }
            Stage::Carry { .. } => self.after_carry(now_ns, supervisor, inputs),
            Stage::Survey { path, .. } => self.after_survey(path.is_some(), now_ns, inputs),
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
                let via = self
                    .current
                    .as_ref()
                    .map(|c| c.plan.retreat_via.clone())
                    .unwrap_or_default();
                Stage::Retreat {
                    paths: self.arm_paths(inputs, &via, &targets),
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
            other @ (Stage::Paused { .. }
            | Stage::Braking { .. }
            | Stage::Idle
            | Stage::HoldObject) => other,
        }
    }

    /// The carry is over: a task that places lowers the object onto its support;
    /// one that does not ends holding it.
    fn after_carry(&mut self, now_ns: u64, supervisor: &Supervisor, inputs: &[ArmInput]) -> Stage {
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

    /// The contact is confirmed (`last`: or a round of relaxing, with its round,
    /// gain, the wrench it started from and the mean of what the support held while
    /// it settled, is over): the next move that lets go of
    /// the fingers' preload on the resting object (`relax.rs`), or the carry when
    /// there is none left to let go of, the rounds are spent, or there is no grasp
    /// stiffness to judge it by.
    fn relax_stage(
        &mut self,
        supervisor: &Supervisor,
        inputs: &[ArmInput],
        last: Option<RoundOver>,
    ) -> Stage {
        use crate::task::relax;
        let from = self.reference_pose(supervisor);
        // What the support holds now: the next move's aim, and the last round's result.
        let h = last
            .and_then(|l| l.3)
            .unwrap_or_else(|| relax::released(&from, inputs));
        let next = match last {
            None => Some((0, nalgebra::Vector3::repeat(1.0))),
            Some((round, gain, before, _)) => {
                relax::next_gain(&gain, &before, &h).map(|g| (round + 1, g))
            }
        };
        let relaxed = next
            .filter(|(round, _)| *round < relax::RELAX_ROUNDS)
            .zip(self.config.grasp_stiffness.as_deref())
            .and_then(|((round, gain), k)| {
                relax::relaxed_pose(&from, &h, inputs, k, &gain).map(|to| (round, gain, to))
            });
        let Some((round, gain, to)) = relaxed else {
            return self.carry_stage(supervisor);
        };
        let c = self.current.as_ref().expect("a task");
        let leg = Leg {
            to,
            given: Some(self.config.relax_s),
            slowdown: 1.0,
        };
        let (path, _) = legs_path(&from, &[leg], &c.plan.slow);
        let end = end_time(&path);
        self.decide((path, steady(&c.squeeze)), 0.0);
        Stage::Relax {
            end,
            to,
            round,
            gain,
            before: h,
            settled: (nalgebra::Vector3::zeros(), 0),
        }
    }

    /// The carry: from the reference where the grasp left it, up, through the carry
    /// poses lifted, to above the place pose.
    pub(super) fn carry_stage(&mut self, supervisor: &Supervisor) -> Stage {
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
    pub(super) fn begin(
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
        // Checked from elsewhere (the tasks ahead ended off their plan), or before
        // the obstacles last changed: checked again from here before anything moves.
        let moved = start_offset(&task.pick, &pick);
        let fresh = self.fresh.take() == Some(id);
        if task.world != self.world
            || (!fresh
                && (holding != task.holding
                    || moved.0 > START_TOLERANCE.0
                    || moved.1 > START_TOLERANCE.1))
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
        if task.request.calibrate.is_some() {
            return self.begin_calibration(id, task, pick, now_ns, (supervisor, state, inputs));
        }
        let (current, approach) = self.plan_task(id, task, pick, holding, inputs);
        self.current = Some(current);
        if holding {
            let carry = self.carry_stage(supervisor);
            self.enter(carry, now_ns, supervisor, state, inputs);
        } else {
            let approach = Stage::Approach { paths: approach };
            self.enter(approach, now_ns, supervisor, state, inputs);
        }
    }

    /// Task `id` planned from `pick` (`holding`: it starts with the object held):
    /// its plan, squeeze and planned duration, and the arms' approach paths.
    fn plan_task(
        &self,
        id: u64,
        task: Validated,
        pick: Isometry3<f64>,
        holding: bool,
        inputs: &[ArmInput],
    ) -> (Current, Vec<Trajectory>) {
        let end_pose = task.end_pose();
        let Validated {
            request,
            slowdown,
            end_q,
            approach_via,
            retreat_via,
            ..
        } = task;
        let cfg = &self.config;
        let mut plan = Plan::new(
            &request,
            pick,
            &self.grasp_offsets,
            (cfg.approach, cfg.press, cfg.place_slowdown),
            &slowdown,
        );
        plan.approach_via = approach_via;
        plan.retreat_via = retreat_via;
        let squeeze = calibration::squeeze_of(&request, &self.config.default_squeeze);
        let approach = self.arm_paths(inputs, &plan.approach_via, &plan.pre_grasp);
        // The retreat as it will run from the place pose (through its planned poses).
        let back = Translation3::new(0.0, 0.0, -self.config.approach);
        let placed: Vec<_> = self.grasp_offsets.iter().map(|g| plan.place * g).collect();
        let away: Vec<Vec<_>> = placed
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut v = plan.retreat_via.get(i).cloned().unwrap_or_default();
                v.push(p * back);
                v
            })
            .collect();
        let retreat = paths_end(&self.paths_through(&placed, &away));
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
            + cfg.settle_s
            + if cfg.grasp_stiffness.is_some() {
                cfg.relax_s + cfg.settle_s
            } else {
                0.0
            };
        let carry = end_time(&plan.carry) + cfg.settle_s;
        let place = end_time(&plan.lower)
            + cfg.settle_s
            + cfg.squeeze_ramp_s
            + cfg.gripper_time_s
            + retreat
            + cfg.settle_s;
        let planned =
            if holding { 0.0 } else { grasp } + carry + if request.place { place } else { 0.0 };
        let current = Current::new(id, request, plan, squeeze, planned, end_pose, end_q, None);
        (current, approach)
    }

    /// Aborts the running task safely: an object held together is kept held where it
    /// is (the cell then holds it); a grasp that missed lets go and retreats.
    pub(super) fn abort(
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
                // A grasp that slipped cannot hold the task's squeeze: asking for it
                // would close the arms in on the sliding object. Hold what it holds.
                let squeeze = if reason.check == "grasp_slipped" {
                    state.h_r_object().to_vec()
                } else {
                    self.squeeze_now()
                };
                let program = hold_program(&pose, steady(&squeeze));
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

    pub(super) fn enter(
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
    pub(super) fn pause_at_start(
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
}
