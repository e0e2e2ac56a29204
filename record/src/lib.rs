//! coop's MCAP recorder. Every process that records (`sim run`, `sim launch`, the
//! `coordinator --record`) writes the same kind of file: JSON messages with a
//! JSON-Schema per message type, one channel per topic, zstd-compressed chunks, so
//! Foxglove and the Python `mcap` reader open it directly (`docs/recording.md`).
//! Channels of already-encoded messages (the 3D view's protobuf ones, with their
//! descriptors as schemas) sit beside them: [`RecordBuilder::encoded_channel`].
//!
//! Serialisation and compression run on a writer thread; the control loop only hands
//! over owned messages. [`Record::write`] waits when the writer falls behind (for
//! simulated time, where nothing may be lost); [`Record::try_write`] never waits and
//! counts what it had to leave out (for real-time loops).
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! let mut b = coop_record::RecordBuilder::create("run.mcap".as_ref(), Default::default())?;
//! let ch = b.channel::<f64>("number", "/x")?;
//! let mut record = b.start()?;
//! record.write(ch, 0, 1.5);
//! let stats = record.finish()?;
//! # Ok(()) }
//! ```

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use anyhow::Context;
use schemars::JsonSchema;
use serde::Serialize;

type Writer = mcap::Writer<BufWriter<File>>;

/// A channel of the record (one topic, one message type).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel(u16);

/// A message that can write itself as JSON (type-erased for the writer thread).
trait Json: Send {
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()>;
}
impl<T: Serialize + Send> Json for T {
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        serde_json::to_writer(out, self)
    }
}

enum Item {
    Message(Entry),
    Metadata(mcap::records::Metadata),
}

/// A message to write: serialised to JSON on the writer thread, or already encoded.
enum Body {
    Json(Box<dyn Json>),
    Encoded(Vec<u8>),
}

struct Entry {
    channel: u16,
    log_ns: u64,
    publish_ns: u64,
    sequence: u32,
    message: Body,
}

impl Entry {
    fn new<T: Serialize + Send + 'static>(
        channel: Channel,
        (log_ns, publish_ns): (u64, u64),
        sequence: u32,
        message: T,
    ) -> Self {
        Self {
            channel: channel.0,
            log_ns,
            publish_ns,
            sequence,
            message: Body::Json(Box::new(message)),
        }
    }
}

/// Declares the channels of a record before it starts.
pub struct RecordBuilder {
    writer: Writer,
    schemas: BTreeMap<String, u16>,
    path: std::path::PathBuf,
}

impl RecordBuilder {
    /// Creates `path` and writes `metadata` (name `coop`) into it.
    pub fn create(path: &Path, metadata: BTreeMap<String, String>) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .profile("")
            .create(BufWriter::new(file))?;
        writer.write_metadata(&mcap::records::Metadata {
            name: "coop".into(),
            metadata,
        })?;
        Ok(Self {
            writer,
            schemas: BTreeMap::new(),
            path: path.to_path_buf(),
        })
    }

    /// Adds a metadata record named `name` (besides the `coop` one of `create`).
    pub fn metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> anyhow::Result<()> {
        self.writer.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata,
        })?;
        Ok(())
    }

    /// The id of schema `name`, written once (its data made by `data` the first time).
    fn schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: impl FnOnce() -> anyhow::Result<Vec<u8>>,
    ) -> anyhow::Result<u16> {
        if let Some(&id) = self.schemas.get(name) {
            return Ok(id);
        }
        let id = self.writer.add_schema(name, encoding, &data()?)?;
        self.schemas.insert(name.to_string(), id);
        Ok(id)
    }

    /// Adds topic `topic` carrying messages of type `T`, whose JSON-Schema is stored once
    /// under `schema_name`.
    pub fn channel<T: JsonSchema>(
        &mut self,
        schema_name: &str,
        topic: &str,
    ) -> anyhow::Result<Channel> {
        let schema = self.schema(schema_name, "jsonschema", || {
            Ok(serde_json::to_vec(&schemars::schema_for!(T))?)
        })?;
        let id = self
            .writer
            .add_channel(schema, topic, "json", &BTreeMap::new())?;
        Ok(Channel(id))
    }

    /// Adds topic `topic` whose messages arrive encoded already (e.g. protobuf, with
    /// its FileDescriptorSet as the schema): [`Record::write_encoded`].
    pub fn encoded_channel(
        &mut self,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
        topic: &str,
    ) -> anyhow::Result<Channel> {
        let id = self.schema(schema_name, schema_encoding, || Ok(schema.to_vec()))?;
        let id = self
            .writer
            .add_channel(id, topic, message_encoding, &BTreeMap::new())?;
        Ok(Channel(id))
    }

    /// Starts the writer thread.
    pub fn start(self) -> anyhow::Result<Record> {
        let (sender, receiver) = std::sync::mpsc::sync_channel(8192);
        let writer = self.writer;
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_entries(writer, receiver))
            .with_context(|| format!("starting the writer of {}", self.path.display()))?;
        Ok(Record {
            sender: Some(sender),
            writer: Some(handle),
            left_out: 0,
            sequences: Vec::new(),
        })
    }
}

