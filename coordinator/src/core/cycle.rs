//! Coordinator rule 0, who is answered when: the cycle of steps and answers.
//!
//! A *step* is the cycle's bookkeeping — supervision and mode changes, the task
//! clock and the reference, the integral action, the gain schedule, the trip watch,
//! the task runner — with one evaluation of the control law. An *answer* is one more
//! evaluation inside the cycle, on every arm's latest state moved to its instant and
//! the step's reference moved there too, that changes nothing of the bookkeeping.
//!
//! On arrival ([`Answering::OnArrival`]), an accepted state makes its arm *pending*
//! and the core is due at once. When it is due:
//! - a step begins a new cycle when no cycle has begun (or its step failed), or when
//!   a pending arm was answered in this cycle already (its next period has come);
//! - otherwise an answer.
//!
//! An arm whose last command is `step_after` (1.5 periods) old — its state was lost
//! or is late — is *overdue*: it gets a command from its latest state, moved to now,
//! at that deadline (an answer; a step if every arm that reported is overdue or no
//! cycle has begun), or with any evaluation before. Either way it is not counted as
//! answered: its own state, when it comes, is answered in the cycle.
//!
//! Gathered ([`Answering::Gathered`]), the core is due only when every live arm is
//! pending, each time for a step that answers every arm that reported; with no arm
//! pending, a step comes `step_after` after the last one (the *deadline step*).

use crate::core::arms::Arm;
use crate::core::timing::Answering;

/// Which arms have been answered in the cycle, whether it has begun, and when each
/// arm last got a command.
#[derive(Debug, Clone)]
pub struct Cycle {
    answering: Answering,
    /// Arm i was answered on its own state in this cycle.
    answered: Vec<bool>,
    /// When arm i last got a command, ns (None: never, or since its agent
    /// restarted).
    last_sent_ns: Vec<Option<u64>>,
    /// The cycle's step succeeded (answers may follow).
    begun: bool,
}

impl Cycle {
    /// No cycle yet, for `k` arms.
    pub fn new(k: usize, answering: Answering) -> Self {
        Self {
            answering,
            answered: vec![false; k],
            last_sent_ns: vec![None; k],
            begun: false,
        }
    }

    /// Whether the core is due now: on arrival, some arm is pending; gathered, every
    /// live arm is (and one is live).
    pub fn due(&self, arms: &[Arm]) -> bool {
        match self.answering {
            Answering::OnArrival => arms.iter().any(|a| a.fresh),
            Answering::Gathered => {
                let mut live = arms.iter().filter(|a| a.link.alive).peekable();
                live.peek().is_some() && live.all(|a| a.fresh)
            }
        }
    }

    /// When the next deadline comes without a pending arm: gathered, `step_after`
    /// past the last step (`step_deadline`); on arrival, the earliest arm's (its last
    /// command, or the last step if it never got one, plus `step_after`).
    pub fn deadline(
        &self,
        arms: &[Arm],
        step_deadline: Option<u64>,
        step_after_ns: u64,
    ) -> Option<u64> {
        if self.answering == Answering::Gathered {
            return step_deadline;
        }
        let per_arm = arms
            .iter()
            .zip(&self.last_sent_ns)
            .filter(|(a, _)| a.latest.is_some())
            .map(|(_, sent)| sent.map_or(step_deadline, |t| Some(t + step_after_ns)))
            .min();
        per_arm.unwrap_or(step_deadline)
    }

    /// Whether arm `i`'s deadline has come at `now_ns` (on arrival only).
    pub fn overdue(&self, i: usize, arm: &Arm, now_ns: u64, step_after_ns: u64) -> bool {
        self.answering == Answering::OnArrival
            && arm.latest.is_some()
            && self.last_sent_ns[i].is_some_and(|t| now_ns >= t + step_after_ns)
    }

    /// Whether the pending arms call for a step (else for an answer).
    pub fn wants_step(&self, arms: &[Arm]) -> bool {
        self.answering == Answering::Gathered
            || !self.begun
            || arms
                .iter()
                .zip(&self.answered)
                .any(|(a, &done)| a.fresh && done)
    }

    /// With no arm pending, at a deadline: whether it calls for a step (gathered;
    /// no cycle begun; or every arm that reported is overdue), else for an answer
    /// to the overdue arms.
    pub fn deadline_wants_step(&self, arms: &[Arm], now_ns: u64, step_after_ns: u64) -> bool {
        self.answering == Answering::Gathered
            || !self.begun
            || arms
                .iter()
                .enumerate()
                .filter(|(_, a)| a.latest.is_some())
                .all(|(i, a)| self.overdue(i, a, now_ns, step_after_ns))
    }

    /// Whether arm `i` gets a command from the evaluation at `now_ns` (`everyone`: a
    /// gathered step, or a deadline step): it reported, and is pending, overdue, or
    /// everyone is answered.
    pub fn recipient(
        &self,
        i: usize,
        arm: &Arm,
        everyone: bool,
        now_ns: u64,
        step_after_ns: u64,
    ) -> bool {
        arm.latest.is_some()
            && (everyone
                || self.answering == Answering::Gathered
                || arm.fresh
                || self.overdue(i, arm, now_ns, step_after_ns))
    }

    /// Arm `i` got a command at `now_ns`.
    pub fn sent(&mut self, i: usize, now_ns: u64) {
        self.last_sent_ns[i] = Some(now_ns);
    }

    /// A step succeeded: a new cycle, in which the pending arms are answered.
    pub fn begin(&mut self, arms: &[Arm]) {
        self.begun = true;
        for (done, a) in self.answered.iter_mut().zip(arms) {
            *done = a.fresh;
        }
    }

    /// A step failed: the next arrival tries a step again.
    pub fn fail(&mut self) {
        self.begun = false;
    }

    /// An answer succeeded: the pending arms are answered.
    pub fn answered(&mut self, arms: &[Arm]) {
        for (done, a) in self.answered.iter_mut().zip(arms) {
            *done |= a.fresh;
        }
    }

    /// Arm `i`'s agent restarted: nothing of it is answered.
    pub fn forget(&mut self, i: usize) {
        self.answered[i] = false;
        self.last_sent_ns[i] = None;
    }
}
