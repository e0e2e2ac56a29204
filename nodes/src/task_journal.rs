//! The coordinator's task journal on its host's disk
//! (`coordinator::task::journal`'s records): read whole when opened — damage refused
//! naming the file, the record and its offset; a torn last record (a crash while
//! appending) cut off — then appended to, each record synced to the disk
//! (`fdatasync`) before [`TaskJournalFile::append`] returns, so that what the
//! coordinator acknowledges after it survives any crash of the host.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use coordinator::task::journal::{self, Replayed, TaskJournalRecord};

/// The journal file, open for appending.
#[derive(Debug)]
pub struct TaskJournalFile {
    file: File,
    path: PathBuf,
}

impl TaskJournalFile {
    /// Opens (or creates) the journal at `path` and reads it back. A torn last record
    /// is cut off the file (`torn_bytes` says how much); damage is refused.
    pub fn open(path: &Path) -> anyhow::Result<(Self, Replayed<TaskJournalRecord>)> {
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .open(path)
            .with_context(|| format!("opening the task journal {}", path.display()))?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .with_context(|| format!("reading the task journal {}", path.display()))?;
        let replayed: Replayed<TaskJournalRecord> = journal::decode(&bytes)
            .with_context(|| format!("the task journal {}", path.display()))?;
        if replayed.torn_bytes > 0 {
            file.set_len(replayed.intact_len as u64)
                .and_then(|()| file.sync_data())
                .with_context(|| format!("cutting the torn end of {}", path.display()))?;
        }
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
            },
            replayed,
        ))
    }

    /// Appends `record` and syncs it to the disk.
    pub fn append(&mut self, record: &TaskJournalRecord) -> anyhow::Result<()> {
        let bytes = journal::encode(record)?;
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.sync_data())
            .with_context(|| format!("appending to the task journal {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coop_protocol::task::{TaskOutcome, TaskRequest};

    fn request() -> TaskRequest {
        serde_json::from_value(serde_json::json!({
            "version": coop_protocol::PROTOCOL_VERSION,
            "carry": [{"position": [0.5, 0.0, 0.35], "orientation": [1.0, 0.0, 0.0, 0.0]}],
        }))
        .unwrap()
    }

    /// A fresh folder `name` for a test's journal, and the journal's path in it.
    fn fresh(name: &str) -> (PathBuf, PathBuf) {
        let dir = coop_testkit::paths::temp_out(name);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tasks.journal");
        std::fs::remove_file(&path).ok();
        (dir, path)
    }

    fn accepted(id: u64) -> TaskJournalRecord {
        TaskJournalRecord::Accepted {
            id,
            request: Box::new(request()),
        }
    }

    #[test]
    fn a_torn_append_is_cut_and_the_journal_goes_on() {
        let (dir, path) = fresh("task-journal");
        {
            let (mut j, back) = TaskJournalFile::open(&path).unwrap();
            assert!(back.records.is_empty());
            for id in 1..=3 {
                j.append(&accepted(id)).unwrap();
            }
            j.append(&TaskJournalRecord::Ended {
                id: 1,
                outcome: TaskOutcome::Done,
            })
            .unwrap();
        }
        let whole = std::fs::metadata(&path).unwrap().len();
        // A crash while appending the fourth: half of it on disk.
        let half = journal::encode(&accepted(4)).unwrap();
        OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(&half[..half.len() / 2])
            .unwrap();
        let (mut j, back) = TaskJournalFile::open(&path).unwrap();
        assert_eq!(back.records.len(), 4);
        assert_eq!(back.torn_bytes, half.len() / 2);
        assert_eq!(std::fs::metadata(&path).unwrap().len(), whole, "cut");
        let owed: Vec<u64> = journal::pending(&back.records)
            .iter()
            .map(|(id, _)| *id)
            .collect();
        assert_eq!(owed, [2, 3]);
        j.append(&accepted(4)).unwrap();
        drop(j);
        let (_, back) = TaskJournalFile::open(&path).unwrap();
        assert_eq!(back.records.len(), 5);
        assert_eq!(back.torn_bytes, 0);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_damaged_journal_is_refused_naming_the_file_and_the_record() {
        let (dir, path) = fresh("task-journal-damaged");
        {
            let (mut j, _) = TaskJournalFile::open(&path).unwrap();
            j.append(&accepted(1)).unwrap();
            j.append(&accepted(2)).unwrap();
        }
        let mut bytes = std::fs::read(&path).unwrap();
        let second = journal::encode(&accepted(1)).unwrap().len();
        bytes[second + journal::HEADER_LEN + 5] ^= 0x04;
        std::fs::write(&path, &bytes).unwrap();
        let e = format!("{:#}", TaskJournalFile::open(&path).unwrap_err());
        assert!(e.contains(&path.display().to_string()), "{e}");
        assert!(e.contains(&format!("record 1 at byte {second}")), "{e}");
        // Nothing was cut: the damage is left for a person to look at.
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        std::fs::remove_dir_all(&dir).ok();
    }
}
