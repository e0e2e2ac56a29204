//! Bad arm model files never panic the loaders: every mutation of a shipped model
//! (DH TOML and URDF: lines dropped or repeated, numbers replaced by NaN, infinities,
//! negatives, zeros or huge values, lines cut short) either loads into a model whose
//! dynamics can be evaluated without panicking, or fails with an error naming the
//! file.

use std::path::PathBuf;

use arm_dynamics::{ArmDynamics, parse_dh, parse_urdf};
use proptest::prelude::*;

fn shipped(name: &str) -> (String, PathBuf) {
    let path = coop_testkit::paths::config(&format!("arms/{name}"));
    (std::fs::read_to_string(&path).unwrap(), path)
}

/// A loaded model's dynamics at rest and at a random-ish configuration: results or
/// errors, never a panic.
fn exercise(model: arm_dynamics::ArmModel) {
    let n = model.dof();
    let mut arm = ArmDynamics::new(model);
    for q in [vec![0.0; n], (0..n).map(|i| 0.3 * i as f64 - 0.5).collect()] {
        if arm.update(&q, &vec![0.1; n]).is_ok() {
            let _ = arm.task_space();
            let _ = arm.gravity_torques();
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn mutated_dh_models_load_or_fail_naming_the_file(
        ops in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..6)
    ) {
        for name in ["ur5.toml", "puma560.toml", "panda.toml"] {
            let (text, path) = shipped(name);
            match parse_dh(&coop_testkit::mutate::mutate_lines(&text, &ops), &path) {
                Ok(model) => exercise(model),
                Err(e) => prop_assert!(e.to_string().contains(name), "{}", e),
            }
        }
    }

    #[test]
    fn mutated_urdf_models_load_or_fail_naming_the_file(
        ops in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..6)
    ) {
        let (text, path) = shipped("ur5.urdf");
        match parse_urdf(&coop_testkit::mutate::mutate_lines(&text, &ops), &path, None, "tool0") {
            Ok(model) => exercise(model),
            Err(e) => prop_assert!(e.to_string().contains("ur5.urdf"), "{}", e),
        }
    }
}
