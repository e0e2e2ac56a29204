//! The MCAP record of a run: every state and command message, the coordinator's
//! status and the world's ground truth, as JSON with JSON-Schema on documented
//! topics (`docs/recording.md`), zstd-compressed. Foxglove opens and plots it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::Context;
use coop_protocol::{ArmCommand, ArmState, CoordinatorStatus, Pose};
use coordinator::CoordinatorCore;
use nalgebra::Isometry3;
use schemars::JsonSchema;
use serde::Serialize;

use crate::closed_loop::Observer;
use crate::scenario::Scenario;
use crate::world::World;

/// Ground truth of one arm.
#[derive(Debug, Clone, Serialize, JsonSchema)]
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

/// `/world/truth`: the simulator's ground truth.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct WorldTruth {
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

/// One cycle's messages, handed to the writer thread.
struct Frame {
    t_ns: u64,
    states: Vec<ArmState>,
    commands: Vec<ArmCommand>,
    status: CoordinatorStatus,
    truth: WorldTruth,
}

/// Writes the record while the loop runs. Serialisation and compression happen on a
/// writer thread (the machine's second core), so recording costs the loop little.
pub struct McapRecorder {
    sender: Option<std::sync::mpsc::SyncSender<Frame>>,
    writer: Option<std::thread::JoinHandle<anyhow::Result<()>>>,
}

struct Channels {
    states: Vec<u16>,
    commands: Vec<u16>,
    status: u16,
    truth: u16,
}

fn schema_of<T: JsonSchema>() -> Vec<u8> {
    serde_json::to_vec(&schemars::schema_for!(T)).expect("schemas serialise")
}

fn open(
    path: &Path,
    scenario: &Scenario,
) -> anyhow::Result<(mcap::Writer<BufWriter<File>>, Channels)> {
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .profile("")
        .create(BufWriter::new(file))?;
    let meta = BTreeMap::new();
    let state_schema =
        writer.add_schema("coop.ArmState", "jsonschema", &schema_of::<ArmState>())?;
    let command_schema =
        writer.add_schema("coop.ArmCommand", "jsonschema", &schema_of::<ArmCommand>())?;
    let status_schema = writer.add_schema(
        "coop.CoordinatorStatus",
        "jsonschema",
        &schema_of::<CoordinatorStatus>(),
    )?;
    let truth_schema =
        writer.add_schema("coop.WorldTruth", "jsonschema", &schema_of::<WorldTruth>())?;
    let k = scenario.arms.len();
    let states = (0..k)
        .map(|i| writer.add_channel(state_schema, &format!("/arm/{i}/state"), "json", &meta))
        .collect::<Result<_, _>>()?;
    let commands = (0..k)
        .map(|i| writer.add_channel(command_schema, &format!("/arm/{i}/command"), "json", &meta))
        .collect::<Result<_, _>>()?;
    let status = writer.add_channel(status_schema, "/coordinator/status", "json", &meta)?;
    let truth = writer.add_channel(truth_schema, "/world/truth", "json", &meta)?;
    let mut info = BTreeMap::new();
    info.insert("scenario".to_string(), scenario.name.clone());
    info.insert("file".to_string(), scenario.file.display().to_string());
    info.insert("seed".to_string(), scenario.seed.to_string());
    writer.write_metadata(&mcap::records::Metadata {
        name: "coop".into(),
        metadata: info,
    })?;
    Ok((
        writer,
        Channels {
            states,
            commands,
            status,
            truth,
        },
    ))
}

fn write_frames(
    mut writer: mcap::Writer<BufWriter<File>>,
    ch: Channels,
    frames: std::sync::mpsc::Receiver<Frame>,
) -> anyhow::Result<()> {
    let mut sequence = 0u32;
    let mut buf = Vec::with_capacity(4096);
    let mut put = |writer: &mut mcap::Writer<BufWriter<File>>,
                   channel: u16,
                   t: u64,
                   msg: &dyn erased::Json|
     -> anyhow::Result<()> {
        sequence = sequence.wrapping_add(1);
        buf.clear();
        msg.write_json(&mut buf)?;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence,
            log_time: t,
            publish_time: t,
        };
        writer.write_to_known_channel(&header, &buf)?;
        Ok(())
    };
    for f in frames {
        for (i, s) in f.states.iter().enumerate() {
            put(&mut writer, ch.states[i], f.t_ns, s)?;
        }
        for (i, c) in f.commands.iter().enumerate() {
            put(&mut writer, ch.commands[i], f.t_ns, c)?;
        }
        put(&mut writer, ch.status, f.t_ns, &f.status)?;
        put(&mut writer, ch.truth, f.t_ns, &f.truth)?;
    }
    writer.finish()?;
    Ok(())
}

/// Serialising different message types through one closure.
mod erased {
    /// A message that can write itself as JSON.
    pub trait Json {
        fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()>;
    }
    impl<T: serde::Serialize> Json for T {
        fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
            serde_json::to_writer(out, self)
        }
    }
}

impl McapRecorder {
    /// Creates `path` with one channel per topic and starts the writer thread.
    pub fn create(path: &Path, scenario: &Scenario) -> anyhow::Result<Self> {
        let (writer, channels) = open(path, scenario)?;
        let (sender, receiver) = std::sync::mpsc::sync_channel(4096);
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_frames(writer, channels, receiver))?;
        Ok(Self {
            sender: Some(sender),
            writer: Some(handle),
        })
    }

    /// Waits for the writer, writes the summary and closes the file.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.sender = None;
        match self.writer.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => anyhow::bail!("the MCAP writer thread panicked"),
            None => Ok(()),
        }
    }

    fn frame(
        t_ns: u64,
        states: &[ArmState],
        commands: &[ArmCommand],
        c: &CoordinatorCore,
        w: &World,
    ) -> Frame {
        let status = c.status(t_ns);
        let o = &w.object;
        let truth = WorldTruth {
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
        };
        Frame {
            t_ns,
            states: states.to_vec(),
            commands: commands.to_vec(),
            status,
            truth,
        }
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
        let frame = Self::frame(t_ns, states, commands, c, w);
        if let Some(s) = &self.sender {
            if s.send(frame).is_err() {
                // The writer stopped (disk full, I/O error): keep the loop running, stop
                // recording; `finish` reports the writer's error.
                self.sender = None;
            }
        }
    }
}
