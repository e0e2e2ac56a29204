//! The cell's last line of defence against its own control loop: when the tracking
//! errors or the arms' torques leave the envelope a healthy cell never leaves, and
//! stay out for a moment, the coordinator trips — it stops commanding the task and
//! sends every arm to its local safe mode, and stays tripped until it is restarted.
//! It watches the running task only; a hold (an arm stale, gone or safe) has its own
//! rules.
//!
//! Why a stop and not a hold: a hold runs the same network loop (the hold pose and
//! the ramped squeeze are tracked by eq. 34 over the same delays), so a loop that
//! diverges — a link slower than its gains allow, a wrong grasp stiffness — diverges
//! in the hold too. Each agent's safe mode is local (gravity compensation and a
//! Cartesian impedance at the pose it was in, carrying what it carried) and needs no
//! network at all.

use std::fmt;

/// Bounds of a healthy cell. A bound exceeded continuously for `after_ns` trips it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TripConfig {
    /// Internal force error ‖ᵃf_r − ᵃf_rd‖ of any pair, N.
    pub internal_force_error_n: f64,
    /// Absolute position error ‖p_ad − p_a‖, m.
    pub position_error_m: f64,
    /// An arm reporting saturated joint torques (its agent clamps τ to the limits).
    pub saturation: bool,
    /// How long an error bound must be exceeded without a break, ns.
    pub after_ns: u64,
    /// How long an arm must report saturation without a break, ns: longer, since
    /// a clamped torque is itself safe and brief ones come with every hold and
    /// resync of a lossy start (a four-arm start with 5 % loss saturated for 3 ms).
    pub saturation_after_ns: u64,
}

impl Default for TripConfig {
    fn default() -> Self {
        Self {
            internal_force_error_n: 50.0,
            position_error_m: 0.05,
            saturation: true,
            after_ns: 3_000_000,
            saturation_after_ns: 50_000_000,
        }
    }
}

/// Why the cell tripped: the first bound that was exceeded for long enough.
#[derive(Debug, Clone, PartialEq)]
pub enum TripReason {
    /// A pair's internal force error.
    InternalForce {
        /// Pair index (0 … K−2).
        pair: usize,
        /// Error when it tripped, N.
        error_n: f64,
    },
    /// The absolute position error.
    Position {
        /// Error when it tripped, m.
        error_m: f64,
    },
    /// An arm's torques clamped at their limits.
    Saturation {
        /// The arm.
        arm: u16,
    },
    /// The measured loop delay does not fit even the lowest scheduled gains.
    DelayMargin {
        /// The loop delay, s.
        delay_s: f64,
    },
    /// Two bodies closer than the clearance monitor's stop distance.
    Clearance {
        /// One body (`arm 0 forearm_link`).
        a: String,
        /// The other.
        b: String,
        /// Their distance, m.
        distance_m: f64,
    },
}

impl fmt::Display for TripReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TripReason::InternalForce { pair, error_n } => {
                write!(f, "internal force error of pair {pair} at {error_n:.1} N")
            }
            TripReason::Position { error_m } => {
                write!(f, "absolute position error at {:.1} mm", error_m * 1e3)
            }
            TripReason::Saturation { arm } => write!(f, "arm {arm}'s torques saturated"),
            TripReason::DelayMargin { delay_s } => write!(
                f,
                "a loop delay of {:.1} ms beyond even the lowest scheduled gains' margin",
                delay_s * 1e3
            ),
            TripReason::Clearance { a, b, distance_m } => write!(
                f,
                "clearance: `{a}` and `{b}` {:.1} mm apart",
                distance_m * 1e3
            ),
        }
    }
}

/// What one cycle measured, for [`TripMonitor::check`].
#[derive(Debug, Clone, Copy)]
pub struct Envelope<'a> {
    /// Per pair, ‖ᵃf_r − ᵃf_rd‖, N.
    pub internal_force_errors: &'a [f64],
    /// ‖p_ad − p_a‖, m.
    pub position_error_m: f64,
    /// Per arm, whether its latest state reports saturated joints.
    pub saturated: &'a [bool],
}

/// Watches the envelope cycle by cycle; latches the first trip.
#[derive(Debug, Clone)]
pub struct TripMonitor {
    config: TripConfig,
    /// Since when (ns) an error bound has been exceeded without a break.
    outside_since: Option<u64>,
    /// Since when (ns) some arm has reported saturated torques without a break.
    saturated_since: Option<u64>,
    tripped: Option<(u64, TripReason)>,
}

impl TripMonitor {
    /// A monitor of `config`'s bounds.
    pub fn new(config: TripConfig) -> Self {
        Self {
            config,
            outside_since: None,
            saturated_since: None,
            tripped: None,
        }
    }

