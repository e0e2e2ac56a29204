//! The messages an arm agent and the coordinator exchange every control cycle.
//!
//! # Layout
//! - [`ArmState`]: agent → coordinator, one per arm per cycle.
//! - [`ArmCommand`]: coordinator → agent, one per arm per cycle.
//! - [`Pose`], [`AgentMode`], [`CommandMode`], [`GripperCommand`], [`Health`]: their
//!   parts.
//! - [`MessageError`] and the `validate` methods: what a receiver checks before it
//!   uses a message (version, sizes, finite numbers).
//! - [`wire`]: the CBOR encoding and checked decoding.
//! - [`counts`]: refusals counted per reason.
//! - [`latency`]: fixed-size latency histograms (percentiles without growth), kept by
//!   both cores and summarised by their shells.
//! - [`convert`]: poses, 6-vectors and row-major matrices ↔ nalgebra.
//! - [`keys`]: the key expressions of a cell (one place defines them).
//! - [`sim_io`]: the simulated hardware's sensor and torque messages.
//! - [`task`]: the task interface (requests, replies, progress, phases).
//!
//! Plain data only (arrays and vectors of `f64`, integers, enums), serde-serialisable,
//! so the same structs are the simulator's in-memory messages, the MCAP record's JSON
//! and the wire format. Frames and units: `docs/conventions.md`. Times are nanoseconds
//! on the *sender's* clock; clocks of different hosts are never compared directly.

pub mod calibration;
pub mod convert;
pub mod counts;
pub mod keys;
pub mod latency;
pub mod obstacle;
mod plain_errors;
pub mod sim_io;
pub mod task;
pub mod wire;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Protocol version carried by every message; receivers refuse other versions.
pub const PROTOCOL_VERSION: u16 = 1;

/// A rigid pose: position (m) and unit quaternion (w, x, y, z), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Position, m.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion, scalar first: (w, x, y, z).
    pub orientation: [f64; 4],
}

/// What an agent is doing with its arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum AgentMode {
    /// Waiting for a first command; the arm holds still under local control.
    #[default]
    Idle,
    /// Applying the coordinator's commands.
    Following,
    /// The last command expired; it is still applied for the short hold time.
    HoldingLast,
    /// Local safe mode: gravity compensation and a Cartesian impedance hold at the
    /// pose where it started. Left only on the coordinator's word.
    Safe,
}

impl AgentMode {
    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            AgentMode::Idle => "idle",
            AgentMode::Following => "following",
            AgentMode::HoldingLast => "holding_last",
            AgentMode::Safe => "safe",
        }
    }
}

/// What the coordinator asks of an arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// Normal cooperative control: apply `d`.
    #[default]
    Run,
    /// The cell holds the object (some arm is missing): apply `d`, which now holds the
    /// absolute pose and ramps the internal force to its safe value.
    Hold,
    /// The coordinator is leaving (end of the task, or it was asked to stop): go to the
    /// local safe mode now, without waiting for the deadline. `d` is not used. An
    /// orderly stop, not a fault; resuming works as after any safe mode.
    Stop,
}

/// What the coordinator asks of an arm's gripper. A gripper never opens on its own:
/// an agent in hold or safe mode, or without commands, leaves it as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum GripperCommand {
    /// Leave the gripper as it is (messages without the field mean this).
    #[default]
    Keep,
    /// Open: let go of the object.
    Open,
    /// Close: grasp (the object is held only if the fingers close on it).
    Close,
}

/// Agent-side health flags of one cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, Default)]
pub struct Health {
    /// The arm's Jacobian is singular here: `lambda` and `mu` are zero and unusable.
    pub singular: bool,
    /// Joints whose last torque was clamped at its limit.
    pub saturated_joints: u32,
    /// max |τ_k| / limit_k of the last torque.
    pub peak_torque_ratio: f64,
    /// Commands refused since start (stale, out of order, malformed).
    pub rejected_commands: u64,
    /// The emergency stop is engaged (the arm is in safe mode until it is released).
    /// Absent in messages of agents that predate it: false.
    #[serde(default)]
    pub estopped: bool,
    /// The robot stopped itself: its driver's words for the error or reflex (the arm
    /// is in safe mode and takes no torques until it recovers). Absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_fault: Option<String>,
}

