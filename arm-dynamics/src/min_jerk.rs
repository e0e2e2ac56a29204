//! The minimum-jerk timing law s(x) = 10x³ − 15x⁴ + 6x⁵, used wherever coop blends
//! one value into another (trajectories, resyncs, bumpless torque hand-overs): zero
//! velocity and acceleration at both ends.

/// (s, ṡ, s̈) at normalised time `x` (clamped to [0, 1]) of a blend lasting
/// `duration` seconds; ṡ and s̈ are per second.
pub fn min_jerk(x: f64, duration: f64) -> (f64, f64, f64) {
    let x = x.clamp(0.0, 1.0);
    let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    let sd = 30.0 * x * x * (1.0 - x) * (1.0 - x) / duration;
    let sdd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (duration * duration);
    (s, sd, sdd)
}

#[cfg(test)]
mod tests {
    use super::min_jerk;

    #[test]
    fn starts_and_ends_at_rest_and_is_symmetric() {
        assert_eq!(min_jerk(0.0, 2.0), (0.0, 0.0, 0.0));
        let (s, sd, sdd) = min_jerk(1.0, 2.0);
        assert_eq!((s, sd, sdd), (1.0, 0.0, 0.0));
        let (s, sd, _) = min_jerk(0.5, 2.0);
        assert!((s - 0.5).abs() < 1e-15);
        // Peak speed 15/8 per unit of normalised time.
        assert!((sd - 15.0 / 8.0 / 2.0).abs() < 1e-15);
        assert_eq!(min_jerk(-1.0, 1.0).0, 0.0);
        assert_eq!(min_jerk(3.0, 1.0).0, 1.0);
    }
}
