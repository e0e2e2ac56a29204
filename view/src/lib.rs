//! coop's live 3D view: `coop-view --scenario FILE` serves a running cell to the
//! Foxglove app (`ws://HOST:8765`), drawn by `coop-scene` from the coordinator's status
//! and, in simulation, the world's truth. It reads only those two low-rate streams.
//!
//! # Map
//! - [`follow`] (coop-link's): the Zenoh subscriptions (latest status, latest truth).
//! - [`server`]: the Foxglove WebSocket server, one channel per topic.
//! - [`run`]: the loop: a frame at the view's rate whenever a new status came.
//!
//! `docs/recording.md` ("Watching a cell") says what each panel shows.

pub use coop_link::follow;
pub mod server;

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use coop_protocol::keys::CellKeys;
use coop_scene::{CellGeometry, Scene};

pub use follow::Follow;
pub use server::ViewServer;

/// What a view run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewStats {
    /// Frames sent.
    pub frames: u64,
    /// Statuses taken in.
    pub statuses: u64,
    /// Messages that did not decode.
    pub undecodable: u64,
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Serves `cell`'s view from `session` on `server` at `rate_hz` until `stop()` says
/// so (checked every frame) or `duration` passed.
pub fn run(
    session: &zenoh::Session,
    keys: &CellKeys,
    cell: CellGeometry,
    server: &ViewServer,
    rate_hz: f64,
    duration: Option<Duration>,
    stop: impl Fn() -> bool,
) -> anyhow::Result<ViewStats> {
    let follow = Follow::new(session, keys)?;
    let mut scene = Scene::new(cell);
    let period = Duration::from_secs_f64(1.0 / rate_hz.clamp(0.1, 100.0));
    let started = Instant::now();
    let mut next = started;
    let mut stats = ViewStats::default();
    let mut seen = 0;
    while !stop() && duration.is_none_or(|d| started.elapsed() < d) {
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
        let latest = follow.with(|l| {
            stats.statuses = l.statuses;
            stats.undecodable = l.undecodable;
            (l.statuses != seen)
                .then(|| l.status.clone().map(|s| (s, l.truth.clone())))
                .flatten()
        });
        if let Some((status, truth)) = latest {
            seen = stats.statuses;
            let stamp = unix_ns();
            let frame = scene.frame(stamp, &status, truth.as_ref());
            server.publish(&frame, stamp);
            stats.frames += 1;
        }
    }
    Ok(stats)
}
