//! The launcher's own Zenoh session: it watches the cell as an operator's tool would —
//! the coordinator's status and the world's truth — records them, turns them into the
//! run's metrics and trace, and feeds the live line. (States and commands are recorded
//! by the coordinator itself: watching them here would make every agent and the
//! coordinator send each message twice, which costs the loop measurable latency.)

use std::time::Instant;

use coop_protocol::keys::CellKeys;
use coop_protocol::task::{Phase, TaskEnded};
use coop_protocol::wire::{decode_any, decode_status};
use coop_protocol::{CellMode, CoordinatorStatus, Pose};
use nalgebra::{Isometry3, Translation3, Vector3, Vector6};
use zenoh::Wait;

use crate::metrics::{CycleValues, Recorder, torque_ratio};
use crate::record::{Channels, WorldTruth, create_record};
use crate::scenario::Scenario;

/// What the launcher sees of the cell.
pub struct Watch {
    session: zenoh::Session,
    timed: std::sync::mpsc::Receiver<Timed>,
    _status: zenoh::pubsub::Subscriber<()>,
    _truth: zenoh::pubsub::Subscriber<()>,
    _task_events: zenoh::pubsub::Subscriber<()>,
    keys: CellKeys,
    limits: Vec<Vec<f64>>,
    record: Option<(coop_record::Record, Channels)>,
    started: Instant,
    /// Metrics and trace, one sample per status message.
    pub recorder: Recorder,
    /// The latest status.
    pub last_status: Option<CoordinatorStatus>,
    /// The latest ground truth.
    pub last_truth: Option<WorldTruth>,
    /// Messages seen: states, commands, status, truth.
    pub seen: [u64; 4],
    /// Messages that did not decode.
    pub undecodable: u64,
    /// The tasks that ended, with their placement against the true pose.
    pub tasks: crate::metrics::TaskLog,
    /// The ids of the tasks the coordinator accepted (the task feeder fills it from
    /// its replies, which arrive on Zenoh's threads).
    pub accepted: std::sync::Arc<std::sync::Mutex<Vec<u64>>>,
    /// The calibrations' estimates against the truth the world publishes.
    pub calibration: crate::calibration_truth::CalibrationMetrics,
    calibration_truth: crate::calibration_truth::CalibrationTruth,
    true_internal: Option<super::true_internal::TrueInternal>,
    align: Align,
}

/// A status or truth message with the instant it arrived (taken in Zenoh's callback,
/// so the arrival times are exact to a few µs).
enum Timed {
    Status(Instant, Vec<u8>),
    Truth(Instant, Vec<u8>),
    TaskEnded(Vec<u8>),
}

/// Pairs each status with the object's true pose at the same moment. The world and
/// the coordinator stamp messages with their own clocks; each clock's offset to the
/// launcher's is the smallest (arrival − stamp) seen, which converges to the offset
/// plus the smallest transit time (tens of µs). The true pose is interpolated between
/// the two truth messages around the status.
#[derive(Default)]
struct Align {
    world_offset: Option<i128>,
    coordinator_offset: Option<i128>,
    truths: std::collections::VecDeque<WorldTruth>,
    statuses: std::collections::VecDeque<CoordinatorStatus>,
}

fn min_offset(slot: &mut Option<i128>, arrived_ns: u64, stamp_ns: u64) {
    let o = arrived_ns as i128 - stamp_ns as i128;
    *slot = Some(slot.map_or(o, |x| x.min(o)));
}

impl Align {
    fn truth_at(&self, t: &WorldTruth) -> i128 {
        t.time_ns as i128 + self.world_offset.unwrap_or(0)
    }

