//! The closed loop in simulated time with an ideal network: every control period the
//! agents sample their arms and send states, the coordinator steps and sends
//! commands, the agents apply torques, and the world integrates until the next
//! period. Deterministic: one thread, seeded noise, integer nanosecond time.

use arm_agent::AgentCore;
use coop_protocol::{ArmCommand, ArmState};
use coordinator::CoordinatorCore;

use crate::metrics::{Metrics, Recorder};
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::world::World;

/// Something in the loop failed; the run stops (a real cell would hold).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Set-up failed.
    #[error("set-up: {0}")]
    Setup(String),
    /// An agent refused its sensor sample.
    #[error("t = {t:.3} s, arm {arm}: sample refused: {reason}")]
    Sample {
        /// Time, s.
        t: f64,
        /// Arm.
        arm: usize,
        /// Why.
        reason: String,
    },
    /// The coordinator refused a state or could not step.
    #[error("t = {t:.3} s: coordinator: {reason}")]
    Coordinator {
        /// Time, s.
        t: f64,
        /// Why.
        reason: String,
    },
    /// An agent refused a command.
    #[error("t = {t:.3} s, arm {arm}: command refused: {reason}")]
    Command {
        /// Time, s.
        t: f64,
        /// Arm.
        arm: usize,
        /// Why.
        reason: String,
    },
    /// The simulation diverged (non-finite state).
    #[error("t = {t:.3} s: the simulation diverged (unstable loop)")]
    Diverged {
        /// Time, s.
        t: f64,
    },
}

/// Something that watches every cycle (the MCAP writer, progress display).
pub trait Observer {
    /// Called after the commands of the cycle at `t_ns` were applied, before the world
    /// steps.
    fn on_cycle(
        &mut self,
        t_ns: u64,
        states: &[ArmState],
        commands: &[ArmCommand],
        coordinator: &CoordinatorCore,
        world: &World,
    );
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn on_cycle(
        &mut self,
        _: u64,
        _: &[ArmState],
        _: &[ArmCommand],
        _: &CoordinatorCore,
        _: &World,
    ) {
    }
}

/// The cores and the world of one run.
pub struct ClosedLoop {
    /// The world.
    pub world: World,
    /// The sensors.
    pub sensors: Sensors,
    /// One agent core per arm.
    pub agents: Vec<AgentCore>,
    /// The coordinator core.
    pub coordinator: CoordinatorCore,
    /// Metrics and trace.
    pub recorder: Recorder,
    states: Vec<ArmState>,
    period_ns: u64,
    substeps: u64,
    t_ns: u64,
}

impl ClosedLoop {
    /// Builds the world and the cores of `scenario`.
    pub fn new(scenario: &Scenario) -> Result<Self, RunError> {
        let world = World::new(scenario);
        let sensors = Sensors::new(
            scenario.sensors.clone(),
            &world,
            scenario.physics_step_ns as f64 * 1e-9,
            scenario.seed,
        );
        let agents = (0..scenario.arms.len())
            .map(|i| {
                AgentCore::new(scenario.arms[i].model.clone(), scenario.agent_config(i))
                    .map_err(|e| RunError::Setup(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let coordinator = CoordinatorCore::new(
            scenario.coordinator_config(),
            scenario.trajectory.clone(),
            scenario.internal.clone(),
        )
        .map_err(|e| RunError::Setup(e.to_string()))?;
        let states = agents.iter().map(|a| a.state().clone()).collect();
        Ok(Self {
            world,
            sensors,
            agents,
            coordinator,
            recorder: Recorder::new(scenario.settle_time),
            states,
            period_ns: scenario.control_period_ns,
            substeps: scenario.control_period_ns / scenario.physics_step_ns,
            t_ns: 0,
        })
    }

    /// Simulated time, ns.
    pub fn time_ns(&self) -> u64 {
        self.t_ns
    }

    /// One control period.
    pub fn cycle(&mut self, observer: &mut dyn Observer) -> Result<(), RunError> {
        let t_ns = self.t_ns;
        let t = t_ns as f64 * 1e-9;
        self.world.refresh();
        for (i, agent) in self.agents.iter_mut().enumerate() {
            let r = self.sensors.read(i, &self.world);
            let state =
                agent
                    .sample(t_ns, &r.q, &r.qd, &r.wrench)
                    .map_err(|e| RunError::Sample {
                        t,
                        arm: i,
                        reason: e.to_string(),
                    })?;
            self.coordinator
                .handle_state(t_ns, state)
                .map_err(|e| RunError::Coordinator {
                    t,
                    reason: e.to_string(),
                })?;
            self.states[i].clone_from(state);
        }
        let commands = self
            .coordinator
            .step(t_ns)
            .map_err(|e| RunError::Coordinator {
                t,
                reason: e.to_string(),
            })?;
        for (i, agent) in self.agents.iter_mut().enumerate() {
            agent
                .handle_command(t_ns, &commands[i])
                .map_err(|e| RunError::Command {
                    t,
                    arm: i,
                    reason: e.to_string(),
                })?;
            let tau = agent.torques(t_ns);
            self.world.set_torque(i, tau);
        }
        self.recorder.observe(t, &self.coordinator, &self.world);
        observer.on_cycle(
            t_ns,
            &self.states,
            self.coordinator.commands(),
            &self.coordinator,
            &self.world,
        );
        for _ in 0..self.substeps {
            self.world.step();
            self.sensors.track(&self.world);
        }
        if !self
            .world
            .object
            .pose
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            || self
                .world
                .arms
                .iter()
                .any(|a| a.q.iter().any(|v| !v.is_finite()))
        {
            return Err(RunError::Diverged { t });
        }
        self.t_ns += self.period_ns;
        Ok(())
    }
}

/// Runs `scenario` to its end; returns the metrics (wall time measured here).
pub fn run(
    scenario: &Scenario,
    observer: &mut dyn Observer,
) -> Result<(ClosedLoop, Metrics), RunError> {
    let started = std::time::Instant::now();
    let mut cl = ClosedLoop::new(scenario)?;
    for _ in 0..scenario.cycles() {
        cl.cycle(observer)?;
    }
    let metrics = cl
        .recorder
        .metrics(cl.t_ns as f64 * 1e-9, started.elapsed().as_secs_f64());
    Ok((cl, metrics))
}
