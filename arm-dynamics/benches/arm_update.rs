//! Per-cycle arm model update (FK, J, J̇q̇, M by CRBA, g, c by RNEA, Λ, μ) for a 6- and
//! a 7-joint arm, and RNEA alone. Run: `cargo bench -p arm-dynamics`.

use std::hint::black_box;

use arm_dynamics::{ArmDynamics, load_dh_file};
use criterion::{Criterion, criterion_group, criterion_main};

fn arm(file: &str) -> ArmDynamics {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/arms")
        .join(file);
    ArmDynamics::new(load_dh_file(path).unwrap())
}

fn bench(c: &mut Criterion) {
    for (name, file, q) in [
        (
            "ur5 (6 joints)",
            "ur5.toml",
            vec![0.1, -1.2, 1.3, -0.4, 0.9, 0.2],
        ),
        (
            "puma560 (6 joints)",
            "puma560.toml",
            vec![0.1, 0.5, -0.4, 0.3, 0.6, 0.2],
        ),
        (
            "panda (7 joints)",
            "panda.toml",
            vec![0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.4],
        ),
    ] {
        let mut a = arm(file);
        let qd = vec![0.2; q.len()];
        let mut qq = q.clone();
        c.bench_function(&format!("arm update/{name}"), |b| {
            b.iter(|| {
                qq.iter_mut().for_each(|v| *v += 1e-9);
                a.update(black_box(&qq), black_box(&qd)).unwrap();
                black_box(a.task_space().is_ok())
            })
        });
        let qdd = vec![0.5; q.len()];
        let mut tau = vec![0.0; q.len()];
        a.update(&q, &qd).unwrap();
        c.bench_function(&format!("rnea/{name}"), |b| {
            b.iter(|| {
                a.inverse_dynamics(black_box(&qdd), &mut tau).unwrap();
                black_box(tau[0])
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
