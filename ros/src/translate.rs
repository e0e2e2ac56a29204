//! The cell as ROS 2 messages, from what the coordinator's status and the world's
//! truth say (no I/O): joint states, the frame tree, the wrenches, the diagnostics;
//! and a ROS goal pose as a task for the cell.

use coop_protocol::sim_io::WorldTruth;
use coop_protocol::task::TaskRequest;
use coop_protocol::{AgentMode, CellMode, CoordinatorStatus, PROTOCOL_VERSION};
use coop_scene::CellGeometry;
use coop_scene::frames::{FrameInputs, OBJECT_ESTIMATED, WORLD, frame_transforms, tool_frame};
use nalgebra::{Isometry3, Quaternion as NaQuaternion, Translation3, UnitQuaternion, Vector3};

use crate::description::joint_name;
use crate::msgs::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, PoseStamped, Quaternion,
    TfMessage, Time, Transform, TransformStamped, Vector3 as RosVector3, Wrench, WrenchStamped,
};

/// The frame an arm's measured wrench is given in: at its tool, with the world's axes
/// (the wrench is measured in world axes about the tool point).
pub fn wrench_frame(arm: &str) -> String {
    format!("{arm}/wrench")
}

fn header(stamp_ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_ns(stamp_ns),
        frame_id: frame.into(),
    }
}

