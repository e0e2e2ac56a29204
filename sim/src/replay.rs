//! `sim replay RUN.mcap`: feeds a coordinator core, built from the record's own
//! set-up, every input exactly as the record shows it was handled — states at their
//! receipt times, liveliness changes, timeouts, the close — and compares the
//! commands it produces with the recorded ones, field for field and bit for bit.
//! Equal commands prove that one set of rules ran in the recorded world and runs
//! here; the first difference is where to start debugging an incident.

use std::collections::VecDeque;
use std::path::Path;

use anyhow::Context;
use coop_protocol::ArmCommand;
use coop_scenario::{SETUP_METADATA, Scenario};
use coordinator::{CoordinatorCore, CoordinatorInput, InputRecord};

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Inputs fed to the core.
    pub inputs: u64,
    /// Recorded commands compared.
    pub commands: u64,
    /// Of those, commands the core produced differently (or not at all).
    pub differing: u64,
    /// Commands the core produced after the record's last one (a record cut off by a
    /// kill ends between an input and the commands it caused).
    pub after_end: u64,
    /// The first difference, in words.
    pub first_difference: Option<String>,
}

/// Why a record cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Not readable.
    #[error("{path}: {reason}")]
    Unreadable {
        /// The record.
        path: String,
        /// Why.
        reason: String,
    },
    /// It has no coordinator set-up (not a coordinator's, `sim run`'s or
    /// `sim launch`'s record, or one from before records carried it).
    #[error("{0}: no `coop.setup` metadata: not a record of a coordinator's inputs")]
    NoSetup(String),
    /// Messages were left out while recording.
    #[error(
        "{path}: the record is incomplete ({topic}: message sequence jumps from {from} to {to}: the writer left messages out), so it cannot be replayed bit for bit"
    )]
    Incomplete {
        /// The record.
        path: String,
        /// The channel with the gap.
        topic: String,
        /// Last sequence number before the gap.
        from: u32,
        /// First after it.
        to: u32,
    },
    /// Its set-up does not make a coordinator.
    #[error("{0}")]
    Setup(String),
}

/// One recorded message of the coordinator, in record order.
enum Item {
    /// An input with its time: a state from its arm's topic, any other from
    /// `/coordinator/input`.
    Input(Box<InputRecord>),
    Command(ArmCommand),
}

fn decode(topic: &str, publish_ns: u64, data: &[u8]) -> anyhow::Result<Option<Item>> {
    if topic == "/coordinator/input" {
        return Ok(Some(Item::Input(Box::new(serde_json::from_slice(data)?))));
    }
    let Some((arm, kind)) = topic.strip_prefix("/arm/").and_then(|r| r.split_once('/')) else {
        return Ok(None);
    };
    Ok(match kind {
        "state" => Some(Item::Input(Box::new(InputRecord {
            time_ns: publish_ns,
            input: CoordinatorInput::State {
                on: arm.parse()?,
                state: serde_json::from_slice(data)?,
            },
        }))),
        "command" => Some(Item::Command(serde_json::from_slice(data)?)),
        _ => None,
    })
}

/// The coordinator's messages of the record, in order, with its set-up; checks that
/// none was left out.
fn read(path: &Path) -> Result<(Scenario, Vec<Item>), ReplayError> {
    let unreadable = |reason: String| ReplayError::Unreadable {
        path: path.display().to_string(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| unreadable(e.to_string()))?;
    let setup = coop_nodes::record::read_metadata(&bytes, SETUP_METADATA)
        .ok_or_else(|| ReplayError::NoSetup(path.display().to_string()))?;
    let scenario =
        Scenario::from_setup_metadata(&setup).map_err(|e| ReplayError::Setup(e.to_string()))?;
    let mut items = Vec::new();
    let mut last_seq: std::collections::BTreeMap<String, u32> = Default::default();
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| unreadable(e.to_string()))?;
    for m in stream {
        // A record cut off by a kill reads up to its last flush.
        let Ok(m) = m else { break };
        let topic = m.channel.topic.as_str();
        let coordinator = topic == "/coordinator/status"
            || topic == "/coordinator/input"
            || topic.starts_with("/arm/");
        if !coordinator {
            continue;
        }
        let last = last_seq.insert(topic.to_string(), m.sequence).unwrap_or(0);
        if m.sequence != last.wrapping_add(1) {
            return Err(ReplayError::Incomplete {
                path: path.display().to_string(),
                topic: topic.to_string(),
                from: last,
                to: m.sequence,
            });
        }
        let item = decode(topic, m.publish_time, &m.data)
            .with_context(|| format!("{topic} message {}", m.sequence))
            .map_err(|e| unreadable(format!("{e:#}")))?;
        items.extend(item);
    }
    Ok((scenario, items))
}

/// The first field in which two commands differ (bit for bit), if any.
fn difference(recorded: &ArmCommand, replayed: &ArmCommand) -> Option<String> {
    let ints = [
        ("arm", recorded.arm as u64, replayed.arm as u64),
        ("seq", recorded.seq, replayed.seq),
        ("state_seq", recorded.state_seq, replayed.state_seq),
        (
            "state_sample_time_ns",
            recorded.state_sample_time_ns,
            replayed.state_sample_time_ns,
        ),
        ("send_time_ns", recorded.send_time_ns, replayed.send_time_ns),
        ("deadline_ns", recorded.deadline_ns, replayed.deadline_ns),
    ];
    if let Some((f, a, b)) = ints.iter().find(|(_, a, b)| a != b) {
        return Some(format!("{f}: recorded {a}, replayed {b}"));
    }
    if recorded.mode != replayed.mode {
        return Some(format!(
            "mode: recorded {:?}, replayed {:?}",
            recorded.mode, replayed.mode
        ));
    }
    (0..6)
        .find(|&j| recorded.d[j].to_bits() != replayed.d[j].to_bits())
        .map(|j| {
            format!(
                "d[{j}]: recorded {:e}, replayed {:e}",
                recorded.d[j], replayed.d[j]
            )
        })
}

/// Replays the record at `path`.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    let (scenario, items) = read(path)?;
    let mut core = CoordinatorCore::new(
        scenario.coordinator_config(),
        scenario.trajectory.clone(),
        scenario.internal.clone(),
    )
    .map_err(|e| ReplayError::Setup(e.to_string()))?;
    let mut produced: VecDeque<ArmCommand> = VecDeque::new();
    let mut report = ReplayReport {
        inputs: 0,
        commands: 0,
        differing: 0,
        after_end: 0,
        first_difference: None,
    };
    for item in items {
        match item {
            Item::Input(i) => {
                report.inputs += 1;
                core.handle(i.time_ns, &i.input);
            }
            Item::Command(recorded) => {
                report.commands += 1;
                let diff = match produced.pop_front() {
                    Some(replayed) => difference(&recorded, &replayed),
                    None => Some("the replayed core sent no command here".into()),
                };
                if let Some(d) = diff {
                    report.differing += 1;
                    report.first_difference.get_or_insert_with(|| {
                        format!(
                            "command {} (arm {}, seq {}): {d}",
                            report.commands, recorded.arm, recorded.seq
                        )
                    });
                }
            }
        }
        while let Some(c) = core.poll_command() {
            produced.push_back(c);
        }
        while core.poll_event().is_some() {}
    }
    report.after_end = produced.len() as u64;
    Ok(report)
}
