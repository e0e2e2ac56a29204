//! One arm's agent process: a thin shell around [`AgentCore`]. Every input — the
//! arm's samples (its driver paces the agent), commands, emergency stops, the
//! coordinator's liveliness — arrives in one queue ([`FaultyInbox`], where injected
//! faults apply); the shell waits on it until the core's `poll_timeout()`, feeds the
//! core, publishes its state, applies its torques and logs its events. The timing
//! rules (the command wait, deadlines, safe mode) are the core's.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use arm_agent::{AgentCore, AgentEvent, AgentInput, AgentStats, DrivenAgent};
use coop_link::control_publisher;
use coop_link::{CellArgs, Exposure, FaultArgs, Faults, FaultyInbox, FaultyOutbox, ZenohArgs};
use coop_protocol::latency::{Histogram, LatencySummary};
use coop_protocol::wire::{decode_any, decode_command, decode_estop, encode};
use coop_protocol::{AgentMode, TrafficCounters};
use coop_scenario::{DriverSpec, Scenario};
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use coop_hardware::Driver;

use crate::driver::ZenohDriver;
use crate::path_timing::{PathInstants, PathSummary, PathTiming};
use crate::refusals::Refusals;
use crate::{clock, shutdown};

/// `arm-agent` options.
#[derive(Debug, Clone, clap::Args)]
pub struct AgentArgs {
    #[command(flatten)]
    /// Cell and scenario.
    pub cell: CellArgs,
    /// This arm's index in the scenario.
    #[arg(long)]
    pub arm: u16,
    /// Stop after this many seconds (default: run until stopped).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run on the SCHED_FIFO real-time policy at this priority (1–99; needs the
    /// privilege, else a warning).
    #[arg(long, value_name = "PRIORITY")]
    pub rt_priority: Option<i32>,
    /// Write a JSON summary (counters, loop latency) here on exit.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// The cell's calibration file (`docs/calibration.md`), read at start when it
    /// exists: this arm's base, tool and wrist zero as calibrated; refused naming
    /// the field when it was made for another cell.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    #[command(flatten)]
    /// Zenoh options.
    pub zenoh: ZenohArgs,
    #[command(flatten)]
    /// Injected faults.
    pub faults: FaultArgs,
}

/// What an agent did, written by `--summary`: the core's counters as they are, and
/// what the shell measured around it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentSummary {
    /// Arm index.
    pub arm: u16,
    /// The core's counters (`cycles`, `late_cycles`, `expired`, `safe_entries`,
    /// `commands_refused` per reason, `robot_faults`, …; `AgentStats`).
    #[serde(flatten)]
    pub stats: AgentStats,
    /// Every refusal (also counted in `traffic.refused`: undecodable or invalid
    /// messages, commands the core refused, unusable sensor samples) per reason.
    pub refused_by_reason: std::collections::BTreeMap<String, u64>,
    /// Traffic counters (decoding refusals, injected drops, outages).
    pub traffic: TrafficCounters,
    /// State sent → command computed from it received, agent clock (the core's).
    pub loop_latency: LatencySummary,
    /// The mode the agent ended in.
    pub final_mode: AgentMode,
    /// Longest a single publication (state, or torques to the driver) took, µs: the
    /// loop waits on it.
    #[serde(default)]
    pub longest_publish_us: f64,
    /// Longest time between two consecutive samples taken in, ms (the world or the
    /// arm sends one per period; more is a stall of this loop or of its input).
    #[serde(default)]
    pub longest_sample_gap_ms: f64,
    /// A sample's path through the agent to its state's publication
    /// (`path_timing.rs`; docs/performance.md).
    #[serde(default)]
    pub sample_path: Option<PathSummary>,
    /// A command's hand-off from Zenoh's callback to the agent's loop.
    #[serde(default)]
    pub command_hand_off: Option<LatencySummary>,
}

