//! The coordinator's timing rules, in one place: when it steps, how old a state may
//! be before it is extrapolated or its arm counts as stale, how long an arm may
//! report its local safe mode, and the blends of a hold and a resync.
//!
//! When to answer (`docs/protocol.md`, coordinator rule 0): by default each arm as
//! soon as its state arrives ([`Answering::OnArrival`]), from the other arms' latest
//! states moved to that instant; or, [`Answering::Gathered`], every arm at once when
//! every arm whose liveliness token is present has delivered a state. Either way a
//! step comes `step_after` (1.5 control periods) after the last one when no state
//! arrives. A state's round trip is then network + compute, not a wait for a tick
//! (nor, on arrival, for the slowest arm).

/// Timing rules of a cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingConfig {
    /// The control period, ns.
    pub period_ns: u64,
    /// Without every live arm's state, the coordinator steps this long after its
    /// last step, ns (1.5 periods).
    pub step_after_ns: u64,
    /// A state older than this is extrapolated over its age, ns.
    pub extrapolate_after_ns: u64,
    /// Extrapolation never reaches further than this, ns.
    pub max_extrapolation_ns: u64,
    /// A state older than this makes its arm stale and the cell hold, ns.
    pub stale_after_ns: u64,
    /// An arm reporting its local safe mode (not an emergency stop) for longer than
    /// this makes the cell hold, ns. A shorter spell is a missed deadline the agent
    /// leaves on the next command; holding the whole cell for each of those (with
    /// its slow resync) made a loaded machine churn between hold and run.
    pub safe_grace_ns: u64,
    /// Time over which the internal wrench ramps to its safe value in a hold, s.
    pub hold_ramp_s: f64,
    /// Time over which the reference blends back onto the task after a hold, s.
    pub resync_blend_s: f64,
    /// After a hold, the commands blend from the hold's last ones to the control
    /// law's over this time, s (bumpless transfer).
    pub command_blend_s: f64,
    /// Latency compensation: predict every state over its measured age (however
    /// small) with the decoupled model — the pose along the twist and the commanded
    /// end-effector acceleration a_i, the twist by a_i — rather than extrapolating
    /// only old states along their twist.
    pub predict: bool,
    /// Leaving, the orderly stop is sent this many times, one period apart (in case
    /// one is lost).
    pub stop_repeats: u32,
    /// When an arm's command is computed and sent (rule 0).
    pub answer: Answering,
    /// The agents' configured hold time after a command's deadline, ns (their own
    /// hold grows with a long validity, `ArmCommand::hold_after_deadline_ns`: the
    /// stale limit of an arm follows its commands' validity).
    pub agent_hold_ns: u64,
    /// An arm whose newest commands its agent refuses for a reason of the link
    /// (expired, out of order, …) for longer than this makes the cell hold, ns.
    pub refused_after_ns: u64,
}

/// When the coordinator answers an arm's state (coordinator rule 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Answering {
    /// As soon as the arm's state arrives: the control law on every arm's latest
    /// state moved to that instant, the command sent to that arm only. The cycle's
    /// bookkeeping (supervision, task clock, integral action, gain schedule, trip
    /// watch) runs once per cycle, on the cycle's first arrival.
    #[default]
    OnArrival,
    /// When every live arm's state is in (or at the step deadline): one evaluation,
    /// every arm answered at once — each waits for the period's last arm.
    Gathered,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            period_ns: 1_000_000,
            step_after_ns: 1_500_000,
            extrapolate_after_ns: 1_000_000,
            max_extrapolation_ns: 5_000_000,
            stale_after_ns: 20_000_000,
            safe_grace_ns: 5_000_000,
            hold_ramp_s: 0.5,
            resync_blend_s: 0.5,
            command_blend_s: 0.05,
            predict: false,
            stop_repeats: 3,
            answer: Answering::OnArrival,
            agent_hold_ns: 5_000_000,
            refused_after_ns: 20_000_000,
        }
    }
}

impl TimingConfig {
    /// The stale limit of an arm whose commands are valid `validity_ns`: where its
    /// agent must have gone safe (validity and hold over), plus two periods; never
    /// below `stale_after_ns`.
    pub fn stale_after_for(&self, validity_ns: u64) -> u64 {
        let hold = coop_protocol::ArmCommand::hold_for_validity_ns(self.agent_hold_ns, validity_ns);
        self.stale_after_ns
            .max(validity_ns + hold + 2 * self.period_ns)
    }

    /// The safe-mode grace of an arm whose commands are valid `validity_ns`: a
    /// missed deadline is left on the next command, within a validity.
    pub fn safe_grace_for(&self, validity_ns: u64) -> u64 {
        self.safe_grace_ns.max(validity_ns + 2 * self.period_ns)
    }
}

/// When the next step is due: the step clock of rule 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepClock {
    /// The last step (attempted: also one that found an arm missing), ns.
    last_ns: Option<u64>,
    /// The first input ever handled, ns: the clock starts there.
    origin_ns: Option<u64>,
}

impl StepClock {
    /// Notes that an input was handled at `now_ns` (starts the clock).
    pub fn touch(&mut self, now_ns: u64) {
        self.origin_ns.get_or_insert(now_ns);
    }

    /// A step was taken (or attempted) at `now_ns`.
    pub fn stepped(&mut self, now_ns: u64) {
        self.last_ns = Some(now_ns);
    }

    /// The instant the next step is due without every live arm's state; None before
    /// any input.
    pub fn deadline(&self, step_after_ns: u64) -> Option<u64> {
        self.last_ns
            .or(self.origin_ns)
            .map(|t| t.saturating_add(step_after_ns))
    }
}
