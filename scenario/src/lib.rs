//! Scenario files (`config/scenarios/*.toml`, format in `docs/scenarios.md`): the
//! cell, the object, the grasps, the gains, the task, sensors and plant errors. Its
//! own crate so that the simulator and every process of a cell read the same file
//! the same way. Loading resolves model paths, places
//! every arm at its grasp by inverse kinematics and validates every field; errors
//! name the file, the field and the reason.

mod calibrated;
mod clearance;
pub mod imperfections;
pub mod network;
mod parse;
pub mod real_arm;
pub mod service;
mod setup;

use std::path::{Path, PathBuf};

use arm_agent::{AgentConfig, HoldGains, TorqueConfig};
use arm_dynamics::ArmModel;
use arm_dynamics::dh::PoseToml;
use coordinator::{
    ControllerConfig, CoordinatorConfig, InternalSchedule, Timing, TimingConfig, Trajectory,
    TripConfig, Validity,
};
use nalgebra::{Isometry3, Matrix3, Vector3};
use serde::Deserialize;

pub use clearance::{ClassMargins, ClearanceToml, ObstacleShape, ObstacleToml};
pub use network::{BurstToml, LinkToml, NetworkToml, OutageToml};
pub use real_arm::{
    AgentEstimationToml, FrictionToml, PlantToml, ROBOT_FAULT_KINDS, RobotFaultToml, SensorToml,
};
pub use service::{ScheduledTask, ServiceToml, TaskEntryToml};
pub use setup::SETUP_METADATA;

/// A scenario that cannot be used: `file: field `x`: reason`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {}{reason}", field.as_ref().map(|f| format!("field `{f}`: ")).unwrap_or_default())]
pub struct ScenarioError {
    /// The scenario file.
    pub file: PathBuf,
    /// Dotted path of the offending field, when one is to blame.
    pub field: Option<String>,
    /// What is wrong.
    pub reason: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    duration: f64,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    settle_time: f64,
    #[serde(default = "default_control_period")]
    control_period: f64,
    #[serde(default = "default_physics_step")]
    physics_step: f64,
    #[serde(default = "default_gravity")]
    gravity: [f64; 3],
    object: ObjectToml,
    grasp: GraspToml,
    arms: Vec<ArmToml>,
    controller: ControllerConfig,
    #[serde(default)]
    estimation: EstimationToml,
    #[serde(default)]
    agent: AgentToml,
    #[serde(default)]
    task: Option<TaskToml>,
    #[serde(default)]
    service: Option<ServiceToml>,
    #[serde(default)]
    tasks: Vec<TaskEntryToml>,
    #[serde(default)]
    sensors: SensorToml,
    #[serde(default)]
    plant: PlantToml,
    #[serde(default)]
    network: NetworkToml,
    #[serde(default)]
    trip: TripToml,
    #[serde(default)]
    schedule: coordinator::ScheduleConfig,
    #[serde(default)]
    supports: Vec<SupportToml>,
    #[serde(default)]
    obstacles: Vec<ObstacleToml>,
    #[serde(default)]
    clearance: ClearanceToml,
}

fn default_control_period() -> f64 {
    0.001
}
fn default_physics_step() -> f64 {
    0.0002
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectToml {
    mass: f64,
    inertia: [f64; 3],
    pose: PoseToml,
    /// Box edges along the object's x, y, z, m (needed for supports).
    #[serde(default)]
    size: Option<[f64; 3]>,
    /// Its shape in the collision model: `box` (default) or `cylinder` (along its z,
    /// `size` x = y its diameter).
    #[serde(default)]
    shape: ObjectShape,
}

/// `[object] shape`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    /// A box of its size.
    #[default]
    Box,
    /// A cylinder along its z axis, as wide as its size's x and y.
    Cylinder,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GraspToml {
    stiffness: [f64; 6],
    damping: [f64; 6],
    #[serde(default)]
    capture: CaptureToml,
    #[serde(default)]
    fingers: FingersToml,
}

/// `[grasp.fingers]`: the gripper's two fingers as a world that grasps by contact
/// models them (the MuJoCo world, docs/worlds.md; coop's own world holds the object
/// with the `[grasp]` spring and reads none of this).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingersToml {
    /// The force each finger closes with, N (its position actuator's force limit).
    pub grip_force: f64,
    /// The pads' Coulomb friction coefficient μ against the object.
    pub friction: f64,
    /// How far each open finger stands off the object's face, m.
    pub opening: f64,
}

