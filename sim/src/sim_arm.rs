//! A simulated robot behind the `coop_hardware::Driver` trait: what an agent of the
//! simulated cell (`ClosedLoop`) drives, so that the driver side of an agent — the
//! fault report before each sample, gravity compensated by the robot, recovery on
//! the operator's word — runs in simulated time as it does on a robot.
//!
//! The world side feeds it each sample ([`SimArm::deliver`]) and takes what the
//! agent applied ([`SimArm::take_torque`], [`SimArm::take_gripper`]). A robot that
//! compensates gravity itself (`[plant] gravity_by_robot`) is sent the agent's torques
//! less its own g(q) at the sample (the world adds its g(q) back at every physics
//! step, `World::step`); one that faults (`[[plant.robot_faults]]`) reports it, takes
//! no torques and holds on its brakes until it is asked to recover.

use std::collections::VecDeque;

use coop_hardware::{
    ArmSample, Driver, DriverInfo, FaultKind, Gravity, GripperCommand, RobotFault, Wake, WrenchFrom,
};
use coop_scenario::RobotFaultToml;

use crate::sensors::Reading;

/// One simulated robot as its driver.
#[derive(Debug)]
pub struct SimArm {
    info: DriverInfo,
    sample: ArmSample,
    fresh: bool,
    /// The robot's g(q) at the last sample (subtracted from what it is sent).
    gravity: Vec<f64>,
    /// The torques the robot was last sent, and whether the world has them yet.
    tau: Vec<f64>,
    tau_new: bool,
    gripper: Option<GripperCommand>,
    /// The fault under way, and those still to come (true time, ns), earliest first.
    fault: Option<RobotFault>,
    faults: VecDeque<(u64, RobotFault)>,
    /// Recoveries asked (and granted).
    recoveries: u64,
}

impl SimArm {
    /// Arm `arm` of a cell with `dof` joints, sampled at `rate_hz`; its robot
    /// compensates gravity itself when `gravity_by_robot`, and has the scenario's
    /// faults of this arm.
    pub fn new(
        arm: u16,
        dof: usize,
        rate_hz: f64,
        gravity_by_robot: bool,
        faults: &[RobotFaultToml],
    ) -> Self {
        let mut faults: Vec<(u64, RobotFault)> = faults
            .iter()
            .filter(|f| f.arm == arm)
            .map(|f| {
                let fault = RobotFault {
                    kind: FaultKind::from_name(&f.kind),
                    detail: f.detail.clone(),
                };
                ((f.at * 1e9).round() as u64, fault)
            })
            .collect();
        faults.sort_by_key(|(t, _)| *t);
        Self {
            info: DriverInfo {
                name: format!("simulated robot {arm}"),
                rate_hz,
                wrench: WrenchFrom::WristSensor,
                gravity: if gravity_by_robot {
                    Gravity::ByRobot
                } else {
                    Gravity::InTorques
                },
                description: None,
            },
            sample: ArmSample {
                q: vec![0.0; dof],
                qd: Vec::with_capacity(dof),
                wrench: [0.0; 6],
            },
            fresh: false,
            gravity: vec![0.0; dof],
            tau: vec![0.0; dof],
            tau_new: false,
            gripper: None,
            fault: None,
            faults: faults.into(),
            recoveries: 0,
        }
    }

    /// The world's side: the arm's sensors read at true time `t_ns`, and the robot's
    /// own g(q) there. A fault whose time has come begins now.
    pub fn deliver(&mut self, t_ns: u64, r: &Reading, gravity: &[f64]) {
        self.sample.q.copy_from_slice(&r.q);
        self.sample.qd.clear();
        self.sample.qd.extend_from_slice(&r.qd);
        self.sample.wrench = r.wrench;
        self.gravity.copy_from_slice(gravity);
        self.fresh = true;
        while self.faults.front().is_some_and(|(at, _)| *at <= t_ns) {
            let (_, fault) = self.faults.pop_front().expect("just seen");
            self.fault = Some(fault);
        }
    }

    /// The torques the robot was sent since the world last took them (zeros while
    /// it is faulted: it takes none).
    pub fn take_torque(&mut self) -> Option<&[f64]> {
        std::mem::take(&mut self.tau_new).then_some(self.tau.as_slice())
    }

    /// A gripper change, once.
    pub fn take_gripper(&mut self) -> Option<GripperCommand> {
        self.gripper.take()
    }

    /// Whether the robot is stopped by a fault (holding on its brakes).
    pub fn faulted(&self) -> bool {
        self.fault.is_some()
    }

    /// Recoveries asked of the robot so far.
    pub fn recoveries(&self) -> u64 {
        self.recoveries
    }
}

impl Driver for SimArm {
    fn info(&self) -> &DriverInfo {
        &self.info
    }

    fn start(&mut self, _wake: Wake) -> anyhow::Result<()> {
        // Simulated time: the loop delivers every sample itself.
        Ok(())
    }

    fn take_sample(&mut self) -> Option<ArmSample> {
        std::mem::take(&mut self.fresh).then(|| self.sample.clone())
    }

    fn take_sample_into(&mut self, out: &mut ArmSample) -> bool {
        if !std::mem::take(&mut self.fresh) {
            return false;
        }
        out.q.clone_from(&self.sample.q);
        out.qd.clone_from(&self.sample.qd);
        out.wrench = self.sample.wrench;
        true
    }

    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        anyhow::ensure!(
            tau.len() == self.tau.len(),
            "{} torques for {} joints",
            tau.len(),
            self.tau.len()
        );
        if self.fault.is_some() {
            // A faulted robot takes no torques.
            self.tau.iter_mut().for_each(|t| *t = 0.0);
        } else {
            let by_robot = self.info.gravity == Gravity::ByRobot;
            for ((t, v), g) in self.tau.iter_mut().zip(tau).zip(&self.gravity) {
                *t = if by_robot { v - g } else { *v };
            }
        }
        self.tau_new = true;
        Ok(())
    }

    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()> {
        self.gripper = Some(command);
        Ok(())
    }

    fn fault(&mut self) -> Option<RobotFault> {
        self.fault.clone()
    }

    fn recover(&mut self) -> anyhow::Result<()> {
        self.recoveries += 1;
        self.fault = None;
        Ok(())
    }
}
