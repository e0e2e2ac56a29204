//! `sim launch` with 10 % of every process's incoming and outgoing control traffic
//! dropped: the cell stays stable, the losses are counted, the errors stay bounded.

use crate::common;

#[test]
fn ten_percent_loss_each_way_on_every_process_stays_stable_and_is_counted() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-lossy");
    let l = common::launch(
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
    let m = &l.m;
    // --duration reaches every process: the task ran 5 s, not the scenario's 6.
    // Measured: position RMS 0.03–1.4 mm (every safe-mode blip holds the cell, and
    // the task waits), internal force RMS 0.07–1.5 N over 18 runs, once 3.4 N on a
    // freshly built CI clone; max 4–13 N (the hold and resync transients of each
    // blip). Bounds with margin: stable and bounded, not accurate.
    common::assert_carried(
        "launch::lossy",
        &l,
        common::Carried {
            task_s: 5.0,
            position_rms_m: 5e-3,
            internal_force_rms_n: 5.0,
            position_max_m: None,
            internal_force_max_n: Some(25.0),
            drop_m: 3e-3,
            accuracy: false,
        },
    );
    // Every agent dropped about a tenth of its states and of its commands.
    for a in &m.agents {
        let out_fraction = a.traffic.dropped_out as f64 / a.stats.cycles as f64;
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
