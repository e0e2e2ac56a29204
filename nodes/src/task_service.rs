//! The coordinator's task interface over Zenoh: three queryables (`<prefix>/<cell>/task`
//! takes a [`TaskRequest`], `<prefix>/<cell>/task/control` a [`TaskControl`]; both
//! answer a [`TaskReply`], CBOR; `<prefix>/<cell>/obstacles` takes an
//! [`ObstacleRequest`] and answers an [`ObstacleReply`]), and a validation thread. Queries arrive on Zenoh's
//! threads and go to the control loop's inbox like every other input; the loop asks
//! the core what validation starts from and hands the request to the validation
//! thread, which runs the (tens of milliseconds of) inverse kinematics off the
//! loop's thread and sends the result back through the inbox; the loop then submits
//! it to the core and answers the query.

use std::sync::mpsc::{Receiver, Sender, channel};

use coop_protocol::PROTOCOL_VERSION;
use coop_protocol::keys::CellKeys;
use coop_protocol::obstacle::{ObstacleReply, ObstacleRequest};
use coop_protocol::task::{Refusal, TaskControl, TaskReply, TaskRequest};
use coop_protocol::wire::{decode_any, encode};
use coordinator::task::{Validated, ValidationInput, Validator};
use zenoh::Wait;
use zenoh::query::{Query, Queryable};

/// A task input for the control loop.
pub(crate) enum TaskIncoming {
    /// A submission, undecoded.
    Submit { query: Query, bytes: Vec<u8> },
    /// A cancel, pause or resume, undecoded.
    Control { query: Query, bytes: Vec<u8> },
    /// An obstacle declared or removed at run time, undecoded.
    Obstacle { query: Query, bytes: Vec<u8> },
    /// A validation that ended.
    Checked {
        origin: Origin,
        result: Box<Result<Validated, Refusal>>,
    },
}

/// What a validation was for.
pub(crate) enum Origin {
    /// A submission, answered on its query.
    Submit(Query),
    /// A queued task checked again before it runs (its id).
    Revalidate(u64),
}

/// A request for the validation thread.
pub(crate) struct Job {
    pub origin: Origin,
    pub request: TaskRequest,
    pub input: ValidationInput,
}

/// The queryables and the validation thread; dropping it undeclares both and ends
/// the thread.
pub(crate) struct TaskService {
    _submit: Queryable<()>,
    _control: Queryable<()>,
    _obstacles: Queryable<()>,
    jobs: Sender<Job>,
}

/// The refusal of a payload that is not a request.
pub(crate) fn malformed(detail: String) -> Refusal {
    Refusal::new("malformed", detail)
}

/// Answers `query` with `reply` (CBOR: a `TaskReply`, an `ObstacleReply`). A client
/// that gave up is not an error.
pub(crate) fn answer(query: &Query, reply: &impl serde::Serialize) {
    let mut buf = Vec::new();
    encode(reply, &mut buf);
    if let Err(e) = query.reply(query.key_expr().clone(), buf).wait() {
        eprintln!(
            "coordinator: could not answer a query on {}: {e}",
            query.key_expr()
        );
    }
}

/// Decodes an obstacle's declaration.
pub(crate) fn decode_obstacle(bytes: &[u8]) -> Result<ObstacleRequest, ObstacleReply> {
    decode_any::<ObstacleRequest>(bytes)
        .map_err(|e| ObstacleReply::refused(format!("malformed: {e}")))
}

/// A refused reply.
pub(crate) fn refused(refusal: Refusal) -> TaskReply {
    TaskReply::refused(None, refusal)
}

/// Decodes a submission.
pub(crate) fn decode_request(bytes: &[u8]) -> Result<TaskRequest, Refusal> {
    decode_any::<TaskRequest>(bytes).map_err(|e| malformed(e.to_string()))
}

/// Decodes a control.
pub(crate) fn decode_control(bytes: &[u8]) -> Result<TaskControl, Refusal> {
    let c = decode_any::<TaskControl>(bytes).map_err(|e| malformed(e.to_string()))?;
    if c.version != PROTOCOL_VERSION {
        return Err(malformed(format!(
            "protocol version {}, expected {PROTOCOL_VERSION}",
            c.version
        )));
    }
    Ok(c)
}

impl TaskService {
    /// Declares the queryables of `keys` on `session`, each query sent to the loop
    /// through `to_loop` (wrapped by `wrap`), and starts the validation thread.
    pub(crate) fn start<T: Send + 'static>(
        session: &zenoh::Session,
        keys: &CellKeys,
        validator: Validator,
        to_loop: Sender<T>,
        wrap: fn(TaskIncoming) -> T,
    ) -> anyhow::Result<Self> {
        let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
        let payload = |q: &Query| {
            q.payload()
                .map(|p| p.to_bytes().to_vec())
                .unwrap_or_default()
        };
        let tx = to_loop.clone();
        let submit = session
            .declare_queryable(keys.task())
            .callback(move |query| {
                let bytes = payload(&query);
                let _ = tx.send(wrap(TaskIncoming::Submit { query, bytes }));
            })
            .wait()
            .map_err(zerr)?;
        let tx = to_loop.clone();
        let control = session
            .declare_queryable(keys.task_control())
            .callback(move |query| {
                let bytes = payload(&query);
                let _ = tx.send(wrap(TaskIncoming::Control { query, bytes }));
            })
            .wait()
            .map_err(zerr)?;
        let tx = to_loop.clone();
        let obstacles = session
            .declare_queryable(keys.obstacles())
            .callback(move |query| {
                let bytes = payload(&query);
                let _ = tx.send(wrap(TaskIncoming::Obstacle { query, bytes }));
            })
            .wait()
            .map_err(zerr)?;
        let (jobs, queue) = channel::<Job>();
        std::thread::Builder::new()
            .name("task-validation".into())
            .spawn(move || validate_jobs(validator, queue, to_loop, wrap))?;
        Ok(Self {
            _submit: submit,
            _control: control,
            _obstacles: obstacles,
            jobs,
        })
    }

    /// Hands a validation to the validation thread; false if the thread ended (a
    /// submission is answered so).
    pub(crate) fn validate(&self, job: Job) -> bool {
        match self.jobs.send(job) {
            Ok(()) => true,
            Err(std::sync::mpsc::SendError(job)) => {
                if let Origin::Submit(query) = &job.origin {
                    answer(
                        query,
                        &refused(malformed("the validation thread ended".into())),
                    );
                }
                false
            }
        }
    }
}

/// The validation thread: one job at a time, each result back to the loop.
fn validate_jobs<T>(
    mut validator: Validator,
    queue: Receiver<Job>,
    to_loop: Sender<T>,
    wrap: fn(TaskIncoming) -> T,
) {
    // Inherited from a real-time coordinator: validation must not preempt the loop.
    crate::realtime::lower_this_thread();
    while let Ok(job) = queue.recv() {
        let result = validator.check(job.request, job.input);
        let checked = TaskIncoming::Checked {
            origin: job.origin,
            result: Box::new(result),
        };
        if to_loop.send(wrap(checked)).is_err() {
            return;
        }
    }
}