/// Agent → coordinator: one arm's state and model terms at one sample. All vectors
/// in the world (cell) frame, twists [v; ω], wrenches [f; m].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArmState {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// Arm index in the scenario, 0-based.
    pub arm: u16,
    /// Strictly increasing per agent.
    pub seq: u64,
    /// When q, q̇ and the wrench were sampled, agent clock, ns.
    pub sample_time_ns: u64,
    /// When this message was sent, agent clock, ns.
    pub send_time_ns: u64,
    /// Joint positions, rad or m.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// End-effector pose.
    pub pose: Pose,
    /// End-effector twist [ṗ; ω].
    pub twist: [f64; 6],
    /// Geometric Jacobian, 6 × n, row-major.
    pub jacobian: Vec<f64>,
    /// Task-space inertia Λ, 6 × 6, row-major.
    pub lambda: Vec<f64>,
    /// Task-space bias μ (Λ v̇ + μ = d + h).
    pub mu: [f64; 6],
    /// Measured wrench exerted by the object on the end-effector, about its origin.
    pub wrench: [f64; 6],
    /// Agent mode at the sample.
    pub mode: AgentMode,
    /// Health flags.
    pub health: Health,
    /// Timing echo for the coordinator's round-trip measurement (no clock sync needed).
    pub echo: CommandEcho,
    /// The last command this agent refused, and why (absent: none since it started,
    /// or an agent that predates the field). Newer than `echo` (its `seq` is higher):
    /// the newest command that arrived was not applied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused: Option<RefusalEcho>,
    /// The wrist sensor's reading as the robot delivered it, [f; m] about the tip in
    /// the tip frame, before the agent takes off the tool's weight or a tare: what a
    /// wrist calibration fits (absent: an agent that predates the field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrist: Option<[f64; 6]>,
    /// How many base corrections the agent believes (agent rule 10): the state in
    /// which it grows is the first whose pose, twist, Jacobian, Λ and μ are in the
    /// corrected frame, so the coordinator re-anchors its reference there (absent or
    /// 0: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub base_revision: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// Why an agent refused a command, as its states echo it (the agent's counter
/// names; `docs/protocol.md`, agent rule 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RefusalKind {
    /// Malformed (version, NaN, sizes).
    Malformed,
    /// Not newer than the last accepted (replay, reordering, duplicate).
    OutOfOrder,
    /// Answers a state the agent has not sent.
    FromTheFuture,
    /// Arrived after its deadline.
    Expired,
    /// Its deadline lies further ahead than any command may be valid.
    DeadlineTooFar,
    /// The emergency stop is engaged.
    EmergencyStop,
    /// The robot reports a fault.
    RobotFault,
    /// In safe mode, it does not answer a state that reported `safe`.
    NotAcknowledgingSafe,
    /// A reason this build does not know (a newer agent).
    #[serde(other)]
    Other,
}

impl RefusalKind {
    /// The agent's counter name of this reason.
    pub fn name(self) -> &'static str {
        match self {
            RefusalKind::Malformed => "malformed",
            RefusalKind::OutOfOrder => "out_of_order",
            RefusalKind::FromTheFuture => "from_the_future",
            RefusalKind::Expired => "expired",
            RefusalKind::DeadlineTooFar => "deadline_too_far",
            RefusalKind::EmergencyStop => "emergency_stop",
            RefusalKind::RobotFault => "robot_fault",
            RefusalKind::NotAcknowledgingSafe => "not_acknowledging_safe",
            RefusalKind::Other => "other",
        }
    }

    /// Whether it says the link does not deliver commands in time or in order
    /// (rather than the agent's own state: safe mode, emergency stop, robot fault,
    /// which have their own rules).
    pub fn is_link_trouble(self) -> bool {
        matches!(
            self,
            RefusalKind::Malformed
                | RefusalKind::OutOfOrder
                | RefusalKind::FromTheFuture
                | RefusalKind::Expired
                | RefusalKind::DeadlineTooFar
        )
    }
}

