//! The task interface keeps its contract over Zenoh: a client that knows only
//! `docs/tasks.md` and `docs/protocol.md` — raw CBOR on the documented keys — gets
//! exactly what they say from a launched cell (issue 32's list): refusals that name
//! the wrong field and why, in plain words; integers accepted for reals; unknown
//! fields refused; the id a refusal used up in its reply and in its `TaskEnded`;
//! `already_paused` for every second pause; progress that stops while paused; where
//! the object was left (`rest`, `place_error`) in every done task's `TaskEnded`.

use std::time::{Duration, Instant};

use ciborium::Value;
use coop_protocol::keys::CellKeys;
use coop_protocol::task::{ReplyOutcome, TaskEnded, TaskOutcome, TaskReply, TaskRequest};
use coop_protocol::wire::{decode_any, decode_status, encode};
use coop_protocol::{CoordinatorStatus, Pose};
use zenoh::Wait;

use crate::common;

/// A valid request, as the CBOR tree a client builds: back to where the box lies.
fn valid() -> Value {
    let r = TaskRequest::carry_to(Pose {
        position: [0.3, 0.0, 0.35],
        orientation: [1.0, 0.0, 0.0, 0.0],
    });
    let mut bytes = Vec::new();
    encode(&r, &mut bytes);
    ciborium::from_reader(bytes.as_slice()).unwrap()
}

fn bytes(v: &Value) -> Vec<u8> {
    let mut out = Vec::new();
    ciborium::into_writer(v, &mut out).unwrap();
    out
}

/// `v` with `path` (map keys, or list indices as numbers) set to `new` (`None`:
/// the entry added when missing).
fn set(mut v: Value, path: &[&str], new: Value) -> Value {
    fn walk(v: &mut Value, path: &[&str], new: Value) {
        let (head, rest) = path.split_first().expect("a path");
        match v {
            Value::Map(m) => {
                let key = Value::Text(head.to_string());
                match m.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, slot)) if rest.is_empty() => *slot = new,
                    Some((_, slot)) => walk(slot, rest, new),
                    None => m.push((key, new)),
                }
            }
            Value::Array(a) => {
                let i: usize = head.parse().expect("an index");
                if rest.is_empty() {
                    a[i] = new;
                } else {
                    walk(&mut a[i], rest, new);
                }
            }
            other => panic!("no {head} in {other:?}"),
        }
    }
    walk(&mut v, path, new);
    v
}

fn real(x: f64) -> Value {
    Value::Float(x)
}

fn ask(z: &zenoh::Session, key: &str, payload: Vec<u8>) -> TaskReply {
    let replies = z
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs(10))
        .wait()
        .unwrap();
    let reply = replies.recv().expect("the coordinator answers");
    decode_any::<TaskReply>(&reply.result().unwrap().payload().to_bytes()).unwrap()
}

fn control(action: &str, id: Option<u64>) -> Vec<u8> {
    let mut m = vec![
        (Value::Text("version".into()), Value::Integer(1.into())),
        (Value::Text("action".into()), Value::Text(action.into())),
    ];
    if let Some(id) = id {
        m.push((Value::Text("id".into()), Value::Integer(id.into())));
    }
    bytes(&Value::Map(m))
}

/// The status subscription: a ring that keeps the latest few (a FIFO left undrained
/// for seconds would fill and stall the session).
type Inbox = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

/// The latest status received (None: none since the last call).
fn latest(status: &Inbox) -> Option<CoordinatorStatus> {
    let mut last = None;
    while let Ok(Some(s)) = status.try_recv() {
        last = decode_status(&s.payload().to_bytes()).ok();
    }
    last
}

