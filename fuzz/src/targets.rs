//! One fuzz target per wire message. Each keeps the real receiver of its message
//! alive across runs (the coordinator core for states, an agent core for commands,
//! emergency stops and sensor samples) so mutated messages meet a running state
//! machine, and checks after every run what must hold whatever arrived: a message
//! that decodes also validates, no torque and no command is ever non-finite or
//! beyond its limit, and a refused message changes nothing — the legitimate cell
//! still runs (coordinator running, every agent following).

use std::collections::BTreeMap;

use arm_agent::AgentInput;
use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::wire::{
    decode_any, decode_command, decode_estop, decode_state, decode_status, encode,
};
use coop_protocol::{AgentMode, ArmCommand, ArmState, CellMode, EmergencyStop, PROTOCOL_VERSION};
use coop_scenario::Scenario;
use coordinator::{CoordinatorInput, Handled};
use sim::lockstep::{InMemory, Lockstep, Sample};

use crate::mutate::Mutator;

const MS: u64 = 1_000_000;

/// The wire messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Agent → coordinator `ArmState`, into the coordinator core.
    State,
    /// Coordinator → agent `ArmCommand`, into an agent core.
    Command,
    /// Coordinator → people `CoordinatorStatus`.
    Status,
    /// Operator → agents `EmergencyStop`, into an agent core.
    Estop,
    /// Simulated world → agent `SimSensors`, into an agent core's sample.
    SimSensors,
    /// Agent → simulated world `SimTorque`.
    SimTorque,
}

impl Target {
    /// Every target.
    pub const ALL: [Target; 6] = [
        Target::State,
        Target::Command,
        Target::Status,
        Target::Estop,
        Target::SimSensors,
        Target::SimTorque,
    ];
}

/// What a bounded fuzzing run saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Payloads tried.
    pub runs: u64,
    /// Payloads that decoded, validated and were taken by the receiver.
    pub accepted: u64,
    /// Refusals per reason (decoder or receiver).
    pub refused: BTreeMap<&'static str, u64>,
}

/// A broken invariant: the harness's finding.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("run {run}: {what} (payload {payload:02x?})")]
pub struct Finding {
    /// Which run.
    pub run: u64,
    /// What broke.
    pub what: String,
    /// The payload that did it.
    pub payload: Vec<u8>,
}

/// A fuzz target with its receivers, driven on a simulated 1 kHz clock.
pub struct Harness {
    target: Target,
    scenario: Scenario,
    mutator: Mutator,
    /// The legitimate cell the payloads are thrown at.
    cell: Lockstep,
    now_ns: u64,
    command_seq: u64,
    report: Report,
}

impl Harness {
    /// A harness for `target` on `scenario`'s first two arms, with its own seed.
    pub fn new(target: Target, scenario: Scenario, seed: u64) -> anyhow::Result<Self> {
        let cell = Lockstep::of(&scenario, 0)?;
        let mut h = Self {
            target,
            scenario,
            mutator: Mutator::new(seed),
            cell,
            now_ns: 0,
            command_seq: 0,
            report: Report::default(),
        };
        // Bring the cell up: every agent following the coordinator's commands.
        for _ in 0..20 {
            h.cycle()?;
        }
        Ok(h)
    }

    /// One control cycle of the legitimate cell (`sim::lockstep`): every agent samples
    /// at its initial pose and sends its state, the coordinator steps on them, the
    /// agents take the commands and apply their torques; every timer that comes due
    /// in the period runs at its instant.
    fn cycle(&mut self) -> anyhow::Result<()> {
        self.now_ns += MS;
        let arms = &self.scenario.arms;
        let still = vec![0.0; arms.iter().map(|a| a.q0.len()).max().unwrap_or(0)];
        let sample = |i: usize| Sample {
            q: &arms[i].q0,
            qd: &still[..arms[i].q0.len()],
            wrench: [0.0; 6],
        };
        self.cell.cycle(self.now_ns, MS, sample, &mut InMemory)
    }

