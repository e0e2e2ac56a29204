//! `sim replay` on a real `sim launch` with loss and an outage: the coordinator core,
//! fed the record's inputs as they were handled, produces every recorded command bit
//! for bit — one set of timing rules ran in the processes and runs in the replay. A
//! record altered on purpose fails, naming the first difference.

use crate::common;

#[test]
fn a_lossy_launch_with_an_outage_replays_bit_for_bit_and_an_altered_record_does_not() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-replay");
    let l = common::launch(
        "two-arm-carry",
        &out,
        &[
            "--duration",
            "3",
            "--drop-in",
            "0.05",
            "--drop-out",
            "0.05",
            "--blackout",
            "arm=1,at=1.5s,for=60ms",
        ],
    );
    assert!(l.m.dropped_in > 0 && l.m.dropped_out > 0 && l.m.blacked_out > 0);
    assert!(l.m.holds >= 1, "the outage held the cell");
    let record = out.join("run.mcap");
    let r = sim::replay::replay(&record).unwrap();
    println!("{r:?}");
    assert!(r.commands > 4_000, "{r:?}");
    assert_eq!(
        (r.differing, r.first_difference.as_deref()),
        (0, None),
        "{r:?}"
    );
    // One state's wrench changed by 1 mN, half-way through: the commands differ from
    // the step it enters on.
    let altered = out.join("altered.mcap");
    coop_testkit::mutate::alter_record(&record, &altered, "/arm/0/state", 1500, |s| {
        let f = s["wrench"][1].as_f64().unwrap();
        s["wrench"][1] = serde_json::json!(f + 1e-3);
    });
    let r = sim::replay::replay(&altered).unwrap();
    assert!(r.differing > 0, "{r:?}");
    let first = r.first_difference.unwrap();
    assert!(
        first.contains("arm 0") || first.contains("arm 1"),
        "{first}"
    );
    assert!(first.contains("d["), "{first}");
    std::fs::remove_dir_all(&out).ok();
}
