//! Gains scheduled on the measured round trip: the loop's delay margin is fixed by
//! its gains (docs/robustness.md), so when the network gets slower the coordinator
//! lowers the loops' bandwidth until the delay fits again, and raises it back when the
//! network recovers.
//!
//! The rule. Per axis of the internal-force loop, L(s) = (D s + k) e^{−sτ} / (M s²)
//! (the decoupled relative motion on grasps the loop sees as stiffness k,
//! [`internal_stiffness`]), and of the absolute loop,
//! L(s) = (K_v s + K_p) e^{−sτ} / s², loses stability when the loop's delay τ reaches
//! τ_max = PM / ω_c ([`delay_margin`]). Scaling an axis's bandwidth by σ —
//! M → M/σ², D → D/σ (same damping ratio), K_p → σ² K_p, K_v → σ K_v — scales its
//! frequencies by σ, keeps its phase margin and makes τ_max → τ_max / σ. So the
//! largest σ that keeps a reserve r of the margin unused at loop delay τ is
//!
//!   σ = min(1, (1 − r) τ_max / τ),
//!
//! bounded below by a configured minimum; below it, for `trip_after`, the cell trips.
//! τ is the network part of the loop (the round trip, or with latency compensation
//! the downlink half of it that the prediction does not cover) plus `jitter_factor`
//! times the measured jitter, plus the loop's own sampling delay. σ moves smoothly:
//! down with the time constant `lower_time`, up with `raise_time` (slower: a link that
//! just recovered is not trusted at once), so the change is bumpless.
//!
//! The rigid analysis does not see the object's vibration on its grasps; what keeps
//! that mode damped on a slow link is the wrench cancellation of bounded age the
//! commands ask for (`cancellation_age`, `arm_agent::cancellation`).

use nalgebra::{DMatrix, Isometry3, Matrix6, Vector6};
use serde::Deserialize;

use crate::law::config::{ConfigError, Gains};
use crate::law::grasp::{Grasp, w_apply, wt_apply};

/// `[schedule]`: off by default (the shipped scenarios keep their gains, and trip
/// where they always did).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleConfig {
    /// Schedule the gains on the measured round trip.
    pub enabled: bool,
    /// The fraction of the predicted delay margin kept unused.
    pub reserve: f64,
    /// The lowest bandwidth fraction σ any axis may get.
    pub min_scale: f64,
    /// The loop's own delay beyond the network (sampling, command wait, hold), s.
    pub sampling_delay: f64,
    /// The delay counted is the mean plus this many times the measured jitter.
    pub jitter_factor: f64,
    /// Time constant of a lowering, s.
    pub lower_time: f64,
    /// Time constant of a raise, s.
    pub raise_time: f64,
    /// Even the minimum does not fit for this long: trip, s.
    pub trip_after: f64,
    /// The oldest wrench cancellation the agents may apply, s (`ArmCommand::
    /// cancel_age_ns`): beyond it an agent cancels its own wrench of this age. A
    /// lag of the cancellation damps the grasp mode while it is short against the
    /// mode's period and excites it when long (docs/robustness.md); 0: off.
    pub cancellation_age: f64,
    /// The grasps' stiffness per axis (from `[grasp]`, not read from `[schedule]`).
    #[serde(skip)]
    pub grasp_stiffness: [f64; 6],
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            reserve: 0.3,
            min_scale: 0.1,
            sampling_delay: 0.0006,
            jitter_factor: 3.0,
            lower_time: 0.05,
            raise_time: 1.0,
            trip_after: 0.2,
            cancellation_age: 0.004,
            grasp_stiffness: [1e5, 1e5, 1e5, 1e3, 1e3, 1e3],
        }
    }
}

impl ScheduleConfig {
    /// Checks every number; names the field.
    pub fn check(&self) -> Result<(), ConfigError> {
        let err = |field: &str, reason: String| ConfigError {
            field: format!("schedule.{field}"),
            reason,
        };
        if !(self.reserve.is_finite() && (0.0..1.0).contains(&self.reserve)) {
            return Err(err(
                "reserve",
                format!("{} must lie in [0, 1)", self.reserve),
            ));
        }
        if !(self.min_scale.is_finite() && self.min_scale > 0.0 && self.min_scale <= 1.0) {
            return Err(err(
                "min_scale",
                format!("{} must lie in (0, 1]", self.min_scale),
            ));
        }
        for (name, v) in [
            ("sampling_delay", self.sampling_delay),
            ("jitter_factor", self.jitter_factor),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(name, format!("{v} must be ≥ 0")));
            }
        }
        for (name, v) in [
            ("lower_time", self.lower_time),
            ("raise_time", self.raise_time),
            ("trip_after", self.trip_after),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(name, format!("{v} must be a positive number")));
            }
        }
        if !(self.cancellation_age.is_finite() && (0.0..=0.1).contains(&self.cancellation_age)) {
            return Err(err(
                "cancellation_age",
                format!("{} must lie in [0, 0.1] s", self.cancellation_age),
            ));
        }
        Ok(())
    }

    /// `cancellation_age` for the commands, ns (0: off).
    pub fn cancellation_age_ns(&self) -> u64 {
        (self.cancellation_age * 1e9).round() as u64
    }
}

