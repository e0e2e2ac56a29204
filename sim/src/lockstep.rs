//! A cell's cores in simulated time without a world: K agents and a coordinator,
//! joined by a fixed one-way delay, each driven by its shell's rule (the inputs of an
//! instant, then its timer when due, then its outputs), time advancing to the
//! earliest wake-up of any of them — the model is quinn-proto's test `Pair::step`.
//! The arms are wherever the caller's samples say. The fuzzer, the allocation test,
//! the cycle benches and the coordinator's tests drive their cells with it; `sim
//! run` (`closed_loop.rs`) is the same with a world and a network.

use arm_agent::{AgentCore, AgentInput};
use coop_protocol::{ArmCommand, ArmState};
use coop_scenario::Scenario;
use coordinator::{CoordinatorCore, CoordinatorInput, Event};

/// How messages cross between the cores: by default copied as they are; a test may
/// put them through the wire's encoding.
pub trait Wire {
    /// `state` as the coordinator receives it, written into `into`.
    fn state(&mut self, state: &ArmState, into: &mut ArmState) {
        into.assign(state);
    }
    /// `command` as an agent receives it.
    fn command(&mut self, command: &ArmCommand) -> ArmCommand {
        *command
    }
}

/// Messages copied as they are.
pub struct InMemory;
impl Wire for InMemory {}

/// One arm's sample: joint positions and velocities (empty: none measured) and the
/// wrist wrench in the end-effector frame.
pub struct Sample<'a> {
    /// Joint positions, rad.
    pub q: &'a [f64],
    /// Joint velocities, rad/s.
    pub qd: &'a [f64],
    /// Wrist wrench.
    pub wrench: [f64; 6],
}

/// The cores of one cell, stepped together.
pub struct Lockstep {
    /// One agent core per arm.
    pub agents: Vec<AgentCore>,
    /// The coordinator core.
    pub coordinator: CoordinatorCore,
    /// Each message's way from one core to the other, ns.
    pub one_way_ns: u64,
    /// Per arm, the state in flight (the input it arrives as: no allocation).
    states: Vec<CoordinatorInput>,
    /// When each arm's state arrives (None: none in flight).
    state_at: Vec<Option<u64>>,
    /// Commands in flight, with their arrival.
    commands: Vec<(u64, ArmCommand)>,
    /// Per arm, the torques applied.
    torques: Vec<u64>,
}

impl Lockstep {
    /// `agents` and `coordinator`, messages taking `one_way_ns`.
    pub fn new(agents: Vec<AgentCore>, coordinator: CoordinatorCore, one_way_ns: u64) -> Self {
        let k = agents.len();
        Self {
            states: agents
                .iter()
                .enumerate()
                .map(|(i, a)| CoordinatorInput::State {
                    on: i as u16,
                    state: a.state().clone(),
                })
                .collect(),
            state_at: vec![None; k],
            commands: Vec::with_capacity(4 * k),
            torques: vec![0; k],
            agents,
            coordinator,
            one_way_ns,
        }
    }

    /// The cores of `scenario`'s cell.
    pub fn of(scenario: &Scenario, one_way_ns: u64) -> anyhow::Result<Self> {
        let agents = (0..scenario.arms.len())
            .map(|i| AgentCore::new(scenario.arms[i].model.clone(), scenario.agent_config(i)))
            .collect::<Result<Vec<_>, _>>()?;
        let coordinator = CoordinatorCore::new(
            scenario.coordinator_config(),
            scenario.trajectory.clone(),
            scenario.internal.clone(),
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Self::new(agents, coordinator, one_way_ns))
    }

