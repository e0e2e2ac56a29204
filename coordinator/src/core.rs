//! The coordinator core: the I/O-free state machine around the control law. It takes
//! arm state messages and the time, and returns one command per arm. The simulator,
//! the Zenoh binary and the tests all drive this same struct.

use coop_protocol::{ArmCommand, ArmState, CommandMode, MessageError, PROTOCOL_VERSION};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::config::{ConfigError, ControllerConfig};
use crate::control_law::{ControlError, Controller, Reference};
use crate::input::ArmInput;
use crate::trajectory::{InternalSchedule, Trajectory};

/// Static set-up of a coordinator.
#[derive(Debug, Clone)]
pub struct CoordinatorConfig {
    /// The control law's configuration.
    pub controller: ControllerConfig,
    /// ᵒT_gᵢ for every arm.
    pub grasp_offsets: Vec<Isometry3<f64>>,
    /// Joints of every arm (to validate states).
    pub dofs: Vec<usize>,
    /// A command is valid until its state's sample time plus this, ns (agent clock).
    pub command_validity_ns: u64,
    /// Grasp stiffness per arm, when the absolute pose is corrected for deflection.
    pub deflection_correction: Option<Vec<[f64; 6]>>,
    /// Bumpless start: the desired internal wrench begins at the measured one and
    /// blends into the task's schedule over this many seconds (minimum-jerk); 0 = off.
    pub internal_blend_s: f64,
}

/// Why a state message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateRejected {
    /// Malformed (version, sizes, NaN).
    #[error("arm {arm}: malformed state: {error}")]
    Malformed {
        /// Arm the message claims.
        arm: u16,
        /// The defect.
        error: MessageError,
    },
    /// Not an arm of this cell.
    #[error("state from unknown arm {0}")]
    UnknownArm(u16),
    /// Not newer than the state already held (replay or reordering).
    #[error("arm {arm}: state seq {got} is not newer than {last}")]
    OutOfOrder {
        /// Arm.
        arm: u16,
        /// Held sequence.
        last: u64,
        /// Received.
        got: u64,
    },
}

/// Why no commands came out of a step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Some arm has never reported.
    #[error("no state yet from arm {0}")]
    Waiting(u16),
    /// Some arm is at a kinematic singularity (no Λ).
    #[error("arm {0} reports a singular Jacobian")]
    Singular(u16),
    /// The control law refused the inputs.
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// The coordinator core for K arms.
#[derive(Debug, Clone)]
pub struct CoordinatorCore {
    config: CoordinatorConfig,
    controller: Controller,
    trajectory: Trajectory,
    internal: InternalSchedule,
    latest: Vec<Option<ArmState>>,
    inputs: Vec<ArmInput>,
    reference: Reference,
    commands: Vec<ArmCommand>,
    seq: u64,
    start_ns: Option<u64>,
    rejected_states: u64,
    /// Measured minus scheduled internal wrench at the start, faded out by the blend.
    blend_offset: Vec<Vector6<f64>>,
}

fn pose_of(s: &ArmState) -> Isometry3<f64> {
    let [w, x, y, z] = s.pose.orientation;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    Isometry3::from_parts(Translation3::from(Vector3::from(s.pose.position)), q)
}

impl CoordinatorCore {
    /// A coordinator running `trajectory` and `internal` (task time 0 = first step).
    pub fn new(
        config: CoordinatorConfig,
        trajectory: Trajectory,
        internal: InternalSchedule,
    ) -> Result<Self, ConfigError> {
        let k = config.grasp_offsets.len();
        if config.dofs.len() != k {
            return Err(ConfigError {
                field: "arms".into(),
                reason: format!("{} arm models for {k} grasps", config.dofs.len()),
            });
        }
        let mut controller =
            Controller::new(config.controller.clone(), config.grasp_offsets.clone())?;
        controller
            .state_mut()
            .set_grasp_stiffness(config.deflection_correction.as_deref());
        let inputs = vec![
            ArmInput {
                pose: Isometry3::identity(),
                twist: Vector6::zeros(),
                lambda: Matrix6::identity(),
                mu: Vector6::zeros(),
                wrench: Vector6::zeros()
            };
            k
        ];
        let commands = (0..k)
            .map(|i| ArmCommand {
                version: PROTOCOL_VERSION,
                arm: i as u16,
                seq: 0,
                state_seq: 0,
                state_sample_time_ns: 0,
                send_time_ns: 0,
                deadline_ns: 0,
                d: [0.0; 6],
                mode: CommandMode::Run,
            })
            .collect();
        Ok(Self {
            reference: Reference::hold(&Isometry3::identity(), vec![Vector6::zeros(); k - 1]),
            config,
            controller,
            trajectory,
            internal,
            latest: vec![None; k],
            inputs,
            commands,
            seq: 0,
            start_ns: None,
            rejected_states: 0,
            blend_offset: vec![Vector6::zeros(); k - 1],
        })
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.latest.len()
    }

