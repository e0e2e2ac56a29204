//! The cell's coordinator process: a thin shell around [`CoordinatorCore`]. Every
//! input — states, agents' liveliness tokens — arrives in one queue
//! ([`FaultyInbox`], where injected faults apply); the shell waits on it until the
//! core's `poll_timeout()`, feeds the core, publishes its commands (through
//! [`FaultyOutbox`]) and its status, and records every input and output when asked.
//! When to step, what is stale, holds, resyncs, the trip and the orderly stop at the
//! end are the core's rules.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use coop_link::{
    CellArgs, Exposure, FaultArgs, Faults, FaultyInbox, FaultyOutbox, ZenohArgs, control_publisher,
};
use coop_protocol::ArmState;
use coop_protocol::TrafficCounters;
use coop_protocol::keys::CellKeys;
use coop_protocol::latency::{Histogram, LatencySummary};
use coop_protocol::task::{TaskReply, TaskRequest};
use coop_protocol::wire::{DecodeError, decode_state, encode};
use coop_scenario::Scenario;
use coordinator::{
    AccuracySummary, CoordinatorCore, CoordinatorInput, CoordinatorStats, Event, Recorded,
};
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use crate::path_timing::{PathInstants, PathSummary, PathTiming};
use crate::record::CoordinatorRecorder;
use crate::refusals::Refusals;
use crate::task_service::{
    Job, Origin, TaskIncoming, TaskService, answer, decode_control, decode_obstacle,
    decode_request, malformed, refused,
};
use crate::{clock, shutdown};

/// `coordinator` options.
#[derive(Debug, Clone, clap::Args)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    /// Cell and scenario.
    pub cell: CellArgs,
    /// Stop after this many seconds (a scripted task: of task time, default its
    /// scenario's duration; a service runs until stopped unless given this).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Publish the status every N cycles (and at every change of mode).
    #[arg(long, default_value_t = 10)]
    pub status_every: u64,
    /// Record every input of the core (states as received, liveliness, timeouts), the
    /// commands sent and the status of every cycle to this MCAP file (`sim replay`
    /// replays it).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Run on the SCHED_FIFO real-time policy at this priority (1–99; needs the
    /// privilege, else a warning).
    #[arg(long, value_name = "PRIORITY")]
    pub rt_priority: Option<i32>,
    /// A service keeps its tasks' state here (the running task, the last id, where
    /// the object is), rewritten at every change; started with the file present, the
    /// coordinator takes over from the one that wrote it (its running task reported
    /// aborted, the object held if the grippers had it). Delete it to start afresh.
    #[arg(long, value_name = "FILE")]
    pub task_state: Option<PathBuf>,
    /// Write a JSON summary (counters, round trips) here on exit.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// The cell's calibration file (`docs/calibration.md`): read at start when it
    /// exists (what the controller believes: every arm's base and tool, the payload;
    /// refused naming the field when made for another cell), and every calibration
    /// task's result written into it (write, then rename).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Every command valid exactly this long after its state's sample time, ms,
    /// instead of the validity measured from each arm's round trip (the stale limit
    /// and safe-mode grace follow). A link's round trip p99 must fit in it with a
    /// period to spare, or the agents refuse the commands and the cell holds
    /// (`commands_refused`).
    #[arg(long, value_name = "MS", value_parser = positive_ms)]
    pub command_validity: Option<f64>,
    /// Answer every arm at once when all live arms' states are in, instead of each
    /// on its arrival (the scenario's `[network] answer = "gathered"`).
    #[arg(long)]
    pub gathered: bool,
    /// Latency compensation: predict every arm's state over its measured age (the
    /// scenario's `[network] compensation = true`; as `sim run --compensation`).
    #[arg(long)]
    pub compensation: bool,
    /// Gains scheduled on the measured round trip (the scenario's `[schedule]
    /// enabled = true`; as `sim run --schedule`).
    #[arg(long)]
    pub schedule: bool,
    #[command(flatten)]
    /// Zenoh options.
    pub zenoh: ZenohArgs,
    #[command(flatten)]
    /// Injected faults.
    pub faults: FaultArgs,
}