/// A second agent for an arm that already has one is refused, and the first keeps
/// control: before declaring its token, an agent claims the arm
/// (`arm_agent::claim`: liveliness queries for the arm's token, and the coordinator's
/// status, which says whose tokens it sees).
pub fn refuse_if_taken(
    session: &zenoh::Session,
    keys: &coop_protocol::keys::CellKeys,
    arm: u16,
) -> anyhow::Result<()> {
    use arm_agent::claim::{Claim, ClaimInput, ClaimStep, QUERY_TIMEOUT_NS};
    let key = keys.agent_alive(arm);
    let status = session
        .declare_subscriber(keys.status())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut claim = Claim::new(arm);
    loop {
        // The coordinator's statuses so far (it publishes every 10 cycles).
        while let Ok(Some(sample)) = status.try_recv() {
            if let Ok(s) = coop_protocol::wire::decode_status(&sample.payload().to_bytes())
                && let Some(l) = s.links.get(arm as usize)
            {
                let input = ClaimInput::Status {
                    alive: l.alive,
                    age_ns: l.age_ns,
                };
                claim.handle(clock::now_ns(), input);
            }
        }
        match claim.poll(clock::now_ns()) {
            ClaimStep::Query => {
                let replies = session
                    .liveliness()
                    .get(&key)
                    .timeout(Duration::from_nanos(QUERY_TIMEOUT_NS))
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                while let Ok(reply) = replies.recv() {
                    if reply.result().is_ok() {
                        claim.handle(clock::now_ns(), ClaimInput::TokenReply);
                    }
                }
                claim.handle(clock::now_ns(), ClaimInput::QueryEnded);
            }
            ClaimStep::WaitUntil(t) => {
                std::thread::sleep(Duration::from_nanos(t.saturating_sub(clock::now_ns())))
            }
            ClaimStep::Decided(result) => {
                return result.map_err(|why| {
                    anyhow::anyhow!(
                        "arm {arm} already has an agent ({key} is alive): refusing to start; \
                         the running one keeps control ({why})"
                    )
                });
            }
        }
    }
}

/// Everything that reaches an agent, in arrival order.
enum Incoming {
    /// The driver has a new sample (told at `at_ns`, process clock, on the driver's
    /// thread).
    Sample { at_ns: u64 },
    /// A command for `arm` (this agent's), undecoded, received at `at_ns`.
    Command {
        arm: u16,
        bytes: Vec<u8>,
        at_ns: u64,
    },
    /// An emergency-stop message, undecoded.
    Estop(Vec<u8>),
    /// A wrist calibration of this arm (`arm/<i>/calibration`), undecoded.
    Calibration(Vec<u8>),
    /// The coordinator's liveliness token appeared (true) or vanished.
    Coordinator(bool),
}

/// Commands are the agent's control traffic; the rest passes untouched.
fn exposure(m: &Incoming) -> Exposure {
    match m {
        Incoming::Command { arm, .. } => Exposure::Control { arm: *arm },
        _ => Exposure::Exempt,
    }
}

/// The agent's Zenoh side: its subscriptions feed the inbox.
struct Subscriptions {
    _commands: zenoh::pubsub::Subscriber<()>,
    _estop: zenoh::pubsub::Subscriber<()>,
    _calibration: zenoh::pubsub::Subscriber<()>,
    _coordinator: zenoh::pubsub::Subscriber<()>,
}

fn subscribe(
    session: &zenoh::Session,
    keys: &coop_protocol::keys::CellKeys,
    arm: u16,
    inbox: &FaultyInbox<Incoming>,
) -> anyhow::Result<Subscriptions> {
    let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let tx = inbox.sender();
    let commands = session
        .declare_subscriber(keys.command(arm))
        .callback(move |s| {
            let at_ns = clock::now_ns();
            let bytes = s.payload().to_bytes().to_vec();
            let _ = tx.send(Incoming::Command { arm, bytes, at_ns });
        })
        .wait()
        .map_err(zerr)?;
    let tx = inbox.sender();
    let estop = session
        .declare_subscriber(keys.estop())
        .callback(move |s| {
            let _ = tx.send(Incoming::Estop(s.payload().to_bytes().to_vec()));
        })
        .wait()
        .map_err(zerr)?;
    let tx = inbox.sender();
    let calibration = session
        .declare_subscriber(keys.calibration(arm))
        .callback(move |s| {
            let _ = tx.send(Incoming::Calibration(s.payload().to_bytes().to_vec()));
        })
        .wait()
        .map_err(zerr)?;
    // A token that comes back is a new coordinator process, whose command sequence
    // starts over (the core's rule).
    let tx = inbox.sender();
    let coordinator = session
        .liveliness()
        .declare_subscriber(keys.coordinator_alive())
        .history(true)
        .callback(move |s| {
            let _ = tx.send(Incoming::Coordinator(
                s.kind() == zenoh::sample::SampleKind::Put,
            ));
        })
        .wait()
        .map_err(zerr)?;
    Ok(Subscriptions {
        _commands: commands,
        _estop: estop,
        _calibration: calibration,
        _coordinator: coordinator,
    })
}

