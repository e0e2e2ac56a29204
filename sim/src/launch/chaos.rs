//! `sim launch --chaos N`: kill -9 of the cell's processes at random moments, each
//! restarted after a pause, and what the rest did: how soon it reached its safe state,
//! how soon the restarted process rejoined, and whether the killed coordinator's
//! record reads up to its crash.
//!
//! The victims are the processes of the product — the coordinator and the agents.
//! The simulated world stands in for the arms' hardware and is not killed: a
//! restarted physics simulation would teleport the object back to its start.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coop_protocol::keys::CellKeys;
use coop_protocol::{AgentMode, ArmState, CellMode, CoordinatorStatus};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use zenoh::Wait;

/// What `--chaos` asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChaosOptions {
    /// Kills over the run.
    pub kills: u32,
    /// Seed of the moments and victims.
    pub seed: u64,
    /// Pause between a kill and the restart.
    pub restart_after: Duration,
}

/// A process of the cell that can be killed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Victim {
    /// The coordinator.
    Coordinator,
    /// Arm i's agent.
    Agent(usize),
}

/// One planned kill.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kill {
    /// After the cell started.
    pub at: Duration,
    /// Whom.
    pub victim: Victim,
}

/// `kills` moments spread over `[1.5 s, span − 1 s]` (one in each equal slot, at a
/// random place in its middle 60 %), each with a random victim among the coordinator
/// and `arms` agents. A kill falls due at its moment but waits until the cell runs
/// again after the previous one ([`Chaos::tick`]).
pub fn plan(o: &ChaosOptions, arms: usize, span_s: f64) -> Vec<Kill> {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let n = o.kills.max(1) as f64;
    let slot = ((span_s - 2.5) / n).max(0.0);
    (0..o.kills)
        .map(|i| {
            let at = 1.5 + slot * (i as f64 + rng.random_range(0.2..0.8));
            let v = rng.random_range(0..=arms);
            Kill {
                at: Duration::from_secs_f64(at),
                victim: if v == arms {
                    Victim::Coordinator
                } else {
                    Victim::Agent(v)
                },
            }
        })
        .collect()
}

/// What followed one kill.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChaosEvent {
    /// Whom.
    pub victim: Victim,
    /// When it was killed, s after the cell started.
    pub killed_at_s: f64,
    /// When it was started again, s after the cell started.
    pub restarted_at_s: f64,
    /// The rest reached its safe state this long after the kill, ms: for the
    /// coordinator, every agent reporting safe mode (the latest of them); for an
    /// agent, the coordinator's status in hold. None: not seen.
    pub reaction_ms: Option<f64>,
    /// The restarted process took part again this long after its restart, ms: the
    /// coordinator's status running; the agent's state following. None: not seen.
    pub rejoined_ms: Option<f64>,
    /// For the coordinator: its record of the life that was cut short.
    pub record: Option<RecordCheck>,
    /// The largest command validity the coordinator's last status stated before
    /// the kill, ms: an agent goes safe that long after its last command's sample,
    /// plus its hold (None: not seen).
    #[serde(default)]
    pub validity_ms: Option<f64>,
}

/// A killed coordinator's record, read after the run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecordCheck {
    /// File.
    pub path: String,
    /// Messages that read in order before the cut.
    pub messages: u64,
    /// Time of the last readable message on the coordinator's clock, s.
    pub last_s: f64,
    /// From the process's start to its kill, s (its clock starts shortly after).
    pub life_s: f64,
}

impl RecordCheck {
    /// Reads `path` (an MCAP file that may end mid-chunk) up to its first defect.
    pub fn read(path: &std::path::Path, life_s: f64) -> Self {
        let bytes = std::fs::read(path).unwrap_or_default();
        let (mut messages, mut last) = (0u64, 0u64);
        if let Ok(stream) = mcap::MessageStream::new(&bytes) {
            for m in stream.map_while(|m| m.ok()) {
                messages += 1;
                last = last.max(m.log_time);
            }
        }
        Self {
            path: path.display().to_string(),
            messages,
            last_s: last as f64 * 1e-9,
            life_s,
        }
    }
}

type Changes<T> = Arc<Mutex<Vec<(Instant, T)>>>;

/// The launcher's view of modes: every agent's mode changes and the cell's, with the
/// instant each arrived.
pub struct ModeWatch {
    _states: zenoh::pubsub::Subscriber<()>,
    _status: zenoh::pubsub::Subscriber<()>,
    agents: Changes<(u16, AgentMode)>,
    cell: Changes<CellMode>,
    /// The largest command validity of the last status, ns.
    validity_ns: Arc<std::sync::atomic::AtomicU64>,
}