/// What the coordinator did, written by `--summary`: the core's own counters and
/// figures as they are, and what the shell measured around it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoordinatorSummary {
    /// The core's counters (`steps`, `deadline_steps`, `holds`, `holds_by_cause`,
    /// `states_refused` per reason, …; `CoordinatorStats`).
    #[serde(flatten)]
    pub stats: CoordinatorStats,
    /// The core's tracking figures as it estimates them (`absolute_position_rms_m`,
    /// `internal_force_rms_n`, …; `AccuracySummary`): while the object is carried
    /// together, after the scenario's settle time.
    #[serde(flatten)]
    pub accuracy: AccuracySummary,
    /// Final cell mode.
    pub final_mode: String,
    /// Why the cell tripped, if it did (it then stayed tripped).
    #[serde(default)]
    pub trip: Option<String>,
    /// Task time reached, s.
    pub task_time_s: f64,
    /// Every refused message (also counted in `traffic.refused`) per reason.
    pub refused_by_reason: std::collections::BTreeMap<String, u64>,
    /// Traffic counters (decoding refusals, injected drops, outages).
    pub traffic: TrafficCounters,
    /// Per-arm round trip (command sent → state echoing it received, less the agent's
    /// own time), coordinator clock.
    pub rtt: Vec<LatencySummary>,
    /// Record messages left out because the writer was behind.
    pub record_left_out: u64,
    /// A state's path through the coordinator to the publication of its command
    /// (`path_timing.rs`; docs/performance.md).
    #[serde(default)]
    pub state_path: Option<PathSummary>,
    /// Why the last hold began, in words (as the status's `hold` said it).
    #[serde(default)]
    pub last_hold: Option<String>,
    /// Per arm, the validity of the last command sent, ms.
    #[serde(default)]
    pub validity_ms: Vec<f64>,
}

/// `--command-validity`: a positive, finite number of milliseconds.
fn positive_ms(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "{text:?}: must be a positive number of milliseconds"
        )),
    }
}

/// Everything that reaches the coordinator, in arrival order.
enum Incoming {
    /// A state on arm `arm`'s key, received at `at_ns` (process clock), decoded on
    /// Zenoh's thread (in parallel with the loop, which then only takes it in).
    State {
        arm: u16,
        state: Result<Box<ArmState>, DecodeError>,
        at_ns: u64,
    },
    /// A state on a key that names no arm.
    UnknownKey(String),
    /// Arm `arm`'s liveliness token appeared (true) or vanished.
    Alive { arm: u16, alive: bool },
    /// A task query, or a validation's result (boxed: rare and large).
    Task(Box<TaskIncoming>),
}

/// States are the coordinator's incoming control traffic; tokens pass untouched.
fn exposure(m: &Incoming) -> Exposure {
    match m {
        Incoming::State { arm, .. } => Exposure::Control { arm: *arm },
        _ => Exposure::Exempt,
    }
}

fn subscribe(
    session: &zenoh::Session,
    keys: &CellKeys,
    dofs: Vec<usize>,
    inbox: &FaultyInbox<Incoming>,
) -> anyhow::Result<(zenoh::pubsub::Subscriber<()>, zenoh::pubsub::Subscriber<()>)> {
    let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let (tx, k) = (inbox.sender(), keys.clone());
    let states = session
        .declare_subscriber(keys.all_states())
        .callback(move |s| {
            let at_ns = clock::now_ns();
            let key = s.key_expr().as_str();
            let _ = tx.send(match k.arm_of(key) {
                Some(arm) => Incoming::State {
                    arm,
                    state: decode_state(&s.payload().to_bytes(), |a| dofs.get(a as usize).copied())
                        .map(Box::new),
                    at_ns,
                },
                None => Incoming::UnknownKey(key.to_string()),
            });
        })
        .wait()
        .map_err(zerr)?;
    let (tx, k) = (inbox.sender(), keys.clone());
    let alive = session
        .liveliness()
        .declare_subscriber(keys.all_agents_alive())
        .history(true)
        .callback(move |s| {
            if let Some(arm) = k.arm_of(s.key_expr().as_str()) {
                let alive = s.kind() == zenoh::sample::SampleKind::Put;
                let _ = tx.send(Incoming::Alive { arm, alive });
            }
        })
        .wait()
        .map_err(zerr)?;
    Ok((states, alive))
}

