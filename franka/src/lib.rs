//! The Franka FR3 as a coop arm: [`Fr3Driver`] implements `coop_hardware::Driver`
//! over `franka-rs`, a Rust client of the Franka Control Interface (FCI v10).
//!
//! - **1 kHz torque control** on a thread of its own (`franka-rs`'s
//!   `ActiveTorqueControl`, which must stay on the thread that started it): each
//!   robot state becomes an [`ArmSample`]; the thread waits for the agent's answer up
//!   to [`Fr3Options::answer_within`] after the state arrived, then writes it — or the
//!   previous torques again, counted as a late answer, so the robot never misses a
//!   command because the agent was slow once.
//! - **Gravity by the robot.** The FR3 adds its own gravity compensation to what it is
//!   sent, so the thread sends τ − g(q), g from the robot's own model (the URDF it
//!   serves, evaluated by `franka::Model`). The agent builds its arm model from that
//!   same URDF ([`DriverInfo::description`]), so the two agree.
//! - **Wrench.** No wrist sensor: the robot's estimate `K_F_ext_hat_K` with
//!   [`Fr3Options::robot_wrench`], else zeros and the agent's momentum observer.
//! - **Faults.** A reflex or error of the robot ends the motion; it is kept as a
//!   [`RobotFault`] (its error names), the thread goes on reading states (so the
//!   agent goes on reporting) and waits for [`Driver::recover`], which runs the
//!   robot's automatic error recovery and starts torque control again.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use coop_hardware::{
    ArmSample, Driver, DriverInfo, FaultKind, Gravity, GripperCommand, RobotFault, Wake, WrenchFrom,
};
use franka::{FrankaError, Model, RealtimeConfig, Robot, RobotMode, RobotState, Torques};

/// The FR3's joints.
pub const JOINTS: usize = 7;

/// How an FR3 is reached and driven.
#[derive(Debug, Clone)]
pub struct Fr3Options {
    /// The robot's address (FCI), `host` or `host:port`.
    pub address: String,
    /// Require a real-time kernel and SCHED_FIFO, as libfranka does (a real robot);
    /// false against a simulator on a desktop kernel.
    pub realtime: bool,
    /// How long after a robot state the thread waits for the agent's torques before
    /// it writes the previous ones again. Below the 1 ms cycle, above the agent's
    /// command wait.
    pub answer_within: Duration,
    /// Report the robot's estimated external wrench as the wrist wrench.
    pub robot_wrench: bool,
    /// The largest change of the torques sent between two cycles, N·m: the robot
    /// aborts a motion whose commanded torque changes faster than 1000 N·m/s
    /// (`controller_torque_discontinuity`). The agent limits the rate of τ, but what is
    /// sent is τ − g(q), and g moves too; libfranka limits what it sends the same way.
    pub max_step: f64,
}

impl Fr3Options {
    /// An FR3 at `address` with the defaults: real time required, answers within
    /// 0.85 ms, no robot wrench.
    pub fn new(address: impl Into<String>) -> Self {
        Self {
            address: address.into(),
            realtime: true,
            answer_within: Duration::from_micros(850),
            robot_wrench: false,
            max_step: 0.95,
        }
    }
}

/// Counters of the torque thread.
#[derive(Debug, Default)]
pub struct Fr3Counters {
    /// Robot states read under torque control.
    pub cycles: AtomicU64,
    /// Cycles whose torques were the previous ones (the agent answered too late).
    pub late: AtomicU64,
    /// Cycles whose torques were limited to [`Fr3Options::max_step`].
    pub rate_limited: AtomicU64,
    /// Torque control (re)starts.
    pub starts: AtomicU64,
}

