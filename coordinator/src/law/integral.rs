//! Integral action on top of eq. (34): the paper's linear action has none, so any
//! constant disturbance the decoupling does not cancel (link masses off, friction,
//! a biased sensor) leaves a steady error. Two integrators:
//!
//!   α_a = v̇_ad + K_v (v_ad − v_a) + K_p e_a + **K_I ∫ e_a dt**,
//!   M α_r + D ᵃv_r = (ᵃh_r − ᵃh_rd) − **K_H ∫ (ᵃh_rd − ᵃh_r) dt**,
//!
//! per axis. Stability (exact decoupling, per axis): the absolute loop
//! s³ + K_v s² + K_p s + K_I needs K_I < K_v K_p; the internal loop on a grasp of
//! stiffness k, (2M/k) s³ + (2D/k) s² + s + K_H, needs K_H < D / M (docs/control.md).
//!
//! Anti-windup: each integral term is clamped per axis to a configured bound, and
//! is frozen while any arm reports saturated torques. The caller chooses the mode
//! each step ([`IntegralMode`]): integrate while the cell carries, freeze in holds,
//! trips and while the supports take the load, reset — a decay to zero over
//! `reset_time`, never a step — when the cooperative law is not in charge.

use nalgebra::Vector6;

pub use crate::law::config::IntegralGains;

/// What the integrators do this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntegralMode {
    /// Accumulate the errors (within the bounds).
    Integrate,
    /// Keep the terms as they are (holds, trips, saturated torques, the supports
    /// carrying the load).
    Freeze,
    /// Decay the terms to zero over `reset_time` (the cooperative law is not in
    /// charge; a new grasp starts from zero).
    #[default]
    Reset,
}

/// The integrators' state: the terms K_I ∫ e_a and, per pair, K_H ∫ e_h.
#[derive(Debug, Clone)]
pub struct IntegralAction {
    gains: [Vector6<f64>; 4],
    /// K_I and K_H as configured (`gains` holds them scaled).
    nominal: [Vector6<f64>; 2],
    reset_time: f64,
    absolute: Vector6<f64>,
    internal: Vec<Vector6<f64>>,
    mode: IntegralMode,
    dt: f64,
}

impl IntegralAction {
    /// Integrators for `pairs` internal wrenches.
    pub fn new(g: &IntegralGains, pairs: usize) -> Self {
        let gains = [g.absolute, g.internal, g.absolute_limit, g.internal_limit]
            .map(|v| Vector6::from_column_slice(&v));
        Self {
            nominal: [gains[0], gains[1]],
            gains,
            reset_time: g.reset_time,
            absolute: Vector6::zeros(),
            internal: vec![Vector6::zeros(); pairs],
            mode: IntegralMode::Reset,
            dt: 0.0,
        }
    }

    /// The mode and the time step, s, of the next control step.
    pub fn set(&mut self, mode: IntegralMode, dt: f64) {
        self.mode = mode;
        self.dt = if dt.is_finite() {
            dt.clamp(0.0, 0.01)
        } else {
            0.0
        };
    }

    /// Scales the gains with the loops' bandwidth (`schedule.rs`): K_I with σ_a³ and
    /// K_H with σ_i, which keeps K_I < K_v K_p and K_H < D/M as the loops' gains scale.
    pub fn set_scale(&mut self, absolute: &Vector6<f64>, internal: &Vector6<f64>) {
        for c in 0..6 {
            self.gains[0][c] = self.nominal[0][c] * absolute[c].powi(3);
            self.gains[1][c] = self.nominal[1][c] * internal[c];
        }
    }

    /// The mode of the last step.
    pub fn mode(&self) -> IntegralMode {
        self.mode
    }

