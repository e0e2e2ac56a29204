//! Where a message's time goes inside one process, for `docs/performance.md`: from
//! its receipt in a Zenoh callback (Zenoh's thread) to the shell's handling of it on
//! the loop's thread (the *hand-off*: a channel and a wake-up — in the coordinator
//! also the state's decoding, done in the callback), then to the start of the
//! answer's publication (*compute*: the core, decoding where the shell does it,
//! encoding, and any other input taken in first), then to the end of that
//! publication (*publish*). One
//! process clock throughout, so the figures need no synchronised clocks.

use serde::{Deserialize, Serialize};

use coop_protocol::latency::{Histogram, LatencySummary};

/// Histograms of the three parts and of their sum.
#[derive(Debug, Clone, Default)]
pub struct PathTiming {
    hand_off: Histogram,
    compute: Histogram,
    publish: Histogram,
    total: Histogram,
}

/// The parts' percentiles (`metrics.json`, the coordinator's and agents' summaries).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathSummary {
    /// Callback → handled on the loop's thread.
    pub hand_off: LatencySummary,
    /// Handled → the answer's publication starts.
    pub compute: LatencySummary,
    /// The publication (`put`).
    pub publish: LatencySummary,
    /// Callback → publication done.
    pub total: LatencySummary,
}

/// The instants of one message's path, process clock, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PathInstants {
    /// Received in the callback.
    pub received_ns: u64,
    /// Handled by the shell.
    pub handled_ns: u64,
    /// The answer's publication started.
    pub put_ns: u64,
    /// It returned.
    pub done_ns: u64,
}

impl PathTiming {
    /// Adds one message's path.
    pub fn record(&mut self, p: PathInstants) {
        self.hand_off
            .record(p.handled_ns.saturating_sub(p.received_ns));
        self.compute.record(p.put_ns.saturating_sub(p.handled_ns));
        self.publish.record(p.done_ns.saturating_sub(p.put_ns));
        self.total.record(p.done_ns.saturating_sub(p.received_ns));
    }

    /// The percentiles.
    pub fn summary(&self) -> PathSummary {
        PathSummary {
            hand_off: self.hand_off.summary(),
            compute: self.compute.summary(),
            publish: self.publish.summary(),
            total: self.total.summary(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_add_up_to_the_total() {
        let mut t = PathTiming::default();
        for k in 0..100u64 {
            t.record(PathInstants {
                received_ns: 1_000_000,
                handled_ns: 1_000_000 + 20_000,
                put_ns: 1_000_000 + 20_000 + 5_000 + k * 10,
                done_ns: 1_000_000 + 20_000 + 5_000 + k * 10 + 30_000,
            });
        }
        let s = t.summary();
        assert_eq!(s.hand_off.count, 100);
        assert!((s.hand_off.p50_us - 20.0).abs() <= 1.0, "{:?}", s.hand_off);
        assert!((s.publish.p50_us - 30.0).abs() <= 1.0, "{:?}", s.publish);
        assert!((s.total.p50_us - 55.5).abs() <= 1.5, "{:?}", s.total);
    }
}
