//! The bridge's Zenoh shell: it follows the cell (status and truth only, at most
//! 100 Hz), publishes the [`translate`](crate::translate) messages as rmw_zenoh does —
//! a liveliness token for the node and for each publisher and subscription, CDR
//! bodies, each publication's attachment — and turns goal poses and cancels from ROS
//! into the coordinator's task requests, publishing the outcomes back.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coop_link::follow::Follow;
use coop_protocol::PROTOCOL_VERSION;
use coop_protocol::keys::CellKeys;
use coop_protocol::task::{TaskAction, TaskControl, TaskEnded, TaskReply};
use coop_protocol::wire::{decode_any, encode};
use coop_scene::CellGeometry;
use serde::Serialize;
use zenoh::Wait;

use crate::cdr;
use crate::description::urdf;
use crate::graph::{self, Durability, Endpoint, EntityKind, Node, Qos};
use crate::msgs::{PoseStamped, StringMsg};
use crate::translate::{self, goal_task};
use crate::types::{self, Definition};

/// What the bridge needs to run.
pub struct BridgeOptions {
    /// The cell's keys.
    pub keys: CellKeys,
    /// The ROS node (its namespace holds the cell's topics).
    pub node: Node,
    /// Publications per second (≤ 100).
    pub rate_hz: f64,
    /// Stop after this long (`None`: until killed).
    pub duration: Option<Duration>,
}

/// What the bridge did.
#[derive(Debug, Default, Clone, Serialize)]
pub struct BridgeSummary {
    /// Publication rounds.
    pub rounds: u64,
    /// Goals turned into task requests.
    pub goals: u64,
    /// Goals refused before reaching the coordinator (bad frame, not finite, undecodable).
    pub goals_refused: u64,
    /// Cancels sent.
    pub cancels: u64,
    /// Statuses taken in.
    pub statuses: u64,
}

/// Where a ROS publisher's samples go.
enum Sink {
    /// Volatile: a put on the session.
    Volatile,
    /// Transient local, as rmw_zenoh does it: Zenoh's advanced publisher, whose cache
    /// late advanced subscribers query (and which they detect by its token).
    Cached(Box<zenoh_ext::AdvancedPublisher<'static>>),
}

/// One ROS publisher: its key, its GID and its sequence.
struct RosPublisher {
    key: String,
    gid: [u8; 16],
    seq: AtomicU64,
    sink: Sink,
    _token: zenoh::liveliness::LivelinessToken,
}

impl RosPublisher {
    fn put<T: Serialize>(&self, session: &zenoh::Session, msg: &T) {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed) as i64 + 1;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        let attachment = graph::attachment(seq, now, &self.gid).to_vec();
        let _ = match &self.sink {
            Sink::Volatile => session
                .put(&self.key, cdr::encode(msg))
                .attachment(attachment)
                .wait(),
            Sink::Cached(p) => p.put(cdr::encode(msg)).attachment(attachment).wait(),
        };
    }
}

/// The node's graph entities: ids handed out in declaration order after the node's.
struct Graph {
    session: zenoh::Session,
    node: Node,
    next_id: u32,
    _node_token: zenoh::liveliness::LivelinessToken,
}

impl Graph {
    fn new(session: zenoh::Session, node: Node) -> anyhow::Result<Self> {
        let token = session
            .liveliness()
            .declare_token(node.token())
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the node's token: {e}"))?;
        let next_id = node.id + 1;
        Ok(Self {
            session,
            node,
            next_id,
            _node_token: token,
        })
    }

    fn endpoint(&mut self, kind: EntityKind, topic: &str, d: Definition, qos: Qos) -> Endpoint {
        let id = self.next_id;
        self.next_id += 1;
        Endpoint {
            kind,
            id,
            topic: topic.into(),
            definition: d,
            qos,
        }
    }

    fn token(&self, e: &Endpoint) -> anyhow::Result<(String, zenoh::liveliness::LivelinessToken)> {
        let key = self.node.endpoint_token(e);
        let t = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        Ok((key, t))
    }

    fn publisher(&mut self, topic: &str, d: Definition, qos: Qos) -> anyhow::Result<RosPublisher> {
        use zenoh_ext::{AdvancedPublisherBuilderExt, CacheConfig};
        let e = self.endpoint(EntityKind::Publisher, topic, d, qos);
        let (token_key, token) = self.token(&e)?;
        let key = self.node.data_key(topic, &d);
        let sink = match qos.durability {
            Durability::Volatile => Sink::Volatile,
            Durability::TransientLocal => Sink::Cached(Box::new(
                self.session
                    .declare_publisher(key.clone())
                    .cache(CacheConfig::default().max_samples(qos.depth))
                    .publisher_detection()
                    .wait()
                    .map_err(|e| anyhow::anyhow!("declaring the cached publisher {key}: {e}"))?,
            )),
        };
        Ok(RosPublisher {
            key,
            gid: graph::gid(&token_key),
            seq: AtomicU64::new(0),
            sink,
            _token: token,
        })
    }