/// The last command an agent refused, echoed in its states: the coordinator measures
/// the round trip from it as from [`CommandEcho`] (an expired command still made the
/// trip), and learns that its commands are not applied, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RefusalEcho {
    /// `seq` of that command.
    pub seq: u64,
    /// Its `send_time_ns` (coordinator clock).
    pub send_time_ns: u64,
    /// When the agent received it (agent clock).
    pub receive_time_ns: u64,
    /// Why it was refused.
    pub kind: RefusalKind,
    /// `expired`: how long after its deadline it arrived, ns; 0 otherwise.
    pub late_ns: u64,
}

/// The last command an agent accepted, echoed in every state: with it the coordinator
/// measures the round trip as (state receipt − command send) on its own clock minus
/// (state send − command receipt) on the agent's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub struct CommandEcho {
    /// `seq` of that command (0: none yet).
    pub seq: u64,
    /// Its `send_time_ns` (coordinator clock).
    pub send_time_ns: u64,
    /// When the agent received it (agent clock).
    pub receive_time_ns: u64,
}

/// Coordinator → agent: the task-space command for one arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArmCommand {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// Arm index the command is for.
    pub arm: u16,
    /// Strictly increasing per coordinator.
    pub seq: u64,
    /// `seq` of this arm's state the command was computed from.
    pub state_seq: u64,
    /// `sample_time_ns` of that state (agent clock, echoed back).
    pub state_sample_time_ns: u64,
    /// When this command was sent, coordinator clock, ns.
    pub send_time_ns: u64,
    /// Valid until this time on the *agent's* clock (= echoed sample time + allowed age).
    pub deadline_ns: u64,
    /// Task-space command d_i = [f; m] (eq. 32), world frame, at the end-effector.
    pub d: [f64; 6],
    /// The measured wrench h̃_i that `d` cancels (`d = Λa + μ − h̃`), world frame: an
    /// agent with local cancellation applies `d + cancelled − h̃_fresh` instead
    /// (absent: zeros, for a coordinator that does not say).
    #[serde(default)]
    pub cancelled: [f64; 6],
    /// The oldest cancellation allowed, ns: when the state this command answers is
    /// older than this on the agent's clock, the agent cancels its own wrench sampled
    /// this long ago instead of `cancelled` (0, or absent: `d` as it is).
    #[serde(default)]
    pub cancel_age_ns: u64,
    /// Run or hold.
    pub mode: CommandMode,
    /// The gripper: keep, open or close (absent: keep).
    #[serde(default)]
    pub gripper: GripperCommand,
}

/// The coordinator's view of one arm's link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, Default)]
pub struct LinkStatus {
    /// Age of the arm's latest state, ns (u64::MAX before any).
    pub age_ns: u64,
    /// Filtered round trip, ns (negative: not measured yet).
    pub rtt_ns: f64,
    /// The agent's liveliness token is present.
    pub alive: bool,
    /// The validity of the last command sent to the arm, ns: its deadline is the
    /// answered state's sample time plus this (0: none sent yet, or a coordinator
    /// that predates the field).
    #[serde(default)]
    pub validity_ns: u64,
}

/// Mode of the whole cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum CellMode {
    /// Waiting for every arm.
    #[default]
    Starting,
    /// Running the task.
    Running,
    /// Holding the object: some arm is stale or gone.
    Holding,
    /// Tripped (latched until the coordinator restarts): the errors or torques left
    /// the healthy envelope, and every arm is told to stop (`CommandMode::Stop`).
    Tripped,
}

impl CellMode {
    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            CellMode::Starting => "starting",
            CellMode::Running => "running",
            CellMode::Holding => "holding",
            CellMode::Tripped => "tripped",
        }
    }
}

