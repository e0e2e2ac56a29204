//! The runner's per-arm paths: each arm held where it is, and paths between poses
//! that all last as long as the longest.
//!
//! Part of `impl TaskRunner`: inside, `hold_here`, `arm_paths`, `paths_between`.

use super::*;

impl TaskRunner {
    /// Every arm holds where it is now.
    pub(super) fn hold_here(&mut self, inputs: &[ArmInput]) {
        for (h, i) in self.holds.iter_mut().zip(inputs) {
            *h = ArmReference::at(i.pose);
        }
    }

    /// Per arm, a path from where it is to `targets[i]`, all lasting as long as the
    /// longest (the arms arrive together).
    pub(super) fn arm_paths(
        &self,
        inputs: &[ArmInput],
        targets: &[Isometry3<f64>],
    ) -> Vec<Trajectory> {
        let from: Vec<_> = inputs.iter().map(|i| i.pose).collect();
        self.paths_between(&from, targets)
    }

    /// Per arm, a path from `from[i]` to `targets[i]`, all as long as the longest.
    pub(super) fn paths_between(
        &self,
        from: &[Isometry3<f64>],
        targets: &[Isometry3<f64>],
    ) -> Vec<Trajectory> {
        let paths: Vec<_> = from
            .iter()
            .zip(targets)
            .map(|(f, g)| timed_path(f, &[*g], &self.config.arm_limits))
            .collect();
        let end = paths_end(&paths);
        paths
            .into_iter()
            .map(|p| {
                let mut w = p.waypoints().to_vec();
                if let Some(last) = w.last_mut().filter(|_| end > 0.0) {
                    last.time = end;
                }
                if w.len() == 1 {
                    w[0].time = 0.0;
                }
                Trajectory::new(w, crate::law::trajectory::Timing::MinimumJerk)
                    .expect("times increase")
            })
            .collect()
    }
}
