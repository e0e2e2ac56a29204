//! `coop-view --scenario FILE`: the live 3D view of a running cell, for the Foxglove
//! app (open a connection to `ws://HOST:PORT`, default `ws://127.0.0.1:8765`).

use std::time::Duration;

use clap::Parser;
use coop_link::{CellArgs, ZenohArgs};
use coop_scene::CellGeometry;
use zenoh::Wait;

/// coop's live 3D view (Foxglove WebSocket server).
#[derive(Parser)]
#[command(version)]
struct Args {
    /// The cell (its scenario: its arms, object, grasps and tables are drawn).
    #[command(flatten)]
    cell: CellArgs,
    /// Address the WebSocket server binds (0.0.0.0 to be seen from other hosts).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Its port (0: any free one, printed).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Frames per second sent to the app.
    #[arg(long, default_value_t = 30.0)]
    rate: f64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    coop_link::shutdown::install();
    let scenario = coop_scenario::Scenario::load(&args.cell.scenario)?;
    let cell = args
        .cell
        .cell
        .clone()
        .unwrap_or_else(|| scenario.name.clone());
    let keys = args.cell.keys(&scenario.name)?;
    let geometry = CellGeometry::from_scenario(&scenario);
    let server = coop_view::ViewServer::start(&geometry, &args.host, args.port)?;
    println!(
        "coop-view: cell {cell} on ws://{}:{} (Foxglove: Open connection → Foxglove WebSocket)",
        args.host,
        server.port()
    );
    let session = args.zenoh.open()?;
    let stats = coop_view::run(
        &session,
        &keys,
        geometry,
        &server,
        args.rate,
        args.duration.map(Duration::from_secs_f64),
        coop_link::shutdown::requested,
    )?;
    println!(
        "coop-view: {} frames from {} statuses ({} undecodable)",
        stats.frames, stats.statuses, stats.undecodable
    );
    server.stop();
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
