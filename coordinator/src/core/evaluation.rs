//! One evaluation of the control law, as a step or an answer makes it (rule 0,
//! `cycle.rs`): every arm's input from its latest state moved to the instant, the
//! cooperative or per-arm law, the integral mode and the gain schedule of a step,
//! and the stamped commands to the arms it answers.
//!
//! Part of `impl CoordinatorCore`, for `core.rs`: `evaluate_answer` (an answer within
//! the cycle) and `run_control` (a step's evaluation), with their parts
//! `refresh_inputs`, `per_arm_law`, `issue` (stamp and queue the commands),
//! `schedule_gains` and `integral_mode`.

use coop_protocol::{CellMode, CommandMode, GripperCommand};

use super::{CoordinatorCore, StepError, answer};
use crate::core::events::Event;
use crate::core::prediction::StateInputs;
use crate::core::trip::TripReason;
use crate::law::arm_law::arm_command;
use crate::law::control_law::ControlError;
use crate::law::integral::IntegralMode;
use crate::task::{Law, TaskRunner};
use coop_protocol::task::Phase;

impl CoordinatorCore {
    pub(super) fn evaluate_answer(&mut self, now_ns: u64) -> Result<(), StepError> {
        self.refresh_inputs(now_ns)?;
        // The answer's object estimate, once.
        self.controller.state_mut().update(self.inputs.inputs());
        let dt = now_ns.saturating_sub(self.cycle_ns) as f64 * 1e-9;
        self.supervisor
            .reference()
            .advance_into(dt, &mut self.moved);
        let law = self
            .runner
            .as_ref()
            .map_or(Law::Cooperative, TaskRunner::law);
        if law == Law::PerArm && self.runner.is_some() {
            let running = self.supervisor.mode() == CellMode::Running;
            let speed = self.supervisor.speed();
            let t = self.supervisor.task_time() + if running { dt * speed } else { 0.0 };
            self.per_arm_law(t)?;
        } else {
            self.controller.set_integral(IntegralMode::Freeze, 0.0);
            let stepped = self
                .controller
                .step_estimated(self.inputs.inputs(), &self.moved);
            if self.supervisor.mode() != CellMode::Tripped {
                stepped?;
            }
        }
        self.issue(now_ns, law);
        Ok(())
    }

    /// Every arm's control-law input from its latest state at `now_ns` (rules 2–4,
    /// 6); whether every arm lets the cell run.
    fn refresh_inputs(&mut self, now_ns: u64) -> Result<bool, StepError> {
        let t = self.config.timing;
        let starting = self.supervisor.mode() == CellMode::Starting;
        let mut freshest = u64::MAX;
        self.unfit = None;
        for (i, a) in self.arms.iter_mut().enumerate() {
            let Some(s) = &a.latest else {
                if starting {
                    return Err(StepError::Waiting(i as u16));
                }
                // A restarted agent has not reported yet: hold on its last input.
                self.unfit = self
                    .unfit
                    .or(a.unfit(now_ns, &t).map(|why| (i as u16, why)));
                continue;
            };
            if s.health.singular {
                return Err(StepError::Singular(i as u16));
            }
            a.link.age_ns = a.link.age_at(now_ns);
            freshest = freshest.min(a.link.sample_age_at(now_ns));
            self.unfit = self
                .unfit
                .or(a.unfit(now_ns, &t).map(|why| (i as u16, why)));
        }
        let all_fit = self.unfit.is_none();
        for (i, a) in self.arms.iter().enumerate() {
            let Some(s) = &a.latest else { continue };
            let horizon =
                StateInputs::horizon(a.link.age_ns, a.link.sample_age_at(now_ns), freshest, &t);
            let commanded = (!starting).then(|| &self.commanded[i]);
            self.inputs.refresh(i, s, horizon, commanded, &t);
        }
        Ok(all_fit)
    }

    /// Every arm on its own (the per-arm law at task time `t`), into `per_arm`.
    fn per_arm_law(&mut self, t: f64) -> Result<(), StepError> {
        let Some(r) = &self.runner else {
            return Ok(());
        };
        let (kp, kv) = r.gains();
        // The clearance monitor's slow-down (task time runs that much slower too).
        let speed = self.supervisor.speed();
        for (i, (d, input)) in self
            .per_arm
            .iter_mut()
            .zip(self.inputs.inputs())
            .enumerate()
        {
            let mut reference = r.arm_reference(i, t);
            reference.twist *= speed;
            reference.acceleration *= speed * speed;
            *d = arm_command(input, &reference, kp, kv);
        }
        match self
            .per_arm
            .iter()
            .position(|d| d.iter().any(|v| !v.is_finite()))
        {
            Some(arm) => Err(ControlError::NonFiniteCommand { arm }.into()),
            None => Ok(()),
        }
    }

