//! The tests' shorthand for the agent core's one input, `AgentCore::handle`.
#![allow(dead_code)]

use arm_agent::{AgentCore, AgentInput, CommandRejected};
use arm_dynamics::StateError;
use coop_protocol::ArmCommand;

/// Each input kind as a method, with the result the test checks.
pub trait Feed {
    /// A sample at `now`.
    fn feed_sample(
        &mut self,
        now: u64,
        q: &[f64],
        qd: &[f64],
        wrench: &[f64; 6],
    ) -> Result<(), StateError>;
    /// A command at `now`.
    fn feed_command(&mut self, now: u64, c: &ArmCommand) -> Result<(), CommandRejected>;
    /// The e-stop engaged or released at `now`.
    fn feed_estop(&mut self, now: u64, engaged: bool);
    /// The robot's fault report at `now`.
    fn feed_fault(&mut self, now: u64, fault: Option<&str>);
    /// The coordinator's token appeared or vanished at `now`.
    fn feed_coordinator(&mut self, now: u64, alive: bool);
    /// The timeout at `now`.
    fn feed_timeout(&mut self, now: u64);
}

impl Feed for AgentCore {
    fn feed_sample(
        &mut self,
        now: u64,
        q: &[f64],
        qd: &[f64],
        wrench: &[f64; 6],
    ) -> Result<(), StateError> {
        self.handle(now, AgentInput::Sample { q, qd, wrench })
            .sample_result()
    }
    fn feed_command(&mut self, now: u64, c: &ArmCommand) -> Result<(), CommandRejected> {
        self.handle(now, AgentInput::Command(c)).command_result()
    }
    fn feed_estop(&mut self, now: u64, engaged: bool) {
        self.handle(now, AgentInput::EmergencyStop(engaged));
    }
    fn feed_fault(&mut self, now: u64, fault: Option<&str>) {
        self.handle(now, AgentInput::RobotFault(fault));
    }
    fn feed_coordinator(&mut self, now: u64, alive: bool) {
        self.handle(now, AgentInput::CoordinatorLiveliness(alive));
    }
    fn feed_timeout(&mut self, now: u64) {
        self.handle(now, AgentInput::Timeout);
    }
}
