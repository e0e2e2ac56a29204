//! Every arm's round trips as a histogram (fixed size: a coordinator runs for hours
//! at 1 kHz without it growing), and the rule that says when they no longer fit the
//! commands' validity: an agent would keep refusing commands as expired.

use coop_protocol::latency::Histogram;

use crate::core::validity::Validity;

/// Round trips taken before the validity is judged against them (a second at 1 kHz),
/// and how often it is judged after that.
const JUDGED_AFTER: u64 = 1000;
const JUDGED_EVERY: u64 = 500;

/// Per arm, the round trips measured from echoed commands (refused commands' echoes
/// included: an expired command made the trip too).
#[derive(Debug, Clone)]
pub struct RoundTrips {
    per_arm: Vec<Histogram>,
    /// Per arm, its validity was found short (said once).
    warned: Vec<bool>,
}

/// An arm's round trip p99 leaves less than a period of its commands' validity
/// ([`Event::ValidityShort`](crate::core::events::Event::ValidityShort)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidityShort {
    /// The arm.
    pub arm: u16,
    /// Its round trip's 99th percentile, ns.
    pub p99_ns: u64,
    /// The validity its last command carried, ns.
    pub validity_ns: u64,
    /// The control period, ns.
    pub period_ns: u64,
    /// The validity is fixed by configuration (else measured, and at its ceiling).
    pub fixed: bool,
}

impl ValidityShort {
    /// What to do about it.
    pub fn remedy(&self) -> &'static str {
        if self.fixed {
            "the validity is fixed (--command-validity, agent.fixed_validity): raise it \
             above the round trip p99 plus a period, or leave it to the coordinator to measure"
        } else {
            "the measured validity is at its ceiling: raise agent.max_command_validity, \
             or mend the link"
        }
    }
}

impl std::fmt::Display for ValidityShort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "arm {}: round trip p99 {:.1} ms leaves less than a period ({:.1} ms) of the \
             {:.1} ms command validity; {}",
            self.arm,
            self.p99_ns as f64 * 1e-6,
            self.period_ns as f64 * 1e-6,
            self.validity_ns as f64 * 1e-6,
            self.remedy()
        )
    }
}

impl RoundTrips {
    /// Empty histograms for `k` arms.
    pub fn new(k: usize) -> Self {
        Self {
            per_arm: vec![Histogram::default(); k],
            warned: vec![false; k],
        }
    }

    /// Arm `arm`'s round trips.
    pub fn of(&self, arm: usize) -> &Histogram {
        &self.per_arm[arm]
    }

    /// Every arm's, in arm order.
    pub fn iter(&self) -> impl Iterator<Item = &Histogram> {
        self.per_arm.iter()
    }

    /// Takes in arm `arm`'s round-trip sample; after a second of samples (and every
    /// half second after), its p99 is judged against the validity its commands carry
    /// (`validity_ns`, set by `rule`): short by more than a period is said once per
    /// arm. A measured validity only falls short at its ceiling.
    pub fn record(
        &mut self,
        arm: usize,
        sample_ns: f64,
        (validity_ns, rule): (u64, Validity),
        period_ns: u64,
    ) -> Option<ValidityShort> {
        let h = self.per_arm.get_mut(arm)?;
        h.record(sample_ns.max(0.0) as u64);
        let n = h.count();
        if self.warned[arm] || n < JUDGED_AFTER || !n.is_multiple_of(JUDGED_EVERY) {
            return None;
        }
        let p99_ns = (h.quantile_us(0.99) * 1e3) as u64;
        if p99_ns + period_ns <= validity_ns {
            return None;
        }
        self.warned[arm] = true;
        Some(ValidityShort {
            arm: arm as u16,
            p99_ns,
            validity_ns,
            period_ns,
            fixed: matches!(rule, Validity::Fixed(_)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: u64 = 1_000_000;

    #[test]
    fn a_round_trip_past_the_validity_is_said_once_after_a_second() {
        let mut r = RoundTrips::new(2);
        let rule = Validity::Fixed(3_000_000);
        // 2.5 ms round trips + a 1 ms period > 3 ms.
        let said: Vec<_> = (0..3000)
            .filter_map(|_| r.record(1, 2.5e6, (3_000_000, rule), PERIOD))
            .collect();
        assert_eq!(said.len(), 1, "{said:?}");
        assert_eq!((said[0].arm, said[0].fixed), (1, true));
        assert!((said[0].p99_ns as f64 - 2.5005e6).abs() < 1e3, "{said:?}");
        assert!(said[0].to_string().contains("raise it"), "{}", said[0]);
        assert_eq!((r.of(1).count(), r.of(0).count()), (3000, 0));
    }

    #[test]
    fn a_round_trip_with_a_period_to_spare_is_not_said() {
        let mut r = RoundTrips::new(1);
        let rule = Validity::Measured {
            min_ns: 2_000_000,
            max_ns: 20_000_000,
        };
        assert!(
            (0..3000)
                .filter_map(|_| r.record(0, 1.9e6, (3_000_000, rule), PERIOD))
                .next()
                .is_none()
        );
        // Past it: the measured rule's remedy.
        let said = (0..1000)
            .filter_map(|_| r.record(0, 9e6, (3_000_000, rule), PERIOD))
            .next()
            .expect("said");
        assert!(!said.fixed && said.remedy().contains("ceiling"), "{said}");
    }
}
