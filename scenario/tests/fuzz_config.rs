//! Bad scenario files never panic the loader: every mutation of a shipped scenario
//! (lines dropped or duplicated, numbers replaced by NaN, infinities, negatives,
//! zeros or huge values, strings garbled, the text truncated) either loads or fails
//! with an error that names the file.

use std::path::PathBuf;

use coop_scenario::Scenario;
use proptest::prelude::*;

fn shipped(name: &str) -> (String, PathBuf) {
    let path = coop_testkit::paths::scenario(name);
    (std::fs::read_to_string(&path).unwrap(), path)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_load_or_fail_with_the_file_named(
        which in 0usize..3,
        ops in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..6),
    ) {
        let name = ["two-arm-carry", "three-arm-carry", "two-arm-model-error"][which];
        let (text, path) = shipped(name);
        let bad = coop_testkit::mutate::mutate_lines(&text, &ops);
        match Scenario::parse(&bad, &path) {
            Ok(s) => {
                // Whatever loads is usable: finite timing and as many arms as it says.
                prop_assert!(s.control_period_ns > 0 && s.duration.is_finite());
                prop_assert_eq!(s.arms.len(), s.coordinator_config().grasp_offsets.len());
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains(&path.display().to_string()), "{}", msg);
            }
        }
    }
}