/// What the torque thread and the agent share.
struct Shared {
    /// The newest sample not taken yet.
    sample: Mutex<Option<ArmSample>>,
    /// The agent's torques and how many it has sent; notified on each.
    torques: Mutex<(u64, [f64; JOINTS])>,
    answered: Condvar,
    fault: Mutex<Option<RobotFault>>,
    /// Asked by `recover`: run the robot's recovery and start torque control again.
    recover: AtomicBool,
    stop: AtomicBool,
    counters: Fr3Counters,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// An FR3 under torque control.
pub struct Fr3Driver {
    info: DriverInfo,
    options: Fr3Options,
    robot: Arc<Robot>,
    model: Arc<Model>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    gripper_told: bool,
}

impl Fr3Driver {
    /// Connects to the robot, reads its URDF and builds its model; torque control
    /// starts with [`Driver::start`].
    pub fn connect(options: Fr3Options) -> anyhow::Result<Self> {
        let realtime = if options.realtime {
            RealtimeConfig::Enforce
        } else {
            RealtimeConfig::Ignore
        };
        let robot = Robot::new(&options.address, realtime)
            .with_context(|| format!("connecting to the FR3 at {}", options.address))?;
        let urdf = robot
            .robot_model()
            .with_context(|| format!("reading the URDF the FR3 at {} serves", options.address))?;
        let model = Model::from_urdf(&urdf)
            .with_context(|| format!("the URDF the FR3 at {} serves", options.address))?;
        let info = DriverInfo {
            name: format!("Franka FR3 at {}", options.address),
            rate_hz: 1000.0,
            wrench: if options.robot_wrench {
                WrenchFrom::RobotEstimate
            } else {
                WrenchFrom::Nothing
            },
            gravity: Gravity::ByRobot,
            description: Some(urdf),
        };
        Ok(Self {
            info,
            options,
            robot: Arc::new(robot),
            model: Arc::new(model),
            shared: Arc::new(Shared {
                sample: Mutex::new(None),
                torques: Mutex::new((0, [0.0; JOINTS])),
                answered: Condvar::new(),
                fault: Mutex::new(None),
                recover: AtomicBool::new(false),
                stop: AtomicBool::new(false),
                counters: Fr3Counters::default(),
            }),
            thread: None,
            gripper_told: false,
        })
    }

    /// The torque thread's counters.
    pub fn counters(&self) -> &Fr3Counters {
        &self.shared.counters
    }

