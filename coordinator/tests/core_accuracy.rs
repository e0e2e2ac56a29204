//! The core's tracking figures: its own estimate of the object against its
//! reference, counted on its clock while the object is carried, after the settle
//! time (what the coordinator's summary reports).

mod common;

use common::{arm_state, holding_core, tick, two_arm_config};
use coordinator::CoordinatorCore;

const MS: u64 = 1_000_000;

/// Holds the object at `(x, 0, 0.3)` while the arms report it at `(0, 0, 0.3)`,
/// level, squeezing with `squeeze` N along y; the figures count after `settle` s.
fn core(x: f64, settle: f64) -> CoordinatorCore {
    let mut config = two_arm_config();
    config.settle_time = settle;
    holding_core(config, [x, 0.0, 0.3])
}

/// `periods` steps at 1 kHz, both arms reporting the same pose and `squeeze`.
fn run(c: &mut CoordinatorCore, periods: u64, squeeze: f64) {
    for k in 1..=periods {
        let now = k * MS;
        let states: Vec<_> = (0..2u16)
            .map(|i| {
                let (y, f) = if i == 0 {
                    (-0.2, squeeze)
                } else {
                    (0.2, -squeeze)
                };
                arm_state(i, k, now, y, 0.0, [0.0; 6], [0.0, f, 0.0, 0.0, 0.0, 0.0])
            })
            .collect();
        tick(c, now, &states);
    }
}

#[test]
fn errors_count_after_the_settle_time_from_the_cores_estimate() {
    let mut c = core(0.002, 0.05);
    run(&mut c, 200, 0.0);
    let steps = c.stats().steps;
    let a = c.accuracy().summary();
    // The first step at 1 ms starts the clock: steps from 51 ms on count.
    assert_eq!(steps, 200);
    assert_eq!(a.accuracy_steps, steps - 50, "{a:?}");
    // The estimate sits 2 mm short of the reference along x, level, squeezed by nothing.
    assert!((a.absolute_position_rms_m - 0.002).abs() < 1e-9, "{a:?}");
    assert!((a.absolute_position_max_m - 0.002).abs() < 1e-9, "{a:?}");
    assert!(a.absolute_orientation_max_rad < 1e-12, "{a:?}");
    assert!(a.internal_force_rms_n < 1e-9, "{a:?}");
}

#[test]
fn an_unwanted_squeeze_is_the_internal_force_error() {
    let mut c = core(0.0, 0.0);
    // 5 N pushed in by each gripper, along the line between them; none desired.
    run(&mut c, 100, 5.0);
    let a = c.accuracy().summary();
    assert_eq!(a.accuracy_steps, 100);
    assert!(a.absolute_position_rms_m < 1e-12, "{a:?}");
    assert!(a.internal_force_rms_n > 1.0, "{a:?}");
    assert!(
        (a.internal_force_rms_n - a.internal_force_max_n).abs() < 1e-9,
        "a steady squeeze: {a:?}"
    );
}

#[test]
fn nothing_counts_before_the_settle_time() {
    let mut c = core(0.002, 1.0);
    run(&mut c, 200, 0.0);
    assert_eq!(c.accuracy().steps(), 0);
    assert_eq!(c.accuracy().summary().absolute_position_rms_m, 0.0);
}
