//! A step of each component of the desired internal wrench converges with the natural
//! frequency and damping predicted from the grasp stiffness and damping, M and D
//! (derivation in docs/control.md), and with no steady-state error.

use crate::common::*;
use nalgebra::Vector6;

/// Normalised step response of H(s) = ω² (1 + βs) / (s² + 2ζω s + ω²): the internal
/// loop with stiffness-proportional grasp damping β (docs/control.md).
fn second_order(omega: f64, zeta: f64, beta: f64, t: f64) -> f64 {
    // y = y₀ + β ẏ₀ with y₀ the plain second-order step response.
    let (y0, dy0) = if zeta < 1.0 {
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let e = (-zeta * omega * t).exp();
        (
            1.0 - e * ((wd * t).cos() + zeta * omega / wd * (wd * t).sin()),
            e * omega * omega / wd * (wd * t).sin(),
        )
    } else {
        let q = (zeta * zeta - 1.0).sqrt().max(1e-6);
        let (s1, s2) = (-omega * (zeta - q), -omega * (zeta + q));
        let (e1, e2) = ((s1 * t).exp(), (s2 * t).exp());
        (
            1.0 - (s2 * e1 - s1 * e2) / (s2 - s1),
            -(s1 * s2) * (e1 - e2) / (s2 - s1),
        )
    };
    y0 + beta * dy0
}

/// Least-squares (ω, ζ) of a normalised step response, by refined grid search.
fn fit(samples: &[(f64, f64)], omega0: f64, beta: f64) -> (f64, f64) {
    let cost = |w: f64, z: f64| {
        samples
            .iter()
            .map(|&(t, y)| (y - second_order(w, z, beta, t)).powi(2))
            .sum::<f64>()
    };
    let (mut w, mut z) = (omega0, 0.7);
    let (mut dw, mut dz) = (omega0 * 0.5, 0.4);
    for _ in 0..40 {
        let mut best = (cost(w, z), w, z);
        for i in -4..=4 {
            for j in -4..=4 {
                let (wi, zj) = (
                    w + dw * i as f64 / 4.0,
                    (z + dz * j as f64 / 4.0).clamp(0.05, 3.0),
                );
                let c = cost(wi, zj);
                if c < best.0 {
                    best = (c, wi, zj);
                }
            }
        }
        (w, z) = (best.1, best.2);
        dw *= 0.6;
        dz *= 0.6;
    }
    (w, z)
}

struct Axis {
    name: &'static str,
    component: usize,
    step: f64,
    k_eff: f64,
}

#[test]
fn each_internal_component_responds_as_predicted() {
    let base = scenario("two-arm-carry");
    let (kt, kr) = (base.grasp_stiffness[0], base.grasp_stiffness[3]);
    let beta = base.grasp_damping[0] / base.grasp_stiffness[0]; // stiffness-proportional
    let r = 0.2; // each grasp's lever arm from the centre of mass
    let across = kt * kr / (kr + kt * r * r);
    // Object frame: grasp axis y.
    let axes = [
        Axis {
            name: "f_x (across)",
            component: 0,
            step: 5.0,
            k_eff: across,
        },
        Axis {
            name: "f_y (along)",
            component: 1,
            step: 5.0,
            k_eff: kt,
        },
        Axis {
            name: "f_z (across)",
            component: 2,
            step: 5.0,
            k_eff: across,
        },
        Axis {
            name: "m_x",
            component: 3,
            step: 0.25,
            k_eff: kr,
        },
        Axis {
            name: "m_y (twist)",
            component: 4,
            step: 0.25,
            k_eff: kr,
        },
        Axis {
            name: "m_z",
            component: 5,
            step: 0.25,
            k_eff: kr,
        },
    ];
    let t_step = 1.0;
    let period = base.control_period_ns as f64 * 1e-9;
    // The arms' task-space inertia along each object axis at the start (averaged over
    // the arms): the sampled wrench cancellation adds damping M k T / (2Λ).
    let cl = sim::ClosedLoop::new(&base).unwrap();
    let r_o = *base.object_pose.rotation.to_rotation_matrix().matrix();
    let lambda_along = |c: usize| -> f64 {
        let arms = &cl.agents;
        arms.iter()
            .map(|a| {
                let mut dynamics = a.dynamics().clone();
                let q = base.arms[a.config().arm as usize].q0.clone();
                dynamics.update(&q, &vec![0.0; q.len()]).unwrap();
                let l = dynamics.task_space().unwrap().lambda;
                let block = if c < 3 {
                    l.fixed_view::<3, 3>(0, 0).into_owned()
                } else {
                    l.fixed_view::<3, 3>(3, 3).into_owned()
                };
                let axis = r_o.column(c % 3).into_owned();
                axis.dot(&(block * axis))
            })
            .sum::<f64>()
            / arms.len() as f64
    };
    let mut report = String::new();
    for a in &axes {
        let mut s = internal_step(base.clone(), t_step, Vector6::ith(a.component, a.step));
        s.duration = t_step + 0.8;
        let (m, d) = (
            s.controller.gains.m[a.component],
            s.controller.gains.d[a.component],
        );
        let omega = (a.k_eff / (2.0 * m)).sqrt();
        let sampling = m * a.k_eff * period / (2.0 * lambda_along(a.component));
        let zeta = (d + beta * a.k_eff / 2.0 + sampling) / (2.0 * (m * a.k_eff / 2.0).sqrt());
        let mut samples = Vec::new();
        let mut last = Vec::new();
        run_with(&s, |cl| {
            let tau = cl.time_ns() as f64 * 1e-9 - 1e-3 - t_step;
            let h = cl.coordinator.controller().state().h_r_object()[0][a.component];
            if (0.0..0.3).contains(&tau) {
                samples.push((tau, h / a.step));
            }
            if tau > 0.6 {
                last.push(h - a.step);
            }
        });
        let (w_fit, z_fit) = fit(&samples, omega, beta);
        let steady = last.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
        report += &format!(
            "{:<13} ω predicted {omega:7.1}  measured {w_fit:7.1} rad/s ({:+.1} %)   ζ predicted {zeta:.3}  measured {z_fit:.3} ({:+.1} %)   steady error {steady:.2e}\n",
            a.name,
            (w_fit / omega - 1.0) * 100.0,
            (z_fit / zeta - 1.0) * 100.0
        );
        if std::env::var("NOASSERT").is_ok() {
            continue;
        }
        assert!(
            (w_fit / omega - 1.0).abs() < 0.10,
            "{}: ω {w_fit:.1} vs {omega:.1}\n{report}",
            a.name
        );
        assert!(
            (z_fit / zeta - 1.0).abs() < 0.10,
            "{}: ζ {z_fit:.3} vs {zeta:.3}\n{report}",
            a.name
        );
        let unit_limit = if a.component < 3 { 0.01 } else { 0.001 };
        assert!(
            steady < unit_limit,
            "{}: steady-state error {steady:e}",
            a.name
        );
    }
    println!("{report}");
}
