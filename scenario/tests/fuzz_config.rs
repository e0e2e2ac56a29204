//! Bad scenario files never panic the loader: every mutation of a shipped scenario
//! (lines dropped or duplicated, numbers replaced by NaN, infinities, negatives,
//! zeros or huge values, strings garbled, the text truncated) either loads or fails
//! with an error that names the file.

use std::path::{Path, PathBuf};

use coop_scenario::Scenario;
use proptest::prelude::*;

fn shipped(name: &str) -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenarios")
        .join(format!("{name}.toml"));
    (std::fs::read_to_string(&path).unwrap(), path)
}

const NUMBERS: [&str; 8] = [
    "nan", "inf", "-inf", "-1.0", "0.0", "1e308", "-1e-300", "\"x\"",
];

fn mutate(text: &str, ops: &[(u8, usize, usize)]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for &(op, a, b) in ops {
        if lines.is_empty() {
            break;
        }
        let i = a % lines.len();
        match op % 5 {
            0 => {
                lines.remove(i);
            }
            1 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            2 => {
                // Replace the first number on the line.
                let l = &lines[i];
                if let Some(start) = l.find(|c: char| c.is_ascii_digit()) {
                    let end = l[start..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                        .map_or(l.len(), |e| start + e);
                    lines[i] =
                        format!("{}{}{}", &l[..start], NUMBERS[b % NUMBERS.len()], &l[end..]);
                }
            }
            3 => {
                let l = &mut lines[i];
                let cut = b % (l.chars().count() + 1);
                *l = l.chars().take(cut).collect();
            }
            _ => {
                lines[i] = lines[i].replace('"', "\"../nowhere/");
            }
        }
    }
    lines.join("\n")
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
        let bad = mutate(&text, &ops);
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