/// The stiffness the internal-force loop sees per axis of ᵃh_r: for a unit relative
/// displacement of one pair along one axis (the arms moved by U⁻ᵀ [0; x_r], eq. 17),
/// the rigid object settles where the grasp springs (`stiffness` per axis, every
/// arm alike) balance, and the springs' internal wrench is h_r = −G x_r. Per axis the
/// largest singular value of G's pairs × pairs block: K/2 for two arms along their
/// line (a pair's two springs in series), less across it (the object turns on its
/// rotational springs); for three or more, pairs share arms and the coupled loop is
/// stiffer (three in a line: K along it, twice a pair's).
/// `offsets` are the grasp frames in the object frame; the geometry is the object's
/// at rest, with its frame as the loop's.
pub fn internal_stiffness(
    grasp: &mut Grasp,
    offsets: &[Isometry3<f64>],
    stiffness: &[f64; 6],
) -> Vector6<f64> {
    let k_arms = offsets.len();
    let r: Vec<_> = offsets.iter().map(|o| o.translation.vector).collect();
    grasp.set_vectors(&r);
    let kg = Vector6::from_column_slice(stiffness);
    // A = Σ W_i K W_iᵀ: the object's stiffness on its grasps.
    let mut a = Matrix6::zeros();
    for j in 0..6 {
        let e = Vector6::ith(j, 1.0);
        let col: Vector6<f64> = r
            .iter()
            .map(|ri| w_apply(ri, &kg.component_mul(&wt_apply(ri, &e))))
            .sum();
        a.set_column(j, &col);
    }
    let Some(a_inv) = a.try_inverse() else {
        return kg / 2.0;
    };
    let pairs = k_arms - 1;
    let mut g = DMatrix::zeros(6 * pairs, 6 * pairs);
    let (mut x, mut h, mut h_r) = (
        vec![Vector6::zeros(); k_arms],
        vec![Vector6::zeros(); k_arms],
        vec![Vector6::zeros(); pairs],
    );
    for p in 0..pairs {
        for c in 0..6 {
            let mut x_r = vec![Vector6::zeros(); pairs];
            x_r[p][c] = 1.0;
            grasp.twists_from(&Vector6::zeros(), &x_r, &mut x);
            let b: Vector6<f64> = r
                .iter()
                .zip(&x)
                .map(|(ri, xi)| w_apply(ri, &kg.component_mul(xi)))
                .sum();
            let x_o = a_inv * b;
            for ((hi, ri), xi) in h.iter_mut().zip(&r).zip(&x) {
                *hi = kg.component_mul(&(wt_apply(ri, &x_o) - xi));
            }
            grasp.internal_wrench(&h, &mut h_r);
            for (q, hq) in h_r.iter().enumerate() {
                for d in 0..6 {
                    g[(6 * q + d, 6 * p + c)] = -hq[d];
                }
            }
        }
    }
    Vector6::from_fn(|c, _| {
        let block = DMatrix::from_fn(pairs, pairs, |q, p| g[(6 * q + c, 6 * p + c)]);
        block.singular_values().max()
    })
}

/// Delay margin of one loop axis with L(s) = (D s + k) e^{−sτ} / (M s²): crossover
/// where M ω² = √(D²ω² + k²), phase margin atan(D ω_c / k), and the loop loses
/// stability when its total delay reaches PM / ω_c. Returns (ω_c rad/s, phase margin
/// rad, delay margin s). The absolute loop is the case M = 1, D = K_v, k = K_p.
pub fn delay_margin(m: f64, d: f64, k: f64) -> (f64, f64, f64) {
    // M² u² − D² u − k² = 0 with u = ω².
    let (a, b, c) = (m * m, -d * d, -k * k);
    let u = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    let w = u.sqrt();
    let pm = (d * w / k).atan();
    (w, pm, pm / w)
}

/// The schedule's state: the nominal margins and the scales in force.
#[derive(Debug, Clone)]
pub struct GainSchedule {
    config: ScheduleConfig,
    /// Nominal delay margins, s: internal axes, absolute axes.
    margins: [Vector6<f64>; 2],
    /// The scales in force: internal, absolute.
    scales: [Vector6<f64>; 2],
    /// The loop delay of the last update, s.
    loop_delay: f64,
    unfit_since: Option<u64>,
    last_ns: Option<u64>,
    /// The loop delay has been measured once (before: the lowest gains, then at once
    /// what fits — the start, when the internal wrench blends in anyway).
    measured: bool,
}