impl Default for FingersToml {
    fn default() -> Self {
        Self {
            grip_force: 100.0,
            friction: 1.0,
            opening: 0.015,
        }
    }
}

/// How far from its grasp frame a gripper may close and still capture the object.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureToml {
    /// Position, m.
    pub position: f64,
    /// Angle, rad.
    pub angle: f64,
}

impl Default for CaptureToml {
    fn default() -> Self {
        Self {
            position: 0.005,
            angle: 0.05,
        }
    }
}

/// `[[supports]]`: a horizontal surface (a table) the object can rest on.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportToml {
    /// Its name.
    #[serde(default)]
    pub name: Option<String>,
    /// Height of its top, world z, m.
    pub top: f64,
    /// Extent along world x, m: [low, high].
    pub x: [f64; 2],
    /// Extent along world y, m.
    pub y: [f64; 2],
    /// Normal stiffness per contact corner, N/m.
    #[serde(default = "default_support_stiffness")]
    pub stiffness: f64,
    /// Normal damping per contact corner, N·s/m.
    #[serde(default = "default_support_damping")]
    pub damping: f64,
    /// Coulomb friction coefficient.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// How far below its top it occupies the cell, m (default: down to the floor,
    /// z = 0; the collision model's box).
    #[serde(default)]
    pub thickness: Option<f64>,
}

fn default_support_stiffness() -> f64 {
    2e5
}
fn default_support_damping() -> f64 {
    2e3
}
fn default_friction() -> f64 {
    0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmToml {
    #[serde(default)]
    name: Option<String>,
    model: PathBuf,
    #[serde(default)]
    tip: Option<String>,
    #[serde(default)]
    base_link: Option<String>,
    base: PoseToml,
    q0: Vec<f64>,
    grasp: PoseToml,
    /// Where a service's arm starts: its tool at this world pose (solved from its
    /// grasp's joints); default `[service] start_clearance` back from its grasp.
    #[serde(default)]
    start: Option<PoseToml>,
    #[serde(default)]
    tool: Option<ToolToml>,
    /// Reflected rotor inertia per joint (motor inertia × gear ratio²), added to the
    /// model's, kg·m².
    #[serde(default)]
    armature: Option<Vec<f64>>,
    /// The controller's model of the arm's joint friction (fed forward with
    /// `[agent.estimation] friction_feedforward`).
    #[serde(default)]
    friction: Option<FrictionToml>,
    /// The hardware: `"sim"` (default: an out-of-process driver over Zenoh, which
    /// `sim world` is) or `"franka"` (an FR3 at `address`).
    #[serde(default)]
    driver: DriverKind,
    /// The robot's address, for `driver = "franka"`: `host` or `host:port`.
    #[serde(default)]
    address: Option<String>,
    /// For `driver = "franka"`: require a real-time kernel as libfranka does
    /// (default true; false against a simulator).
    #[serde(default)]
    realtime: Option<bool>,
    /// For `driver = "franka"`: report the robot's estimated external wrench
    /// (`K_F_ext_hat_K`) as the wrist wrench (default false: the agent's observer).
    #[serde(default)]
    robot_wrench: Option<bool>,
    /// The radius of the capsules between its joints, when its model has no collision
    /// primitives (a DH table, or meshes), m (default 0.05).
    #[serde(default)]
    collision_radius: Option<f64>,
}

/// `[[arms]] driver`.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum DriverKind {
    #[default]
    Sim,
    Franka,
}