/// The running coordinator: the core and what moves its inputs and outputs.
struct Shell<'a> {
    /// The core, writing each input to the record (when there is one) first.
    core: Recorded<Option<CoordinatorRecorder>>,
    inbox: FaultyInbox<Incoming>,
    outbox: FaultyOutbox,
    commands: Vec<zenoh::pubsub::Publisher<'a>>,
    status_pub: zenoh::pubsub::Publisher<'a>,
    status_every: u64,
    buf: Vec<u8>,
    started: Instant,
    refusals: Refusals,
    /// A state's path to the publication of the command that answers it, and per
    /// arm the latest accepted state's (seq, received, handled) not yet answered.
    state_path: PathTiming,
    unanswered: Vec<Option<(u64, u64, u64)>>,
    /// Why the last hold began.
    last_hold: Option<String>,
    last_print: Instant,
    mode_changed: bool,
    /// The task interface (a service).
    tasks: Option<TaskService>,
    /// Submissions waiting for the validation thread, oldest first: one validation
    /// at a time, its start computed when it is handed over (a task validated behind
    /// one still being checked would start from the wrong place).
    to_validate: std::collections::VecDeque<(zenoh::query::Query, TaskRequest)>,
    /// A validation is with the thread.
    validating: bool,
    /// Where ended tasks are told.
    task_events: zenoh::pubsub::Publisher<'a>,
    /// Per arm, where its calibrations (wrist, base) are handed to its agent.
    calibrations: Vec<zenoh::pubsub::Publisher<'a>>,
    /// The tasks' state file, and what it holds now.
    task_state: Option<(PathBuf, Option<coordinator::task::TaskSnapshot>)>,
    /// The calibration file, what it holds, and the cell as its scenario writes it
    /// (the nominal tools an entry records).
    calibration: Option<(
        PathBuf,
        coop_calibration::file::CalibrationFile,
        Box<Scenario>,
    )>,
}

