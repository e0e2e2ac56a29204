//! The machine the real-time tests run on: they take it in turn, and a canary says
//! whether it stalled while they ran.
//!
//! The canary is a thread of the test harness — not of the code under test — on each
//! CPU (pinned), that asks for a 1 ms timer, 1000 times a second, and measures how late
//! each wake-up comes. It runs on SCHED_FIFO priority 50, above the cell's processes
//! (20), so the cell's own CPU use cannot delay it: what delays it is the host (a
//! hypervisor descheduling the virtual CPU, interrupts, the kernel), which delays the
//! cell too. One per CPU because such stalls hit one CPU at a time: a single canary
//! saw one stall while the cell, on the other core, had four holds. Without the
//! privilege it runs at normal priority and says so.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Real-time cells share this machine's cores: the tests of one binary take it in
/// turn. Hold the guard for the whole test; a failed test does not poison it.
pub fn one_cell_at_a_time() -> MutexGuard<'static, ()> {
    static MACHINE: Mutex<()> = Mutex::new(());
    MACHINE.lock().unwrap_or_else(|p| p.into_inner())
}

/// How late the canary's timer woke during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanaryReport {
    /// Wake-ups measured.
    pub wakes: u64,
    /// Median lateness, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Wake-ups more than 1 ms late.
    pub over_1ms: u64,
    /// Stalls: wake-ups 4 ms or more late.
    pub stalls: u64,
    /// The canary ran on SCHED_FIFO (else at normal priority).
    pub realtime: bool,
}

impl CanaryReport {
    /// A quiet machine: under 0.5 % of wake-ups more than a period (1 ms) late, and at
    /// most [`CanaryReport::STALLS_RIDDEN_OUT`] stalls of 4 ms or more (half of an
    /// agent's way to safe mode: validity 3 ms + hold 5 ms). The error RMS of a cell
    /// rides out a few stalls (launches under a release build on both cores with one
    /// or two 8–24 ms stalls kept their 1 mm / 2 N bounds), while a host that stalls
    /// all the time does not let any software keep them (499 late world cycles with
    /// 11 ms stalls gave a clean launch 1.4–3.5 N RMS). Counts of holds and safe
    /// entries do not ride them out — the same runs had 3–4 of each, the canary seeing
    /// only the stalls of the core it ran on: see [`CanaryReport::steady`].
    pub fn quiet(&self) -> bool {
        (self.over_1ms as f64) < 0.005 * self.wakes.max(1) as f64
            && self.stalls <= Self::STALLS_RIDDEN_OUT
    }

    /// Quiet, and without a single stall: for bounds a stall at the wrong moment breaks
    /// by itself (how fast the cell reacts to a kill).
    pub fn steady(&self) -> bool {
        self.quiet() && self.stalls == 0
    }

    /// Stalls of 4 ms or more a quiet machine may have had.
    pub const STALLS_RIDDEN_OUT: u64 = 3;

    /// What the canary saw, in one line.
    pub fn verdict(&self) -> String {
        format!(
            "canary ({}): {} wakes, late p50 {:.0} µs, p99 {:.0} µs, max {:.1} ms, {} over 1 ms, {} stalls of 4 ms or more",
            if self.realtime {
                "SCHED_FIFO 50"
            } else {
                "normal priority"
            },
            self.wakes,
            self.p50_us,
            self.p99_us,
            self.max_us * 1e-3,
            self.over_1ms,
            self.stalls
        )
    }
}

/// The running canary; [`Canary::stop`] ends it and reports.
pub struct Canary {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<(Vec<u64>, bool)>>,
}

/// Pins the calling thread to `cpu` (best effort).
fn pin(cpu: usize) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays inside it for
    // cpu < CPU_SETSIZE; sched_setaffinity(0) is the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu % libc::CPU_SETSIZE as usize, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

/// Puts the calling thread on SCHED_FIFO at `priority`; whether it worked.
fn realtime(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: the calling thread's own scheduling, a valid parameter.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

impl Canary {
    /// Starts measuring, one thread per CPU.
    pub fn start() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = (0..cpus)
            .map(|cpu| {
                let flag = stop.clone();
                std::thread::Builder::new()
                    .name(format!("canary-{cpu}"))
                    .spawn(move || {
                        pin(cpu);
                        let rt = realtime(50);
                        (measure(&flag), rt)
                    })
                    .expect("starting a canary thread")
            })
            .collect();
        Self { stop, threads }
    }

    /// Stops measuring and reports (all CPUs together).
    pub fn stop(self) -> CanaryReport {
        self.stop.store(true, Ordering::Relaxed);
        let mut all = Vec::new();
        let mut rt = true;
        for t in self.threads {
            let (late, r) = t.join().expect("a canary thread panicked");
            all.extend(late);
            rt &= r;
        }
        report(all, rt)
    }
}

/// Wakes every millisecond until `stop`; each wake-up's lateness, ns.
fn measure(stop: &AtomicBool) -> Vec<u64> {
    let period = Duration::from_millis(1);
    let start = Instant::now();
    let mut late_ns: Vec<u64> = Vec::with_capacity(120_000);
    let mut k = 1u32;
    while !stop.load(Ordering::Relaxed) && late_ns.len() < 600_000 {
        let due = start + period * k;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let late = Instant::now().saturating_duration_since(due);
        late_ns.push(late.as_nanos() as u64);
        // After a stall, the next wake-up is the next period from now.
        k += 1 + (late.as_nanos() / period.as_nanos()) as u32;
    }
    late_ns
}

fn report(mut late_ns: Vec<u64>, realtime: bool) -> CanaryReport {
    late_ns.sort_unstable();
    let q = |p: f64| {
        late_ns
            .get(((late_ns.len() as f64 - 1.0) * p).round() as usize)
            .map_or(0.0, |&v| v as f64 * 1e-3)
    };
    CanaryReport {
        wakes: late_ns.len() as u64,
        p50_us: q(0.5),
        p99_us: q(0.99),
        max_us: late_ns.last().map_or(0.0, |&v| v as f64 * 1e-3),
        over_1ms: late_ns.iter().filter(|&&v| v > 1_000_000).count() as u64,
        stalls: late_ns.iter().filter(|&&v| v >= 4_000_000).count() as u64,
        realtime,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_canary_measures_its_wakes_and_judges_stalls() {
        let c = Canary::start();
        std::thread::sleep(Duration::from_millis(200));
        let r = c.stop();
        assert!(r.wakes > 100, "{r:?}");
        assert!(r.p50_us <= r.p99_us && r.p99_us <= r.max_us, "{r:?}");
        let stalled = CanaryReport {
            wakes: 1000,
            over_1ms: 4,
            stalls: 4,
            max_us: 11_000.0,
            ..r
        };
        assert!(!stalled.quiet(), "four stalls of 4 ms or more");
        let once = CanaryReport {
            wakes: 1000,
            over_1ms: 1,
            stalls: 1,
            max_us: 19_000.0,
            ..r
        };
        assert!(once.quiet(), "one stall is ridden out");
        let often_late = CanaryReport {
            wakes: 1000,
            over_1ms: 10,
            stalls: 0,
            max_us: 1500.0,
            ..r
        };
        assert!(!often_late.quiet());
        let quiet = CanaryReport {
            wakes: 1000,
            over_1ms: 1,
            stalls: 0,
            max_us: 1500.0,
            ..r
        };
        assert!(quiet.quiet());
    }
}
