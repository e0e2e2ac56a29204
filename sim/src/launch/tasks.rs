//! A service scenario's `[[tasks]]`, submitted over Zenoh while the cell runs, as a
//! user's program would (`coop task submit` does the same): each at its time counted
//! from the moment the cell first runs; the coordinator's replies are logged.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coop_protocol::keys::CellKeys;
use coop_protocol::task::{ReplyOutcome, TaskReply};
use coop_protocol::wire::{decode_any, encode};
use zenoh::Wait;

use crate::scenario::ScheduledTask;

/// The tasks still to submit.
pub struct TaskFeeder {
    due: VecDeque<ScheduledTask>,
    key: String,
    origin: Option<Instant>,
    accepted: Arc<Mutex<Vec<u64>>>,
}

impl TaskFeeder {
    /// The tasks of a scenario, for the cell of `keys`; the ids of those accepted go
    /// to `accepted`.
    pub fn new(tasks: &[ScheduledTask], keys: &CellKeys, accepted: Arc<Mutex<Vec<u64>>>) -> Self {
        Self {
            due: tasks.iter().cloned().collect(),
            key: keys.task(),
            origin: None,
            accepted,
        }
    }

    /// Submits the tasks that are due; `running`: the cell has started running.
    pub fn tick(&mut self, session: &zenoh::Session, running: bool) {
        if self.due.is_empty() {
            return;
        }
        let origin = match self.origin {
            Some(o) => o,
            None if running => *self.origin.insert(Instant::now()),
            None => return,
        };
        while self
            .due
            .front()
            .is_some_and(|t| origin.elapsed() >= Duration::from_secs_f64(t.at))
        {
            let task = self.due.pop_front().expect("just seen");
            let mut buf = Vec::new();
            encode(&task.request, &mut buf);
            let at = task.at;
            let accepted = self.accepted.clone();
            let sent = session
                .get(&self.key)
                .payload(buf)
                .timeout(Duration::from_secs(10))
                .callback(move |reply| match reply.result() {
                    Ok(sample) => match decode_any::<TaskReply>(&sample.payload().to_bytes()) {
                        Ok(r) if r.outcome == ReplyOutcome::Accepted => {
                            if let (Some(id), Ok(mut a)) = (r.id, accepted.lock()) {
                                a.push(id);
                            }
                            eprintln!(
                                "sim launch: task of t = {at} s accepted as task {}",
                                r.id.unwrap_or(0)
                            )
                        }
                        Ok(r) => eprintln!(
                            "sim launch: task of t = {at} s refused: {}",
                            r.refusal.map_or("?".into(), |f| f.to_string())
                        ),
                        Err(e) => eprintln!("sim launch: task reply: {e}"),
                    },
                    Err(e) => eprintln!("sim launch: task of t = {at} s: error reply {e:?}"),
                })
                .wait();
            if let Err(e) = sent {
                eprintln!("sim launch: could not submit the task of t = {at} s: {e}");
            }
        }
    }
}
