//! Refused messages, counted per reason and logged without flooding: the first of
//! each reason in full, then at most one line per reason and second with the count
//! since. A process's summary carries the counts.

use std::collections::BTreeMap;

/// How often a reason already logged is logged again (with its count), ns.
const RELOG_NS: u64 = 1_000_000_000;

#[derive(Debug, Clone, Default)]
struct Reason {
    count: u64,
    logged_count: u64,
    logged_at_ns: Option<u64>,
}

/// Counts of refused messages per reason for one process.
#[derive(Debug, Clone)]
pub struct Refusals {
    who: String,
    reasons: BTreeMap<&'static str, Reason>,
}

impl Refusals {
    /// Refusals of process `who` (prefix of its log lines).
    pub fn new(who: impl Into<String>) -> Self {
        Self {
            who: who.into(),
            reasons: BTreeMap::new(),
        }
    }

    /// Counts one refusal of reason `kind` at `now_ns`, and logs it (to stderr) when
    /// it is the first of its reason or a second has passed since that reason's last
    /// line. Returns whether it logged.
    pub fn refuse(
        &mut self,
        now_ns: u64,
        kind: &'static str,
        detail: &dyn std::fmt::Display,
    ) -> bool {
        let r = self.reasons.entry(kind).or_default();
        r.count += 1;
        let due = r
            .logged_at_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= RELOG_NS);
        if !due {
            return false;
        }
        let since = r.count - r.logged_count;
        if r.logged_at_ns.is_none() {
            eprintln!("{}: refused ({kind}): {detail}", self.who);
        } else {
            eprintln!(
                "{}: refused ({kind}) {since} times in the last {:.1} s, latest: {detail}",
                self.who,
                now_ns.saturating_sub(r.logged_at_ns.unwrap_or(0)) as f64 * 1e-9
            );
        }
        r.logged_count = r.count;
        r.logged_at_ns = Some(now_ns);
        true
    }

    /// Refusals so far, all reasons.
    pub fn total(&self) -> u64 {
        self.reasons.values().map(|r| r.count).sum()
    }

    /// Refusals so far per reason.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        self.reasons
            .iter()
            .map(|(k, r)| (k.to_string(), r.count))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_every_refusal_and_logs_each_reason_at_most_once_a_second() {
        let mut r = Refusals::new("test");
        let mut logged = 0;
        for i in 0..3000u64 {
            // One refusal per millisecond for 3 s, two reasons.
            let kind = if i % 3 == 0 {
                "not_finite"
            } else {
                "out_of_order"
            };
            logged += r.refuse(i * 1_000_000, kind, &format_args!("message {i}")) as u32;
        }
        assert_eq!(r.total(), 3000);
        assert_eq!(r.counts()["not_finite"], 1000);
        assert_eq!(r.counts()["out_of_order"], 2000);
        // First of each reason, then once per second each: 3 lines per reason.
        assert_eq!(logged, 6);
    }
}
