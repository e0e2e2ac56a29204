//! From each arm's latest state message to the control law's input: the message's
//! pose, twist, Λ, μ and wrench, moved over the state's age when it is old
//! (coordinator rule 3: along its twist), or always with latency compensation (rule 6:
//! also along the acceleration last commanded to the arm, and the wrench along its
//! rate); answering on arrival, the other arms' states moved to the instant of the
//! freshest one (rule 3). No allocation per cycle.

use coop_protocol::ArmState;
use coop_protocol::convert::{matrix6_from_row_major, vector6};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector6};

use crate::core::timing::{Answering, TimingConfig};
use crate::law::arm_input::ArmInput;

/// How far, and how, a state is moved to the instant of an evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Horizon {
    /// Over this long, ns (0: not moved).
    pub ns: u64,
    /// Along the acceleration last commanded to the arm too (else its twist only).
    pub along_command: bool,
}

/// The control law's inputs, one per arm, and what the prediction needs.
#[derive(Debug, Clone)]
pub struct StateInputs {
    inputs: Vec<ArmInput>,
    /// Per arm, the wrench rate between its last two states (agent clock).
    wrench_rate: Vec<Vector6<f64>>,
}

impl StateInputs {
    /// Inputs for `k` arms (identity poses until their first states).
    pub fn new(k: usize) -> Self {
        let rest = ArmInput {
            pose: Isometry3::identity(),
            twist: Vector6::zeros(),
            lambda: Matrix6::identity(),
            mu: Vector6::zeros(),
            wrench: Vector6::zeros(),
        };
        Self {
            inputs: vec![rest; k],
            wrench_rate: vec![Vector6::zeros(); k],
        }
    }

    /// The inputs as of the last [`StateInputs::refresh`].
    pub fn inputs(&self) -> &[ArmInput] {
        &self.inputs
    }

    /// A new state of arm `i` replaces `previous`: its wrench rate for the prediction.
    pub fn on_state(&mut self, i: usize, previous: Option<&ArmState>, state: &ArmState) {
        self.wrench_rate[i] = match previous {
            Some(prev) if state.sample_time_ns > prev.sample_time_ns => {
                let dt = (state.sample_time_ns - prev.sample_time_ns) as f64 * 1e-9;
                (vector6(&state.wrench) - vector6(&prev.wrench)) / dt
            }
            _ => Vector6::zeros(),
        };
    }

    /// Arm `i`'s agent restarted: nothing of its old states carries over.
    pub fn forget(&mut self, i: usize) {
        self.wrench_rate[i] = Vector6::zeros();
    }

    /// How a state `age_ns` old is moved: over its age with prediction or when
    /// older than `extrapolate_after` (to now); answering on arrival, by what it is
    /// older than the evaluation's freshest state (the arms' states to one instant:
    /// the arm answered a period ago has a state that much behind), both ages from
    /// the filtered clock offsets (`sample_age_ns`, `freshest_ns`: one state's
    /// arrival jitter would otherwise misplace it); else not.
    pub fn horizon(age_ns: u64, sample_age_ns: u64, freshest_ns: u64, t: &TimingConfig) -> Horizon {
        if t.predict || age_ns > t.extrapolate_after_ns {
            Horizon {
                ns: age_ns,
                along_command: t.predict,
            }
        } else if t.answer == Answering::OnArrival {
            Horizon {
                ns: sample_age_ns.saturating_sub(freshest_ns),
                along_command: true,
            }
        } else {
            Horizon::default()
        }
    }

    /// Arm `i`'s input from its state `s`, moved over `horizon`
    /// ([`horizon`](Self::horizon)); `commanded` is the end-effector acceleration
    /// last commanded to it.
    pub fn refresh(
        &mut self,
        i: usize,
        s: &ArmState,
        horizon: Horizon,
        commanded: Option<&Vector6<f64>>,
        t: &TimingConfig,
    ) {
        let input = &mut self.inputs[i];
        input.pose = s.pose.to_isometry();
        input.twist = vector6(&s.twist);
        input.lambda = matrix6_from_row_major(&s.lambda);
        input.mu = vector6(&s.mu);
        input.wrench = vector6(&s.wrench);
        if horizon.ns == 0 && !t.predict {
            return;
        }
        // Move the pose along its twist over the horizon (bounded); with prediction
        // and to one instant, also along the acceleration last commanded to the arm
        // (the decoupled model: the arm does what it was told), and the twist with
        // it. The wrench moves along its rate only with prediction: that rate is a
        // difference of two noisy readings.
        let dt = horizon.ns.min(t.max_extrapolation_ns) as f64 * 1e-9;
        let acc = match (horizon.along_command, commanded) {
            (true, Some(a)) => *a,
            _ => Vector6::zeros(),
        };
        let v = input.twist.fixed_rows::<3>(0).into_owned();
        let w = input.twist.fixed_rows::<3>(3).into_owned();
        let dv = acc.fixed_rows::<3>(0).into_owned();
        let dw = acc.fixed_rows::<3>(3).into_owned();
        input.pose = Isometry3::from_parts(
            Translation3::from(input.pose.translation.vector + (v + dv * (dt / 2.0)) * dt),
            UnitQuaternion::from_scaled_axis((w + dw * (dt / 2.0)) * dt) * input.pose.rotation,
        );
        input.twist += acc * dt;
        if t.predict {
            input.wrench += self.wrench_rate[i] * dt;
        }
    }
}
