//! The simulated world against the conservation laws: a free object keeps its
//! momentum, and the object on undamped grasp springs (arms braked, no gravity) keeps
//! its energy — to the integrator's order: semi-implicit Euler, whose energy error
//! stays bounded (no drift) and halves with the step.

use nalgebra::Vector3;
use sim::world::World;

use crate::common;

/// two-arm-carry without gravity and grasp damping, physics step `step_ns`,
/// grasp stiffness `k_t` (N/m) and `k_r` (N·m/rad), arms braked, the object given
/// a twist.
fn world(step_ns: u64, k_t: f64, k_r: f64) -> World {
    let mut s = common::scenario("two-arm-carry");
    s.gravity = Vector3::zeros();
    s.grasp_damping = [0.0; 6];
    s.grasp_stiffness = [k_t, k_t, k_t, k_r, k_r, k_r];
    s.physics_step_ns = step_ns;
    let mut w = World::new(&s);
    for a in &mut w.arms {
        a.braked = true;
    }
    w.object.velocity = Vector3::new(0.02, -0.01, 0.015);
    w.object.angular_velocity = Vector3::new(0.3, -0.2, 0.5);
    w
}

/// Kinetic energy of the object plus the potential of every (isotropic) grasp spring.
fn energy(w: &World, k_t: f64, k_r: f64) -> f64 {
    let o = &w.object;
    let r = o.pose.rotation.to_rotation_matrix();
    let i_world = r.matrix() * o.inertia * r.matrix().transpose();
    let kinetic = 0.5 * o.mass * o.velocity.norm_squared()
        + 0.5 * o.angular_velocity.dot(&(i_world * o.angular_velocity));
    let springs: f64 = (0..w.arms.len())
        .map(|i| {
            let g = w.grasp_frame(i);
            let e = w.arm_dynamics(i).tip_pose();
            let dp = g.translation.vector - e.translation.vector;
            let dr = (g.rotation * e.rotation.inverse()).angle();
            0.5 * k_t * dp.norm_squared() + 0.5 * k_r * dr * dr
        })
        .sum();
    kinetic + springs
}

/// The largest relative deviation of the energy from its start over `seconds`, and
/// the mean relative deviation over the last tenth of the run (drift).
fn energy_error(step_ns: u64, seconds: f64) -> (f64, f64) {
    let (k_t, k_r) = (1e4, 1e2);
    let mut w = world(step_ns, k_t, k_r);
    w.refresh();
    let e0 = energy(&w, k_t, k_r);
    let steps = (seconds * 1e9 / step_ns as f64) as usize;
    let (mut worst, mut tail, mut n_tail) = (0.0_f64, 0.0, 0);
    for k in 0..steps {
        w.step();
        let dev = (energy(&w, k_t, k_r) - e0) / e0;
        worst = worst.max(dev.abs());
        if k >= steps * 9 / 10 {
            tail += dev;
            n_tail += 1;
        }
    }
    (worst, tail / n_tail as f64)
}

#[test]
fn undamped_grasps_conserve_energy_to_the_integrators_order() {
    let (coarse, coarse_drift) = energy_error(200_000, 2.0);
    let (fine, fine_drift) = energy_error(100_000, 2.0);
    println!(
        "energy error: {coarse:.3e} at 0.2 ms, {fine:.3e} at 0.1 ms; drift {coarse_drift:.2e}, {fine_drift:.2e}"
    );
    // Bounded and small (measured 0.96 % at 0.2 ms): the object swings on its
    // springs for 2 s, about 60 periods.
    assert!(coarse < 0.02, "{coarse}");
    // First order: half the step, half the error.
    let ratio = fine / coarse;
    assert!((0.35..0.65).contains(&ratio), "{fine} / {coarse} = {ratio}");
    // Symplectic: no drift — the run's end sits where its error oscillates, well
    // inside the bound.
    assert!(
        coarse_drift.abs() < coarse / 2.0,
        "{coarse_drift} vs {coarse}"
    );
}

#[test]
fn a_free_object_keeps_its_momentum() {
    // Springs 1e17 times softer than the real ones: a free body.
    let run = |step_ns: u64| {
        let mut w = world(step_ns, 1e-12, 1e-12);
        let o = w.object;
        let p0 = o.velocity * o.mass;
        let angular = |w: &World| {
            let o = &w.object;
            let r = o.pose.rotation.to_rotation_matrix();
            r.matrix() * o.inertia * r.matrix().transpose() * o.angular_velocity
        };
        let l0 = angular(&w);
        let steps = (1e9 / step_ns as f64) as usize;
        for _ in 0..steps {
            w.step();
        }
        let o = w.object;
        let dp = (o.velocity * o.mass - p0).norm() / p0.norm();
        let dl = (angular(&w) - l0).norm() / l0.norm();
        (dp, dl)
    };
    let (dp, dl) = run(200_000);
    let (_, dl_fine) = run(100_000);
    println!(
        "over 1 s: linear momentum {dp:.2e}, angular {dl:.2e} (0.2 ms), {dl_fine:.2e} (0.1 ms)"
    );
    // Linear momentum: no force, none gained.
    assert!(dp < 1e-9, "{dp}");
    // Angular momentum (Euler's equations integrated explicitly; measured 1.05e-5
    // over 1 s at 0.2 ms): small, and of the integrator's first order.
    assert!(dl < 1e-4, "{dl}");
    let ratio = dl_fine / dl;
    assert!((0.35..0.65).contains(&ratio), "{dl_fine} / {dl} = {ratio}");
}
