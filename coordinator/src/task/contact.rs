//! The grasp's contact check: once the squeeze is up, every arm must feel its share
//! of it — over a window at the end of the settle, not in one sample. Over a lossy
//! link one step's input may be an extrapolated state, or the state of an agent that
//! blipped into safe mode; a grasp must not be called `missed` for that, nor good for
//! one spurious sample. The rule: an arm has contact when at least half of the
//! window's steps have it feel at least `contact_fraction` of its share.

/// The steps of the window, per arm.
#[derive(Debug, Clone, Default)]
pub struct ContactWindow {
    /// Steps with enough force, per arm.
    felt: Vec<u32>,
    /// Sum of the measured force, per arm, N (for the reason).
    force_sum: Vec<f64>,
    /// The share of the squeeze, last step, per arm, N.
    share: Vec<f64>,
    /// Steps seen.
    steps: u32,
}

impl ContactWindow {
    /// An empty window for `k` arms.
    pub fn new(k: usize) -> Self {
        Self {
            felt: vec![0; k],
            force_sum: vec![0.0; k],
            share: vec![0.0; k],
            steps: 0,
        }
    }

    /// Starts over (a new squeeze).
    pub fn clear(&mut self) {
        self.felt.iter_mut().for_each(|n| *n = 0);
        self.force_sum.iter_mut().for_each(|f| *f = 0.0);
        self.steps = 0;
    }

    /// One step: arm `i` feels `measured` N of its `share` N of the squeeze.
    pub fn note(&mut self, i: usize, measured: f64, share: f64, fraction: f64) {
        if i == 0 {
            self.steps += 1;
        }
        self.felt[i] += u32::from(measured >= fraction * share);
        self.force_sum[i] += measured;
        self.share[i] = share;
    }

    /// The first arm without contact over the window, with its mean measured force
    /// and its share, N; None when every arm has contact (or no step was seen).
    pub fn missing(&self) -> Option<(usize, f64, f64)> {
        if self.steps == 0 {
            return None;
        }
        (0..self.felt.len())
            .find(|&i| 2 * self.felt[i] < self.steps)
            .map(|i| (i, self.force_sum[i] / self.steps as f64, self.share[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_few_bad_samples_do_not_miss_a_grasp_and_a_few_good_ones_do_not_make_one() {
        let mut w = ContactWindow::new(2);
        for k in 0..100 {
            // Arm 0 feels its 10 N but for a quarter of the steps (lost states
            // extrapolated to nothing); arm 1 feels nothing but for a tenth.
            w.note(0, if k % 4 == 0 { 0.0 } else { 10.0 }, 10.0, 0.5);
            w.note(1, if k % 10 == 0 { 10.0 } else { 0.0 }, 10.0, 0.5);
        }
        let (arm, mean, share) = w.missing().unwrap();
        assert_eq!(arm, 1);
        assert!((mean - 1.0).abs() < 1e-9 && share == 10.0);
        w.clear();
        assert_eq!(w.missing(), None, "no step, no verdict");
        for _ in 0..10 {
            w.note(0, 10.0, 10.0, 0.5);
            w.note(1, 6.0, 10.0, 0.5);
        }
        assert_eq!(w.missing(), None);
    }
}
