//! Child processes of a test: they die with it (even on a panic or `kill -9`), and
//! each writes its output to a log file whose tail a failing test can show.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// A child process with its log.
pub struct Spawned {
    /// The process.
    pub child: Child,
    /// Its stdout and stderr.
    pub log: PathBuf,
}

impl Spawned {
    /// Starts `exe args…`, its output to `log`.
    pub fn start(exe: impl AsRef<Path>, args: &[String], log: &Path) -> Self {
        let file = std::fs::File::create(log)
            .unwrap_or_else(|e| panic!("creating {}: {e}", log.display()));
        let err = file.try_clone().expect("a second handle on the log");
        let mut cmd = Command::new(exe.as_ref());
        cmd.args(args)
            .stdout(Stdio::from(file))
            .stderr(Stdio::from(err));
        let child = coop_nodes::child::die_with_parent(&mut cmd)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", exe.as_ref().display()));
        Self {
            child,
            log: log.to_path_buf(),
        }
    }

    /// The last `n` lines of its log.
    pub fn log_tail(&self, n: usize) -> String {
        log_tail(&self.log, n)
    }

    /// Asks it to stop (SIGTERM), as Ctrl-C would.
    pub fn terminate(&self) {
        // SAFETY: kill on a child's own pid.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
    }
}

/// The last `n` lines of a log file ("" when unreadable).
pub fn log_tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}
