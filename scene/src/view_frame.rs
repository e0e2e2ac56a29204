//! One picture of the cell: everything the viewer and the record show at an instant,
//! built from the coordinator's status and (in simulation) the world's truth.

use coop_protocol::sim_io::WorldTruth;
use coop_protocol::{CoordinatorStatus, Pose};
use foxglove::messages::{FrameTransforms, JointState, JointStates, SceneUpdate};
use nalgebra::{Isometry3, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::convert::{isometry, timestamp};
use crate::entities::{SceneInputs, scene_update};
use crate::frames::{FrameInputs, frame_transforms};
use crate::geometry::{ArmGeometry, CellGeometry};
use crate::trails::Trail;

/// `/errors`: the errors `report.png` plots, for Foxglove's plot panels (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ViewErrors {
    /// Task time, s.
    pub task_time: f64,
    /// p_ad − p_a (the controlled error, eq. 35), mm.
    pub position_error_mm: [f64; 3],
    /// e_O (eq. 35), mrad.
    pub orientation_error_mrad: [f64; 3],
    /// p_ad − p_object with the true object (simulation only), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_error_mm: Option<[f64; 3]>,
    /// ᵃh_r per pair, object frame (force N, moment N·m).
    pub internal: Vec<[f64; 6]>,
    /// ᵃh_rd per pair.
    pub internal_desired: Vec<[f64; 6]>,
    /// max_k |τ_k| / limit_k per arm, from the commanded torques as `report.png` has it
    /// (simulation only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_ratio: Option<Vec<f64>>,
}

/// Everything shown at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFrame {
    /// `/tf`.
    pub transforms: FrameTransforms,
    /// `/scene`.
    pub scene: SceneUpdate,
    /// `/joints/<i>`, per arm (`None`: not heard from).
    pub joints: Vec<Option<JointStates>>,
    /// `/errors`.
    pub errors: ViewErrors,
}

/// Builds frames, keeping the paths between them.
#[derive(Debug, Clone)]
pub struct Scene {
    cell: CellGeometry,
    reference_path: Trail,
    travelled_path: Trail,
}

/// Spacing of a path's points, m.
const PATH_SPACING: f64 = 0.002;
/// Points kept per path before it is thinned.
const PATH_CAPACITY: usize = 4000;

impl Scene {
    /// A scene of `cell` with empty paths.
    pub fn new(cell: CellGeometry) -> Self {
        Self {
            cell,
            reference_path: Trail::new(PATH_SPACING, PATH_CAPACITY),
            travelled_path: Trail::new(PATH_SPACING, PATH_CAPACITY),
        }
    }

    /// The cell drawn.
    pub fn cell(&self) -> &CellGeometry {
        &self.cell
    }

