//! Bad arm model files never panic the loaders: every mutation of a shipped model
//! (DH TOML and URDF: lines dropped or repeated, numbers replaced by NaN, infinities,
//! negatives, zeros or huge values, lines cut short) either loads into a model whose
//! dynamics can be evaluated without panicking, or fails with an error naming the
//! file.

use std::path::{Path, PathBuf};

use arm_dynamics::{ArmDynamics, parse_dh, parse_urdf};
use proptest::prelude::*;

fn shipped(name: &str) -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/arms")
        .join(name);
    (std::fs::read_to_string(&path).unwrap(), path)
}

const BAD: [&str; 9] = [
    "nan", "inf", "-inf", "-1.0", "0.0", "1e308", "-1e-300", "1e-300", "x",
];

/// Applies `ops` (kind, line, choice) to the text's lines.
fn mangle(text: &str, ops: &[(u8, usize, usize)]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for &(kind, at, choice) in ops {
        if lines.is_empty() {
            break;
        }
        let i = at % lines.len();
        match kind % 4 {
            0 => {
                lines.remove(i);
            }
            1 => {
                let copy = lines[i].clone();
                lines.insert(i, copy);
            }
            2 => {
                // The n-th number on the line becomes a bad value.
                let line = &lines[i];
                let starts: Vec<usize> = line
                    .char_indices()
                    .filter(|&(k, c)| {
                        c.is_ascii_digit()
                            && (k == 0 || !line.as_bytes()[k - 1].is_ascii_alphanumeric())
                    })
                    .map(|(k, _)| k)
                    .collect();
                if let Some(&start) = starts.get(choice % starts.len().max(1)) {
                    let end = line[start..]
                        .find(|c: char| !(c.is_ascii_digit() || ".e-".contains(c)))
                        .map_or(line.len(), |e| start + e);
                    lines[i] = format!(
                        "{}{}{}",
                        &line[..start],
                        BAD[choice % BAD.len()],
                        &line[end..]
                    );
                }
            }
            _ => {
                let cut = choice % (lines[i].len() + 1);
                let keep: String = lines[i].chars().take(cut).collect();
                lines[i] = keep;
            }
        }
    }
    lines.join("\n")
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
            match parse_dh(&mangle(&text, &ops), &path) {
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
        match parse_urdf(&mangle(&text, &ops), &path, None, "tool0") {
            Ok(model) => exercise(model),
            Err(e) => prop_assert!(e.to_string().contains("ur5.urdf"), "{}", e),
        }
    }
}
