//! One arm's agent process. Paced by its arm's driver: every sample it sends its state,
//! waits (up to `agent.command_wait`) for the coordinator's command computed from that
//! very state, and applies τ = Jᵀ d with the fresh Jacobian (eq. 38) — or holds the
//! last command, or goes to its local safe mode, on its own.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use arm_agent::AgentCore;
use coop_link::{CellArgs, FaultArgs, Faults, ZenohArgs, control_publisher};
use coop_protocol::wire::{decode_command, encode};
use coop_protocol::{AgentMode, TrafficCounters};
use coop_scenario::Scenario;
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use crate::driver::{ArmSample, Driver, SimDriver};
use crate::latency::{Histogram, LatencySummary};
use crate::refusals::Refusals;
use crate::{Delayed, clock, shutdown};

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
    #[command(flatten)]
    /// Zenoh options.
    pub zenoh: ZenohArgs,
    #[command(flatten)]
    /// Injected faults.
    pub faults: FaultArgs,
}

/// What an agent did, written by `--summary`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentSummary {
    /// Arm index.
    pub arm: u16,
    /// Samples taken (cycles).
    pub cycles: u64,
    /// Cycles whose command did not arrive within `command_wait` while the agent was
    /// following: τ was computed from the previous command (a missed deadline).
    pub late_cycles: u64,
    /// Times a command's validity ran out while following (Following → HoldingLast).
    pub expired: u64,
    /// Entries into safe mode for lack of commands (not counting orderly stops).
    pub safe_entries: u64,
    /// Orderly stops obeyed.
    pub stops: u64,
    /// Commands refused by the core (expired, out of order, not acknowledging safe…).
    pub commands_refused: u64,
    /// Every refusal (also counted in `traffic.refused`: undecodable or invalid
    /// messages, commands the core refused, unusable sensor samples) per reason.
    pub refused_by_reason: std::collections::BTreeMap<String, u64>,
    /// Traffic counters (decoding refusals, injected drops, outages).
    pub traffic: TrafficCounters,
    /// State sent → command computed from it received, agent clock.
    pub loop_latency: LatencySummary,
    /// Largest |τ|/limit over joints and the run.
    pub peak_torque_ratio: f64,
    /// The mode the agent ended in.
    pub final_mode: AgentMode,
    /// Emergency stops obeyed.
    pub estops: u64,
    /// Longest a single publication (state, or torques to the driver) took, µs: the
    /// loop waits on it.
    #[serde(default)]
    pub longest_publish_us: f64,
    /// Longest time between two consecutive samples taken in, ms (the world or the
    /// arm sends one per period; more is a stall of this loop or of its input).
    #[serde(default)]
    pub longest_sample_gap_ms: f64,
}

