//! The plant's arms as they really are, against the controller's model: link masses,
//! centres of mass and the tool off (`[plant]`), joint friction, actuator lag and
//! torque ripple. The world steps the arm's rigid-body dynamics with the torque
//! [`Actuation::applied`] returns.

use arm_dynamics::{ArmModel, JointFriction, RigidInertia};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, UnitSphere};

use crate::scenario::PlantToml;
use crate::scenario::imperfections::ArmErrorToml;

/// The plant's version of arm `arm`'s model: every body's mass and inertia scaled
/// by `1 + link_mass_error`, every centre of mass moved by `com_error` in a
/// direction drawn per body from `seed`, the tool's mass off by `tool_mass_error`
/// and its centre of mass by the arm's `tool_com` (the tool sits in the last body,
/// at the tip), and the base where it truly is (`[[plant.arms]] base`: the
/// nominal mounting composed with the error).
pub fn plant_model(
    model: &ArmModel,
    plant: &PlantToml,
    tool: Option<&RigidInertia>,
    arm: usize,
    seed: u64,
) -> ArmModel {
    let errors = plant.arm_errors(arm);
    let mut m = model.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc0_e770);
    for b in &mut m.bodies {
        let dir: [f64; 3] = UnitSphere.sample(&mut rng);
        *b = RigidInertia {
            mass: b.mass * (1.0 + plant.link_mass_error),
            com: b.com + Vector3::from(dir) * plant.com_error,
            inertia: b.inertia * (1.0 + plant.link_mass_error),
        };
    }
    if let (Some(t), true) = (tool, plant.tool_mass_error != 0.0) {
        let extra = RigidInertia {
            mass: t.mass * plant.tool_mass_error,
            com: t.com,
            inertia: t.inertia * plant.tool_mass_error,
        };
        let last = m.bodies.len() - 1;
        m.bodies[last] = m.bodies[last].combined(&extra.transformed(&m.tip));
    }
    if let (Some(t), true) = (tool, errors.tool_com != [0.0; 3]) {
        // The tool as it is lumped now, swapped for the same at its true centre.
        let lumped = plant_tool(t, plant, &ArmErrorToml::default());
        let true_tool = plant_tool(t, plant, &errors);
        let last = m.bodies.len() - 1;
        m.bodies[last] = m.bodies[last]
            .removed(&lumped.transformed(&m.tip))
            .expect("the last body holds its tool")
            .combined(&true_tool.transformed(&m.tip));
    }
    m.base *= errors.base_error();
    m
}

/// The tool as the plant has it (its mass off by `tool_mass_error`, its centre of
/// mass by the arm's `tool_com`).
pub fn plant_tool(tool: &RigidInertia, plant: &PlantToml, errors: &ArmErrorToml) -> RigidInertia {
    RigidInertia {
        mass: tool.mass * (1.0 + plant.tool_mass_error),
        com: tool.com + errors.tool_com_error(),
        inertia: tool.inertia * (1.0 + plant.tool_mass_error),
    }
}

/// From the torque command to the torque the joints feel: saturation at the
/// effort limits, a first-order actuator lag, position-dependent ripple, and joint
/// friction (viscous + Coulomb + breakaway).
#[derive(Debug, Clone)]
pub struct Actuation {
    effort: Vec<f64>,
    lag_s: f64,
    ripple: f64,
    ripple_periods: f64,
    friction: JointFriction,
    /// The motor torque after the lag (what ripple then scales).
    pub motor: Vec<f64>,
    /// Friction of the last step, per joint (the torque that opposed the motion).
    pub friction_torque: Vec<f64>,
}

impl Actuation {
    /// The actuation of an arm with `effort` limits in `plant`.
    pub fn new(effort: Vec<f64>, plant: &PlantToml) -> Self {
        let n = effort.len();
        let friction = plant.joint_friction_model(n);
        Self {
            effort,
            lag_s: plant.actuator_lag,
            ripple: plant.torque_ripple,
            ripple_periods: plant.ripple_periods,
            friction,
            motor: vec![0.0; n],
            friction_torque: vec![0.0; n],
        }
    }

    /// The net joint torques over a step of `dt` s for the command `command` at joint
    /// positions `q` and velocities `qd`, into `out`.
    pub fn applied(&mut self, command: &[f64], q: &[f64], qd: &[f64], dt: f64, out: &mut [f64]) {
        let a = if self.lag_s > 0.0 {
            1.0 - (-dt / self.lag_s).exp()
        } else {
            1.0
        };
        for k in 0..out.len() {
            let c = command[k].clamp(-self.effort[k], self.effort[k]);
            self.motor[k] += (c - self.motor[k]) * a;
            let ripple = 1.0 + self.ripple * (self.ripple_periods * q[k]).sin();
            self.friction_torque[k] = self.friction.torque(k, qd[k]);
            out[k] = self.motor[k] * ripple - self.friction_torque[k];
        }
    }
}
