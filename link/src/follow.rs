//! What a viewer or a bridge reads of a cell (`coop-view`, `coop-ros`): the
//! coordinator's status and, in simulation, the world's truth — both low-rate streams
//! (every 10 periods), never the states or commands, so the control loop does not
//! carry them.

use std::sync::{Arc, Mutex};

use coop_protocol::CoordinatorStatus;
use coop_protocol::keys::CellKeys;
use coop_protocol::sim_io::WorldTruth;
use coop_protocol::wire::{decode_any, decode_status};
use zenoh::Wait;

/// The latest of each stream, and how many arrived (or failed to decode).
#[derive(Default)]
pub struct Latest {
    /// The latest status.
    pub status: Option<CoordinatorStatus>,
    /// The latest truth.
    pub truth: Option<WorldTruth>,
    /// Statuses taken in.
    pub statuses: u64,
    /// Messages that did not decode.
    pub undecodable: u64,
}

/// The subscriptions, feeding one [`Latest`].
pub struct Follow {
    latest: Arc<Mutex<Latest>>,
    _status: zenoh::pubsub::Subscriber<()>,
    _truth: zenoh::pubsub::Subscriber<()>,
}

impl Follow {
    /// Subscribes `session` to `keys`' status and truth.
    pub fn new(session: &zenoh::Session, keys: &CellKeys) -> anyhow::Result<Self> {
        let latest = Arc::new(Mutex::new(Latest::default()));
        let l = latest.clone();
        let status = session
            .declare_subscriber(keys.status())
            .callback(move |s| {
                let decoded = decode_status(&s.payload().to_bytes());
                let mut l = l.lock().expect("not poisoned");
                match decoded {
                    Ok(st) => {
                        l.status = Some(st);
                        l.statuses += 1;
                    }
                    Err(_) => l.undecodable += 1,
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the status: {e}"))?;
        let l = latest.clone();
        let truth = session
            .declare_subscriber(keys.sim_truth())
            .callback(move |s| {
                let decoded = decode_any::<WorldTruth>(&s.payload().to_bytes());
                let mut l = l.lock().expect("not poisoned");
                match decoded {
                    Ok(t) => l.truth = Some(t),
                    Err(_) => l.undecodable += 1,
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the truth: {e}"))?;
        Ok(Self {
            latest,
            _status: status,
            _truth: truth,
        })
    }

    /// Runs `f` on what arrived so far.
    pub fn with<R>(&self, f: impl FnOnce(&mut Latest) -> R) -> R {
        f(&mut self.latest.lock().expect("not poisoned"))
    }
}