/// Coordinator → anyone: the state of the cell, published by the coordinator and
/// recorded in `run.mcap`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CoordinatorStatus {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// Coordinator clock, ns.
    pub time_ns: u64,
    /// Task time (it stops during holds), s.
    pub task_time: f64,
    /// Cell mode.
    pub mode: CellMode,
    /// Holds entered so far.
    pub holds: u64,
    /// Per-arm link timing.
    pub links: Vec<LinkStatus>,
    /// Absolute frame (p_a, R_a) as estimated from the arms.
    pub absolute_pose: Pose,
    /// Desired absolute pose.
    pub reference_pose: Pose,
    /// e_a = [p_ad − p_a; e_O] (eq. 35).
    pub e_a: [f64; 6],
    /// Absolute twist v_a.
    pub v_a: [f64; 6],
    /// Output y = [v_a; ᵃv_r] (eq. 26), blocks of 6.
    pub y: Vec<[f64; 6]>,
    /// Internal wrenches ᵃh_r in the object frame, per pair.
    pub h_r_object: Vec<[f64; 6]>,
    /// Desired internal wrenches ᵃh_rd, per pair.
    pub h_r_desired: Vec<[f64; 6]>,
    /// α (eq. 34), blocks of 6.
    pub alpha: Vec<[f64; 6]>,
    /// What the coordinator's process refused or dropped so far.
    #[serde(default)]
    pub traffic: TrafficCounters,
    /// Why the cell tripped (mode `tripped`), in words; absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trip: Option<String>,
    /// Why the cell holds (mode `holding`): the first arm that does not let it run,
    /// as `code: arm i, …` (`arm_stale`, `arm_safe`, `arm_gone`, `arm_restarted`,
    /// `commands_refused`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold: Option<String>,
    /// What the cell is doing (`idle` with no task; a scripted scenario: `carry`).
    #[serde(default)]
    pub phase: task::Phase,
    /// The running task, if one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<task::TaskProgress>,
    /// The gains scheduled on the measured round trip, when the schedule is on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<GainScale>,
    /// Every arm as its latest accepted state has it, in arm order (`None` before its
    /// first state): for viewers, the status alone draws the cell. Absent from
    /// coordinators before this field.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub arms: Vec<Option<ArmStatus>>,
    /// The clearance monitor's view (`docs/safety.md`): absent when the cell checks
    /// no clearance, or before every arm reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance: Option<ClearanceStatus>,
    /// The calibration the controller was started with (`docs/calibration.md`):
    /// absent when it runs on the scenario's nominal cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<calibration::CalibrationStatus>,
}

fn yes() -> bool {
    true
}

/// The clearance monitor in the status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ClearanceStatus {
    /// The fraction of the reference's speed the monitor allows (1: not slowed).
    pub speed: f64,
    /// The closest checked pair of each class (`self`, `arms`, `environment`,
    /// `object`) that has one.
    pub pairs: Vec<PairClearance>,
}

/// The closest checked pair of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PairClearance {
    /// The class: `self`, `arms`, `environment` or `object`.
    pub class: String,
    /// Their signed distance, m (negative: they penetrate); when not `exact`, a
    /// lower bound (the pair is beyond the monitor's horizon, twice its largest
    /// slow-down distance).
    pub distance: f64,
    /// Whether `distance` is exact.
    #[serde(default = "yes")]
    pub exact: bool,
    /// One body (`arm 0 forearm_link`, `table`, `object`).
    pub a: String,
    /// The other.
    pub b: String,
    /// The closest points, on `a` and on `b`, world frame, m.
    pub points: [[f64; 3]; 2],
}

/// One arm in the status: what its latest accepted state said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArmStatus {
    /// Joint positions.
    pub q: Vec<f64>,
    /// The measured wrench on its end-effector, world frame, about the tip.
    pub wrench: [f64; 6],
    /// Its agent's mode.
    pub mode: AgentMode,
    /// Its end-effector pose as the state reports it (the agent's model: nominal or
    /// calibrated base), world frame. Absent from older coordinators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<Pose>,
}

/// The bandwidth the gain schedule leaves each loop, per axis (x, y, z, rx, ry, rz):
/// 1 is the configured gains, 0.5 half their bandwidth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GainScale {
    /// The absolute loop's σ (K_p × σ², K_v × σ).
    pub absolute: [f64; 6],
    /// The internal loop's σ (M / σ², D / σ).
    pub internal: [f64; 6],
    /// The loop delay the scales were chosen for, s.
    pub loop_delay_s: f64,
}

