//! The coordinator's control step (cooperative state, α, d for every arm) for
//! K = 2, 3, 4, 8. Run: `cargo bench -p coordinator`.

use std::hint::black_box;

use coordinator::{ArmInput, Controller, ControllerConfig, Gains, InverseKind, Reference};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector6};

fn setup(k: usize, inverse: InverseKind) -> (Controller, Vec<ArmInput>, Reference) {
    let offsets: Vec<Isometry3<f64>> = (0..k)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / k as f64;
            Isometry3::from_parts(
                Translation3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, a),
            )
        })
        .collect();
    let arms = offsets
        .iter()
        .enumerate()
        .map(|(i, o)| ArmInput {
            pose: *o,
            twist: Vector6::from_fn(|r, _| 0.01 * (r + i) as f64),
            lambda: Matrix6::identity() * 5.0,
            mu: Vector6::from_element(1.0),
            wrench: Vector6::from_fn(|r, _| r as f64 - 2.0),
        })
        .collect();
    let config = ControllerConfig {
        inverse,
        ..ControllerConfig::with_gains(Gains::critically_damped(10.0, [1.0; 6], [20.0; 6]))
    };
    let reference = Reference::hold(
        &Isometry3::translation(0.0, 0.0, 0.01),
        vec![Vector6::new(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0); k - 1],
    );
    (Controller::new(config, offsets).unwrap(), arms, reference)
}

fn bench(c: &mut Criterion) {
    for (label, inverse) in [
        ("non-squeezing", InverseKind::NonSqueezing),
        ("moore-penrose", InverseKind::MoorePenrose),
    ] {
        let mut group = c.benchmark_group(format!("control step/{label}"));
        for k in [2, 3, 4, 8] {
            let (mut ctl, arms, reference) = setup(k, inverse);
            group.bench_with_input(BenchmarkId::from_parameter(k), &k, |b, _| {
                b.iter(|| black_box(ctl.step(black_box(&arms), &reference).unwrap()[0][0]))
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
