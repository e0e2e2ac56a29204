//! The MCAP record of a run: the coordinator's inputs (states as received, timeouts),
//! its commands and status, and the world's ground truth, as JSON with JSON-Schema on documented
//! topics (`docs/recording.md`), zstd-compressed. Foxglove opens and plots it.

use std::path::Path;

use coop_nodes::record::{CoordinatorChannels, CoordinatorRecorder};
use coop_protocol::{ArmCommand, Pose};
use coordinator::{CoordinatorCore, CoordinatorInput, InputLog};

use coop_scene::CellGeometry;
use coop_scene::record::SceneChannels;

use crate::closed_loop::Observer;
use crate::scenario::Scenario;
use crate::world::World;

pub use coop_protocol::sim_io::{ArmTruth, WorldTruth};

/// Writes the record while the loop runs (on `coop-record`'s writer thread, the
/// machine's second core, so recording costs the loop little): the coordinator's
/// inputs and outputs as its own record holds them (`coop_nodes::record`), and the
/// world's ground truth.
pub struct McapRecorder {
    coordinator: CoordinatorRecorder,
    truth: coop_record::Channel,
    scene: SceneChannels,
}

/// The channels of a cell's record (`docs/recording.md`).
#[derive(Debug, Clone)]
pub struct Channels {
    /// The coordinator's: states, commands, status, other inputs.
    pub coordinator: CoordinatorChannels,
    /// `/world/truth`.
    pub truth: coop_record::Channel,
    /// The 3D view's (`/tf`, `/scene`, `/errors`, `/joints/<i>`), written at
    /// `coop_scene::record::RECORD_RATE_HZ`.
    pub scene: SceneChannels,
}

/// Creates `path` with the channels of the scenario's cell, its metadata and (with
/// `setup`) the coordinator's set-up.
pub fn create_record(
    path: &Path,
    scenario: &Scenario,
    recorded_by: &str,
    setup: bool,
) -> anyhow::Result<(coop_record::RecordBuilder, Channels)> {
    let (mut b, coordinator) = coop_nodes::record::create(path, scenario, recorded_by, setup)?;
    let truth = b.channel::<WorldTruth>("coop.WorldTruth", "/world/truth")?;
    let scene = SceneChannels::declare(&mut b, CellGeometry::from_scenario(scenario))?;
    Ok((
        b,
        Channels {
            coordinator,
            truth,
            scene,
        },
    ))
}

/// The world's ground truth now.
pub fn world_truth(time_ns: u64, w: &World) -> WorldTruth {
    let o = &w.object;
    WorldTruth {
        time_ns,
        object_pose: Pose::from_isometry(&o.pose),
        object_twist: [
            o.velocity.x,
            o.velocity.y,
            o.velocity.z,
            o.angular_velocity.x,
            o.angular_velocity.y,
            o.angular_velocity.z,
        ],
        arms: w
            .arms
            .iter()
            .zip(&w.grasp_wrench)
            .enumerate()
            .map(|(i, (a, h))| ArmTruth {
                q: a.q.clone(),
                qd: a.qd.clone(),
                tau_command: a.tau_command.clone(),
                tau_applied: a.tau_applied.clone(),
                grasp_wrench: (*h).into(),
                tool_wrench: Some(w.tip_frame_wrench(i).into()),
                grasp_gap: w.grasp_gap(i),
                gripper_closed: w.gripper_closed(i),
                // The sensors are the world node's: it fills this in.
                sensor_zero: None,
                holding: w.engaged[i],
            })
            .collect(),
        object_resting: w.support_force() > 0.0,
    }
}

impl McapRecorder {
    /// Creates `path` with one channel per topic and starts the writer thread.
    pub fn create(path: &Path, scenario: &Scenario) -> anyhow::Result<Self> {
        let (b, channels) = create_record(path, scenario, "sim run", true)?;
        Ok(Self {
            coordinator: CoordinatorRecorder::new(b.start()?, channels.coordinator, true),
            truth: channels.truth,
            scene: channels.scene,
        })
    }

    /// Waits for the writer, writes the summary and closes the file.
    pub fn finish(self) -> anyhow::Result<()> {
        self.coordinator.record.finish().map(|_| ())
    }
}

// A stopped writer (disk full, I/O error) makes these no-ops; the loop keeps running
// and `finish` reports the writer's error.
impl Observer for McapRecorder {
    fn on_input(&mut self, t_ns: u64, input: &CoordinatorInput) {
        self.coordinator.input(t_ns, input);
    }
    fn on_command(&mut self, t_ns: u64, command: &ArmCommand) {
        self.coordinator.command(t_ns, command);
    }
    fn on_step(&mut self, t_ns: u64, c: &CoordinatorCore, w: &World) {
        let (status, truth) = (c.status(t_ns), world_truth(t_ns, w));
        let record = &mut self.coordinator.record;
        self.scene.offer(record, t_ns, &status, Some(&truth));
        self.coordinator.status(t_ns, status);
        self.coordinator.record.write(self.truth, t_ns, truth);
    }
}
