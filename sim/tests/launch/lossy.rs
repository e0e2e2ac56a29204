//! `sim launch` with 10 % of every process's incoming and outgoing control traffic
//! dropped: the cell stays stable, the losses are counted, the errors stay bounded.

use crate::common;

#[test]
fn ten_percent_loss_each_way_on_every_process_stays_stable_and_is_counted() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-lossy");
    let m = common::launch(
        "two-arm-carry",
        &out,
        &[
            "--no-record",
            "--drop-out",
            "0.1",
            "--drop-in",
            "0.1",
            "--duration",
            "5",
        ],
    );
    // --duration reaches every process: the task ran 5 s, not the scenario's 6.
    assert!(
        (m.run.sim_time_s - 5.0).abs() < 0.01,
        "{}",
        m.run.sim_time_s
    );
    // Measured: position RMS 0.03–1.4 mm (every safe-mode blip holds the cell, and
    // the task waits), internal force RMS 0.2–0.5 N. Bounds with margin.
    assert!(
        m.run.absolute_position_rms_m < 5e-3,
        "{}",
        m.run.absolute_position_rms_m
    );
    assert!(
        m.run.internal_force_rms_n < 2.0,
        "{}",
        m.run.internal_force_rms_n
    );
    // Max: each safe-mode blip holds the cell, and the hold and resync transients
    // reach about 13 N (measured 4–13 N).
    assert!(
        m.run.internal_force_max_n < 25.0,
        "{}",
        m.run.internal_force_max_n
    );
    assert!((m.world.object_travel_max_m - 0.3).abs() < 0.005);
    assert!(
        m.world.object_drop_max_m < 3e-3,
        "{}",
        m.world.object_drop_max_m
    );
    assert!(
        m.world.grasp_force_max_n < 100.0, // not crushed: 3× the nominal 32 N
        "{}",
        m.world.grasp_force_max_n
    );
    assert!(m.run.peak_torque_ratio < 1.0);
    // Every agent dropped about a tenth of its states and of its commands.
    for a in &m.agents {
        let out_fraction = a.traffic.dropped_out as f64 / a.cycles as f64;
        assert!((0.07..0.13).contains(&out_fraction), "{a:?}");
        assert!(a.traffic.dropped_in > 0, "{a:?}");
    }
    assert!(m.dropped_in > 0 && m.dropped_out > 0);
    // The losses show as missed deadlines, reported, and bounded.
    assert!(m.missed_deadlines > 0);
    assert!(
        m.missed_deadline_fraction < 0.7,
        "{}",
        m.missed_deadline_fraction
    );
    std::fs::remove_dir_all(&out).ok();
}
