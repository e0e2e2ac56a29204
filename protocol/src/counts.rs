//! Refusals counted per reason: every receiver of protocol messages keeps them, with
//! the stable `kind()` names of the errors (`out_of_order`, `expired`, `not_finite`…).

/// Counts per reason, for a handful of fixed reasons (no allocation once every
/// reason has been seen; the first time of each may allocate).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReasonCounts(Vec<(&'static str, u64)>);

impl ReasonCounts {
    /// Adds one to `reason`.
    pub fn add(&mut self, reason: &'static str) {
        match self.0.iter_mut().find(|(r, _)| *r == reason) {
            Some((_, n)) => *n += 1,
            None => self.0.push((reason, 1)),
        }
    }
    /// The count of `reason`.
    pub fn get(&self, reason: &str) -> u64 {
        self.0
            .iter()
            .find(|(r, _)| *r == reason)
            .map_or(0, |(_, n)| *n)
    }
    /// All of them.
    pub fn total(&self) -> u64 {
        self.0.iter().map(|(_, n)| n).sum()
    }
    /// Every reason with its count, in the order first seen.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        self.0.iter().copied()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_each_reason_apart() {
        let mut c = super::ReasonCounts::default();
        c.add("expired");
        c.add("out_of_order");
        c.add("expired");
        assert_eq!(c.get("expired"), 2);
        assert_eq!(c.get("out_of_order"), 1);
        assert_eq!(c.get("wrong_arm"), 0);
        assert_eq!(c.total(), 3);
        assert_eq!(c.iter().next(), Some(("expired", 2)));
    }
}
