//! The task: the desired absolute motion of the object (waypoints with smooth timing)
//! and the desired internal wrenches over time, sampled into a [`Reference`].

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;

use crate::law::control_law::Reference;

/// How the reference moves between two waypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Timing {
    /// Minimum-jerk (quintic) s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: zero velocity and
    /// acceleration at both ends.
    #[default]
    MinimumJerk,
    /// Jump to the next waypoint at its time (a set-point step).
    Step,
}

/// An absolute pose of the object frame to reach at `time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Task time, s.
    pub time: f64,
    /// Position, world frame, m.
    pub position: Vector3<f64>,
    /// Attitude.
    pub orientation: UnitQuaternion<f64>,
}

pub(crate) use arm_dynamics::min_jerk;

/// Why a task's trajectory or internal schedule was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TaskError {
    /// A trajectory needs a waypoint.
    #[error("needs at least one waypoint")]
    NoWaypoint,
    /// Waypoint times must increase.
    #[error("waypoint {waypoint} is not later than waypoint {}", waypoint - 1)]
    NotLater {
        /// The offending waypoint.
        waypoint: usize,
    },
    /// A change names a pair the cell does not have.
    #[error("change {change} names pair {pair}, but there are {pairs} pairs")]
    NoSuchPair {
        /// The change.
        change: usize,
        /// The pair it names.
        pair: usize,
        /// Pairs in the cell (K − 1).
        pairs: usize,
    },
    /// Times and ramps must be finite, ramps ≥ 0.
    #[error("change {change}: time and ramp must be finite, ramp ≥ 0")]
    BadRamp {
        /// The change.
        change: usize,
    },
}

/// Waypoints in time order; before the first and after the last, the reference holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    waypoints: Vec<Waypoint>,
    timing: Timing,
    /// A braking curve from a moving start instead of waypoints (see
    /// [`Trajectory::braking`]): the start's twist.
    brake: Option<Vector6<f64>>,
}

impl Trajectory {
    /// A trajectory through `waypoints` (at least one, strictly increasing times).
    pub fn new(waypoints: Vec<Waypoint>, timing: Timing) -> Result<Self, TaskError> {
        if waypoints.is_empty() {
            return Err(TaskError::NoWaypoint);
        }
        if let Some(i) = (1..waypoints.len()).find(|&i| {
            waypoints[i].time.partial_cmp(&waypoints[i - 1].time)
                != Some(std::cmp::Ordering::Greater)
        }) {
            return Err(TaskError::NotLater { waypoint: i });
        }
        Ok(Self {
            waypoints,
            timing,
            brake: None,
        })
    }

    /// Braking to a stop from `position`, `orientation` moving at `twist`, with
    /// decelerations within `deceleration` (m/s²) and `angular_deceleration`
    /// (rad/s²): p(t) = p₀ + v₀ T h(t/T) with h(s) = s − s³ + s⁴/2 (h' = 1 at the
    /// start; h' = h'' = 0 at the end), so the stop takes T = 1.5 |v₀| / a (peak
    /// deceleration 1.5 |v₀| / T = a) and travels v₀ T / 2 = 0.75 |v₀|² / a.
    pub fn braking(
        position: Vector3<f64>,
        orientation: UnitQuaternion<f64>,
        twist: Vector6<f64>,
        deceleration: f64,
        angular_deceleration: f64,
    ) -> Self {
        let v = twist.fixed_rows::<3>(0).norm();
        let w = twist.fixed_rows::<3>(3).norm();
        let duration = (1.5 * v / deceleration).max(1.5 * w / angular_deceleration);
        let start = Waypoint {
            time: 0.0,
            position,
            orientation,
        };
        if duration <= 1e-9 {
            return Self::hold(position, orientation);
        }
        let dp = twist.fixed_rows::<3>(0) * (0.5 * duration);
        let dr = twist.fixed_rows::<3>(3) * (0.5 * duration);
        let stop = Waypoint {
            time: duration,
            position: position + dp,
            orientation: UnitQuaternion::from_scaled_axis(dr) * orientation,
        };
        Self {
            waypoints: vec![start, stop],
            timing: Timing::MinimumJerk,
            brake: Some(twist),
        }
    }

