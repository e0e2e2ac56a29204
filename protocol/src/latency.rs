//! Latency histograms of fixed size: 1 µs bins up to 50 ms, then one overflow bin
//! (with the maximum kept exactly), so a process can run for hours at 1 kHz without
//! its statistics growing.

use serde::{Deserialize, Serialize};

const BINS: usize = 50_000;

/// A histogram of durations.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    bins: Vec<u32>,
    overflow: u64,
    count: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            overflow: 0,
            count: 0,
            max_ns: 0,
        }
    }
}

/// Percentiles of a histogram, µs (NaN when it is empty).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    /// Samples.
    pub count: u64,
    /// Median, µs (NaN without samples; JSON writes it as null).
    #[serde(deserialize_with = "nan_if_null")]
    pub p50_us: f64,
    /// 99th percentile, µs.
    #[serde(deserialize_with = "nan_if_null")]
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    #[serde(deserialize_with = "nan_if_null")]
    pub p999_us: f64,
    /// Largest, µs.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_us: f64,
}

/// Reads back what JSON made of a NaN (null): a summary without samples, e.g. the
/// round trip of an arm that never accepted a command.
pub fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Histogram {
    /// Adds one duration.
    pub fn record(&mut self, ns: u64) {
        let us = (ns / 1000) as usize;
        match self.bins.get_mut(us) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Adds every sample of `other`.
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            *a = a.saturating_add(*b);
        }
        self.overflow += other.overflow;
        self.count += other.count;
        self.max_ns = self.max_ns.max(other.max_ns);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p`-quantile (0…1), µs, at the middle of its bin; the maximum for samples
    /// past the last bin.
    pub fn quantile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = ((self.count as f64 * p).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (us, &n) in self.bins.iter().enumerate() {
            seen += n as u64;
            if seen >= rank {
                return us as f64 + 0.5;
            }
        }
        self.max_ns as f64 * 1e-3
    }

    /// p50, p99, p99.9 and the maximum.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            p999_us: self.quantile_us(0.999),
            max_us: if self.count == 0 {
                f64::NAN
            } else {
                self.max_ns as f64 * 1e-3
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_summary_reads_back_from_json() {
        let empty = Histogram::default().summary();
        assert_eq!(empty.count, 0);
        let json = serde_json::to_string(&empty).unwrap();
        assert!(json.contains("\"p50_us\":null"), "{json}");
        let back: LatencySummary = serde_json::from_str(&json).unwrap();
        assert!(back.p50_us.is_nan() && back.max_us.is_nan());
    }

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = Histogram::default();
        for us in 1..=1000u64 {
            h.record(us * 1000 + 200);
        }
        h.record(80_000_000); // 80 ms: past the bins
        let s = h.summary();
        assert_eq!(s.count, 1001);
        assert!((s.p50_us - 501.5).abs() < 1.01, "{s:?}");
        assert!((s.p99_us - 991.5).abs() < 1.01, "{s:?}");
        assert_eq!(s.max_us, 80_000.0);
        assert_eq!(h.quantile_us(1.0), 80_000.0);
        let mut m = Histogram::default();
        m.merge(&h);
        m.merge(&h);
        assert_eq!(m.count(), 2002);
        assert!((m.quantile_us(0.5) - s.p50_us).abs() < 1.01);
        assert!(Histogram::default().summary().p50_us.is_nan());
    }
}