#[test]
fn a_client_written_from_the_docs_gets_what_they_say() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-contract");
    let scenario = common::scenario_path("two-arm-pick-place");
    let mut launch = common::spawn_launch(&scenario, &out, &["--duration", "45"]);
    let (endpoint, log) = common::coordinator_endpoint(&mut launch);
    // The launcher names the endpoint as it starts the coordinator: retry until it
    // listens.
    let args = coop_link::ZenohArgs {
        connect: vec![endpoint],
        mode: Some("client".into()),
        ..Default::default()
    };
    let started = Instant::now();
    let z = loop {
        match args.open() {
            Ok(z) => break z,
            Err(e) if started.elapsed() > Duration::from_secs(30) => panic!("{e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    };
    let keys = CellKeys::new("coop", "two-arm-pick-place").unwrap();
    let events = z.declare_subscriber(keys.task_events()).wait().unwrap();
    let status = z
        .declare_subscriber(keys.status())
        .with(zenoh::handlers::RingChannel::new(16))
        .wait()
        .unwrap();
    // Wait for task 1 (the scenario's) to run.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut running = None;
    while running.is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
        running = latest(&status).and_then(|s| s.task).map(|t| t.id);
    }
    assert_eq!(running, Some(1), "task 1 never ran");

    // Bad submissions: each names its field and why, in plain words, with an id.
    let base = valid();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "mass 0",
            bytes(&set(base.clone(), &["mass"], real(0.0))),
            "`mass`",
        ),
        (
            "mass -1",
            bytes(&set(base.clone(), &["mass"], real(-1.0))),
            "`mass`",
        ),
        (
            "lift -0.1",
            bytes(&set(base.clone(), &["lift"], real(-0.1))),
            "`lift`",
        ),
        (
            "lift inf",
            bytes(&set(base.clone(), &["lift"], real(f64::INFINITY))),
            "`lift`",
        ),
        (
            "limits.speed 0",
            bytes(&set(base.clone(), &["limits", "speed"], real(0.0))),
            "`limits.speed`",
        ),
        (
            "limits.speed NaN",
            bytes(&set(base.clone(), &["limits", "speed"], real(f64::NAN))),
            "`limits.speed`",
        ),
        (
            "a colour",
            bytes(&set(base.clone(), &["colour"], Value::Text("red".into()))),
            "colour",
        ),
        (
            "limts",
            bytes(&set(base.clone(), &["limts"], Value::Map(vec![]))),
            "limts",
        ),
        (
            "a pose's frame",
            bytes(&set(
                base.clone(),
                &["carry", "0", "frame"],
                Value::Text("world".into()),
            )),
            "frame",
        ),
        (
            "a string for a real",
            bytes(&set(
                base.clone(),
                &["carry", "0", "position", "1"],
                Value::Text("a".into()),
            )),
            "carry[0].position[1]",
        ),
        ("truncated", bytes(&base)[..20].to_vec(), "ends early"),
        ("not CBOR", vec![0xff, 0x00, 0x13], "byte"),
    ];
    let mut refused_ids = Vec::new();
    for (what, payload, names) in &cases {
        let r = ask(&z, &keys.task(), payload.clone());
        assert_eq!(r.outcome, ReplyOutcome::Refused, "{what}: {r:?}");
        let f = r.refusal.as_ref().unwrap();
        assert_eq!(f.check, "malformed", "{what}: {f:?}");
        assert!(
            f.detail.contains(names),
            "{what}: {:?} does not name {names}",
            f.detail
        );
        for leak in ["Io(", "Semantic(", "Error {", "UnexpectedEof"] {
            assert!(
                !f.detail.contains(leak),
                "{what}: {:?} leaks {leak}",
                f.detail
            );
        }
        assert_eq!(
            r.queue_position, None,
            "{what}: a refusal has no queue position"
        );
        refused_ids.push(r.id.unwrap_or_else(|| panic!("{what}: the refusal carries no id")));
    }

    // Integers for reals (as cbor2 encodes [0.3, 0, 0.35] with an integer 0 and a
    // unit quaternion [1, 0, 0, 0]): accepted, queued behind task 1; then cancelled
    // in the queue by its id.
    let ints = set(
        set(
            base.clone(),
            &["carry", "0", "position", "1"],
            Value::Integer(0.into()),
        ),
        &["carry", "0", "orientation"],
        Value::Array([1, 0, 0, 0].map(|x| Value::Integer(x.into())).to_vec()),
    );
    let r = ask(&z, &keys.task(), bytes(&ints));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    assert_eq!(r.queue_position, Some(1), "{r:?}");
    let queued = r.id.unwrap();
    let r = ask(&z, &keys.task_control(), control("cancel", Some(queued)));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");

    // Pause twice in a row: the second is `already_paused`; again once the status
    // shows the pause; progress stands still while paused.
    let r = ask(&z, &keys.task_control(), control("pause", None));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");
    let r = ask(&z, &keys.task_control(), control("pause", None));
    assert_eq!(r.refusal.map(|f| f.check), Some("already_paused".into()));
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut paused = None;
    while paused.is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
        paused = latest(&status).and_then(|s| s.task).filter(|t| t.paused);
    }
    assert!(paused.is_some(), "the status never showed the pause");
    std::thread::sleep(Duration::from_millis(200));
    let r = ask(&z, &keys.task_control(), control("pause", None));
    assert_eq!(r.refusal.map(|f| f.check), Some("already_paused".into()));
    // A pause asked between moves takes effect at the next move (a second at most
    // here): from then on nothing advances.
    std::thread::sleep(Duration::from_secs(1));
    let paused = latest(&status).and_then(|s| s.task).expect("still running");
    std::thread::sleep(Duration::from_secs(2));
    let later = latest(&status).and_then(|s| s.task).expect("still running");
    assert!(later.paused);
    assert_eq!(
        (later.fraction, later.time_left),
        (paused.fraction, paused.time_left),
        "progress moved while paused"
    );
    let r = ask(&z, &keys.task_control(), control("resume", None));
    assert_eq!(r.outcome, ReplyOutcome::Accepted, "{r:?}");

    let status_code = launch.wait().unwrap();
    let log = log.join().unwrap();
    assert!(status_code.success(), "sim launch failed:\n{log}");
    let mut ended: Vec<TaskEnded> = Vec::new();
    while let Ok(Some(s)) = events.try_recv() {
        ended.push(decode_any(&s.payload().to_bytes()).unwrap());
    }
    for id in &refused_ids {
        let e = ended.iter().find(|e| e.id == *id);
        assert!(
            e.is_some_and(|e| e.outcome == TaskOutcome::Refused),
            "no TaskEnded refused for id {id}: {ended:?}"
        );
    }
    let cancelled = ended
        .iter()
        .find(|e| e.id == queued)
        .expect("the cancelled task ended");
    assert_eq!(cancelled.outcome, TaskOutcome::Cancelled);
    let done: Vec<_> = ended
        .iter()
        .filter(|e| e.outcome == TaskOutcome::Done)
        .collect();
    assert_eq!(done.len(), 2, "{ended:?}");
    for e in done {
        let err = e
            .place_error
            .expect("a done place tells where the object was left");
        assert!(e.rest.is_some());
        assert!(
            err.position < 1e-3 && err.angle < 1e-2,
            "task {}: {err:?}",
            e.id
        );
    }
    // metrics.json: `reason` is the events' map.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let tasks = json["tasks"].as_array().unwrap();
    let refused = tasks.iter().find(|t| t["outcome"] == "refused").unwrap();
    assert!(refused["reason"]["check"].is_string(), "{refused}");
    std::fs::remove_dir_all(&out).ok();
}
