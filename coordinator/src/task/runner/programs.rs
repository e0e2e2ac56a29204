//! The runner's programs and the small geometry they use: holds, carries and the
//! squeeze's schedules up and down as supervisor programs, and poses of paths,
//! waypoints and references.

use nalgebra::{Isometry3, Translation3, Vector6};

use crate::law::arm_input::ArmInput;
use crate::law::control_law::Reference;
use crate::law::trajectory::{InternalChange, InternalSchedule, Trajectory};
use crate::task::plan::end_time;

/// How far `b` is from `a`: distance, m, and angle, rad.
pub fn start_offset(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = coop_protocol::task::PlaceError::of(a, b);
    (d.position, d.angle)
}

/// The longest of `paths`, s.
pub fn paths_end(paths: &[Trajectory]) -> f64 {
    paths.iter().map(end_time).fold(0.0, f64::max)
}

/// Holding `pose` while the internal wrench follows `internal`: a supervisor program.
pub fn hold_program(
    pose: &Isometry3<f64>,
    internal: InternalSchedule,
) -> (Trajectory, InternalSchedule) {
    (
        Trajectory::hold(pose.translation.vector, pose.rotation),
        internal,
    )
}

/// A waypoint's pose.
pub fn waypoint_pose(w: &crate::law::trajectory::Waypoint) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(w.position), w.orientation)
}

/// Where each of `paths` ends.
pub fn path_ends(paths: &[Trajectory]) -> Vec<Isometry3<f64>> {
    paths
        .iter()
        .map(|p| waypoint_pose(p.waypoints().last().expect("a waypoint")))
        .collect()
}

pub fn reference_pose(r: &Reference) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(r.position), r.orientation)
}

/// The weight the arms carry: the downward pull of the object on them, N.
pub fn carried_weight(inputs: &[ArmInput]) -> f64 {
    -inputs.iter().map(|i| i.wrench[2]).sum::<f64>()
}

/// The squeeze held constant.
pub fn steady(squeeze: &[Vector6<f64>]) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .map(|p| change(p, 0.0, squeeze[p]))
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// The carry's internal schedule: the squeeze, then the task's changes.
pub fn carry_schedule(
    squeeze: &[Vector6<f64>],
    changes: &[coop_protocol::task::SqueezeChange],
) -> InternalSchedule {
    let mut all: Vec<InternalChange> = (0..squeeze.len())
        .map(|p| change(p, 0.0, squeeze[p]))
        .collect();
    for c in changes {
        for (p, w) in c.squeeze.iter().enumerate() {
            all.push(InternalChange {
                time: c.at,
                ramp: c.ramp,
                pair: Some(p),
                wrench: Vector6::from(*w),
            });
        }
    }
    InternalSchedule::new(squeeze.len(), all).expect("validated: pairs in range")
}

/// From zero up to the squeeze over `ramp_s`.
pub fn squeeze_up(squeeze: &[Vector6<f64>], ramp_s: f64) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .map(|p| change(p, ramp_s, squeeze[p]))
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// From the squeeze down to zero over `ramp_s`.
pub fn squeeze_down(squeeze: &[Vector6<f64>], ramp_s: f64) -> InternalSchedule {
    let changes = (0..squeeze.len())
        .flat_map(|p| {
            [
                change(p, 0.0, squeeze[p]),
                change(p, ramp_s, Vector6::zeros()),
            ]
        })
        .collect();
    InternalSchedule::new(squeeze.len(), changes).expect("pairs in range")
}

/// Pair `pair`'s internal wrench to `wrench` over `ramp` from stage time 0.
pub fn change(pair: usize, ramp: f64, wrench: Vector6<f64>) -> InternalChange {
    InternalChange {
        time: 0.0,
        ramp,
        pair: Some(pair),
        wrench,
    }
}
