//! What a calibration gathers while the runner takes it through its stops, and the
//! estimate it makes of them at the end (`docs/calibration.md`). Plain data in,
//! a [`CalibrationReport`] out; the estimators are `coop_calibration`'s.
//! - `wrist`: at each stop's window of rest, per calibrated arm, the mean raw wrist
//!   reading (the state's `wrist`: before the agent takes off the tool's weight) and
//!   the mean gravity in the sensor frame (the arm's tool attitude in its state).
//! - `bases`: at each stop's window, every arm's mean grasp frame: its tool pose
//!   moved by the grasp's modelled deflection under the wrench it feels (the
//!   chain is rigid between the grasp frames, not between the tools: a 1 N·m
//!   moment turns a 1e3 N·m/rad grasp by a milliradian, which would become a
//!   millimetre of base 0.65 m away).
//! - `payload`: every step of the excitation, the object's pose and velocity (the
//!   cooperative state) and the arms' summed wrench on it — from the raw readings
//!   corrected by this cell's wrist calibration when it has one, else as the agents
//!   correct them. Its acceleration is the measured velocity's central difference
//!   over ±[`SMOOTH_S`], and the wrench is averaged over the same window: one
//!   zero-lag filter on both sides of Newton–Euler.

use coop_calibration::{
    CarriedSample, HeldPose, StaticSample, estimate_bases, estimate_payload, estimate_wrist,
};
use coop_protocol::Pose;
use coop_protocol::calibration::{
    BaseReport, CalibrationReport, PayloadReport, Procedure, WristReport,
};
use coop_protocol::task::{Phase, Refusal};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::cooperative_state::deflected;

/// One arm's wrist as a calibration found it: what corrects its raw readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristCorrection {
    /// The sensor's bias (tip frame).
    pub bias: Vector6<f64>,
    /// The tool's mass, kg.
    pub mass: f64,
    /// The tool's centre of mass, tip frame, m.
    pub com: Vector3<f64>,
}

impl WristCorrection {
    /// From a report.
    pub fn of(r: &WristReport) -> Self {
        Self {
            bias: Vector6::from(r.bias),
            mass: r.tool_mass,
            com: Vector3::from(r.tool_com),
        }
    }

    /// The wrench the object exerts on the tool, world frame, from a raw reading
    /// `raw` (tip frame) with the tool at attitude `r` under `gravity`: the bias
    /// and the tool's weight taken off.
    pub fn contact(
        &self,
        raw: &Vector6<f64>,
        r: &UnitQuaternion<f64>,
        gravity: &Vector3<f64>,
    ) -> Vector6<f64> {
        let weight = r.inverse() * (gravity * self.mass);
        let f = raw.fixed_rows::<3>(0) - self.bias.fixed_rows::<3>(0) - weight;
        let m = raw.fixed_rows::<3>(3) - self.bias.fixed_rows::<3>(3) - self.com.cross(&weight);
        let (f, m) = (r * f, r * m);
        Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
    }
}

/// The half-width of the payload's zero-lag filter, s: the velocity's difference
/// over it is the acceleration's mean over it, and the wrench is averaged over it
/// alike. ±50 ms averages out the tools' vibration on their grasps (near 30 Hz in
/// two-arm-uncalibrated) and passes the excitation's 1 Hz at 98 %, on both sides
/// of the equation.
pub const SMOOTH_S: f64 = 0.05;

/// Every how many steps a filtered payload sample is taken (they overlap anyway).
const PAYLOAD_STRIDE: usize = 5;

/// One step of the payload's excitation, unfiltered.
#[derive(Debug, Clone, Copy)]
struct Moving {
    t: f64,
    pose: Isometry3<f64>,
    velocity: Vector6<f64>,
    wrench: Vector6<f64>,
}

/// The excitation's steps filtered into Newton–Euler samples (module docs).
fn filtered(moving: &[Moving]) -> Vec<CarriedSample> {
    let mut out = Vec::new();
    let (mut lo, mut hi) = (0, 0);
    for (k, m) in moving.iter().enumerate().step_by(PAYLOAD_STRIDE) {
        while moving[lo].t < m.t - SMOOTH_S {
            lo += 1;
        }
        while hi + 1 < moving.len() && moving[hi + 1].t <= m.t + SMOOTH_S {
            hi += 1;
        }
        let (a, b) = (&moving[lo], &moving[hi]);
        // Only whole windows (not the excitation's first and last instants).
        if k < lo || hi <= k || m.t - a.t < 0.9 * SMOOTH_S || b.t - m.t < 0.9 * SMOOTH_S {
            continue;
        }
        let acceleration = (b.velocity - a.velocity) / (b.t - a.t);
        let wrench = moving[lo..=hi]
            .iter()
            .map(|x| x.wrench)
            .sum::<Vector6<f64>>()
            / (hi - lo + 1) as f64;
        out.push(CarriedSample {
            pose: m.pose,
            angular_velocity: m.velocity.fixed_rows::<3>(3).into_owned(),
            angular_acceleration: acceleration.fixed_rows::<3>(3).into_owned(),
            acceleration: acceleration.fixed_rows::<3>(0).into_owned(),
            wrench,
        });
    }
    out
}