/// The running agent: the core and what moves its inputs and outputs.
struct Shell<'a> {
    arm: u16,
    /// The core and its arm's driver.
    core: DrivenAgent<Box<dyn Driver + 'a>>,
    inbox: FaultyInbox<Incoming>,
    outbox: FaultyOutbox,
    state_pub: zenoh::pubsub::Publisher<'a>,
    buf: Vec<u8>,
    started: Instant,
    /// A sample's path to its state's publication, and a command's hand-off.
    sample_path: PathTiming,
    command_hand_off: Histogram,
    refusals: Refusals,
    longest_publish_us: f64,
    longest_sample_gap_ms: f64,
    last_sample: Option<Instant>,
}

impl Shell<'_> {
    /// Waits for an input or the core's timeout, feeds the core, drains its outputs;
    /// until the duration ends or a stop is asked for.
    fn run(&mut self, duration: Option<f64>) -> anyhow::Result<()> {
        while !shutdown::requested()
            && duration.is_none_or(|d| self.started.elapsed().as_secs_f64() < d)
        {
            // Woken at least every 100 ms to see a stop request.
            let idle = Instant::now() + Duration::from_millis(100);
            let wake = self
                .core
                .poll_timeout()
                .map_or(idle, |t| clock::instant_at(t).min(idle));
            match self.inbox.recv_until(wake) {
                Some(m) => self.handle(m)?,
                None => {
                    let now = clock::now_ns();
                    if self.core.poll_timeout().is_some_and(|t| t <= now) {
                        self.core.handle(now, AgentInput::Timeout);
                    }
                }
            }
            self.drain()?;
        }
        Ok(())
    }

    fn handle(&mut self, m: Incoming) -> anyhow::Result<()> {
        let now = clock::now_ns();
        match m {
            Incoming::Sample { at_ns } => {
                // The robot's fault report, then the sample (a refused one is
                // reported as an event).
                if self.core.on_sample(now).is_none() {
                    return Ok(());
                }
                let at = Instant::now();
                if let Some(l) = self.last_sample.replace(at) {
                    let gap = (at - l).as_secs_f64() * 1e3;
                    self.longest_sample_gap_ms = self.longest_sample_gap_ms.max(gap);
                }
                if let Some(state) = self.core.poll_state(clock::now_ns()) {
                    encode(state, &mut self.buf);
                    let put_ns = clock::now_ns();
                    self.outbox.put(&self.state_pub, self.arm, &self.buf)?;
                    let done_ns = clock::now_ns();
                    self.sample_path.record(PathInstants {
                        received_ns: at_ns,
                        handled_ns: now,
                        put_ns,
                        done_ns,
                    });
                    self.note_publish(done_ns - put_ns);
                }
            }
            Incoming::Command { bytes, at_ns, .. } => {
                self.command_hand_off.record(now.saturating_sub(at_ns));
                match decode_command(&bytes) {
                    // A refused command is reported as an event.
                    Ok(c) => drop(self.core.handle(now, AgentInput::Command(&c))),
                    Err(e) => drop(self.refusals.refuse(now, e.kind(), &e)),
                }
            }
            Incoming::Estop(bytes) => match decode_estop(&bytes) {
                Ok(e) => {
                    if e.engaged != self.core.emergency_stopped() {
                        eprintln!(
                            "arm-agent {}: emergency stop {} by {:?}",
                            self.arm,
                            if e.engaged { "engaged" } else { "released" },
                            e.operator
                        );
                    }
                    // Released with a robot fault: the robot is asked to recover.
                    self.core.handle(now, AgentInput::EmergencyStop(e.engaged));
                    if let Some(outcome) = self.core.take_recovery() {
                        eprintln!("arm-agent {}: asking the robot to recover", self.arm);
                        if let Err(e) = outcome {
                            eprintln!("arm-agent {}: the robot did not recover: {e:#}", self.arm);
                        }
                    }
                }
                Err(e) => drop(
                    self.refusals
                        .refuse(now, e.kind(), &format_args!("estop: {e}")),
                ),
            },
            Incoming::Coordinator(alive) => {
                self.core
                    .handle(now, AgentInput::CoordinatorLiveliness(alive));
            }
            Incoming::Calibration(bytes) => {
                match decode_any::<coop_protocol::calibration::ArmCalibration>(&bytes) {
                    // Believed or refused, an event says which.
                    Ok(r) => drop(self.core.handle(now, AgentInput::Calibration(&r))),
                    Err(e) => drop(self.refusals.refuse(
                        now,
                        e.kind(),
                        &format_args!("calibration: {e}"),
                    )),
                }
            }
        }
        Ok(())
    }

    /// A publication that took `ns`.
    fn note_publish(&mut self, ns: u64) {
        self.longest_publish_us = self.longest_publish_us.max(ns as f64 * 1e-3);
    }

    /// Applies the core's torques and takes in its events.
    fn drain(&mut self) -> anyhow::Result<()> {
        let t = clock::now_ns();
        if self.core.drive()? {
            self.note_publish(clock::now_ns() - t);
        }
        while let Some(e) = self.core.poll_event() {
            match e {
                AgentEvent::Answered { .. } => {}
                AgentEvent::ModeChanged { from, to, .. } => eprintln!(
                    "arm-agent {}: t {:.3} s {from:?} → {to:?}",
                    self.arm,
                    self.started.elapsed().as_secs_f64()
                ),
                AgentEvent::CommandRefused { at_ns, error } => {
                    self.refusals.refuse(at_ns, error.kind(), &error);
                }
                AgentEvent::SampleRefused { at_ns, error } => {
                    self.refusals.refuse(at_ns, "bad_sample", &error);
                }
                AgentEvent::CoordinatorRestarted { .. } => {
                    eprintln!("arm-agent {}: a new coordinator joined", self.arm)
                }
                AgentEvent::EmergencyStop { .. } => {}
                AgentEvent::RobotFault { detail, .. } => match detail {
                    Some(d) => eprintln!("arm-agent {}: the robot stopped itself: {d}", self.arm),
                    None => eprintln!("arm-agent {}: the robot recovered", self.arm),
                },
                AgentEvent::WristCalibrated { mass, .. } => eprintln!(
                    "arm-agent {}: wrist calibration believed (tool {mass:.3} kg)",
                    self.arm
                ),
                AgentEvent::BaseCorrected {
                    position, angle, ..
                } => eprintln!(
                    "arm-agent {}: base correction believed ({:.2} mm, {:.2} mrad)",
                    self.arm,
                    position * 1e3,
                    angle * 1e3
                ),
                AgentEvent::CalibrationRefused { at_ns, error } => {
                    eprintln!("arm-agent {}: calibration refused: {error}", self.arm);
                    self.refusals.refuse(at_ns, "calibration_refused", &error);
                }
            }
        }
        Ok(())
    }

    fn summary(&self) -> AgentSummary {
        let (i, o) = (self.inbox.counts(), self.outbox.counts());
        AgentSummary {
            arm: self.arm,
            stats: self.core.stats().clone(),
            refused_by_reason: self.refusals.counts(),
            traffic: TrafficCounters {
                refused: self.refusals.total(),
                dropped_in: i.dropped_in,
                dropped_out: o.dropped_out,
                blacked_out: i.blacked_out + o.blacked_out,
            },
            loop_latency: self.core.loop_latency().summary(),
            final_mode: self.core.mode(),
            longest_publish_us: self.longest_publish_us,
            longest_sample_gap_ms: self.longest_sample_gap_ms,
            sample_path: Some(self.sample_path.summary()),
            command_hand_off: Some(self.command_hand_off.summary()),
        }
    }
}