    /// Whether the legitimate cell runs: the coordinator running the task and every
    /// agent following its commands.
    fn cell_runs(&self) -> Result<(), String> {
        if self.cell.coordinator.mode() != CellMode::Running {
            return Err(format!(
                "the coordinator is {:?}",
                self.cell.coordinator.mode()
            ));
        }
        match self
            .cell
            .agents
            .iter()
            .position(|a| a.mode() != AgentMode::Following)
        {
            Some(i) => Err(format!("agent {i} is {:?}", self.cell.agents[i].mode())),
            None => Ok(()),
        }
    }

    /// Valid encodings of the target's message as the cell stands now.
    fn corpus(&mut self) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut push = |m: &dyn Fn(&mut Vec<u8>)| {
            let mut b = Vec::new();
            m(&mut b);
            out.push(b);
        };
        match self.target {
            Target::State => {
                for a in &self.cell.agents {
                    let mut s = a.state().clone();
                    s.seq += 1;
                    s.sample_time_ns = self.now_ns;
                    push(&|b| encode(&s, b));
                }
            }
            Target::Command => {
                let a = &self.cell.agents[0];
                self.command_seq += 1;
                let c = ArmCommand {
                    seq: 1_000_000 + self.command_seq,
                    state_seq: a.state().seq,
                    deadline_ns: self.now_ns + 3 * MS,
                    ..self.cell.coordinator.commands()[0]
                };
                push(&|b| encode(&c, b));
            }
            Target::Status => {
                let s = self.cell.coordinator.status(self.now_ns);
                push(&|b| encode(&s, b));
            }
            Target::Estop => {
                for engaged in [true, false] {
                    let e = EmergencyStop {
                        version: PROTOCOL_VERSION,
                        engaged,
                        operator: "fuzz".into(),
                        time_ns: self.now_ns,
                    };
                    push(&|b| encode(&e, b));
                }
            }
            Target::SimSensors => {
                let q0 = self.scenario.arms[0].q0.clone();
                let s = SimSensors {
                    arm: 0,
                    time_ns: self.now_ns,
                    qd: vec![0.01; q0.len()],
                    q: q0,
                    wrench: [0.0, 10.0, 0.0, 0.0, 0.0, 0.0],
                    fault: None,
                };
                push(&|b| encode(&s, b));
            }
            Target::SimTorque => {
                let t = SimTorque {
                    arm: 0,
                    seq: self.command_seq,
                    tau: vec![1.0; self.scenario.arms[0].q0.len()],
                    gripper: coop_protocol::GripperCommand::Keep,
                    recover: false,
                };
                push(&|b| encode(&t, b));
            }
        }
        out
    }

    fn refuse(&mut self, kind: &'static str) {
        *self.report.refused.entry(kind).or_default() += 1;
    }

    /// Runs `n` mutated payloads; stops at the first broken invariant.
    pub fn run(&mut self, n: u64) -> Result<&Report, Finding> {
        for _ in 0..n {
            let corpus = self.corpus();
            let payload = self.mutator.next(&corpus);
            self.report.runs += 1;
            let finding = |what: String, payload: Vec<u8>, run| Finding { run, what, payload };
            let accepted_before = self.report.accepted;
            if let Err(what) = self.one(&payload) {
                return Err(finding(what, payload, self.report.runs));
            }
            if self.report.accepted == accepted_before {
                // A refused payload changes nothing: the cell still runs.
                self.cell_runs().map_err(|what| {
                    let what = format!("after a refused payload, {what}");
                    finding(what, payload.clone(), self.report.runs)
                })?;
            } else {
                // An accepted one is a message a legitimate sender could send (a
                // forged state with a huge sequence number locks its arm out until a
                // restart, an emergency stop stops): start the cell over, so the next
                // payload meets a running loop.
                self.restart().map_err(|e| {
                    finding(
                        format!("restarting the cell: {e}"),
                        vec![],
                        self.report.runs,
                    )
                })?;
            }
        }
        Ok(&self.report)
    }

    fn restart(&mut self) -> anyhow::Result<()> {
        let fresh = Harness::new(self.target, self.scenario.clone(), 0)?;
        fresh
            .cell_runs()
            .map_err(|e| anyhow::anyhow!("a fresh cell does not run: {e}"))?;
        self.cell = fresh.cell;
        self.now_ns = fresh.now_ns;
        Ok(())
    }

    /// One payload through the target's decoder and receiver, then a cycle of the
    /// cell, then the invariants.
    fn one(&mut self, payload: &[u8]) -> Result<(), String> {
        let dofs: Vec<usize> = self.scenario.arms.iter().map(|a| a.model.dof()).collect();
        let dof = |a: u16| dofs.get(a as usize).copied();
        let now = self.now_ns;
        match self.target {
            Target::State => match decode_state(payload, dof) {
                Ok(s) => {
                    check_state(&s, &dofs)?;
                    match self
                        .cell
                        .coordinator
                        .handle(now, &CoordinatorInput::state(s))
                    {
                        Handled::Refused(e) => self.refuse(e.kind()),
                        _ => self.report.accepted += 1,
                    }
                }
                Err(e) => self.refuse(e.kind()),
            },
            Target::Command => match decode_command(payload) {
                Ok(c) => match self.cell.agents[0]
                    .handle(now, AgentInput::Command(&c))
                    .command_result()
                {
                    Ok(()) => self.report.accepted += 1,
                    Err(e) => self.refuse(e.kind()),
                },
                Err(e) => self.refuse(e.kind()),
            },
            Target::Status => match decode_status(payload) {
                Ok(_) => self.report.accepted += 1,
                Err(e) => self.refuse(e.kind()),
            },
            Target::Estop => match decode_estop(payload) {
                Ok(e) => {
                    self.cell.agents[0].handle(now, AgentInput::EmergencyStop(e.engaged));
                    self.report.accepted += 1;
                }
                Err(e) => self.refuse(e.kind()),
            },
            Target::SimSensors => match decode_any::<SimSensors>(payload) {
                Ok(s) => match self.cell.agents[0]
                    .handle(
                        now,
                        AgentInput::Sample {
                            q: &s.q,
                            qd: &s.qd,
                            wrench: &s.wrench,
                        },
                    )
                    .sample_result()
                {
                    Ok(()) => {
                        let state = self.cell.agents[0].poll_state(now).cloned();
                        check_state(&state.ok_or("an accepted sample sent no state")?, &dofs)?;
                        self.report.accepted += 1;
                    }
                    Err(_) => self.refuse("bad_sample"),
                },
                Err(e) => self.refuse(e.kind()),
            },
            Target::SimTorque => match decode_any::<SimTorque>(payload) {
                Ok(t) => match t.validate(dof) {
                    Ok(()) => {
                        if t.tau.iter().any(|x| !x.is_finite()) {
                            return Err("a non-finite torque validated".into());
                        }
                        self.report.accepted += 1;
                    }
                    Err(e) => self.refuse(e.kind()),
                },
                Err(e) => self.refuse(e.kind()),
            },
        }
        self.check_outputs()?;
        self.cycle()
            .map_err(|e| format!("the legitimate cell broke: {e}"))?;
        self.check_outputs()
    }

    /// Whatever arrived: every agent's torques finite and within the arm's limits,
    /// every command finite.
    fn check_outputs(&mut self) -> Result<(), String> {
        for (i, a) in self.cell.agents.iter_mut().enumerate() {
            let effort = self.scenario.arms[i].model.effort_limits();
            for (k, (t, lim)) in a.last_torques().iter().zip(&effort).enumerate() {
                if !t.is_finite() || t.abs() > lim * (1.0 + 1e-9) {
                    return Err(format!("arm {i} joint {k}: torque {t} (limit {lim})"));
                }
            }
        }
        for c in self.cell.coordinator.commands() {
            if c.d.iter().any(|x| !x.is_finite()) {
                return Err(format!("command for arm {} has d {:?}", c.arm, c.d));
            }
        }
        Ok(())
    }
}

/// A state that decoded must be one a receiver can use.
fn check_state(s: &ArmState, dofs: &[usize]) -> Result<(), String> {
    let dof = dofs
        .get(s.arm as usize)
        .ok_or_else(|| format!("a state of unknown arm {} got through", s.arm))?;
    s.validate(*dof)
        .map_err(|e| format!("a state that does not validate got through: {e}"))
}
