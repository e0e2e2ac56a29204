//! `coop-ros --scenario FILE`: a running cell seen and commanded from ROS 2 over
//! rmw_zenoh (`docs/ros2.md`): joint states, `/tf`, wrenches, diagnostics and robot
//! descriptions out; goal poses and cancels in.

use std::time::Duration;

use clap::Parser;
use coop_link::{CellArgs, ZenohArgs};
use coop_ros::bridge::{BridgeOptions, run};
use coop_ros::graph::{Node, ros_token};
use coop_ros::types::HashConvention;
use coop_scene::CellGeometry;
use zenoh::Wait;

/// coop's ROS 2 bridge (rmw_zenoh's keys and encoding).
#[derive(Parser)]
#[command(version)]
struct Args {
    /// The cell (its scenario: its arms, for joint names and robot descriptions).
    #[command(flatten)]
    cell: CellArgs,
    /// ROS domain id (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u32>,
    /// The node's namespace (default: `/` and the cell's name made a ROS name).
    #[arg(long)]
    namespace: Option<String>,
    /// Speak ROS 2 Humble's convention (no type hashes: `TypeHashNotSupported`)
    /// instead of Jazzy's REP-2016 hashes.
    #[arg(long)]
    humble: bool,
    /// Publications per second (at most 100; the status comes at 100 Hz).
    #[arg(long, default_value_t = 25.0)]
    rate: f64,
    /// Zenoh endpoints of the ROS side (e.g. `tcp/127.0.0.1:7447`, the ROS 2 router);
    /// none: one session for the cell and ROS.
    #[arg(long = "ros-connect")]
    ros_connect: Vec<String>,
    /// Zenoh endpoints the ROS side listens on, for ROS nodes to connect to (e.g.
    /// `tcp/0.0.0.0:7448`); with `--ros-connect` or alone, a session of its own.
    #[arg(long = "ros-listen")]
    ros_listen: Vec<String>,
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
    let domain = domain_of(args.domain)?;
    let separate = !(args.ros_connect.is_empty() && args.ros_listen.is_empty());
    let (cell_session, ros_session) = sessions(&args, separate)?;
    let namespace = args
        .namespace
        .clone()
        .unwrap_or_else(|| format!("/{}", ros_token(&cell)));
    let node = Node {
        domain,
        zid: ros_session.zid().to_string(),
        id: 0,
        namespace,
        name: "coop_bridge".into(),
        hashes: if args.humble {
            HashConvention::Humble
        } else {
            HashConvention::Rihs01
        },
    };
    println!(
        "coop-ros: cell {cell} as node {}/{} on ROS domain {domain} ({})",
        node.namespace,
        node.name,
        if args.humble {
            "Humble"
        } else {
            "Jazzy, RIHS01"
        }
    );
    let summary = run(
        &geometry,
        &cell_session,
        ros_session.clone(),
        &BridgeOptions {
            keys,
            node,
            rate_hz: args.rate,
            duration: args.duration.map(Duration::from_secs_f64),
        },
        coop_link::shutdown::requested,
    )?;
    println!("coop-ros: {}", serde_json::to_string(&summary)?);
    if separate {
        ros_session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    cell_session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}

/// The ROS domain: `--domain`, else `ROS_DOMAIN_ID`, else 0; at most 232.
fn domain_of(given: Option<u32>) -> anyhow::Result<u32> {
    let domain = match given {
        Some(d) => d,
        None => match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) => v
                .parse()
                .map_err(|_| anyhow::anyhow!("ROS_DOMAIN_ID={v:?} is not a domain id (0–232)"))?,
            Err(_) => 0,
        },
    };
    if domain > 232 {
        anyhow::bail!("--domain {domain}: ROS 2 domain ids are 0–232");
    }
    Ok(domain)
}

/// The cell's session and the ROS side's: one (with timestamps), or a second one of
/// its own when the ROS side connects or listens elsewhere (`separate`).
fn sessions(args: &Args, separate: bool) -> anyhow::Result<(zenoh::Session, zenoh::Session)> {
    let cell_session = if separate {
        args.zenoh.open()?
    } else {
        open_timestamped(&args.zenoh)?
    };
    let ros_session = if separate {
        open_timestamped(&ZenohArgs {
            connect: args.ros_connect.clone(),
            listen: args.ros_listen.clone(),
            mode: Some("peer".into()),
            ..Default::default()
        })?
    } else {
        cell_session.clone()
    };
    Ok((cell_session, ros_session))
}

/// A session whose samples carry timestamps, as rmw_zenoh's sessions do: its
/// transient-local publishers (Zenoh's advanced publisher with a cache) need them.
fn open_timestamped(args: &ZenohArgs) -> anyhow::Result<zenoh::Session> {
    let mut config = args.config()?;
    config
        .insert_json5("timestamping/enabled", "true")
        .map_err(|e| anyhow::anyhow!("enabling timestamps: {e}"))?;
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening the ROS side's Zenoh session: {e}"))
}
