//! The accepted tasks' journal: an append-only sequence of records, each framed so
//! that a reader tells a write cut short by a crash (the last record incomplete:
//! dropped, and the file to be cut there) from damage (a complete header or payload
//! that fails its checksum: refused, naming the record and its offset). Sans-IO:
//! records to bytes and bytes to records; the coordinator's shell owns the file,
//! appends each record and syncs it before it acknowledges what the record says.
//!
//! A record on disk, all integers little-endian:
//!
//! | bytes | what |
//! |---|---|
//! | 4 | the payload's length |
//! | 4 | CRC-32 (IEEE) of those 4 bytes: a torn length is not read as one |
//! | 4 | CRC-32 of the payload |
//! | length | the payload: one JSON document |
//!
//! A crash while appending leaves a prefix of the last record: fewer than 12 header
//! bytes, or a valid header and fewer payload bytes than it says. Anything else that
//! does not check is damage.

use coop_protocol::task::{TaskOutcome, TaskRequest};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The bytes before each payload.
pub const HEADER_LEN: usize = 12;

/// The largest payload a record may have, bytes (a task request is a few kB).
pub const MAX_PAYLOAD: usize = 1 << 20;

/// What the coordinator's journal holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "record", rename_all = "snake_case")]
pub enum TaskJournalRecord {
    /// A task accepted with its request: acknowledged `accepted` only once this
    /// record is on disk.
    Accepted {
        /// Its id.
        id: u64,
        /// The request as it was accepted (boxed: it is most of a record).
        request: Box<TaskRequest>,
    },
    /// A task ended (done, refused, cancelled, aborted): not to be run again.
    Ended {
        /// Its id.
        id: u64,
        /// How.
        outcome: TaskOutcome,
    },
}

/// Of a journal's records, the tasks accepted and not ended, in the order they were
/// accepted (the first is the one that was running, if any ran).
pub fn pending(records: &[TaskJournalRecord]) -> Vec<(u64, TaskRequest)> {
    let mut open: Vec<(u64, TaskRequest)> = Vec::new();
    for r in records {
        match r {
            TaskJournalRecord::Accepted { id, request } => open.push((*id, (**request).clone())),
            TaskJournalRecord::Ended { id, .. } => open.retain(|(k, _)| k != id),
        }
    }
    open
}

/// Why a journal cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JournalError {
    /// A complete header whose length fails its checksum.
    #[error("record {index} at byte {offset}: its header is damaged (length checksum)")]
    Header {
        /// Its place among the records, from 0.
        index: usize,
        /// Where it starts, bytes.
        offset: usize,
    },
    /// A length no record has.
    #[error("record {index} at byte {offset}: a length of {len} bytes (at most {MAX_PAYLOAD})")]
    Length {
        /// Its place among the records, from 0.
        index: usize,
        /// Where it starts, bytes.
        offset: usize,
        /// The length its header gives.
        len: usize,
    },
    /// A complete payload that fails its checksum.
    #[error(
        "record {index} at byte {offset}: its payload is damaged (checksum {found:08x}, the header says {expected:08x})"
    )]
    Payload {
        /// Its place among the records, from 0.
        index: usize,
        /// Where it starts, bytes.
        offset: usize,
        /// The checksum its header gives.
        expected: u32,
        /// The payload's.
        found: u32,
    },
    /// A payload that checks but is no record.
    #[error("record {index} at byte {offset}: {reason}")]
    Decode {
        /// Its place among the records, from 0.
        index: usize,
        /// Where it starts, bytes.
        offset: usize,
        /// What the decoder said.
        reason: String,
    },
}

/// A journal read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed<R> {
    /// The complete records, in order.
    pub records: Vec<R>,
    /// The length of the intact part, bytes: the file is cut here before anything
    /// is appended.
    pub intact_len: usize,
    /// The bytes of a last record cut short, dropped (0: none).
    pub torn_bytes: usize,
}

/// `record` framed for appending.
pub fn encode<R: Serialize>(record: &R) -> Result<Vec<u8>, serde_json::Error> {
    let payload = serde_json::to_vec(record)?;
    let len = (payload.len() as u32).to_le_bytes();
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&len);
    out.extend_from_slice(&crc32fast::hash(&len).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"))
}