    /// The picture at `stamp_ns` (the clock the messages are stamped with) from the
    /// status and, in simulation, the truth. An arm the status has no state of is
    /// drawn from the truth's joint positions when there is a truth, else left out.
    pub fn frame(
        &mut self,
        stamp_ns: u64,
        status: &CoordinatorStatus,
        truth: Option<&WorldTruth>,
    ) -> ViewFrame {
        let k = self.cell.arms.len();
        let q = arm_positions(k, status, truth);
        let estimated = finite_pose(&status.absolute_pose);
        let reference = finite_pose(&status.reference_pose);
        let true_pose = truth.map(|t| finite_pose(&t.object_pose));
        if let Some(r) = &reference {
            self.reference_path.push(r.translation.vector);
        }
        if let Some(p) = true_pose.flatten().or(estimated) {
            self.travelled_path.push(p.translation.vector);
        }
        let estimated = estimated.unwrap_or_else(Isometry3::identity);
        let reference = reference.unwrap_or_else(Isometry3::identity);
        let true_pose = true_pose.flatten();
        let transforms = frame_transforms(
            stamp_ns,
            &self.cell,
            &FrameInputs {
                q: q.clone(),
                estimated,
                reference,
                truth: true_pose,
            },
        );
        let grasp_forces = grasp_forces(&self.cell, status, &q);
        let internal = internal_pairs(status);
        let scene = scene_update(
            stamp_ns,
            &self.cell,
            &SceneInputs {
                estimated,
                reference,
                truth: true_pose,
                grasp_forces,
                internal,
                reference_path: self.reference_path.points(),
                travelled_path: self.travelled_path.points(),
                text: status_text(&self.cell, status),
                clearance: closest_pair(status),
            },
        );
        let joints = joint_states(&self.cell, &q, truth, stamp_ns);
        let e = &status.e_a;
        let object_error_mm = true_pose.map(|t| {
            let d = reference.translation.vector - t.translation.vector;
            [d.x * 1e3, d.y * 1e3, d.z * 1e3]
        });
        let torque_ratio = truth.map(|t| {
            self.cell
                .arms
                .iter()
                .zip(&t.arms)
                .map(|(arm, a)| {
                    arm_dynamics::torque_ratio(&a.tau_command, &arm.model.effort_limits())
                })
                .collect()
        });
        ViewFrame {
            transforms,
            scene,
            joints,
            errors: ViewErrors {
                task_time: status.task_time,
                position_error_mm: [e[0] * 1e3, e[1] * 1e3, e[2] * 1e3],
                orientation_error_mrad: [e[3] * 1e3, e[4] * 1e3, e[5] * 1e3],
                object_error_mm,
                internal: status.h_r_object.clone(),
                internal_desired: status.h_r_desired.clone(),
                torque_ratio,
            },
        }
    }
}

/// Each arm's joint positions: the status's, else the truth's; none that is not
/// finite.
fn arm_positions<'a>(
    k: usize,
    status: &'a CoordinatorStatus,
    truth: Option<&'a WorldTruth>,
) -> Vec<Option<&'a [f64]>> {
    (0..k)
        .map(|i| {
            let from_status = status
                .arms
                .get(i)
                .and_then(|a| a.as_ref())
                .map(|a| a.q.as_slice());
            let from_truth = truth.and_then(|t| t.arms.get(i)).map(|a| a.q.as_slice());
            from_status
                .or(from_truth)
                .filter(|q| q.iter().all(|x| x.is_finite()))
        })
        .collect()
}

/// Each arm's grasp force at its tool (where the arm's state and its wrench are known
/// and finite).
fn grasp_forces(
    cell: &CellGeometry,
    status: &CoordinatorStatus,
    q: &[Option<&[f64]>],
) -> Vec<Option<(Vector3<f64>, Vector3<f64>)>> {
    per_arm(cell, q, |i, arm, q| {
        let w = status.arms.get(i)?.as_ref()?.wrench;
        let force = Vector3::new(w[0], w[1], w[2]);
        (q.len() >= arm.model.dof() && force.iter().all(|x| x.is_finite()))
            .then(|| (arm.model.forward_kinematics(q).translation.vector, force))
    })
}

/// `f` of each arm whose joint positions are known (None for the others).
fn per_arm<T>(
    cell: &CellGeometry,
    q: &[Option<&[f64]>],
    f: impl Fn(usize, &ArmGeometry, &[f64]) -> Option<T>,
) -> Vec<Option<T>> {
    cell.arms
        .iter()
        .zip(q)
        .enumerate()
        .map(|(i, (arm, q))| f(i, arm, (*q)?))
        .collect()
}

/// Per pair, the internal force and its desired value (finite ones).
fn internal_pairs(status: &CoordinatorStatus) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    status
        .h_r_object
        .iter()
        .zip(&status.h_r_desired)
        .map(|(m, d)| {
            (
                Vector3::new(m[0], m[1], m[2]),
                Vector3::new(d[0], d[1], d[2]),
            )
        })
        .filter(|(m, d)| m.iter().chain(d.iter()).all(|x| x.is_finite()))
        .collect()
}

