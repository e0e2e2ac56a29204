//! Where the shipped configuration is, and temporary output folders.

use std::path::PathBuf;

/// The workspace's root folder.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A file under `config/`, e.g. `config("arms/ur5.toml")`.
pub fn config(rel: &str) -> PathBuf {
    root().join("config").join(rel)
}

/// A shipped scenario by name (`config/scenarios/NAME.toml`).
pub fn scenario(name: &str) -> PathBuf {
    config(&format!("scenarios/{name}.toml"))
}

/// A fresh, empty folder under the system's temporary directory, named after the test
/// and this process.
pub fn temp_out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("coop-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("creating a temporary folder");
    d
}
