//! While the arms carry the object, each grasp must keep the squeeze: a grasp that
//! slips — fingers that grip too weakly for the load, a pad gone slick — cannot hold
//! the internal force, and the measured squeeze falls away from the desired one
//! while the arms close in on an object that slides between them. The rule: the
//! measured internal force of a pair, along its desired squeeze, below
//! `contact_fraction` of it for `contact_window_s` without a break, is a slipped
//! grasp (a lossy link's extrapolated states last a few steps; a slip lasts). The
//! task is aborted, and the cell holds the object with the internal force the grasp
//! still holds (`phases.rs`, `abort`).

use coop_protocol::task::{Phase, Refusal};
use nalgebra::Vector6;

use super::TaskRunner;

/// Below this squeeze a pair is not judged, N: no squeeze, nothing to keep.
const LEAST_SQUEEZE_N: f64 = 1.0;

impl TaskRunner {
    /// At stage time `t` of a carry: an error once a pair's squeeze has been lost
    /// for the window, measured `h_r` against desired `h_rd` (object frame).
    pub(super) fn grip_held(
        &mut self,
        t: f64,
        h_r: &[Vector6<f64>],
        h_rd: &[Vector6<f64>],
    ) -> Option<Refusal> {
        let fraction = self.config.contact_fraction;
        let lost = h_r.iter().zip(h_rd).enumerate().find_map(|(p, (h, d))| {
            let want = d.fixed_rows::<3>(0).norm();
            if want < LEAST_SQUEEZE_N {
                return None;
            }
            let held = h.fixed_rows::<3>(0).dot(&d.fixed_rows::<3>(0)) / want;
            (held < fraction * want).then_some((p, held, want))
        });
        let Some((pair, held, want)) = lost else {
            self.squeeze_lost_since = None;
            return None;
        };
        // A new stage's clock starts over.
        let since = match self.squeeze_lost_since {
            Some(s) if s <= t => s,
            _ => t,
        };
        self.squeeze_lost_since = Some(since);
        (t - since >= self.config.contact_window_s).then(|| Refusal {
            phase: Some(Phase::Carry),
            ..Refusal::new(
                "grasp_slipped",
                format!(
                    "pair {pair} holds {held:.1} N of its {want:.1} N squeeze for {:.0} ms while \
                     carried: a grasp slips (the grip too weak for the load?); the object is held \
                     where it is",
                    (t - since) * 1e3
                ),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector6;

    use super::super::tests::runner;

    fn squeeze(n: f64) -> Vec<Vector6<f64>> {
        vec![Vector6::new(0.0, -n, 0.0, 0.0, 0.0, 0.0)]
    }

    #[test]
    fn a_squeeze_lost_for_the_window_is_a_slip_and_a_few_bad_steps_are_not() {
        let mut r = runner();
        let (window, step) = (r.config.contact_window_s, 0.001);
        let want = squeeze(20.0);
        // Held: 19 N of 20 (the fraction is well below).
        for k in 0..200 {
            assert!(
                r.grip_held(k as f64 * step, &squeeze(19.0), &want)
                    .is_none()
            );
        }
        // A lossy link's few bad steps, then the squeeze back: no slip.
        let t0 = 0.2;
        for k in 0..(0.5 * window / step) as usize {
            assert!(
                r.grip_held(t0 + k as f64 * step, &squeeze(2.0), &want)
                    .is_none()
            );
        }
        assert!(r.grip_held(t0 + 0.06, &squeeze(19.5), &want).is_none());
        // Lost for the whole window: slipped, with the numbers.
        let t1 = 0.3;
        let mut slipped = None;
        for k in 0..=(window / step) as usize + 1 {
            slipped = slipped.or(r.grip_held(t1 + k as f64 * step, &squeeze(3.0), &want));
        }
        let why = slipped.expect("a slip");
        assert_eq!(why.check, "grasp_slipped");
        assert!(why.detail.contains("3.0 N of its 20.0 N"), "{}", why.detail);
        // Squeezing the wrong way is no squeeze either; no squeeze asked, no verdict.
        let mut r = runner();
        let mut wrong = None;
        for k in 0..=(window / step) as usize + 1 {
            wrong = wrong.or(r.grip_held(k as f64 * step, &squeeze(-20.0), &want));
        }
        assert!(wrong.is_some());
        let mut r = runner();
        for k in 0..500 {
            assert!(
                r.grip_held(k as f64 * step, &squeeze(0.0), &squeeze(0.0))
                    .is_none()
            );
        }
    }
}