/// A second agent for an arm that already has one is refused, and the first keeps
/// control: before declaring its token, an agent asks whether the arm's token is
/// alive — of the peers it is connected to, and of the coordinator, whose status says
/// which arms' tokens it sees (peers do not pass on each other's tokens, so a second
/// agent that only talks to the world and the coordinator cannot see the first's).
fn refuse_if_taken(
    session: &zenoh::Session,
    keys: &coop_protocol::keys::CellKeys,
    arm: u16,
) -> anyhow::Result<()> {
    let key = keys.agent_alive(arm);
    let taken = || {
        anyhow::anyhow!(
            "arm {arm} already has an agent ({key} is alive): refusing to start; the running one keeps control"
        )
    };
    let status = session
        .declare_subscriber(keys.status())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    // The coordinator's statuses so far (it publishes every 10 cycles).
    let coordinator_sees_it = || {
        while let Ok(Some(sample)) = status.try_recv() {
            if let Ok(s) = coop_protocol::wire::decode_status(&sample.payload().to_bytes()) {
                // Alive and reporting: its token is there and its states are fresh
                // (under a second old).
                if s.links
                    .get(arm as usize)
                    .is_some_and(|l| l.alive && l.age_ns < 1_000_000_000)
                {
                    return true;
                }
            }
        }
        false
    };
    // Three queries 0.1 s apart: a query with nobody to answer ends at
    // once, so asking in a loop would spin (and Zenoh keeps what each query cost).
    for _ in 0..3 {
        if coordinator_sees_it() {
            return Err(taken());
        }
        let replies = session
            .liveliness()
            .get(&key)
            .timeout(Duration::from_millis(100))
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        while let Ok(reply) = replies.recv() {
            if reply.result().is_ok() {
                return Err(taken());
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if coordinator_sees_it() {
        return Err(taken());
    }
    Ok(())
}

/// Runs one agent until its duration ends or it is asked to stop.
pub fn run(args: AgentArgs) -> anyhow::Result<AgentSummary> {
    shutdown::install();
    crate::realtime::elevate("arm-agent", args.rt_priority);
    let scenario = Scenario::load(&args.cell.scenario)?;
    let i = args.arm as usize;
    let spec = scenario.arms.get(i).with_context(|| {
        format!(
            "--arm {}: the scenario has {} arms",
            args.arm,
            scenario.arms.len()
        )
    })?;
    let mut core = AgentCore::new(spec.model.clone(), scenario.agent_config(i))?;
    let keys = args.cell.keys(&scenario.name)?;
    let mut faults = Faults::new(args.faults.clone())?;
    // No options: the world and the coordinator on this machine.
    let session = args
        .zenoh
        .or_local_defaults(&[], &[coop_link::LOCAL_WORLD, coop_link::LOCAL_COORDINATOR])
        .open()?;
    refuse_if_taken(&session, &keys, args.arm)?;
    // The coordinator's presence: a token that comes back is a new coordinator
    // process, whose command sequence starts over.
    let coordinator_alive = session
        .liveliness()
        .declare_subscriber(keys.coordinator_alive())
        .history(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut coordinator_seen = false;
    let _alive = session
        .liveliness()
        .declare_token(keys.agent_alive(args.arm))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let state_key = keys.state(args.arm);
    let state_pub = control_publisher(&session, &state_key)?;
    let commands = session
        .declare_subscriber(keys.command(args.arm))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let estop = session
        .declare_subscriber(keys.estop())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let (sensor_key, torque_key) = (keys.sim_sensors(args.arm), keys.sim_torque(args.arm));
    let mut driver = SimDriver::new(&session, args.arm, &sensor_key, &torque_key)?;
    let wait = Duration::from_nanos(scenario.command_wait_ns());
    let started = Instant::now();
    let mut pending = Delayed::default();
    let mut buf = Vec::new();
    let mut latency = Histogram::default();
    let mut summary = AgentSummary {
        arm: args.arm,
        cycles: 0,
        late_cycles: 0,
        expired: 0,
        safe_entries: 0,
        stops: 0,
        commands_refused: 0,
        refused_by_reason: Default::default(),
        traffic: TrafficCounters::default(),
        loop_latency: latency.summary(),
        peak_torque_ratio: 0.0,
        final_mode: AgentMode::Idle,
        estops: 0,
        longest_publish_us: 0.0,
        longest_sample_gap_ms: 0.0,
    };
    let mut last_sample: Option<Instant> = None;
    eprintln!(
        "arm-agent {}: {} on {}",
        args.arm,
        spec.model.name,
        keys.state(args.arm)
    );
    let mut mode = core.mode();
    let mut refusals = Refusals::new(format!("arm-agent {}", args.arm));
    while !shutdown::requested()
        && args
            .duration
            .is_none_or(|d| started.elapsed().as_secs_f64() < d)
    {
        let Some(ArmSample { q, qd, wrench }) = driver.next_sample(Duration::from_millis(100))?
        else {
            continue;
        };
        let sampled_at = Instant::now();
        if let Some(l) = last_sample {
            summary.longest_sample_gap_ms = summary
                .longest_sample_gap_ms
                .max((sampled_at - l).as_secs_f64() * 1e3);
        }
        last_sample = Some(sampled_at);
        let cut = faults.blacked_out(args.arm, started.elapsed());
        let seq = match core.sample(clock::now_ns(), &q, &qd, &wrench) {
            Ok(state) => {
                let seq = state.seq;
                if !cut && faults.pass_out() {
                    let mut s = state.clone();
                    s.send_time_ns = clock::now_ns();
                    encode(&s, &mut buf);
                    let t = Instant::now();
                    state_pub
                        .put(buf.clone())
                        .wait()
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                    summary.longest_publish_us = summary
                        .longest_publish_us
                        .max(t.elapsed().as_secs_f64() * 1e6);
                }
                Some(seq)
            }
            Err(e) => {
                refusals.refuse(clock::now_ns(), "bad_sample", &e);
                None
            }
        };
        let sent_at = Instant::now();
        // Wait for the command computed from this state, but no longer than the budget.
        let until = sampled_at + wait;
        let mut answered = false;
        loop {
            while let Ok(Some(sample)) = commands.try_recv() {
                if faults.blacked_out(args.arm, started.elapsed()) {
                    continue;
                }
                if let Some(delay) = faults.pass_in() {
                    pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
                }
            }
            while let Some(bytes) = pending.pop_due(Instant::now()) {
                let now = clock::now_ns();
                match decode_command(&bytes) {
                    Ok(c) => match core.handle_command(now, &c) {
                        Ok(()) if Some(c.state_seq) == seq => {
                            answered = true;
                            latency.record(sent_at.elapsed().as_nanos() as u64);
                        }
                        Ok(()) => {}
                        Err(e) => {
                            refusals.refuse(now, e.kind(), &e);
                        }
                    },
                    Err(e) => {
                        refusals.refuse(now, e.kind(), &e);
                    }
                }
            }
            let now = Instant::now();
            if answered || now >= until {
                break;
            }
            let wake = pending.next_due().map_or(until, |t| t.min(until));
            if let Ok(Some(sample)) = commands.recv_deadline(wake) {
                if faults.blacked_out(args.arm, started.elapsed()) {
                    continue;
                }
                if let Some(delay) = faults.pass_in() {
                    pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
                }
            }
        }
        while let Ok(Some(token)) = coordinator_alive.try_recv() {
            if token.kind() == zenoh::sample::SampleKind::Put {
                if coordinator_seen {
                    eprintln!("arm-agent {}: a new coordinator joined", args.arm);
                    core.coordinator_restarted();
                }
                coordinator_seen = true;
            }
        }
        // The emergency stop is checked every cycle, last thing before τ.
        while let Ok(Some(sample)) = estop.try_recv() {
            match coop_protocol::wire::decode_estop(&sample.payload().to_bytes()) {
                Ok(e) => {
                    if e.engaged != core.emergency_stopped() {
                        eprintln!(
                            "arm-agent {}: emergency stop {} by {:?}",
                            args.arm,
                            if e.engaged { "engaged" } else { "released" },
                            e.operator
                        );
                    }
                    summary.estops += (e.engaged && !core.emergency_stopped()) as u64;
                    core.emergency_stop(e.engaged);
                }
                Err(e) => {
                    refusals.refuse(clock::now_ns(), e.kind(), &format_args!("estop: {e}"));
                }
            }
        }
        let tau = core.torques(clock::now_ns()).to_vec();
        let t = Instant::now();
        driver.apply(&tau)?;
        summary.longest_publish_us = summary
            .longest_publish_us
            .max(t.elapsed().as_secs_f64() * 1e6);
        summary.cycles += 1;
        let now_mode = core.mode();
        summary.late_cycles += (now_mode == AgentMode::Following && !answered) as u64;
        summary.expired +=
            (mode == AgentMode::Following && now_mode == AgentMode::HoldingLast) as u64;
        summary.safe_entries += (mode != AgentMode::Safe
            && now_mode == AgentMode::Safe
            && core.stops() == summary.stops
            && !core.emergency_stopped()) as u64;
        summary.stops = core.stops();
        summary.peak_torque_ratio = summary.peak_torque_ratio.max(core.saturation().peak_ratio);
        if now_mode != mode {
            eprintln!(
                "arm-agent {}: t {:.3} s {:?} → {:?}",
                args.arm,
                started.elapsed().as_secs_f64(),
                mode,
                now_mode
            );
        }
        mode = now_mode;
    }
    summary.commands_refused = core.rejected_commands();
    summary.final_mode = core.mode();
    summary.refused_by_reason = refusals.counts();
    summary.traffic = TrafficCounters {
        refused: refusals.total(),
        dropped_in: faults.counts.dropped_in,
        dropped_out: faults.counts.dropped_out,
        blacked_out: faults.counts.blacked_out,
    };
    summary.loop_latency = latency.summary();
    eprintln!(
        "arm-agent {}: done; {} cycles, {} late, {} commands refused, loop p50 {:.0} µs p99 {:.0} µs",
        args.arm,
        summary.cycles,
        summary.late_cycles,
        summary.commands_refused,
        summary.loop_latency.p50_us,
        summary.loop_latency.p99_us
    );
    if let Some(p) = &args.summary {
        crate::write_json(p, &summary)?;
    }
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}
