//! `sim world --scenario FILE`: the simulated world as a process — a thin Zenoh shell
//! around [`RealTimeWorld`] (the schedule, brakes and measurements). It publishes each
//! arm's sensors every control period and takes its torques over Zenoh, publishes its
//! ground truth every 10 periods (for `sim launch` and tests), and applies injected
//! faults to its own traffic (sensors out, torques in, outages).

use std::time::{Duration, Instant};

use coop_link::{Exposure, Faults, FaultyInbox, FaultyOutbox, ZenohArgs};
use coop_protocol::TrafficCounters;
use coop_protocol::keys::CellKeys;
use coop_protocol::sim_io::SimTorque;
use coop_protocol::wire::{decode_any, encode};

use zenoh::Wait;

use crate::scenario::Scenario;
use crate::world_core::RealTimeWorld;
pub use crate::world_core::WorldSummary;

/// Options of `sim world`.
#[derive(Debug, Clone)]
pub struct WorldOptions {
    /// Key prefix and cell.
    pub keys: CellKeys,
    /// How the process joins Zenoh.
    pub zenoh: ZenohArgs,
    /// Seconds to run (wall clock).
    pub duration: f64,
    /// An arm without torques for this long brakes.
    pub brake_after: Duration,
    /// Print the object's position every second.
    pub verbose: bool,
    /// Injected faults and outages.
    pub faults: coop_link::FaultArgs,
}

/// Torques to the world are its control traffic (from each arm's agent).
fn exposure(m: &(u16, Vec<u8>)) -> Exposure {
    Exposure::Control { arm: m.0 }
}

/// Runs the world until `duration` elapses or a stop is asked for: waits for torques
/// until the world's next instant, feeds it, publishes its sensors and truth.
pub fn run_world(scenario: &Scenario, options: &WorldOptions) -> anyhow::Result<WorldSummary> {
    refuse_simulated_robot_sides(scenario)?;
    let brake_after_ns = options.brake_after.as_nanos() as u64;
    let mut world = RealTimeWorld::new(scenario, brake_after_ns);
    let k = scenario.arms.len();
    let faults = Faults::new(options.faults.clone())?;
    let session = options.zenoh.open()?;
    let start = Instant::now();
    let mut inbox = FaultyInbox::new(faults.stream(1), start, exposure);
    let tx = inbox.sender();
    let keys = options.keys.clone();
    let _torques = session
        .declare_subscriber(options.keys.all_sim_torques())
        .callback(move |s| {
            let arm = keys.arm_of(s.key_expr().as_str()).unwrap_or(u16::MAX);
            let _ = tx.send((arm, s.payload().to_bytes().to_vec()));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let sensor_keys: Vec<String> = (0..k as u16).map(|i| options.keys.sim_sensors(i)).collect();
    let publishers = sensor_keys
        .iter()
        .map(|key| coop_link::control_publisher(&session, key))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let truth_key = options.keys.sim_truth();
    let truth_pub = session
        .declare_publisher(&truth_key)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut outbox = FaultyOutbox::new(faults.stream(2), start);
    let mut buf = Vec::new();
    let now_ns = || start.elapsed().as_nanos() as u64;
    while start.elapsed().as_secs_f64() < options.duration && !coop_nodes::shutdown::requested() {
        let wake = start + Duration::from_nanos(world.poll_timeout());
        match inbox.recv_until(wake) {
            Some((_, bytes)) => match decode_any::<SimTorque>(&bytes) {
                Ok(t) => drop(world.handle_torque(now_ns(), &t)?),
                Err(_) => world.refuse_undecodable(),
            },
            None => world.handle_timeout(now_ns())?,
        }
        while let Some(s) = world.poll_sensors() {
            encode(&s, &mut buf);
            outbox.put(&publishers[s.arm as usize], s.arm, &buf)?;
        }
        if let Some(t) = world.poll_truth() {
            encode(&t, &mut buf);
            truth_pub
                .put(buf.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            if options.verbose && world.summary().cycles.is_multiple_of(1000) {
                let p = t.object_pose.position;
                eprintln!(
                    "world: t {:.1} s object at [{:.4}, {:.4}, {:.4}] m",
                    start.elapsed().as_secs_f64(),
                    p[0],
                    p[1],
                    p[2]
                );
            }
        }
    }
    let mut summary = world.summary().clone();
    let (i, o) = (inbox.counts(), outbox.counts());
    summary.traffic = TrafficCounters {
        refused: summary.torques_refused,
        dropped_in: i.dropped_in,
        dropped_out: o.dropped_out,
        blacked_out: i.blacked_out + o.blacked_out,
    };
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}

/// The robot sides `sim run` simulates behind its drivers (`sim_arm.rs`) are not
/// simulated by this world: refused with the reason rather than silently ignored.
pub fn refuse_simulated_robot_sides(scenario: &Scenario) -> anyhow::Result<()> {
    let p = &scenario.plant;
    for (set, field) in [
        (p.gravity_by_robot, "plant.gravity_by_robot"),
        (!p.robot_faults.is_empty(), "plant.robot_faults"),
    ] {
        anyhow::ensure!(
            !set,
            "{}: {field}: simulated by `sim run` only; `sim world` (and `sim launch`) \
             drive the agents over Zenoh, whose driver neither sends τ − g(q) nor \
             injects robot faults",
            scenario.file.display()
        );
    }
    Ok(())
}