    /// The next status and the object pose (and nearest truth) at its time, when the
    /// truth around it has arrived (or `flush`).
    fn next(&mut self, flush: bool) -> Option<(CoordinatorStatus, Isometry3<f64>, usize)> {
        let s = self.statuses.front()?;
        let ts = s.time_ns as i128 + self.coordinator_offset.unwrap_or(0);
        let last = self.truths.back()?;
        if self.truth_at(last) < ts && !flush {
            return None;
        }
        let after = self
            .truths
            .iter()
            .position(|t| self.truth_at(t) >= ts)
            .unwrap_or(self.truths.len() - 1);
        let before = after.saturating_sub(1);
        let (a, b) = (&self.truths[before], &self.truths[after]);
        let (ta, tb) = (self.truth_at(a), self.truth_at(b));
        let x = if tb > ta {
            ((ts - ta) as f64 / (tb - ta) as f64).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let (pa, pb) = (pose(&a.object_pose), pose(&b.object_pose));
        let object = Isometry3::from_parts(
            Translation3::from(pa.translation.vector.lerp(&pb.translation.vector, x)),
            pa.rotation.slerp(&pb.rotation, x),
        );
        let nearest = if x < 0.5 { before } else { after };
        let s = self.statuses.pop_front()?;
        Some((s, object, nearest))
    }
}

fn pose(p: &Pose) -> Isometry3<f64> {
    p.to_isometry()
}

impl Watch {
    /// Opens the session listening on `listen` and, when `record` is given, the MCAP
    /// file.
    pub fn open(
        scenario: &Scenario,
        keys: CellKeys,
        listen: &str,
        low_latency: bool,
        zenoh_config: Option<std::path::PathBuf>,
        record: Option<&std::path::Path>,
    ) -> anyhow::Result<Self> {
        let session = coop_link::ZenohArgs {
            listen: vec![listen.to_string()],
            mode: Some("peer".into()),
            low_latency,
            zenoh_config,
            ..Default::default()
        }
        .open()?;
        let recording = match record {
            Some(p) => {
                let (b, ch) = create_record(p, scenario, "sim launch", false)?;
                Some((b.start()?, ch))
            }
            None => None,
        };
        let (tx, timed) = std::sync::mpsc::channel();
        let timed_sub = |key: String, truth: bool| {
            let tx = tx.clone();
            session
                .declare_subscriber(key.clone())
                .callback(move |s| {
                    let bytes = s.payload().to_bytes().to_vec();
                    let now = Instant::now();
                    let _ = tx.send(if truth {
                        Timed::Truth(now, bytes)
                    } else {
                        Timed::Status(now, bytes)
                    });
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))
        };
        let status_sub = timed_sub(keys.status(), false)?;
        let truth_sub = timed_sub(keys.sim_truth(), true)?;
        let tx_tasks = tx.clone();
        let task_sub = session
            .declare_subscriber(keys.task_events())
            .callback(move |s| {
                let _ = tx_tasks.send(Timed::TaskEnded(s.payload().to_bytes().to_vec()));
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to task events: {e}"))?;
        Ok(Self {
            timed,
            _status: status_sub,
            _truth: truth_sub,
            _task_events: task_sub,
            session,
            keys,
            limits: scenario
                .arms
                .iter()
                .map(|a| a.model.effort_limits())
                .collect(),
            record: recording,
            started: Instant::now(),
            recorder: Recorder::new(scenario.settle_time)
                .with_clearance(crate::truth_clearance::TruthClearance::of(scenario)),
            last_status: None,
            last_truth: None,
            seen: [0; 4],
            undecodable: 0,
            tasks: Default::default(),
            accepted: Default::default(),
            calibration: Default::default(),
            calibration_truth: crate::calibration_truth::CalibrationTruth::of(
                scenario,
                &crate::world::World::new(scenario),
            ),
            true_internal: super::true_internal::TrueInternal::of(scenario),
            align: Align::default(),
        })
    }

    /// The launcher's Zenoh session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Takes in everything that arrived.
    pub fn poll(&mut self) {
        while let Ok(m) = self.timed.try_recv() {
            match m {
                Timed::Truth(at, bytes) => match decode_any::<WorldTruth>(&bytes) {
                    Ok(t) => {
                        self.seen[3] += 1;
                        let arrived = self.ns_at(at);
                        min_offset(&mut self.align.world_offset, arrived, t.time_ns);
                        if let Some((r, ch)) = self.record.as_mut() {
                            r.write(ch.truth, arrived, t.clone());
                        }
                        self.align.truths.push_back(t.clone());
                        if self.align.truths.len() > 8 {
                            self.align.truths.pop_front();
                        }
                        let busy = self.last_status.as_ref().is_some_and(|s| s.task.is_some());
                        self.tasks.observe(&pose(&t.object_pose), busy);
                        self.last_truth = Some(t);
                    }
                    Err(_) => self.undecodable += 1,
                },
                Timed::TaskEnded(bytes) => match decode_any::<TaskEnded>(&bytes) {
                    Ok(t) => self.task_ended(&t),
                    Err(_) => self.undecodable += 1,
                },
                Timed::Status(at, bytes) => match decode_status(&bytes) {
                    Ok(m) => {
                        self.seen[2] += 1;
                        let arrived = self.ns_at(at);
                        if self
                            .last_status
                            .as_ref()
                            .is_some_and(|l| m.time_ns < l.time_ns)
                        {
                            // A restarted coordinator: a new clock.
                            self.align.coordinator_offset = None;
                        }
                        min_offset(&mut self.align.coordinator_offset, arrived, m.time_ns);
                        self.align.statuses.push_back(m.clone());
                        self.last_status = Some(m);
                    }
                    Err(_) => self.undecodable += 1,
                },
            }
        }
        self.observe_aligned(false);
    }

    /// A task ended: its placement against the object's true pose now (a task
    /// ends after its arms let go and retreated: the box is at rest).
    fn task_ended(&mut self, t: &TaskEnded) {
        let ended = crate::metrics::Ended {
            id: t.id,
            outcome: t.outcome,
            reason: t.reason.as_ref(),
            at_s: self.started.elapsed().as_secs_f64(),
            place: t.place.as_ref().map(pose),
            estimate: t.place_error,
        };
        let truth = self.last_truth.as_ref().map(|w| pose(&w.object_pose));
        self.tasks.ended(ended, truth.as_ref());
        if let (Some(report), Some(w)) = (&t.calibration, &self.last_truth) {
            // A world that predates `sensor_zero` gives none: its zero is unknown.
            let zeros: Option<Vec<_>> = w
                .arms
                .iter()
                .map(|a| a.sensor_zero.map(nalgebra::Vector6::from))
                .collect();
            let object = pose(&w.object_pose);
            let now = crate::calibration_truth::Now {
                zeros: zeros.as_deref().unwrap_or(&[]),
                object: &object,
            };
            let held = t.rest.as_ref().map(pose);
            self.calibration_truth
                .judge(report, held.as_ref(), &now, &mut self.calibration);
        }
    }

    /// The accepted tasks that have not ended (yet), by id.
    pub fn unfinished(&self) -> Vec<u64> {
        let accepted = self.accepted.lock().map(|a| a.clone()).unwrap_or_default();
        self.tasks.unfinished(&accepted)
    }

    fn ns_at(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.started).as_nanos() as u64
    }

    /// Metrics samples for every status whose moment the truth has covered.
    fn observe_aligned(&mut self, flush: bool) {
        while let Some((s, object, nearest)) = self.align.next(flush) {
            // The nearest truth, its object moved to the status's moment (the metrics
            // read its torques; the 3D view, its object pose).
            let mut truth = self.align.truths[nearest].clone();
            truth.object_pose = Pose::from_isometry(&object);
            if let Some((r, ch)) = self.record.as_mut() {
                // The 3D view at the status's moment, on the launcher's clock.
                let at = s.time_ns as i128 + self.align.coordinator_offset.unwrap_or(0);
                ch.scene.offer(r, at.max(0) as u64, &s, Some(&truth));
            }
            self.observe(&s, &object, &truth);
        }
    }

    /// One metrics sample from a status message and the truth at its moment, at the
    /// status's time on the launcher's clock (the run's time: it increases through
    /// every task and across coordinator restarts).
    fn observe(&mut self, s: &CoordinatorStatus, object: &Isometry3<f64>, truth: &WorldTruth) {
        if s.mode == CellMode::Starting {
            return;
        }
        // A service's errors count while the object is carried together.
        let carried = matches!(s.phase, Phase::Carry | Phase::Holding);
        let at = s.time_ns as i128 + self.align.coordinator_offset.unwrap_or(0);
        let t = at.max(0) as f64 * 1e-9;
        if self.recorder.trace.last().is_some_and(|l| t < l.t) {
            // A restarted coordinator's first status may come from before the last
            // one seen: the trace stays in order.
            return;
        }
        let absolute = pose(&s.absolute_pose);
        let reference = pose(&s.reference_pose);
        let internal: Vec<Vector6<f64>> = s.h_r_object.iter().map(|h| (*h).into()).collect();
        let desired: Vec<Vector6<f64>> = s.h_r_desired.iter().map(|h| (*h).into()).collect();
        let ratios = truth
            .arms
            .iter()
            .zip(&self.limits)
            .map(|(a, l)| torque_ratio(&a.tau_command, l))
            .collect();
        // The grasps' true internal force while carried (the nearest truth's wrenches,
        // at most half a truth period, 5 ms, from the status's moment).
        let internal_true = match self.true_internal.as_mut() {
            Some(m) if carried => m.at(s, truth),
            _ => None,
        };
        self.recorder.observe_values(&CycleValues {
            internal_true,
            t,
            phase: s.phase,
            task: s.task.as_ref().map(|p| p.id),
            carried,
            grasp_gap: truth.arms.iter().map(|a| a.grasp_gap).collect(),
            gripper_closed: truth.arms.iter().map(|a| a.gripper_closed).collect(),
            absolute: &absolute,
            reference_position: &reference.translation.vector,
            reference_orientation: &reference.rotation,
            e_o: [s.e_a[3], s.e_a[4], s.e_a[5]],
            object,
            internal: &internal,
            internal_desired: &desired,
            torque_ratio: ratios,
            joints: truth.arms.iter().map(|a| a.q.as_slice()).collect(),
            resting: truth.object_resting,
        });
    }

    /// The live status line.
    pub fn status_line(&self, duration: f64) -> String {
        let Some(s) = &self.last_status else {
            return format!(
                "{}: waiting for the coordinator…",
                self.keys.status().trim_end_matches("/coordinator/status")
            );
        };
        let e_p = Vector3::from([s.e_a[0], s.e_a[1], s.e_a[2]]).norm();
        let df = s
            .h_r_object
            .iter()
            .zip(&s.h_r_desired)
            .map(|(h, d)| Vector3::new(h[0] - d[0], h[1] - d[1], h[2] - d[2]).norm())
            .fold(0.0, f64::max);
        // Negative: not measured yet.
        let rtt: Vec<String> = s
            .links
            .iter()
            .map(|l| match l.rtt_ns {
                r if r < 0.0 => "—".to_string(),
                r => format!("{:.0}", r * 1e-3),
            })
            .collect();
        let validity: Vec<String> = s
            .links
            .iter()
            .map(|l| format!("{:.1}", l.validity_ns as f64 * 1e-6))
            .collect();
        // Why the cell does not move, when it holds.
        let hold = s
            .hold
            .as_ref()
            .map(|h| format!("  HOLD {h}"))
            .unwrap_or_default();
        let task = match &s.task {
            Some(t) => format!(
                " task {} {:>3.0} %{}",
                t.id,
                t.fraction * 100.0,
                if t.paused { " paused" } else { "" }
            ),
            None => String::new(),
        };
        format!(
            "t {:5.2}/{:.2} s  {:<8} {:<8}{task} |e_p| {:7.3} mm  |Δf_r| {:6.2} N  rtt [{}] µs  valid [{}] ms  holds {}  dropped {}/{}{hold}",
            // A scripted task's time, or how long a service has run.
            if s.phase == Phase::Carry && s.task.is_none() {
                s.task_time
            } else {
                self.started.elapsed().as_secs_f64()
            },
            duration,
            format!("{:?}", s.mode).to_lowercase(),
            s.phase.name(),
            e_p * 1e3,
            df,
            rtt.join(" "),
            validity.join(" "),
            s.holds,
            s.traffic.dropped_in,
            s.traffic.dropped_out
        )
    }

    /// Closes the session and the record, merging into it the coordinator's record
    /// at `coordinator_record` (states as received, commands as sent, status every
    /// cycle), its times moved onto the launcher's clock.
    pub fn finish(
        mut self,
        coordinator_record: Option<&std::path::Path>,
    ) -> anyhow::Result<(Recorder, Option<coop_record::RecordStats>)> {
        self.poll();
        self.observe_aligned(true);
        let offset = self.align.coordinator_offset.unwrap_or(0);
        let stats = match self.record {
            Some((mut r, ch)) => {
                if let Some(p) = coordinator_record {
                    // What was recorded up to a failure is kept; the rest is reported.
                    if let Err(e) = merge(&mut r, &ch, p, offset) {
                        eprintln!("sim launch: merging the coordinator's record: {e:#}");
                    }
                }
                Some(r.finish()?)
            }
            None => None,
        };
        self.session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok((self.recorder, stats))
    }
}

/// Copies the coordinator's record into `record`: its set-up, and its messages with
/// `offset` ns added to their log times (onto the launcher's clock) while their
/// publish times and sequence numbers stay the coordinator's own (`sim replay` reads
/// those).
fn merge(
    record: &mut coop_record::Record,
    ch: &Channels,
    path: &std::path::Path,
    offset: i128,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    // SAFETY: the file was closed by the coordinator before the launcher reads it, and
    // nothing else writes it.
    let bytes = unsafe { memmap2::Mmap::map(&file) }
        .with_context(|| format!("mapping {}", path.display()))?;
    if let Some(setup) = coop_nodes::record::read_metadata(&bytes, coop_scenario::SETUP_METADATA) {
        record.write_metadata(coop_scenario::SETUP_METADATA, setup);
    }
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m.with_context(|| format!("reading {}", path.display()))?;
        let Some(channel) = ch.coordinator.by_topic(&m.channel.topic) else {
            continue;
        };
        let json: Box<serde_json::value::RawValue> =
            serde_json::from_slice(&m.data).context("a recorded message is not JSON")?;
        let t = (m.log_time as i128 + offset).max(0) as u64;
        record.write_copy(channel, t, (m.publish_time, m.sequence), json);
    }
    Ok(())
}
