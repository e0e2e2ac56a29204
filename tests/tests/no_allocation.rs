//! The per-cycle path allocates nothing once set up: the arm model update, the
//! coordinator's control step and the agent's torque output (K = 3, every inverse and
//! formulation); the agent and coordinator cores driven through a whole cycle; and
//! the wire, whose encoding allocates nothing and whose decoding allocates only the
//! message's own vectors.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use arm_agent::{TorqueConfig, TorqueOutput};
use coop_protocol::wire::{decode_command, decode_state, encode};
use coop_protocol::{ArmCommand, ArmState};
use coop_tests::mounted;
use coordinator::{
    ArmInput, Controller, ControllerConfig, Formulation, Gains, InverseKind, Reference,
};
use nalgebra::{Isometry3, Vector6};
use sim::lockstep::{Lockstep, Sample, Wire};

struct Counting;

thread_local! {
    // Per thread: the test harness's own threads allocate while a cycle runs
    // (a global counter once saw 4 allocations that were not the cycle's).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// Allocations made so far by the calling thread.
fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // `try_with`: the thread's counter may already be gone while it exits.
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_control_cycle_allocates_nothing() {
    let mut arms = vec![
        mounted("ur5.toml", 0.0, -0.5, 0.0, 0.0),
        mounted("ur5.urdf", 0.0, 0.5, 0.0, 3.0),
        mounted("panda.toml", 0.6, 0.0, 0.0, 1.5),
    ];
    let qs: Vec<Vec<f64>> = arms
        .iter()
        .map(|a| {
            if a.dof() == 7 {
                vec![0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.4]
            } else {
                vec![0.2, -1.1, 1.3, -0.4, 1.0, 0.3]
            }
        })
        .collect();
    for (a, q) in arms.iter_mut().zip(&qs) {
        a.update(q, &vec![0.1; q.len()]).unwrap();
    }
    let offsets: Vec<Isometry3<f64>> = arms.iter().map(|a| *a.tip_pose()).collect();
    let gains = Gains::critically_damped(10.0, [1.0; 6], [20.0; 6]);
    for (inverse, formulation) in [
        (InverseKind::NonSqueezing, Formulation::Twist),
        (InverseKind::MoorePenrose, Formulation::Twist),
        (InverseKind::NonSqueezing, Formulation::RollPitchYaw),
    ] {
        let config = ControllerConfig {
            inverse,
            formulation,
            ..ControllerConfig::with_gains(gains)
        };
        let mut c = Controller::new(config, offsets.clone()).unwrap();
        let reference = Reference::hold(&Isometry3::identity(), vec![Vector6::zeros(); 2]);
        let mut outputs: Vec<TorqueOutput> = arms
            .iter()
            .map(|a| {
                TorqueOutput::new(
                    a.dof(),
                    TorqueConfig {
                        effort: a.model().effort_limits(),
                        max_rate: 1e4,
                        null_space_damping: 1.0,
                    },
                )
                .unwrap()
            })
            .collect();
        let mut inputs: Vec<ArmInput> = arms
            .iter()
            .map(|a| ArmInput::from_dynamics(a, Vector6::zeros()).unwrap())
            .collect();
        let mut tau = [0.0; 7];
        let mut cycle = |arms: &mut Vec<_>, inputs: &mut Vec<ArmInput>, step: usize| {
            for (i, a) in arms.iter_mut().enumerate() {
                let q = &qs[i];
                let mut qq = [0.0; 7];
                for (j, v) in q.iter().enumerate() {
                    qq[j] = v + 1e-4 * step as f64;
                }
                let a: &mut arm_dynamics::ArmDynamics = a;
                a.update(&qq[..q.len()], &[0.1; 7][..q.len()]).unwrap();
                inputs[i] = ArmInput::from_dynamics(a, Vector6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0))
                    .unwrap();
            }
            let d = c.step(inputs, &reference).unwrap();
            for (i, a) in arms.iter().enumerate() {
                outputs[i]
                    .compute(a, &d[i], 1e-3, &mut tau[..a.dof()])
                    .unwrap();
            }
        };
        cycle(&mut arms, &mut inputs, 0);
        let before = allocations();
        for step in 1..50 {
            cycle(&mut arms, &mut inputs, step);
        }
        let allocated = allocations() - before;
        assert_eq!(
            allocated, 0,
            "{inverse:?} {formulation:?}: {allocated} allocations in 49 cycles"
        );
    }
}

/// A cycle of the two-arm cell through its cores and the wire, as the Zenoh shells run
/// it (`sim::lockstep`): each agent samples and sends its state (encoded), the
/// coordinator takes the decoded states 0.1 ms later and steps, its commands go back
/// encoded, the agents take them 0.1 ms later and compute their torques.
struct TwoArmCell {
    cell: Lockstep,
    q0: Vec<Vec<f64>>,
    /// This cycle's joint positions.
    q: Vec<Vec<f64>>,
    wire: Encoded,
    /// Samples without velocities (the agents estimate them).
    encoders_only: bool,
}

/// The wire's encoding both ways, counting the allocations of decoding states.
struct Encoded {
    dofs: Vec<usize>,
    buf: Vec<u8>,
    decoding: usize,
}