/// The writer closes its chunk and flushes it to the file at least this often, so a
/// process killed at any moment (`kill -9`) leaves a file readable up to at most this
/// long before its end.
pub const FLUSH_EVERY: std::time::Duration = std::time::Duration::from_millis(50);

fn write_entries(mut writer: Writer, entries: Receiver<Item>) -> anyhow::Result<RecordStats> {
    use std::sync::mpsc::RecvTimeoutError;
    let mut buf = Vec::with_capacity(4096);
    let mut stats = RecordStats::default();
    let mut flushed = std::time::Instant::now();
    let mut dirty = false;
    loop {
        let e = match entries.recv_timeout(FLUSH_EVERY) {
            Ok(e) => e,
            Err(RecvTimeoutError::Timeout) => {
                if dirty {
                    writer.flush()?;
                    dirty = false;
                    flushed = std::time::Instant::now();
                }
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let e = match e {
            Item::Message(e) => e,
            Item::Metadata(m) => {
                writer.write_metadata(&m)?;
                continue;
            }
        };
        buf.clear();
        match e.message {
            Body::Json(m) => m.write_json(&mut buf)?,
            Body::Encoded(bytes) => buf = bytes,
        }
        let header = mcap::records::MessageHeader {
            channel_id: e.channel,
            sequence: e.sequence,
            log_time: e.log_ns,
            publish_time: e.publish_ns,
        };
        writer.write_to_known_channel(&header, &buf)?;
        stats.messages += 1;
        dirty = true;
        if flushed.elapsed() >= FLUSH_EVERY {
            // A finished chunk on disk: what a crash leaves is readable up to here.
            writer.flush()?;
            dirty = false;
            flushed = std::time::Instant::now();
        }
    }
    writer.finish()?;
    Ok(stats)
}

/// What a finished record holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written.
    pub messages: u64,
    /// Messages [`Record::try_write`] left out because the writer was behind.
    pub left_out: u64,
}

/// A record being written.
///
/// Every message handed over gets its channel's next `sequence` number (MCAP's
/// per-message field, counted per channel from 1), whether it is written or left out:
/// a reader finds what [`Record::try_write`] left out as gaps in a channel's sequence. `log_time` and
/// `publish_time` are both the time given, on the recording process's clock;
/// [`Record::write_copy`] keeps another record's.
pub struct Record {
    sender: Option<SyncSender<Item>>,
    writer: Option<std::thread::JoinHandle<anyhow::Result<RecordStats>>>,
    left_out: u64,
    sequences: Vec<u32>,
}

impl Record {
    /// Hands `message` at `t_ns` to the writer, waiting if it is behind. False once
    /// the writer has stopped (I/O error; [`Record::finish`] reports it).
    pub fn write<T: Serialize + Send + 'static>(
        &mut self,
        channel: Channel,
        t_ns: u64,
        message: T,
    ) -> bool {
        let sequence = self.next_sequence(channel);
        let entry = Entry::new(channel, (t_ns, t_ns), sequence, message);
        self.send(entry)
    }

    /// Writes a message copied from another record, keeping its `publish_time` and
    /// `sequence` (times on the clock of the process that recorded it) and logging
    /// it at `log_ns` (this record's clock). Waits like [`Record::write`].
    pub fn write_copy<T: Serialize + Send + 'static>(
        &mut self,
        channel: Channel,
        log_ns: u64,
        original: (u64, u32),
        message: T,
    ) -> bool {
        let (publish_ns, sequence) = original;
        self.send(Entry::new(channel, (log_ns, publish_ns), sequence, message))
    }

    /// Hands an encoded message (for a channel of [`RecordBuilder::encoded_channel`])
    /// at `t_ns` to the writer, waiting like [`Record::write`].
    pub fn write_encoded(&mut self, channel: Channel, t_ns: u64, bytes: Vec<u8>) -> bool {
        let sequence = self.next_sequence(channel);
        self.send(Entry {
            channel: channel.0,
            log_ns: t_ns,
            publish_ns: t_ns,
            sequence,
            message: Body::Encoded(bytes),
        })
    }

    /// Adds a metadata record named `name` (e.g. one copied from another record).
    pub fn write_metadata(&mut self, name: &str, metadata: BTreeMap<String, String>) -> bool {
        self.send_item(Item::Metadata(mcap::records::Metadata {
            name: name.into(),
            metadata,
        }))
    }

    fn next_sequence(&mut self, channel: Channel) -> u32 {
        let i = channel.0 as usize;
        if self.sequences.len() <= i {
            self.sequences.resize(i + 1, 0);
        }
        self.sequences[i] = self.sequences[i].wrapping_add(1);
        self.sequences[i]
    }

    fn send(&mut self, entry: Entry) -> bool {
        self.send_item(Item::Message(entry))
    }

    fn send_item(&mut self, item: Item) -> bool {
        let Some(s) = &self.sender else {
            return false;
        };
        if s.send(item).is_err() {
            self.sender = None;
            return false;
        }
        true
    }

    /// Like [`Record::write`] but never waits: a message that does not fit is left out
    /// and counted.
    pub fn try_write<T: Serialize + Send + 'static>(
        &mut self,
        channel: Channel,
        t_ns: u64,
        message: T,
    ) -> bool {
        let sequence = self.next_sequence(channel);
        let Some(s) = &self.sender else {
            return false;
        };
        match s.try_send(Item::Message(Entry::new(
            channel,
            (t_ns, t_ns),
            sequence,
            message,
        ))) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.left_out += 1;
                false
            }
            Err(TrySendError::Disconnected(_)) => {
                self.sender = None;
                false
            }
        }
    }

    /// Waits for the writer, writes the summary section and closes the file.
    pub fn finish(mut self) -> anyhow::Result<RecordStats> {
        self.sender = None;
        match self.writer.take().map(|h| h.join()) {
            Some(Ok(r)) => r.map(|s| RecordStats {
                left_out: self.left_out,
                ..s
            }),
            Some(Err(_)) => anyhow::bail!("the MCAP writer thread panicked"),
            None => Ok(RecordStats::default()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, JsonSchema)]
    struct Point {
        x: f64,
        label: String,
    }

    #[test]
    fn messages_come_back_in_order_on_their_channels() {
        let dir = std::env::temp_dir().join(format!("coop-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.mcap");
        let mut meta = BTreeMap::new();
        meta.insert("scenario".into(), "test".into());
        let mut b = RecordBuilder::create(&path, meta).unwrap();
        let a = b.channel::<Point>("test.Point", "/a").unwrap();
        let n = b.channel::<f64>("number", "/n").unwrap();
        let a2 = b.channel::<Point>("test.Point", "/a2").unwrap();
        let mut r = b.start().unwrap();
        for i in 0..100u64 {
            assert!(r.write(
                a,
                i,
                Point {
                    x: i as f64,
                    label: "p".into()
                }
            ));
            assert!(r.write(n, i, i as f64 * 0.5));
        }
        r.write(a2, 200, 0.0_f64);
        let stats = r.finish().unwrap();
        assert_eq!(stats.messages, 201);
        let bytes = std::fs::read(&path).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages.len(), 201);
        let on_a: Vec<f64> = messages
            .iter()
            .filter(|m| m.channel.topic == "/a")
            .map(|m| {
                serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()["x"]
                    .as_f64()
                    .unwrap()
            })
            .collect();
        assert_eq!(on_a, (0..100).map(|i| i as f64).collect::<Vec<_>>());
        let schema = messages[0].channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        // One sequence per channel, in the order handed over.
        let seq = |topic: &str| -> Vec<u32> {
            messages
                .iter()
                .filter(|m| m.channel.topic == topic)
                .map(|m| m.sequence)
                .collect()
        };
        assert_eq!(seq("/a"), (1..=100).collect::<Vec<_>>());
        assert_eq!(seq("/n"), (1..=100).collect::<Vec<_>>());
        assert_eq!(seq("/a2"), vec![1]);
        assert!(messages.iter().all(|m| m.publish_time == m.log_time));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_record_cut_off_at_any_moment_reads_up_to_its_last_flush() {
        let dir = std::env::temp_dir().join(format!("coop-record-cut-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cut.mcap");
        let mut b = RecordBuilder::create(&path, BTreeMap::new()).unwrap();
        let n = b.channel::<f64>("number", "/n").unwrap();
        let mut r = b.start().unwrap();
        for i in 0..500u64 {
            assert!(r.write(n, i, i as f64));
        }
        // The process "dies" now: the record is never finished (no footer). What the
        // file holds after the flush interval is every message written, readable in
        // order up to the cut.
        std::thread::sleep(FLUSH_EVERY * 3);
        let bytes = std::fs::read(&path).unwrap();
        let read: Vec<f64> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map_while(|m| m.ok())
            .map(|m| serde_json::from_slice::<f64>(&m.data).unwrap())
            .collect();
        assert_eq!(read, (0..500).map(|i| i as f64).collect::<Vec<_>>());
        r.finish().unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