/// Operator → every agent of a cell, on `<prefix>/<cell>/estop`: the emergency stop.
/// Engaged, every agent goes to its local safe mode at once and refuses every command
/// until an operator releases it; released, the agents resume as after any safe mode
/// (on a command that answers a state reporting `safe`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EmergencyStop {
    /// [`PROTOCOL_VERSION`].
    pub version: u16,
    /// true: stop; false: release.
    pub engaged: bool,
    /// Who (free text, for the record).
    pub operator: String,
    /// Sender's clock, ns.
    pub time_ns: u64,
}

/// Counters of a process's control traffic: messages refused (malformed, out of
/// order, unknown arm) and messages dropped by injected faults or a scheduled outage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub struct TrafficCounters {
    /// Incoming messages refused by decoding or validation.
    pub refused: u64,
    /// Incoming messages dropped by `--drop-in`.
    pub dropped_in: u64,
    /// Outgoing messages dropped by `--drop-out`.
    pub dropped_out: u64,
    /// Messages dropped by a scheduled outage (`--blackout`).
    pub blacked_out: u64,
}

/// Why a message is refused. Every receiver counts these per kind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    /// Different protocol version.
    #[error("protocol version {got}, expected {PROTOCOL_VERSION}")]
    Version {
        /// Version received.
        got: u16,
    },
    /// An array has the wrong length.
    #[error("field `{field}` has {got} values, expected {expected}")]
    Size {
        /// Field name.
        field: &'static str,
        /// Expected length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// NaN or infinity.
    #[error("field `{field}` is not finite")]
    NotFinite {
        /// Field name.
        field: &'static str,
    },
    /// The orientation quaternion is far from unit length.
    #[error("pose orientation is not a unit quaternion (norm {norm:.6})")]
    NotUnit {
        /// Its norm.
        norm: String,
    },
    /// Message for an arm this receiver does not know.
    #[error("unknown arm {0}")]
    UnknownArm(u16),
    /// A text field is longer than allowed.
    #[error("field `{field}` has {got} bytes, at most {max} allowed")]
    TooLong {
        /// Field name.
        field: &'static str,
        /// Its length, bytes.
        got: usize,
        /// The limit, bytes.
        max: usize,
    },
    /// A field named at run time (an element of a list: `carry[1].orientation`)
    /// whose value is wrong, and why.
    #[error("field `{field}` {reason}")]
    Invalid {
        /// Field name, with its index.
        field: String,
        /// What is wrong with it, with the value.
        reason: String,
    },
    /// A number outside its allowed range.
    #[error("field `{field}`: {reason}")]
    OutOfRange {
        /// Field name.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

impl MessageError {
    /// A short, stable name of the defect, for counters (`not_finite`, `size`, …).
    pub fn kind(&self) -> &'static str {
        match self {
            MessageError::Version { .. } => "version",
            MessageError::Size { .. } => "size",
            MessageError::NotFinite { .. } => "not_finite",
            MessageError::NotUnit { .. } => "not_unit",
            MessageError::UnknownArm(_) => "unknown_arm",
            MessageError::TooLong { .. } => "too_long",
            MessageError::OutOfRange { .. } => "out_of_range",
            MessageError::Invalid { .. } => "invalid",
        }
    }
}

fn finite(field: &'static str, v: &[f64]) -> Result<(), MessageError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(MessageError::NotFinite { field })
    }
}
fn size(field: &'static str, v: &[f64], expected: usize) -> Result<(), MessageError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(MessageError::Size {
            field,
            expected,
            got: v.len(),
        })
    }
}

impl Pose {
    /// Checks finiteness and unit norm (to 1e-6).
    pub fn validate(&self) -> Result<(), MessageError> {
        finite("pose.position", &self.position)?;
        finite("pose.orientation", &self.orientation)?;
        let norm = self.orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(MessageError::NotUnit {
                norm: format!("{norm:.6}"),
            });
        }
        Ok(())
    }
}

