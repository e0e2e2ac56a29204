//! `coop-estop --scenario FILE [--release] [zenoh options]`: the cell's emergency stop.
//! Publishes an engaged (or, with `--release`, released) [`EmergencyStop`] on
//! `<prefix>/<cell>/estop` every 10 ms until every arm's state reports it
//! (`health.estopped`), so a lost packet or a connection still being set up does not
//! matter; every agent goes to its local safe mode at once and stays there until
//! released. Exit code 1 names the arms that did not confirm within `--timeout`.
//!
//! [`EmergencyStop`]: coop_protocol::EmergencyStop

use std::time::Duration;

use clap::Parser;
use coop_protocol::wire::encode;
use coop_protocol::{EmergencyStop, PROTOCOL_VERSION};
use zenoh::Wait;

#[derive(Parser)]
#[command(
    name = "coop-estop",
    about = "coop emergency stop: every agent of the cell to safe mode"
)]
struct Cli {
    #[command(flatten)]
    cell: coop_link::CellArgs,
    /// Release the stop instead of engaging it.
    #[arg(long)]
    release: bool,
    /// Operator name, for the record.
    #[arg(long, default_value = "operator")]
    operator: String,
    /// Give up waiting for every arm to confirm after this many seconds.
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    #[command(flatten)]
    zenoh: coop_link::ZenohArgs,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let scenario = coop_scenario::Scenario::load(&cli.cell.scenario)?;
    let keys = cli.cell.keys(&scenario.name)?;
    let session = cli
        .zenoh
        .or_local_defaults(&[], &[coop_link::LOCAL_COORDINATOR])
        .open()?;
    let key = keys.estop();
    let publisher = coop_link::control_publisher(&session, &key)?;
    let states = session
        .declare_subscriber(keys.all_states())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let engaged = !cli.release;
    let arms = scenario.arms.len();
    let mut confirmed = vec![false; arms];
    let give_up = std::time::Instant::now() + Duration::from_secs_f64(cli.timeout.max(0.0));
    let mut buf = Vec::new();
    let mut sent = 0u32;
    // At least five messages, then until every arm reports it (or the timeout).
    while sent < 5 || (!confirmed.iter().all(|&c| c) && std::time::Instant::now() < give_up) {
        encode(
            &EmergencyStop {
                version: PROTOCOL_VERSION,
                engaged,
                operator: cli.operator.clone(),
                time_ns: coop_nodes::clock::now_ns(),
            },
            &mut buf,
        );
        publisher
            .put(buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        sent += 1;
        let next = std::time::Instant::now() + Duration::from_millis(10);
        while let Ok(Some(sample)) = states.recv_deadline(next) {
            let bytes = sample.payload().to_bytes();
            if let Ok(s) = coop_protocol::wire::decode_state(&bytes, |a| {
                scenario.arms.get(a as usize).map(|arm| arm.model.dof())
            }) {
                confirmed[s.arm as usize] = s.health.estopped == engaged;
            }
        }
    }
    let missing: Vec<usize> = (0..arms).filter(|&i| !confirmed[i]).collect();
    println!(
        "coop-estop: {} on {key} ({sent} messages); confirmed by {} of {arms} arms",
        if engaged { "engaged" } else { "released" },
        arms - missing.len()
    );
    if !missing.is_empty() {
        session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        anyhow::bail!(
            "arms {missing:?} did not report the stop within {} s",
            cli.timeout
        );
    }
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("coop-estop: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}
