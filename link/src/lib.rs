//! coop's thin Zenoh shell, shared by every binary.
//!
//! # Layout
//! - [`ZenohArgs`]: `--connect`, `--listen`, `--mode`, `--zenoh-config`, and
//!   [`ZenohArgs::open`], a session tuned for control traffic.
//! - [`faults`]: [`FaultArgs`] / [`Faults`]: `--drop-out`, `--drop-in`, `--delay`,
//!   `--jitter`, `--blackout`, `--fault-seed`, a seeded generator.
//! - [`faulty`]: the wrappers that apply them to a process's own control traffic —
//!   [`FaultyInbox`] (every incoming message of a shell, one queue, delayed or
//!   dropped) and [`FaultyOutbox`] (publications dropped or cut) — so the control
//!   loops themselves know nothing of faults.
//! - [`BadOption`]: a command-line option's value refused, naming the option.
//! - [`control_publisher`]: publishers for latest-value control messages (express,
//!   real-time priority, dropped rather than queued under congestion).
//! - [`CellArgs`]: `--scenario`, `--prefix`, `--cell`, shared by every process.
//! - [`follow`]: the latest status and truth of a cell, for viewers and bridges.
//! - [`shutdown`]: Ctrl-C and SIGTERM as a flag the loops poll.
//! - [`secure`]: mutual TLS and access control: a cell's certificates and each
//!   process's Zenoh configuration.

pub mod faults;
pub mod faulty;
pub mod follow;
pub mod secure;

/// Ctrl-C and SIGTERM: a flag the loops poll, so a process stops at a cycle boundary,
/// tells the others (orderly stop, liveliness), writes its summary and closes.
pub mod shutdown {
    use std::sync::atomic::{AtomicBool, Ordering};

    static STOP: AtomicBool = AtomicBool::new(false);

    /// Installs the handler (once per process; later calls do nothing).
    pub fn install() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            // Failing to install (another handler exists) leaves the default: the
            // process dies on the signal, which every peer already survives.
            let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
        });
    }

    /// Whether a stop was asked for.
    pub fn requested() -> bool {
        STOP.load(Ordering::SeqCst)
    }

    /// Asks this process to stop (as the signal would).
    pub fn request() {
        STOP.store(true, Ordering::SeqCst);
    }
}

pub use faults::{Blackout, FaultArgs, FaultCounts, Faults};
pub use faulty::{Delayed, Exposure, FaultyInbox, FaultyOutbox};

use clap::Args;
use zenoh::Wait;

/// A command-line option whose value was refused: the option, the value and why.
/// Binaries exit with code 2 (bad input) on it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{option}{}{value}: {reason}", if value.is_empty() { "" } else { " " })]
pub struct BadOption {
    /// The option, e.g. `--drop-in`.
    pub option: String,
    /// The value given.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl BadOption {
    /// `option`'s `value` refused for `reason`.
    pub fn new(option: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Self {
            option: option.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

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
            Some(m) => return Err(BadOption::new("--mode", m, "must be peer or client").into()),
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

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    #[test]
    fn a_bad_mode_is_named() {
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
