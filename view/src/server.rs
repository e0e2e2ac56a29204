//! The Foxglove WebSocket server of a view: one channel per topic of `coop-scene`,
//! on its own context (nothing else in the process logs to it).

use std::sync::Arc;

use coop_scene::topics::{Topic, encode, topics};
use coop_scene::{CellGeometry, ViewFrame};
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

/// A running server.
pub struct ViewServer {
    handle: WebSocketServerHandle,
    channels: Vec<Arc<RawChannel>>,
    _context: Arc<Context>,
}

impl ViewServer {
    /// Serves `cell`'s view on `host:port` (port 0: any free one; see
    /// [`ViewServer::port`]).
    pub fn start(cell: &CellGeometry, host: &str, port: u16) -> anyhow::Result<Self> {
        let context = Context::new();
        let channels = topics(cell)
            .into_iter()
            .map(|t: Topic| {
                context
                    .channel_builder(t.name.clone())
                    .message_encoding(t.message_encoding)
                    .schema(Schema::new(t.schema_name, t.schema_encoding, t.schema))
                    .build_raw()
                    .map_err(|e| anyhow::anyhow!("declaring {}: {e}", t.name))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let handle = WebSocketServer::new()
            .name(format!("coop {}", cell.cell))
            .context(&context)
            .bind(host, port)
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("starting the Foxglove server on {host}:{port}: {e}"))?;
        Ok(Self {
            handle,
            channels,
            _context: context,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.handle.port()
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.client_count()
    }

    /// Sends `frame`, logged at `log_ns` (Unix time, ns), to every subscribed client.
    pub fn publish(&self, frame: &ViewFrame, log_ns: u64) {
        for (i, bytes) in encode(frame) {
            self.channels[i].log_with_meta(
                &bytes,
                PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
        }
    }

    /// Stops serving.
    pub fn stop(self) {
        drop(self.handle.stop());
    }
}
