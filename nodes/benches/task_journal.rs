//! What the task journal costs a task: one record appended and synced to the disk
//! (`TaskJournalFile::append`, `fdatasync`), and reading a journal of 1 000 records
//! back. On the disk of `target/` (not a tmpfs: a sync there would cost nothing).

use coop_nodes::task_journal::TaskJournalFile;
use coop_protocol::task::TaskRequest;
use coordinator::task::journal::{self, TaskJournalRecord};
use criterion::{Criterion, criterion_group, criterion_main};

fn record(id: u64) -> TaskJournalRecord {
    let request: TaskRequest = serde_json::from_value(serde_json::json!({
        "version": coop_protocol::PROTOCOL_VERSION,
        "carry": [
            {"position": [0.6, 0.0, 0.35], "orientation": [0.966, 0.0, 0.0, 0.259]},
            {"position": [0.3, 0.0, 0.35], "orientation": [1.0, 0.0, 0.0, 0.0]},
        ],
        "squeeze": [[0.0, -20.0, 0.0, 0.0, 0.0, 0.0]],
    }))
    .expect("a request");
    TaskJournalRecord::Accepted {
        id,
        request: Box::new(request),
    }
}

fn bench(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-journal");
    std::fs::create_dir_all(&dir).expect("a folder");
    let path = dir.join("tasks.journal");
    std::fs::remove_file(&path).ok();
    let (mut file, _) = TaskJournalFile::open(&path).expect("a journal");
    let mut id = 0;
    c.bench_function(
        "task journal: append one accepted task and fdatasync",
        |b| {
            b.iter(|| {
                id += 1;
                file.append(&record(id)).expect("appended")
            })
        },
    );
    let bytes: Vec<u8> = (0..1000)
        .flat_map(|i| journal::encode(&record(i)).expect("encoded"))
        .collect();
    c.bench_function("task journal: read back 1 000 records", |b| {
        b.iter(|| journal::decode::<TaskJournalRecord>(&bytes).expect("read"))
    });
    std::fs::remove_dir_all(&dir).ok();
}

criterion_group!(benches, bench);
criterion_main!(benches);
