//! The hardware interface of one arm, as its agent sees it: the [`Driver`] trait a
//! robot driver implements, what it delivers ([`ArmSample`], [`DriverInfo`],
//! [`RobotFault`]) and what it takes (joint torques, gripper commands).
//!
//! The agent is paced by its driver: each [`ArmSample`] starts one agent cycle, and
//! the agent answers it with one [`Driver::apply`] before the next sample is due.
//! The timing contract, the torque convention and the fault mapping are written out
//! in `docs/hardware.md`; the same contract holds for a driver in another process
//! (any language) that speaks the `sim/arm/<i>/sensors` and `…/torque` messages over
//! Zenoh, which is how `sim world` drives the agents.
//!
//! Shipped implementations: `coop_nodes::driver::ZenohDriver` (the out-of-process
//! boundary: `sim world`, the Python example in `examples/python-driver/`) and
//! `coop-franka`'s FR3 driver (feature `franka` of `coop-nodes`).

use std::fmt;

pub use coop_protocol::GripperCommand;

/// One sample of an arm: joint positions, joint velocities, and the wrist wrench
/// `[f; m]` on the end-effector in the end-effector frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSample {
    /// Joint positions, rad (encoders).
    pub q: Vec<f64>,
    /// Joint velocities, rad/s; empty when the robot measures none (the agent then
    /// estimates them, `[agent.estimation] velocity`).
    pub qd: Vec<f64>,
    /// Wrist wrench on the end-effector, end-effector frame, from a wrist sensor or
    /// the robot's own estimate ([`DriverInfo::wrench`]); zeros when there is none.
    pub wrench: [f64; 6],
}

/// Where an arm's wrist wrench comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrenchFrom {
    /// A force/torque sensor at the wrist.
    WristSensor,
    /// The robot's own estimate of the external wrench (e.g. the FR3's
    /// `K_F_ext_hat_K`), already without the tool's weight.
    RobotEstimate,
    /// None: the samples carry zeros, and the agent must estimate the wrench itself
    /// (`wrench_source = "observer"`).
    Nothing,
}

/// Who compensates gravity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gravity {
    /// The torques applied are the whole joint torques τ (gravity included), as the
    /// agent computes them.
    InTorques,
    /// The robot adds its own gravity compensation g(q) to what it is sent: the driver
    /// subtracts the agent model's g(q) from τ before sending, so the two models must
    /// agree (the FR3).
    ByRobot,
}

/// What a driver tells its agent about the arm, once connected.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverInfo {
    /// A name for logs ("sim world over Zenoh", "Franka FR3 at 172.16.0.2").
    pub name: String,
    /// The robot's control rate, Hz: one sample, and one torque answer, per period.
    pub rate_hz: f64,
    /// Where the wrist wrench comes from.
    pub wrench: WrenchFrom,
    /// Who compensates gravity.
    pub gravity: Gravity,
    /// The robot's own description (URDF), when it serves one: the agent builds its
    /// arm model from it.
    pub description: Option<String>,
}

/// What kind of robot-side fault ended the robot's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Too many consecutive torque commands missed (the FR3's
    /// `communication_constraints_violation`).
    Communication,
    /// A joint position, velocity or torque limit of the robot.
    Limit,
    /// A collision or contact threshold of the robot.
    Collision,
    /// The commanded torque jumped more than the robot allows between cycles.
    Discontinuity,
    /// The robot's own stop (its user stop button).
    UserStop,
    /// Anything else the robot reports.
    Other,
}

impl FaultKind {
    /// The kind a name gives (`communication`, `limit`, `collision`,
    /// `discontinuity`, `user_stop`; anything else: `Other`), as out-of-process
    /// drivers and scenarios name them.
    pub fn from_name(name: &str) -> Self {
        match name {
            "communication" => FaultKind::Communication,
            "limit" => FaultKind::Limit,
            "collision" => FaultKind::Collision,
            "discontinuity" => FaultKind::Discontinuity,
            "user_stop" => FaultKind::UserStop,
            _ => FaultKind::Other,
        }
    }
}

/// A robot-side error or reflex: the robot stopped the motion itself. The agent
/// reports it in its state's health and goes to safe mode; the cell holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotFault {
    /// Its kind.
    pub kind: FaultKind,
    /// The robot's own words (error names), for the operator.
    pub detail: String,
}

impl fmt::Display for RobotFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}: {}", self.kind, self.detail)
    }
}

/// Called by a driver whenever a new sample is ready (from any thread).
pub type Wake = Box<dyn Fn() + Send + Sync>;

/// The hardware interface of one arm. The arm paces its agent: the agent takes each
/// sample as soon as the driver says it is ready, and answers it with torques.
pub trait Driver {
    /// What the driver knows about the arm.
    fn info(&self) -> &DriverInfo;
    /// Starts the arm's samples; `wake` is called each time a new one is ready.
    fn start(&mut self, wake: Wake) -> anyhow::Result<()>;
    /// The newest sample not taken yet (older ones are dropped: only the newest
    /// matters to a control loop).
    fn take_sample(&mut self) -> Option<ArmSample>;
    /// [`take_sample`](Self::take_sample) into `out`, whose vectors a driver may
    /// reuse (no allocation per sample once they are sized); false when there is
    /// none. The default takes `take_sample`'s.
    fn take_sample_into(&mut self, out: &mut ArmSample) -> bool {
        match self.take_sample() {
            Some(s) => {
                *out = s;
                true
            }
            None => false,
        }
    }
    /// Applies the whole joint torques τ (gravity included, [`Gravity`]) until the
    /// next call.
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()>;
    /// Opens or closes the gripper (with the next torques at the latest).
    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()>;
    /// The robot-side fault that stopped the robot, while it lasts (`None`: the robot
    /// takes torques). Until [`recover`](Self::recover) succeeds the robot takes
    /// none. The agent asks after every sample.
    fn fault(&mut self) -> Option<RobotFault> {
        None
    }
    /// Asks the robot to clear its fault and take torques again (the operator's
    /// decision: the agent calls it when the emergency stop is released).
    fn recover(&mut self) -> anyhow::Result<()> {
        Ok(())
    }
}

/// A boxed driver is a driver (the agent process picks its driver at run time).
impl<D: Driver + ?Sized> Driver for Box<D> {
    fn info(&self) -> &DriverInfo {
        (**self).info()
    }
    fn start(&mut self, wake: Wake) -> anyhow::Result<()> {
        (**self).start(wake)
    }
    fn take_sample(&mut self) -> Option<ArmSample> {
        (**self).take_sample()
    }
    fn take_sample_into(&mut self, out: &mut ArmSample) -> bool {
        (**self).take_sample_into(out)
    }
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        (**self).apply(tau)
    }
    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()> {
        (**self).set_gripper(command)
    }
    fn fault(&mut self) -> Option<RobotFault> {
        (**self).fault()
    }
    fn recover(&mut self) -> anyhow::Result<()> {
        (**self).recover()
    }
}