/// The hardware that drives an arm (`[[arms]] driver`, `docs/hardware.md`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DriverSpec {
    /// A driver in another process over Zenoh (`sim world`, or any of the kind).
    Sim,
    /// A Franka FR3 through its Control Interface.
    Franka {
        /// `host` or `host:port`.
        address: String,
        /// Require a real-time kernel.
        realtime: bool,
        /// The robot's estimated external wrench as the wrist wrench.
        robot_wrench: bool,
    },
}

/// A gripper or tool rigidly mounted at the tip, lumped into the last link of both
/// the controller's and the plant's model. The wrist sensor sits between the flange
/// and the tool: it reads the tool's weight only with `[sensors] tool_weight`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolToml {
    mass: f64,
    /// Centre of mass in the tip frame, m.
    com: [f64; 3],
    /// Principal moments about the centre of mass, tip axes, kg·m².
    inertia: [f64; 3],
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct EstimationToml {
    #[serde(default)]
    deflection_correction: bool,
}

/// Agent settings of a scenario (`[agent]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentToml {
    /// Null-space joint damping for redundant arms, N·m·s/rad.
    pub null_space_damping: f64,
    /// Torque-rate bound, N·m/s.
    pub max_torque_rate: f64,
    /// How long the last command is applied after its deadline, s.
    pub hold_time: f64,
    /// A command is valid until its state's sample time plus at least this, s: the
    /// floor of the validity the coordinator measures from each arm's link, or every
    /// command's validity with `fixed_validity`.
    pub command_validity: f64,
    /// Every command valid exactly `command_validity`, whatever the link measures
    /// (the coordinator's `--command-validity` sets it).
    pub fixed_validity: bool,
    /// Safe-mode Cartesian stiffness.
    pub hold_stiffness: [f64; 6],
    /// Safe-mode Cartesian damping.
    pub hold_damping: [f64; 6],
    /// Bumpless start of the internal-force loop: the desired internal wrench starts
    /// at the measured one and blends into the schedule over this time, s.
    pub internal_blend: f64,
    /// How long after a sample the agent waits for the command computed from that
    /// sample before it applies the latest valid one, s (default: 0.6 control periods).
    pub command_wait: Option<f64>,
    /// Leaving safe mode, the torque blends from the safe torque to the commanded
    /// one over this time, s.
    pub resume_blend: f64,
    /// The agent refuses a command whose deadline lies further ahead than this, s:
    /// no message, forged or broken, can make a command valid for long. At least
    /// `command_validity`.
    pub max_command_validity: f64,
    /// Time constant of the low-pass on the wrist wrench that safe mode feeds
    /// forward (the carried load), s; 0: the last sample.
    pub carried_wrench_filter: f64,
    /// What the agent estimates and compensates (`[agent.estimation]`): all off.
    pub estimation: AgentEstimationToml,
}

impl Default for AgentToml {
    fn default() -> Self {
        Self {
            null_space_damping: 2.0,
            max_torque_rate: 1.0e5,
            hold_time: 0.005,
            command_validity: 0.003,
            fixed_validity: false,
            hold_stiffness: [2000.0, 2000.0, 2000.0, 50.0, 50.0, 50.0],
            hold_damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0],
            internal_blend: 0.3,
            command_wait: None,
            resume_blend: 0.05,
            max_command_validity: 0.1,
            carried_wrench_filter: 0.05,
            estimation: AgentEstimationToml::default(),
        }
    }
}

/// When the coordinator trips the cell (`[trip]`): a bound exceeded for `after`
/// seconds without a break stops every arm (local safe mode), latched.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TripToml {
    /// Off: the cell never trips (the network sweep measures the bare loop).
    pub enabled: bool,
    /// Internal force error bound of any pair, N.
    pub internal_force_error: f64,
    /// Absolute position error bound, m.
    pub position_error: f64,
    /// Trip on an arm reporting saturated torques.
    pub saturation: bool,
    /// How long an error bound must be exceeded, s.
    pub after: f64,
    /// How long an arm must report saturated torques, s.
    pub saturation_after: f64,
}

