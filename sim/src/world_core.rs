//! The simulated world as a real-time process sees it, without the process: the
//! schedule of its control periods and physics steps, brakes, and what it measures,
//! fed torques and the time (`handle_*`) and polled for sensors, truth and its next
//! wake-up (`poll_*`). `sim world` is the thin Zenoh shell around it.
//!
//! Each period: at its start, brakes (an arm without torques for `brake_after`
//! brakes, as real arms do), every arm's sensors and, every 10 periods, the truth.
//! Then each arm's torque acts from the first physics step after it arrives: the
//! steps before it are integrated with the old torques when it arrives, and the rest
//! once every active arm has answered (or at the period's deadline) — so the
//! physics' CPU time falls after the agents' and the coordinator's race to answer the
//! sensors, not during it.

use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::{GripperCommand, TrafficCounters};

use crate::record::{WorldTruth, world_truth};
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::world::World;
use serde::{Deserialize, Serialize};

/// Control periods between two ground-truth messages.
pub const TRUTH_EVERY: u64 = 10;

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
    /// How the grippers held the object: `spring` (coop's grasp spring, coop's own
    /// world always) or `contact` (the MuJoCo world's fingers).
    #[serde(default = "spring")]
    pub grasp: String,
    /// Per arm, the farthest its tool moved on the object while its fingers held it,
    /// m (a contact grasp's slip; empty where the grasp is a spring, which cannot).
    #[serde(default)]
    pub slip_max_m: Vec<f64>,
    /// Contacts the cell did not mean, by pair of bodies (the MuJoCo world's: any
    /// contact but a pad on the object or the object on a support; coop's world
    /// has none, its bodies pass through each other — the launch's clearance from
    /// the truth measures how close they came).
    #[serde(default)]
    pub collisions: Vec<Collision>,
}

fn spring() -> String {
    "spring".into()
}

/// Two bodies in contact that should not have been, over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// One body's geometry (MuJoCo's name: `arm0_finger_a_pad`, `table`, `object`).
    pub a: String,
    /// The other's.
    pub b: String,
    /// World time of the first contact, s.
    pub first_s: f64,
    /// World time of the last, s.
    pub last_s: f64,
    /// Periods in which they touched (as often as the world read its contacts:
    /// every truth period, 10 ms).
    pub periods: u64,
    /// Largest normal force between them, N.
    pub max_normal_n: f64,
}

/// The simulation diverged (a non-finite object position).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the simulation diverged at {t_s:.3} s")]
pub struct Diverged {
    /// World time, s.
    pub t_s: f64,
}

/// Where the world is in its period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the next period's start.
    Between,
    /// Sensors out; taking torques until every active arm answered or the deadline.
    Collecting,
}

/// The world on a real-time schedule.
pub struct RealTimeWorld {
    world: World,
    sensors: Sensors,
    limits: Vec<Vec<f64>>,
    period_ns: u64,
    step_ns: u64,
    substeps: u64,
    brake_after_ns: u64,
    phase: Phase,
    /// The scheduled start of the current (or next) period, ns (world clock).
    period_start_ns: u64,
    done: u64,
    answered: Vec<bool>,
    expecting: Vec<bool>,
    last_torque_ns: Vec<Option<u64>>,
    start_pos: nalgebra::Vector3<f64>,
    sensors_out: Vec<SimSensors>,
    truth_out: Option<WorldTruth>,
    summary: WorldSummary,
}

impl RealTimeWorld {
    /// The world of `scenario`, every arm braked until its agent sends torques; the
    /// first period starts at 0.
    pub fn new(scenario: &Scenario, brake_after_ns: u64) -> Self {
        let mut world = World::new(scenario);
        let sensors = Sensors::new(
            scenario.sensors.clone(),
            &world,
            scenario.physics_step_ns as f64 * 1e-9,
            scenario.seed,
        );
        let k = scenario.arms.len();
        let limits = (0..k)
            .map(|i| world.arm_dynamics(i).model().effort_limits())
            .collect();
        world.arms.iter_mut().for_each(|a| a.braked = true);
        Self {
            start_pos: world.object.pose.translation.vector,
            world,
            sensors,
            limits,
            period_ns: scenario.control_period_ns,
            step_ns: scenario.physics_step_ns,
            substeps: scenario.control_period_ns / scenario.physics_step_ns,
            brake_after_ns,
            phase: Phase::Between,
            period_start_ns: 0,
            done: 0,
            answered: vec![false; k],
            expecting: vec![false; k],
            last_torque_ns: vec![None; k],
            sensors_out: Vec::with_capacity(k),
            truth_out: None,
            summary: WorldSummary {
                grasp: spring(),
                ..WorldSummary::default()
            },
        }
    }

    /// The next instant the world must be woken: its next period's start, or the
    /// deadline of the period under way.
    pub fn poll_timeout(&self) -> u64 {
        match self.phase {
            Phase::Between => self.period_start_ns,
            Phase::Collecting => {
                self.period_start_ns + self.period_ns - self.step_ns.min(self.period_ns / 4)
            }
        }
    }

    /// The instant of `poll_timeout` has come: a period starts, or ends.
    pub fn handle_timeout(&mut self, now_ns: u64) -> Result<(), Diverged> {
        if now_ns < self.poll_timeout() {
            return Ok(());
        }
        match self.phase {
            Phase::Between => {
                self.begin_period(now_ns);
                Ok(())
            }
            Phase::Collecting => self.finish_period(),
        }
    }

