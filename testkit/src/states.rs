//! `ArmState` messages for tests: a valid state to start from, changed field by field.

use coop_protocol::{AgentMode, ArmState, CommandEcho, Health, PROTOCOL_VERSION, Pose};

/// A valid state of a `dof`-joint arm: at rest at `position` with identity
/// orientation, Λ = 3 I, μ = 0, no wrench, following, sampled at `sample_ns` and sent
/// 0.1 ms later.
pub fn arm_state(arm: u16, seq: u64, sample_ns: u64, dof: usize, position: [f64; 3]) -> ArmState {
    let mut lambda = vec![0.0; 36];
    for i in 0..6 {
        lambda[i * 7] = 3.0;
    }
    ArmState {
        version: PROTOCOL_VERSION,
        arm,
        seq,
        sample_time_ns: sample_ns,
        send_time_ns: sample_ns + 100_000,
        q: vec![0.0; dof],
        qd: vec![0.0; dof],
        pose: Pose {
            position,
            orientation: [1.0, 0.0, 0.0, 0.0],
        },
        twist: [0.0; 6],
        jacobian: vec![0.0; 6 * dof],
        lambda,
        mu: [0.0; 6],
        wrench: [0.0; 6],
        mode: AgentMode::Following,
        health: Health::default(),
        echo: CommandEcho::default(),
        refused: None,
        wrist: None,
        base_revision: 0,
    }
}

/// Builder-style changes of a state.
pub trait StateExt {
    /// Moving with `twist`.
    fn with_twist(self, twist: [f64; 6]) -> Self;
    /// Task-space bias μ.
    fn with_mu(self, mu: [f64; 6]) -> Self;
    /// Measured wrench.
    fn with_wrench(self, wrench: [f64; 6]) -> Self;
    /// In `mode`.
    fn in_mode(self, mode: AgentMode) -> Self;
    /// Echoing command `seq` sent at `sent_ns` (coordinator clock), received at
    /// `received_ns` (agent clock).
    fn echoing(self, seq: u64, sent_ns: u64, received_ns: u64) -> Self;
}

impl StateExt for ArmState {
    fn with_twist(mut self, twist: [f64; 6]) -> Self {
        self.twist = twist;
        self
    }
    fn with_mu(mut self, mu: [f64; 6]) -> Self {
        self.mu = mu;
        self
    }
    fn with_wrench(mut self, wrench: [f64; 6]) -> Self {
        self.wrench = wrench;
        self
    }
    fn in_mode(mut self, mode: AgentMode) -> Self {
        self.mode = mode;
        self
    }
    fn echoing(mut self, seq: u64, sent_ns: u64, received_ns: u64) -> Self {
        self.echo = CommandEcho {
            seq,
            send_time_ns: sent_ns,
            receive_time_ns: received_ns,
        };
        self
    }
}