/// Sums over a window of rest.
#[derive(Debug, Clone, Default)]
struct Mean {
    wrench: Vector6<f64>,
    gravity: Vector3<f64>,
    position: Vector3<f64>,
    rotation: Vector4<f64>,
    n: f64,
}

impl Mean {
    fn pose(&self) -> Isometry3<f64> {
        let q = self.rotation / self.n;
        Isometry3::from_parts(
            Translation3::from(self.position / self.n),
            UnitQuaternion::from_quaternion(Quaternion::from(q)),
        )
    }

    fn add_pose(&mut self, p: &Isometry3<f64>) {
        self.position += p.translation.vector;
        let q = p.rotation.coords;
        // One hemisphere: q and −q are one attitude.
        let sign = if self.n > 0.0 && self.rotation.dot(&q) < 0.0 {
            -1.0
        } else {
            1.0
        };
        self.rotation += q * sign;
        self.n += 1.0;
    }
}

/// A calibration's gathering, from its start to its estimate.
#[derive(Debug, Clone)]
pub struct Survey {
    procedure: Procedure,
    /// The wrist calibration's arms.
    arms: Vec<usize>,
    /// Stage time windows in which the cell is at rest at each stop, s (payload:
    /// one, over the whole excitation).
    windows: Vec<(f64, f64)>,
    /// Per window, per arm (wrist: per calibrated arm).
    means: Vec<Vec<Mean>>,
    moving: Vec<Moving>,
    gravity: Vector3<f64>,
}

/// What one step gives a survey.
pub struct Step<'a> {
    /// Stage time, s.
    pub t: f64,
    /// Every arm's input.
    pub inputs: &'a [ArmInput],
    /// Every arm's raw wrist reading, tip frame (None: its agent sends none).
    pub raw: &'a [Option<Vector6<f64>>],
    /// The object's estimated pose and velocity [ṗ; ω] (world).
    pub object: (Isometry3<f64>, Vector6<f64>),
    /// Per arm, this cell's wrist calibration (None: the agent's correction).
    pub wrists: &'a [Option<WristCorrection>],
    /// Per arm, the grasp's modelled compliance (None: rigid).
    pub compliance: Option<&'a [Vector6<f64>]>,
}

impl Step<'_> {
    /// Arm `i`'s contact wrench (world, about its tool): its raw reading corrected
    /// by this cell's wrist calibration, else as its agent corrected it.
    fn contact(&self, i: usize, gravity: &Vector3<f64>) -> Vector6<f64> {
        let input = &self.inputs[i];
        match (self.wrists[i], self.raw[i]) {
            (Some(c), Some(raw)) => c.contact(&raw, &input.pose.rotation, gravity),
            _ => input.wrench,
        }
    }
}

impl Survey {
    /// A survey of `procedure` (wrist: of `arms`), at rest in `windows`.
    pub fn new(
        procedure: Procedure,
        arms: Vec<usize>,
        windows: Vec<(f64, f64)>,
        k: usize,
        gravity: Vector3<f64>,
    ) -> Self {
        let per = if procedure == Procedure::Wrist {
            arms.len()
        } else {
            k
        };
        Self {
            procedure,
            arms,
            means: vec![vec![Mean::default(); per]; windows.len()],
            windows,
            moving: Vec::new(),
            gravity,
        }
    }

    /// The procedure.
    pub fn procedure(&self) -> Procedure {
        self.procedure
    }

    /// The cell held at stage time `t` (a static procedure's): what the window `t`
    /// falls in gathered is void — the arms may have moved in the hold — so that
    /// pose counts only with what it gathers after; a window left empty is dropped
    /// from the estimate. Whether a window was voided.
    pub fn void_at(&mut self, t: f64) -> bool {
        let Some(w) = self.windows.iter().position(|(a, b)| t >= *a && t < *b) else {
            return false;
        };
        self.means[w].iter_mut().for_each(|m| *m = Mean::default());
        true
    }

    /// Takes what `step` gives, if it falls in a window.
    pub fn gather(&mut self, step: &Step<'_>) {
        let Some(w) = self
            .windows
            .iter()
            .position(|(a, b)| step.t >= *a && step.t < *b)
        else {
            return;
        };
        match self.procedure {
            Procedure::Wrist => {
                for (m, &i) in self.means[w].iter_mut().zip(&self.arms) {
                    let Some(raw) = step.raw[i] else { continue };
                    m.wrench += raw;
                    m.gravity += step.inputs[i].pose.rotation.inverse() * self.gravity;
                    m.n += 1.0;
                }
            }
            Procedure::Bases => {
                for (i, (m, input)) in self.means[w].iter_mut().zip(step.inputs).enumerate() {
                    let frame = match step.compliance {
                        Some(c) => deflected(&input.pose, &step.contact(i, &self.gravity), &c[i]),
                        None => input.pose,
                    };
                    m.add_pose(&frame);
                }
            }
            Procedure::Payload => {
                let (pose, v) = step.object;
                let o = pose.translation.vector;
                let mut total = Vector6::zeros();
                for (i, input) in step.inputs.iter().enumerate() {
                    let h = step.contact(i, &self.gravity);
                    // The arm's wrench on the object is −h, moved from the tool to
                    // the object's frame origin.
                    let f = -h.fixed_rows::<3>(0);
                    let m = -h.fixed_rows::<3>(3) + (input.pose.translation.vector - o).cross(&f);
                    total += Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
                }
                self.moving.push(Moving {
                    t: step.t,
                    pose,
                    velocity: v,
                    wrench: total,
                });
            }
        }
    }

