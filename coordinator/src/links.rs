//! What the coordinator knows of each arm: its latest accepted state, its link's
//! round trip and the age of that state, measured from echoed timestamps (no
//! synchronised clocks), its liveliness, since when it reports safe mode, and
//! whether it delivered a state since the last step.
//!
//! Age of arm i's latest state at coordinator time `now`:
//!   age = (now − received)            coordinator clock: time since it arrived
//!       + (sent − sampled)            agent clock: the agent's own processing
//!       + rtt / 2                     the one-way trip, assumed symmetric
//! with rtt = (received − command sent) − (state sent − command received), the first
//! difference on the coordinator's clock, the second on the agent's.

use coop_protocol::{AgentMode, ArmState};

use crate::timing::TimingConfig;

/// What the coordinator knows about one arm's link.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmLink {
    /// Coordinator time the latest state arrived, ns.
    pub received_ns: Option<u64>,
    /// Agent processing of the latest state (send − sample), ns.
    pub processing_ns: u64,
    /// Filtered round trip, ns (None until the first echo).
    pub rtt_ns: Option<f64>,
    /// Last round-trip sample, ns.
    pub last_rtt_ns: Option<f64>,
    /// Filtered |sample − filtered round trip|, ns: the link's jitter.
    pub rtt_jitter_ns: f64,
    /// Age of the latest state at the last step, ns.
    pub age_ns: u64,
    /// The agent's liveliness token is present (true until told otherwise).
    pub alive: bool,
    /// Filtered offset of the agent's clock from the coordinator's, ns: sample time
    /// (agent clock) minus the instant the sample was taken on the coordinator's
    /// clock (arrival − processing − rtt/2). Averaged over ~100 states, so one
    /// state's network jitter does not move it (None before the first state).
    pub clock_offset_ns: Option<f64>,
    /// Sample time of the latest state, agent clock, ns.
    pub sample_time_ns: u64,
    last_echo_seq: u64,
}

impl ArmLink {
    /// A link not heard from yet.
    pub fn new() -> Self {
        Self {
            alive: true,
            ..Self::default()
        }
    }

    /// Records the arrival of `state` at coordinator time `now_ns`; returns the new
    /// round-trip sample when the state echoes a command not echoed before.
    pub fn on_state(&mut self, now_ns: u64, state: &ArmState) -> Option<f64> {
        self.received_ns = Some(now_ns);
        self.processing_ns = state.send_time_ns.saturating_sub(state.sample_time_ns);
        let rtt = self.on_echo(now_ns, state);
        self.note_sample(now_ns, state);
        rtt
    }

    /// The round-trip sample of `state`'s echo, if it echoes a command not echoed
    /// before; filtered into `rtt_ns` and its jitter.
    fn on_echo(&mut self, now_ns: u64, state: &ArmState) -> Option<f64> {
        let e = &state.echo;
        if e.seq > self.last_echo_seq && e.seq > 0 {
            self.last_echo_seq = e.seq;
            let out_and_back = now_ns.saturating_sub(e.send_time_ns) as f64;
            let at_agent = state.send_time_ns.saturating_sub(e.receive_time_ns) as f64;
            let sample = (out_and_back - at_agent).max(0.0);
            self.last_rtt_ns = Some(sample);
            // Light filtering: jitter averages out, a changed link shows within ~10 samples.
            if let Some(r) = self.rtt_ns {
                self.rtt_jitter_ns += 0.1 * ((sample - r).abs() - self.rtt_jitter_ns);
            }
            self.rtt_ns = Some(match self.rtt_ns {
                Some(r) => r + 0.1 * (sample - r),
                None => sample,
            });
            return Some(sample);
        }
        None
    }

    /// The state's sample time, and the clock offset filtered with it (after the
    /// round trip it carries, whose half the offset uses).
    fn note_sample(&mut self, now_ns: u64, state: &ArmState) {
        self.sample_time_ns = state.sample_time_ns;
        let half = self.rtt_ns.map_or(0.0, |r| r / 2.0);
        let taken = now_ns as f64 - self.processing_ns as f64 - half;
        let offset = state.sample_time_ns as f64 - taken;
        self.clock_offset_ns = Some(match self.clock_offset_ns {
            Some(o) if (offset - o).abs() < 1e8 => o + 0.01 * (offset - o),
            // The first state, or a jump of the agent's clock: start over.
            _ => offset,
        });
    }

