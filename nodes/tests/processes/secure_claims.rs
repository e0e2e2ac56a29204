//! What a stolen arm certificate cannot claim on a secured cell: another arm's or the
//! coordinator's liveliness (a restarting agent of arm 1 would then refuse to start,
//! believing its arm taken), the coordinator's task service (answering an operator's
//! submission with a forged acceptance), nor a task of its own. Each refusal is
//! paired with its control: the rightful owner's token does make a second agent
//! refuse, and the coordinator's answer does reach the operator, over the same links.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use coop_protocol::keys::CellKeys;
use zenoh::Wait;

fn session(config: &Path, listen: Option<&str>, connect: &[&str]) -> zenoh::Session {
    common::secure_session(config, listen, connect)
}

/// A queryable on `key` that answers `answer` and counts the queries it was given.
fn answering(
    s: &zenoh::Session,
    key: String,
    answer: &'static str,
) -> (Arc<AtomicU64>, zenoh::query::Queryable<()>) {
    let n = Arc::new(AtomicU64::new(0));
    let count = n.clone();
    let q = s
        .declare_queryable(key.clone())
        .callback(move |query| {
            count.fetch_add(1, Ordering::Relaxed);
            query.reply(key.clone(), answer).wait().ok();
        })
        .wait()
        .unwrap();
    (n, q)
}

/// Every answer to a query on `key` within `timeout`.
fn ask(s: &zenoh::Session, key: &str, timeout: Duration) -> Vec<String> {
    // Unconsolidated: Zenoh would otherwise keep one answer per key, and a forged
    // answer on the coordinator's key could hide behind (or replace) the real one.
    let replies = s
        .get(key)
        .payload("task")
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .wait()
        .unwrap();
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(sample) = r.result() {
            out.push(sample.payload().try_to_string().unwrap().into_owned());
        }
    }
    out
}

/// Tokens of `key` that a liveliness query from `s` is told of.
fn alive(s: &zenoh::Session, key: &str) -> usize {
    let replies = s
        .liveliness()
        .get(key)
        .timeout(Duration::from_millis(300))
        .wait()
        .unwrap();
    let mut n = 0;
    while let Ok(r) = replies.recv() {
        n += usize::from(r.result().is_ok());
    }
    n
}

/// Waits until `s` hears a put on `key` (the link to its publisher is up).
fn hears(s: &zenoh::Session, key: &str, publisher: &zenoh::Session) -> bool {
    let sub = s.declare_subscriber(key).wait().unwrap();
    let until = Instant::now() + Duration::from_secs(10);
    while Instant::now() < until {
        publisher.put(key, "ping").wait().unwrap();
        if sub
            .recv_timeout(Duration::from_millis(50))
            .unwrap()
            .is_some()
        {
            return true;
        }
    }
    false
}

#[test]
fn a_stolen_arm_certificate_claims_no_other_arm_nor_the_coordinators_service() {
    let _machine = common::one_cell_at_a_time();
    let cell = format!("claims{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("coop-test-{cell}"));
    let certificates = common::Certificates::issue(&cell, &dir.join("certs"));
    let config = |role: &str| -> PathBuf { certificates.config(role) };
    let keys = CellKeys::new("coop", &cell).unwrap();
    let (coord_ep, thief_ep, owner_ep) = (
        common::tls_endpoint(),
        common::tls_endpoint(),
        common::tls_endpoint(),
    );

    // The coordinator's task service, and a thief with arm 0's certificate that
    // claims arm 1 and the coordinator and offers the task service too.
    let coordinator = session(&config("coordinator"), Some(&coord_ep), &[]);
    let (coordinator_queries, _service) = answering(&coordinator, keys.task(), "coordinator");
    let thief = session(&config("arm-0"), Some(&thief_ep), &[&coord_ep]);
    let _arm1 = thief
        .liveliness()
        .declare_token(keys.agent_alive(1))
        .wait()
        .unwrap();
    let _coord = thief
        .liveliness()
        .declare_token(keys.coordinator_alive())
        .wait()
        .unwrap();
    let (thief_queries, _forged) = answering(&thief, keys.task(), "forged");
    let (thief_control_queries, _forged_control) = answering(&thief, keys.task_control(), "forged");

    // Arm 1's agent restarting: connected to both, it hears arm 0's own state from
    // the thief (the link is up and the thief's own keys pass) ...
    let restarted = session(&config("arm-1"), None, &[&coord_ep, &thief_ep]);
    assert!(
        hears(&restarted, &keys.state(0), &thief),
        "the restarted agent never heard the thief's own key: no link to test over"
    );
    // ... yet is told of neither forged token, and starts.
    assert_eq!(alive(&restarted, &keys.agent_alive(1)), 0);
    assert_eq!(alive(&restarted, &keys.coordinator_alive()), 0);
    coop_nodes::agent::refuse_if_taken(&restarted, &keys, 1)
        .expect("a forged token of arm 1 made its agent refuse to start");

    // The operator's submission reaches the coordinator only, and only its answer
    // comes back; the thief's own submission reaches nobody.
    let operator = session(&config("operator"), None, &[&coord_ep, &thief_ep]);
    assert!(hears(&operator, &keys.state(0), &thief));
    assert_eq!(
        ask(&operator, &keys.task(), Duration::from_secs(1)),
        ["coordinator"]
    );
    assert!(ask(&operator, &keys.task_control(), Duration::from_millis(500)).is_empty());
    assert_eq!(coordinator_queries.load(Ordering::Relaxed), 1);
    // (Its own queryable answers it, in its own session.)
    assert_eq!(
        ask(&thief, &keys.task(), Duration::from_millis(500)),
        ["forged"]
    );
    assert_eq!(coordinator_queries.load(Ordering::Relaxed), 1);
    assert_eq!(
        thief_queries.load(Ordering::Relaxed),
        1,
        "the operator's reached it"
    );
    assert_eq!(thief_control_queries.load(Ordering::Relaxed), 0);

    // The control: arm 1's rightful owner holds its token, and a second agent for
    // arm 1 over the same kind of link is told of it and refuses.
    let owner = session(&config("arm-1"), Some(&owner_ep), &[&coord_ep]);
    let _token = owner
        .liveliness()
        .declare_token(keys.agent_alive(1))
        .wait()
        .unwrap();
    let second = session(&config("arm-1"), None, &[&owner_ep, &thief_ep]);
    assert!(hears(&second, &keys.state(1), &owner));
    assert_eq!(alive(&second, &keys.agent_alive(1)), 1);
    let refused = coop_nodes::agent::refuse_if_taken(&second, &keys, 1)
        .expect_err("the owner's token did not make a second agent refuse");
    assert!(
        refused.to_string().contains("arm 1 already has an agent"),
        "{refused}"
    );
    for s in [second, owner, operator, restarted, thief, coordinator] {
        s.close().wait().unwrap();
    }
    std::fs::remove_dir_all(&dir).ok();
}