    /// The evaluation's commands, stamped, to the arms it answers (`recipients`):
    /// the control law's (or the per-arm law's), stops when tripped, blended after a
    /// hold; into the outbox.
    fn issue(&mut self, now_ns: u64, law: Law) {
        self.seq += 1;
        let mode = self.supervisor.command_mode();
        let d = match law {
            Law::PerArm => &self.per_arm[..],
            Law::Cooperative => self.controller.commands(),
        };
        let gripper = self
            .runner
            .as_ref()
            .map_or(GripperCommand::Keep, TaskRunner::gripper);
        // With the gains scheduled on a slow link, a bounded cancellation age too.
        let cancel_age_ns = self
            .schedule
            .as_ref()
            .map_or(0, |g| g.config().cancellation_age_ns());
        let period = self.config.timing.period_ns;
        for (i, (c, a)) in self.commands.iter_mut().zip(&mut self.arms).enumerate() {
            let Some(s) = a.latest.as_ref().filter(|_| self.recipients[i]) else {
                continue;
            };
            a.validity_ns = self.config.validity.for_link(&a.link, period);
            answer(c, s, self.seq, now_ns, a.validity_ns);
            let stop = mode == CommandMode::Stop;
            c.d = if stop { [0.0; 6] } else { d[i].into() };
            // Both laws cancel the input's wrench (eqs. 32, 33): said, so an agent
            // can cancel its own fresher one instead.
            c.cancelled = if stop {
                [0.0; 6]
            } else {
                self.inputs.inputs()[i].wrench.into()
            };
            c.cancel_age_ns = cancel_age_ns;
            c.mode = mode;
            c.gripper = gripper;
            self.commanded[i] = self.controller.accelerations()[i];
        }
        if mode != CommandMode::Stop {
            let (arms, to) = (&self.arms, &self.recipients);
            self.supervisor.blend_commands(
                now_ns,
                &mut self.commands,
                |i| arms[i].latest.is_some(),
                |i| to[i],
            );
        }
        self.outbox.clear();
        self.next_out = 0;
        for (c, &to) in self.commands.iter().zip(&self.recipients) {
            if to {
                self.outbox.push(*c);
            }
        }
        self.count_out();
    }

    /// The control cycle proper: inputs from the latest states (rules 2–4, 6), the
    /// supervision's mode and reference, the control law, the trip, the commands.
    pub(super) fn run_control(&mut self, now_ns: u64) -> Result<(), StepError> {
        let all_fit = self.refresh_inputs(now_ns)?;
        // The step's object estimate, once: the supervision, the task runner and the
        // law read it.
        self.controller.state_mut().update(self.inputs.inputs());
        self.re_anchor(now_ns);
        if let Some(r) = self.runner.as_mut() {
            let inputs = self.inputs.inputs();
            r.prepare(self.controller.state(), inputs);
            self.apply_decisions(now_ns);
        }
        let law = self
            .runner
            .as_ref()
            .map_or(Law::Cooperative, TaskRunner::law);
        let dt = self
            .integral_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.integral_ns = Some(now_ns);
        let mode = match law {
            Law::PerArm => IntegralMode::Reset,
            Law::Cooperative => self.integral_mode(),
        };
        self.controller.set_integral(mode, dt);
        self.schedule_gains(now_ns);
        self.watch_clearance(now_ns);
        // (A trip is latched before the step begins: the step cannot untrip it.)
        let tripped = self.supervisor.mode() == CellMode::Tripped;
        let reference = self
            .supervisor
            .begin_step(now_ns, all_fit, self.controller.state());
        match (law, &self.runner) {
            (Law::PerArm, Some(_)) => {
                // Each arm on its own; the cooperative state is still kept (status),
                // the integral action decays.
                self.controller.advance_integral();
                self.per_arm_law(self.supervisor.task_time())?;
            }
            _ => {
                let stepped = self
                    .controller
                    .step_estimated(self.inputs.inputs(), reference);
                // Tripped, every command is a stop and the law's output is not used
                // (it runs for the status): its failure must not stop the stops.
                if !tripped {
                    stepped?;
                }
            }
        }
        let arms = &self.arms;
        self.supervisor.end_step(now_ns, &self.controller, |i| {
            arms[i]
                .latest
                .as_ref()
                .is_some_and(|s| s.health.saturated_joints > 0)
        });
        self.issue(now_ns, law);
        self.run_tasks(now_ns);
        Ok(())
    }