impl Shell<'_> {
    /// Waits for an input or the core's timeout, feeds the core, drains its outputs;
    /// closes at the duration's end or on a stop request, until the core is closed.
    fn run(&mut self, duration: Option<f64>) -> anyhow::Result<()> {
        while !self.core.is_closed() {
            let over = duration.is_some_and(|d| self.elapsed_task_time() >= d);
            if !self.core.is_closing() && (shutdown::requested() || over) {
                self.core.handle(clock::now_ns(), &CoordinatorInput::Close);
            } else {
                self.wait_and_handle();
            }
            self.drain()?;
            self.dispatch_validation(clock::now_ns());
            self.save_task_state()?;
        }
        Ok(())
    }

    /// Rewrites the tasks' state file when the state changed (write, then rename: a
    /// crash leaves the old file or the new one, never half of one).
    fn save_task_state(&mut self) -> anyhow::Result<()> {
        let Some((path, saved)) = self.task_state.as_mut() else {
            return Ok(());
        };
        let now = self.core.task_snapshot();
        if now == *saved {
            return Ok(());
        }
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, serde_json::to_string_pretty(&now)? + "\n")?;
        std::fs::rename(&tmp, &*path)?;
        *saved = now;
        Ok(())
    }

    /// Time the cell has run: the scripted task's time, or a service's time since it
    /// started (its tasks' clocks restart with every phase).
    fn elapsed_task_time(&self) -> f64 {
        if self.tasks.is_some() {
            self.started.elapsed().as_secs_f64()
        } else {
            self.core.task_time()
        }
    }

    /// The next input, or the core's timeout (woken at least every 100 ms to see a
    /// stop request).
    fn wait_and_handle(&mut self) {
        let idle = Instant::now() + Duration::from_millis(100);
        let wake = self
            .core
            .poll_timeout()
            .map_or(idle, |t| clock::instant_at(t).min(idle));
        match self.inbox.recv_until(wake) {
            Some(m) => self.handle(m),
            None => {
                let now = clock::now_ns();
                if self.core.poll_timeout().is_some_and(|t| t <= now) {
                    self.core.handle(now, &CoordinatorInput::Timeout);
                }
            }
        }
    }

    fn handle(&mut self, m: Incoming) {
        let now = clock::now_ns();
        match m {
            Incoming::State { arm, state, at_ns } => {
                match state {
                    Ok(s) => {
                        let seq = s.seq;
                        // A refused state (one naming another arm included) is
                        // reported as an event.
                        let input = CoordinatorInput::State { on: arm, state: *s };
                        if self.core.handle(now, &input).refusal().is_none() {
                            self.unanswered[arm as usize] = Some((seq, at_ns, now));
                        }
                    }
                    Err(e) => drop(self.refusals.refuse(
                        now,
                        e.kind(),
                        &format_args!("arm {arm}: {e}"),
                    )),
                }
            }
            Incoming::UnknownKey(key) => {
                self.refusals
                    .refuse(now, "unknown_key", &format_args!("state on {key}"));
            }
            Incoming::Alive { arm, alive } => {
                self.core
                    .handle(now, &CoordinatorInput::Liveliness { arm, alive });
            }
            Incoming::Task(t) => self.handle_task(now, *t),
        }
    }

    /// A task query: decoded, validated off this thread, submitted, answered.
    fn handle_task(&mut self, now: u64, t: TaskIncoming) {
        match t {
            TaskIncoming::Submit { query, bytes } => match decode_request(&bytes) {
                Ok(request) if self.tasks.is_some() => {
                    self.to_validate.push_back((query, request));
                    self.dispatch_validation(now);
                }
                Ok(_) => answer(&query, &refused(malformed("not a service".into()))),
                Err(refusal) => self.submit(now, &query, Err(refusal)),
            },
            TaskIncoming::Checked { origin, result } => {
                self.validating = false;
                match origin {
                    Origin::Submit(query) => self.submit(now, &query, *result),
                    Origin::Revalidate(id) => {
                        self.core
                            .handle(now, &CoordinatorInput::revalidated(id, &result));
                    }
                }
                self.dispatch_validation(now);
            }
            TaskIncoming::Obstacle { query, bytes } => {
                let reply = match decode_obstacle(&bytes) {
                    Ok(request) => self
                        .core
                        .handle(now, &CoordinatorInput::Obstacle { request })
                        .obstacle_reply(),
                    Err(reply) => reply,
                };
                answer(&query, &reply);
            }
            TaskIncoming::Control { query, bytes } => {
                let reply = match decode_control(&bytes) {
                    Ok(c) => {
                        let input = CoordinatorInput::TaskControl {
                            action: c.action,
                            id: c.id,
                        };
                        self.reply_of(now, &input)
                    }
                    Err(refusal) => refused(refusal),
                };
                answer(&query, &reply);
            }
        }
    }

    /// Hands the next validation to the thread when none is there: a queued task the
    /// core wants checked again first (it holds the cell's next move), else the
    /// oldest submission, its start computed now (after every task before it was
    /// submitted).
    fn dispatch_validation(&mut self, now: u64) {
        while !self.validating {
            let Some(service) = &self.tasks else {
                return;
            };
            let job = if let Some((id, request, input)) = self.core.poll_revalidation() {
                Job {
                    origin: Origin::Revalidate(id),
                    request,
                    input,
                }
            } else {
                let Some((query, request)) = self.to_validate.pop_front() else {
                    return;
                };
                match self.core.validation_input(&request) {
                    Ok(input) => Job {
                        origin: Origin::Submit(query),
                        request,
                        input,
                    },
                    Err(refusal) => {
                        self.submit(now, &query, Err(refusal));
                        continue;
                    }
                }
            };
            self.validating = service.validate(job);
        }
    }

    /// Submits a validated (or refused) task to the core, records it, answers.
    fn submit(
        &mut self,
        now: u64,
        query: &zenoh::query::Query,
        result: Result<coordinator::task::Validated, coop_protocol::task::Refusal>,
    ) {
        let reply = self.reply_of(now, &CoordinatorInput::submitted(&result));
        answer(query, &reply);
    }

    /// A submission's or control's answer from the core.
    fn reply_of(&mut self, now: u64, input: &CoordinatorInput) -> TaskReply {
        self.core.handle(now, input).task_reply()
    }

    /// Publishes the core's commands, and takes in its events (status, logs, the
    /// accuracy figures).
    fn drain(&mut self) -> anyhow::Result<()> {
        let now = clock::now_ns();
        while let Some(c) = self.core.poll_command() {
            encode(&c, &mut self.buf);
            let i = c.arm as usize;
            let put_ns = clock::now_ns();
            self.outbox.put(&self.commands[i], c.arm, &self.buf)?;
            if let Some((seq, received_ns, handled_ns)) = self.unanswered[i]
                && seq == c.state_seq
            {
                self.unanswered[i] = None;
                self.state_path.record(PathInstants {
                    received_ns,
                    handled_ns,
                    put_ns,
                    done_ns: clock::now_ns(),
                });
            }
            if let Some(r) = self.core.log_mut() {
                r.command(now, &c);
            }
        }
        while let Some(e) = self.core.poll_event() {
            self.on_event(e)?;
        }
        Ok(())
    }

    /// One event of the core: logs, the status's mode changes, task ends told.
    fn on_event(&mut self, e: Event) -> anyhow::Result<()> {
        match e {
            Event::Stepped { at_ns, .. } => {
                let changed = std::mem::take(&mut self.mode_changed);
                self.stepped(at_ns, changed)?;
            }
            Event::ModeChanged { to, .. } => {
                self.mode_changed = true;
                eprintln!(
                    "coordinator: t {:.3} s (task {:.3} s) → {to:?}",
                    self.started.elapsed().as_secs_f64(),
                    self.core.task_time(),
                );
            }
            Event::Tripped { reason, .. } => eprintln!(
                "coordinator: TRIPPED: {reason}; every arm is told to stop (local safe mode) until this coordinator is restarted"
            ),
            Event::StateRefused { at_ns, error } => {
                self.refusals.refuse(at_ns, error.kind(), &error);
            }
            Event::StepFailed { error, .. } => eprintln!("coordinator: {error}"),
            Event::ArmRestarted { arm, .. } => {
                eprintln!("coordinator: arm {arm}'s agent came back (new process)")
            }
            Event::TaskPhase { id, phase, .. } => {
                self.mode_changed = true;
                eprintln!("coordinator: task {id}: {}", phase.name());
            }
            Event::TaskEnded { record } => self.tell_ended(&record),
            Event::GainsScheduled {
                scale,
                loop_delay_ns,
                ..
            } => {
                self.mode_changed = true;
                eprintln!(
                    "coordinator: gains scheduled to {:.0} % of their bandwidth for a {:.1} ms loop delay",
                    scale * 100.0,
                    loop_delay_ns as f64 * 1e-6
                );
            }
            Event::Held { arm, cause, .. } => {
                let why = cause.describe(arm);
                eprintln!("coordinator: holds: {why}");
                self.last_hold = Some(why);
            }
            Event::ValidityShort { short, .. } => {
                eprintln!("coordinator: WARNING {short}")
            }
            Event::BaseCorrected { arm, revision, .. } => eprintln!(
                "coordinator: arm {arm}'s states are on its corrected base (revision {revision}): the reference starts again where the object is estimated"
            ),
            Event::Closed { .. } => {}
        }
        Ok(())
    }

    /// Writes a calibration task's result into the calibration file (write, then
    /// rename: a crash leaves the old file or the new one).
    fn save_calibration(&mut self, report: &coop_protocol::calibration::CalibrationReport) {
        let Some((path, file, nominal)) = self.calibration.as_mut() else {
            return;
        };
        let at = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        nominal.record_calibration(file, report, at);
        let tmp = path.with_extension("tmp");
        let written =
            std::fs::write(&tmp, file.to_text()).and_then(|_| std::fs::rename(&tmp, &*path));
        match written {
            Ok(()) => eprintln!("coordinator: calibration written to {}", path.display()),
            Err(e) => eprintln!("coordinator: could not write {}: {e}", path.display()),
        }
    }

    /// Hands each arm its calibration (its wrist or its base), which its agent
    /// believes from then on (`arm/<i>/calibration`, docs/protocol.md).
    fn hand_calibrations(&mut self, report: &coop_protocol::calibration::CalibrationReport) {
        for c in report.per_arm() {
            let Some(publisher) = self.calibrations.get(usize::from(c.arm())) else {
                continue;
            };
            encode(&c, &mut self.buf);
            if let Err(e) = publisher.put(self.buf.clone()).wait() {
                eprintln!(
                    "coordinator: could not hand arm {} its calibration: {e}",
                    c.arm()
                );
            }
        }
    }

    /// Tells who listens that a task ended, with where it left the object.
    fn tell_ended(&mut self, record: &coordinator::task::TaskRecord) {
        if let Some(report) = &record.calibration {
            self.save_calibration(report);
            self.hand_calibrations(report);
        }
        let ended = coop_protocol::task::TaskEnded {
            version: coop_protocol::PROTOCOL_VERSION,
            id: record.id,
            outcome: record.outcome,
            reason: record.reason.clone(),
            place: record.place.map(|p| coop_protocol::Pose::from_isometry(&p)),
            rest: record.rest.map(|p| coop_protocol::Pose::from_isometry(&p)),
            place_error: None,
            calibration: record.calibration.clone(),
            time_ns: record.at_ns,
        };
        let ended = coop_protocol::task::TaskEnded {
            place_error: ended
                .place
                .as_ref()
                .zip(ended.rest.as_ref())
                .map(|(p, r)| coop_protocol::task::PlaceError::between(p, r)),
            ..ended
        };
        encode(&ended, &mut self.buf);
        if let Err(e) = self.task_events.put(self.buf.clone()).wait() {
            eprintln!(
                "coordinator: could not tell that task {} ended: {e}",
                record.id
            );
        }
        let why = record
            .reason
            .as_ref()
            .map(|r| format!(": {r}"))
            .unwrap_or_default();
        eprintln!("coordinator: task {} {:?}{why}", record.id, record.outcome);
    }

    /// After a step: the status (published every
    /// `status_every` steps and at a change of mode, recorded every step) and a
    /// progress line a second.
    fn stepped(&mut self, at_ns: u64, mode_changed: bool) -> anyhow::Result<()> {
        let core = &self.core;
        let publish = mode_changed || core.stats().steps.is_multiple_of(self.status_every.max(1));
        if publish || self.core.log().is_some() {
            let mut status = core.status(at_ns);
            status.traffic = self.traffic();
            if publish {
                // Status is for people and recorders, not for control.
                encode(&status, &mut self.buf);
                self.status_pub
                    .put(self.buf.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            if let Some(r) = self.core.log_mut() {
                r.status(at_ns, status);
            }
        }
        if self.last_print.elapsed() > Duration::from_secs(1) {
            self.last_print = Instant::now();
            let e = self.core.controller().absolute_error();
            eprintln!(
                "coordinator: t {:.1} s {:?} {} |e_p| {:.3} mm",
                self.elapsed_task_time(),
                self.core.mode(),
                self.core.phase().name(),
                e.fixed_rows::<3>(0).norm() * 1e3,
            );
        }
        Ok(())
    }

    fn traffic(&self) -> TrafficCounters {
        let (i, o) = (self.inbox.counts(), self.outbox.counts());
        TrafficCounters {
            refused: self.refusals.total(),
            dropped_in: i.dropped_in,
            dropped_out: o.dropped_out,
            blacked_out: i.blacked_out + o.blacked_out,
        }
    }

    /// Takes over from a predecessor whose task snapshot is at `path` (none there:
    /// the first coordinator of the cell); this one's snapshots go there too.
    fn take_over(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        let saved = match std::fs::read_to_string(path) {
            Ok(text) => Some(
                serde_json::from_str::<coordinator::task::TaskSnapshot>(&text)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => anyhow::bail!("{}: {e}", path.display()),
        };
        if let Some(snapshot) = saved.clone() {
            let input = CoordinatorInput::Recovered {
                snapshot: snapshot.clone(),
            };
            self.core.handle(clock::now_ns(), &input);
            eprintln!(
                "coordinator: taking over from {} (last task {}{})",
                path.display(),
                snapshot.last_id,
                snapshot
                    .running
                    .map(|r| format!(", task {} was in {}", r.id, r.phase.name()))
                    .unwrap_or_default()
            );
        }
        self.task_state = Some((path.to_path_buf(), saved));
        Ok(())
    }

    /// After the run: the record closed, the summary printed and written to `path`.
    fn finish(&mut self, path: Option<&std::path::Path>) -> anyhow::Result<CoordinatorSummary> {
        let left_out = match self.core.log_mut().take() {
            Some(r) => r.record.finish()?.left_out,
            None => 0,
        };
        let summary = self.summary(left_out);
        print_done(&summary);
        if let Some(p) = path {
            crate::write_json(p, &summary)?;
        }
        Ok(summary)
    }

    fn summary(&self, record_left_out: u64) -> CoordinatorSummary {
        let core = &self.core;
        CoordinatorSummary {
            stats: core.stats().clone(),
            accuracy: core.accuracy().summary(),
            final_mode: format!("{:?}", core.mode()),
            trip: core.trip().map(|(_, r)| r.to_string()),
            task_time_s: self.elapsed_task_time(),
            refused_by_reason: self.refusals.counts(),
            traffic: self.traffic(),
            rtt: core.round_trips().iter().map(Histogram::summary).collect(),
            record_left_out,
            state_path: Some(self.state_path.summary()),
            last_hold: self.last_hold.clone(),
            validity_ms: core
                .arms()
                .iter()
                .map(|a| a.validity_ns as f64 * 1e-6)
                .collect(),
        }
    }
}

/// Opens the record of `--record`, if asked for.
fn open_record(
    path: Option<&std::path::Path>,
    scenario: &Scenario,
) -> anyhow::Result<Option<CoordinatorRecorder>> {
    let Some(p) = path else { return Ok(None) };
    let (b, channels) = crate::record::create(p, scenario, "coordinator", true)?;
    Ok(Some(CoordinatorRecorder::new(b.start()?, channels, false)))
}

/// The scenario of `args`, with the command line's overrides (validity, answering,
/// compensation, schedule).
fn scenario_of(args: &CoordinatorArgs) -> anyhow::Result<Scenario> {
    let mut scenario = Scenario::load(&args.cell.scenario)?;
    if let Some(ms) = args.command_validity {
        scenario.agent.command_validity = ms * 1e-3;
        scenario.agent.fixed_validity = true;
        scenario.agent.max_command_validity = scenario.agent.max_command_validity.max(ms * 1e-3);
    }
    if args.gathered {
        scenario.network.answer = coordinator::Answering::Gathered;
    }
    scenario.network.compensation |= args.compensation;
    scenario.schedule.enabled |= args.schedule;
    Ok(scenario)
}

/// The calibration file of `args` (None: not asked for): what it holds (empty when
/// it does not exist yet) and the cell as written; `scenario` made to believe it.
fn calibration_of(
    args: &CoordinatorArgs,
    scenario: &mut Scenario,
) -> anyhow::Result<
    Option<(
        PathBuf,
        coop_calibration::file::CalibrationFile,
        Box<Scenario>,
    )>,
> {
    let Some(path) = &args.calibration else {
        return Ok(None);
    };
    let nominal = Box::new(scenario.clone());
    let file = if path.exists() {
        let file = scenario.load_calibration(path)?;
        eprintln!("coordinator: calibrated by {}", path.display());
        file
    } else {
        scenario.empty_calibration()
    };
    Ok(Some((path.clone(), file, nominal)))
}

/// Runs the coordinator until the task's duration or a stop request.
pub fn run(args: CoordinatorArgs) -> anyhow::Result<CoordinatorSummary> {
    // The process's clock starts now: records and summaries count from its start.
    clock::now_ns();
    shutdown::install();
    crate::realtime::elevate("coordinator", args.rt_priority);
    let mut scenario = scenario_of(&args)?;
    let calibration = calibration_of(&args, &mut scenario)?;
    let k = scenario.arms.len();
    let core = CoordinatorCore::new(
        scenario.coordinator_config(),
        scenario.trajectory.clone(),
        scenario.internal.clone(),
    )?;
    let keys = args.cell.keys(&scenario.name)?;
    let recording = open_record(args.record.as_deref(), &scenario)?;
    let session = args
        .zenoh
        .or_local_defaults(&[coop_link::LOCAL_COORDINATOR], &[])
        .open()?;
    let _alive = session
        .liveliness()
        .declare_token(keys.coordinator_alive())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let faults = Faults::new(args.faults.clone())?;
    let started = Instant::now();
    let inbox = FaultyInbox::new(faults.stream(1), started, exposure);
    let dofs = core.config().dofs.clone();
    let _subscriptions = subscribe(&session, &keys, dofs, &inbox)?;
    let command_keys: Vec<String> = (0..k as u16).map(|i| keys.command(i)).collect();
    let status_key = keys.status();
    eprintln!("coordinator: {k} arms, status on {status_key}");
    let mut shell = Shell {
        core: Recorded::new(core, recording),
        inbox,
        outbox: FaultyOutbox::new(faults.stream(2), started),
        commands: command_keys
            .iter()
            .map(|key| control_publisher(&session, key))
            .collect::<anyhow::Result<_>>()?,
        status_pub: control_publisher(&session, &status_key)?,
        status_every: args.status_every,
        buf: Vec::new(),
        started,
        refusals: Refusals::new("coordinator"),
        state_path: PathTiming::default(),
        unanswered: vec![None; k],
        last_hold: None,
        last_print: Instant::now(),
        mode_changed: false,
        tasks: None,
        to_validate: std::collections::VecDeque::new(),
        validating: false,
        task_state: None,
        calibration,
        task_events: session
            .declare_publisher(keys.task_events())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?,
        calibrations: (0..k as u16)
            .map(|i| {
                session
                    .declare_publisher(keys.calibration(i))
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))
            })
            .collect::<anyhow::Result<_>>()?,
    };
    if let (Some(path), Some(_)) = (&args.task_state, &scenario.service) {
        shell.take_over(path)?;
    }
    if let Some(validator) = scenario.task_validator() {
        let tx = shell.inbox.sender();
        shell.tasks = Some(TaskService::start(&session, &keys, validator, tx, |t| {
            Incoming::Task(Box::new(t))
        })?);
        eprintln!("coordinator: a service: tasks on {}", keys.task());
    }
    // A service runs until it is stopped; a scripted task for its duration.
    let duration = match scenario.service {
        Some(_) => args.duration,
        None => Some(args.duration.unwrap_or(scenario.duration)),
    };
    shell.run(duration)?;
    let summary = shell.finish(args.summary.as_deref())?;
    drop(shell);
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}

