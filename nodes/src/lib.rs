//! coop's Zenoh processes. Each is a thin shell: it reads the scenario, opens a Zenoh
//! session (`coop-link`), and moves messages and time in and out of a sans-IO core
//! (`arm_agent::AgentCore`, `coordinator::CoordinatorCore`).
//!
//! # Layout
//! - [`agent`]: one arm's agent process ([`agent::run`]), driving the arm through a
//!   `coop_hardware::Driver`; the `arm-agent` binary and `sim agent` call it.
//! - [`coordinator`]: the cell's coordinator process ([`coordinator::run`]); the
//!   `coordinator` binary and `sim coordinator` call it.
//! - [`cell_clearance`]: `coop cell clearance`'s table of every pair at the start.
//! - [`driver`]: the out-of-process hardware boundary over Zenoh (`sim world` serves it).
//! - [`hardware`]: the driver a scenario names per arm, and the checks that it fits
//!   (the FR3's with the `franka` feature).
//! - [`refusals`]: refused messages counted per reason, logged without flooding.
//! - `task_service`: the coordinator's task queryables and its validation thread;
//!   [`task_journal`]: its journal of accepted tasks on disk, synced record by record.
//! - [`record`]: the coordinator's record (its core's inputs and outputs, and its
//!   set-up), shared with `sim run` and `sim launch`; `sim replay` reads it.
//! - [`ports`]: loopback endpoints for one machine's cell, away from the ports the
//!   kernel lends to outgoing connections.
//! - [`clock`], [`shutdown`]: the process's clock and its Ctrl-C/SIGTERM flag.
//! - [`realtime`], [`child`]: SCHED_FIFO for control processes; children that die
//!   with their launcher.

pub mod agent;
pub mod cell_clearance;
pub mod coordinator;
pub mod driver;
pub mod hardware;
pub mod path_timing;
pub mod ports;
pub mod record;
pub mod refusals;
pub mod task_journal;
mod task_service;

/// The process's own monotonic clock.
pub mod clock {
    use std::sync::OnceLock;
    use std::time::{Duration, Instant};

    fn origin() -> Instant {
        static ORIGIN: OnceLock<Instant> = OnceLock::new();
        *ORIGIN.get_or_init(Instant::now)
    }

    /// Nanoseconds since this process started its clock.
    pub fn now_ns() -> u64 {
        origin().elapsed().as_nanos() as u64
    }

    /// The instant at which the clock reads `t_ns`.
    pub fn instant_at(t_ns: u64) -> Instant {
        origin() + Duration::from_nanos(t_ns)
    }

    /// Sleeps until the clock reads `t_ns` (returns at once if it is past).
    pub fn sleep_until(t_ns: u64) {
        let now = now_ns();
        if t_ns > now {
            std::thread::sleep(Duration::from_nanos(t_ns - now));
        }
    }
}

pub use coop_link::shutdown;

/// Real-time scheduling for a control process.
pub mod realtime {
    /// Puts this process (and the threads it starts afterwards, Zenoh's included) on
    /// the SCHED_FIFO real-time policy at `priority` (1–99), as robot control
    /// processes run, so a busy machine cannot stall a control cycle for
    /// milliseconds. Without the privilege (CAP_SYS_NICE, or an rtprio limit) it says
    /// so once and the process runs at normal priority.
    pub fn elevate(name: &str, priority: Option<i32>) {
        let Some(p) = priority.filter(|&p| p > 0) else {
            return;
        };
        let param = libc::sched_param {
            sched_priority: p.min(99),
        };
        // SAFETY: sched_setscheduler on this process (pid 0) with a valid parameter.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r != 0 {
            eprintln!(
                "{name}: real-time priority {p} refused ({}); running at normal priority",
                std::io::Error::last_os_error()
            );
        }
    }

    /// Puts the calling thread back on the normal policy (SCHED_OTHER), for the
    /// background work of a real-time process (the coordinator's task validation)
    /// that must never preempt its control loop. Failing (it cannot, for a thread
    /// lowering itself) leaves the thread as it was.
    pub fn lower_this_thread() {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: sched_setscheduler on the calling thread (tid 0) with a valid
        // parameter for SCHED_OTHER.
        let _ = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    }
}

/// Child processes that do not outlive their parent.
pub mod child {
    use std::os::unix::process::CommandExt;
    use std::process::Command;

    /// Makes the child started by `cmd` get SIGKILL when the thread that starts it
    /// ends (Linux `PR_SET_PDEATHSIG`): a launcher or a test that dies, even by
    /// `kill -9` or a panic, leaves no cell processes behind to load the machine.
    pub fn die_with_parent(cmd: &mut Command) -> &mut Command {
        // SAFETY: prctl is async-signal-safe and touches only the child's own state.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            })
        }
    }
}

/// Ends a process: success, or the error on one line and exit code 2.
pub fn exit_with(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    let code = match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            2
        }
    };
    exit_now(code)
}

/// Leaves the process at once with `code`, once its output is flushed, without
/// running destructors or exit handlers. A control process's files (summary, record)
/// are complete when its run returns; what is left is Zenoh's runtime teardown, which
/// once aborted a coordinator that had finished (SIGABRT at exit, in CI; not
/// reproduced) — that must not turn a finished run into a failed one.
pub fn exit_now(code: i32) -> ! {
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // SAFETY: _exit ends the process; nothing runs after it.
    unsafe { libc::_exit(code) }
}

/// Writes `value` as pretty JSON to `path` (a process's `--summary`).
pub fn write_json<T: serde::Serialize>(path: &std::path::Path, value: &T) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::write(path, serde_json::to_string_pretty(value)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}