    /// Arm `t.arm`'s torques arrived at `now_ns`; false when refused (unknown arm,
    /// wrong size, not finite). The period ends early once every active arm answered.
    pub fn handle_torque(&mut self, now_ns: u64, t: &SimTorque) -> Result<bool, Diverged> {
        let ok = t
            .validate(|a| self.world.arms.get(a as usize).map(|arm| arm.q.len()))
            .is_ok();
        if !ok {
            self.summary.torques_refused += 1;
            return Ok(false);
        }
        if self.phase == Phase::Collecting {
            // The steps before its arrival ran with the old torques.
            let elapsed = now_ns.saturating_sub(self.period_start_ns);
            let due = (elapsed / self.step_ns + 1).min(self.substeps);
            self.integrate_until(due);
        }
        let i = t.arm as usize;
        if !self.world.arms[i].braked {
            // Torque steps between consecutive torques of a moving arm (a brake's
            // release starts afresh).
            let step = t
                .tau
                .iter()
                .zip(&self.world.arms[i].tau_command)
                .zip(&self.limits[i])
                .map(|((new, old), l)| (new - old).abs() / l)
                .fold(0.0, f64::max);
            self.summary.max_torque_step_ratio = self.summary.max_torque_step_ratio.max(step);
        }
        self.world.set_torque(i, &t.tau);
        match t.gripper {
            GripperCommand::Keep => {}
            g => {
                self.world.set_gripper(i, g == GripperCommand::Close);
            }
        }
        self.last_torque_ns[i] = Some(now_ns);
        self.answered[i] = true;
        let all = (0..self.answered.len()).all(|i| self.answered[i] || !self.expecting[i]);
        if self.phase == Phase::Collecting && all && self.expecting.iter().any(|&e| e) {
            self.finish_period()?;
        }
        Ok(true)
    }

    /// A torque message that did not decode (counted with the refused ones).
    pub fn refuse_undecodable(&mut self) {
        self.summary.torques_refused += 1;
    }

    /// The next arm's sensor message of this period's start.
    pub fn poll_sensors(&mut self) -> Option<SimSensors> {
        self.sensors_out.pop()
    }

    /// The ground truth, every [`TRUTH_EVERY`] periods.
    pub fn poll_truth(&mut self) -> Option<WorldTruth> {
        self.truth_out.take()
    }

    /// What the world saw so far (`traffic` is the shell's to fill).
    pub fn summary(&self) -> &WorldSummary {
        &self.summary
    }

    /// The world itself.
    pub fn world(&self) -> &World {
        &self.world
    }

    fn begin_period(&mut self, now_ns: u64) {
        let late_ns = now_ns - self.period_start_ns;
        if late_ns > self.period_ns {
            self.summary.late_cycles += 1;
            self.summary.longest_stall_s = self.summary.longest_stall_s.max(late_ns as f64 * 1e-9);
        }
        for (i, arm) in self.world.arms.iter_mut().enumerate() {
            let brake = self.last_torque_ns[i]
                .is_none_or(|t| now_ns.saturating_sub(t) > self.brake_after_ns);
            self.summary.brake_events += (brake && !arm.braked) as u64;
            arm.braked = brake;
            let ratio = crate::metrics::torque_ratio(&arm.tau_command, &self.limits[i]);
            self.summary.peak_torque_ratio = self.summary.peak_torque_ratio.max(ratio);
        }
        self.world.refresh();
        self.sensors_out.clear();
        for i in (0..self.world.arms.len()).rev() {
            let r = self.sensors.read(i, &self.world);
            self.sensors_out.push(SimSensors {
                arm: i as u16,
                time_ns: now_ns,
                q: r.q.clone(),
                qd: r.qd.clone(),
                wrench: r.wrench,
                fault: None,
            });
        }
        if self.summary.cycles.is_multiple_of(TRUTH_EVERY) {
            let mut truth = world_truth(now_ns, &self.world);
            for (i, a) in truth.arms.iter_mut().enumerate() {
                a.sensor_zero = Some(self.sensors.zero(i).into());
            }
            self.truth_out = Some(truth);
        }
        self.done = 0;
        self.answered.iter_mut().for_each(|a| *a = false);
        for (e, a) in self.expecting.iter_mut().zip(&self.world.arms) {
            *e = !a.braked;
        }
        self.phase = Phase::Collecting;
    }

    fn integrate_until(&mut self, steps: u64) {
        while self.done < steps {
            self.world.step();
            self.sensors.track(&self.world);
            self.done += 1;
        }
    }

    fn finish_period(&mut self) -> Result<(), Diverged> {
        self.integrate_until(self.substeps);
        let p = self.world.object.pose.translation.vector;
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Diverged {
                t_s: self.period_start_ns as f64 * 1e-9,
            });
        }
        let s = &mut self.summary;
        s.cycles += 1;
        s.object_travel_max_m = s.object_travel_max_m.max((p - self.start_pos).norm());
        s.object_drop_max_m = s.object_drop_max_m.max(self.start_pos.z - p.z);
        for h in &self.world.grasp_wrench {
            s.grasp_force_max_n = s.grasp_force_max_n.max(h.fixed_rows::<3>(0).norm());
        }
        self.period_start_ns += self.period_ns;
        self.phase = Phase::Between;
        Ok(())
    }
}