impl GainSchedule {
    /// The schedule for `gains` with the internal loop seeing `stiffness` per axis
    /// ([`internal_stiffness`]; two arms: half the grasps' stiffness).
    pub fn new(config: ScheduleConfig, gains: &Gains, stiffness: &Vector6<f64>) -> Self {
        let mut margins = [Vector6::zeros(); 2];
        for i in 0..6 {
            margins[0][i] = delay_margin(gains.m[i], gains.d[i], stiffness[i]).2;
            margins[1][i] = delay_margin(1.0, gains.kv[i], gains.kp[i]).2;
        }
        Self {
            config,
            margins,
            scales: [Vector6::repeat(config.min_scale); 2],
            loop_delay: 0.0,
            unfit_since: None,
            last_ns: None,
            measured: false,
        }
    }

    /// The loop delay counted for a network part `network_s` (s) with jitter
    /// `jitter_s`.
    pub fn loop_delay(&self, network_s: f64, jitter_s: f64) -> f64 {
        network_s + self.config.jitter_factor * jitter_s + self.config.sampling_delay
    }

    /// One step at `now_ns` with the loop delay `loop_delay_s` (None: not measured
    /// yet — the lowest gains stay): moves the scales toward what fits. Returns the
    /// loop delay when even the minimum scale has not fitted for `trip_after` (the
    /// cell must trip), else None.
    pub fn update(&mut self, now_ns: u64, loop_delay_s: Option<f64>) -> Option<f64> {
        let c = self.config;
        let Some(loop_delay_s) = loop_delay_s else {
            self.last_ns = Some(now_ns);
            return None;
        };
        let first = !std::mem::replace(&mut self.measured, true);
        let dt = self
            .last_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_ns = Some(now_ns);
        self.loop_delay = loop_delay_s;
        let mut fits = true;
        for (scales, margins) in self.scales.iter_mut().zip(&self.margins) {
            for i in 0..6 {
                let wanted = if loop_delay_s > 0.0 {
                    (1.0 - c.reserve) * margins[i] / loop_delay_s
                } else {
                    1.0
                };
                fits &= wanted >= c.min_scale;
                let target = wanted.clamp(c.min_scale, 1.0);
                let tau = if target < scales[i] {
                    c.lower_time
                } else {
                    c.raise_time
                };
                scales[i] = if first {
                    target
                } else {
                    scales[i] + (target - scales[i]) * (1.0 - (-dt / tau).exp())
                };
            }
        }
        if fits {
            self.unfit_since = None;
            return None;
        }
        let since = *self.unfit_since.get_or_insert(now_ns);
        (now_ns.saturating_sub(since) as f64 * 1e-9 >= c.trip_after).then_some(loop_delay_s)
    }

    /// The internal loop's scales σ per axis.
    pub fn internal(&self) -> &Vector6<f64> {
        &self.scales[0]
    }

    /// The absolute loop's scales σ per axis.
    pub fn absolute(&self) -> &Vector6<f64> {
        &self.scales[1]
    }

    /// The loop delay of the last update, s.
    pub fn last_loop_delay(&self) -> f64 {
        self.loop_delay
    }

    /// The nominal delay margins, s (internal, absolute).
    pub fn margins(&self) -> &[Vector6<f64>; 2] {
        &self.margins
    }

    /// The configuration.
    pub fn config(&self) -> &ScheduleConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule() -> GainSchedule {
        let g = Gains {
            kp: [400.0; 6],
            kv: [40.0; 6],
            m: [8.0, 2.0, 8.0, 0.2, 0.2, 0.2],
            d: [396.0, 443.0, 396.0, 14.0, 14.0, 14.0],
        };
        let config = ScheduleConfig {
            enabled: true,
            ..ScheduleConfig::default()
        };
        let stiffness = Vector6::from_column_slice(&config.grasp_stiffness) / 2.0;
        GainSchedule::new(config, &g, &stiffness)
    }

    fn offsets(points: &[[f64; 3]]) -> Vec<Isometry3<f64>> {
        points
            .iter()
            .map(|p| Isometry3::translation(p[0], p[1], p[2]))
            .collect()
    }