/// Each arm's joint states at `stamp_ns` (positions; the truth's applied torques
/// as efforts in simulation).
fn joint_states(
    cell: &CellGeometry,
    q: &[Option<&[f64]>],
    truth: Option<&WorldTruth>,
    stamp_ns: u64,
) -> Vec<Option<JointStates>> {
    per_arm(cell, q, |i, arm, q| {
        let effort = truth.and_then(|t| t.arms.get(i)).map(|a| &a.tau_applied);
        Some(JointStates {
            timestamp: Some(timestamp(stamp_ns)),
            joints: arm
                .model
                .joints
                .iter()
                .zip(q)
                .enumerate()
                .map(|(j, (joint, &qj))| JointState {
                    name: joint.name.clone(),
                    position: Some(qj),
                    effort: effort.and_then(|e| e.get(j)).copied(),
                    ..Default::default()
                })
                .collect(),
        })
    })
}

fn finite_pose(p: &Pose) -> Option<Isometry3<f64>> {
    let finite = p
        .position
        .iter()
        .chain(&p.orientation)
        .all(|x| x.is_finite());
    let norm = p.orientation.iter().map(|x| x * x).sum::<f64>();
    (finite && norm > 1e-12).then(|| isometry(p))
}

/// The status's closest checked pair of all classes: its points and its label.
fn closest_pair(status: &CoordinatorStatus) -> Option<([Vector3<f64>; 2], String)> {
    let c = status.clearance.as_ref()?;
    let p = c
        .pairs
        .iter()
        .filter(|p| p.distance.is_finite() && p.points.iter().flatten().all(|x| x.is_finite()))
        .min_by(|x, y| x.distance.total_cmp(&y.distance))?;
    let label = format!(
        "{} — {}: {}{:.1} mm",
        p.a,
        p.b,
        if p.exact { "" } else { "≥ " },
        p.distance * 1e3
    );
    Some(([p.points[0].into(), p.points[1].into()], label))
}

/// The cell's mode, task and links in a few lines.
pub fn status_text(cell: &CellGeometry, s: &CoordinatorStatus) -> String {
    let mut out = format!("{}: {} · {}", cell.cell, s.mode.name(), s.phase.name());
    if let Some(t) = &s.task {
        out += &format!(
            "\ntask {} {}: {:.0} %, {:.1} s left{}",
            t.id,
            t.phase.name(),
            t.fraction * 100.0,
            t.time_left,
            if t.queued > 0 {
                format!(", {} queued", t.queued)
            } else {
                String::new()
            }
        );
    }
    if let Some(reason) = &s.trip {
        out += &format!("\ntripped: {reason}");
    }
    if let Some((_, label)) = closest_pair(s) {
        let speed = s.clearance.as_ref().map_or(1.0, |c| c.speed);
        out += &format!("\nclosest: {label}, speed {:.0} %", speed * 100.0);
    }
    if let Some(g) = &s.gains {
        let low = g
            .absolute
            .iter()
            .chain(&g.internal)
            .copied()
            .fold(f64::INFINITY, f64::min);
        out += &format!(
            "\ngains scheduled: lowest σ {low:.2} for {:.1} ms",
            g.loop_delay_s * 1e3
        );
    }
    for (i, arm) in cell.arms.iter().enumerate() {
        let mode = s
            .arms
            .get(i)
            .and_then(|a| a.as_ref())
            .map_or("not heard from", |a| a.mode.name());
        out += &format!("\n{}: {mode}", arm.name);
        if let Some(l) = s.links.get(i) {
            if !l.alive {
                out += ", gone";
            }
            if l.age_ns != u64::MAX {
                out += &format!(", age {:.1} ms", l.age_ns as f64 * 1e-6);
            }
            if l.rtt_ns >= 0.0 {
                out += &format!(", rtt {:.2} ms", l.rtt_ns * 1e-6);
            }
        }
    }
    out
}