impl ModeWatch {
    /// Subscribes on `session` (the launcher's) to every state and the status.
    pub fn open(session: &zenoh::Session, keys: &CellKeys, arms: usize) -> anyhow::Result<Self> {
        let agents: Changes<(u16, AgentMode)> = Arc::default();
        // Per arm: the last mode and sequence number seen (a sequence that starts
        // over is a restarted agent: its first mode counts as a change).
        let last = Arc::new(Mutex::new(vec![None::<(AgentMode, u64)>; arms]));
        let sink = agents.clone();
        let states = session
            .declare_subscriber(keys.all_states())
            .callback(move |s| {
                let Ok(st) = coop_protocol::wire::decode_any::<ArmState>(&s.payload().to_bytes())
                else {
                    return;
                };
                let mut last = last.lock().unwrap();
                if let Some(l) = last.get_mut(st.arm as usize) {
                    let changed = l.is_none_or(|(m, seq)| m != st.mode || st.seq < seq);
                    *l = Some((st.mode, st.seq));
                    if changed {
                        sink.lock()
                            .unwrap()
                            .push((Instant::now(), (st.arm, st.mode)));
                    }
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let cell: Changes<CellMode> = Arc::default();
        let sink = cell.clone();
        // A status clock that goes back is a restarted coordinator: its first mode
        // counts as a change.
        let last_time = std::sync::atomic::AtomicU64::new(0);
        let validity_ns: Arc<std::sync::atomic::AtomicU64> = Arc::default();
        let validity = validity_ns.clone();
        let status = session
            .declare_subscriber(keys.status())
            .callback(move |s| {
                let Ok(st) =
                    coop_protocol::wire::decode_any::<CoordinatorStatus>(&s.payload().to_bytes())
                else {
                    return;
                };
                let longest = st.links.iter().map(|l| l.validity_ns).max().unwrap_or(0);
                validity.store(longest, std::sync::atomic::Ordering::Relaxed);
                let mut v = sink.lock().unwrap();
                let before = last_time.swap(st.time_ns, std::sync::atomic::Ordering::Relaxed);
                let restarted = st.time_ns < before;
                if restarted || v.last().is_none_or(|(_, m)| *m != st.mode) {
                    v.push((Instant::now(), st.mode));
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Self {
            _states: states,
            _status: status,
            agents,
            cell,
            validity_ns,
        })
    }

    /// The largest command validity the last status stated, ms (None before one).
    pub fn validity_ms(&self) -> Option<f64> {
        let v = self.validity_ns.load(std::sync::atomic::Ordering::Relaxed);
        (v > 0).then_some(v as f64 * 1e-6)
    }

    /// The cell runs: the status says running and every arm's latest state follows.
    pub fn cell_running(&self, arms: usize) -> bool {
        let cell = self.cell.lock().unwrap().last().map(|(_, m)| *m);
        let agents = self.agents.lock().unwrap();
        cell == Some(CellMode::Running)
            && (0..arms as u16).all(|a| {
                agents
                    .iter()
                    .rev()
                    .find(|(_, (arm, _))| *arm == a)
                    .is_some_and(|(_, (_, m))| *m == AgentMode::Following)
            })
    }

    fn first_agent(&self, after: Instant, arm: u16, mode: AgentMode) -> Option<Instant> {
        self.agents
            .lock()
            .unwrap()
            .iter()
            .find(|(t, (a, m))| *t >= after && *a == arm && *m == mode)
            .map(|(t, _)| *t)
    }

    fn first_cell(&self, after: Instant, mode: CellMode) -> Option<Instant> {
        self.cell
            .lock()
            .unwrap()
            .iter()
            .find(|(t, m)| *t >= after && *m == mode)
            .map(|(t, _)| *t)
    }

    /// The reaction to a kill of `victim` at `killed`, restarted at `restarted`.
    pub fn reaction(
        &self,
        victim: Victim,
        arms: usize,
        killed: Instant,
        restarted: Instant,
    ) -> (Option<f64>, Option<f64>) {
        let ms = |t: Option<Instant>, from: Instant| t.map(|t| (t - from).as_secs_f64() * 1e3);
        match victim {
            Victim::Coordinator => {
                let safe: Option<Vec<Instant>> = (0..arms as u16)
                    .map(|a| self.first_agent(killed, a, AgentMode::Safe))
                    .collect();
                let latest = safe.and_then(|v| v.into_iter().max());
                (
                    ms(latest, killed),
                    ms(self.first_cell(restarted, CellMode::Running), restarted),
                )
            }
            Victim::Agent(i) => (
                ms(self.first_cell(killed, CellMode::Holding), killed),
                ms(
                    self.first_agent(restarted, i as u16, AgentMode::Following),
                    restarted,
                ),
            ),
        }
    }
}

/// The kills of one launch as they happen, and their outcome.
pub struct Chaos {
    plan: Vec<Kill>,
    next: usize,
    restart_after: Duration,
    started: Instant,
    /// Victims down, with their restart time and event index.
    down: Vec<(Victim, Instant, usize)>,
    events: Vec<Happened>,
    coordinator_life: u32,
    coordinator_spawned: Instant,
    record_of: Option<Box<dyn Fn(u32) -> std::path::PathBuf>>,
    modes: ModeWatch,
}

struct Happened {
    victim: Victim,
    killed: Instant,
    restarted: Option<Instant>,
    record: Option<(std::path::PathBuf, f64)>,
    validity_ms: Option<f64>,
}

impl Chaos {
    /// Kills per `plan` from `started`; `record_of(life)` is the coordinator's record
    /// file of each life (none when not recording).
    pub fn new(
        plan: Vec<Kill>,
        options: &ChaosOptions,
        started: Instant,
        modes: ModeWatch,
        record_of: Option<Box<dyn Fn(u32) -> std::path::PathBuf>>,
    ) -> Self {
        Self {
            plan,
            next: 0,
            restart_after: options.restart_after,
            started,
            down: Vec::new(),
            events: Vec::new(),
            coordinator_life: 0,
            coordinator_spawned: started,
            record_of,
            modes,
        }
    }

    /// Whether `v` is down (killed, not yet restarted).
    pub fn is_down(&self, v: Victim) -> bool {
        self.down.iter().any(|(d, _, _)| *d == v)
    }

    /// The coordinator's current life (0 before any restart).
    pub fn coordinator_life(&self) -> u32 {
        self.coordinator_life
    }

    /// Kills of the coordinator so far (each restarts the task: the run is longer).
    pub fn coordinator_kills(&self) -> usize {
        self.events
            .iter()
            .filter(|e| e.victim == Victim::Coordinator)
            .count()
    }

    /// Kills what is due — once the cell runs, so that each kill meets a running cell —
    /// and restarts what is due (`spawn(victim, life)` starts it again).
    pub fn tick(
        &mut self,
        coordinator: &mut super::children::Process,
        agents: &mut [super::children::Process],
        spawn: &mut dyn FnMut(Victim, u32) -> anyhow::Result<super::children::Process>,
    ) -> anyhow::Result<()> {
        let now = Instant::now();
        while let Some(k) = self.plan.get(self.next).copied() {
            if now < self.started + k.at
                || !self.down.is_empty()
                || !self.modes.cell_running(agents.len())
            {
                break;
            }
            self.next += 1;
            let record = match k.victim {
                Victim::Coordinator => {
                    coordinator.kill();
                    let life = (now - self.coordinator_spawned).as_secs_f64();
                    self.record_of
                        .as_ref()
                        .map(|f| (f(self.coordinator_life), life))
                }
                Victim::Agent(i) => {
                    agents[i].kill();
                    None
                }
            };
            eprintln!(
                "chaos: t {:.2} s kill -9 {:?}",
                (now - self.started).as_secs_f64(),
                k.victim
            );
            self.events.push(Happened {
                victim: k.victim,
                killed: now,
                restarted: None,
                record,
                validity_ms: self.modes.validity_ms(),
            });
            self.down
                .push((k.victim, now + self.restart_after, self.events.len() - 1));
        }
        let due: Vec<(Victim, Instant, usize)> =
            self.down.iter().copied().filter(|d| now >= d.1).collect();
        for (v, _, e) in due {
            match v {
                Victim::Coordinator => {
                    self.coordinator_life += 1;
                    *coordinator = spawn(v, self.coordinator_life)?;
                    self.coordinator_spawned = Instant::now();
                }
                Victim::Agent(i) => agents[i] = spawn(v, self.events.len() as u32)?,
            }
            self.events[e].restarted = Some(Instant::now());
            self.down.retain(|d| d.2 != e);
        }
        Ok(())
    }

    /// What followed each kill (read after the run).
    pub fn report(&self, arms: usize) -> Vec<ChaosEvent> {
        self.events
            .iter()
            .map(|h| {
                let restarted = h.restarted.unwrap_or(h.killed);
                let (reaction_ms, rejoined_ms) =
                    self.modes.reaction(h.victim, arms, h.killed, restarted);
                ChaosEvent {
                    victim: h.victim,
                    killed_at_s: (h.killed - self.started).as_secs_f64(),
                    restarted_at_s: (restarted - self.started).as_secs_f64(),
                    reaction_ms,
                    rejoined_ms: h.restarted.and(rejoined_ms),
                    record: h
                        .record
                        .as_ref()
                        .map(|(p, life)| RecordCheck::read(p, *life)),
                    validity_ms: h.validity_ms,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kills_are_spread_over_the_run_and_reproducible() {
        let o = ChaosOptions {
            kills: 4,
            seed: 3,
            restart_after: Duration::from_millis(300),
        };
        let p = plan(&o, 2, 12.0);
        assert_eq!(p, plan(&o, 2, 12.0));
        assert_eq!(p.len(), 4);
        for w in p.windows(2) {
            assert!(w[1].at - w[0].at > Duration::from_millis(900), "{p:?}");
        }
        assert!(p.iter().all(|k| k.at >= Duration::from_secs_f64(1.5)));
        assert!(p.iter().all(|k| k.at <= Duration::from_secs_f64(11.0)));
    }
}