    /// Two arms: a pair's springs in series, K/2 on every axis of the pair's line
    /// (the margins of docs/robustness.md). Three in a chain: pairs share the middle
    /// arm, and the coupled loop is stiffer.
    #[test]
    fn the_internal_loop_sees_half_the_grasps_for_two_arms_and_more_for_three() {
        use crate::law::grasp::{Grasp, Topology};
        let kg = [1e5, 1e5, 1e5, 1e3, 1e3, 1e3];
        let mut two = Grasp::new(2, Topology::Chain, Grasp::equal_weights(2)).unwrap();
        let k2 = internal_stiffness(
            &mut two,
            &offsets(&[[0.0, -0.2, 0.0], [0.0, 0.2, 0.0]]),
            &kg,
        );
        println!("two: {k2:?}");
        assert!((k2[1] - 5e4).abs() < 1.0, "along the pair: {}", k2[1]);
        let mut three = Grasp::new(3, Topology::Chain, Grasp::equal_weights(3)).unwrap();
        let points = [[0.0, -0.3, 0.0], [0.0, 0.0, 0.0], [0.0, 0.3, 0.0]];
        let k3 = internal_stiffness(&mut three, &offsets(&points), &kg);
        println!("three in a chain: {k3:?}");
        assert!(
            (k3[1] - 1e5).abs() < 1.0,
            "along the chain, twice a pair's: {k3:?}"
        );
        assert!(k3[0] > k2[0] && k3[3] > k2[3], "{k3:?}");
    }

    #[test]
    fn the_margins_are_those_of_the_robustness_analysis() {
        let s = schedule();
        // docs/robustness.md: f_y 244 rad/s, 65.2°, 4.66 ms; f_x 6.93 ms; absolute 32 ms.
        assert!(
            (s.margins()[0][1] - 4.66e-3).abs() < 0.01e-3,
            "{}",
            s.margins()[0][1]
        );
        assert!((s.margins()[0][0] - 6.93e-3).abs() < 0.01e-3);
        assert!(
            (s.margins()[1][0] - 0.032).abs() < 0.5e-3,
            "{}",
            s.margins()[1][0]
        );
        // Scaling M → M/σ², D → D/σ divides the margin by σ.
        let (_, pm, tau) = delay_margin(2.0, 443.0, 5e4);
        let (_, pm2, tau2) = delay_margin(2.0 / 0.25, 443.0 / 0.5, 5e4);
        assert!((pm - pm2).abs() < 1e-12 && (tau2 - 2.0 * tau).abs() < 1e-12);
    }

    /// Slower network: the scales come down smoothly to what fits, with the reserve;
    /// back to nominal when it recovers, more slowly; never below the minimum, and a
    /// delay even the minimum cannot take is reported after `trip_after`.
    #[test]
    fn scales_follow_the_delay_smoothly_within_bounds() {
        let mut s = schedule();
        let ms = 1_000_000;
        // Not measured yet: the lowest gains; the first measurement: what fits, at once.
        assert_eq!(s.update(0, None), None);
        assert_eq!(*s.internal(), Vector6::repeat(0.1));
        assert_eq!(s.update(0, Some(0.0006)), None);
        assert_eq!(*s.internal(), Vector6::repeat(1.0));
        // 10 ms of loop delay: f_y may keep 0.7 × 4.66 / 10 = 0.326 of its bandwidth.
        let mut last = 1.0;
        for k in 1..=1000 {
            assert_eq!(s.update(k * ms, Some(0.010)), None);
            let now = s.internal()[1];
            assert!(now <= last && last - now < 0.03, "a smooth lowering");
            last = now;
        }
        assert!((s.internal()[1] - 0.7 * 4.66e-3 / 0.010).abs() < 1e-3);
        assert_eq!(s.absolute()[0], 1.0, "the absolute loop's 32 ms still fit");
        // Recovered: back up to nominal, slower than it came down.
        for k in 1001..=1100 {
            s.update(k * ms, Some(0.0006));
        }
        let after_100ms = s.internal()[1];
        assert!(after_100ms < 0.5, "raised slowly: {after_100ms}");
        for k in 1101..=8000 {
            s.update(k * ms, Some(0.0006));
        }
        assert!((s.internal()[1] - 1.0).abs() < 1e-3);
        // A delay that not even the minimum fits: reported after trip_after (0.2 s).
        let t0 = 8001 * ms;
        let mut reported = None;
        for k in 0..300 {
            if let Some(d) = s.update(t0 + k * ms, Some(0.5)) {
                reported.get_or_insert(k);
                assert_eq!(d, 0.5);
            }
        }
        assert_eq!(reported, Some(200));
        assert!(s.internal().iter().all(|x| *x >= 0.1 - 1e-12));
        let bad = ScheduleConfig {
            min_scale: 0.0,
            ..ScheduleConfig::default()
        };
        assert_eq!(bad.check().unwrap_err().field, "schedule.min_scale");
    }
}