    /// Holding one pose forever.
    pub fn hold(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        Self {
            waypoints: vec![Waypoint {
                time: 0.0,
                position,
                orientation,
            }],
            timing: Timing::MinimumJerk,
            brake: None,
        }
    }

    /// The waypoints.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    /// The largest linear speed, linear acceleration, angular speed and angular
    /// acceleration its reference reaches, exactly: each minimum-jerk leg of length d
    /// (angle θ) in T peaks at 15/8 · d/T and 10/√3 · d/T²; a braking curve from v₀
    /// at |v₀| and 1.5 |v₀|/T; a step (set-point jumps) has no finite rate (∞ where
    /// it jumps).
    pub fn peak_rates(&self) -> [f64; 4] {
        if let Some(v0) = self.brake {
            let t = self.waypoints[1].time;
            let (v, w) = (v0.fixed_rows::<3>(0).norm(), v0.fixed_rows::<3>(3).norm());
            return [v, 1.5 * v / t, w, 1.5 * w / t];
        }
        let mut peak = [0.0_f64; 4];
        for p in self.waypoints.windows(2) {
            let (a, b) = (&p[0], &p[1]);
            let d = (b.position - a.position).norm();
            let th = (b.orientation * a.orientation.inverse()).angle();
            let t = b.time - a.time;
            let rates = if self.timing == Timing::Step {
                let jump = |x: f64| if x > 0.0 { f64::INFINITY } else { 0.0 };
                [jump(d), jump(d), jump(th), jump(th)]
            } else {
                let (v, acc) = (1.875 / t, 5.773_502_691_896_258 / (t * t));
                [d * v, d * acc, th * v, th * acc]
            };
            for (p, r) in peak.iter_mut().zip(rates) {
                *p = p.max(r);
            }
        }
        peak
    }

    /// Writes p_d, R_d, v_d and v̇_d at task time `t` into `r` (internal wrenches untouched).
    pub fn sample_into(&self, t: f64, r: &mut Reference) {
        if let Some(v0) = self.brake {
            let (a, b) = (self.waypoints[0], self.waypoints[1]);
            let duration = b.time;
            let x = (t / duration).clamp(0.0, 1.0);
            let h = x - x.powi(3) + 0.5 * x.powi(4);
            let hd = 1.0 - 3.0 * x * x + 2.0 * x.powi(3);
            let hdd = (-6.0 * x + 6.0 * x * x) / duration;
            let rot = v0.fixed_rows::<3>(3) * (duration * h);
            r.position = a.position + v0.fixed_rows::<3>(0) * (duration * h);
            r.orientation = UnitQuaternion::from_scaled_axis(rot) * a.orientation;
            r.twist = v0 * hd;
            r.acceleration = v0 * hdd;
            return;
        }
        let w = &self.waypoints;
        let seg = w.iter().rposition(|p| p.time <= t);
        let (a, b) = match seg {
            None => (w[0], w[0]),
            Some(i) if i + 1 >= w.len() => (w[i], w[i]),
            Some(i) => (w[i], w[i + 1]),
        };
        if a.time == b.time || self.timing == Timing::Step {
            r.position = a.position;
            r.orientation = a.orientation;
            r.twist = Vector6::zeros();
            r.acceleration = Vector6::zeros();
            return;
        }
        let duration = b.time - a.time;
        let (s, sd, sdd) = min_jerk((t - a.time) / duration, duration);
        let dp = b.position - a.position;
        // Rotation from a to b about a fixed axis: R(s) = exp(s θ u) R_a, world axis θu.
        let rot = (b.orientation * a.orientation.inverse()).scaled_axis();
        r.position = a.position + dp * s;
        r.orientation = UnitQuaternion::from_scaled_axis(rot * s) * a.orientation;
        let (v, w_) = (dp * sd, rot * sd);
        let (acc, alpha) = (dp * sdd, rot * sdd);
        r.twist = Vector6::new(v.x, v.y, v.z, w_.x, w_.y, w_.z);
        r.acceleration = Vector6::new(acc.x, acc.y, acc.z, alpha.x, alpha.y, alpha.z);
    }
}