/// Runs one agent until its duration ends or it is asked to stop.
pub fn run(args: AgentArgs) -> anyhow::Result<AgentSummary> {
    // The process's clock starts now: records and summaries count from its start.
    clock::now_ns();
    shutdown::install();
    crate::realtime::elevate("arm-agent", args.rt_priority);
    let mut scenario = Scenario::load(&args.cell.scenario)?;
    if let Some(path) = args.calibration.as_deref().filter(|p| p.exists()) {
        scenario.load_calibration(path)?;
        eprintln!("arm-agent: calibrated by {}", path.display());
    }
    let arm = args.arm;
    let spec = scenario
        .arms
        .get(arm as usize)
        .with_context(|| format!("--arm {arm}: the scenario has {} arms", scenario.arms.len()))?;
    let keys = args.cell.keys(&scenario.name)?;
    let faults = Faults::new(args.faults.clone())?;
    // No options: the world and the coordinator on this machine.
    let session = args
        .zenoh
        .or_local_defaults(&[], &[coop_link::LOCAL_WORLD, coop_link::LOCAL_COORDINATOR])
        .open()?;
    refuse_if_taken(&session, &keys, arm)?;
    let started = Instant::now();
    let inbox = FaultyInbox::new(faults.stream(1), started, exposure);
    let _subscriptions = subscribe(&session, &keys, arm, &inbox)?;
    let _alive = session
        .liveliness()
        .declare_token(keys.agent_alive(arm))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let state_key = keys.state(arm);
    let torque_key = keys.sim_torque(arm);
    let rate_hz = 1e9 / scenario.control_period_ns as f64;
    let config = scenario.agent_config(arm as usize);
    let (mut driver, model) = match &spec.driver {
        DriverSpec::Sim => {
            let d = ZenohDriver::new(&session, arm, &keys.sim_sensors(arm), &torque_key, rate_hz)?;
            (Box::new(d) as Box<dyn Driver>, spec.model.clone())
        }
        DriverSpec::Franka {
            address,
            realtime,
            robot_wrench,
        } => crate::hardware::franka(spec, arm, address, *realtime, *robot_wrench)?,
    };
    arm_agent::driver_fit::check_wrench(driver.info(), arm, &config.estimation)?;
    let core = AgentCore::new(model, config)?;
    let tx = inbox.sender();
    driver.start(Box::new(move || {
        drop(tx.send(Incoming::Sample {
            at_ns: clock::now_ns(),
        }))
    }))?;
    eprintln!(
        "arm-agent {arm}: {} on {state_key}, driven by {}",
        spec.model.name,
        driver.info().name
    );
    let mut shell = Shell {
        arm,
        core: DrivenAgent::new(core, driver),
        inbox,
        outbox: FaultyOutbox::new(faults.stream(2), started),
        state_pub: control_publisher(&session, &state_key)?,
        buf: Vec::new(),
        started,
        sample_path: PathTiming::default(),
        command_hand_off: Histogram::default(),
        refusals: Refusals::new(format!("arm-agent {arm}")),
        longest_publish_us: 0.0,
        longest_sample_gap_ms: 0.0,
        last_sample: None,
    };
    shell.run(args.duration)?;
    let summary = shell.summary();
    print_done(&summary);
    if let Some(p) = &args.summary {
        crate::write_json(p, &summary)?;
    }
    drop(shell);
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}

