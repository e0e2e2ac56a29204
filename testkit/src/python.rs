//! The Pythons that test-time helpers run in: the ROS 2 tools that are not ours
//! (`rosbags`, `zenoh-ros2-sdk`: `$COOP_PYTHON`, else the virtual environment
//! `scripts/py-ros.sh` makes in `target/py-ros`), and the FR3 simulator
//! (`franka-sim`: `$COOP_FRANKA_PYTHON`, else `target/franka-sim` from
//! `scripts/franka-sim-test.sh`).

use std::path::PathBuf;
use std::process::Command;

/// The ROS 2 tools' Python, when it exists and imports every one of `modules`.
pub fn with_modules(modules: &[&str]) -> Option<PathBuf> {
    venv_with("COOP_PYTHON", "target/py-ros", modules)
}

/// The FR3 simulator's Python, when it exists and imports `franka_sim`.
pub fn franka_sim() -> Option<PathBuf> {
    venv_with("COOP_FRANKA_PYTHON", "target/franka-sim", &["franka_sim"])
}

/// `$var`, else the virtual environment `venv` (relative to the repository), when it
/// imports every one of `modules`.
pub fn venv_with(var: &str, venv: &str, modules: &[&str]) -> Option<PathBuf> {
    let python = std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::paths::root().join(venv).join("bin/python"));
    let imports = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    let ok = Command::new(&python)
        .args(["-c", &imports])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(python)
}
