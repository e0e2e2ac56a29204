//! The launched processes: spawned with their output in `logs/`, stopped with SIGTERM
//! (they stop at a cycle boundary, write their summary and close their session), killed
//! only if they do not stop in time.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;

/// One launched process.
pub struct Process {
    /// Its name (`world`, `coordinator`, `agent-0`…).
    pub name: String,
    /// Where its standard error and output go.
    pub log: PathBuf,
    child: Child,
    status: Option<ExitStatus>,
}

impl Process {
    /// Starts `exe args…` with its output in `log_dir/NAME.log`.
    pub fn spawn(name: &str, exe: &Path, args: &[String], log_dir: &Path) -> anyhow::Result<Self> {
        let log = log_dir.join(format!("{name}.log"));
        let file =
            std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let child = coop_nodes::child::die_with_parent(&mut Command::new(exe))
            .args(args)
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .spawn()
            .with_context(|| format!("starting {name} ({})", exe.display()))?;
        Ok(Self {
            name: name.to_string(),
            log,
            child,
            status: None,
        })
    }

    /// The OS process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its exit status if it has ended.
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Asks it to stop (SIGTERM).
    pub fn terminate(&mut self) {
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own child's pid with a valid signal number.
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Kills it at once (SIGKILL), as a crash would.
    pub fn kill(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
        }
    }

    /// Waits up to `timeout` for it to end, then kills it. Its exit status.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if let Some(s) = self.poll() {
                return s;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let s = self.child.wait().expect("waiting for a killed child");
        self.status = Some(s);
        s
    }

    /// The last `n` lines of its log.
    pub fn log_tail(&self, n: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        // Never leave a process behind.
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A TCP endpoint on a loopback port that was free a moment ago
/// ([`coop_nodes::ports::free_endpoint`]).
pub fn free_endpoint() -> anyhow::Result<String> {
    Ok(coop_nodes::ports::free_endpoint()?)
}