impl Default for TripToml {
    fn default() -> Self {
        let d = TripConfig::default();
        Self {
            enabled: true,
            internal_force_error: d.internal_force_error_n,
            position_error: d.position_error_m,
            saturation: d.saturation,
            after: d.after_ns as f64 * 1e-9,
            saturation_after: d.saturation_after_ns as f64 * 1e-9,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskToml {
    #[serde(default)]
    timing: Timing,
    waypoints: Vec<WaypointToml>,
    #[serde(default)]
    internal: Vec<InternalToml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WaypointToml {
    at: f64,
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InternalToml {
    at: f64,
    #[serde(default)]
    ramp: f64,
    #[serde(default)]
    pair: Option<usize>,
    wrench: [f64; 6],
}

/// One arm of a loaded scenario.
#[derive(Debug, Clone)]
pub struct ArmSpec {
    /// Display name.
    pub name: String,
    /// The controller's (nominal) model, mounted at its base.
    pub model: ArmModel,
    /// Joint positions with the tip exactly at the grasp frame.
    pub q0: Vec<f64>,
    /// Joint positions at the start: `q0`, or with `[service]` the tip
    /// `start_clearance` back along its z axis from the grasp frame.
    pub q_start: Vec<f64>,
    /// ᵒT_g: grasp frame in the object frame.
    pub grasp: Isometry3<f64>,
    /// The tool beyond the wrist sensor (tip frame), if one is mounted.
    pub tool: Option<arm_dynamics::RigidInertia>,
    /// The controller's friction model of this arm, if one is configured.
    pub friction: Option<arm_dynamics::JointFriction>,
    /// What drives it.
    pub driver: DriverSpec,
    /// How its model file was read and fitted: a robot that serves its own URDF has
    /// it read and fitted the same way ([`ArmSpec::fit_urdf`]).
    pub fit: ModelFit,
    /// Its capsules' radius where its model has no collision primitives, m.
    pub collision_radius: f64,
    /// The model's file.
    pub model_file: PathBuf,
    /// Its wrist sensor's bias as a calibration measured it (none: uncalibrated).
    pub wrist_bias: Option<[f64; 6]>,
}

/// How an arm's model file becomes the controller's model.
#[derive(Debug, Clone)]
pub struct ModelFit {
    /// The URDF's tip link.
    pub tip: Option<String>,
    /// The URDF's base link.
    pub base_link: Option<String>,
    /// The mounting in the world.
    pub base: Isometry3<f64>,
    /// Reflected rotor inertia added per joint.
    pub armature: Option<Vec<f64>>,
}

impl ArmSpec {
    /// The arm's model from URDF text (`source` names it in errors), read and fitted
    /// as the scenario's model file was: the same links, mounting, tool and armature.
    pub fn fit_urdf(&self, text: &str, source: &str) -> Result<ArmModel, String> {
        let tip = self
            .fit
            .tip
            .as_deref()
            .ok_or("the scenario names no tip link")?;
        let model =
            arm_dynamics::parse_urdf(text, source.as_ref(), self.fit.base_link.as_deref(), tip)
                .map_err(|e| e.to_string())?;
        self.fit.apply(model, self.tool.as_ref())
    }
}

impl ModelFit {
    /// `model` as its file describes it, mounted at [`Self::base`], with `tool` lumped
    /// into its last body and the armature added to its joints.
    pub fn apply(
        &self,
        model: ArmModel,
        tool: Option<&arm_dynamics::RigidInertia>,
    ) -> Result<ArmModel, String> {
        let mut model = model.with_base(self.base);
        if let Some(tool) = tool {
            model = model.with_tool(None, tool);
        }
        if let Some(arm) = &self.armature {
            if arm.len() != model.dof() {
                return Err(format!(
                    "{} armature values for {} joints",
                    arm.len(),
                    model.dof()
                ));
            }
            for (j, x) in model.joints.iter_mut().zip(arm) {
                j.armature += x;
            }
        }
        Ok(model)
    }
}

/// A loaded, validated scenario. Fields are public so tests and tools can vary them.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name (used for the default output folder).
    pub name: String,
    /// The file it came from.
    pub file: PathBuf,
    /// The text it was parsed from (records keep it, so a run can be replayed).
    pub source: String,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed of every random process.
    pub seed: u64,
    /// Metrics ignore the first `settle_time` seconds.
    pub settle_time: f64,
    /// Control period, ns.
    pub control_period_ns: u64,
    /// Physics step, ns (divides the control period).
    pub physics_step_ns: u64,
    /// Gravity, world frame.
    pub gravity: Vector3<f64>,
    /// Object mass, kg.
    pub object_mass: f64,
    /// Object principal inertia about its centre of mass (object axes), kg·m².
    pub object_inertia: Vector3<f64>,
    /// The calibration applied to what the controller believes
    /// (`Scenario::apply_calibration`; None: the nominal cell as written).
    pub calibration: Option<coop_protocol::calibration::CalibrationStatus>,
    /// Initial object pose.
    pub object_pose: Isometry3<f64>,
    /// Grasp stiffness [N/m ×3, N·m/rad ×3], grasp-frame axes.
    pub grasp_stiffness: [f64; 6],
    /// Grasp damping.
    pub grasp_damping: [f64; 6],
    /// How far from its grasp frame a gripper may close and still capture the object.
    pub capture: CaptureToml,
    /// The gripper's fingers, for a world that grasps by contact.
    pub fingers: FingersToml,
    /// Box edges of the object, object axes, m (None: no contact geometry).
    pub object_size: Option<Vector3<f64>>,
    /// The object's shape in the collision model.
    pub object_shape: ObjectShape,
    /// The surfaces the object can rest on.
    pub supports: Vec<SupportToml>,
    /// The other fixed bodies of the cell.
    pub obstacles: Vec<ObstacleToml>,
    /// `[clearance]` as written.
    pub clearance: ClearanceToml,
    /// The distances the cell keeps (none: `[clearance] enabled = false`).
    pub clearance_limits: Option<coop_collision::Limits>,
    /// The cell as a service (the object starts on its support, the arms away from
    /// it, grippers open; tasks at run time). None: the scripted `[task]`, grasped.
    pub service: Option<ServiceToml>,
    /// The tasks a simulated run submits, in time order.
    pub tasks: Vec<ScheduledTask>,
    /// The arms.
    pub arms: Vec<ArmSpec>,
    /// The control law.
    pub controller: ControllerConfig,
    /// Correct the absolute pose for grasp deflection.
    pub deflection_correction: bool,
    /// Agent settings.
    pub agent: AgentToml,
    /// Desired absolute motion.
    pub trajectory: Trajectory,
    /// Desired internal wrenches.
    pub internal: InternalSchedule,
    /// Sensor imperfections.
    pub sensors: SensorToml,
    /// Plant-model errors.
    pub plant: PlantToml,
    /// The simulated network (ideal by default).
    pub network: NetworkToml,
    /// When the coordinator trips the cell.
    pub trip: TripToml,
    /// `[schedule]`: gains scheduled on the measured round trip (off by default).
    pub schedule: coordinator::ScheduleConfig,
}

/// A scenario file's text, or why it cannot be read.
fn read(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: path.to_path_buf(),
        field: None,
        reason: format!("cannot read: {e}"),
    })
}

impl Scenario {
    /// Loads and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        Self::parse(&read(path)?, path)
    }

    /// Loads a scenario without checking the clearance at its start (for
    /// `coop cell clearance`, which shows why a cell fails that check).
    pub fn load_unchecked_start(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        Self::parse_unchecked_start(&read(path)?, path)
    }

    /// Object inertia tensor about its centre of mass, object axes.
    pub fn object_inertia_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.object_inertia)
    }

    /// The agent configuration this scenario implies for arm `i`.
    pub fn agent_config(&self, i: usize) -> AgentConfig {
        let a = &self.agent;
        AgentConfig {
            arm: i as u16,
            torque: TorqueConfig {
                effort: self.arms[i].model.effort_limits(),
                max_rate: a.max_torque_rate,
                null_space_damping: a.null_space_damping,
            },
            command_wait_ns: self.command_wait_ns(),
            hold_time_ns: (a.hold_time * 1e9) as u64,
            hold: HoldGains {
                stiffness: a.hold_stiffness,
                damping: a.hold_damping,
            },
            gravity: self.gravity.into(),
            resume_blend_ns: (self.agent.resume_blend * 1e9) as u64,
            carried_wrench_filter_ns: (self.agent.carried_wrench_filter * 1e9) as u64,
            estimation: self.agent.estimation.config(&self.arms[i]),
            // Never shorter than what the coordinator may set (its validity can be
            // raised for a slow network).
            max_validity_ns: ((self.agent.max_command_validity * 1e9) as u64)
                .max(self.command_validity_ns()),
        }
    }

    /// The coordinator configuration this scenario implies.
    pub fn coordinator_config(&self) -> CoordinatorConfig {
        CoordinatorConfig {
            controller: self.controller.clone(),
            grasp_offsets: self.arms.iter().map(|a| a.grasp).collect(),
            dofs: self.arms.iter().map(|a| a.model.dof()).collect(),
            validity: self.validity(),
            deflection_correction: self
                .deflection_correction
                .then(|| vec![self.grasp_stiffness; self.arms.len()]),
            internal_blend_s: self.agent.internal_blend,
            timing: self.timing(),
            hold_internal_fraction: 0.5,
            service: self.service.as_ref().map(|s| {
                let mut c = s.task_config(self.object_pose);
                c.grasp_stiffness = Some(vec![self.grasp_stiffness; self.arms.len()]);
                c.supports = self.supports.iter().map(|t| (t.top, t.x, t.y)).collect();
                c.object_size = self.object_size;
                c.gravity = self.gravity;
                c.cell_limits = s.cell_limits.motion();
                c.joint_speed_limits = self
                    .arms
                    .iter()
                    .map(|a| a.model.joints.iter().map(|j| j.limits.velocity).collect())
                    .collect();
                c
            }),
            settle_time: self.settle_time,
            clearance: self.clearance_config(),
            calibration: self.calibration.clone(),
            schedule: self
                .schedule
                .enabled
                .then_some(coordinator::ScheduleConfig {
                    grasp_stiffness: self.grasp_stiffness,
                    ..self.schedule
                }),
            trip: self.trip.enabled.then_some(TripConfig {
                internal_force_error_n: self.trip.internal_force_error,
                position_error_m: self.trip.position_error,
                saturation: self.trip.saturation,
                after_ns: (self.trip.after * 1e9) as u64,
                saturation_after_ns: (self.trip.saturation_after * 1e9) as u64,
            }),
        }
    }

    /// The checker of tasks for this cell (a service), on the controller's models.
    pub fn task_validator(&self) -> Option<coordinator::task::Validator> {
        let service = self.service.as_ref()?;
        let k = self.arms.len();
        let inverse = self.controller.right_inverse(k).ok()?;
        let grasp = coordinator::Grasp::new(k, self.controller.topology, inverse).ok()?;
        let mut v = coordinator::task::Validator::new(
            self.arms.iter().map(|a| a.model.clone()).collect(),
            self.arms.iter().map(|a| a.grasp).collect(),
            grasp,
            self.object_mass,
            self.gravity,
            service.approach,
            service.cell_limits.clone(),
            service
                .squeeze
                .iter()
                .map(|s| nalgebra::Vector6::from(*s))
                .collect(),
        );
        let runner = service.task_config(self.object_pose);
        v.set_lowering(runner.press, runner.place_slowdown);
        v.set_arm_limits(runner.arm_limits);
        if let Some(size) = self.object_size {
            v.set_supports(self.support_tops(), size);
        }
        if let Some(c) = self.clearance_config() {
            let plan = coop_collision::plan::PlanConfig {
                iterations: self.clearance.plan_iterations,
                ..Default::default()
            };
            v.set_clearance(c.model, c.limits, plan);
        }
        Some(v)
    }

    /// The supports by name (`support <i>` when unnamed) with their tops.
    pub fn support_tops(&self) -> Vec<(String, coordinator::task::support::SupportTop)> {
        self.supports
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let name = t.name.clone().unwrap_or_else(|| format!("support {i}"));
                (name, (t.top, t.x, t.y))
            })
            .collect()
    }

    /// The simulated network's worst one-way delays (up, down), ns: delay + jitter +
    /// one period if it reorders.
    fn worst_delays_ns(&self) -> (u64, u64) {
        let worst = |l: &LinkToml| {
            ((l.delay + l.jitter) * 1e9) as u64
                + if l.reorder > 0.0 {
                    self.control_period_ns
                } else {
                    0
                }
        };
        (worst(&self.network.up), worst(&self.network.down))
    }

    /// A command's validity, ns: `agent.command_validity`, raised when the simulated
    /// network's worst round trip plus two periods is longer (a deadline shorter than
    /// the round trip refuses every command; the network map measures the control
    /// loop, not that).
    pub fn command_validity_ns(&self) -> u64 {
        let (up, down) = self.worst_delays_ns();
        ((self.agent.command_validity * 1e9) as u64).max(up + down + 2 * self.control_period_ns)
    }

    /// How the coordinator sets its commands' validity: measured from each arm's link
    /// between `command_validity` (raised for the simulated network) and what the
    /// agents accept, or fixed.
    pub fn validity(&self) -> Validity {
        let floor = self.command_validity_ns();
        if self.agent.fixed_validity {
            Validity::Fixed(floor)
        } else {
            Validity::Measured {
                min_ns: floor,
                max_ns: ((self.agent.max_command_validity * 1e9) as u64).max(floor),
            }
        }
    }

    /// The coordinator's timing: the defaults, with latency compensation as the
    /// network section asks, the prediction horizon raised to cover the simulated
    /// network's worst delay, and the stale limit where the arm's agent must have gone
    /// to safe mode.
    pub fn timing(&self) -> TimingConfig {
        let d = TimingConfig::default();
        let (up, _) = self.worst_delays_ns();
        TimingConfig {
            period_ns: self.control_period_ns,
            step_after_ns: self.control_period_ns * 3 / 2,
            // A state a period old has a newer one missing: move it over its age. (At
            // 1.5 periods, the step deadline, a missing arm's state is exactly that
            // old when the network adds no delay, and went unextrapolated.)
            extrapolate_after_ns: self.control_period_ns,
            predict: self.network.compensation,
            answer: self.network.answer,
            max_extrapolation_ns: d.max_extrapolation_ns.max(up + self.control_period_ns),
            // An arm is stale once its agent must have gone safe (its last command's
            // validity and hold time are over), plus two periods.
            stale_after_ns: self.command_validity_ns()
                + (self.agent.hold_time * 1e9) as u64
                + 2 * self.control_period_ns,
            // A missed deadline is left on the next command: within a validity.
            safe_grace_ns: self.command_validity_ns() + 2 * self.control_period_ns,
            agent_hold_ns: (self.agent.hold_time * 1e9) as u64,
            ..d
        }
    }

    /// How long an agent waits for the command answering a sample, ns.
    pub fn command_wait_ns(&self) -> u64 {
        self.agent
            .command_wait
            .map_or(self.control_period_ns * 6 / 10, |w| (w * 1e9) as u64)
    }

    /// Number of control cycles in the run.
    pub fn cycles(&self) -> u64 {
        (self.duration * 1e9 / self.control_period_ns as f64).round() as u64
    }
}
