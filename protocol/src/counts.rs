//! Refusals counted per reason: every receiver of protocol messages keeps them, with
//! the stable `kind()` names of the errors (`out_of_order`, `expired`, `not_finite`…).

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

/// Counts per reason, for a handful of fixed reasons (no allocation once every
/// reason has been seen; the first time of each may allocate). Serialised as a map
/// from reason to count, in the order first seen; read back, the reasons are owned.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReasonCounts(Vec<(Cow<'static, str>, u64)>);

impl Serialize for ReasonCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.iter())
    }
}

impl<'de> Deserialize<'de> for ReasonCounts {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let map = std::collections::BTreeMap::<String, u64>::deserialize(d)?;
        Ok(Self(
            map.into_iter().map(|(k, n)| (Cow::Owned(k), n)).collect(),
        ))
    }
}

impl ReasonCounts {
    /// Adds one to `reason`.
    pub fn add(&mut self, reason: &'static str) {
        match self.0.iter_mut().find(|(r, _)| r == reason) {
            Some((_, n)) => *n += 1,
            None => self.0.push((Cow::Borrowed(reason), 1)),
        }
    }
    /// The count of `reason`.
    pub fn get(&self, reason: &str) -> u64 {
        self.0
            .iter()
            .find(|(r, _)| r == reason)
            .map_or(0, |(_, n)| *n)
    }
    /// All of them.
    pub fn total(&self) -> u64 {
        self.0.iter().map(|(_, n)| n).sum()
    }
    /// Every reason with its count, in the order first seen.
    pub fn iter(&self) -> impl Iterator<Item = (&str, u64)> + '_ {
        self.0.iter().map(|(r, n)| (r.as_ref(), *n))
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
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(json, r#"{"expired":2,"out_of_order":1}"#);
        let back: super::ReasonCounts = serde_json::from_str(&json).unwrap();
        assert_eq!((back.get("expired"), back.total()), (2, 3));
    }
}