    /// Offers an arm's state message received at `_now_ns`.
    pub fn handle_state(&mut self, _now_ns: u64, state: &ArmState) -> Result<(), StateRejected> {
        let r = self.check_state(state);
        match r {
            Ok(()) => match &mut self.latest[state.arm as usize] {
                Some(held) => held.clone_from(state),
                slot => *slot = Some(state.clone()),
            },
            Err(_) => self.rejected_states += 1,
        }
        r
    }

    fn check_state(&self, state: &ArmState) -> Result<(), StateRejected> {
        let arm = state.arm;
        let Some(&dof) = self.config.dofs.get(arm as usize) else {
            return Err(StateRejected::UnknownArm(arm));
        };
        state
            .validate(dof)
            .map_err(|error| StateRejected::Malformed { arm, error })?;
        if let Some(held) = &self.latest[arm as usize] {
            if state.seq <= held.seq {
                return Err(StateRejected::OutOfOrder {
                    arm,
                    last: held.seq,
                    got: state.seq,
                });
            }
        }
        Ok(())
    }

    /// One control cycle at `now_ns` (coordinator clock) on the latest states.
    pub fn step(&mut self, now_ns: u64) -> Result<&[ArmCommand], StepError> {
        for (i, s) in self.latest.iter().enumerate() {
            let Some(s) = s else {
                return Err(StepError::Waiting(i as u16));
            };
            if s.health.singular {
                return Err(StepError::Singular(i as u16));
            }
            let input = &mut self.inputs[i];
            input.pose = pose_of(s);
            input.twist = Vector6::from_column_slice(&s.twist);
            input.lambda = Matrix6::from_row_slice(&s.lambda);
            input.mu = Vector6::from_column_slice(&s.mu);
            input.wrench = Vector6::from_column_slice(&s.wrench);
        }
        let first = self.start_ns.is_none();
        let start = *self.start_ns.get_or_insert(now_ns);
        let t = now_ns.saturating_sub(start) as f64 * 1e-9;
        self.trajectory.sample_into(t, &mut self.reference);
        self.internal.sample_into(t, &mut self.reference.internal);
        if first && self.config.internal_blend_s > 0.0 {
            self.controller.state_mut().update(&self.inputs);
            let measured = self.controller.state().h_r_object();
            for ((o, m), d) in self
                .blend_offset
                .iter_mut()
                .zip(measured)
                .zip(&self.reference.internal)
            {
                *o = m - d;
            }
        }
        if t < self.config.internal_blend_s {
            let x = t / self.config.internal_blend_s;
            let fade = 1.0 - x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
            for (h, o) in self.reference.internal.iter_mut().zip(&self.blend_offset) {
                *h += o * fade;
            }
        }
        let d = self.controller.step(&self.inputs, &self.reference)?;
        self.seq += 1;
        for (i, c) in self.commands.iter_mut().enumerate() {
            let s = self.latest[i].as_ref().expect("checked above");
            c.seq = self.seq;
            c.state_seq = s.seq;
            c.state_sample_time_ns = s.sample_time_ns;
            c.send_time_ns = now_ns;
            c.deadline_ns = s
                .sample_time_ns
                .saturating_add(self.config.command_validity_ns);
            c.d = d[i].into();
            c.mode = CommandMode::Run;
        }
        Ok(&self.commands)
    }

    /// The commands of the last successful step.
    pub fn commands(&self) -> &[ArmCommand] {
        &self.commands
    }
    /// Task time of the last step, s.
    pub fn task_time(&self, now_ns: u64) -> f64 {
        self.start_ns
            .map_or(0.0, |s| now_ns.saturating_sub(s) as f64 * 1e-9)
    }
    /// The reference of the last step.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
    /// The control law (its cooperative state, α, e_a).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    /// The latest accepted state of every arm.
    pub fn latest_states(&self) -> &[Option<ArmState>] {
        &self.latest
    }
    /// States refused so far.
    pub fn rejected_states(&self) -> u64 {
        self.rejected_states
    }
    /// The configuration.
    pub fn config(&self) -> &CoordinatorConfig {
        &self.config
    }
}
