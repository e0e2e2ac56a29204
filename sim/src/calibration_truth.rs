//! A calibration's estimates judged against the world's truth (`metrics.json`'s
//! `calibration`, in `sim run` and in `sim launch` alike): what the coordinator
//! reported in a task's `TaskEnded` against what the world has — the wrist
//! sensor's true zero (bias plus its drift now) and the tool it truly carries, each
//! arm's true base relative to arm 0's, the object's true mass, centre and inertia
//! in the frame the controller holds it in.

use coop_protocol::calibration::CalibrationReport;
use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use crate::world::World;

/// One arm's wrist calibration against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WristTruth {
    /// The arm.
    pub arm: u16,
    /// |b̂_f − b_f| of the sensor's force zero, N.
    pub bias_force_error_n: f64,
    /// |b̂_m − b_m| of its moment zero, N·m.
    pub bias_moment_error_nm: f64,
    /// |m̂ − m| / m of the tool the sensor carries.
    pub tool_mass_error_rel: f64,
    /// |ĉ − c| of its centre of mass, m.
    pub tool_com_error_m: f64,
}

/// One arm's base calibration against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaseTruth {
    /// The arm.
    pub arm: u16,
    /// Distance between the estimated and the true correction X, m.
    pub position_error_m: f64,
    /// Angle between them, rad.
    pub rotation_error_rad: f64,
}

/// The payload calibration against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PayloadTruth {
    /// |m̂ − m| / m.
    pub mass_error_rel: f64,
    /// |ĉ − c|, the centre of mass in the controller's object frame, m.
    pub com_error_m: f64,
    /// The largest |λ̂ − λ| / λ over the principal moments, sorted.
    pub inertia_error_rel: f64,
}

/// Every calibration of a run, the last of each kind per arm.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CalibrationMetrics {
    /// Per arm calibrated.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrist: Vec<WristTruth>,
    /// Per arm but arm 0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bases: Vec<BaseTruth>,
    /// The object's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadTruth>,
}

/// What a calibration is judged against: the controller's nominal bases, and what
/// the world truly has — its bases, the tools its sensors carry, the object's mass
/// and inertia (from the world the scenario builds: the plant's errors applied).
#[derive(Debug, Clone)]
pub struct CalibrationTruth {
    nominal_bases: Vec<Isometry3<f64>>,
    bases: Vec<Isometry3<f64>>,
    /// Per arm, the tool its sensor reads (mass, centre of mass; none: no tool,
    /// or a sensor that does not read it).
    tools: Vec<(f64, Vector3<f64>)>,
    object: (f64, Matrix3<f64>),
}

/// What the world has now that a calibration is judged against.
pub struct Now<'a> {
    /// Per arm, its wrist sensor's true zero (bias plus drift), sensor frame (empty:
    /// not known, and wrist calibrations are not judged).
    pub zeros: &'a [Vector6<f64>],
    /// The object's true pose (frame at its centre of mass).
    pub object: &'a Isometry3<f64>,
}

impl CalibrationTruth {
    /// For `scenario`, whose world (as it builds it) is `world`.
    pub fn of(scenario: &Scenario, world: &World) -> Self {
        let reads_tool = scenario.sensors.tool_weight;
        Self {
            nominal_bases: scenario.arms.iter().map(|a| a.model.base).collect(),
            bases: (0..world.arms.len())
                .map(|i| world.arm_dynamics(i).model().base)
                .collect(),
            tools: world
                .arms
                .iter()
                .map(|a| match (&a.tool, reads_tool) {
                    (Some(t), true) => (t.mass, t.com),
                    _ => (0.0, Vector3::zeros()),
                })
                .collect(),
            object: (world.object.mass, world.object.inertia),
        }
    }

    /// `report` judged against the world `now`; `held`: where the controller says
    /// it holds the object (its frame for the payload).
    pub fn judge(
        &self,
        report: &CalibrationReport,
        held: Option<&Isometry3<f64>>,
        now: &Now<'_>,
        into: &mut CalibrationMetrics,
    ) {
        match report {
            CalibrationReport::Wrist(arms) => {
                for r in arms {
                    let i = usize::from(r.arm);
                    let (Some(zero), Some(&(mass, com))) = (now.zeros.get(i), self.tools.get(i))
                    else {
                        continue;
                    };
                    let b = Vector6::from(r.bias) - zero;
                    let truth = WristTruth {
                        arm: r.arm,
                        bias_force_error_n: b.fixed_rows::<3>(0).norm(),
                        bias_moment_error_nm: b.fixed_rows::<3>(3).norm(),
                        tool_mass_error_rel: (r.tool_mass - mass).abs() / mass.max(1e-9),
                        tool_com_error_m: (Vector3::from(r.tool_com) - com).norm(),
                    };
                    into.wrist.retain(|w| w.arm != r.arm);
                    into.wrist.push(truth);
                }
            }
            CalibrationReport::Bases(arms) => {
                // C_i: a true tool is C_i · the nominal one; X = C_0⁻¹ C_i.
                let c = |i: usize| self.bases[i] * self.nominal_bases[i].inverse();
                for r in arms {
                    let i = usize::from(r.arm);
                    let x = c(0).inverse() * c(i);
                    let d = x.inverse() * r.correction.to_isometry();
                    into.bases.retain(|b| b.arm != r.arm);
                    into.bases.push(BaseTruth {
                        arm: r.arm,
                        position_error_m: d.translation.vector.norm(),
                        rotation_error_rad: d.rotation.angle(),
                    });
                }
            }
            CalibrationReport::Payload(p) => {
                let Some(held) = held else { return };
                let (mass, inertia) = self.object;
                let com = held.inverse() * nalgebra::Point3::from(now.object.translation.vector);
                let r = (held.rotation.inverse() * now.object.rotation).to_rotation_matrix();
                let truth = r.matrix() * inertia * r.matrix().transpose();
                let [xx, xy, xz, yy, yz, zz] = p.inertia;
                let est = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
                into.payload = Some(PayloadTruth {
                    mass_error_rel: (p.mass - mass).abs() / mass,
                    com_error_m: (Vector3::from(p.com) - com.coords).norm(),
                    inertia_error_rel: principal_error(&est, &truth),
                });
            }
        }
    }
}

/// The largest relative error of `est`'s principal moments against `truth`'s, each
/// sorted ascending.
fn principal_error(est: &Matrix3<f64>, truth: &Matrix3<f64>) -> f64 {
    let sorted = |m: &Matrix3<f64>| {
        let mut v: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v
    };
    sorted(est)
        .iter()
        .zip(sorted(truth))
        .map(|(e, t)| (e - t).abs() / t.abs().max(1e-12))
        .fold(0.0, f64::max)
}
