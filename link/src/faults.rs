//! Faults a process injects into its own control traffic (`--drop-out`, `--drop-in`,
//! `--delay`, `--jitter`, `--blackout`), seeded and counted, so that a deployed cell
//! can rehearse what a bad network does (`docs/deploy.md`).

use std::time::Duration;

use clap::Args;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::BadOption;

/// Faults a process applies to its own control traffic.
#[derive(Debug, Clone, Args, Default)]
pub struct FaultArgs {
    /// Probability of dropping each outgoing control message.
    #[arg(long, default_value_t = 0.0)]
    pub drop_out: f64,
    /// Probability of dropping each incoming control message.
    #[arg(long, default_value_t = 0.0)]
    pub drop_in: f64,
    /// Extra delay of incoming control messages, ms.
    #[arg(long, default_value_t = 0.0)]
    pub delay: f64,
    /// Uniform extra jitter (0…J) of incoming control messages, ms.
    #[arg(long, default_value_t = 0.0)]
    pub jitter: f64,
    /// Seed of the fault generator.
    #[arg(long, default_value_t = 1)]
    pub fault_seed: u64,
    /// A scheduled outage of one arm's traffic, e.g. `arm=1,at=2s,for=100ms`
    /// (`at` counts from the start of the process's loop; repeatable).
    #[arg(long, value_name = "arm=ID,at=T,for=D")]
    pub blackout: Vec<Blackout>,
}

/// A scheduled outage: every message to and from arm `arm` is dropped for `duration`
/// starting `at` after the process's loop began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blackout {
    /// The arm cut off.
    pub arm: u16,
    /// Start, from the beginning of the loop.
    pub at: Duration,
    /// Length.
    pub duration: Duration,
}

impl Blackout {
    /// Whether arm `arm` is cut off `elapsed` after the loop began.
    pub fn covers(&self, arm: u16, elapsed: Duration) -> bool {
        arm == self.arm && elapsed >= self.at && elapsed < self.at + self.duration
    }
}

fn parse_duration(v: &str) -> Option<Duration> {
    let (num, scale) = if let Some(n) = v.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = v.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = v.strip_suffix('s') {
        (n, 1.0)
    } else {
        return None;
    };
    let x: f64 = num.trim().parse().ok()?;
    (x.is_finite() && x >= 0.0).then(|| Duration::from_secs_f64(x * scale))
}

impl std::str::FromStr for Blackout {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (mut arm, mut at, mut duration) = (None, None, None);
        for part in s.split(',') {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("{part:?}: expected key=value"))?;
            match k.trim() {
                "arm" => {
                    arm = Some(
                        v.trim()
                            .parse::<u16>()
                            .map_err(|_| format!("arm={v}: expected an arm index"))?,
                    )
                }
                "at" => {
                    at =
                        Some(parse_duration(v.trim()).ok_or_else(|| {
                            format!("at={v}: expected a time such as 2s or 150ms")
                        })?)
                }
                "for" => {
                    duration = Some(
                        parse_duration(v.trim())
                            .ok_or_else(|| format!("for={v}: expected a duration such as 100ms"))?,
                    )
                }
                other => return Err(format!("{other:?}: unknown key (arm, at, for)")),
            }
        }
        Ok(Self {
            arm: arm.ok_or("missing arm=ID")?,
            at: at.ok_or("missing at=T")?,
            duration: duration.ok_or("missing for=D")?,
        })
    }
}

/// Counters of injected faults (reported in status and metrics).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    /// Outgoing messages dropped.
    pub dropped_out: u64,
    /// Incoming messages dropped.
    pub dropped_in: u64,
    /// Messages dropped by a scheduled outage.
    pub blacked_out: u64,
}

/// A seeded fault generator.
#[derive(Debug, Clone)]
pub struct Faults {
    args: FaultArgs,
    rng: ChaCha8Rng,
    /// What was injected so far.
    pub counts: FaultCounts,
}

