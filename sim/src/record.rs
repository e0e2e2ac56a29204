//! The MCAP record of a run: every state and command message, the coordinator's
//! status and the world's ground truth, as JSON with JSON-Schema on documented
//! topics (`docs/recording.md`), zstd-compressed. Foxglove opens and plots it.

use std::collections::BTreeMap;
use std::path::Path;

use coop_protocol::{ArmCommand, ArmState, CoordinatorStatus, Pose};
use coordinator::CoordinatorCore;
use nalgebra::Isometry3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::closed_loop::Observer;
use crate::scenario::Scenario;
use crate::world::World;

/// Ground truth of one arm.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ArmTruth {
    /// True joint positions.
    pub q: Vec<f64>,
    /// True joint velocities.
    pub qd: Vec<f64>,
    /// Torques commanded by the agent.
    pub tau_command: Vec<f64>,
    /// Torques applied after saturation and friction.
    pub tau_applied: Vec<f64>,
    /// True grasp-spring wrench on the end-effector, world frame.
    pub grasp_wrench: [f64; 6],
}

/// `/world/truth`: the simulator's ground truth (also published by `sim world` on
/// `coop/<cell>/sim/truth`).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct WorldTruth {
    /// World time, ns (simulated time in `sim run`, the world's clock in `sim world`).
    #[serde(default)]
    pub time_ns: u64,
    /// True object pose (centre of mass).
    pub object_pose: Pose,
    /// True object twist [v; ω], world frame.
    pub object_twist: [f64; 6],
    /// Every arm.
    pub arms: Vec<ArmTruth>,
}

/// Converts an isometry into a message pose.
pub fn pose(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation.coords;
    Pose {
        position: p.translation.vector.into(),
        orientation: [q[3], q[0], q[1], q[2]],
    }
}

/// Writes the record while the loop runs (on `coop-record`'s writer thread, the
/// machine's second core, so recording costs the loop little).
pub struct McapRecorder {
    record: coop_record::Record,
    channels: Channels,
}

/// The channels of a cell's record (`docs/recording.md`).
#[derive(Debug, Clone)]
pub struct Channels {
    /// `/arm/i/state`.
    pub states: Vec<coop_record::Channel>,
    /// `/arm/i/command`.
    pub commands: Vec<coop_record::Channel>,
    /// `/coordinator/status`.
    pub status: coop_record::Channel,
    /// `/world/truth`.
    pub truth: coop_record::Channel,
}

/// Creates `path` with the channels of a `k`-arm cell and the scenario's metadata.
pub fn create_record(
    path: &Path,
    scenario: &Scenario,
) -> anyhow::Result<(coop_record::RecordBuilder, Channels)> {
    let mut info = BTreeMap::new();
    info.insert("scenario".to_string(), scenario.name.clone());
    info.insert("file".to_string(), scenario.file.display().to_string());
    info.insert("seed".to_string(), scenario.seed.to_string());
    let mut b = coop_record::RecordBuilder::create(path, info)?;
    let k = scenario.arms.len();
    let states = (0..k)
        .map(|i| b.channel::<ArmState>("coop.ArmState", &format!("/arm/{i}/state")))
        .collect::<anyhow::Result<_>>()?;
    let commands = (0..k)
        .map(|i| b.channel::<ArmCommand>("coop.ArmCommand", &format!("/arm/{i}/command")))
        .collect::<anyhow::Result<_>>()?;
    let status = b.channel::<CoordinatorStatus>("coop.CoordinatorStatus", "/coordinator/status")?;
    let truth = b.channel::<WorldTruth>("coop.WorldTruth", "/world/truth")?;
    Ok((
        b,
        Channels {
            states,
            commands,
            status,
            truth,
        },
    ))
}

/// The world's ground truth now.
pub fn world_truth(time_ns: u64, w: &World) -> WorldTruth {
    let o = &w.object;
    WorldTruth {
        time_ns,
        object_pose: pose(&o.pose),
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
            .map(|(a, h)| ArmTruth {
                q: a.q.clone(),
                qd: a.qd.clone(),
                tau_command: a.tau_command.clone(),
                tau_applied: a.tau_applied.clone(),
                grasp_wrench: (*h).into(),
            })
            .collect(),
    }
}

impl McapRecorder {
    /// Creates `path` with one channel per topic and starts the writer thread.
    pub fn create(path: &Path, scenario: &Scenario) -> anyhow::Result<Self> {
        let (b, channels) = create_record(path, scenario)?;
        Ok(Self {
            record: b.start()?,
            channels,
        })
    }

    /// Waits for the writer, writes the summary and closes the file.
    pub fn finish(self) -> anyhow::Result<()> {
        self.record.finish().map(|_| ())
    }
}

impl Observer for McapRecorder {
    fn on_cycle(
        &mut self,
        t_ns: u64,
        states: &[ArmState],
        commands: &[ArmCommand],
        c: &CoordinatorCore,
        w: &World,
    ) {
        // A stopped writer (disk full, I/O error) makes these no-ops; the loop keeps
        // running and `finish` reports the writer's error.
        let ch = &self.channels;
        for (s, &channel) in states.iter().zip(&ch.states) {
            self.record.write(channel, t_ns, s.clone());
        }
        for (m, &channel) in commands.iter().zip(&ch.commands) {
            self.record.write(channel, t_ns, m.clone());
        }
        self.record.write(ch.status, t_ns, c.status(t_ns));
        self.record.write(ch.truth, t_ns, world_truth(t_ns, w));
    }
}
