//! `sim world --scenario FILE`: the simulated world as a process. It steps the physics
//! against the wall clock, publishes each arm's sensors every control period and takes
//! its torques over Zenoh; an arm that receives no torque for `brake_after` brakes, as
//! real arms do. It publishes its ground truth every 10 periods (for `sim launch` and
//! tests), applies injected faults to its own traffic (sensors out, torques in), and
//! cuts an arm off during a scheduled outage.

use std::time::{Duration, Instant};

use coop_link::{Faults, ZenohArgs};
use coop_protocol::TrafficCounters;
use coop_protocol::keys::CellKeys;
use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, encode};
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use crate::record::world_truth;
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
    /// Injected faults and outages.
    pub faults: coop_link::FaultArgs,
}

/// What the world saw, for the caller's report (`--summary`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct WorldSummary {
    /// Control periods stepped.
    pub cycles: u64,
    /// Periods whose physics could not keep up with the wall clock.
    pub late_cycles: u64,
    /// Longest the world fell behind its schedule, s: the worst stall the machine
    /// dealt the cell (an agent stalled for validity + hold time, 8 ms by default,
    /// goes to safe mode).
    #[serde(default)]
    pub longest_stall_s: f64,
    /// Largest distance of the object from its start, m.
    pub object_travel_max_m: f64,
    /// Lowest the object's centre went below its start, m (positive: it dropped).
    pub object_drop_max_m: f64,
    /// Largest grasp-spring force on any end-effector, N.
    pub grasp_force_max_n: f64,
    /// Times an arm's brakes engaged.
    pub brake_events: u64,
    /// max |τ commanded| / limit over arms, joints and the run.
    pub peak_torque_ratio: f64,
    /// Largest change between consecutive torques applied to an unbraked arm, as a
    /// fraction of the joint's limit (max over joints, arms and the run).
    #[serde(default)]
    pub max_torque_step_ratio: f64,
    /// Torque messages refused (undecodable, unknown arm, wrong size, not finite).
    pub torques_refused: u64,
    /// Injected drops and outages.
    pub traffic: TrafficCounters,
}