/// The agent's last line: its cycles, refusals and loop latency.
fn print_done(summary: &AgentSummary) {
    let l = &summary.loop_latency;
    eprintln!(
        "arm-agent {}: done; {} cycles, {} late, {} commands refused, loop p50 {:.0} µs p99 {:.0} µs",
        summary.arm,
        summary.stats.cycles,
        summary.stats.late_cycles,
        summary.stats.commands_refused.total(),
        l.p50_us,
        l.p99_us
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary is the core's counters as they are, every one of them (the
    /// robot's faults, local cancellations and lost events included), at the top
    /// level of the JSON.
    #[test]
    fn the_summary_writes_every_counter_of_the_core_flat() {
        let mut stats = AgentStats {
            cycles: 10,
            late_cycles: 1,
            robot_faults: 2,
            local_cancellations: 3,
            events_left_out: 4,
            ..AgentStats::default()
        };
        stats.commands_refused.add("expired");
        let summary = AgentSummary {
            arm: 1,
            stats,
            refused_by_reason: Default::default(),
            traffic: TrafficCounters::default(),
            loop_latency: Histogram::default().summary(),
            final_mode: AgentMode::Safe,
            longest_publish_us: 0.0,
            longest_sample_gap_ms: 0.0,
            sample_path: None,
            command_hand_off: None,
        };
        let json = serde_json::to_value(&summary).unwrap();
        for (key, n) in [
            ("cycles", 10),
            ("late_cycles", 1),
            ("robot_faults", 2),
            ("local_cancellations", 3),
            ("events_left_out", 4),
        ] {
            assert_eq!(json[key], n, "{key}: {json}");
        }
        assert_eq!(json["commands_refused"]["expired"], 1);
        let back: AgentSummary = serde_json::from_value(json).unwrap();
        assert_eq!(back.stats, summary.stats);
    }
}
