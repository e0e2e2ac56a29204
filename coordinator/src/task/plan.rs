//! The geometry and timing of a task, planned when it starts: where each arm goes
//! before and after the grasp, and the object's path (lift, through the carry poses,
//! down onto the support), each leg a rest-to-rest minimum-jerk move timed within the
//! limits — as long as the task's `times` say, or as validation found the joints need.

use coop_protocol::task::{MotionLimits, TaskRequest};
use nalgebra::{Isometry3, Translation3, Vector3};

use crate::law::trajectory::{Timing, Trajectory, Waypoint};

/// The shortest minimum-jerk move of `distance` m and `angle` rad within `limits`:
/// its peak speed is 15/8 · d/T and its peak acceleration 10/√3 · d/T².
pub fn limits_duration(distance: f64, angle: f64, limits: &MotionLimits) -> f64 {
    let v = |d: f64, vmax: f64| 1.875 * d / vmax;
    let a = |d: f64, amax: f64| (5.773_502_691_896_258 * d / amax).sqrt();
    [
        v(distance, limits.speed),
        a(distance, limits.acceleration),
        v(angle, limits.angular_speed),
        a(angle, limits.angular_acceleration),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// How long a leg timed by `limits` lasts: [`limits_duration`], never shorter than a
/// few control periods' worth of a move (0.2 s).
pub fn leg_duration(distance: f64, angle: f64, limits: &MotionLimits) -> f64 {
    limits_duration(distance, angle, limits).max(0.2)
}

/// One leg of the object's path, as validation timed it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Where it ends.
    pub to: Isometry3<f64>,
    /// Its duration as the task's `times` give it, s (None: timed by the limits).
    pub given: Option<f64>,
    /// How much longer than [`leg_duration`] the joints' speed limits need it (≥ 1;
    /// validation finds it, `validate.rs`).
    pub slowdown: f64,
}

/// A trajectory from `from` through `legs`, each rest-to-rest: a given duration
/// when it has one, else [`leg_duration`] × its slowdown; never shorter than its
/// limits allow (a start a little off the validated one cannot make it faster).
/// Legs that do not move are left out. Also each waypoint's slowdown (the start's
/// is 1), so that a leg cut short by a brake resumes as slowly.
pub fn legs_path(
    from: &Isometry3<f64>,
    legs: &[Leg],
    limits: &MotionLimits,
) -> (Trajectory, Vec<f64>) {
    let mut t = 0.0;
    let mut waypoints = vec![waypoint(0.0, from)];
    let mut slowdown = vec![1.0];
    let mut last = *from;
    for leg in legs {
        let p = &leg.to;
        let d = (p.translation.vector - last.translation.vector).norm();
        let a = (p.rotation * last.rotation.inverse()).angle();
        if d < 1e-9 && a < 1e-9 {
            continue;
        }
        let duration = match leg.given {
            Some(given) => given.max(limits_duration(d, a, limits)),
            None => leg_duration(d, a, limits) * leg.slowdown.max(1.0),
        };
        t += duration;
        waypoints.push(waypoint(t, p));
        slowdown.push(leg.slowdown.max(1.0));
        last = *p;
    }
    let path = Trajectory::new(waypoints, Timing::MinimumJerk).expect("increasing times");
    (path, slowdown)
}

/// A trajectory from `from` through `poses`, each leg timed by [`leg_duration`].
pub fn timed_path(
    from: &Isometry3<f64>,
    poses: &[Isometry3<f64>],
    limits: &MotionLimits,
) -> Trajectory {
    let legs: Vec<Leg> = poses
        .iter()
        .map(|&to| Leg {
            to,
            given: None,
            slowdown: 1.0,
        })
        .collect();
    legs_path(from, &legs, limits).0
}

/// The longest of the legs from each of `from` to the matching `to` (every arm, or
/// the object alone) timed by [`leg_duration`] within `limits`: how long a move of
/// them all together lasts.
pub fn slowest_leg(from: &[Isometry3<f64>], to: &[Isometry3<f64>], limits: &MotionLimits) -> f64 {
    from.iter()
        .zip(to)
        .map(|(a, b)| {
            let d = (b.translation.vector - a.translation.vector).norm();
            let r = (b.rotation * a.rotation.inverse()).angle();
            leg_duration(d, r, limits)
        })
        .fold(0.0, f64::max)
}

/// The carry's legs from `pick`: up by the lift (timed by the limits), then through
/// the carry poses lifted, at the request's `times` when given; each with its
/// slowdown (`slowdown[0]` the lift's, then one per carry pose; missing: 1).
pub fn carry_legs(request: &TaskRequest, pick: &Isometry3<f64>, slowdown: &[f64]) -> Vec<Leg> {
    let s = |k: usize| slowdown.get(k).copied().unwrap_or(1.0);
    let mut legs = vec![Leg {
        to: up(pick, request.lift),
        given: None,
        slowdown: s(0),
    }];
    let timed = request.times.len() == request.carry.len();
    for (k, p) in request.carry.iter().enumerate() {
        let given =
            timed.then(|| request.times[k] - if k > 0 { request.times[k - 1] } else { 0.0 });
        legs.push(Leg {
            to: up(&p.to_isometry(), request.lift),
            given,
            slowdown: s(k + 1),
        });
    }
    legs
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
    /// Per arm, the tool poses its approach passes through before the pre-grasp, as
    /// validation planned them around what is in the way (empty: straight).
    pub approach_via: Vec<Vec<Isometry3<f64>>>,
    /// Per arm, the tool poses its retreat passes through, likewise.
    pub retreat_via: Vec<Vec<Isometry3<f64>>>,
    /// The object's path from `pick`: up by the lift, through the carry poses lifted,
    /// to above the place pose.
    pub carry: Trajectory,
    /// Per leg of the carry (the lift, then one per carry pose), its slowdown.
    pub carry_slowdown: Vec<f64>,
    /// Where the object is to be placed (the last carry pose).
    pub place: Isometry3<f64>,
    /// Down from above the place pose to `press` m below it (the search for the
    /// support ends there).
    pub lower: Trajectory,
    /// The lowering's target, `press` m below the place pose.
    pub press_to: Isometry3<f64>,
    /// The lowering's limits.
    pub slow: MotionLimits,
    /// The lowering's slowdown (the joints' speed limits, as validation found).
    pub lower_slowdown: f64,
}

/// A world-frame vertical offset.
pub(crate) fn up(p: &Isometry3<f64>, dz: f64) -> Isometry3<f64> {
    Translation3::from(Vector3::new(0.0, 0.0, dz)) * p
}

impl Plan {
    /// The plan of `request` for arms grasping at `grasp_offsets` (ᵒT_gᵢ), the object
    /// lying at `pick`; pre-grasp poses `approach` m back, the lowering slower than the
    /// carry by `place_slowdown` and ending `press` m below the place pose; `slowdown`
    /// per leg of the object's path (the lift, each carry pose, the lowering) as
    /// validation found the joints need.
    pub fn new(
        request: &TaskRequest,
        pick: Isometry3<f64>,
        grasp_offsets: &[Isometry3<f64>],
        (approach, press, place_slowdown): (f64, f64, f64),
        slowdown: &[f64],
    ) -> Self {
        let grasp: Vec<_> = grasp_offsets.iter().map(|g| pick * g).collect();
        let back = Translation3::new(0.0, 0.0, -approach);
        let pre_grasp = grasp.iter().map(|g| g * back).collect();
        let place = request
            .carry
            .last()
            .expect("validated: one pose at least")
            .to_isometry();
        let legs = carry_legs(request, &pick, slowdown);
        let carry_slowdown: Vec<f64> = legs.iter().map(|l| l.slowdown).collect();
        let (carry, _) = legs_path(&pick, &legs, &request.limits);
        let slow = MotionLimits {
            speed: request.limits.speed / place_slowdown,
            acceleration: request.limits.acceleration / place_slowdown,
            ..request.limits
        };
        let lower_slowdown = slowdown.get(legs.len()).copied().unwrap_or(1.0);
        let press_to = up(&place, -press);
        let mut plan = Self {
            pick,
            grasp,
            pre_grasp,
            approach_via: Vec::new(),
            retreat_via: Vec::new(),
            carry,
            carry_slowdown,
            place,
            lower: Trajectory::hold(place.translation.vector, place.rotation),
            press_to,
            slow,
            lower_slowdown,
        };
        plan.lower = plan.lowering(&up(&place, request.lift));
        plan
    }

    /// The lowering from `from` (where the carry ended) to below the place pose.
    pub fn lowering(&self, from: &Isometry3<f64>) -> Trajectory {
        let leg = Leg {
            to: self.press_to,
            given: None,
            slowdown: self.lower_slowdown,
        };
        legs_path(from, &[leg], &self.slow).0
    }

    /// The carry from `from` (where the grasp left the reference): the request's legs
    /// with this plan's slowdowns, and each waypoint's slowdown.
    pub fn carry_from(
        &self,
        request: &TaskRequest,
        from: &Isometry3<f64>,
    ) -> (Trajectory, Vec<f64>) {
        let legs = carry_legs(request, from, &self.carry_slowdown);
        legs_path(from, &legs, &request.limits)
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

    /// A given duration shorter than the limits allow is lengthened to fit them; a
    /// slowdown lengthens a leg timed by the limits by that factor; legs that do not
    /// move are left out with their slowdowns.
    #[test]
    fn legs_are_never_faster_than_their_limits() {
        let l = MotionLimits::default();
        let at = |x: f64| Isometry3::translation(x, 0.0, 0.0);
        let legs = [
            Leg {
                to: at(0.3),
                given: Some(0.4),
                slowdown: 1.0,
            },
            Leg {
                to: at(0.3),
                given: None,
                slowdown: 7.0,
            },
            Leg {
                to: at(0.4),
                given: None,
                slowdown: 2.0,
            },
        ];
        let (path, slowdown) = legs_path(&at(0.0), &legs, &l);
        let w = path.waypoints();
        assert_eq!(w.len(), 3);
        assert_eq!(slowdown, vec![1.0, 1.0, 2.0]);
        assert!((w[1].time - limits_duration(0.3, 0.0, &l)).abs() < 1e-12);
        let second = w[2].time - w[1].time;
        assert!((second - 2.0 * leg_duration(0.1, 0.0, &l)).abs() < 1e-12);
        let [v, a, _, _] = path.peak_rates();
        assert!(v <= l.speed * (1.0 + 1e-12) && a <= l.acceleration * (1.0 + 1e-12));
    }
}
