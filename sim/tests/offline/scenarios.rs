//! The shipped scenarios meet their accuracy, the Ṫẋ term matters, model error stays
//! stable, the deflection correction brings the object onto its trajectory, and runs
//! are deterministic.

use crate::common::*;
use sim::{Metrics, NoObserver, Scenario, run};

fn metrics(s: &Scenario) -> Metrics {
    run(s, &mut NoObserver).unwrap().1
}

/// The accuracy the carry scenarios must reach (absolute 0.1 mm / 0.1 mrad, 0.1 N).
fn assert_accurate(name: &str) -> Metrics {
    assert_accurate_within(name, 1e-4)
}

/// [`assert_accurate`] with another bound on the orientation's RMS error, rad.
fn assert_accurate_within(name: &str, orientation_rad: f64) -> Metrics {
    let m = metrics(&scenario(name));
    println!("{name}: {m:#?}");
    assert!(m.trip.is_none(), "{name}: {:?}", m.trip);
    assert!(
        m.absolute_position_rms_m < 1e-4,
        "{name}: {}",
        m.absolute_position_rms_m
    );
    assert!(
        m.absolute_orientation_rms_rad < orientation_rad,
        "{name}: {}",
        m.absolute_orientation_rms_rad
    );
    assert!(
        m.internal_force_rms_n < 0.1,
        "{name}: {}",
        m.internal_force_rms_n
    );
    assert!(m.peak_torque_ratio < 1.0, "{name}: torque saturates");
    m
}

#[test]
fn two_arm_carry_is_accurate() {
    assert_eq!(assert_accurate("two-arm-carry").cycles, 6000);
}

/// The cooperative law on a redundant arm: two FR3s (7 joints, null-space damping,
/// the FR3's torque and torque-rate limits) carry the box. Measured 0.016 mm,
/// 0.86 mrad, 0.066 N: the orientation bound is 1.5 mrad (the UR5 cells': 0.1; the
/// FR3's 12 N·m wrists turn the box 15° with more lag).
#[test]
fn two_fr3_carry_is_accurate_on_seven_joints() {
    let s = scenario("two-fr3-carry");
    assert!(s.arms.iter().all(|a| a.model.dof() == 7));
    assert_accurate_within("two-fr3-carry", 1.5e-3);
}

#[test]
fn three_arm_carry_is_accurate() {
    assert_accurate("three-arm-carry");
}

#[test]
fn two_arm_twist_tracks_internal_moments() {
    let m = metrics(&scenario("two-arm-twist"));
    println!("{m:#?}");
    assert!(
        m.internal_moment_rms_nm < 0.05,
        "{}",
        m.internal_moment_rms_nm
    );
    assert!(m.internal_force_rms_n < 0.1, "{}", m.internal_force_rms_n);
    assert!(m.absolute_position_rms_m < 1e-4);
}

#[test]
fn leaving_out_tdot_xdot_degrades_the_internal_force() {
    let with = metrics(&scenario("two-arm-carry"));
    let mut s = scenario("two-arm-carry");
    s.controller.velocity_product_compensation = false;
    let without = metrics(&s);
    println!(
        "internal force RMS: with Ṫẋ {:.4} N, without {:.4} N",
        with.internal_force_rms_n, without.internal_force_rms_n
    );
    // Measured here: 0.033 N with, 0.044 N without (docs/control.md); the rest of the
    // error comes from the sampled wrench cancellation during the carry.
    assert!(without.internal_force_rms_n > 1.2 * with.internal_force_rms_n);
    println!("{with:#?}\n{without:#?}");
}

#[test]
fn model_error_stays_stable_with_bounded_errors() {
    let m = metrics(&scenario("two-arm-model-error"));
    println!("{m:#?}");
    assert!(
        m.absolute_position_max_m < 0.01,
        "{}",
        m.absolute_position_max_m
    );
    assert!(m.internal_force_max_n < 5.0, "{}", m.internal_force_max_n);
    assert!(m.peak_torque_ratio < 1.0);
}

#[test]
fn deflection_correction_puts_the_object_on_its_trajectory() {
    let mut s = scenario("two-arm-carry");
    let off = metrics(&s);
    s.deflection_correction = true;
    let on = metrics(&s);
    println!(
        "object position RMS: correction off {:.4} mm, on {:.4} mm",
        off.object_position_rms_m * 1e3,
        on.object_position_rms_m * 1e3
    );
    assert!(
        off.object_position_rms_m > 5e-4,
        "the box sags in its grasps: {}",
        off.object_position_rms_m
    );
    assert!(
        on.object_position_rms_m < 2e-4,
        "{}",
        on.object_position_rms_m
    );
    assert!(on.internal_force_rms_n < 0.1);
}

#[test]
fn same_seed_same_metrics() {
    let mut s = scenario("two-arm-carry");
    s.duration = 2.0;
    s.sensors.force_noise = [0.05, 0.002];
    s.sensors.encoder_noise = 1e-6;
    let strip = |mut m: Metrics| {
        m.wall_time_s = 0.0;
        serde_json::to_string(&m).unwrap()
    };
    let (a, b) = (strip(metrics(&s)), strip(metrics(&s)));
    assert_eq!(a, b);
    s.seed += 1;
    assert_ne!(a, strip(metrics(&s)), "the seed must change the noise");
}