fn print_done(s: &CoordinatorSummary) {
    let worst_p99 = s.rtt.iter().map(|r| r.p99_us).fold(0.0, f64::max);
    let t = &s.traffic;
    println!(
        "coordinator: done, {} cycles ({} at the deadline), mode {}, {} holds, {} refused, {} dropped in / {} out, {} blacked out, round trip p99 {worst_p99:.0} µs",
        s.stats.steps,
        s.stats.deadline_steps,
        s.final_mode,
        s.stats.holds,
        t.refused,
        t.dropped_in,
        t.dropped_out,
        t.blacked_out,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary is the core's counters and figures as they are: their names at
    /// the top level of the JSON (scripts and tests read `holds`, `steps`,
    /// `absolute_position_rms_m`), and read back unchanged.
    #[test]
    fn the_summary_writes_the_cores_stats_and_accuracy_flat() {
        let mut stats = CoordinatorStats {
            steps: 7,
            holds: 2,
            ..CoordinatorStats::default()
        };
        stats.states_refused.add("arm_mismatch");
        stats.holds_by_cause.add("arm_stale");
        let summary = CoordinatorSummary {
            stats,
            accuracy: AccuracySummary {
                accuracy_steps: 5,
                absolute_position_rms_m: 1e-4,
                ..AccuracySummary::default()
            },
            final_mode: "Running".into(),
            trip: None,
            task_time_s: 1.0,
            refused_by_reason: Default::default(),
            traffic: TrafficCounters::default(),
            rtt: vec![Histogram::default().summary()],
            record_left_out: 0,
            state_path: None,
            last_hold: None,
            validity_ms: vec![3.0],
        };
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["steps"], 7);
        assert_eq!(json["holds"], 2);
        assert_eq!(json["states_refused"]["arm_mismatch"], 1);
        assert_eq!(json["holds_by_cause"]["arm_stale"], 1);
        assert_eq!(json["accuracy_steps"], 5);
        assert_eq!(json["absolute_position_rms_m"], 1e-4);
        let back: CoordinatorSummary = serde_json::from_value(json).unwrap();
        assert_eq!(back.stats, summary.stats);
        assert_eq!(back.accuracy, summary.accuracy);
        assert!(
            back.rtt[0].p50_us.is_nan(),
            "an empty histogram reads back as NaN"
        );
    }
}
