//! With the exact model and an ideal loop, the decoupled absolute loop follows its
//! design: a set-point step with K_p = ω², K_v = 2ω gives e(t) = e₀ (1 + ωt) e^{−ωt}.

use crate::common::*;
use nalgebra::Vector3;

#[test]
fn absolute_step_follows_the_critically_damped_design() {
    let omega = 10.0;
    // After the start-up transient (the wrists take up the W‡ share of the weight).
    let t_step = 1.5;
    let (dp, drot) = (
        Vector3::new(0.004, -0.003, 0.005),
        Vector3::new(0.01, 0.006, -0.008),
    );
    let mut s = absolute_step(scenario("two-arm-carry"), t_step, dp, drot, omega);
    s.duration = t_step + 1.1;
    let mut worst = 0.0_f64;
    let mut samples = 0;
    run_with(&s, |cl| {
        let t = cl.time_ns() as f64 * 1e-9 - 1e-3; // the cycle that just ran
        let tau = t - t_step;
        if (-1e-9..=1.0).contains(&tau) {
            let e = cl.coordinator.controller().absolute_error();
            let shape = (1.0 + omega * tau) * (-omega * tau).exp();
            let dev_p = (e.fixed_rows::<3>(0) - dp * shape).norm() / dp.norm();
            let dev_o = (e.fixed_rows::<3>(3) - drot * shape).norm() / drot.norm();
            worst = worst.max(dev_p).max(dev_o);
            samples += 1;
        }
    });
    assert!(samples >= 1000, "{samples} samples");
    println!(
        "largest deviation from e₀(1 + ωt)e^(−ωt): {:.3} % of e₀",
        worst * 100.0
    );
    assert!(worst < 0.01, "deviation {:.3} % of the step", worst * 100.0);
}
