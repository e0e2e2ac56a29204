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

use coop_protocol::{AgentMode, ArmState, RefusalEcho, RefusalKind};

use crate::core::timing::TimingConfig;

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
    /// Filtered fraction of the states that echo a command newer than the state
    /// before them did (~100 states): how often a round trip completes, each period
    /// (1 until commands flow).
    pub delivery: f64,
    last_echo_seq: u64,
}

impl ArmLink {
    /// A link not heard from yet.
    pub fn new() -> Self {
        Self {
            alive: true,
            delivery: 1.0,
            ..Self::default()
        }
    }

    /// Records the arrival of `state` at coordinator time `now_ns` (`sent_up_to`: the
    /// newest command sequence number this coordinator has sent); returns the new
    /// round-trip sample when the state echoes a command not echoed before.
    pub fn on_state(&mut self, now_ns: u64, state: &ArmState, sent_up_to: u64) -> Option<f64> {
        self.received_ns = Some(now_ns);
        self.processing_ns = state.send_time_ns.saturating_sub(state.sample_time_ns);
        let flowing = self.last_echo_seq > 0;
        let rtt = self.on_echo(now_ns, state, sent_up_to);
        if flowing {
            let fresh = if rtt.is_some() { 1.0 } else { 0.0 };
            self.delivery += 0.01 * (fresh - self.delivery);
        }
        self.note_sample(now_ns, state);
        rtt
    }