/// The records of the journal `bytes`, a torn last record dropped, damage refused.
pub fn decode<R: DeserializeOwned>(bytes: &[u8]) -> Result<Replayed<R>, JournalError> {
    let mut records = Vec::new();
    let mut at = 0;
    while bytes.len() - at >= HEADER_LEN {
        let (index, offset) = (records.len(), at);
        let len = u32_at(bytes, at);
        if crc32fast::hash(&bytes[at..at + 4]) != u32_at(bytes, at + 4) {
            return Err(JournalError::Header { index, offset });
        }
        let len = len as usize;
        if len > MAX_PAYLOAD {
            return Err(JournalError::Length { index, offset, len });
        }
        let Some(payload) = bytes.get(at + HEADER_LEN..at + HEADER_LEN + len) else {
            break;
        };
        let (expected, found) = (u32_at(bytes, at + 8), crc32fast::hash(payload));
        if found != expected {
            return Err(JournalError::Payload {
                index,
                offset,
                expected,
                found,
            });
        }
        let record = serde_json::from_slice(payload).map_err(|e| JournalError::Decode {
            index,
            offset,
            reason: e.to_string(),
        })?;
        records.push(record);
        at += HEADER_LEN + len;
    }
    Ok(Replayed {
        records,
        intact_len: at,
        torn_bytes: bytes.len() - at,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn request(z: f64) -> TaskRequest {
        serde_json::from_value(serde_json::json!({
            "version": coop_protocol::PROTOCOL_VERSION,
            "carry": [{"position": [0.5, 0.0, z], "orientation": [1.0, 0.0, 0.0, 0.0]}],
        }))
        .unwrap()
    }

    fn journal(n: usize) -> (Vec<TaskJournalRecord>, Vec<u8>) {
        let mut records = Vec::new();
        for id in 1..=n as u64 {
            records.push(TaskJournalRecord::Accepted {
                id,
                request: Box::new(request(0.3 + id as f64 * 0.01)),
            });
            if id % 2 == 1 {
                records.push(TaskJournalRecord::Ended {
                    id,
                    outcome: TaskOutcome::Done,
                });
            }
        }
        let bytes = records.iter().flat_map(|r| encode(r).unwrap()).collect();
        (records, bytes)
    }

    #[test]
    fn the_pending_tasks_are_the_accepted_ones_not_ended_in_order() {
        let (records, bytes) = journal(5);
        let back: Replayed<TaskJournalRecord> = decode(&bytes).unwrap();
        assert_eq!(back.records, records);
        assert_eq!((back.intact_len, back.torn_bytes), (bytes.len(), 0));
        let ids: Vec<u64> = pending(&back.records).iter().map(|(id, _)| *id).collect();
        assert_eq!(ids, [2, 4]);
        assert_eq!(pending(&back.records)[1].1, request(0.3 + 4.0 * 0.01));
    }

    #[test]
    fn damage_is_refused_naming_the_record_and_its_offset() {
        let (_, bytes) = journal(3);
        let second = encode(&journal(3).0[0]).unwrap().len();
        // A payload byte of the second record.
        let mut bad = bytes.clone();
        bad[second + HEADER_LEN + 3] ^= 0x20;
        let e = decode::<TaskJournalRecord>(&bad).unwrap_err();
        assert!(matches!(e, JournalError::Payload { index: 1, offset, .. } if offset == second));
        assert!(
            e.to_string()
                .starts_with(&format!("record 1 at byte {second}: its payload"))
        );
        // Its length.
        let mut bad = bytes.clone();
        bad[second] ^= 0x01;
        let e = decode::<TaskJournalRecord>(&bad).unwrap_err();
        assert_eq!(
            e,
            JournalError::Header {
                index: 1,
                offset: second
            }
        );
    }

    proptest! {
        /// A journal cut anywhere (a crash while appending) reads back as the records
        /// that were whole, and says where to cut it.
        #[test]
        fn a_journal_cut_anywhere_is_its_whole_records(cut in 0usize..2000) {
            let (records, bytes) = journal(6);
            let cut = cut.min(bytes.len());
            let back: Replayed<TaskJournalRecord> = decode(&bytes[..cut]).unwrap();
            let mut whole = 0;
            let mut n = 0;
            for r in &records {
                let len = encode(r).unwrap().len();
                if whole + len > cut {
                    break;
                }
                whole += len;
                n += 1;
            }
            prop_assert_eq!(&back.records[..], &records[..n]);
            prop_assert_eq!(back.intact_len, whole);
            prop_assert_eq!(back.torn_bytes, cut - whole);
        }

        /// Any one bit flipped in a whole record is refused, never read as another
        /// record or as a torn end.
        #[test]
        fn any_flipped_bit_is_refused(byte in 0usize..2000, bit in 0u8..8) {
            let (_, bytes) = journal(4);
            let byte = byte % bytes.len();
            let mut bad = bytes.clone();
            bad[byte] ^= 1 << bit;
            prop_assert!(decode::<TaskJournalRecord>(&bad).is_err());
        }
    }
}