/// Runs the world until `duration` elapses or a stop is asked for.
pub fn run_world(scenario: &Scenario, options: &WorldOptions) -> anyhow::Result<WorldSummary> {
    let mut world = World::new(scenario);
    let mut sensors = Sensors::new(
        scenario.sensors.clone(),
        &world,
        scenario.physics_step_ns as f64 * 1e-9,
        scenario.seed,
    );
    let k = scenario.arms.len();
    let limits: Vec<Vec<f64>> = (0..k)
        .map(|i| world.arm_dynamics(i).model().effort_limits())
        .collect();
    let mut faults = Faults::new(options.faults.clone())?;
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
    let truth_key = options.keys.sim_truth();
    let truth_pub = session
        .declare_publisher(&truth_key)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let period = Duration::from_nanos(scenario.control_period_ns);
    let step = Duration::from_nanos(scenario.physics_step_ns);
    let substeps = (scenario.control_period_ns / scenario.physics_step_ns) as u32;
    let start = Instant::now();
    let start_pos = world.object.pose.translation.vector;
    let mut last_torque: Vec<Option<Instant>> = vec![None; k];
    let mut pending = coop_nodes::Delayed::default();
    let mut summary = WorldSummary::default();
    let mut buf = Vec::new();
    let mut period_start = start;
    // Brakes hold every arm until its agent sends torques.
    world.arms.iter_mut().for_each(|a| a.braked = true);
    while start.elapsed().as_secs_f64() < options.duration && !coop_nodes::shutdown::requested() {
        let now = Instant::now();
        if now < period_start {
            std::thread::sleep(period_start - now);
        } else if now - period_start > period {
            summary.late_cycles += 1;
            summary.longest_stall_s = summary
                .longest_stall_s
                .max((now - period_start).as_secs_f64());
        }
        let t0 = period_start;
        period_start += period;
        publish_period(
            &mut world,
            &mut sensors,
            &mut faults,
            &mut summary,
            PeriodIo {
                start,
                last_torque: &last_torque,
                brake_after: options.brake_after,
                limits: &limits,
                publishers: &publishers,
                truth: &truth_pub,
                buf: &mut buf,
            },
        )?;
        // The period's physics: each arm's torque acts from the first physics step
        // after it arrives (as on hardware). Steps are integrated when a torque
        // arrives (those before it, with the old torques) and, once every active arm
        // has answered, all at once — so the physics' CPU time falls after the
        // agents' and the coordinator's race to answer the sensors, not during it.
        let mut done = 0u32;
        let mut answered = vec![false; k];
        let expecting: Vec<bool> = world.arms.iter().map(|a| !a.braked).collect();
        let deadline = t0 + period - step.min(period / 4);
        loop {
            let mut arrived = Vec::new();
            while let Ok(Some(sample)) = torques.try_recv() {
                if let Some(delay) = faults.pass_in() {
                    pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
                }
            }
            while let Some(bytes) = pending.pop_due(Instant::now()) {
                arrived.push(bytes);
            }
            if !arrived.is_empty() {
                let elapsed = Instant::now().saturating_duration_since(t0);
                let due = ((elapsed.as_nanos() / step.as_nanos()) as u32 + 1).min(substeps);
                while done < due {
                    world.step();
                    sensors.track(&world);
                    done += 1;
                }
            }
            for bytes in arrived {
                let Ok(t) = decode_any::<SimTorque>(&bytes) else {
                    summary.torques_refused += 1;
                    continue;
                };
                let i = t.arm as usize;
                if faults.blacked_out(t.arm, start.elapsed()) {
                    continue;
                }
                if t.validate(|a| world.arms.get(a as usize).map(|arm| arm.q.len()))
                    .is_ok()
                {
                    if !world.arms[i].braked {
                        // Torque steps between consecutive torques of a moving arm
                        // (a brake's release starts afresh).
                        let step = t
                            .tau
                            .iter()
                            .zip(&world.arms[i].tau_command)
                            .zip(&limits[i])
                            .map(|((new, old), l)| (new - old).abs() / l)
                            .fold(0.0, f64::max);
                        summary.max_torque_step_ratio = summary.max_torque_step_ratio.max(step);
                    }
                    world.set_torque(i, &t.tau);
                    last_torque[i] = Some(Instant::now());
                    answered[i] = true;
                } else {
                    summary.torques_refused += 1;
                }
            }
            let all = (0..k).all(|i| answered[i] || !expecting[i]);
            if (all && expecting.iter().any(|&e| e)) || Instant::now() >= deadline {
                break;
            }
            let wake = pending.next_due().map_or(deadline, |t| t.min(deadline));
            if let Ok(Some(sample)) = torques.recv_deadline(wake) {
                if let Some(delay) = faults.pass_in() {
                    pending.push(Instant::now() + delay, sample.payload().to_bytes().to_vec());
                }
            }
        }
        while done < substeps {
            world.step();
            sensors.track(&world);
            done += 1;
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
    summary.traffic = TrafficCounters {
        refused: summary.torques_refused,
        dropped_in: faults.counts.dropped_in,
        dropped_out: faults.counts.dropped_out,
        blacked_out: faults.counts.blacked_out,
    };
    session.close().wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(summary)
}

/// What a period's start needs besides the world.
struct PeriodIo<'a, 'b> {
    start: Instant,
    last_torque: &'a [Option<Instant>],
    brake_after: Duration,
    limits: &'a [Vec<f64>],
    publishers: &'a [zenoh::pubsub::Publisher<'b>],
    truth: &'a zenoh::pubsub::Publisher<'b>,
    buf: &'a mut Vec<u8>,
}

/// At the start of a control period: brakes, torque peaks, every arm's sensors, and
/// the truth every 10 periods.
fn publish_period(
    world: &mut World,
    sensors: &mut Sensors,
    faults: &mut Faults,
    summary: &mut WorldSummary,
    io: PeriodIo<'_, '_>,
) -> anyhow::Result<()> {
    for (i, arm) in world.arms.iter_mut().enumerate() {
        let brake = io.last_torque[i].is_none_or(|t| t.elapsed() > io.brake_after);
        summary.brake_events += (brake && !arm.braked) as u64;
        arm.braked = brake;
        let ratio = arm
            .tau_command
            .iter()
            .zip(&io.limits[i])
            .map(|(t, l)| t.abs() / l)
            .fold(0.0, f64::max);
        summary.peak_torque_ratio = summary.peak_torque_ratio.max(ratio);
    }
    world.refresh();
    let time_ns = io.start.elapsed().as_nanos() as u64;
    for (i, p) in io.publishers.iter().enumerate() {
        let r = sensors.read(i, world);
        if faults.blacked_out(i as u16, io.start.elapsed()) || !faults.pass_out() {
            continue;
        }
        encode(
            &SimSensors {
                arm: i as u16,
                time_ns,
                q: r.q.clone(),
                qd: r.qd.clone(),
                wrench: r.wrench,
            },
            io.buf,
        );
        p.put(io.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    if summary.cycles % 10 == 0 {
        encode(&world_truth(time_ns, world), io.buf);
        io.truth
            .put(io.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    Ok(())
}
