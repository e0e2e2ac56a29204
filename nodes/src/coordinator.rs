//! The cell's coordinator process. It steps the coordinator core once per control
//! period: as soon as every live arm's state of the period has arrived (so a state's
//! round trip is network + compute, not a wait for a tick), or when the period's
//! deadline passes without them (then on the latest states, extrapolated by their
//! measured age). It holds the cell when an arm is stale or its liveliness token
//! vanishes, resyncs bumplessly when all are back, publishes its status, records when
//! asked, and tells every agent to go safe when it leaves.

use std::path::PathBuf;
use std::time::Instant;

use coop_link::{CellArgs, FaultArgs, Faults, ZenohArgs, control_publisher};
use coop_protocol::wire::{decode_state, encode};
use coop_protocol::{ArmCommand, ArmState, CoordinatorStatus, TrafficCounters};
use coop_record::{Channel, Record, RecordBuilder};
use coop_scenario::Scenario;
use coordinator::{CellMode, CoordinatorCore, StepError};
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use crate::latency::{Histogram, LatencySummary};
use crate::refusals::Refusals;
use crate::{Delayed, clock, shutdown};

/// `coordinator` options.
#[derive(Debug, Clone, clap::Args)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    /// Cell and scenario.
    pub cell: CellArgs,
    /// Stop after this many seconds of task time (default: the scenario's duration).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Publish the status every N cycles (and at every change of mode).
    #[arg(long, default_value_t = 10)]
    pub status_every: u64,
    /// Record states received, commands sent and the status of every cycle to this
    /// MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Run on the SCHED_FIFO real-time policy at this priority (1–99; needs the
    /// privilege, else a warning).
    #[arg(long, value_name = "PRIORITY")]
    pub rt_priority: Option<i32>,
    /// Write a JSON summary (counters, round trips) here on exit.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Commands stay valid this long after their state's sample time, ms, instead of
    /// the scenario's `agent.command_validity` (the stale limit and safe-mode grace
    /// follow). A link's round trip p99 must fit in it with a period to spare.
    #[arg(long, value_name = "MS", value_parser = positive_ms)]
    pub command_validity: Option<f64>,
    #[command(flatten)]
    /// Zenoh options.
    pub zenoh: ZenohArgs,
    #[command(flatten)]
    /// Injected faults.
    pub faults: FaultArgs,
}

/// What the coordinator did, written by `--summary`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoordinatorSummary {
    /// Steps run.
    pub cycles: u64,
    /// Steps taken at the deadline without every live arm's fresh state (missed).
    pub deadline_steps: u64,
    /// Holds entered.
    pub holds: u64,
    /// Final cell mode.
    pub final_mode: String,
    /// Why the cell tripped, if it did (it then stayed tripped).
    #[serde(default)]
    pub trip: Option<String>,
    /// Task time reached, s.
    pub task_time_s: f64,
    /// States refused by the core (unknown arm, malformed, out of order).
    pub states_refused: u64,
    /// Every refused message (also counted in `traffic.refused`) per reason.
    pub refused_by_reason: std::collections::BTreeMap<String, u64>,
    /// Traffic counters (decoding refusals, injected drops, outages).
    pub traffic: TrafficCounters,
    /// Per-arm round trip (command sent → state echoing it received, less the agent's
    /// own time), coordinator clock.
    pub rtt: Vec<LatencySummary>,
    /// Record messages left out because the writer was behind.
    pub record_left_out: u64,
    /// RMS of |p_ad − p_a| after the scenario's settle time (task time), as the
    /// coordinator estimates it, m.
    pub absolute_position_rms_m: f64,
    /// RMS of the internal force error ‖ᵃf_r − ᵃf_rd‖ over pairs after the settle
    /// time, N.
    pub internal_force_rms_n: f64,
}

struct Recording {
    record: Record,
    states: Vec<Channel>,
    commands: Vec<Channel>,
    status: Channel,
}

impl Recording {
    fn create(path: &std::path::Path, scenario: &Scenario) -> anyhow::Result<Self> {
        let mut meta = std::collections::BTreeMap::new();
        meta.insert("scenario".into(), scenario.name.clone());
        meta.insert("recorded_by".into(), "coordinator".into());
        let mut b = RecordBuilder::create(path, meta)?;
        let k = scenario.arms.len();
        let states = (0..k)
            .map(|i| b.channel::<ArmState>("coop.ArmState", &format!("/arm/{i}/state")))
            .collect::<anyhow::Result<_>>()?;
        let commands = (0..k)
            .map(|i| b.channel::<ArmCommand>("coop.ArmCommand", &format!("/arm/{i}/command")))
            .collect::<anyhow::Result<_>>()?;
        let status =
            b.channel::<CoordinatorStatus>("coop.CoordinatorStatus", "/coordinator/status")?;
        Ok(Self {
            record: b.start()?,
            states,
            commands,
            status,
        })
    }
}

