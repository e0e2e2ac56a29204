//! The per-cycle path allocates nothing once set up: the arm model update, the
//! coordinator's control step and the agent's torque output, K = 3.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use arm_agent::{TorqueConfig, TorqueOutput};
use coop_tests::mounted;
use coordinator::{
    ArmInput, Controller, ControllerConfig, Formulation, Gains, InverseKind, Reference,
};
use nalgebra::{Isometry3, Vector6};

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