    /// Advances the terms with this step's errors e_a and e_h = ᵃh_rd − ᵃh_r.
    pub fn update(&mut self, e_a: &Vector6<f64>, e_h: impl Iterator<Item = Vector6<f64>>) {
        let [ki, kh, la, lh] = &self.gains;
        match self.mode {
            IntegralMode::Freeze => {}
            IntegralMode::Reset => {
                let decay = (-self.dt / self.reset_time).exp();
                self.absolute *= decay;
                self.internal.iter_mut().for_each(|t| *t *= decay);
            }
            IntegralMode::Integrate => {
                let step =
                    |t: &mut Vector6<f64>, k: &Vector6<f64>, e: &Vector6<f64>, l: &Vector6<f64>| {
                        for c in 0..6 {
                            t[c] = (t[c] + k[c] * e[c] * self.dt).clamp(-l[c], l[c]);
                        }
                    };
                step(&mut self.absolute, ki, e_a, la);
                for (t, e) in self.internal.iter_mut().zip(e_h) {
                    step(t, kh, &e, lh);
                }
            }
        }
    }

    /// K_I ∫ e_a, added to α_a.
    pub fn absolute(&self) -> &Vector6<f64> {
        &self.absolute
    }

    /// K_H ∫ e_h per pair, added to the force error of the internal impedance.
    pub fn internal(&self) -> &[Vector6<f64>] {
        &self.internal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> IntegralGains {
        IntegralGains {
            absolute: [100.0; 6],
            internal: [10.0; 6],
            absolute_limit: [0.5; 6],
            internal_limit: [2.0; 6],
            reset_time: 0.1,
        }
    }

    /// Integrates with the error's sign, never past its bound, holds when frozen,
    /// and a reset decays smoothly (no step).
    #[test]
    fn integrates_within_bounds_freezes_and_resets_smoothly() {
        let mut a = IntegralAction::new(&gains(), 1);
        let e = Vector6::new(1e-3, 0.0, 0.0, 0.0, 0.0, -1e-3);
        let eh = Vector6::new(0.5, 0.0, 0.0, 0.0, 0.0, 0.0);
        a.set(IntegralMode::Integrate, 1e-3);
        for _ in 0..100 {
            a.update(&e, std::iter::once(eh));
        }
        assert!((a.absolute()[0] - 100.0 * 1e-3 * 0.1).abs() < 1e-12);
        assert!(a.absolute()[5] < 0.0);
        assert!((a.internal()[0][0] - 10.0 * 0.5 * 0.1).abs() < 1e-12);
        for _ in 0..10_000 {
            a.update(&(e * 100.0), std::iter::once(eh * 100.0));
        }
        assert_eq!(a.absolute()[0], 0.5, "clamped at its bound");
        assert_eq!(a.internal()[0][0], 2.0);
        a.set(IntegralMode::Freeze, 1e-3);
        a.update(&(e * 1e6), std::iter::once(eh * 1e6));
        assert_eq!(a.absolute()[0], 0.5, "frozen");
        a.set(IntegralMode::Reset, 1e-3);
        let mut last = a.absolute()[0];
        for _ in 0..1000 {
            a.update(&e, std::iter::once(eh));
            let now = a.absolute()[0];
            assert!(now < last && last - now < 0.5 * 0.011, "a smooth decay");
            last = now;
        }
        assert!(last < 0.5 * 1e-4);
    }

    #[test]
    fn unstable_gains_are_refused_by_name() {
        let g = crate::law::config::Gains::critically_damped(20.0, [8.0; 6], [400.0; 6]);
        assert!(gains().check(&g).is_ok());
        let mut bad = gains();
        bad.absolute[2] = 20_000.0;
        assert_eq!(bad.check(&g).unwrap_err().field, "integral.absolute[2]");
        let mut bad = gains();
        bad.internal[4] = 60.0;
        assert_eq!(bad.check(&g).unwrap_err().field, "integral.internal[4]");
        let mut bad = gains();
        bad.reset_time = 0.0;
        assert_eq!(bad.check(&g).unwrap_err().field, "integral.reset_time");
    }
}
