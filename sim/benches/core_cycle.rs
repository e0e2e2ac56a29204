//! One control cycle of each core, as a shell drives it, two-arm-carry's arms:
//! - agent: `handle_sample` (model update, state) → `poll_state` → `handle_command`
//!   (the answer) → `poll_torques` (τ = Jᵀ d, bounded);
//! - coordinator: two states → the timeout (`handle`) (the step: inputs, supervision,
//!   control law, trip) → `poll_command` ×2.
//!
//! Each three times: as shipped (the coordinator's clearance monitor on), without the
//! clearance monitor, and with every real-arm remedy of `two-arm-real` on (the
//! agent's wrist zero, momentum observer and its compensation, friction fed forward,
//! the velocity tracker on samples without velocities; the coordinator's integral
//! action).
//!
//! And the wire: one state (as an agent of two-arm-carry sends it) and one command
//! encoded and decoded (`coop_protocol::wire`).
//!
//! Run: `cargo bench -p sim --bench core_cycle`.

use std::hint::black_box;

use arm_agent::{AgentCore, AgentInput};

use coordinator::CoordinatorInput;
use criterion::{Criterion, criterion_group, criterion_main};
use sim::Scenario;
use sim::lockstep::{InMemory, Lockstep, Sample};

const MS: u64 = 1_000_000;

fn scenario() -> Scenario {
    Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-carry.toml"
    ))
    .unwrap()
}

/// `two-arm-carry` with `two-arm-real`'s remedies.
fn with_remedies() -> Scenario {
    let mut s = scenario();
    let real = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-real.toml"
    ))
    .unwrap();
    s.take_remedies_from(&real);
    s
}

fn agents(s: &Scenario) -> Vec<AgentCore> {
    (0..2)
        .map(|i| AgentCore::new(s.arms[i].model.clone(), s.agent_config(i)).unwrap())
        .collect()
}

fn bench(c: &mut Criterion) {
    bench_cell(c, &scenario(), "", false);
    let mut unwatched = scenario();
    unwatched.clearance_limits = None;
    bench_cell(c, &unwatched, ", no clearance monitor", false);
    bench_cell(c, &with_remedies(), ", every remedy", true);
    bench_wire(c, &scenario());
}

/// Encoding and decoding one state and one command, as the shells do per message.
fn bench_wire(c: &mut Criterion, s: &Scenario) {
    use coop_protocol::wire::{decode_command, decode_state, encode};
    let mut agent = agents(s).remove(0);
    let q = s.arms[0].q0.clone();
    agent
        .handle(
            MS,
            AgentInput::Sample {
                q: &q,
                qd: &[0.0; 6],
                wrench: &[0.0; 6],
            },
        )
        .sample_result()
        .unwrap();
    let state = agent.poll_state(MS).unwrap().clone();
    let command = coop_protocol::ArmCommand::zero(0);
    let (mut state_bytes, mut command_bytes) = (Vec::new(), Vec::new());
    encode(&state, &mut state_bytes);
    encode(&command, &mut command_bytes);
    let mut buf = Vec::with_capacity(state_bytes.len());
    c.bench_function("wire: encode state", |b| {
        b.iter(|| encode(black_box(&state), &mut buf))
    });
    c.bench_function("wire: decode state", |b| {
        b.iter(|| decode_state(black_box(&state_bytes), |_| Some(6)).unwrap())
    });
    c.bench_function("wire: encode command", |b| {
        b.iter(|| encode(black_box(&command), &mut buf))
    });
    c.bench_function("wire: decode command", |b| {
        b.iter(|| decode_command(black_box(&command_bytes)).unwrap())
    });
}

fn bench_cell(c: &mut Criterion, s: &Scenario, label: &str, encoders_only: bool) {
    let s = s.clone();
    let wrench = [0.0, 12.0, -20.0, 0.0, 0.1, 0.0];
    let qd: &[f64] = if encoders_only { &[] } else { &[0.01; 6] };
    // A running cell (`sim::lockstep`), whose states and commands each core's loop
    // below replays against it.
    let mut cell = Lockstep::of(&s, 0).unwrap();
    let q0: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q0.clone()).collect();
    for n in 1..=200u64 {
        let sample = |i: usize| Sample {
            q: &q0[i],
            qd,
            wrench,
        };
        cell.cycle(n * MS, MS, sample, &mut InMemory).unwrap();
    }
    let Lockstep {
        agents: mut a,
        mut coordinator,
        ..
    } = cell;
    let last: Vec<CoordinatorInput> = a
        .iter()
        .map(|ag| CoordinatorInput::state(ag.state().clone()))
        .collect();
    let command = *coordinator.commands().first().unwrap();
    let mut g = c.benchmark_group("core cycle");
    let mut agent = a.remove(0);
    let mut n = 1_000u64;
    g.bench_function(format!("agent{label}"), |b| {
        b.iter(|| {
            n += 1;
            let now = n * MS;
            agent
                .handle(
                    now,
                    AgentInput::Sample {
                        q: &s.arms[0].q0,
                        qd,
                        wrench: &wrench,
                    },
                )
                .sample_result()
                .unwrap();
            let seq = agent.poll_state(now).unwrap().seq;
            let cmd = coop_protocol::ArmCommand {
                seq: n,
                state_seq: seq,
                state_sample_time_ns: now,
                deadline_ns: now + 3 * MS,
                ..command
            };
            agent
                .handle(now + MS / 4, AgentInput::Command(&cmd))
                .command_result()
                .unwrap();
            black_box(agent.poll_torques().unwrap()[0]);
            while agent.poll_event().is_some() {}
        })
    });
    let mut states = last.clone();
    let mut t = 1_000u64;
    g.bench_function(format!("coordinator{label}"), |b| {
        b.iter(|| {
            t += 1;
            let now = t * MS;
            for input in &mut states {
                if let CoordinatorInput::State { state: st, .. } = input {
                    st.seq = t;
                    st.sample_time_ns = now;
                    st.send_time_ns = now;
                }
                black_box(coordinator.handle(now, input));
            }
            coordinator.handle(now, &CoordinatorInput::Timeout);
            while let Some(cmd) = coordinator.poll_command() {
                black_box(cmd.d[0]);
            }
            while coordinator.poll_event().is_some() {}
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
