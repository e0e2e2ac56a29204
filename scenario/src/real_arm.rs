//! Real arms are not the model: the world's imperfections (`[sensors]`, `[plant]`)
//! and what the agents do about them (`[agent.estimation]`, `[[arms]] friction`).
//! Everything defaults to the ideal world and no remedy, so a scenario without these
//! sections runs as before. `config/scenarios/two-arm-real.toml` turns all on, with
//! its sources.

use arm_agent::{EstimationConfig, WrenchSource};
use arm_dynamics::JointFriction;
use serde::{Deserialize, Serialize};

use crate::{ArmSpec, Scenario};

impl Scenario {
    /// Takes `from`'s remedies: `[agent.estimation]`, `[controller.integral]` and each
    /// arm's friction model and tool (arm by arm; the cells must have the same arms).
    /// The world's imperfections stay this scenario's own.
    pub fn take_remedies_from(&mut self, from: &Scenario) {
        self.agent.estimation = from.agent.estimation.clone();
        self.controller.integral = from.controller.integral;
        for (a, r) in self.arms.iter_mut().zip(&from.arms) {
            a.friction = r.friction.clone();
            a.tool = r.tool;
        }
    }
}

/// Joint friction τ_f = F_v q̇ + (F_c + F_s e^{−(q̇/v_s)²}) tanh(q̇/ε)
/// (`arm_dynamics::friction`), per joint.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionToml {
    /// F_v per joint, N·m·s/rad.
    pub viscous: Vec<f64>,
    /// F_c per joint, N·m.
    pub coulomb: Vec<f64>,
    /// F_s per joint (breakaway above Coulomb), N·m; default none.
    #[serde(default)]
    pub stiction: Option<Vec<f64>>,
    /// v_s, rad/s.
    #[serde(default = "default_stribeck")]
    pub stribeck_velocity: f64,
    /// ε, rad/s.
    #[serde(default = "default_smoothing")]
    pub smoothing_velocity: f64,
}

fn default_stribeck() -> f64 {
    0.05
}
fn default_smoothing() -> f64 {
    0.01
}

impl FrictionToml {
    /// The model (checked against the arm's joint count by [`JointFriction::check`]).
    pub fn model(&self) -> JointFriction {
        JointFriction {
            viscous: self.viscous.clone(),
            coulomb: self.coulomb.clone(),
            stiction: self
                .stiction
                .clone()
                .unwrap_or_else(|| vec![0.0; self.viscous.len()]),
            stribeck_velocity: self.stribeck_velocity,
            smoothing_velocity: self.smoothing_velocity,
        }
    }
}

/// Sensor imperfections (`[sensors]`); all default to ideal.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SensorToml {
    /// Standard deviation of wrist force and moment noise [N, N·m].
    pub force_noise: [f64; 2],
    /// Constant wrist sensor bias [f; m] in the sensor (end-effector) frame.
    pub force_bias: [f64; 6],
    /// Slow drift of the wrist sensor's zero: a random walk of this intensity
    /// [N/√s, N·m/√s] per component.
    pub force_drift: [f64; 2],
    /// The sensor sits between flange and tool, so it reads the tool's weight.
    pub tool_weight: bool,
    /// First-order low-pass cut-off of the wrist sensor, Hz (0: none).
    pub force_lowpass_hz: f64,
    /// Standard deviation of joint position noise, rad.
    pub encoder_noise: f64,
    /// Encoder resolution: positions are quantised to multiples of this, rad (0: exact).
    pub encoder_resolution: f64,
    /// The arm measures joint velocities (false: the agent gets positions only and
    /// estimates q̇).
    pub joint_velocity: bool,
    /// Standard deviation of joint velocity noise, rad/s.
    pub velocity_noise: f64,
}

impl Default for SensorToml {
    fn default() -> Self {
        Self {
            force_noise: [0.0; 2],
            force_bias: [0.0; 6],
            force_drift: [0.0; 2],
            tool_weight: false,
            force_lowpass_hz: 0.0,
            encoder_noise: 0.0,
            encoder_resolution: 0.0,
            joint_velocity: true,
            velocity_noise: 0.0,
        }
    }
}

