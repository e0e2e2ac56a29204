//! An agent core and its arm's [`Driver`], joined by the rules that sit between them:
//! the robot's fault report before each sample, the sample, the outputs handed to the
//! driver, and the operator's e-stop release as the word to ask a faulted robot to
//! recover. The Zenoh agent process and the simulated cell (`sim`) both drive their
//! agents through this, so those rules run in simulated time too. No I/O of its own:
//! what the driver does is the driver's.

use std::ops::Deref;

use coop_hardware::{ArmSample, Driver};
use coop_protocol::ArmState;

use crate::core::AgentCore;
use crate::events::AgentEvent;
use crate::input::{AgentHandled, AgentInput};

/// An agent core driving one arm.
pub struct DrivenAgent<D> {
    core: AgentCore,
    driver: D,
    /// The last sample taken (its vectors reused).
    sample: ArmSample,
    /// The outcome of the last recovery asked of the robot, until taken.
    recovery: Option<anyhow::Result<()>>,
}

impl<D: Driver> DrivenAgent<D> {
    /// `core` driving `driver`.
    pub fn new(core: AgentCore, driver: D) -> Self {
        Self {
            core,
            driver,
            sample: ArmSample {
                q: Vec::new(),
                qd: Vec::new(),
                wrench: [0.0; 6],
            },
            recovery: None,
        }
    }

    /// The driver said a sample is ready, at `now_ns`: the robot's fault report
    /// first (the core notes only a change), then the sample. None when the driver
    /// had none after all.
    pub fn on_sample(&mut self, now_ns: u64) -> Option<AgentHandled> {
        if !self.driver.take_sample_into(&mut self.sample) {
            return None;
        }
        let fault = self.driver.fault().map(|f| f.to_string());
        self.core
            .handle(now_ns, AgentInput::RobotFault(fault.as_deref()));
        let s = &self.sample;
        let sample = AgentInput::Sample {
            q: &s.q,
            qd: &s.qd,
            wrench: &s.wrench,
        };
        Some(self.core.handle(now_ns, sample))
    }

    /// Any other input ([`AgentCore::handle`]). An e-stop released while the robot
    /// reports a fault asks the robot to recover: releasing the stop is the
    /// operator's word that the robot may clear its own fault too (the outcome:
    /// [`take_recovery`](Self::take_recovery)).
    pub fn handle(&mut self, now_ns: u64, input: AgentInput<'_>) -> AgentHandled {
        let handled = self.core.handle(now_ns, input);
        if input == AgentInput::EmergencyStop(false) && self.core.robot_fault().is_some() {
            self.recovery = Some(self.driver.recover());
        }
        handled
    }

    /// Hands the core's outputs to the driver: a gripper change, then this cycle's
    /// torques. True when torques were applied.
    pub fn drive(&mut self) -> anyhow::Result<bool> {
        if let Some(g) = self.core.poll_gripper() {
            self.driver.set_gripper(g)?;
        }
        match self.core.poll_torques() {
            Some(tau) => self.driver.apply(tau).map(|()| true),
            None => Ok(false),
        }
    }

    /// [`AgentCore::poll_state`].
    pub fn poll_state(&mut self, now_ns: u64) -> Option<&ArmState> {
        self.core.poll_state(now_ns)
    }

    /// [`AgentCore::poll_event`].
    pub fn poll_event(&mut self) -> Option<AgentEvent> {
        self.core.poll_event()
    }

    /// The outcome of the recovery last asked of the robot, once.
    pub fn take_recovery(&mut self) -> Option<anyhow::Result<()>> {
        self.recovery.take()
    }

    /// The driver.
    pub fn driver(&self) -> &D {
        &self.driver
    }

    /// The driver, to feed it (a simulated arm's world side).
    pub fn driver_mut(&mut self) -> &mut D {
        &mut self.driver
    }
}

impl<D> Deref for DrivenAgent<D> {
    type Target = AgentCore;
    fn deref(&self) -> &AgentCore {
        &self.core
    }
}