    /// One robot state read now (before [`Driver::start`]).
    pub fn read_once(&self) -> anyhow::Result<RobotState> {
        Ok(self.robot.read_once()?)
    }
}

/// The robot's error names, as one kind: the first that names what stopped it.
pub fn classify(names: &[&str], mode: RobotMode) -> FaultKind {
    let has = |s: &str| names.iter().any(|n| n.contains(s));
    if mode == RobotMode::UserStopped {
        FaultKind::UserStop
    } else if has("communication_constraints") {
        FaultKind::Communication
    } else if has("discontinuity") {
        FaultKind::Discontinuity
    } else if has("reflex") || has("collision") {
        FaultKind::Collision
    } else if has("limit") || has("range_violation") || has("velocity_violation") {
        FaultKind::Limit
    } else {
        FaultKind::Other
    }
}

/// The fault an ended motion leaves: the exception's error names (or its message).
fn fault_of(error: &FrankaError, last: Option<&RobotState>) -> RobotFault {
    let mode = last.map_or(RobotMode::Other, |s| s.robot_mode);
    match error {
        FrankaError::Control(e) => {
            let mut names = e.last_motion_errors.names();
            if names.is_empty()
                && let Some(s) = last
            {
                names = s.current_errors.names();
            }
            RobotFault {
                kind: classify(&names, mode),
                detail: if names.is_empty() {
                    e.message.clone()
                } else {
                    names.join(", ")
                },
            }
        }
        other => RobotFault {
            kind: FaultKind::Other,
            detail: other.to_string(),
        },
    }
}

/// Gravity in the robot's base frame, m/s²: what the robot reports (`O_ddP_O`, from
/// its mounting as configured in Desk), or libfranka's default `[0, 0, −9.81]` when it
/// reports none (franka-sim sends zeros; no robot on Earth has no gravity).
pub fn earth(state: &RobotState) -> [f64; 3] {
    let g = state.O_ddP_O;
    if g.iter().map(|x| x * x).sum::<f64>() > 1.0 {
        g
    } else {
        [0.0, 0.0, -9.81]
    }
}

fn sample_of(s: &RobotState, robot_wrench: bool) -> ArmSample {
    ArmSample {
        q: s.q.to_vec(),
        qd: s.dq.to_vec(),
        wrench: if robot_wrench {
            s.K_F_ext_hat_K
        } else {
            [0.0; 6]
        },
    }
}

/// The torque thread: control while the robot takes torques, reading only while it
/// is faulted, until stopped.
fn run(robot: &Robot, model: &Model, shared: &Shared, options: &Fr3Options, wake: &Wake) {
    let publish = |s: &RobotState| {
        *lock(&shared.sample) = Some(sample_of(s, options.robot_wrench));
        wake();
    };
    while !shared.stop.load(Ordering::Relaxed) {
        if lock(&shared.fault).is_some() {
            // Faulted: states only, until the operator's recovery.
            match robot.read_once() {
                Ok(s) => publish(&s),
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
            if shared.recover.swap(false, Ordering::Relaxed) {
                match robot.automatic_error_recovery() {
                    Ok(()) => *lock(&shared.fault) = None,
                    Err(e) => {
                        *lock(&shared.fault) = Some(RobotFault {
                            kind: FaultKind::Other,
                            detail: format!("recovery refused: {e}"),
                        })
                    }
                }
            }
            continue;
        }
        let mut last: Option<RobotState> = None;
        let ended = control(robot, model, shared, options, &publish, &mut last);
        if let Err(e) = ended {
            if shared.stop.load(Ordering::Relaxed) {
                break;
            }
            *lock(&shared.fault) = Some(fault_of(&e, last.as_ref()));
        }
    }
}

/// One torque-control motion, until the robot ends it or the driver stops.
fn control(
    robot: &Robot,
    model: &Model,
    shared: &Shared,
    options: &Fr3Options,
    publish: &dyn Fn(&RobotState),
    last: &mut Option<RobotState>,
) -> Result<(), FrankaError> {
    let mut control = robot.start_torque_control()?;
    shared.counters.starts.fetch_add(1, Ordering::Relaxed);
    let mut answered = lock(&shared.torques).0;
    // The robot compensates gravity itself: zero is its own hold.
    let mut sent = [0.0; JOINTS];
    loop {
        let (state, _period) = control.read_once()?;
        let read_at = Instant::now();
        shared.counters.cycles.fetch_add(1, Ordering::Relaxed);
        publish(&state);
        // g(q) while the agent computes its torques, not after they come.
        let g = model.gravity_q(&state.q, state.m_total, &state.F_x_Ctotal, &earth(&state));
        let deadline = read_at + options.answer_within;
        let mut t = lock(&shared.torques);
        while t.0 == answered && !shared.stop.load(Ordering::Relaxed) {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                shared.counters.late.fetch_add(1, Ordering::Relaxed);
                break;
            }
            t = shared
                .answered
                .wait_timeout(t, left)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
        answered = t.0;
        let tau = t.1;
        drop(t);
        // Before the agent's first answer, gravity alone: the robot holds itself.
        let want: [f64; JOINTS] = if answered == 0 {
            [0.0; JOINTS]
        } else {
            std::array::from_fn(|k| tau[k] - g[k])
        };
        let mut limited = false;
        for k in 0..JOINTS {
            let step = (want[k] - sent[k]).clamp(-options.max_step, options.max_step);
            limited |= step != want[k] - sent[k];
            sent[k] += step;
        }
        if limited {
            shared.counters.rate_limited.fetch_add(1, Ordering::Relaxed);
        }
        let mut out = Torques::new(sent);
        let stopping = shared.stop.load(Ordering::Relaxed);
        if stopping {
            out.motion_finished = true;
        }
        *last = Some(state);
        control.write_once(&out)?;
        if stopping {
            return Ok(());
        }
    }
}

impl Driver for Fr3Driver {
    fn info(&self) -> &DriverInfo {
        &self.info
    }

    fn start(&mut self, wake: Wake) -> anyhow::Result<()> {
        let (robot, model, shared) = (self.robot.clone(), self.model.clone(), self.shared.clone());
        let options = self.options.clone();
        self.thread = Some(
            std::thread::Builder::new()
                .name("fr3-torque".into())
                .spawn(move || run(&robot, &model, &shared, &options, &wake))?,
        );
        Ok(())
    }

    fn take_sample(&mut self) -> Option<ArmSample> {
        lock(&self.shared.sample).take()
    }

    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        anyhow::ensure!(
            tau.len() == JOINTS && tau.iter().all(|x| x.is_finite()),
            "FR3 torques: {} values, all finite, expected {JOINTS}",
            tau.len()
        );
        let mut t = lock(&self.shared.torques);
        t.0 += 1;
        t.1.copy_from_slice(tau);
        drop(t);
        self.shared.answered.notify_one();
        Ok(())
    }

    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()> {
        // The Franka Hand is a server of its own (franka::Gripper), not driven here:
        // said once, not failed, so a cell without a hand still runs its phases.
        if command != GripperCommand::Keep && !self.gripper_told {
            self.gripper_told = true;
            eprintln!(
                "{}: no gripper is driven (asked {command:?})",
                self.info.name
            );
        }
        Ok(())
    }

    fn fault(&mut self) -> Option<RobotFault> {
        lock(&self.shared.fault).clone()
    }

    fn recover(&mut self) -> anyhow::Result<()> {
        self.shared.recover.store(true, Ordering::Relaxed);
        Ok(())
    }
}

impl Drop for Fr3Driver {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        self.shared.answered.notify_all();
        if let Some(t) = self.thread.take() {
            drop(t.join());
        }
        drop(self.robot.stop());
    }
}
