//! A process's JSON summary (`--summary FILE`), read back.

use std::path::Path;

/// Reads and parses `path`, panicking with the file named when it cannot.
pub fn read<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}
