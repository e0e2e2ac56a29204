//! The coordinator's record: every input of its core as it was handled (states on
//! `/arm/<i>/state` at their receipt, other inputs on `/coordinator/input`), every
//! command as sent (`/arm/<i>/command`) and its status every step
//! (`/coordinator/status`), with the set-up that built the core (`coop.setup`
//! metadata). `coordinator --record`, `sim run` and `sim launch` write it the same
//! way, so `sim replay` can feed the core the same inputs and compare its commands.

use std::collections::BTreeMap;
use std::path::Path;

use coop_protocol::{ArmCommand, ArmState, CoordinatorStatus};
use coop_record::{Channel, Record, RecordBuilder};
use coop_scenario::{SETUP_METADATA, Scenario};
use coordinator::{CoordinatorInput, InputLog, InputRecord};

/// The coordinator's channels of a record.
#[derive(Debug, Clone)]
pub struct CoordinatorChannels {
    /// `/arm/<i>/state`: states as received (log and publish time: receipt).
    pub states: Vec<Channel>,
    /// `/arm/<i>/command`: commands as sent.
    pub commands: Vec<Channel>,
    /// `/coordinator/status`.
    pub status: Channel,
    /// `/coordinator/input`: liveliness changes, timeouts, the close.
    pub input: Channel,
}

impl CoordinatorChannels {
    /// Declares the channels for `k` arms.
    pub fn declare(b: &mut RecordBuilder, k: usize) -> anyhow::Result<Self> {
        let states = (0..k)
            .map(|i| b.channel::<ArmState>("coop.ArmState", &format!("/arm/{i}/state")))
            .collect::<anyhow::Result<_>>()?;
        let commands = (0..k)
            .map(|i| b.channel::<ArmCommand>("coop.ArmCommand", &format!("/arm/{i}/command")))
            .collect::<anyhow::Result<_>>()?;
        Ok(Self {
            states,
            commands,
            status: b
                .channel::<CoordinatorStatus>("coop.CoordinatorStatus", "/coordinator/status")?,
            input: b.channel::<InputRecord>("coop.InputRecord", "/coordinator/input")?,
        })
    }

    /// The channel of `topic`, if it is one of these.
    pub fn by_topic(&self, topic: &str) -> Option<Channel> {
        match topic {
            "/coordinator/status" => return Some(self.status),
            "/coordinator/input" => return Some(self.input),
            _ => {}
        }
        let (i, kind) = topic.strip_prefix("/arm/")?.split_once('/')?;
        let i: usize = i.parse().ok()?;
        match kind {
            "state" => self.states.get(i).copied(),
            "command" => self.commands.get(i).copied(),
            _ => None,
        }
    }
}

/// Creates `path` for `scenario`'s coordinator: the `coop` metadata (scenario name,
/// file, who recorded), the set-up (unless `setup` is false: a launcher's record takes
/// its coordinator's, with whatever options it ran with), and the channels.
pub fn create(
    path: &Path,
    scenario: &Scenario,
    recorded_by: &str,
    setup: bool,
) -> anyhow::Result<(RecordBuilder, CoordinatorChannels)> {
    let mut info = BTreeMap::new();
    info.insert("scenario".to_string(), scenario.name.clone());
    info.insert("file".to_string(), scenario.file.display().to_string());
    info.insert("seed".to_string(), scenario.seed.to_string());
    info.insert("recorded_by".to_string(), recorded_by.to_string());
    let mut b = RecordBuilder::create(path, info)?;
    if setup {
        b.metadata(SETUP_METADATA, scenario.setup_metadata())?;
    }
    let channels = CoordinatorChannels::declare(&mut b, scenario.arms.len())?;
    Ok((b, channels))
}

/// Writes the coordinator's inputs and outputs into a record. `wait`: the loop may
/// wait for the writer (simulated time, where nothing may be lost); otherwise what
/// does not fit is left out and counted (a real-time loop).
pub struct CoordinatorRecorder {
    /// The record.
    pub record: Record,
    /// Its coordinator channels.
    pub channels: CoordinatorChannels,
    wait: bool,
}

impl CoordinatorRecorder {
    /// Starts recording on `record`.
    pub fn new(record: Record, channels: CoordinatorChannels, wait: bool) -> Self {
        Self {
            record,
            channels,
            wait,
        }
    }

    fn put<T: serde::Serialize + Send + 'static>(&mut self, ch: Channel, t_ns: u64, m: T) {
        if self.wait {
            self.record.write(ch, t_ns, m);
        } else {
            self.record.try_write(ch, t_ns, m);
        }
    }

    /// A state offered to the core at `t_ns` (one of an arm the cell does not have is
    /// not recorded: the core refuses it without a trace).
    fn state(&mut self, t_ns: u64, state: &ArmState) {
        if let Some(&ch) = self.channels.states.get(state.arm as usize) {
            self.put(ch, t_ns, state.clone());
        }
    }

    /// A command sent at `t_ns`.
    pub fn command(&mut self, t_ns: u64, command: &ArmCommand) {
        if let Some(&ch) = self.channels.commands.get(command.arm as usize) {
            self.put(ch, t_ns, *command);
        }
    }

    /// The status at `t_ns`.
    pub fn status(&mut self, t_ns: u64, status: CoordinatorStatus) {
        let ch = self.channels.status;
        self.put(ch, t_ns, status);
    }
}

/// Every input as the core is about to handle it: a state on its arm's topic, any
/// other on `/coordinator/input`.
impl InputLog for CoordinatorRecorder {
    fn input(&mut self, t_ns: u64, input: &CoordinatorInput) {
        match input {
            CoordinatorInput::State { state, .. } => self.state(t_ns, state),
            other => {
                let record = InputRecord {
                    time_ns: t_ns,
                    input: other.clone(),
                };
                let ch = self.channels.input;
                self.put(ch, t_ns, record);
            }
        }
    }
}

/// The metadata record `name` of an MCAP file's bytes, if it has one (a file cut off
/// by a kill is read up to its cut).
pub fn read_metadata(bytes: &[u8], name: &str) -> Option<BTreeMap<String, String>> {
    let options = mcap::read::Options::IgnoreEndMagic.into();
    let reader = mcap::read::LinearReader::new_with_options(bytes, options).ok()?;
    reader.map_while(Result::ok).find_map(|r| match r {
        mcap::records::Record::Metadata(m) if m.name == name => Some(m.metadata),
        _ => None,
    })
}