impl ArmState {
    /// Makes `self` a copy of `other`, reusing its vectors' storage (no allocation
    /// when the sizes match: the derived `clone_from` would allocate anew).
    pub fn assign(&mut self, other: &ArmState) {
        // Destructured, so that a new field cannot be forgotten here.
        let ArmState {
            version,
            arm,
            seq,
            sample_time_ns,
            send_time_ns,
            q,
            qd,
            pose,
            twist,
            jacobian,
            lambda,
            mu,
            wrench,
            mode,
            health,
            echo,
            refused,
            wrist,
            base_revision,
        } = other;
        self.version = *version;
        self.arm = *arm;
        self.seq = *seq;
        self.sample_time_ns = *sample_time_ns;
        self.send_time_ns = *send_time_ns;
        self.q.clone_from(q);
        self.qd.clone_from(qd);
        self.pose = *pose;
        self.twist = *twist;
        self.jacobian.clone_from(jacobian);
        self.lambda.clone_from(lambda);
        self.mu = *mu;
        self.wrench = *wrench;
        self.mode = *mode;
        self.health.clone_from(health);
        self.echo = *echo;
        self.refused = *refused;
        self.wrist = *wrist;
        self.base_revision = *base_revision;
    }

    /// Checks version, sizes against `dof` and that every number is finite.
    pub fn validate(&self, dof: usize) -> Result<(), MessageError> {
        if self.version != PROTOCOL_VERSION {
            return Err(MessageError::Version { got: self.version });
        }
        size("q", &self.q, dof)?;
        size("qd", &self.qd, dof)?;
        size("jacobian", &self.jacobian, 6 * dof)?;
        size("lambda", &self.lambda, 36)?;
        finite("q", &self.q)?;
        finite("qd", &self.qd)?;
        self.pose.validate()?;
        finite("twist", &self.twist)?;
        finite("jacobian", &self.jacobian)?;
        finite("lambda", &self.lambda)?;
        finite("mu", &self.mu)?;
        finite("wrench", &self.wrench)?;
        if let Some(w) = &self.wrist {
            finite("wrist", w)?;
        }
        if !self.health.peak_torque_ratio.is_finite() {
            return Err(MessageError::NotFinite {
                field: "health.peak_torque_ratio",
            });
        }
        Ok(())
    }
}

impl ArmCommand {
    /// Largest accepted `cancel_age_ns`: 1 s.
    pub const MAX_CANCEL_AGE_NS: u64 = 1_000_000_000;

    /// How long an agent goes on applying this command after its deadline before it
    /// goes to its local safe mode (agent rule 4): its configured hold time, or half
    /// the command's validity (deadline − the sample time of the state it answers)
    /// when that is longer. A coordinator that gives a slow or lossy link's commands a
    /// long validity gets a hold in proportion: the tail of the link's gaps grows
    /// with the gaps.
    pub fn hold_after_deadline_ns(&self, configured_ns: u64) -> u64 {
        let validity = self.deadline_ns.saturating_sub(self.state_sample_time_ns);
        Self::hold_for_validity_ns(configured_ns, validity)
    }

    /// The rule of [`hold_after_deadline_ns`](Self::hold_after_deadline_ns) for a
    /// command valid `validity_ns` (what a coordinator needs to know when its arm's
    /// agent must have gone safe).
    pub fn hold_for_validity_ns(configured_ns: u64, validity_ns: u64) -> u64 {
        configured_ns.max(validity_ns / 2)
    }

    /// A zero command for `arm` (`run`, every number 0): what a coordinator holds for
    /// an arm before its first step.
    pub fn zero(arm: u16) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            arm,
            seq: 0,
            state_seq: 0,
            state_sample_time_ns: 0,
            send_time_ns: 0,
            deadline_ns: 0,
            d: [0.0; 6],
            cancelled: [0.0; 6],
            cancel_age_ns: 0,
            mode: CommandMode::Run,
            gripper: GripperCommand::Keep,
        }
    }

    /// Checks version and that `d` and `cancelled` are finite.
    pub fn validate(&self) -> Result<(), MessageError> {
        if self.version != PROTOCOL_VERSION {
            return Err(MessageError::Version { got: self.version });
        }
        finite("d", &self.d)?;
        finite("cancelled", &self.cancelled)?;
        if self.cancel_age_ns > Self::MAX_CANCEL_AGE_NS {
            return Err(MessageError::OutOfRange {
                field: "cancel_age_ns",
                reason: format!("{} ns is over 1 s", self.cancel_age_ns),
            });
        }
        Ok(())
    }
}

