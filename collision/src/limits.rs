//! The distances a cell keeps: a margin per pair class that every planned motion
//! keeps, and the two distances at which the cycle-by-cycle monitor slows the cell
//! down and stops it.

use crate::acm::PairClass;

/// The clearance a cell keeps (`docs/safety.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Per [`PairClass::index`]: what a validated motion keeps, m.
    pub margins: [f64; 4],
    /// Per class, below this the monitor scales the reference's speed down, m.
    pub slow_distance: [f64; 4],
    /// Below this the monitor stops the cell, m.
    pub stop_distance: f64,
    /// How fast a pair may close in at its slow-down distance, m/s; the speed it may
    /// close in at falls linearly from there to zero at `stop_distance`.
    pub closing_speed: f64,
    /// A swept check splits motions down to this much movement, m.
    pub tolerance: f64,
}

impl Default for Limits {
    /// 2 cm for every class; slowing from 5 cm (from 2 cm for one arm's own bodies,
    /// whose wrists pass within a few centimetres of their forearms by design);
    /// stopping at 1 cm; swept to 1 mm.
    fn default() -> Self {
        Self {
            margins: [0.02; 4],
            slow_distance: [0.02, 0.05, 0.05, 0.05],
            stop_distance: 0.01,
            closing_speed: 0.25,
            tolerance: 0.001,
        }
    }
}

impl Limits {
    /// The margin of `class`.
    pub fn margin(&self, class: PairClass) -> f64 {
        self.margins[class.index()]
    }

    /// The largest slow-down distance of any class.
    pub fn horizon(&self) -> f64 {
        self.slow_distance
            .iter()
            .fold(self.stop_distance, |m, x| m.max(*x))
    }

    /// How fast a pair of `class` at distance `d` may close in, m/s: unbounded at
    /// its slow-down distance and beyond, `closing_speed` just inside it, falling
    /// linearly to 0 at `stop_distance` (speed and separation, as ISO/TS 15066
    /// frames it: the nearer, the slower, so the cell can stop before it touches).
    pub fn allowed_closing(&self, class: PairClass, d: f64) -> f64 {
        let slow = self.slow_distance[class.index()];
        if d.is_nan() || d <= self.stop_distance {
            return 0.0;
        }
        if d >= slow {
            return f64::INFINITY;
        }
        self.closing_speed * (d - self.stop_distance) / (slow - self.stop_distance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_allowed_closing_speed_falls_from_slow_to_stop() {
        let l = Limits::default();
        let arms = PairClass::Arms;
        assert_eq!(l.allowed_closing(arms, 0.2), f64::INFINITY);
        assert_eq!(l.allowed_closing(arms, 0.05), f64::INFINITY);
        assert_eq!(l.allowed_closing(arms, 0.01), 0.0);
        assert_eq!(l.allowed_closing(arms, f64::NAN), 0.0);
        assert!((l.allowed_closing(arms, 0.03) - 0.125).abs() < 1e-12);
        // One arm's own bodies slow only within 2 cm.
        assert_eq!(l.allowed_closing(PairClass::SelfArm, 0.03), f64::INFINITY);
        assert!((l.allowed_closing(PairClass::SelfArm, 0.015) - 0.125).abs() < 1e-12);
        let mut last = 0.0;
        for k in 0..400 {
            let v = l.allowed_closing(arms, 0.01 + 0.04 * k as f64 / 400.0);
            assert!(v >= last, "monotone");
            last = v;
        }
    }
}