type Fifo = zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>;

/// Incoming states: injected faults, then decoding and the core.
struct Inbox {
    faults: Faults,
    pending: Delayed<(u16, Vec<u8>)>,
    started: Instant,
    refusals: Refusals,
}

impl Inbox {
    fn take(&mut self, keys: &coop_protocol::keys::CellKeys, sample: zenoh::sample::Sample) {
        let Some(arm) = keys.arm_of(sample.key_expr().as_str()) else {
            let key = sample.key_expr().as_str().to_string();
            self.refusals.refuse(
                clock::now_ns(),
                "unknown_key",
                &format_args!("state on {key}"),
            );
            return;
        };
        if self.faults.blacked_out(arm, self.started.elapsed()) {
            return;
        }
        if let Some(delay) = self.faults.pass_in() {
            self.pending.push(
                Instant::now() + delay,
                (arm, sample.payload().to_bytes().to_vec()),
            );
        }
    }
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

/// Says once per arm when its round trip p99 (over at least a second of samples)
/// leaves less than a period of a command's validity: its agent will keep missing
/// deadlines and blipping into safe mode.
fn warn_if_validity_short(
    arm: usize,
    rtt: &Histogram,
    validity_ns: u64,
    period_ns: u64,
    warned: &mut bool,
) {
    if *warned || rtt.count() < 1000 || rtt.count() % 500 != 0 {
        return;
    }
    let p99_ms = rtt.quantile_us(0.99) * 1e-3;
    let validity_ms = validity_ns as f64 * 1e-6;
    let period_ms = period_ns as f64 * 1e-6;
    if p99_ms + period_ms > validity_ms {
        *warned = true;
        eprintln!(
            "coordinator: WARNING arm {arm}: round trip p99 {p99_ms:.1} ms leaves less than \
             a period ({period_ms:.1} ms) of the {validity_ms:.1} ms command validity; raise agent.command_validity \
             (or --command-validity) above the round trip p99 plus a period"
        );
    }
}

/// Runs the coordinator until the task's duration or a stop request.
pub fn run(args: CoordinatorArgs) -> anyhow::Result<CoordinatorSummary> {
    shutdown::install();
    crate::realtime::elevate("coordinator", args.rt_priority);
    let mut scenario = Scenario::load(&args.cell.scenario)?;
    if let Some(ms) = args.command_validity {
        scenario.agent.command_validity = ms * 1e-3;
    }
    let validity_ns = scenario.command_validity_ns();
    let mut validity_warned = vec![false; scenario.arms.len()];
    let k = scenario.arms.len();
    let dofs: Vec<usize> = scenario.arms.iter().map(|a| a.model.dof()).collect();
    let mut core = CoordinatorCore::new(
        scenario.coordinator_config(),
        scenario.trajectory.clone(),
        scenario.internal.clone(),
    )?;
    let keys = args.cell.keys(&scenario.name)?;
    let mut recording = match &args.record {
        Some(p) => Some(Recording::create(p, &scenario)?),
        None => None,
    };
    let session = args
        .zenoh
        .or_local_defaults(&[coop_link::LOCAL_COORDINATOR], &[])
        .open()?;
    let _alive = session
        .liveliness()
        .declare_token(keys.coordinator_alive())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let states: zenoh::pubsub::Subscriber<Fifo> = session
        .declare_subscriber(keys.all_states())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys.all_agents_alive())
        .history(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let command_keys: Vec<String> = (0..k as u16).map(|i| keys.command(i)).collect();
    let publishers = command_keys
        .iter()
        .map(|key| control_publisher(&session, key))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let status_key = keys.status();
    let status_pub = control_publisher(&session, &status_key)?;
    let period = scenario.control_period_ns;
    let max_wait = period * 3 / 2;
    let duration = args.duration.unwrap_or(scenario.duration);
    let mut inbox = Inbox {
        faults: Faults::new(args.faults.clone())?,
        pending: Delayed::default(),
        started: Instant::now(),
        refusals: Refusals::new("coordinator"),
    };
    let mut buf = Vec::new();
    let mut status_buf = Vec::new();
    let mut rtt: Vec<Histogram> = vec![Histogram::default(); k];
    let mut last_rtt_echo = vec![0u64; k];
    let mut fresh = vec![false; k];
    let mut summary = CoordinatorSummary {
        cycles: 0,
        deadline_steps: 0,
        holds: 0,
        final_mode: String::new(),
        trip: None,
        task_time_s: 0.0,
        states_refused: 0,
        refused_by_reason: Default::default(),
        traffic: TrafficCounters::default(),
        rtt: vec![],
        record_left_out: 0,
        absolute_position_rms_m: 0.0,
        internal_force_rms_n: 0.0,
    };
    let (mut n_err, mut pos_sq, mut force_sq) = (0u64, 0.0, 0.0);
    let mut last_mode = None;
    let mut last_step = clock::now_ns();
    let mut last_print = Instant::now();
    let mut last_error = String::new();
    eprintln!("coordinator: {k} arms, status on {status_key}");
    while !shutdown::requested() && core.task_time() < duration {
        // Gather this period's states: all live arms fresh, or the deadline.
        let deadline = last_step + max_wait;
        let ready = loop {
            while let Ok(Some(sample)) = states.try_recv() {
                inbox.take(&keys, sample);
            }
            while let Some((arm, bytes)) = inbox.pending.pop_due(Instant::now()) {
                let now = clock::now_ns();
                match decode_state(&bytes, |a| dofs.get(a as usize).copied()) {
                    Ok(s) if s.arm == arm => match core.handle_state(now, &s) {
                        Ok(()) => {
                            fresh[arm as usize] = true;
                            if let Some(r) = recording.as_mut() {
                                r.record.try_write(r.states[arm as usize], now, s);
                            }
                        }
                        Err(e) => {
                            inbox.refusals.refuse(now, e.kind(), &e);
                        }
                    },
                    // A state for arm B on arm A's key: a confused or hostile sender.
                    Ok(s) => {
                        inbox.refusals.refuse(
                            now,
                            "arm_mismatch",
                            &format_args!("state of arm {} on arm {arm}'s key", s.arm),
                        );
                    }
                    Err(e) => {
                        inbox
                            .refusals
                            .refuse(now, e.kind(), &format_args!("arm {arm}: {e}"));
                    }
                }
            }
            while let Ok(Some(token)) = alive.try_recv() {
                if let Some(arm) = keys.arm_of(token.key_expr().as_str()) {
                    core.set_alive(arm, token.kind() == zenoh::sample::SampleKind::Put);
                }
            }
            let live: Vec<usize> = (0..k).filter(|&i| core.links()[i].alive).collect();
            if !live.is_empty() && live.iter().all(|&i| fresh[i]) {
                break true;
            }
            if clock::now_ns() >= deadline {
                break false;
            }
            let until = clock::instant_at(deadline);
            let wake = inbox.pending.next_due().map_or(until, |t| t.min(until));
            if let Ok(Some(sample)) = states.recv_deadline(wake) {
                inbox.take(&keys, sample);
            }
        };
        let now = clock::now_ns();
        last_step = now;
        match core.step(now) {
            Ok(_) => {
                summary.cycles += 1;
                summary.deadline_steps += (!ready && core.mode() != CellMode::Starting) as u64;
                if core.task_time() >= scenario.settle_time {
                    n_err += 1;
                    pos_sq += core
                        .controller()
                        .absolute_error()
                        .fixed_rows::<3>(0)
                        .norm_squared();
                    force_sq += core
                        .internal_force_errors()
                        .iter()
                        .map(|e| e * e)
                        .sum::<f64>();
                }
                let cut: Vec<bool> = (0..k as u16)
                    .map(|i| inbox.faults.blacked_out(i, inbox.started.elapsed()))
                    .collect();
                for (i, (c, p)) in core.commands().iter().zip(&publishers).enumerate() {
                    // No command for an arm that has not reported since it (re)joined.
                    if core.latest_states()[i].is_none() || cut[i] {
                        continue;
                    }
                    if inbox.faults.pass_out() {
                        encode(c, &mut buf);
                        p.put(buf.clone())
                            .wait()
                            .map_err(|e| anyhow::anyhow!("{e}"))?;
                    }
                    if let Some(r) = recording.as_mut() {
                        r.record.try_write(r.commands[i], now, c.clone());
                    }
                }
            }
            Err(StepError::Waiting(_)) => {}
            Err(e) => {
                let text = e.to_string();
                if text != last_error {
                    eprintln!("coordinator: {text}");
                    last_error = text;
                }
            }
        }
        fresh.iter_mut().for_each(|f| *f = false);
        for (i, l) in core.links().iter().enumerate() {
            // One sample per echoed command.
            if let (Some(v), true) = (l.last_rtt_ns, l.last_echo_seq() != last_rtt_echo[i]) {
                rtt[i].record(v.max(0.0) as u64);
                last_rtt_echo[i] = l.last_echo_seq();
                warn_if_validity_short(i, &rtt[i], validity_ns, period, &mut validity_warned[i]);
            }
        }
        let mode_changed = last_mode != Some(core.mode());
        last_mode = Some(core.mode());
        let publish = summary.cycles % args.status_every.max(1) == 0 || mode_changed;
        if publish || recording.is_some() {
            let mut status = core.status(now);
            status.traffic = TrafficCounters {
                refused: inbox.refusals.total(),
                dropped_in: inbox.faults.counts.dropped_in,
                dropped_out: inbox.faults.counts.dropped_out,
                blacked_out: inbox.faults.counts.blacked_out,
            };
            if publish {
                // Status is for people and recorders, not for control.
                encode(&status, &mut status_buf);
                status_pub
                    .put(status_buf.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            if let Some(r) = recording.as_mut() {
                r.record.try_write(r.status, now, status);
            }
        }
        if mode_changed {
            eprintln!(
                "coordinator: t {:.3} s (task {:.3} s) → {:?}",
                inbox.started.elapsed().as_secs_f64(),
                core.task_time(),
                core.mode()
            );
            if let Some((_, reason)) = core.trip() {
                eprintln!(
                    "coordinator: TRIPPED: {reason}; every arm is told to stop (local safe mode) until this coordinator is restarted"
                );
            }
        }
        if last_print.elapsed().as_secs_f64() > 1.0 {
            last_print = Instant::now();
            let e = core.controller().absolute_error();
            eprintln!(
                "coordinator: t {:.1} s {:?} |e_p| {:.3} mm",
                core.task_time(),
                core.mode(),
                e.fixed_rows::<3>(0).norm() * 1e3,
            );
        }
    }
    // Leaving: tell every agent to go safe now rather than at its deadline (three
    // times, one period apart, in case one is lost).
    for _ in 0..3 {
        while let Ok(Some(sample)) = states.try_recv() {
            inbox.take(&keys, sample);
        }
        while let Some((arm, bytes)) = inbox.pending.pop_due(Instant::now()) {
            if let Ok(s) = decode_state(&bytes, |a| dofs.get(a as usize).copied()) {
                if s.arm == arm {
                    let _ = core.handle_state(clock::now_ns(), &s);
                }
            }
        }
        for c in core.stop_commands(clock::now_ns()) {
            encode(&c, &mut buf);
            publishers[c.arm as usize]
                .put(buf.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        clock::sleep_until(clock::now_ns() + period);
    }
    summary.holds = core.holds();
    summary.final_mode = format!("{:?}", core.mode());
    summary.trip = core.trip().map(|(_, r)| r.to_string());
    summary.task_time_s = core.task_time();
    summary.states_refused = core.rejected_states();
    summary.refused_by_reason = inbox.refusals.counts();
    summary.traffic = TrafficCounters {
        refused: inbox.refusals.total(),
        dropped_in: inbox.faults.counts.dropped_in,
        dropped_out: inbox.faults.counts.dropped_out,
        blacked_out: inbox.faults.counts.blacked_out,
    };
    summary.rtt = rtt.iter().map(Histogram::summary).collect();
    summary.absolute_position_rms_m = (pos_sq / n_err.max(1) as f64).sqrt();
    summary.internal_force_rms_n = (force_sq / n_err.max(1) as f64).sqrt();
    if let Some(r) = recording.take() {
        summary.record_left_out = r.record.finish()?.left_out;
    }
    let worst_p99 = summary.rtt.iter().map(|r| r.p99_us).fold(0.0, f64::max);
    println!(
        "coordinator: done, {} cycles ({} at the deadline), mode {}, {} holds, {} refused, {} dropped in / {} out, {} blacked out, round trip p99 {:.0} µs",
        summary.cycles,
        summary.deadline_steps,
        summary.final_mode,
        summary.holds,
        summary.traffic.refused,
        summary.traffic.dropped_in,
        summary.traffic.dropped_out,
        summary.traffic.blacked_out,
        worst_p99
    );
    if let Some(p) = &args.summary {
        crate::write_json(p, &summary)?;
    }
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}
