//! `sim world --scenario FILE`: the simulated world as a process. It steps the physics
//! against the wall clock, publishes each arm's sensors every control period and takes
//! its torques over Zenoh; an arm that receives no torque for `brake_after` brakes.

use std::time::{Duration, Instant};

use coop_link::ZenohArgs;
use coop_protocol::keys::CellKeys;
use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, encode};
use zenoh::Wait;

use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::world::World;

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
}

/// What the world saw, for the caller's report.
#[derive(Debug, Clone, Default)]
pub struct WorldSummary {
    /// Control periods stepped.
    pub cycles: u64,
    /// Periods whose physics could not keep up with the wall clock.
    pub late_cycles: u64,
    /// Largest distance of the object from its start, m.
    pub object_travel_max_m: f64,
    /// Lowest the object's centre went below its start, m (positive: it dropped).
    pub object_drop_max_m: f64,
    /// Largest grasp-spring force on any end-effector, N.
    pub grasp_force_max_n: f64,
    /// Times an arm's brakes engaged.
    pub brake_events: u64,
}

/// Runs the world until `duration` elapses.
pub fn run_world(scenario: &Scenario, options: &WorldOptions) -> anyhow::Result<WorldSummary> {
    let mut world = World::new(scenario);
    let mut sensors = Sensors::new(
        scenario.sensors.clone(),
        &world,
        scenario.physics_step_ns as f64 * 1e-9,
        scenario.seed,
    );
    let k = scenario.arms.len();
    let session = options.zenoh.open()?;
    let torques = session
        .declare_subscriber(options.keys.all_sim_torques())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let sensor_keys: Vec<String> = (0..k as u16).map(|i| options.keys.sim_sensors(i)).collect();
    let publishers = sensor_keys
        .iter()
        .map(|key| coop_link::control_publisher(&session, key))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let period = Duration::from_nanos(scenario.control_period_ns);
    let substeps = scenario.control_period_ns / scenario.physics_step_ns;
    let start = Instant::now();
    let start_pos = world.object.pose.translation.vector;
    let mut last_torque: Vec<Option<Instant>> = vec![None; k];
    let mut summary = WorldSummary::default();
    let mut buf = Vec::new();
    let mut next = start;
    // Brakes hold every arm until its agent sends torques.
    world.arms.iter_mut().for_each(|a| a.braked = true);
    while start.elapsed().as_secs_f64() < options.duration {
        let now = Instant::now();
        if now < next {
            std::thread::sleep(next - now);
        } else if now - next > period {
            summary.late_cycles += 1;
        }
        next += period;
        while let Ok(Some(sample)) = torques.try_recv() {
            let Ok(t) = decode_any::<SimTorque>(&sample.payload().to_bytes()) else {
                continue;
            };
            let i = t.arm as usize;
            if i < k && t.tau.len() == world.arms[i].q.len() && t.tau.iter().all(|x| x.is_finite())
            {
                world.set_torque(i, &t.tau);
                last_torque[i] = Some(Instant::now());
            }
        }
        for (i, arm) in world.arms.iter_mut().enumerate() {
            let brake = last_torque[i].is_none_or(|t| t.elapsed() > options.brake_after);
            summary.brake_events += (brake && !arm.braked) as u64;
            arm.braked = brake;
        }
        world.refresh();
        let time_ns = start.elapsed().as_nanos() as u64;
        for (i, p) in publishers.iter().enumerate() {
            let r = sensors.read(i, &world);
            encode(
                &SimSensors {
                    arm: i as u16,
                    time_ns,
                    q: r.q.clone(),
                    qd: r.qd.clone(),
                    wrench: r.wrench,
                },
                &mut buf,
            );
            p.put(buf.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        for _ in 0..substeps {
            world.step();
            sensors.track(&world);
        }
        let p = world.object.pose.translation.vector;
        anyhow::ensure!(p.iter().all(|v| v.is_finite()), "the simulation diverged");
        summary.cycles += 1;
        if options.verbose && summary.cycles % 1000 == 0 {
            let braked: Vec<bool> = world.arms.iter().map(|a| a.braked).collect();
            eprintln!(
                "world: t {:.1} s object at [{:.4}, {:.4}, {:.4}] m, braked {braked:?}",
                start.elapsed().as_secs_f64(),
                p.x,
                p.y,
                p.z
            );
        }
        summary.object_travel_max_m = summary.object_travel_max_m.max((p - start_pos).norm());
        summary.object_drop_max_m = summary.object_drop_max_m.max(start_pos.z - p.z);
        for h in &world.grasp_wrench {
            summary.grasp_force_max_n = summary.grasp_force_max_n.max(h.fixed_rows::<3>(0).norm());
        }
    }
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}
