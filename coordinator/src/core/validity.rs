//! How long each arm's commands stay valid: a command's deadline is the sample time
//! of the state it answers plus this (agent clock). Fixed (`--command-validity`), or
//! measured from the arm's link: its round trip — from the states' echo of the last
//! command accepted *or refused*, so a link whose every command expires still has
//! its round trip measured — its jitter, and how often a round trip completes.
//!
//! The measured rule (`docs/protocol.md`, coordinator rule 8):
//!   V = rtt + 4·jitter + agent processing + (n + 1)·T
//! bounded by the scenario's `[agent] command_validity` below and
//! `max_command_validity` above, with n the number of periods in a row without a
//! completed round trip that happens with probability at most 10⁻⁴ per period,
//! n = ⌈ln 10⁻⁴ / ln(1 − delivery)⌉, delivery the measured fraction of states that
//! echo a new command. A command answering sample k then covers the gap until the
//! answer to sample k + n arrives: the agent stays `following` through the link's
//! ordinary delay and loss, and a safe entry is the rare gap the rule accepts.

use crate::core::arms::ArmLink;

/// The chance per period, at most, that a gap in the commands outlasts the validity.
pub const GAP_RISK: f64 = 1e-4;

/// Longest gap the rule covers, periods (a link delivering almost nothing is not one
/// to ride through).
pub const MAX_GAP_PERIODS: u64 = 50;

/// How the coordinator sets its commands' validity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Validity {
    /// Every command valid this long after its state's sample time, ns.
    Fixed(u64),
    /// From each arm's measured link (the rule above), within [min_ns, max_ns].
    Measured {
        /// The floor: `[agent] command_validity`.
        min_ns: u64,
        /// The ceiling: `[agent] max_command_validity` (the agents refuse longer).
        max_ns: u64,
    },
}

impl Validity {
    /// The validity of the next command to the arm of `link`, ns.
    pub fn for_link(&self, link: &ArmLink, period_ns: u64) -> u64 {
        match *self {
            Validity::Fixed(v) => v,
            Validity::Measured { min_ns, max_ns } => {
                let Some(rtt) = link.rtt_ns else {
                    // Nothing measured yet: the floor. A link slower than it refuses
                    // these first commands, and their refusals carry its round trip.
                    return min_ns;
                };
                let gap = gap_periods(link.delivery) + 1;
                let v = rtt
                    + 4.0 * link.rtt_jitter_ns
                    + link.processing_ns as f64
                    + (gap * period_ns) as f64;
                (v.max(0.0) as u64).clamp(min_ns, max_ns.max(min_ns))
            }
        }
    }

    /// The smallest validity this rule gives, ns.
    pub fn floor_ns(&self) -> u64 {
        match *self {
            Validity::Fixed(v) => v,
            Validity::Measured { min_ns, .. } => min_ns,
        }
    }
}

/// Periods in a row without a completed round trip that happen with probability at
/// most [`GAP_RISK`] per period when each completes with probability `delivery`.
pub fn gap_periods(delivery: f64) -> u64 {
    let miss = (1.0 - delivery).clamp(0.0, 1.0);
    if miss <= GAP_RISK {
        return 1;
    }
    if miss >= 0.95 {
        return MAX_GAP_PERIODS;
    }
    let n = (GAP_RISK.ln() / miss.ln()).ceil();
    (n as u64).clamp(1, MAX_GAP_PERIODS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(rtt_ms: f64, jitter_ms: f64, delivery: f64) -> ArmLink {
        let mut l = ArmLink::new();
        l.rtt_ns = Some(rtt_ms * 1e6);
        l.rtt_jitter_ns = jitter_ms * 1e6;
        l.delivery = delivery;
        l
    }

    const MEASURED: Validity = Validity::Measured {
        min_ns: 3_000_000,
        max_ns: 100_000_000,
    };

    #[test]
    fn the_gap_grows_with_the_loss_and_is_bounded() {
        assert_eq!(gap_periods(1.0), 1);
        // 0.36^10 < 10⁻⁴ < 0.36^9: 20 % loss each way.
        assert_eq!(gap_periods(0.64), 10);
        // 36 % each way (drop-out 0.2 and drop-in 0.2 on both ends).
        assert_eq!(gap_periods(0.41), 18);
        assert_eq!(gap_periods(0.01), MAX_GAP_PERIODS);
        for d in [0.999, 0.9, 0.5, 0.2] {
            let n = gap_periods(d) as i32;
            assert!((1.0 - d).powi(n) <= GAP_RISK * 1.0001, "{d}: {n}");
            assert!(n == 1 || (1.0 - d).powi(n - 1) > GAP_RISK, "{d}: {n}");
        }
    }

    #[test]
    fn a_slow_link_gets_a_validity_past_its_round_trip_and_a_fast_one_the_floor() {
        // 2 ms each way: 4 ms round trip, a little jitter, no loss.
        let v = MEASURED.for_link(&link(4.0, 0.1, 1.0), 1_000_000);
        assert_eq!(v, 6_400_000);
        // Loopback: the floor.
        assert_eq!(
            MEASURED.for_link(&link(0.2, 0.05, 1.0), 1_000_000),
            3_000_000
        );
        // Nothing measured: the floor.
        assert_eq!(MEASURED.for_link(&ArmLink::new(), 1_000_000), 3_000_000);
        // A long trip with much loss: the ceiling.
        assert_eq!(
            MEASURED.for_link(&link(90.0, 5.0, 0.5), 1_000_000),
            100_000_000
        );
        // Fixed is fixed.
        let fixed = Validity::Fixed(1_000_000);
        assert_eq!(fixed.for_link(&link(4.0, 0.1, 1.0), 1_000_000), 1_000_000);
    }
}