/// A change of the desired internal wrench: from `time`, ramp over `ramp` seconds
/// (minimum-jerk; 0 = step) to `wrench` (object frame), on one pair or all.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InternalChange {
    /// Task time the ramp starts, s.
    pub time: f64,
    /// Ramp duration, s (0: step).
    pub ramp: f64,
    /// Pair index, or `None` for every pair.
    pub pair: Option<usize>,
    /// Target ᵃh_rd = [f; m], object frame.
    pub wrench: Vector6<f64>,
}

/// Desired internal wrenches over time; zero before the first change.
#[derive(Debug, Clone, PartialEq)]
pub struct InternalSchedule {
    pairs: usize,
    changes: Vec<InternalChange>,
}

impl InternalSchedule {
    /// A schedule for `pairs` pairs; changes are applied in time order.
    pub fn new(pairs: usize, mut changes: Vec<InternalChange>) -> Result<Self, TaskError> {
        if let Some((i, c)) = changes
            .iter()
            .enumerate()
            .find(|(_, c)| c.pair.is_some_and(|p| p >= pairs))
        {
            return Err(TaskError::NoSuchPair {
                change: i,
                pair: c.pair.unwrap_or(0),
                pairs,
            });
        }
        if let Some(i) = changes
            .iter()
            .position(|c| !(c.ramp >= 0.0 && c.ramp.is_finite() && c.time.is_finite()))
        {
            return Err(TaskError::BadRamp { change: i });
        }
        changes.sort_by(|a, b| a.time.total_cmp(&b.time));
        Ok(Self { pairs, changes })
    }

