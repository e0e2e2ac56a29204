//! The closed loop in simulated time with an ideal network: every control period the
//! agents sample their arms and send states, the coordinator steps and sends
//! commands, the agents apply torques, and the world integrates until the next
//! period. Deterministic: one thread, seeded noise, integer nanosecond time.

use arm_agent::AgentCore;
use coop_protocol::{ArmCommand, ArmState};
use coordinator::CoordinatorCore;

use crate::metrics::{Metrics, Recorder};
use crate::network::Network;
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
    /// The simulated network, when the scenario has one (else the ideal loop).
    pub net: Option<NetLoop>,
    states: Vec<ArmState>,
    period_ns: u64,
    substeps: u64,
    t_ns: u64,
}

/// The networked loop's state: the network and what each side knows.
#[derive(Debug, Clone)]
pub struct NetLoop {
    /// Links, clocks, outages.
    pub network: Network<ArmState, ArmCommand>,
    fresh: Vec<bool>,
    answered: Vec<bool>,
    applied: Vec<bool>,
    last_step_ns: Option<u64>,
    command_wait_ns: u64,
    step_ns: u64,
    inbox_states: Vec<ArmState>,
    inbox_commands: Vec<ArmCommand>,
    /// States the coordinator refused (duplicates, out of order).
    pub states_refused: u64,
    /// Commands the agents refused (duplicates, out of order, expired).
    pub commands_refused: u64,
    /// Agent periods whose command did not arrive within the command wait.
    pub late_cycles: u64,
    /// Coordinator steps taken at the deadline without every arm's fresh state.
    pub deadline_steps: u64,
}

