//! Timing and modes of the cell: each arm's round trip and state age measured from
//! echoed timestamps (no synchronised clocks), staleness, the cell's hold and its
//! bumpless resync. Plain data and arithmetic; the coordinator core drives it.
//!
//! Age of arm i's latest state at coordinator time `now`:
//!   age = (now − received)            coordinator clock: time since it arrived
//!       + (sent − sampled)            agent clock: the agent's own processing
//!       + rtt / 2                     the one-way trip, assumed symmetric
//! with rtt = (received − command sent) − (state sent − command received), the first
//! difference on the coordinator's clock, the second on the agent's.

use coop_protocol::ArmState;

/// Timing rules of a cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingConfig {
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
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            extrapolate_after_ns: 1_500_000,
            max_extrapolation_ns: 5_000_000,
            stale_after_ns: 20_000_000,
            safe_grace_ns: 5_000_000,
            hold_ramp_s: 0.5,
            resync_blend_s: 0.5,
            command_blend_s: 0.05,
            predict: false,
        }
    }
}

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
    /// Age of the latest state at the last step, ns.
    pub age_ns: u64,
    /// The agent's liveliness token is present (true until told otherwise).
    pub alive: bool,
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

    /// Records the arrival of `state` at coordinator time `now_ns`.
    pub fn on_state(&mut self, now_ns: u64, state: &ArmState) {
        self.received_ns = Some(now_ns);
        self.processing_ns = state.send_time_ns.saturating_sub(state.sample_time_ns);
        let e = &state.echo;
        if e.seq > self.last_echo_seq && e.seq > 0 {
            self.last_echo_seq = e.seq;
            let out_and_back = now_ns.saturating_sub(e.send_time_ns) as f64;
            let at_agent = state.send_time_ns.saturating_sub(e.receive_time_ns) as f64;
            let sample = (out_and_back - at_agent).max(0.0);
            self.last_rtt_ns = Some(sample);
            // Light filtering: jitter averages out, a changed link shows within ~10 samples.
            self.rtt_ns = Some(match self.rtt_ns {
                Some(r) => r + 0.1 * (sample - r),
                None => sample,
            });
        }
    }

    /// Sequence number of the last command echoed back (one round-trip sample each).
    pub fn last_echo_seq(&self) -> u64 {
        self.last_echo_seq
    }

    /// Age of the latest state at `now_ns` (∞ when none arrived).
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

/// The cell's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CellMode {
    /// Waiting for every arm's first state.
    #[default]
    Starting,
    /// Running the task.
    Running,
    /// An arm is stale or gone: every live arm holds the absolute pose, the internal
    /// wrench ramps to its safe value, the task clock stops.
    Holding,
    /// Latched: the errors or torques left the healthy envelope
    /// ([`crate::trip`]); every arm is told to stop (local safe mode).
    Tripped,
}