impl EmergencyStop {
    /// Longest accepted `operator`, bytes.
    pub const MAX_OPERATOR: usize = 256;

    /// Checks version and the operator's length.
    pub fn validate(&self) -> Result<(), MessageError> {
        if self.version != PROTOCOL_VERSION {
            return Err(MessageError::Version { got: self.version });
        }
        if self.operator.len() > Self::MAX_OPERATOR {
            return Err(MessageError::TooLong {
                field: "operator",
                got: self.operator.len(),
                max: Self::MAX_OPERATOR,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn assign_copies_every_field() {
        let mut other = state();
        other.seq = 42;
        other.q[3] = 0.5;
        other.lambda[7] = 2.0;
        other.wrench[1] = -3.0;
        other.mode = AgentMode::Safe;
        other.health.estopped = true;
        other.echo.seq = 9;
        other.refused = Some(RefusalEcho {
            seq: 10,
            send_time_ns: 5,
            receive_time_ns: 7,
            kind: RefusalKind::Expired,
            late_ns: 1_200_000,
        });
        other.wrist = Some([1.0; 6]);
        other.base_revision = 2;
        let mut s = state();
        s.assign(&other);
        assert_eq!(s, other);
    }

    #[test]
    fn a_refusal_echo_round_trips_and_an_unknown_reason_reads_as_other() {
        let mut s = state();
        s.refused = Some(RefusalEcho {
            seq: 3,
            send_time_ns: 1,
            receive_time_ns: 2,
            kind: RefusalKind::DeadlineTooFar,
            late_ns: 0,
        });
        let back: ArmState = serde_json::from_value(serde_json::to_value(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        let kind: RefusalKind = serde_json::from_str("\"a_reason_of_tomorrow\"").unwrap();
        assert_eq!(kind, RefusalKind::Other);
        // Absent (an older agent): none.
        let mut v = serde_json::to_value(state()).unwrap();
        v.as_object_mut().unwrap().remove("refused");
        assert_eq!(serde_json::from_value::<ArmState>(v).unwrap().refused, None);
    }

    pub(crate) fn state() -> ArmState {
        ArmState {
            version: PROTOCOL_VERSION,
            arm: 0,
            seq: 1,
            sample_time_ns: 10,
            send_time_ns: 11,
            q: vec![0.0; 6],
            qd: vec![0.0; 6],
            pose: Pose {
                position: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            twist: [0.0; 6],
            jacobian: vec![0.0; 36],
            lambda: vec![0.0; 36],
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

    #[test]
    fn valid_state_passes_and_each_defect_is_named() {
        assert_eq!(state().validate(6), Ok(()));
        assert_eq!(
            state().validate(7),
            Err(MessageError::Size {
                field: "q",
                expected: 7,
                got: 6
            })
        );
        let mut s = state();
        s.version = 0;
        assert_eq!(s.validate(6), Err(MessageError::Version { got: 0 }));
        let mut s = state();
        s.wrench[3] = f64::NAN;
        assert_eq!(
            s.validate(6),
            Err(MessageError::NotFinite { field: "wrench" })
        );
        let mut s = state();
        s.lambda.pop();
        assert_eq!(
            s.validate(6),
            Err(MessageError::Size {
                field: "lambda",
                expected: 36,
                got: 35
            })
        );
        let mut s = state();
        s.pose.orientation = [0.5, 0.0, 0.0, 0.0];
        assert!(matches!(s.validate(6), Err(MessageError::NotUnit { .. })));
    }

    #[test]
    fn messages_round_trip_through_json() {
        let s = state();
        let back: ArmState = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["mode"], "following");
    }
}
