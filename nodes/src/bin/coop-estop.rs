//! `coop-estop --scenario FILE [--release] [zenoh options]`: the cell's emergency stop.
//! Publishes an engaged (or, with `--release`, released) [`EmergencyStop`] on
//! `<prefix>/<cell>/estop` five times over 50 ms, so one lost packet does not matter;
//! every agent goes to its local safe mode at once and stays there until released.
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
    // Let the session's routes to the agents settle before the first message.
    std::thread::sleep(Duration::from_millis(200));
    let mut buf = Vec::new();
    for _ in 0..5 {
        encode(
            &EmergencyStop {
                version: PROTOCOL_VERSION,
                engaged: !cli.release,
                operator: cli.operator.clone(),
                time_ns: coop_nodes::clock::now_ns(),
            },
            &mut buf,
        );
        publisher
            .put(buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "coop-estop: {} on {key}",
        if cli.release { "released" } else { "engaged" }
    );
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    coop_nodes::exit_with("coop-estop", run(Cli::parse()))
}
