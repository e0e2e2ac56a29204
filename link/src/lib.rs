//! coop's thin Zenoh shell, shared by every binary.
//!
//! # Layout
//! - [`ZenohArgs`]: `--connect`, `--listen`, `--mode`, `--zenoh-config`, and
//!   [`ZenohArgs::open`], a session tuned for control traffic.
//! - [`FaultArgs`] / [`Faults`]: `--drop-out`, `--drop-in`, `--delay`, `--jitter`,
//!   `--fault-seed`, applied by a process to its own control traffic.
//! - [`control_publisher`]: publishers for latest-value control messages (express,
//!   real-time priority, dropped rather than queued under congestion).
//! - [`CellArgs`]: `--scenario`, `--prefix`, `--cell`, shared by every process.
//! - [`secure`]: mutual TLS and access control: a cell's certificates and each
//!   process's Zenoh configuration.

pub mod secure;

use std::time::Duration;

use clap::Args;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use zenoh::Wait;

/// Where the simulated world listens when given no Zenoh options.
pub const LOCAL_WORLD: &str = "tcp/127.0.0.1:7447";
/// Where the coordinator listens when given no Zenoh options.
pub const LOCAL_COORDINATOR: &str = "tcp/127.0.0.1:7448";

/// Which cell a process belongs to and the scenario it reads.
#[derive(Debug, Clone, Args)]
pub struct CellArgs {
    /// Scenario file (arm models, grasps, gains, task).
    #[arg(long)]
    pub scenario: std::path::PathBuf,
    /// Key prefix.
    #[arg(long, default_value = "coop")]
    pub prefix: String,
    /// Cell name (default: the scenario's name).
    #[arg(long)]
    pub cell: Option<String>,
}

impl CellArgs {
    /// The cell's keys; `scenario_name` is the default cell name.
    pub fn keys(&self, scenario_name: &str) -> anyhow::Result<coop_protocol::keys::CellKeys> {
        Ok(coop_protocol::keys::CellKeys::new(
            &self.prefix,
            self.cell.as_deref().unwrap_or(scenario_name),
        )?)
    }
}

/// How a process joins the Zenoh network.
#[derive(Debug, Clone, Args, Default)]
pub struct ZenohArgs {
    /// Endpoints to connect to, e.g. tcp/10.0.0.2:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// peer or client (default: the config file's, else peer).
    #[arg(long)]
    pub mode: Option<String>,
    /// A Zenoh JSON5 configuration file; the options above are applied on top.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<std::path::PathBuf>,
    /// Keep multicast scouting and gossip on (off by default: explicit endpoints, no
    /// surprises — peers learning of each other by gossip opened links that raced the
    /// explicit ones when a process restarted).
    #[arg(long)]
    pub scouting: bool,
    /// Zenoh's low-latency unicast transport (no QoS priorities, no batching): lower
    /// round trips; every process of the cell must use it, or they cannot talk.
    #[arg(long)]
    pub low_latency: bool,
}

fn json_list(v: &[String]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|e| format!("{e:?}"))
            .collect::<Vec<_>>()
            .join(",")
    )
}