    /// Takes one cycle's measurements at `now_ns`; returns the trip once it happened
    /// (and ever after: a trip is latched).
    pub fn check(&mut self, now_ns: u64, e: Envelope<'_>) -> Option<TripReason> {
        if let Some((_, r)) = &self.tripped {
            return Some(r.clone());
        }
        let c = self.config;
        // NaN compares false: a non-finite error counts as outside.
        let outside = |v: f64, bound: f64| v.is_nan() || v > bound;
        let error = e
            .internal_force_errors
            .iter()
            .position(|&v| outside(v, c.internal_force_error_n))
            .map(|pair| TripReason::InternalForce {
                pair,
                error_n: e.internal_force_errors[pair],
            })
            .or_else(|| {
                outside(e.position_error_m, c.position_error_m).then_some(TripReason::Position {
                    error_m: e.position_error_m,
                })
            });
        let saturated = e
            .saturated
            .iter()
            .position(|&s| s && c.saturation)
            .map(|arm| TripReason::Saturation { arm: arm as u16 });
        let held = |since: &mut Option<u64>, reason: Option<TripReason>, after: u64| {
            let Some(reason) = reason else {
                *since = None;
                return None;
            };
            let t0 = *since.get_or_insert(now_ns);
            (now_ns.saturating_sub(t0) >= after).then_some(reason)
        };
        let trip = held(&mut self.outside_since, error, c.after_ns).or(held(
            &mut self.saturated_since,
            saturated,
            c.saturation_after_ns,
        ));
        if let Some(reason) = trip.clone() {
            self.tripped = Some((now_ns, reason));
        }
        trip
    }

    /// Trips now for `reason` (latched), unless already tripped.
    pub fn trip_now(&mut self, now_ns: u64, reason: TripReason) {
        self.tripped.get_or_insert((now_ns, reason));
    }

    /// Not watching (the cell is not running the task): a bound exceeded before
    /// must be exceeded anew, for the whole time, afterwards.
    pub fn pause(&mut self) {
        self.outside_since = None;
        self.saturated_since = None;
    }

    /// The trip, and when it happened (ns), once latched.
    pub fn tripped(&self) -> Option<(u64, TripReason)> {
        self.tripped.clone()
    }

    /// The bounds.
    pub fn config(&self) -> &TripConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> Envelope<'static> {
        Envelope {
            internal_force_errors: &[1.0],
            position_error_m: 1e-3,
            saturated: &[false, false],
        }
    }

    #[test]
    fn a_bound_exceeded_for_less_than_the_time_does_not_trip() {
        let mut m = TripMonitor::new(TripConfig {
            after_ns: 10_000_000,
            ..TripConfig::default()
        });
        let out = Envelope {
            internal_force_errors: &[150.0],
            ..quiet()
        };
        for t in 0..10 {
            assert_eq!(m.check(t * 1_000_000, out), None, "{t} ms");
        }
        // A break resets the clock.
        assert_eq!(m.check(10_000_000, quiet()), None);
        for t in 11..21 {
            assert_eq!(m.check(t * 1_000_000, out), None, "{t} ms");
        }
        assert!(m.check(21_000_000, out).is_some());
    }

    #[test]
    fn a_pause_restarts_the_clock() {
        let mut m = TripMonitor::new(TripConfig::default());
        let out = Envelope {
            position_error_m: 0.2,
            ..quiet()
        };
        let after = m.config().after_ns;
        assert_eq!(m.check(0, out), None);
        m.pause(); // a hold in between
        assert_eq!(m.check(after, out), None);
        assert!(m.check(2 * after, out).is_some());
    }

    #[test]
    fn a_trip_is_latched_with_its_first_reason() {
        let mut m = TripMonitor::new(TripConfig {
            after_ns: 10_000_000,
            ..TripConfig::default()
        });
        let nan = Envelope {
            position_error_m: f64::NAN,
            ..quiet()
        };
        m.check(0, nan);
        let position = |r: Option<TripReason>| matches!(r, Some(TripReason::Position { .. }));
        assert!(position(m.check(10_000_000, nan)));
        // (Latched although the cell looks healthy again; NaN ≠ NaN, so by variant.)
        assert!(position(m.check(20_000_000, quiet())));
        assert_eq!(m.tripped().unwrap().0, 10_000_000);
    }

    #[test]
    fn saturation_trips_only_when_asked_to() {
        let sat = Envelope {
            saturated: &[false, true],
            ..quiet()
        };
        let mut on = TripMonitor::new(TripConfig {
            saturation_after_ns: 10_000_000,
            ..TripConfig::default()
        });
        let mut off = TripMonitor::new(TripConfig {
            saturation: false,
            saturation_after_ns: 10_000_000,
            ..TripConfig::default()
        });
        on.check(0, sat);
        off.check(0, sat);
        assert_eq!(
            on.check(10_000_000, sat),
            Some(TripReason::Saturation { arm: 1 })
        );
        assert_eq!(off.check(10_000_000, sat), None);
    }
}
