//! The runner's per-arm paths: each arm held where it is, and paths through poses
//! on which every arm starts and ends each leg together (a move planned around what
//! is in the way was validated with the arms at the same fraction of each leg).
//!
//! Part of `impl TaskRunner`: inside, `hold_here`, `arm_paths`, `paths_through`.

use super::*;
use crate::law::trajectory::{Timing, Waypoint};
use crate::task::plan::leg_duration;

impl TaskRunner {
    /// Every arm holds where it is now.
    pub(super) fn hold_here(&mut self, inputs: &[ArmInput]) {
        for (h, i) in self.holds.iter_mut().zip(inputs) {
            *h = ArmReference::at(i.pose);
        }
    }

    /// Per arm, a path from where it is through `via[i]` (none: straight) to
    /// `targets[i]`, the arms together ([`Self::paths_through`]).
    pub(super) fn arm_paths(
        &self,
        inputs: &[ArmInput],
        via: &[Vec<Isometry3<f64>>],
        targets: &[Isometry3<f64>],
    ) -> Vec<Trajectory> {
        let from: Vec<_> = inputs.iter().map(|i| i.pose).collect();
        let poses: Vec<Vec<Isometry3<f64>>> = targets
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let mut p = via.get(i).cloned().unwrap_or_default();
                p.push(*t);
                p
            })
            .collect();
        self.paths_through(&from, &poses)
    }

    /// Per arm, a rest-to-rest minimum-jerk path from `from[i]` through `poses[i]`
    /// (the last its target): leg k lasts, for every arm, as long as the slowest
    /// arm's leg k needs within the arms' limits; legs on which no arm moves are left
    /// out. An arm with fewer poses waits at its last.
    pub(super) fn paths_through(
        &self,
        from: &[Isometry3<f64>],
        poses: &[Vec<Isometry3<f64>>],
    ) -> Vec<Trajectory> {
        let legs = poses.iter().map(Vec::len).max().unwrap_or(0);
        let pose_at = |i: usize, k: usize| -> Isometry3<f64> {
            match poses[i].get(k).or(poses[i].last()) {
                Some(p) => *p,
                None => from[i],
            }
        };
        let mut last: Vec<Isometry3<f64>> = from.to_vec();
        let mut waypoints: Vec<Vec<Waypoint>> =
            from.iter().map(|f| vec![waypoint(0.0, f)]).collect();
        let mut t = 0.0;
        for k in 0..legs {
            let mut duration = 0.0_f64;
            let mut moves = false;
            for (i, l) in last.iter().enumerate() {
                let p = pose_at(i, k);
                let d = (p.translation.vector - l.translation.vector).norm();
                let a = (p.rotation * l.rotation.inverse()).angle();
                if d >= 1e-9 || a >= 1e-9 {
                    moves = true;
                    duration = duration.max(leg_duration(d, a, &self.config.arm_limits));
                }
            }
            if !moves {
                continue;
            }
            t += duration;
            for (i, (w, l)) in waypoints.iter_mut().zip(last.iter_mut()).enumerate() {
                *l = pose_at(i, k);
                w.push(waypoint(t, l));
            }
        }
        waypoints
            .into_iter()
            .map(|w| Trajectory::new(w, Timing::MinimumJerk).expect("times increase"))
            .collect()
    }
}

fn waypoint(time: f64, p: &Isometry3<f64>) -> Waypoint {
    Waypoint {
        time,
        position: p.translation.vector,
        orientation: p.rotation,
    }
}
