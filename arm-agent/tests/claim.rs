//! One agent per arm, in simulated time: the claim asks three times, 100 ms apart,
//! and takes the coordinator's statuses whenever they come; any evidence of another
//! agent decides at once.

use arm_agent::claim::{
    Claim, ClaimInput, ClaimStep, FRESH_NS, PAUSE_NS, QUERY_TIMEOUT_NS, ROUNDS, Taken,
};

const MS: u64 = 1_000_000;

/// What the claiming agent's network holds.
#[derive(Default)]
struct Network {
    /// Coordinator statuses for the arm: (arrival, alive, age of its state).
    statuses: Vec<(u64, bool, u64)>,
    /// From when the arm's token answers queries.
    token_from_ns: Option<u64>,
    /// How long a query takes to end (with nobody to answer, at once; at most the
    /// shell's timeout).
    query_ns: u64,
}

/// The claim's course: its decision, when, and when each query went out.
struct Course {
    result: Result<(), Taken>,
    decided_ns: u64,
    queries: Vec<u64>,
}

fn claim(net: &Network) -> Course {
    assert!(net.query_ns <= QUERY_TIMEOUT_NS);
    let mut c = Claim::new(3);
    let (mut now, mut next_status, mut queries) = (0u64, 0usize, Vec::new());
    for _ in 0..1000 {
        while let Some(&(at, alive, age_ns)) = net.statuses.get(next_status)
            && at <= now
        {
            c.handle(now, ClaimInput::Status { alive, age_ns });
            next_status += 1;
        }
        match c.poll(now) {
            ClaimStep::Query => {
                queries.push(now);
                now += net.query_ns;
                if net.token_from_ns.is_some_and(|t| t <= now) {
                    c.handle(now, ClaimInput::TokenReply);
                }
                c.handle(now, ClaimInput::QueryEnded);
            }
            ClaimStep::WaitUntil(t) => {
                let status = net.statuses.get(next_status).map(|s| s.0);
                now = status.filter(|&s| s < t).unwrap_or(t).max(now);
            }
            ClaimStep::Decided(result) => {
                assert_eq!(c.decided(), Some(result));
                return Course {
                    result,
                    decided_ns: now,
                    queries,
                };
            }
        }
    }
    panic!("the claim never decided");
}

#[test]
fn a_free_arm_is_claimed_after_three_queries_a_pause_apart() {
    let course = claim(&Network {
        query_ns: MS,
        ..Network::default()
    });
    assert_eq!(course.result, Ok(()));
    assert_eq!(course.queries, vec![0, 101 * MS, 202 * MS]);
    assert_eq!(ROUNDS, 3);
    assert_eq!(course.decided_ns, 3 * (MS + PAUSE_NS));
}

#[test]
fn a_token_that_answers_any_query_means_the_arm_is_taken() {
    let course = claim(&Network {
        token_from_ns: Some(150 * MS),
        query_ns: MS,
        ..Network::default()
    });
    assert_eq!(course.result, Err(Taken::Token { arm: 3 }));
    // The third query (at 202 ms) met it; no fourth.
    assert_eq!(course.queries.len(), 3);
    assert_eq!(course.decided_ns, 203 * MS);
    assert_eq!(
        course.result.unwrap_err().to_string(),
        "arm 3's token answered: another agent holds it"
    );
}

#[test]
fn a_coordinator_that_sees_the_arm_decides_when_its_status_comes() {
    // A status in the last pause: the claim ends then, not at the pause's end.
    let course = claim(&Network {
        statuses: vec![(250 * MS, true, 5 * MS)],
        query_ns: MS,
        ..Network::default()
    });
    assert_eq!(
        course.result,
        Err(Taken::Coordinator {
            arm: 3,
            age_ns: 5 * MS
        })
    );
    assert_eq!(course.decided_ns, 250 * MS);
    assert!(
        course
            .result
            .unwrap_err()
            .to_string()
            .contains("(5 ms old)"),
        "{:?}",
        course.result
    );
}

#[test]
fn a_coordinator_whose_view_is_stale_or_without_the_token_is_no_evidence() {
    // Every 10 ms: the arm's last state a second old (an agent that died), or
    // fresh states with no token (its agent is leaving).
    let statuses = (0..40u64)
        .map(|k| {
            (
                k * 10 * MS,
                k % 2 == 0,
                if k % 2 == 0 { FRESH_NS } else { 0 },
            )
        })
        .collect();
    let course = claim(&Network {
        statuses,
        query_ns: MS,
        ..Network::default()
    });
    assert_eq!(course.result, Ok(()));
    assert_eq!(course.queries.len(), 3);
}

#[test]
fn nothing_changes_a_decided_claim() {
    let mut c = Claim::new(0);
    assert_eq!(c.poll(0), ClaimStep::Query);
    c.handle(MS, ClaimInput::TokenReply);
    c.handle(MS, ClaimInput::QueryEnded);
    c.handle(
        MS,
        ClaimInput::Status {
            alive: false,
            age_ns: 0,
        },
    );
    assert_eq!(
        c.poll(10 * PAUSE_NS),
        ClaimStep::Decided(Err(Taken::Token { arm: 0 }))
    );
    // A stray end of a query that was never asked for counts no round.
    let mut c = Claim::new(0);
    c.handle(0, ClaimInput::QueryEnded);
    assert_eq!(c.poll(0), ClaimStep::Query);
}
