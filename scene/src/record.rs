//! The view in a record: the same topics written into `run.mcap` at [`RECORD_RATE_HZ`],
//! so that dropping the file into Foxglove shows the cell moving.

use coop_protocol::CoordinatorStatus;
use coop_protocol::sim_io::WorldTruth;
use coop_record::{Channel, Record, RecordBuilder};

use crate::geometry::CellGeometry;
use crate::topics::{encode, topics};
use crate::view_frame::Scene;

/// Frames per second of the cell's time written into a record.
pub const RECORD_RATE_HZ: f64 = 25.0;

/// The view's channels of one record, and the scene that feeds them.
#[derive(Debug, Clone)]
pub struct SceneChannels {
    channels: Vec<Channel>,
    scene: Scene,
    next_ns: Option<u64>,
    period_ns: u64,
}

impl SceneChannels {
    /// Declares the view's topics in `builder`.
    pub fn declare(builder: &mut RecordBuilder, cell: CellGeometry) -> anyhow::Result<Self> {
        let channels = topics(&cell)
            .iter()
            .map(|t| {
                builder.encoded_channel(
                    &t.schema_name,
                    t.schema_encoding,
                    &t.schema,
                    t.message_encoding,
                    &t.name,
                )
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Self {
            channels,
            scene: crate::view_frame::Scene::new(cell),
            next_ns: None,
            period_ns: (1e9 / RECORD_RATE_HZ) as u64,
        })
    }

    /// Offers the status at `t_ns` (the record's clock) with the truth of that moment;
    /// writes a frame when one is due. Returns whether it wrote.
    pub fn offer(
        &mut self,
        record: &mut Record,
        t_ns: u64,
        status: &CoordinatorStatus,
        truth: Option<&WorldTruth>,
    ) -> bool {
        if self.next_ns.is_some_and(|n| t_ns < n) {
            return false;
        }
        self.next_ns = Some(t_ns - t_ns % self.period_ns + self.period_ns);
        let frame = self.scene.frame(t_ns, status, truth);
        for (i, bytes) in encode(&frame) {
            record.write_encoded(self.channels[i], t_ns, bytes);
        }
        true
    }
}
