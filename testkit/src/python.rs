//! The Python that test-time helpers run in (ROS 2 encoders and nodes that are not
//! ours: `rosbags`, `zenoh-ros2-sdk`): `$COOP_PYTHON`, else the virtual environment
//! `scripts/py-ros.sh` makes in `target/py-ros`.

use std::path::PathBuf;
use std::process::Command;

/// That Python, when it exists and imports every one of `modules`.
pub fn with_modules(modules: &[&str]) -> Option<PathBuf> {
    let python = std::env::var_os("COOP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::paths::root().join("target/py-ros/bin/python"));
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