    /// Age of the latest state at `now_ns` through the filtered clock offset: its
    /// sample time on the coordinator's clock, without the jitter of its own
    /// arrival (u64::MAX when none arrived). It is what moves the arms' states to
    /// one instant (rule 3, on arrival).
    pub fn sample_age_at(&self, now_ns: u64) -> u64 {
        match self.clock_offset_ns {
            None => u64::MAX,
            Some(o) => {
                let taken = self.sample_time_ns as f64 - o;
                (now_ns as f64 - taken).max(0.0) as u64
            }
        }
    }

    /// Sequence number of the last command echoed back (one round-trip sample each).
    pub fn last_echo_seq(&self) -> u64 {
        self.last_echo_seq
    }

    /// Age of the latest state at `now_ns` (u64::MAX when none arrived).
    pub fn age_at(&self, now_ns: u64) -> u64 {
        match self.received_ns {
            None => u64::MAX,
            // Saturating: the agent's timestamps are input, and a forged or broken
            // one (send time far after sample time) must make the arm stale, not
            // overflow.
            Some(r) => now_ns
                .saturating_sub(r)
                .saturating_add(self.processing_ns)
                .saturating_add(self.rtt_ns.map_or(0, |t| (t / 2.0) as u64)),
        }
    }
}

/// One arm as the coordinator tracks it.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The latest accepted state (None before the first, and after a restart of the
    /// arm's agent until it reports again).
    pub latest: Option<ArmState>,
    /// The link's timing and liveliness.
    pub link: ArmLink,
    /// Since when (coordinator clock) its states report safe mode.
    pub safe_since_ns: Option<u64>,
    /// It delivered a state not answered yet (pending, coordinator rule 0).
    pub fresh: bool,
}

impl Arm {
    /// An arm not heard from.
    pub fn new() -> Self {
        Self {
            latest: None,
            link: ArmLink::new(),
            safe_since_ns: None,
            fresh: false,
        }
    }

    /// Takes an accepted state that arrived at `now_ns`; returns a new round-trip
    /// sample, if the state carries one.
    pub fn accept(&mut self, now_ns: u64, state: &ArmState) -> Option<f64> {
        let rtt = self.link.on_state(now_ns, state);
        self.safe_since_ns = match (state.mode, self.safe_since_ns) {
            (AgentMode::Safe, None) => Some(now_ns),
            (AgentMode::Safe, since) => since,
            _ => None,
        };
        match &mut self.latest {
            Some(held) => held.assign(state),
            slot => *slot = Some(state.clone()),
        }
        self.fresh = true;
        rtt
    }

    /// The arm's liveliness token appeared (`alive`) or vanished. One that reappears
    /// is a new agent process: its sequence numbers start over, so its state and link
    /// are forgotten and it rejoins on its first state. Returns whether it was such a
    /// return.
    pub fn set_alive(&mut self, alive: bool) -> bool {
        let returned = alive && !self.link.alive;
        if returned {
            *self = Arm::new();
        }
        self.link.alive = alive;
        returned
    }

    /// Whether the arm lets the cell run at `now_ns` (coordinator rule 4): alive, its
    /// state no older than the stale limit, and not in its local safe mode for
    /// longer than the grace (or at all, under an emergency stop or a robot-side
    /// fault). An arm in safe mode holds its pose: if the others went on with the task
    /// they would fight it (a soak without this rule crushed the object with 1 kN).
    pub fn fit(&self, now_ns: u64, t: &TimingConfig) -> bool {
        let stopped = self
            .latest
            .as_ref()
            .is_some_and(|s| s.health.estopped || s.health.robot_fault.is_some());
        let safe_too_long = self
            .safe_since_ns
            .is_some_and(|since| stopped || now_ns.saturating_sub(since) > t.safe_grace_ns);
        self.link.alive && self.link.age_ns <= t.stale_after_ns && !safe_too_long
    }
}

impl Default for Arm {
    fn default() -> Self {
        Self::new()
    }
}