    /// Writes ᵃh_rd for every pair at task time `t` into `out` (len = pairs).
    pub fn sample_into(&self, t: f64, out: &mut [Vector6<f64>]) {
        out.iter_mut().for_each(|h| *h = Vector6::zeros());
        for c in self.changes.iter().take_while(|c| c.time <= t) {
            let s = if c.ramp > 0.0 {
                min_jerk((t - c.time) / c.ramp, c.ramp).0
            } else {
                1.0
            };
            let apply = |h: &mut Vector6<f64>| *h += (c.wrench - *h) * s;
            match c.pair {
                Some(p) => apply(&mut out[p]),
                None => out.iter_mut().for_each(apply),
            }
        }
        debug_assert_eq!(out.len(), self.pairs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference() -> Reference {
        Reference::hold(&nalgebra::Isometry3::identity(), vec![Vector6::zeros(); 1])
    }

    /// The braking curve starts at the given twist, stops at rest within the stated
    /// deceleration, after 0.75 v²/a.
    #[test]
    fn braking_starts_moving_and_stops_within_the_deceleration() {
        let v0 = Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.1);
        let b = Trajectory::braking(Vector3::zeros(), UnitQuaternion::identity(), v0, 0.5, 1.0);
        let mut r = reference();
        b.sample_into(0.0, &mut r);
        assert!((r.twist - v0).norm() < 1e-12);
        let end = b.waypoints()[1].time;
        let mut peak = 0.0_f64;
        for k in 0..=1000 {
            b.sample_into(end * k as f64 / 1000.0, &mut r);
            peak = peak.max(r.acceleration.fixed_rows::<3>(0).norm());
        }
        assert!(peak <= 0.5 * (1.0 + 1e-3), "peak deceleration {peak}");
        b.sample_into(end + 1.0, &mut r);
        assert!(r.twist.norm() < 1e-12 && r.acceleration.norm() < 1e-12);
        assert!((r.position.x - 0.75 * 0.2 * 0.2 / 0.5).abs() < 1e-12);
    }

    /// The analytic peaks are what dense sampling of the reference finds, for a
    /// multi-leg minimum-jerk path and a braking curve.
    #[test]
    fn peak_rates_are_the_sampled_peaks() {
        let q = |yaw: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let wp = |time, x: f64, yaw| Waypoint {
            time,
            position: Vector3::new(x, 0.1 * x, 0.0),
            orientation: q(yaw),
        };
        let path = Trajectory::new(
            vec![wp(0.0, 0.0, 0.0), wp(1.5, 0.3, 0.4), wp(2.0, 0.25, -0.2)],
            Timing::MinimumJerk,
        )
        .unwrap();
        let v0 = Vector6::new(0.2, -0.1, 0.0, 0.0, 0.3, 0.1);
        let brake = Trajectory::braking(Vector3::zeros(), q(0.0), v0, 0.5, 1.0);
        for t in [path, brake] {
            let end = t.waypoints().last().unwrap().time;
            let mut sampled = [0.0_f64; 4];
            let mut r = reference();
            for k in 0..=20_000 {
                t.sample_into(end * k as f64 / 20_000.0, &mut r);
                let parts = [
                    r.twist.fixed_rows::<3>(0).norm(),
                    r.acceleration.fixed_rows::<3>(0).norm(),
                    r.twist.fixed_rows::<3>(3).norm(),
                    r.acceleration.fixed_rows::<3>(3).norm(),
                ];
                for (s, p) in sampled.iter_mut().zip(parts) {
                    *s = s.max(p);
                }
            }
            let peak = t.peak_rates();
            for (s, p) in sampled.iter().zip(peak) {
                assert!(
                    *s <= p * (1.0 + 1e-9) && *s >= p * (1.0 - 1e-4),
                    "{sampled:?} {peak:?}"
                );
            }
        }
    }

    #[test]
    fn minimum_jerk_segment_has_consistent_derivatives_and_ends_at_rest() {
        let a = Waypoint {
            time: 1.0,
            position: Vector3::new(0.0, 0.0, 0.5),
            orientation: UnitQuaternion::identity(),
        };
        let b = Waypoint {
            time: 4.0,
            position: Vector3::new(0.3, 0.1, 0.5),
            orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
        };
        let tr = Trajectory::new(vec![a, b], Timing::MinimumJerk).unwrap();
        let (mut r0, mut r1, mut r2) = (reference(), reference(), reference());
        let h = 1e-6;
        for t in [1.3, 2.0, 2.5, 3.7] {
            tr.sample_into(t - h, &mut r0);
            tr.sample_into(t, &mut r1);
            tr.sample_into(t + h, &mut r2);
            let v = (r2.position - r0.position) / (2.0 * h);
            assert!((v - r1.twist.fixed_rows::<3>(0)).norm() < 1e-7);
            let w = (r2.orientation * r0.orientation.inverse()).scaled_axis() / (2.0 * h);
            assert!((w - r1.twist.fixed_rows::<3>(3)).norm() < 1e-7);
            let acc = (r2.twist - r0.twist) / (2.0 * h);
            assert!((acc - r1.acceleration).norm() < 1e-5);
        }
        tr.sample_into(4.5, &mut r1);
        assert_eq!(r1.position, b.position);
        assert!(r1.twist.norm() == 0.0);
        tr.sample_into(0.0, &mut r1);
        assert_eq!(r1.position, a.position);
    }

    #[test]
    fn internal_schedule_steps_and_ramps() {
        let s = InternalSchedule::new(
            2,
            vec![
                InternalChange {
                    time: 1.0,
                    ramp: 0.0,
                    pair: None,
                    wrench: Vector6::new(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                },
                InternalChange {
                    time: 2.0,
                    ramp: 1.0,
                    pair: Some(1),
                    wrench: Vector6::new(-20.0, 0.0, 0.0, 1.0, 0.0, 0.0),
                },
            ],
        )
        .unwrap();
        let mut out = vec![Vector6::zeros(); 2];
        s.sample_into(0.5, &mut out);
        assert!(out[0].norm() == 0.0);
        s.sample_into(1.0, &mut out);
        assert_eq!(out[0][0], -20.0);
        s.sample_into(2.5, &mut out);
        assert!((out[1][3] - 0.5).abs() < 1e-12 && out[0][3] == 0.0);
        s.sample_into(9.0, &mut out);
        assert_eq!(out[1][3], 1.0);
        assert!(
            InternalSchedule::new(
                1,
                vec![InternalChange {
                    time: 0.0,
                    ramp: 0.0,
                    pair: Some(3),
                    wrench: Vector6::zeros()
                }]
            )
            .is_err()
        );
    }
}