fn ros_vector(v: &Vector3<f64>) -> RosVector3 {
    RosVector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn ros_transform(t: &Isometry3<f64>) -> Transform {
    let q = t.rotation.quaternion();
    Transform {
        translation: ros_vector(&t.translation.vector),
        rotation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

fn wrench(w: &[f64; 6]) -> Wrench {
    Wrench {
        force: RosVector3 {
            x: w[0],
            y: w[1],
            z: w[2],
        },
        torque: RosVector3 {
            x: w[3],
            y: w[4],
            z: w[5],
        },
    }
}

fn pose(p: &coop_protocol::Pose) -> Isometry3<f64> {
    let [w, x, y, z] = p.orientation;
    Isometry3::from_parts(
        Translation3::from(Vector3::from(p.position)),
        UnitQuaternion::from_quaternion(NaQuaternion::new(w, x, y, z)),
    )
}

/// Everything published at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct RosFrame {
    /// Per arm, its joint states (`None`: not heard from).
    pub joints: Vec<Option<JointState>>,
    /// `/tf`.
    pub tf: TfMessage,
    /// Per arm, its measured wrench (`None`: not heard from).
    pub wrenches: Vec<Option<WrenchStamped>>,
    /// Per pair, the internal wrench ᵃh_r and the desired one, object frame.
    pub internal: Vec<(WrenchStamped, WrenchStamped)>,
    /// `/diagnostics`.
    pub diagnostics: DiagnosticArray,
}

/// The messages of `status` (and `truth`, in simulation) at `stamp_ns`.
pub fn frame(
    cell: &CellGeometry,
    status: &CoordinatorStatus,
    truth: Option<&WorldTruth>,
    stamp_ns: u64,
) -> RosFrame {
    let arm = |i: usize| status.arms.get(i).and_then(|a| a.as_ref());
    let inputs = FrameInputs {
        q: (0..cell.arms.len())
            .map(|i| arm(i).map(|a| a.q.as_slice()))
            .collect(),
        estimated: pose(&status.absolute_pose),
        reference: pose(&status.reference_pose),
        truth: truth.map(|t| pose(&t.object_pose)),
    };
    let fx = frame_transforms(stamp_ns, cell, &inputs);
    let mut transforms: Vec<TransformStamped> = fx
        .transforms
        .iter()
        .map(|t| transform_stamped(t, stamp_ns))
        .collect();
    let mut joints = Vec::new();
    let mut wrenches = Vec::new();
    for (i, g) in cell.arms.iter().enumerate() {
        let Some(a) = arm(i) else {
            joints.push(None);
            wrenches.push(None);
            continue;
        };
        joints.push(Some(JointState {
            header: header(stamp_ns, ""),
            name: g
                .model
                .joints
                .iter()
                .map(|j| joint_name(&g.name, &j.name))
                .collect(),
            position: a.q.clone(),
            velocity: vec![],
            effort: vec![],
        }));
        // The tool's place in the world, from the chain just published.
        let tool = world_pose(&transforms, &tool_frame(&g.name));
        if let Some(tool) = tool {
            transforms.push(TransformStamped {
                header: header(stamp_ns, WORLD),
                child_frame_id: wrench_frame(&g.name),
                transform: ros_transform(&Isometry3::from_parts(
                    tool.translation,
                    UnitQuaternion::identity(),
                )),
            });
        }
        wrenches.push(Some(WrenchStamped {
            header: header(stamp_ns, &wrench_frame(&g.name)),
            wrench: wrench(&a.wrench),
        }));
    }
    let internal = internal_wrenches(status, stamp_ns);
    RosFrame {
        joints,
        tf: TfMessage { transforms },
        wrenches,
        internal,
        diagnostics: diagnostics(cell, status, stamp_ns),
    }
}

/// A Foxglove frame transform as a ROS one, stamped `stamp_ns`.
fn transform_stamped(t: &foxglove::messages::FrameTransform, stamp_ns: u64) -> TransformStamped {
    let tr = t.translation.unwrap_or_default();
    let r = t.rotation.unwrap_or_default();
    TransformStamped {
        header: header(stamp_ns, &t.parent_frame_id),
        child_frame_id: t.child_frame_id.clone(),
        transform: Transform {
            translation: RosVector3 {
                x: tr.x,
                y: tr.y,
                z: tr.z,
            },
            rotation: Quaternion {
                x: r.x,
                y: r.y,
                z: r.z,
                w: r.w,
            },
        },
    }
}

/// Per pair, the internal wrench and its desired value, in the estimated object's
/// frame.
fn internal_wrenches(
    status: &CoordinatorStatus,
    stamp_ns: u64,
) -> Vec<(WrenchStamped, WrenchStamped)> {
    status
        .h_r_object
        .iter()
        .zip(&status.h_r_desired)
        .map(|(h, d)| {
            (
                WrenchStamped {
                    header: header(stamp_ns, OBJECT_ESTIMATED),
                    wrench: wrench(h),
                },
                WrenchStamped {
                    header: header(stamp_ns, OBJECT_ESTIMATED),
                    wrench: wrench(d),
                },
            )
        })
        .collect()
}

/// The pose of `frame` in the world, composed along `transforms` (parent → child).
pub fn world_pose(transforms: &[TransformStamped], frame: &str) -> Option<Isometry3<f64>> {
    let mut pose = Isometry3::identity();
    let mut at = frame.to_string();
    for _ in 0..=transforms.len() {
        if at == WORLD {
            return Some(pose);
        }
        let t = transforms.iter().find(|t| t.child_frame_id == at)?;
        let tr = &t.transform;
        let local = Isometry3::from_parts(
            Translation3::new(tr.translation.x, tr.translation.y, tr.translation.z),
            UnitQuaternion::from_quaternion(NaQuaternion::new(
                tr.rotation.w,
                tr.rotation.x,
                tr.rotation.y,
                tr.rotation.z,
            )),
        );
        pose = local * pose;
        at = t.header.frame_id.clone();
    }
    None
}

fn cell_level(mode: CellMode) -> u8 {
    match mode {
        CellMode::Running => DiagnosticStatus::OK,
        CellMode::Starting | CellMode::Holding => DiagnosticStatus::WARN,
        CellMode::Tripped => DiagnosticStatus::ERROR,
    }
}

/// `/diagnostics`: the cell (mode, phase, task, trip) and each arm's link and agent.
pub fn diagnostics(cell: &CellGeometry, s: &CoordinatorStatus, stamp_ns: u64) -> DiagnosticArray {
    let kv = |k: &str, v: String| KeyValue {
        key: k.into(),
        value: v,
    };
    let mut cell_values = vec![
        kv("mode", s.mode.name().into()),
        kv("phase", format!("{:?}", s.phase).to_lowercase()),
        kv("task_time_s", format!("{:.3}", s.task_time)),
        kv("holds", s.holds.to_string()),
    ];
    if let Some(t) = &s.task {
        cell_values.push(kv("task", format!("{t:?}")));
    }
    let mut status = vec![DiagnosticStatus {
        level: if s.trip.is_some() {
            DiagnosticStatus::ERROR
        } else {
            cell_level(s.mode)
        },
        name: format!("coop/{}", cell.cell),
        message: s.trip.clone().unwrap_or_else(|| s.mode.name().to_string()),
        hardware_id: cell.cell.clone(),
        values: cell_values,
    }];
    for (i, g) in cell.arms.iter().enumerate() {
        let link = s.links.get(i);
        let agent = s.arms.get(i).and_then(|a| a.as_ref()).map(|a| a.mode);
        let alive = link.is_some_and(|l| l.alive);
        let level = match (alive, agent) {
            (false, _) => DiagnosticStatus::ERROR,
            (true, Some(AgentMode::Following)) => DiagnosticStatus::OK,
            (true, _) => DiagnosticStatus::WARN,
        };
        let mut values = vec![kv("alive", alive.to_string())];
        if let Some(l) = link {
            values.push(kv("state_age_ms", format!("{:.3}", l.age_ns as f64 / 1e6)));
            values.push(kv("rtt_us", format!("{:.0}", l.rtt_ns / 1e3)));
        }
        if let Some(m) = agent {
            values.push(kv("agent_mode", m.name().into()));
        }
        status.push(DiagnosticStatus {
            level,
            name: format!("coop/{}/{}", cell.cell, g.name),
            message: agent.map_or("not heard from", |m| m.name()).into(),
            hardware_id: g.name.clone(),
            values,
        });
    }
    DiagnosticArray {
        header: header(stamp_ns, ""),
        status,
    }
}

/// Why a goal was not turned into a task.
#[derive(Debug, PartialEq)]
pub enum GoalError {
    /// The goal is in a frame other than the world.
    Frame(String),
    /// A coordinate or the quaternion is not finite, or the quaternion is null.
    NotFinite,
}

impl std::fmt::Display for GoalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GoalError::Frame(fr) => write!(
                f,
                "goal in frame {fr:?}: only \"{WORLD}\" (or empty) is accepted"
            ),
            GoalError::NotFinite => write!(f, "goal pose is not finite or its quaternion is 0"),
        }
    }
}

/// A goal pose as a carry to that pose: pick where the object is, carry, place.
pub fn goal_task(goal: &PoseStamped) -> Result<TaskRequest, GoalError> {
    let f = goal.header.frame_id.as_str();
    if !(f.is_empty() || f == WORLD) {
        return Err(GoalError::Frame(f.into()));
    }
    let p = goal.pose.position;
    let o = goal.pose.orientation;
    let n = (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt();
    if ![p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|v| v.is_finite())
        || n < 1e-9
    {
        return Err(GoalError::NotFinite);
    }
    let target = coop_protocol::Pose {
        position: [p.x, p.y, p.z],
        orientation: [o.w / n, o.x / n, o.y / n, o.z / n],
    };
    let mut request: TaskRequest = serde_json::from_value(serde_json::json!({
        "version": PROTOCOL_VERSION,
        "carry": [target],
    }))
    .expect("a minimal task request");
    request.version = PROTOCOL_VERSION;
    Ok(request)
}