/// How the simulated plant differs from the controller's model (`[plant]`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantToml {
    /// Relative error of every link's mass and inertia in the plant (0.1 = +10 %).
    pub link_mass_error: f64,
    /// Every link's centre of mass displaced by this distance in the plant, m (in a
    /// direction fixed per link by the scenario's seed).
    pub com_error: f64,
    /// Relative error of the tool's (gripper's) mass in the plant.
    pub tool_mass_error: f64,
    /// Relative error of the object's mass (the controller does not model it; this
    /// changes only the world).
    pub payload_mass_error: f64,
    /// Relative error of the object's inertia.
    pub payload_inertia_error: f64,
    /// Viscous joint friction in the plant, N·m·s/rad (N·s/m), every joint.
    pub joint_friction: f64,
    /// Joint friction of the plant's arms (viscous, Coulomb, breakaway), every arm.
    pub friction: Option<FrictionToml>,
    /// Actuator lag: the applied torque follows the command through a first-order
    /// low-pass of this time constant, s (0: none).
    pub actuator_lag: f64,
    /// Torque ripple: the applied torque is scaled by 1 + a sin(N q) per joint, a.
    pub torque_ripple: f64,
    /// N, ripple periods per radian of joint motion.
    pub ripple_periods: f64,
    /// The simulated robots compensate gravity themselves, as an FR3 does
    /// (`coop_hardware::Gravity::ByRobot`): their drivers send the agent's torques
    /// less the robot's g(q), and the robot adds its own g(q) at every physics step.
    pub gravity_by_robot: bool,
    /// Robot-side faults of the simulated robots (a reflex, a limit, a user stop):
    /// from its time on the robot reports the fault, takes no torques and holds on
    /// its brakes, until its agent asks it to recover (an e-stop release).
    pub robot_faults: Vec<RobotFaultToml>,
    /// Each arm's kinematic errors in the world, in arm order (none by default).
    pub arms: Vec<crate::imperfections::ArmErrorToml>,
    /// The object's true start pose off its nominal one (none by default).
    pub object: crate::imperfections::ObjectErrorToml,
}

/// One robot-side fault of a simulated robot (`[[plant.robot_faults]]`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotFaultToml {
    /// The arm.
    pub arm: u16,
    /// When, s of simulated time.
    pub at: f64,
    /// What kind: `communication`, `limit`, `collision`, `discontinuity`,
    /// `user_stop` or `other`.
    pub kind: String,
    /// The robot's own words (what its driver would report).
    #[serde(default)]
    pub detail: String,
}

/// The kinds a [`RobotFaultToml`] may name.
pub const ROBOT_FAULT_KINDS: [&str; 6] = [
    "communication",
    "limit",
    "collision",
    "discontinuity",
    "user_stop",
    "other",
];

impl PlantToml {
    /// The plant's friction on each of an arm's `dof` joints: `friction` (none if
    /// absent), its viscous part raised by `joint_friction`. The world's actuation
    /// and the MuJoCo model and world both take it from here.
    pub fn joint_friction_model(&self, dof: usize) -> JointFriction {
        let mut f = self
            .friction
            .as_ref()
            .map_or_else(|| JointFriction::none(dof), FrictionToml::model);
        f.viscous.iter_mut().for_each(|v| *v += self.joint_friction);
        f
    }

    /// Arm `i`'s kinematic errors (none when `[[plant.arms]]` does not reach it).
    pub fn arm_errors(&self, i: usize) -> crate::imperfections::ArmErrorToml {
        self.arms.get(i).cloned().unwrap_or_default()
    }
}

impl Default for PlantToml {
    fn default() -> Self {
        Self {
            link_mass_error: 0.0,
            com_error: 0.0,
            tool_mass_error: 0.0,
            payload_mass_error: 0.0,
            payload_inertia_error: 0.0,
            joint_friction: 0.0,
            friction: None,
            actuator_lag: 0.0,
            torque_ripple: 0.0,
            ripple_periods: 200.0,
            gravity_by_robot: false,
            robot_faults: Vec::new(),
            arms: Vec::new(),
            object: Default::default(),
        }
    }
}

/// Where an agent's contact wrench comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WrenchSourceToml {
    /// The wrist sensor.
    #[default]
    Sensor,
    /// The momentum observer (arms without a wrist sensor).
    Observer,
}

