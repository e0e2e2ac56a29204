//! Helpers shared by the coordinator core's tests.
#![allow(dead_code)]

use coop_protocol::ArmState;
use coop_testkit::states::StateExt;
use coordinator::{ControllerConfig, CoordinatorConfig, Gains, TimingConfig};
use nalgebra::Isometry3;

/// Two 6-joint arms gripping at y = ∓0.2 m, commands valid 3 ms, default timing.
pub fn two_arm_config() -> CoordinatorConfig {
    CoordinatorConfig {
        controller: ControllerConfig::with_gains(Gains::critically_damped(
            10.0, [1.0; 6], [20.0; 6],
        )),
        grasp_offsets: vec![
            Isometry3::translation(0.0, -0.2, 0.0),
            Isometry3::translation(0.0, 0.2, 0.0),
        ],
        dofs: vec![6, 6],
        validity: coordinator::Validity::Fixed(3_000_000),
        deflection_correction: None,
        internal_blend_s: 0.0,
        timing: TimingConfig::default(),
        hold_internal_fraction: 0.5,
        trip: None,
        service: None,
        schedule: None,
        settle_time: 0.0,
        clearance: None,
        calibration: None,
    }
}

/// A core on `config` whose task holds the object level at `position`, squeezing
/// with nothing.
pub fn holding_core(config: CoordinatorConfig, position: [f64; 3]) -> CoordinatorCore {
    let hold = coordinator::Waypoint {
        time: 0.0,
        position: position.into(),
        orientation: nalgebra::UnitQuaternion::identity(),
    };
    let trajectory =
        coordinator::Trajectory::new(vec![hold], coordinator::Timing::MinimumJerk).unwrap();
    let internal = coordinator::InternalSchedule::new(1, Vec::new()).unwrap();
    CoordinatorCore::new(config, trajectory, internal).unwrap()
}

/// A valid 6-joint arm state at end-effector height 0.3 m, y = `y`, with Λ = 3 I,
/// μ = `mu`, moving along x at `twist_x`, feeling `wrench`.
pub fn arm_state(
    arm: u16,
    seq: u64,
    sample: u64,
    y: f64,
    twist_x: f64,
    mu: [f64; 6],
    wrench: [f64; 6],
) -> ArmState {
    coop_testkit::states::arm_state(arm, seq, sample, 6, [0.0, y, 0.3])
        .with_twist([twist_x, 0.0, 0.0, 0.0, 0.0, 0.0])
        .with_mu(mu)
        .with_wrench(wrench)
}

use coop_protocol::ArmCommand;
use coordinator::{CoordinatorCore, CoordinatorInput, Event, StateRejected};

/// Everything the core has to say after an input: its commands and events.
#[derive(Debug, Default)]
pub struct Out {
    /// Commands, in the order polled.
    pub commands: Vec<ArmCommand>,
    /// Events, oldest first.
    pub events: Vec<Event>,
}

impl Out {
    /// Whether a step ran (at the deadline: `Some(true)`).
    pub fn stepped(&self) -> Option<bool> {
        self.events.iter().find_map(|e| match e {
            Event::Stepped { deadline, .. } => Some(*deadline),
            _ => None,
        })
    }
}

/// Drains the core's polls.
pub fn drain(c: &mut CoordinatorCore) -> Out {
    let mut out = Out::default();
    while let Some(cmd) = c.poll_command() {
        out.commands.push(cmd);
    }
    while let Some(e) = c.poll_event() {
        out.events.push(e);
    }
    out
}

/// One tick of a shell at `now`: the states that arrived, then the timeout if it is
/// due; what came out.
pub fn tick(c: &mut CoordinatorCore, now: u64, states: &[ArmState]) -> Out {
    let inputs: Vec<CoordinatorInput> = states
        .iter()
        .map(|s| CoordinatorInput::state(s.clone()))
        .collect();
    let mut out = Out::default();
    sim::lockstep::coordinator_instant(
        c,
        now,
        &inputs,
        |command| out.commands.push(command),
        |e| out.events.push(e),
    );
    out
}

/// The tests' shorthand for the core's one input, [`CoordinatorCore::handle`].
pub trait Feed {
    /// A state (a copy of `s`) arrived at `now`.
    fn feed_state(&mut self, now: u64, s: &ArmState) -> Result<(), StateRejected>;
    /// The timeout at `now`.
    fn feed_timeout(&mut self, now: u64);
    /// Arm `arm`'s token appeared or vanished at `now`.
    fn feed_liveliness(&mut self, now: u64, arm: u16, alive: bool);
    /// The coordinator leaves at `now`.
    fn feed_close(&mut self, now: u64);
}

impl Feed for CoordinatorCore {
    fn feed_state(&mut self, now: u64, s: &ArmState) -> Result<(), StateRejected> {
        self.handle(now, &CoordinatorInput::state(s.clone()))
            .state_result()
    }
    fn feed_timeout(&mut self, now: u64) {
        self.handle(now, &CoordinatorInput::Timeout);
    }
    fn feed_liveliness(&mut self, now: u64, arm: u16, alive: bool) {
        self.handle(now, &CoordinatorInput::Liveliness { arm, alive });
    }
    fn feed_close(&mut self, now: u64) {
        self.handle(now, &CoordinatorInput::Close);
    }
}
