//! The `[network]` section of a scenario: the simulated network between each agent
//! and the coordinator (used by `sim run` in simulated time; the Zenoh processes have
//! their own fault options). Everything defaults to an ideal network.

use serde::{Deserialize, Serialize};

/// Bursty loss (Gilbert–Elliott): a good and a bad state, each message moves between
/// them with these probabilities and is lost with the state's loss probability.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct BurstToml {
    /// P(good → bad) per message.
    pub enter: f64,
    /// P(bad → good) per message.
    pub leave: f64,
    /// Loss probability in the bad state (the good state uses `loss`).
    pub loss: f64,
}

/// One direction of every agent's link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LinkToml {
    /// Fixed one-way delay, s.
    pub delay: f64,
    /// Uniform extra delay in [0, jitter), s.
    pub jitter: f64,
    /// Independent loss probability per message.
    pub loss: f64,
    /// Bursty loss on top.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub burst: Option<BurstToml>,
    /// Probability that a message is held back one extra control period (reordering).
    pub reorder: f64,
    /// Probability that a message is delivered twice.
    pub duplicate: f64,
}

/// A scheduled outage of one arm's link, both directions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageToml {
    /// Arm index.
    pub arm: u16,
    /// Start, s (simulated time).
    pub at: f64,
    /// Length, s.
    pub duration: f64,
}

/// `[network]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkToml {
    /// Agent → coordinator.
    pub up: LinkToml,
    /// Coordinator → agent.
    pub down: LinkToml,
    /// Scheduled outages.
    pub outages: Vec<OutageToml>,
    /// Agent host clocks run ahead of the coordinator's by this, s (arm i: (i + 1)×).
    pub clock_offset: f64,
    /// Agent host clocks run fast by this, ppm (alternating sign over the arms).
    pub clock_drift_ppm: f64,
    /// The coordinator predicts each arm's state over its measured age (latency
    /// compensation, `docs/robustness.md`).
    pub compensation: bool,
    /// When the coordinator answers an arm (`"on-arrival"`, the default, or
    /// `"gathered"`: every arm at once when all states are in; `docs/protocol.md`,
    /// rule 0).
    pub answer: coordinator::Answering,
}

impl NetworkToml {
    /// Whether this is the ideal network (`sim run` then uses the ideal loop).
    pub fn is_ideal(&self) -> bool {
        *self == NetworkToml::default()
    }

    /// The first invalid field and why.
    pub fn check(&self) -> Result<(), (String, String)> {
        let prob = |v: f64| (0.0..=1.0).contains(&v);
        for (dir, l) in [("up", &self.up), ("down", &self.down)] {
            for (name, v) in [("delay", l.delay), ("jitter", l.jitter)] {
                if !(v.is_finite() && (0.0..10.0).contains(&v)) {
                    return Err((
                        format!("network.{dir}.{name}"),
                        format!("{v} s: must be in [0, 10) s"),
                    ));
                }
            }
            for (name, v) in [
                ("loss", l.loss),
                ("reorder", l.reorder),
                ("duplicate", l.duplicate),
            ] {
                if !prob(v) {
                    return Err((
                        format!("network.{dir}.{name}"),
                        format!("{v}: must be a probability in [0, 1]"),
                    ));
                }
            }
            if let Some(b) = l.burst
                && !(prob(b.enter) && prob(b.leave) && prob(b.loss))
            {
                return Err((
                    format!("network.{dir}.burst"),
                    "enter, leave and loss must be probabilities in [0, 1]".into(),
                ));
            }
        }
        if !(self.clock_offset.is_finite() && self.clock_offset >= 0.0) {
            return Err((
                "network.clock_offset".into(),
                format!("{} s: must be ≥ 0 (agent clocks ahead)", self.clock_offset),
            ));
        }
        if !(self.clock_drift_ppm.is_finite() && self.clock_drift_ppm.abs() < 1e4) {
            return Err((
                "network.clock_drift_ppm".into(),
                format!("{}: must be below 10⁴ ppm", self.clock_drift_ppm),
            ));
        }
        for o in &self.outages {
            if !(o.at.is_finite() && o.at >= 0.0 && o.duration.is_finite() && o.duration >= 0.0) {
                return Err((
                    "network.outages".into(),
                    "at and duration must be ≥ 0 s".into(),
                ));
            }
        }
        Ok(())
    }
}