/// What the agents estimate and compensate (`[agent.estimation]`); all off.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AgentEstimationToml {
    /// Tare the wrist sensor while the gripper is open.
    pub tare: bool,
    /// Subtract the tool's weight (`[[arms]] tool`) from every sample: the sensor
    /// is mounted under the tool (`[sensors] tool_weight` in simulation).
    pub tool_weight: bool,
    /// Time constant of the tare's low-pass, s.
    pub tare_filter: f64,
    /// Momentum observer gain K_O, 1/s (0: no observer).
    pub observer_gain: f64,
    /// Cancel the observer's unmodelled torque at the joints.
    pub observer_compensation: bool,
    /// `sensor` or `observer`.
    pub wrench_source: WrenchSourceToml,
    /// Feed friction forward from `[[arms]] friction`.
    pub friction_feedforward: bool,
    /// Bandwidth of the velocity estimate (encoders only), Hz; 0: the raw difference.
    pub velocity_filter: f64,
    /// Estimate q̇ with the arm model's acceleration (a tracking observer), not by
    /// filtering differences alone.
    pub velocity_model: bool,
    /// The wrist sensor's bandwidth, Hz, whose first-order lag the agent undoes
    /// (0: the reading as it comes).
    pub wrist_bandwidth: f64,
}

impl Default for AgentEstimationToml {
    fn default() -> Self {
        Self {
            tare: false,
            tool_weight: false,
            tare_filter: 0.1,
            observer_gain: 0.0,
            observer_compensation: false,
            wrench_source: WrenchSourceToml::Sensor,
            friction_feedforward: false,
            velocity_filter: 0.0,
            velocity_model: false,
            wrist_bandwidth: 0.0,
        }
    }
}

impl AgentEstimationToml {
    /// Checks the section against the arms: (field, reason) on error.
    pub fn check(&self, arms: &[ArmSpec]) -> Result<(), (String, String)> {
        let bad = |f: &str, r: String| Err((format!("agent.estimation.{f}"), r));
        if !(self.tare_filter.is_finite() && self.tare_filter > 0.0) {
            return bad(
                "tare_filter",
                format!("{} must be a positive number", self.tare_filter),
            );
        }
        for (field, v) in [
            ("observer_gain", self.observer_gain),
            ("wrist_bandwidth", self.wrist_bandwidth),
            ("velocity_filter", self.velocity_filter),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("{v} must be ≥ 0"));
            }
        }
        if self.tool_weight
            && let Some(i) = arms.iter().position(|a| a.tool.is_none())
        {
            let reason = "agent.estimation.tool_weight needs the arm's tool".into();
            return Err((format!("arms[{i}].tool"), reason));
        }
        let observer = self.observer_gain > 0.0;
        if self.observer_compensation && !observer {
            return bad("observer_compensation", "needs observer_gain > 0".into());
        }
        if self.wrench_source == WrenchSourceToml::Observer && !observer {
            return bad("wrench_source", "`observer` needs observer_gain > 0".into());
        }
        if self.observer_compensation && self.wrench_source == WrenchSourceToml::Observer {
            let reason = "cannot cancel the residual that is the contact wrench \
                          (wrench_source = \"observer\")"
                .into();
            return bad("observer_compensation", reason);
        }
        if self.friction_feedforward
            && let Some(i) = arms.iter().position(|a| a.friction.is_none())
        {
            return Err((
                format!("arms[{i}].friction"),
                "agent.estimation.friction_feedforward needs every arm's friction model".into(),
            ));
        }
        Ok(())
    }

    /// The agent's configuration for `arm`.
    pub fn config(&self, arm: &ArmSpec) -> EstimationConfig {
        EstimationConfig {
            tool: if self.tool_weight { arm.tool } else { None },
            tare_filter_ns: self.tare.then_some((self.tare_filter * 1e9) as u64),
            observer_gain: (self.observer_gain > 0.0).then_some(self.observer_gain),
            observer_compensation: self.observer_compensation,
            wrench_source: match self.wrench_source {
                WrenchSourceToml::Sensor => WrenchSource::Sensor,
                WrenchSourceToml::Observer => WrenchSource::Observer,
            },
            friction: if self.friction_feedforward {
                arm.friction.clone()
            } else {
                None
            },
            velocity_filter_hz: self.velocity_filter,
            velocity_model: self.velocity_model,
            wrist_lag_ns: (self.wrist_bandwidth > 0.0)
                .then(|| (1e9 / (std::f64::consts::TAU * self.wrist_bandwidth)) as u64),
            wrist_bias: arm.wrist_bias.map(nalgebra::Vector6::from),
        }
    }
}