    /// An arm whose states came in a corrected base frame (`Arm::rebased`): the
    /// object's estimate moved without the object, so the reference starts again at
    /// the estimate and blends back onto the task (a hold re-freezes there).
    fn re_anchor(&mut self, now_ns: u64) {
        let mut any = false;
        for i in 0..self.arms.len() {
            if !std::mem::take(&mut self.arms[i].rebased) {
                continue;
            }
            any = true;
            let revision = self.arms[i].latest.as_ref().map_or(0, |s| s.base_revision);
            self.stats.base_corrections += 1;
            self.push_event(Event::BaseCorrected {
                at_ns: now_ns,
                arm: i as u16,
                revision,
            });
        }
        if any {
            self.supervisor.re_anchor(now_ns, self.controller.state());
        }
    }

    /// The gains for this step's loop delay (`schedule.rs`): the largest round trip of
    /// the arms that report (with latency compensation only its downlink half, which
    /// the prediction does not cover) and its jitter; a change of the smallest scale
    /// by 5 % is an event; a delay no scale fits trips the cell.
    fn schedule_gains(&mut self, now_ns: u64) {
        let Some(schedule) = self.schedule.as_mut() else {
            return;
        };
        let share = if self.config.timing.predict { 0.5 } else { 1.0 };
        let (mut network, mut jitter, mut measured) = (0.0_f64, 0.0_f64, false);
        for a in self.arms.iter().filter(|a| a.latest.is_some()) {
            if let Some(rtt) = a.link.rtt_ns {
                measured = true;
                network = network.max(rtt * 1e-9 * share);
                jitter = jitter.max(a.link.rtt_jitter_ns * 1e-9);
            }
        }
        let delay = schedule.loop_delay(network, jitter);
        let unfit = schedule.update(now_ns, measured.then_some(delay));
        self.controller
            .set_gain_scale(schedule.absolute(), schedule.internal());
        let lowest = schedule.internal().min().min(schedule.absolute().min());
        if (lowest - self.reported_scale).abs() > 0.05 {
            self.reported_scale = lowest;
            self.push_event(Event::GainsScheduled {
                at_ns: now_ns,
                scale: lowest,
                loop_delay_ns: (delay * 1e9) as u64,
            });
        }
        if let Some(delay_s) = unfit {
            self.supervisor
                .trip_now(now_ns, TripReason::DelayMargin { delay_s });
        }
    }

    /// What the integral action does this step (`integral.rs`): it integrates while
    /// the cell carries (a scripted task running, a task's carry or hold), freezes in
    /// holds, trips, while the cell resyncs after a hold, with any arm's torques
    /// saturated and while the supports take the load (place, release), and decays to
    /// zero otherwise (start, grasp).
    fn integral_mode(&self) -> IntegralMode {
        match self.supervisor.mode() {
            CellMode::Running => {}
            CellMode::Starting => return IntegralMode::Reset,
            CellMode::Holding | CellMode::Tripped => return IntegralMode::Freeze,
        }
        let saturated = self.arms.iter().any(|a| {
            a.latest
                .as_ref()
                .is_some_and(|s| s.health.saturated_joints > 0)
        });
        if saturated || self.supervisor.resyncing() {
            return IntegralMode::Freeze;
        }
        match self.runner.as_ref().map(TaskRunner::phase) {
            None | Some(Phase::Carry | Phase::Holding) => IntegralMode::Integrate,
            Some(Phase::Place | Phase::Release) => IntegralMode::Freeze,
            Some(Phase::Idle | Phase::Approach | Phase::Grasp) => IntegralMode::Reset,
            // The object held through a calibration's poses, or the arms alone.
            Some(Phase::Calibrate) => match self.runner.as_ref().map(TaskRunner::law) {
                Some(crate::task::Law::Cooperative) => IntegralMode::Integrate,
                _ => IntegralMode::Reset,
            },
        }
    }
}
