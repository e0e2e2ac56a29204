//! `sim sweep` writes the map's three files; `sim run` takes network options and
//! names bad ones.

use crate::common;

use std::process::Command;

#[test]
fn a_small_sweep_writes_csv_table_and_heat_maps() {
    let out = common::temp_out("sweep");
    let o = Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("sweep")
        .arg(common::scenario_path("two-arm-carry"))
        .args([
            "--delay",
            "0,2",
            "--loss",
            "0,5",
            "--duration",
            "2.5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 8, "{csv}");
    // The ideal cell is stable both ways; 2 ms without compensation is not (the
    // squeeze axis's delay margin is 4.7 ms), with it it is.
    let find = |d: &str, l: &str, c: &str| {
        rows.iter()
            .find(|r| r[0] == d && r[1] == l && r[3] == c)
            .unwrap_or_else(|| panic!("no row {d} {l} {c}"))[4]
    };
    assert_eq!(find("0", "0", "false"), "true");
    assert_eq!(find("0", "0", "true"), "true");
    assert_eq!(find("2", "0", "false"), "false");
    assert_eq!(find("2", "0", "true"), "true");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("×") && md.contains("delay margin"));
    assert!(out.join("sweep.png").metadata().unwrap().len() > 10_000);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn sim_run_takes_network_options_and_names_bad_ones() {
    let out = common::temp_out("run-network");
    let o = Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("run")
        .arg(common::scenario_path("two-arm-carry"))
        .args([
            "--duration",
            "1.5",
            "--no-record",
            "--delay",
            "1ms",
            "--loss",
            "1%",
        ])
        .args(["--compensation", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("network:") && text.contains("lost"), "{text}");
    let bad = Command::new(env!("CARGO_BIN_EXE_sim"))
        .arg("run")
        .arg(common::scenario_path("two-arm-carry"))
        .args(["--loss", "150%"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--loss"));
    std::fs::remove_dir_all(&out).ok();
}