    /// The estimate of what was gathered, or why there is none.
    pub fn finish(&self) -> Result<CalibrationReport, Refusal> {
        let refused = |arm: Option<usize>, e: String| Refusal {
            phase: Some(Phase::Calibrate),
            arm: arm.map(|i| i as u16),
            ..Refusal::new("calibration_refused", e)
        };
        match self.procedure {
            Procedure::Wrist => {
                let mut reports = Vec::new();
                for (a, &i) in self.arms.iter().enumerate() {
                    let samples: Vec<StaticSample> = self
                        .means
                        .iter()
                        .filter(|w| w[a].n > 0.0)
                        .map(|w| StaticSample {
                            gravity: w[a].gravity / w[a].n,
                            wrench: w[a].wrench / w[a].n,
                        })
                        .collect();
                    let e = estimate_wrist(&samples)
                        .map_err(|e| refused(Some(i), format!("arm {i}'s wrist: {e}")))?;
                    reports.push(WristReport {
                        arm: i as u16,
                        bias: e.bias.into(),
                        tool_mass: e.mass,
                        tool_com: e.com.into(),
                        std: [e.std.bias_force, e.std.bias_moment, e.std.mass, e.std.com],
                        residual: [e.residual.0, e.residual.1],
                        poses: samples.len() as u32,
                        condition: e.condition,
                    });
                }
                Ok(CalibrationReport::Wrist(reports))
            }
            Procedure::Bases => {
                let k = self.means.first().map_or(0, Vec::len);
                let mut reports = Vec::new();
                for i in 1..k {
                    let poses: Vec<HeldPose> = self
                        .means
                        .iter()
                        .filter(|w| w[0].n > 0.0 && w[i].n > 0.0)
                        .map(|w| HeldPose {
                            reference: w[0].pose(),
                            other: w[i].pose(),
                        })
                        .collect();
                    let e = estimate_bases(&poses)
                        .map_err(|e| refused(Some(i), format!("arm {i}'s base: {e}")))?;
                    reports.push(BaseReport {
                        arm: i as u16,
                        correction: Pose::from_isometry(&e.base),
                        std: [e.std.0, e.std.1],
                        residual: [e.residual.0, e.residual.1],
                        poses: poses.len() as u32,
                    });
                }
                Ok(CalibrationReport::Bases(reports))
            }
            Procedure::Payload => {
                let samples = filtered(&self.moving);
                let e = estimate_payload(&samples, &self.gravity)
                    .map_err(|e| refused(None, format!("the payload: {e}")))?;
                let i = e.inertia;
                Ok(CalibrationReport::Payload(PayloadReport {
                    mass: e.mass,
                    com: e.com.into(),
                    inertia: [
                        i[(0, 0)],
                        i[(0, 1)],
                        i[(0, 2)],
                        i[(1, 1)],
                        i[(1, 2)],
                        i[(2, 2)],
                    ],
                    residual: [e.residual.0, e.residual.1],
                    samples: samples.len() as u32,
                    motion_s: self.windows.iter().map(|(a, b)| b - a).sum(),
                    condition: e.condition,
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The correction takes the bias and the tool's weight off a raw reading: a
    /// tool of 1 kg at 5 cm along tip z, the tip turned a quarter about x, reads its
    /// weight along tip y; corrected, nothing is left.
    #[test]
    fn a_correction_leaves_nothing_of_a_tool_alone() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let c = WristCorrection {
            bias: Vector6::new(1.0, -2.0, 0.5, 0.01, 0.02, -0.03),
            mass: 1.0,
            com: Vector3::new(0.0, 0.0, 0.05),
        };
        let weight = r.inverse() * g;
        assert!(
            (weight.y - -9.81).abs() < 1e-9,
            "gravity along tip −y: {weight}"
        );
        let m = c.com.cross(&weight);
        let raw = c.bias + Vector6::new(weight.x, weight.y, weight.z, m.x, m.y, m.z);
        assert!(c.contact(&raw, &r, &g).norm() < 1e-12);
        // A push of 10 N along world x on the tool reads in the world as 10 N.
        let push = r.inverse() * Vector3::new(10.0, 0.0, 0.0);
        let raw = raw + Vector6::new(push.x, push.y, push.z, 0.0, 0.0, 0.0);
        let h = c.contact(&raw, &r, &g);
        assert!(
            (h - Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0)).norm() < 1e-12,
            "{h}"
        );
    }
}