    fn subscription(
        &mut self,
        topic: &str,
        d: Definition,
        callback: impl Fn(&[u8]) + Send + Sync + 'static,
    ) -> anyhow::Result<(
        zenoh::pubsub::Subscriber<()>,
        zenoh::liveliness::LivelinessToken,
    )> {
        let e = self.endpoint(EntityKind::Subscription, topic, d, Qos::default_with(10));
        let (_, token) = self.token(&e)?;
        let key = self.node.data_key(topic, &d);
        let sub = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |s| callback(&s.payload().to_bytes()))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        Ok((sub, token))
    }
}

/// A topic under the node's namespace.
fn topic(node: &Node, rest: &str) -> String {
    format!("{}/{rest}", node.namespace.trim_end_matches('/'))
}

/// What ROS asked of the cell, handed to the loop.
enum Ask {
    Goal(PoseStamped),
    Cancel(String),
}

/// Runs the bridge: `cell_session` talks to the cell, `ros_session` to ROS (they may
/// be one session).
pub fn run(
    cell: &CellGeometry,
    cell_session: &zenoh::Session,
    ros_session: zenoh::Session,
    options: &BridgeOptions,
    stop: fn() -> bool,
) -> anyhow::Result<BridgeSummary> {
    let node = options.node.clone();
    let follow = Follow::new(cell_session, &options.keys)?;
    let mut graph = Graph::new(ros_session.clone(), node.clone())?;
    let publishers = Publishers::declare(&mut graph, cell, &node)?;
    let asks: Arc<Mutex<Vec<Ask>>> = Arc::default();
    let refused = Arc::new(AtomicU64::new(0));
    let (a, r) = (asks.clone(), refused.clone());
    let _goal = graph.subscription(&topic(&node, "goal_pose"), types::POSE_STAMPED, move |b| {
        match cdr::decode::<PoseStamped>(b) {
            Ok(g) => a.lock().expect("not poisoned").push(Ask::Goal(g)),
            Err(_) => {
                r.fetch_add(1, Ordering::Relaxed);
            }
        }
    })?;
    let a = asks.clone();
    let _cancel = graph.subscription(&topic(&node, "cancel"), types::STRING, move |b| {
        if let Ok(s) = cdr::decode::<StringMsg>(b) {
            a.lock().expect("not poisoned").push(Ask::Cancel(s.data));
        }
    })?;
    // Task ends, told back as outcomes.
    let ended: Arc<Mutex<Vec<TaskEnded>>> = Arc::default();
    let e = ended.clone();
    let _ends = cell_session
        .declare_subscriber(options.keys.task_events())
        .callback(move |s| {
            if let Ok(t) = decode_any::<TaskEnded>(&s.payload().to_bytes()) {
                e.lock().expect("not poisoned").push(t);
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the task events: {e}"))?;

    let period = Duration::from_secs_f64(1.0 / options.rate_hz.clamp(0.1, 100.0));
    let start = Instant::now();
    let mut summary = BridgeSummary::default();
    // Transient local: told once, kept in the publishers' caches for late subscribers.
    for (p, m) in &publishers.descriptions {
        p.put(&ros_session, m);
    }
    let mut next = Instant::now();
    while options.duration.is_none_or(|d| start.elapsed() < d) && !stop() {
        next += period;
        let stamp = wall_clock_ns();
        let (status, truth) = follow.with(|l| (l.status.clone(), l.truth.clone()));
        summary.statuses = follow.with(|l| l.statuses);
        if let Some(status) = &status {
            let f = translate::frame(cell, status, truth.as_ref(), stamp);
            publishers.frame(&ros_session, &f);
            summary.rounds += 1;
        }
        for ask in std::mem::take(&mut *asks.lock().expect("not poisoned")) {
            let told = answer(ask, cell_session, &options.keys, &mut summary);
            publishers
                .outcome
                .put(&ros_session, &StringMsg { data: told });
        }
        for end in std::mem::take(&mut *ended.lock().expect("not poisoned")) {
            let data = serde_json::json!({ "ended": end }).to_string();
            publishers.outcome.put(&ros_session, &StringMsg { data });
        }
        summary.goals_refused = summary.goals_refused.max(refused.load(Ordering::Relaxed));
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(summary)
}

/// What the bridge publishes to ROS.
struct Publishers {
    tf: RosPublisher,
    diagnostics: RosPublisher,
    joints: Vec<RosPublisher>,
    wrenches: Vec<RosPublisher>,
    /// Each arm's latched description, with its message.
    descriptions: Vec<(RosPublisher, StringMsg)>,
    /// Per pair, the internal wrench and its desired value.
    internal: Vec<(RosPublisher, RosPublisher)>,
    outcome: RosPublisher,
}

impl Publishers {
    /// Every topic of the cell's node `node`.
    fn declare(graph: &mut Graph, cell: &CellGeometry, node: &Node) -> anyhow::Result<Self> {
        let q10 = Qos::default_with(10);
        let tf = graph.publisher("/tf", types::TF_MESSAGE, Qos::default_with(100))?;
        let diagnostics = graph.publisher("/diagnostics", types::DIAGNOSTIC_ARRAY, q10)?;
        let mut joints = Vec::new();
        let mut wrenches = Vec::new();
        let mut descriptions = Vec::new();
        for arm in &cell.arms {
            let a = graph::ros_token(&arm.name);
            joints.push(graph.publisher(
                &topic(node, &format!("{a}/joint_states")),
                types::JOINT_STATE,
                q10,
            )?);
            wrenches.push(graph.publisher(
                &topic(node, &format!("{a}/wrench")),
                types::WRENCH_STAMPED,
                q10,
            )?);
            descriptions.push((
                graph.publisher(
                    &topic(node, &format!("{a}/robot_description")),
                    types::STRING,
                    Qos::latched(),
                )?,
                StringMsg { data: urdf(arm) },
            ));
        }
        let pairs = cell.arms.len().saturating_sub(1);
        let internal: Vec<(RosPublisher, RosPublisher)> = (0..pairs)
            .map(|i| {
                Ok((
                    graph.publisher(
                        &topic(node, &format!("internal_wrench/pair{i}")),
                        types::WRENCH_STAMPED,
                        q10,
                    )?,
                    graph.publisher(
                        &topic(node, &format!("internal_wrench_desired/pair{i}")),
                        types::WRENCH_STAMPED,
                        q10,
                    )?,
                ))
            })
            .collect::<anyhow::Result<_>>()?;
        let outcome = graph.publisher(&topic(node, "task_outcome"), types::STRING, q10)?;
        Ok(Self {
            tf,
            diagnostics,
            joints,
            wrenches,
            descriptions,
            internal,
            outcome,
        })
    }

    /// One round of the cell's state: TF, diagnostics, joints, wrenches, internal
    /// wrenches.
    fn frame(&self, session: &zenoh::Session, f: &translate::RosFrame) {
        self.tf.put(session, &f.tf);
        self.diagnostics.put(session, &f.diagnostics);
        for (p, m) in self.joints.iter().zip(&f.joints) {
            if let Some(m) = m {
                p.put(session, m);
            }
        }
        for (p, m) in self.wrenches.iter().zip(&f.wrenches) {
            if let Some(m) = m {
                p.put(session, m);
            }
        }
        for ((ph, pd), (h, d)) in self.internal.iter().zip(&f.internal) {
            ph.put(session, h);
            pd.put(session, d);
        }
    }
}

/// A ROS user's goal or cancel, handed to the cell; what to tell them back.
fn answer(
    ask: Ask,
    cell_session: &zenoh::Session,
    keys: &CellKeys,
    summary: &mut BridgeSummary,
) -> String {
    match ask {
        Ask::Goal(g) => match goal_task(&g) {
            Ok(request) => {
                summary.goals += 1;
                let mut buf = Vec::new();
                encode(&request, &mut buf);
                ask_cell(cell_session, &keys.task(), buf, "goal")
            }
            Err(e) => {
                summary.goals_refused += 1;
                format!("{{\"goal\": \"refused\", \"reason\": {:?}}}", e.to_string())
            }
        },
        Ask::Cancel(id) => {
            summary.cancels += 1;
            let control = TaskControl {
                version: PROTOCOL_VERSION,
                action: TaskAction::Cancel,
                id: id.trim().parse().ok(),
            };
            let mut buf = Vec::new();
            encode(&control, &mut buf);
            ask_cell(cell_session, &keys.task_control(), buf, "cancel")
        }
    }
}

/// ROS stamps are wall-clock time.
fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Sends a task query and tells its reply as JSON (`{"goal": reply}`).
fn ask_cell(session: &zenoh::Session, key: &str, payload: Vec<u8>, what: &str) -> String {
    let reply = session
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs(5))
        .wait()
        .ok()
        .and_then(|r| r.recv().ok())
        .and_then(|r| r.result().ok().map(|s| s.payload().to_bytes().to_vec()));
    match reply.map(|b| decode_any::<TaskReply>(&b)) {
        Some(Ok(r)) => serde_json::json!({ what: r }).to_string(),
        Some(Err(e)) => {
            serde_json::json!({ what: "undecodable reply", "reason": e.to_string() }).to_string()
        }
        None => serde_json::json!({ what: "no coordinator answered within 5 s" }).to_string(),
    }
}