impl NetLoop {
    /// The network of `scenario` for `k` arms, nothing sent yet.
    fn new(scenario: &Scenario, k: usize) -> Self {
        NetLoop {
            network: Network::new(
                &scenario.network,
                k,
                scenario.control_period_ns,
                scenario.seed,
            ),
            fresh: vec![false; k],
            answered: vec![false; k],
            applied: vec![false; k],
            last_step_ns: None,
            command_wait_ns: scenario.command_wait_ns(),
            step_ns: scenario.physics_step_ns,
            inbox_states: Vec::new(),
            inbox_commands: Vec::new(),
            states_refused: 0,
            commands_refused: 0,
            late_cycles: 0,
            deadline_steps: 0,
        }
    }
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
        let k = agents.len();
        let net = (!scenario.network.is_ideal()).then(|| NetLoop::new(scenario, k));
        Ok(Self {
            net,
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

    /// The same run through the networked loop even if the network is ideal (which
    /// must then give the ideal loop's numbers exactly).
    pub fn force_network(&mut self, scenario: &Scenario) {
        self.net = Some(NetLoop::new(scenario, self.agents.len()));
    }

    /// The run's metrics so far, with `wall_time_s` as its wall-clock time.
    pub fn metrics(&self, wall_time_s: f64) -> Metrics {
        let mut m = self.recorder.metrics(self.t_ns as f64 * 1e-9, wall_time_s);
        m.trip = self
            .coordinator
            .trip()
            .map(|(t, r)| format!("{r} at {:.3} s", t as f64 * 1e-9));
        m
    }

    /// One control period.
    pub fn cycle(&mut self, observer: &mut dyn Observer) -> Result<(), RunError> {
        if self.net.is_some() {
            return self.cycle_networked(observer);
        }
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
        self.check_finite(t_ns)?;
        self.t_ns += self.period_ns;
        Ok(())
    }
}

impl ClosedLoop {
    /// One control period through the simulated network, at physics-step resolution:
    /// the agents sample at the period's start and send; states, commands and their
    /// effects happen at the physics step at which they arrive. The coordinator steps
    /// as soon as every arm's state is in (or 1.5 periods after its last step), and an
    /// agent applies τ when the command for its state arrives (or its command wait
    /// ends) — the rules of the Zenoh processes. With an ideal network every arrival
    /// is immediate and this is the ideal loop, operation for operation.
    fn cycle_networked(&mut self, observer: &mut dyn Observer) -> Result<(), RunError> {
        let t0 = self.t_ns;
        let k = self.agents.len();
        let net = self.net.as_mut().expect("networked loop");
        self.world.refresh();
        for (i, agent) in self.agents.iter_mut().enumerate() {
            let r = self.sensors.read(i, &self.world);
            let now_i = net.network.clocks[i].at(t0);
            let state =
                agent
                    .sample(now_i, &r.q, &r.qd, &r.wrench)
                    .map_err(|e| RunError::Sample {
                        t: t0 as f64 * 1e-9,
                        arm: i,
                        reason: e.to_string(),
                    })?;
            self.states[i].clone_from(state);
            let cut = net.network.out(i, t0);
            net.network.up[i].send(t0, state.clone(), cut);
            net.answered[i] = false;
            net.applied[i] = false;
        }
        for n in 0..self.substeps {
            let tk = t0 + n * net.step_ns;
            for i in 0..k {
                net.inbox_states.clear();
                net.network.up[i].deliver(tk, &mut net.inbox_states);
                for s in &net.inbox_states {
                    match self.coordinator.handle_state(tk, s) {
                        Ok(()) => net.fresh[i] = true,
                        Err(_) => net.states_refused += 1,
                    }
                }
            }
            let all_fresh = net.fresh.iter().all(|f| *f);
            let due = net
                .last_step_ns
                .is_none_or(|l| tk >= l + self.period_ns * 3 / 2);
            let mut stepped = false;
            if all_fresh || due {
                match self.coordinator.step(tk).map(|_| ()) {
                    Ok(()) => {
                        net.deadline_steps += (!all_fresh) as u64;
                        let c = &self.coordinator;
                        for (i, c) in c.commands().iter().zip(c.latest_states()).enumerate() {
                            let (c, latest) = c;
                            if latest.is_some() {
                                let cut = net.network.out(i, tk);
                                net.network.down[i].send(tk, c.clone(), cut);
                            }
                        }
                        stepped = true;
                    }
                    Err(coordinator::StepError::Waiting(_)) => {}
                    Err(e) => {
                        return Err(RunError::Coordinator {
                            t: tk as f64 * 1e-9,
                            reason: e.to_string(),
                        });
                    }
                }
                net.last_step_ns = Some(tk);
                net.fresh.iter_mut().for_each(|f| *f = false);
            }
            for (i, agent) in self.agents.iter_mut().enumerate() {
                let now_i = net.network.clocks[i].at(tk);
                net.inbox_commands.clear();
                net.network.down[i].deliver(tk, &mut net.inbox_commands);
                for c in &net.inbox_commands {
                    match agent.handle_command(now_i, c) {
                        Ok(()) => net.answered[i] |= c.state_seq == agent.state().seq,
                        Err(_) => net.commands_refused += 1,
                    }
                }
                if !net.applied[i] && (net.answered[i] || tk >= t0 + net.command_wait_ns) {
                    net.late_cycles += (!net.answered[i]
                        && agent.mode() == coop_protocol::AgentMode::Following)
                        as u64;
                    let tau = agent.torques(now_i);
                    self.world.set_torque(i, tau);
                    net.applied[i] = true;
                }
            }
            if stepped {
                self.recorder
                    .observe(tk as f64 * 1e-9, &self.coordinator, &self.world);
                observer.on_cycle(
                    tk,
                    &self.states,
                    self.coordinator.commands(),
                    &self.coordinator,
                    &self.world,
                );
            }
            self.world.step();
            self.sensors.track(&self.world);
        }
        self.check_finite(t0)?;
        self.t_ns += self.period_ns;
        Ok(())
    }

    fn check_finite(&self, t_ns: u64) -> Result<(), RunError> {
        let finite = self
            .world
            .object
            .pose
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && self
                .world
                .arms
                .iter()
                .all(|a| a.q.iter().all(|v| v.is_finite()));
        if finite {
            Ok(())
        } else {
            Err(RunError::Diverged {
                t: t_ns as f64 * 1e-9,
            })
        }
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
    let metrics = cl.metrics(started.elapsed().as_secs_f64());
    Ok((cl, metrics))
}
