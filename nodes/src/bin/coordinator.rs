//! `coordinator --scenario FILE [zenoh options] [fault options]`: the cell's
//! coordinator. At a fixed rate it takes the latest state of every arm (measuring their
//! age and round trip from the echoed timestamps), steps the coordinator core and
//! sends every arm its command; it holds the cell when an arm goes stale or its
//! liveliness token vanishes, and resyncs bumplessly when all are back. Its status
//! (`coordinator/status`) goes out every 10 cycles and at every change of mode.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use coop_link::{CellArgs, FaultArgs, Faults, ZenohArgs, control_publisher};
use coop_nodes::{Delayed, clock};
use coop_protocol::wire::{decode_state, encode};
use coop_scenario::Scenario;
use coordinator::{CoordinatorCore, StepError};
use zenoh::Wait;

#[derive(Parser)]
#[command(name = "coordinator", about = "coop coordinator: one per cell")]
struct Args {
    #[command(flatten)]
    cell: CellArgs,
    /// Stop after this many seconds of running the task (default: the scenario's duration).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(flatten)]
    faults: FaultArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.cell.scenario)?;
    let k = scenario.arms.len();
    let dofs: Vec<usize> = scenario.arms.iter().map(|a| a.model.dof()).collect();
    let mut core = CoordinatorCore::new(
        scenario.coordinator_config(),
        scenario.trajectory.clone(),
        scenario.internal.clone(),
    )?;
    let keys = args.cell.keys(&scenario.name)?;
    let mut faults = Faults::new(args.faults.clone())?;
    let session = args.zenoh.open()?;
    let _alive = session
        .liveliness()
        .declare_token(keys.coordinator_alive())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let states = session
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
    let mut status_buf = Vec::new();
    let mut cycle = 0u64;
    let mut last_mode = None;
    let period = scenario.control_period_ns;
    let duration_ns = (args.duration.unwrap_or(scenario.duration) * 1e9) as u64;
    let mut pending = Delayed::default();
    let mut buf = Vec::new();
    let mut next = clock::now_ns();
    let mut last_print = Instant::now();
    let mut rtts: Vec<f64> = Vec::new();
    let mut refused = 0u64;
    eprintln!(
        "coordinator: {} arms, cell {}",
        k,
        keys.status().trim_end_matches("/coordinator/status")
    );
    while core.task_time() * 1e9 < duration_ns as f64 {
        clock::sleep_until(next);
        next += period;
        let now = clock::now_ns();
        while let Ok(Some(sample)) = states.try_recv() {
            if let Some(delay) = faults.pass_in() {
                pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
            }
        }
        while let Some(bytes) = pending.pop_due(Instant::now()) {
            match decode_state(&bytes, |a| dofs.get(a as usize).copied()) {
                Ok(s) => refused += core.handle_state(now, &s).is_err() as u64,
                Err(_) => refused += 1,
            }
        }
        while let Ok(Some(token)) = alive.try_recv() {
            if let Some(arm) = keys.arm_of(token.key_expr().as_str()) {
                core.set_alive(arm, token.kind() == zenoh::sample::SampleKind::Put);
            }
        }
        match core.step(now) {
            Ok(_) => {
                let fresh: Vec<bool> = core.latest_states().iter().map(Option::is_some).collect();
                let commands = core.commands();
                for ((c, p), known) in commands.iter().zip(&publishers).zip(fresh) {
                    // No command for an arm that has not reported since it (re)joined.
                    if !known {
                        continue;
                    }
                    if faults.pass_out() {
                        encode(c, &mut buf);
                        p.put(buf.clone())
                            .wait()
                            .map_err(|e| anyhow::anyhow!("{e}"))?;
                    }
                }
            }
            Err(StepError::Waiting(_)) => continue,
            Err(e) => eprintln!("coordinator: {e}"),
        }
        rtts.extend(core.links().iter().filter_map(|l| l.last_rtt_ns));
        cycle += 1;
        let mode_changed = last_mode != Some(core.mode());
        last_mode = Some(core.mode());
        if cycle % 10 == 0 || mode_changed {
            // Status at a tenth of the control rate: for people and recorders, not control.
            encode(&core.status(now), &mut status_buf);
            status_pub
                .put(status_buf.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        if last_print.elapsed() > Duration::from_millis(500) {
            last_print = Instant::now();
            let e = core.controller().absolute_error();
            let ages: Vec<String> = core
                .links()
                .iter()
                .map(|l| format!("{:.1}", l.age_ns as f64 * 1e-6))
                .collect();
            eprintln!(
                "coordinator: t {:.2} s {:?} |e_p| {:.3} mm ages [{}] ms",
                core.task_time(),
                core.mode(),
                e.fixed_rows::<3>(0).norm() * 1e3,
                ages.join(", ")
            );
        }
    }
    rtts.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        rtts.get(((rtts.len() as f64 - 1.0) * p) as usize)
            .copied()
            .unwrap_or(f64::NAN)
            * 1e-3
    };
    println!(
        "coordinator: done, mode {:?}, {} holds, {} states refused, {} dropped in / {} out by fault injection, round trip p50 {:.0} µs p99 {:.0} µs",
        core.mode(),
        core.holds(),
        refused,
        faults.counts.dropped_in,
        faults.counts.dropped_out,
        pct(0.5),
        pct(0.99)
    );
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

fn main() -> ExitCode {
    coop_nodes::exit_with("coordinator", run(Args::parse()))
}
