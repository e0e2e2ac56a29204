//! coop's Zenoh processes. Each binary is a thin shell: it reads the scenario, opens a
//! Zenoh session (`coop-link`), and moves messages and time in and out of a sans-IO
//! core (`arm_agent::AgentCore`, `coordinator::CoordinatorCore`).
//!
//! # Layout
//! - `src/bin/arm-agent.rs`: one arm's agent, driving the arm through a [`Driver`].
//! - `src/bin/coordinator.rs`: the coordinator at a fixed rate.
//! - [`clock`]: the process's monotonic clock in ns.
//! - [`Delayed`]: incoming messages held back by injected delay.

use std::collections::VecDeque;
use std::time::Instant;

/// The process's own monotonic clock.
pub mod clock {
    use std::sync::OnceLock;
    use std::time::Instant;

    fn origin() -> Instant {
        static ORIGIN: OnceLock<Instant> = OnceLock::new();
        *ORIGIN.get_or_init(Instant::now)
    }

    /// Nanoseconds since this process started its clock.
    pub fn now_ns() -> u64 {
        origin().elapsed().as_nanos() as u64
    }

    /// Sleeps until the clock reads `t_ns` (returns at once if it is past).
    pub fn sleep_until(t_ns: u64) {
        let now = now_ns();
        if t_ns > now {
            std::thread::sleep(std::time::Duration::from_nanos(t_ns - now));
        }
    }
}

/// Ends a process: success, or the error on one line and exit code 2.
pub fn exit_with(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// One sample of an arm: joint positions, joint velocities, and the wrist wrench
/// `[f; m]` on the end-effector in the end-effector frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSample {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Wrist wrench, end-effector frame.
    pub wrench: [f64; 6],
}

/// The hardware interface of one arm, as an agent sees it.
pub trait Driver {
    /// Waits for the arm's next sample (it paces the agent). `None` on timeout.
    fn next_sample(&mut self, timeout: std::time::Duration) -> anyhow::Result<Option<ArmSample>>;
    /// Applies joint torques until the next call.
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()>;
}

/// Messages held back until a release time (injected delay and jitter).
#[derive(Debug)]
pub struct Delayed<T> {
    queue: VecDeque<(Instant, T)>,
}

impl<T> Default for Delayed<T> {
    fn default() -> Self {
        Self {
            queue: VecDeque::new(),
        }
    }
}

impl<T> Delayed<T> {
    /// Holds `item` until `at`.
    pub fn push(&mut self, at: Instant, item: T) {
        let i = self
            .queue
            .iter()
            .position(|(t, _)| *t > at)
            .unwrap_or(self.queue.len());
        self.queue.insert(i, (at, item));
    }
    /// The next item whose time has come.
    pub fn pop_due(&mut self, now: Instant) -> Option<T> {
        if self.queue.front().is_some_and(|(t, _)| *t <= now) {
            self.queue.pop_front().map(|(_, x)| x)
        } else {
            None
        }
    }
}