impl ZenohArgs {
    /// The Zenoh configuration these options describe.
    pub fn config(&self) -> anyhow::Result<zenoh::Config> {
        let mut c = match &self.zenoh_config {
            Some(p) => {
                zenoh::Config::from_file(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
            }
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| anyhow::anyhow!("zenoh option {k} = {v}: {e}"))
        };
        match self.mode.as_deref() {
            Some(m @ ("peer" | "client")) => set(&mut c, "mode", &format!("{m:?}"))?,
            Some(m) => anyhow::bail!("--mode {m}: must be peer or client"),
            None if self.zenoh_config.is_none() => set(&mut c, "mode", "\"peer\"")?,
            None => {}
        }
        if !self.scouting {
            set(&mut c, "scouting/multicast/enabled", "false")?;
            set(&mut c, "scouting/gossip/enabled", "false")?;
        }
        if self.low_latency {
            set(&mut c, "transport/unicast/lowlatency", "true")?;
            set(&mut c, "transport/unicast/qos/enabled", "false")?;
        }
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", &json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", &json_list(&self.listen))?;
        }
        Ok(c)
    }

    /// These options, or — when none of `--connect`, `--listen`, `--zenoh-config` was
    /// given — a role's defaults that work on one machine with no set-up.
    pub fn or_local_defaults(&self, listen: &[&str], connect: &[&str]) -> Self {
        let mut z = self.clone();
        if z.connect.is_empty() && z.listen.is_empty() && z.zenoh_config.is_none() {
            z.listen = listen.iter().map(|s| s.to_string()).collect();
            z.connect = connect.iter().map(|s| s.to_string()).collect();
        }
        z
    }

    /// Opens the session.
    pub fn open(&self) -> anyhow::Result<zenoh::Session> {
        zenoh::open(self.config()?)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))
    }
}

/// A publisher for control traffic: only the latest value matters, so it is sent at
/// once (express, no batching), at real-time priority, and dropped rather than queued
/// when the link is congested.
pub fn control_publisher<'a>(
    session: &'a zenoh::Session,
    key: &'a str,
) -> anyhow::Result<zenoh::pubsub::Publisher<'a>> {
    session
        .declare_publisher(key)
        .express(true)
        .priority(zenoh::qos::Priority::RealTime)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring publisher {key}: {e}"))
}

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
    pub fn new(args: FaultArgs) -> anyhow::Result<Self> {
        for (name, p) in [("--drop-out", args.drop_out), ("--drop-in", args.drop_in)] {
            if !(0.0..=1.0).contains(&p) {
                anyhow::bail!("{name} {p}: must be a probability in [0, 1]");
            }
        }
        for (name, v) in [("--delay", args.delay), ("--jitter", args.jitter)] {
            if !(v.is_finite() && v >= 0.0) {
                anyhow::bail!("{name} {v}: must be a number of milliseconds ≥ 0");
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
            .to_string()
            .contains("--drop-in")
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
        let z = ZenohArgs {
            mode: Some("router".into()),
            ..ZenohArgs::default()
        };
        assert!(
            z.config()
                .unwrap_err()
                .to_string()
                .contains("--mode router")
        );
    }

    #[test]
    fn the_shipped_zenoh_configs_load_and_keep_their_mode() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/zenoh");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "json5") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let mode = ["router", "client", "peer"]
                .into_iter()
                .find(|m| text.contains(&format!("mode: \"{m}\"")))
                .unwrap();
            if mode == "router" {
                // zenohd's file: only check that Zenoh reads it.
                zenoh::Config::from_file(&path).unwrap();
            } else {
                let z = ZenohArgs {
                    zenoh_config: Some(path.clone()),
                    mode: None,
                    ..ZenohArgs::default()
                };
                let c = z
                    .config()
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                // The file's mode is kept when --mode is not given.
                assert_eq!(c.get_json("mode").unwrap(), format!("{mode:?}"));
            }
            n += 1;
        }
        assert!(n >= 5, "{n} configs in {}", dir.display());
    }

    #[test]
    fn a_session_on_loopback_carries_control_messages() {
        let listen = ZenohArgs {
            listen: vec!["tcp/127.0.0.1:0".into()],
            mode: Some("peer".into()),
            ..ZenohArgs::default()
        };
        let s = listen.open().unwrap();
        let sub = s.declare_subscriber("coop/test/x").wait().unwrap();
        let p = control_publisher(&s, "coop/test/x").unwrap();
        p.put(vec![7u8; 300]).wait().unwrap();
        let got = sub
            .recv_timeout(Duration::from_secs(2))
            .unwrap()
            .expect("delivered");
        assert_eq!(got.payload().to_bytes().len(), 300);
        s.close().wait().unwrap();
    }
}
