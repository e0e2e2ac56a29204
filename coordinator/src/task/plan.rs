//! The geometry and timing of a task, planned when it starts: where each arm goes
//! before and after the grasp, and the object's path (lift, through the carry poses,
//! down onto the support), each leg timed as a minimum-jerk move within the limits.

use coop_protocol::task::{MotionLimits, TaskRequest};
use nalgebra::{Isometry3, Translation3, Vector3};

use crate::trajectory::{Timing, Trajectory, Waypoint};

/// A minimum-jerk move of `distance` m and `angle` rad within `limits` lasts at least
/// this long: its peak speed is 15/8 · d/T and its peak acceleration 10/√3 · d/T².
pub fn leg_duration(distance: f64, angle: f64, limits: &MotionLimits) -> f64 {
    let v = |d: f64, vmax: f64| 1.875 * d / vmax;
    let a = |d: f64, amax: f64| (5.773_502_691_896_258 * d / amax).sqrt();
    [
        v(distance, limits.speed),
        a(distance, limits.acceleration),
        v(angle, limits.angular_speed),
        a(angle, limits.angular_acceleration),
        // Never shorter than a few control periods' worth of a move.
        0.2,
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// A trajectory from `from` through `poses`, each leg timed by [`leg_duration`].
pub fn timed_path(
    from: &Isometry3<f64>,
    poses: &[Isometry3<f64>],
    limits: &MotionLimits,
) -> Trajectory {
    let mut t = 0.0;
    let mut waypoints = vec![waypoint(0.0, from)];
    let mut last = *from;
    for p in poses {
        let d = (p.translation.vector - last.translation.vector).norm();
        let a = (p.rotation * last.rotation.inverse()).angle();
        if d < 1e-9 && a < 1e-9 {
            continue;
        }
        t += leg_duration(d, a, limits);
        waypoints.push(waypoint(t, p));
        last = *p;
    }
    Trajectory::new(waypoints, Timing::MinimumJerk).expect("increasing times")
}

/// The carry: from `from` up to `legs[0]` (the lift, timed by `limits`), then through
/// the rest of `legs`, at `times` after the lift when given (one per remaining leg),
/// else each leg timed by `limits`.
pub fn carry_path(
    from: &Isometry3<f64>,
    legs: &[Isometry3<f64>],
    limits: &MotionLimits,
    times: &[f64],
) -> Trajectory {
    if times.is_empty() || times.len() + 1 != legs.len() {
        return timed_path(from, legs, limits);
    }
    let lift = timed_path(from, &legs[..1], limits);
    let t_lift = end_time(&lift);
    let mut waypoints = lift.waypoints().to_vec();
    for (t, p) in times.iter().zip(&legs[1..]) {
        waypoints.push(waypoint(t_lift + t, p));
    }
    Trajectory::new(waypoints, Timing::MinimumJerk).expect("validated: times increase")
}

fn waypoint(time: f64, p: &Isometry3<f64>) -> Waypoint {
    Waypoint {
        time,
        position: p.translation.vector,
        orientation: p.rotation,
    }
}

/// The end time of a trajectory, s.
pub fn end_time(t: &Trajectory) -> f64 {
    t.waypoints().last().map_or(0.0, |w| w.time)
}

/// The poses of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Where the object lies (world frame).
    pub pick: Isometry3<f64>,
    /// Per arm, its grasp pose on the object at `pick`.
    pub grasp: Vec<Isometry3<f64>>,
    /// Per arm, its pre-grasp pose: `approach` m back along its tool z from `grasp`.
    pub pre_grasp: Vec<Isometry3<f64>>,
    /// The object's path from `pick`: up by the lift, through the carry poses lifted,
    /// to above the place pose.
    pub carry: Trajectory,
    /// Where the object is to be placed (the last carry pose).
    pub place: Isometry3<f64>,
    /// Down from above the place pose to `press` m below it (the search for the
    /// support ends there).
    pub lower: Trajectory,
    /// The lowering's target, `press` m below the place pose.
    pub press_to: Isometry3<f64>,
    /// The lowering's limits.
    pub slow: MotionLimits,
}

/// A world-frame vertical offset.
fn up(p: &Isometry3<f64>, dz: f64) -> Isometry3<f64> {
    Translation3::from(Vector3::new(0.0, 0.0, dz)) * p
}

impl Plan {
    /// The plan of `request` for arms grasping at `grasp_offsets` (ᵒT_gᵢ), the object
    /// lying at `pick`; pre-grasp poses `approach` m back, the lowering slower than the
    /// carry by `place_slowdown` and ending `press` m below the place pose.
    pub fn new(
        request: &TaskRequest,
        pick: Isometry3<f64>,
        grasp_offsets: &[Isometry3<f64>],
        approach: f64,
        press: f64,
        place_slowdown: f64,
    ) -> Self {
        let grasp: Vec<_> = grasp_offsets.iter().map(|g| pick * g).collect();
        let back = Translation3::new(0.0, 0.0, -approach);
        let pre_grasp = grasp.iter().map(|g| g * back).collect();
        let place = request
            .carry
            .last()
            .expect("validated: one pose at least")
            .to_isometry();
        let mut legs = vec![up(&pick, request.lift)];
        legs.extend(
            request
                .carry
                .iter()
                .map(|p| up(&p.to_isometry(), request.lift)),
        );
        let carry = timed_path(&pick, &legs, &request.limits);
        let slow = MotionLimits {
            speed: request.limits.speed / place_slowdown,
            acceleration: request.limits.acceleration / place_slowdown,
            ..request.limits
        };
        let press_to = up(&place, -press);
        let lower = timed_path(&up(&place, request.lift), &[press_to], &slow);
        Self {
            pick,
            grasp,
            pre_grasp,
            carry,
            place,
            lower,
            press_to,
            slow,
        }
    }

    /// The lowering from `from` (where the carry ended) to below the place pose.
    pub fn lowering(&self, from: &Isometry3<f64>) -> Trajectory {
        timed_path(from, &[self.press_to], &self.slow)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The timing keeps the peak speed and acceleration of a min-jerk leg within the
    /// limits, and meets the binding one.
    #[test]
    fn legs_respect_the_limits() {
        let l = MotionLimits::default();
        for d in [0.01, 0.1, 0.5, 2.0] {
            let t = leg_duration(d, 0.0, &l);
            let v = 1.875 * d / t;
            let a = 5.773_502_691_896_258 * d / (t * t);
            assert!(v <= l.speed * (1.0 + 1e-12) && a <= l.acceleration * (1.0 + 1e-12));
            assert!(t == 0.2 || (v - l.speed).abs() < 1e-9 || (a - l.acceleration).abs() < 1e-9);
        }
    }
}