    /// The round-trip sample of `state`'s echo, if it echoes a command not echoed
    /// before; filtered into `rtt_ns` and its jitter. The newer of the two echoes
    /// counts: the last accepted command's, or the last refused one's (an expired
    /// command made the trip too, and a link whose every command expires must still
    /// have its round trip measured to set a validity that fits it). A malformed
    /// command's times are not trusted.
    fn on_echo(&mut self, now_ns: u64, state: &ArmState, sent_up_to: u64) -> Option<f64> {
        // An echo of a command this coordinator never sent (a predecessor's, whose
        // sequence numbers ran higher, or a forged one) is no round trip of its own:
        // taken, it would stop every later echo from counting.
        let accepted = if state.echo.seq <= sent_up_to {
            (
                state.echo.seq,
                state.echo.send_time_ns,
                state.echo.receive_time_ns,
            )
        } else {
            (0, 0, 0)
        };
        let e = match ours(state, sent_up_to) {
            Some(r) if r.seq > accepted.0 && r.kind != RefusalKind::Malformed => {
                (r.seq, r.send_time_ns, r.receive_time_ns)
            }
            _ => accepted,
        };
        let (seq, send_time_ns, receive_time_ns) = e;
        if seq > self.last_echo_seq && seq > 0 {
            self.last_echo_seq = seq;
            let out_and_back = now_ns.saturating_sub(send_time_ns) as f64;
            let at_agent = state.send_time_ns.saturating_sub(receive_time_ns) as f64;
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

/// The refusal `state` echoes, if it is of a command this coordinator sent (its
/// sequence number no newer than `sent_up_to`): a forged or garbled command with a
/// sequence number from the future, refused by the agent, must neither hold the cell
/// nor stop the round trip being measured.
fn ours(state: &ArmState, sent_up_to: u64) -> Option<RefusalEcho> {
    state.refused.filter(|r| r.seq > 0 && r.seq <= sent_up_to)
}

/// Why an arm does not let the cell run (coordinator rule 4): the hold's reason.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unfit {
    /// Its agent's liveliness token is gone.
    Gone,
    /// Its agent came back and has not reported since.
    NotReported,
    /// Its latest state is older than the stale limit.
    Stale {
        /// The state's age, ns.
        age_ns: u64,
    },
    /// It reports its local safe mode for longer than the grace, or at all under an
    /// emergency stop or a robot fault.
    Safe {
        /// For how long, ns.
        for_ns: u64,
        /// The emergency stop is engaged.
        estopped: bool,
        /// The robot reports a fault.
        robot_fault: bool,
    },
    /// Its agent refuses the coordinator's commands, for a reason of the link.
    CommandsRefused {
        /// The newest refusal's reason.
        kind: RefusalKind,
        /// `expired`: how long after its deadline the newest arrived, ns.
        late_ns: u64,
        /// For how long the newest commands have been refused, ns.
        for_ns: u64,
    },
}

impl Unfit {
    /// A short, stable name, for counters and a task's outcome.
    pub fn code(&self) -> &'static str {
        match self {
            Unfit::Gone => "arm_gone",
            Unfit::NotReported => "arm_restarted",
            Unfit::Stale { .. } => "arm_stale",
            Unfit::Safe { .. } => "arm_safe",
            Unfit::CommandsRefused { .. } => "commands_refused",
        }
    }

    /// The reason in words, for arm `arm`: what the status line shows.
    pub fn describe(&self, arm: u16) -> String {
        match *self {
            Unfit::Gone => format!("arm_gone: arm {arm}, its agent's liveliness token vanished"),
            Unfit::NotReported => {
                format!("arm_restarted: arm {arm}, its agent came back and has not reported yet")
            }
            Unfit::Stale { age_ns } => format!(
                "arm_stale: arm {arm}, its latest state is {:.1} ms old",
                age_ns as f64 * 1e-6
            ),
            Unfit::Safe {
                for_ns,
                estopped,
                robot_fault,
            } => {
                let why = if estopped {
                    "the emergency stop is engaged"
                } else if robot_fault {
                    "the robot reports a fault"
                } else {
                    "its local safe mode"
                };
                format!(
                    "arm_safe: arm {arm}, {why}, for {:.1} ms",
                    for_ns as f64 * 1e-6
                )
            }
            Unfit::CommandsRefused {
                kind,
                late_ns,
                for_ns,
            } => {
                let lateness = if kind == RefusalKind::Expired {
                    format!(", {:.1} ms after their validity", late_ns as f64 * 1e-6)
                } else {
                    String::new()
                };
                format!(
                    "commands_refused: arm {arm}, {}{lateness}, for {:.0} ms",
                    kind.name(),
                    for_ns as f64 * 1e-6
                )
            }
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
    /// Since when (coordinator clock) its agent refuses the newest commands for a
    /// reason of the link.
    pub refused_since_ns: Option<u64>,
    /// The newest refusal its states echo.
    pub refusal: Option<RefusalEcho>,
    /// The validity of the last command sent to it, ns (0: none sent yet).
    pub validity_ns: u64,
    /// Its latest state is the first in a corrected base frame (its
    /// `base_revision` grew) and the reference has not been re-anchored to it yet.
    pub rebased: bool,
}

impl Arm {
    /// An arm not heard from.
    pub fn new() -> Self {
        Self {
            latest: None,
            link: ArmLink::new(),
            safe_since_ns: None,
            fresh: false,
            refused_since_ns: None,
            refusal: None,
            validity_ns: 0,
            rebased: false,
        }
    }

    /// Takes an accepted state that arrived at `now_ns` (`sent_up_to`: the newest
    /// command sequence number sent); returns a new round-trip sample, if the state
    /// carries one.
    pub fn accept(&mut self, now_ns: u64, state: &ArmState, sent_up_to: u64) -> Option<f64> {
        let rtt = self.link.on_state(now_ns, state, sent_up_to);
        self.safe_since_ns = match (state.mode, self.safe_since_ns) {
            (AgentMode::Safe, None) => Some(now_ns),
            (AgentMode::Safe, since) => since,
            _ => None,
        };
        // The newest command that arrived was refused (its seq is past the last
        // accepted one) for a reason of the link: since when.
        let refused = ours(state, sent_up_to);
        self.refusal = refused;
        self.refused_since_ns = match refused {
            Some(r) if r.seq > state.echo.seq && r.kind.is_link_trouble() => {
                Some(self.refused_since_ns.unwrap_or(now_ns))
            }
            _ => None,
        };
        match &mut self.latest {
            Some(held) => {
                self.rebased |= held.base_revision != state.base_revision;
                held.assign(state);
            }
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

    /// Why the arm does not let the cell run at `now_ns` (coordinator rule 4), if it
    /// does not; the first reason of: its liveliness token gone, not reported since
    /// it came back, its state older than the stale limit, in its local safe mode
    /// for longer than the grace (or at all, under an emergency stop or a robot-side
    /// fault), its agent refusing the newest commands for a reason of the link for
    /// longer than `refused_after_ns`. An arm in safe mode holds its pose: if the
    /// others went on with the task they would fight it (a soak without this rule
    /// crushed the object with 1 kN). The stale limit and the safe grace follow the
    /// validity of its commands.
    pub fn unfit(&self, now_ns: u64, t: &TimingConfig) -> Option<Unfit> {
        if !self.link.alive {
            return Some(Unfit::Gone);
        }
        let Some(latest) = &self.latest else {
            return Some(Unfit::NotReported);
        };
        let validity = self.validity_ns;
        if self.link.age_ns > t.stale_after_for(validity) {
            return Some(Unfit::Stale {
                age_ns: self.link.age_ns,
            });
        }
        let estopped = latest.health.estopped;
        let robot_fault = latest.health.robot_fault.is_some();
        if let Some(since) = self.safe_since_ns {
            let for_ns = now_ns.saturating_sub(since);
            if estopped || robot_fault || for_ns > t.safe_grace_for(validity) {
                return Some(Unfit::Safe {
                    for_ns,
                    estopped,
                    robot_fault,
                });
            }
        }
        if let (Some(since), Some(r)) = (self.refused_since_ns, self.refusal) {
            let for_ns = now_ns.saturating_sub(since);
            if for_ns > t.refused_after_ns {
                return Some(Unfit::CommandsRefused {
                    kind: r.kind,
                    late_ns: r.late_ns,
                    for_ns,
                });
            }
        }
        None
    }
}

impl Default for Arm {
    fn default() -> Self {
        Self::new()
    }
}
