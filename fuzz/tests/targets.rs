//! Every wire message fuzzed for a bounded number of payloads (CI): nothing
//! panics, nothing that decodes fails validation, no torque or command is ever
//! non-finite or past its limit, and the legitimate cell keeps running. The
//! mutations must also reach past the parser: part of the payloads are accepted,
//! and validation, not only CBOR parsing, refuses others.

use coop_fuzz::{Harness, Target};

const RUNS: u64 = 20_000;

fn scenario() -> coop_scenario::Scenario {
    coop_scenario::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/two-arm-carry.toml"
    ))
    .unwrap()
}

fn fuzz(target: Target) -> coop_fuzz::Report {
    let mut h = Harness::new(target, scenario(), 7).unwrap();
    let r = h.run(RUNS).unwrap_or_else(|f| panic!("{f}")).clone();
    println!("{target:?}: {r:?}");
    assert_eq!(r.runs, RUNS);
    assert!(r.accepted > 0, "{target:?}: nothing accepted: {r:?}");
    assert!(r.refused.contains_key("malformed"), "{r:?}");
    r
}

#[test]
fn state() {
    let r = fuzz(Target::State);
    for reason in ["not_finite", "size", "out_of_order", "version"] {
        assert!(r.refused.contains_key(reason), "{reason}: {r:?}");
    }
}

#[test]
fn command() {
    let r = fuzz(Target::Command);
    for reason in ["not_finite", "out_of_order", "version"] {
        assert!(r.refused.contains_key(reason), "{reason}: {r:?}");
    }
}

#[test]
fn status() {
    fuzz(Target::Status);
}

#[test]
fn estop() {
    let r = fuzz(Target::Estop);
    assert!(r.refused.contains_key("version"), "{r:?}");
}

#[test]
fn sim_sensors() {
    let r = fuzz(Target::SimSensors);
    assert!(r.refused.contains_key("bad_sample"), "{r:?}");
}

#[test]
fn sim_torque() {
    let r = fuzz(Target::SimTorque);
    for reason in ["not_finite", "size"] {
        assert!(r.refused.contains_key(reason), "{reason}: {r:?}");
    }
}