impl Faults {
    /// Checks the options and seeds the generator.
    pub fn new(args: FaultArgs) -> Result<Self, BadOption> {
        for (name, p) in [("--drop-out", args.drop_out), ("--drop-in", args.drop_in)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(BadOption::new(name, p, "must be a probability in [0, 1]"));
            }
        }
        for (name, v) in [("--delay", args.delay), ("--jitter", args.jitter)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(BadOption::new(
                    name,
                    v,
                    "must be a number of milliseconds ≥ 0",
                ));
            }
        }
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(args.fault_seed),
            args,
            counts: FaultCounts::default(),
        })
    }

    /// Whether arm `arm`'s traffic is cut off by a scheduled outage `elapsed` after the
    /// loop began; counts the message as dropped if so.
    pub fn blacked_out(&mut self, arm: u16, elapsed: Duration) -> bool {
        let cut = self.args.blackout.iter().any(|b| b.covers(arm, elapsed));
        self.counts.blacked_out += cut as u64;
        cut
    }

    /// The same faults on another stream of the generator (each direction of a
    /// process's traffic draws from its own).
    pub fn stream(&self, stream: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(
                self.args.fault_seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15),
            ),
            args: self.args.clone(),
            counts: FaultCounts::default(),
        }
    }

    /// Whether arm `arm`'s traffic is cut `elapsed` after the loop began (nothing
    /// counted).
    pub fn covers(&self, arm: u16, elapsed: Duration) -> bool {
        self.args.blackout.iter().any(|b| b.covers(arm, elapsed))
    }

    /// Whether any outage is scheduled.
    pub fn has_blackouts(&self) -> bool {
        !self.args.blackout.is_empty()
    }

    /// Whether to send an outgoing message (false: drop it, counted).
    pub fn pass_out(&mut self) -> bool {
        let drop = self.args.drop_out > 0.0 && self.rng.random_range(0.0..1.0) < self.args.drop_out;
        self.counts.dropped_out += drop as u64;
        !drop
    }

    /// For an incoming message: `None` to drop it (counted), or the extra delay to
    /// hold it for before handing it on.
    pub fn pass_in(&mut self) -> Option<Duration> {
        if self.args.drop_in > 0.0 && self.rng.random_range(0.0..1.0) < self.args.drop_in {
            self.counts.dropped_in += 1;
            return None;
        }
        let jitter = if self.args.jitter > 0.0 {
            self.rng.random_range(0.0..self.args.jitter)
        } else {
            0.0
        };
        Some(Duration::from_secs_f64((self.args.delay + jitter) * 1e-3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_drop_the_asked_fraction_reproducibly() {
        let args = FaultArgs {
            drop_out: 0.1,
            drop_in: 0.2,
            delay: 2.0,
            jitter: 1.0,
            fault_seed: 7,
            blackout: vec![],
        };
        let mut f = Faults::new(args.clone()).unwrap();
        let n = 20_000;
        let sent = (0..n).filter(|_| f.pass_out()).count();
        let delays: Vec<_> = (0..n).filter_map(|_| f.pass_in()).collect();
        assert!((sent as f64 / n as f64 - 0.9).abs() < 0.01);
        assert!((delays.len() as f64 / n as f64 - 0.8).abs() < 0.01);
        assert!(
            delays
                .iter()
                .all(|d| *d >= Duration::from_millis(2) && *d < Duration::from_millis(3))
        );
        assert_eq!(f.counts.dropped_out as usize, n - sent);
        let mut g = Faults::new(args).unwrap();
        assert_eq!((0..100).map(|_| g.pass_out()).collect::<Vec<_>>(), {
            let mut h = Faults::new(FaultArgs {
                drop_out: 0.1,
                drop_in: 0.2,
                delay: 2.0,
                jitter: 1.0,
                fault_seed: 7,
                blackout: vec![],
            })
            .unwrap();
            (0..100).map(|_| h.pass_out()).collect::<Vec<_>>()
        });
    }

    #[test]
    fn blackouts_parse_and_cover_their_window_only() {
        let b: Blackout = "arm=1,at=2s,for=100ms".parse().unwrap();
        assert_eq!(b.arm, 1);
        assert_eq!(b.at, Duration::from_secs(2));
        assert_eq!(b.duration, Duration::from_millis(100));
        assert!(!b.covers(1, Duration::from_millis(1999)));
        assert!(b.covers(1, Duration::from_millis(2000)));
        assert!(b.covers(1, Duration::from_millis(2099)));
        assert!(!b.covers(1, Duration::from_millis(2100)));
        assert!(!b.covers(0, Duration::from_millis(2050)));
        let mut f = Faults::new(FaultArgs {
            blackout: vec![b],
            ..FaultArgs::default()
        })
        .unwrap();
        assert!(f.blacked_out(1, Duration::from_millis(2050)));
        assert!(!f.blacked_out(1, Duration::from_millis(3000)));
        assert_eq!(f.counts.blacked_out, 1);
        for (bad, why) in [
            ("arm=1,at=2s", "missing for"),
            ("arm=x,at=2s,for=1s", "arm index"),
            ("arm=1,at=2,for=1s", "at=2"),
            ("arm=1,at=2s,for=1s,when=3", "unknown key"),
        ] {
            let e = bad.parse::<Blackout>().unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn bad_options_are_named() {
        assert!(
            Faults::new(FaultArgs {
                drop_in: 1.5,
                ..FaultArgs::default()
            })
            .unwrap_err()
            .option
                == "--drop-in"
        );
        assert!(
            Faults::new(FaultArgs {
                delay: -1.0,
                ..FaultArgs::default()
            })
            .unwrap_err()
            .to_string()
            .contains("--delay")
        );
    }
}