    /// One control period from `now` to `now + period_ns`: every agent takes its
    /// sample (`sample(i)`) at `now` and sends its state; then every arrival and
    /// every core's timer within the period, each at its instant, earliest first.
    /// A refused sample is an error (naming the arm).
    pub fn cycle<'s>(
        &mut self,
        now: u64,
        period_ns: u64,
        mut sample: impl FnMut(usize) -> Sample<'s>,
        wire: &mut impl Wire,
    ) -> anyhow::Result<()> {
        for i in 0..self.agents.len() {
            let s = sample(i);
            let input = AgentInput::Sample {
                q: s.q,
                qd: s.qd,
                wrench: &s.wrench,
            };
            self.agents[i]
                .handle(now, input)
                .sample_result()
                .map_err(|e| anyhow::anyhow!("arm {i}: sample refused: {e}"))?;
            self.send_state(i, now, wire);
            self.agent_outputs(i);
        }
        let end = now + period_ns;
        while let Some(t) = self.next_wake().filter(|&t| t < end) {
            self.instant(t, wire);
        }
        Ok(())
    }

    /// Agent `i`'s state, if it has one to send at `now`, onto the way.
    fn send_state(&mut self, i: usize, now: u64, wire: &mut impl Wire) {
        if let (Some(state), CoordinatorInput::State { state: slot, .. }) =
            (self.agents[i].poll_state(now), &mut self.states[i])
        {
            wire.state(state, slot);
            self.state_at[i] = Some(now + self.one_way_ns);
        }
    }

    /// The earliest arrival or timer of any core.
    fn next_wake(&self) -> Option<u64> {
        let states = self.state_at.iter().flatten().copied();
        let commands = self.commands.iter().map(|(t, _)| *t);
        let agents = self.agents.iter().filter_map(AgentCore::poll_timeout);
        states
            .chain(commands)
            .chain(agents)
            .chain(self.coordinator.poll_timeout())
            .min()
    }

    /// Everything due at `t`: the coordinator's arrivals, then its timer; then each
    /// agent's arrivals, then its timer (the shells' rule and `ClosedLoop`'s order).
    fn instant(&mut self, t: u64, wire: &mut impl Wire) {
        let (one_way, k) = (self.one_way_ns, self.agents.len());
        let arrived = (0..k).filter(|&i| self.state_at[i].is_some_and(|at| at <= t));
        let arrivals = arrived.map(|i| &self.states[i]);
        let commands = &mut self.commands;
        coordinator_instant(
            &mut self.coordinator,
            t,
            arrivals,
            |c| {
                if (c.arm as usize) < k {
                    commands.push((t + one_way, wire.command(&c)));
                }
            },
            |_| {},
        );
        for at in &mut self.state_at {
            if at.is_some_and(|at| at <= t) {
                *at = None;
            }
        }
        for i in 0..k {
            let mut j = 0;
            while j < self.commands.len() {
                let (at, c) = self.commands[j];
                if at <= t && c.arm as usize == i {
                    self.commands.remove(j);
                    self.agents[i].handle(t, AgentInput::Command(&c));
                } else {
                    j += 1;
                }
            }
            let agent = &mut self.agents[i];
            if agent.poll_timeout().is_some_and(|d| d <= t) {
                agent.handle(t, AgentInput::Timeout);
            }
            self.agent_outputs(i);
        }
    }

    /// Agent `i`'s torques taken (counted: the arms are the caller's), its events
    /// drained.
    fn agent_outputs(&mut self, i: usize) {
        let a = &mut self.agents[i];
        self.torques[i] += a.poll_torques().is_some() as u64;
        let _ = a.poll_gripper();
        while a.poll_event().is_some() {}
    }

    /// Per arm, the torques its agent applied so far (one per cycle it answered).
    pub fn torques_applied(&self) -> &[u64] {
        &self.torques
    }
}

/// The coordinator shell's rule for one instant `t`: every input that arrived is
/// handled, then its timer if it has come, then its outputs — each command to `send`,
/// each event to `event`. (A state's arrival evaluates nothing: the step and the
/// answers run in the timer, so states that arrive together are taken in before it.)
pub fn coordinator_instant<'a>(
    core: &mut CoordinatorCore,
    t: u64,
    arrivals: impl IntoIterator<Item = &'a CoordinatorInput>,
    mut send: impl FnMut(ArmCommand),
    mut event: impl FnMut(Event),
) {
    for input in arrivals {
        core.handle(t, input);
    }
    if core.poll_timeout().is_some_and(|d| d <= t) {
        core.handle(t, &CoordinatorInput::Timeout);
    }
    while let Some(c) = core.poll_command() {
        send(c);
    }
    while let Some(e) = core.poll_event() {
        event(e);
    }
}