impl Wire for Encoded {
    fn state(&mut self, state: &ArmState, into: &mut ArmState) {
        encode(state, &mut self.buf);
        let before = allocations();
        let dofs = &self.dofs;
        *into = decode_state(&self.buf, |arm| dofs.get(arm as usize).copied()).unwrap();
        self.decoding += allocations() - before;
    }
    fn command(&mut self, command: &ArmCommand) -> ArmCommand {
        encode(command, &mut self.buf);
        decode_command(&self.buf).unwrap()
    }
}

impl TwoArmCell {
    fn new() -> Self {
        let s = coop_scenario::Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/scenarios/two-arm-carry.toml"
        ))
        .unwrap();
        Self::of(s, false)
    }

    /// `two-arm-carry` with the remedies of `two-arm-real` on: the wrist zero, the
    /// observer, friction fed forward, the velocity tracker (the samples carry no
    /// velocities), the integral action.
    fn with_every_remedy() -> Self {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenarios/");
        let mut s = coop_scenario::Scenario::load(format!("{dir}two-arm-carry.toml")).unwrap();
        let real = coop_scenario::Scenario::load(format!("{dir}two-arm-real.toml")).unwrap();
        s.take_remedies_from(&real);
        // The synthetic samples do not obey the dynamics, so the observer sees a
        // large "unmodelled" torque, and cancelling it would saturate the arms (and
        // freeze the integral): the observer runs, its output is not applied.
        s.agent.estimation.observer_compensation = false;
        Self::of(s, true)
    }

    fn of(s: coop_scenario::Scenario, encoders_only: bool) -> Self {
        let q0: Vec<Vec<f64>> = s.arms.iter().map(|a| a.q0.clone()).collect();
        Self {
            cell: Lockstep::of(&s, 100_000).unwrap(),
            q: q0.clone(),
            q0,
            wire: Encoded {
                dofs: s.arms.iter().map(|a| a.model.dof()).collect(),
                buf: Vec::with_capacity(4096),
                decoding: 0,
            },
            encoders_only,
        }
    }

    /// One cycle at `now`; returns the allocations made while decoding states.
    fn cycle(&mut self, now: u64) -> usize {
        // Moving slowly, so the velocity estimate and the friction are not zero.
        for (q, q0) in self.q.iter_mut().zip(&self.q0) {
            for (v, v0) in q.iter_mut().zip(q0) {
                *v = v0 + 1e-5 * (now / 1_000_000) as f64;
            }
        }
        let qd: &[f64] = if self.encoders_only { &[] } else { &[0.01; 6] };
        let q = &self.q;
        let sample = |i: usize| Sample {
            q: &q[i],
            qd,
            wrench: [0.0, 12.0, -20.0, 0.0, 0.1, 0.0],
        };
        let before = self.wire.decoding;
        let applied: u64 = self.cell.torques_applied().iter().sum();
        self.cell
            .cycle(now, 1_000_000, sample, &mut self.wire)
            .unwrap();
        // Every agent answered its sample with torques.
        let now_applied: u64 = self.cell.torques_applied().iter().sum();
        assert_eq!(now_applied - applied, 2, "torques at {now} ns");
        self.wire.decoding - before
    }
}

#[test]
fn the_cores_and_the_wire_allocate_nothing_per_cycle_but_the_decoded_vectors() {
    count_a_cell(TwoArmCell::new());
}

#[test]
fn every_real_arm_remedy_on_allocates_nothing_per_cycle_either() {
    let cell = count_a_cell(TwoArmCell::with_every_remedy()).cell;
    assert!(cell.agents.iter().all(|a| a.observer_residual().is_some()));
    let i = cell
        .coordinator
        .controller()
        .integral()
        .expect("integral action on");
    assert_eq!(i.mode(), coordinator::IntegralMode::Integrate);
}

fn count_a_cell(mut cell: TwoArmCell) -> TwoArmCell {
    // Set-up: the first cycles fill the queues and the held states.
    for i in 0..20 {
        cell.cycle(i * 1_000_000);
    }
    let before = allocations();
    let mut decoding = 0;
    for i in 20..220 {
        decoding += cell.cycle(i * 1_000_000);
    }
    let allocated = allocations() - before;
    let c = &cell.cell;
    let modes: Vec<_> = c.agents.iter().map(|a| a.mode()).collect();
    assert!(
        c.agents
            .iter()
            .all(|a| a.mode() == coop_protocol::AgentMode::Following),
        "{modes:?}, cell {:?}, trip {:?}",
        c.coordinator.mode(),
        c.coordinator.trip()
    );
    assert!(
        c.agents
            .iter()
            .all(|a| a.stats().commands_refused.total() == 0),
        "commands refused"
    );
    assert_eq!(c.coordinator.stats().steps, 220);
    // A decoded state owns its four vectors (q, q̇, J, Λ): one allocation each.
    assert_eq!(decoding, 200 * 2 * 4, "decoding states");
    assert_eq!(
        allocated - decoding,
        0,
        "the cores, encoding and command decoding in 200 cycles"
    );
    cell
}
