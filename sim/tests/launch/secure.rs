//! `sim launch --secure`: the same cell with every session on mutual TLS and the
//! cell's access control carries its box within the same bounds as without, and the
//! run leaves its certificates and per-role configs in OUT/certs.

use crate::common;

#[test]
fn the_cell_over_mutual_tls_with_access_control_tracks_as_without() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-secure");
    let l = common::launch("two-arm-carry", &out, &["--secure", "--no-record"]);
    let m = &l.m;
    // The same bounds as the clean launch (measured over TLS: 0.0094–0.0098 mm,
    // 0.061–0.062 N, as without TLS).
    // Every agent ending in safe mode: it obeyed the coordinator's final stop (which
    // got through the access control, as every command did).
    common::assert_carried("launch::secure", &l, common::Carried::clean());
    assert!(m.loop_latency_p50_us > 0.0);
    for role in ["coordinator", "world", "arm-0", "arm-1", "operator"] {
        let config =
            std::fs::read_to_string(out.join("certs").join(format!("{role}.json5"))).unwrap();
        assert!(config.contains("\"enable_mtls\": true"), "{role}");
        assert!(
            config.contains("\"default_permission\": \"deny\""),
            "{role}"
        );
    }
    std::fs::remove_dir_all(&out).ok();
}
