//! One agent per arm: before an agent declares its arm's liveliness token, it makes
//! sure no other agent holds the arm. A second agent for a taken arm is refused and the
//! first keeps control.
//!
//! Two kinds of evidence, because peers do not pass on each other's tokens (a second
//! agent that only talks to the world and the coordinator cannot see the first's
//! token itself): a reply to a liveliness query for the arm's token, and the
//! coordinator's status, which says whose tokens it sees and how old each arm's
//! latest state is. The rule: [`ROUNDS`] rounds, each a query (the shell gives it
//! [`QUERY_TIMEOUT_NS`]) and then a pause of [`PAUSE_NS`] (a query with nobody to
//! answer ends at once: asking in a loop would spin); statuses are taken whenever
//! they come, and one more look at them ends the claim. A status counts when it sees
//! the arm's token alive and its state under [`FRESH_NS`] old.
//!
//! Sans-IO like the cores: [`Claim::handle`] takes what came (with the time),
//! [`Claim::poll`] says what to do next. `nodes/src/agent.rs` drives it with Zenoh.

/// Queries made before the arm counts as free.
pub const ROUNDS: u32 = 3;
/// How long the shell lets one liveliness query wait for replies, ns.
pub const QUERY_TIMEOUT_NS: u64 = 100_000_000;
/// The pause after each query, ns.
pub const PAUSE_NS: u64 = 100_000_000;
/// A coordinator's view of the arm counts when its latest state is younger, ns.
pub const FRESH_NS: u64 = 1_000_000_000;

/// What came in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClaimInput {
    /// A coordinator status, as it describes this arm: its token `alive`, its latest
    /// state `age_ns` old.
    Status {
        /// The coordinator sees the arm's token.
        alive: bool,
        /// Age of the arm's latest state at the coordinator, ns.
        age_ns: u64,
    },
    /// A liveliness query got a reply: the arm's token is alive.
    TokenReply,
    /// The query asked for by [`ClaimStep::Query`] ended.
    QueryEnded,
}

/// What the shell does next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClaimStep {
    /// Send a liveliness query for the arm's token (with [`QUERY_TIMEOUT_NS`]); hand in
    /// each reply, then [`ClaimInput::QueryEnded`].
    Query,
    /// Wait until this instant (handing in any status that comes), then poll again.
    WaitUntil(u64),
    /// The claim is decided.
    Decided(Result<(), Taken>),
}

/// The arm has an agent already.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Taken {
    /// Its token answered a query.
    #[error("arm {arm}'s token answered: another agent holds it")]
    Token {
        /// The arm.
        arm: u16,
    },
    /// The coordinator sees its token and fresh states.
    #[error(
        "the coordinator sees arm {arm}'s token and its states ({:.0} ms old): another agent holds it",
        *.age_ns as f64 * 1e-6
    )]
    Coordinator {
        /// The arm.
        arm: u16,
        /// Age of the arm's latest state at the coordinator, ns.
        age_ns: u64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The next query is to be sent.
    Ask,
    /// A query is out.
    Querying,
    /// Pausing after a query.
    Pausing { until_ns: u64 },
    /// Decided.
    Done(Result<(), Taken>),
}

/// The claim on arm `arm`, from its start to its decision.
#[derive(Debug, Clone)]
pub struct Claim {
    arm: u16,
    /// Queries ended so far.
    queries: u32,
    phase: Phase,
}

impl Claim {
    /// A claim on arm `arm`, starting now.
    pub fn new(arm: u16) -> Self {
        Self {
            arm,
            queries: 0,
            phase: Phase::Ask,
        }
    }

    /// Takes in what came at `now_ns`. Evidence that the arm is taken decides at
    /// once; nothing changes a decided claim.
    pub fn handle(&mut self, now_ns: u64, input: ClaimInput) {
        if matches!(self.phase, Phase::Done(_)) {
            return;
        }
        let arm = self.arm;
        match input {
            ClaimInput::Status { alive, age_ns } if alive && age_ns < FRESH_NS => {
                self.phase = Phase::Done(Err(Taken::Coordinator { arm, age_ns }));
            }
            ClaimInput::Status { .. } => {}
            ClaimInput::TokenReply => self.phase = Phase::Done(Err(Taken::Token { arm })),
            ClaimInput::QueryEnded if self.phase == Phase::Querying => {
                self.queries += 1;
                self.phase = Phase::Pausing {
                    until_ns: now_ns.saturating_add(PAUSE_NS),
                };
            }
            ClaimInput::QueryEnded => {}
        }
    }

    /// What to do at `now_ns`. After the last pause, the statuses handed in so far
    /// are the last look: nothing said the arm is taken, so it is free.
    pub fn poll(&mut self, now_ns: u64) -> ClaimStep {
        match self.phase {
            Phase::Done(result) => ClaimStep::Decided(result),
            Phase::Ask => {
                self.phase = Phase::Querying;
                ClaimStep::Query
            }
            // A query is out: its replies and end are awaited (the shell's query
            // ends by its own timeout).
            Phase::Querying => ClaimStep::WaitUntil(now_ns),
            Phase::Pausing { until_ns } if now_ns < until_ns => ClaimStep::WaitUntil(until_ns),
            Phase::Pausing { .. } if self.queries < ROUNDS => {
                self.phase = Phase::Querying;
                ClaimStep::Query
            }
            Phase::Pausing { .. } => {
                self.phase = Phase::Done(Ok(()));
                ClaimStep::Decided(Ok(()))
            }
        }
    }

    /// The decision, once there is one.
    pub fn decided(&self) -> Option<Result<(), Taken>> {
        match self.phase {
            Phase::Done(r) => Some(r),
            _ => None,
        }
    }
}
