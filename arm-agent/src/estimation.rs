//! What an agent estimates because a real arm does not tell it: joint velocities from
//! encoder positions, the unmodelled joint torques (a momentum observer), and the
//! wrist sensor's zero (tare and the tool's own weight). Each is switched on by
//! [`EstimationConfig`]; all off, the agent uses its sensors as they come. No
//! allocation after construction: these run every cycle.

use arm_dynamics::{ArmDynamics, JointFriction, RigidInertia};
use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};

/// Where the contact wrench the agent reports comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrenchSource {
    /// The wrist force/torque sensor.
    #[default]
    Sensor,
    /// The momentum observer's residual mapped to the tip, (J Jᵀ)⁻¹ J r: for arms
    /// without a wrist sensor. It contains every unmodelled torque (friction, model
    /// error), so feed friction forward.
    Observer,
}

/// The estimators and compensations of one agent (all off by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EstimationConfig {
    /// The tool (gripper) beyond the wrist sensor, in the tip frame: its weight is
    /// subtracted from every wrench sample (None: the sensor does not carry it).
    pub tool: Option<RigidInertia>,
    /// Tare: while the gripper is open (the last gripper command was `open`), the
    /// sensor's zero follows (reading − tool weight) through a low-pass of this time
    /// constant, ns; it is frozen when the gripper closes. None: no tare.
    pub tare_filter_ns: Option<u64>,
    /// Momentum observer gain K_O, 1/s (None: no observer).
    pub observer_gain: Option<f64>,
    /// Add the observer's unmodelled torque (residual minus Jᵀ h of the measured
    /// contact) to the command with the opposite sign: friction and model error
    /// cancelled at the joints. Needs the observer and `WrenchSource::Sensor`.
    pub observer_compensation: bool,
    /// The wrench the agent reports and safe mode carries.
    pub wrench_source: WrenchSource,
    /// Friction fed forward from this model, at the (estimated) joint velocity.
    pub friction: Option<JointFriction>,
    /// When a sample carries no velocities: the cut-off of the low-pass on the
    /// differentiated encoder positions, or with `velocity_model` the bandwidth of
    /// the tracking observer, Hz (0: the raw backward difference).
    pub velocity_filter_hz: f64,
    /// Estimate q̇ with the model's joint acceleration (a tracking observer) rather
    /// than by filtering differences.
    pub velocity_model: bool,
    /// The wrist sensor's known first-order lag, undone by a lead ([`SensorLead`]),
    /// ns (None: used as it comes).
    pub wrist_lag_ns: Option<u64>,
    /// The wrist sensor's bias as a wrist calibration measured it (tip frame): the
    /// zero starts at this, and a configured tare goes on from it while the gripper
    /// is open, under the measured tool (None: the tare's from zero, or none).
    pub wrist_bias: Option<Vector6<f64>>,
}

/// q̇ from encoder positions, two ways:
/// - without a model acceleration, the backward difference (q_k − q_{k−1}) / Δt
///   through a first-order low-pass of cut-off ω_f, exact for any sample interval: its
///   lag at frequency ω is ωΔt/2 (the difference) plus atan(ω/ω_f) (the filter);
/// - with the model's joint acceleration q̈ = M⁻¹(τ − c − g + Jᵀh + r) over the
///   interval, a tracking observer of bandwidth ω_f: predict q̂ and q̂̇ with q̈, correct
///   with the measured position (gains 2ω_f Δt and ω_f² Δt², a critically damped
///   error). The prediction carries the motion, so ω_f can be low enough to reject
///   the encoder's quantisation without the filter's lag (docs/control.md).
#[derive(Debug, Clone)]
pub struct VelocityEstimator {
    cutoff_rad_s: f64,
    last_q: Vec<f64>,
    qd: Vec<f64>,
    last_ns: Option<u64>,
    /// The state before the last update (a refused sample is undone).
    before: (Vec<f64>, Vec<f64>, Option<u64>),
}

impl VelocityEstimator {
    /// An estimator for `dof` joints with the cut-off `cutoff_hz` (0: unfiltered).
    pub fn new(dof: usize, cutoff_hz: f64) -> Self {
        Self {
            cutoff_rad_s: std::f64::consts::TAU * cutoff_hz,
            last_q: vec![0.0; dof],
            qd: vec![0.0; dof],
            last_ns: None,
            before: (vec![0.0; dof], vec![0.0; dof], None),
        }
    }

    /// Undoes the last update (its sample was refused).
    pub fn revert(&mut self) {
        self.last_q.copy_from_slice(&self.before.0);
        self.qd.copy_from_slice(&self.before.1);
        self.last_ns = self.before.2;
    }

    /// The estimate after the positions `q` sampled at `now_ns` (zero at the first),
    /// with the model's joint acceleration over the interval if known.
    pub fn update(&mut self, now_ns: u64, q: &[f64], accel: Option<&[f64]>) -> &[f64] {
        self.before.0.copy_from_slice(&self.last_q);
        self.before.1.copy_from_slice(&self.qd);
        self.before.2 = self.last_ns;
        match self.last_ns {
            Some(t) if now_ns > t => {
                let dt = (now_ns - t) as f64 * 1e-9;
                match accel.filter(|_| self.cutoff_rad_s > 0.0) {
                    Some(a) => self.track(dt, q, a),
                    None => self.differentiate(dt, q),
                }
            }
            Some(_) => {}
            None => self.last_q.copy_from_slice(q),
        }
        self.last_ns = Some(now_ns);
        &self.qd
    }

    fn differentiate(&mut self, dt: f64, q: &[f64]) {
        let a = if self.cutoff_rad_s > 0.0 {
            1.0 - (-self.cutoff_rad_s * dt).exp()
        } else {
            1.0
        };
        for ((v, last), q) in self.qd.iter_mut().zip(&mut self.last_q).zip(q) {
            let raw = (q - *last) / dt;
            *v += (raw - *v) * a;
            *last = *q;
        }
    }

    /// The tracking observer; `last_q` holds the position estimate here.
    fn track(&mut self, dt: f64, q: &[f64], accel: &[f64]) {
        // A discrete α–β tracker is stable for α < 2, β < 4 − 2α: keep ω Δt ≤ 0.5
        // (α ≤ 1, β ≤ 0.25) whatever the sample interval.
        let w = self.cutoff_rad_s.min(0.5 / dt);
        let (l1, l2) = (2.0 * w * dt, w * w * dt);
        for (k, (p, v)) in self.last_q.iter_mut().zip(&mut self.qd).enumerate() {
            let p_pred = *p + *v * dt + 0.5 * accel[k] * dt * dt;
            let v_pred = *v + accel[k] * dt;
            let e = q[k] - p_pred;
            *p = p_pred + l1 * e;
            *v = v_pred + l2 * e;
        }
    }

    /// The last estimate.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }
}

/// The torque the model believes reaches the links (τ minus the modelled friction),
/// integrated between samples: the time average of a torque that changed when a
/// command arrived mid-interval.
#[derive(Debug, Clone)]
pub struct AppliedTorque {
    running: Vec<f64>,
    tau: Vec<f64>,
    since_ns: Option<u64>,
    /// ∫ τ dt and the interval of the last sample.
    last: Vec<f64>,
    last_dt: f64,
}

impl AppliedTorque {
    /// For `dof` joints, starting at zero.
    pub fn new(dof: usize) -> Self {
        Self {
            running: vec![0.0; dof],
            tau: vec![0.0; dof],
            since_ns: None,
            last: vec![0.0; dof],
            last_dt: 0.0,
        }
    }

    /// The links receive `tau` from `now_ns` on.
    pub fn set(&mut self, now_ns: u64, tau: &[f64]) {
        self.accumulate(now_ns);
        self.tau.copy_from_slice(tau);
    }

    fn accumulate(&mut self, now_ns: u64) {
        if let Some(since) = self.since_ns {
            let dt = now_ns.saturating_sub(since) as f64 * 1e-9;
            self.running
                .iter_mut()
                .zip(&self.tau)
                .for_each(|(i, t)| *i += t * dt);
        }
        self.since_ns = Some(now_ns);
    }

    /// Closes the interval at a sample at `now_ns` (from the previous sample).
    pub fn sample(&mut self, now_ns: u64, previous_ns: Option<u64>) {
        self.accumulate(now_ns);
        self.last.copy_from_slice(&self.running);
        self.last_dt = previous_ns.map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.running.iter_mut().for_each(|i| *i = 0.0);
    }

    /// ∫ τ dt over the last closed interval.
    pub fn impulse(&self) -> &[f64] {
        &self.last
    }

    /// The length of the last closed interval, s (0 before two samples).
    pub fn dt(&self) -> f64 {
        self.last_dt
    }
}

/// The generalised-momentum observer (De Luca & Mattone, ICRA 2003; Haddadin, De Luca
/// & Albu-Schäffer, "Robot collisions: a survey", T-RO 2017, § IV): with p = M q̇ and
/// the plant M q̈ + c + g = τ + τ_ext,
///
///   ṗ = τ + τ_ext − (c + g) + Ṁ q̇,   r = K_O (p − p₀ − ∫ (τ − c − g + Ṁ q̇ + r) dt),
///
/// so ṙ = K_O (τ_ext − r): r is τ_ext through a first-order low-pass of bandwidth
/// K_O, with no acceleration measured. τ_ext is everything the model does not
/// explain: the contact Jᵀh, friction, model error, actuator lag. Ṁq̇ is the
/// difference of M between samples times q̇; ∫τ dt is the torque the agent applied
/// over the interval ([`AppliedTorque`]).
#[derive(Debug, Clone)]
pub struct MomentumObserver {
    gain: f64,
    started: bool,
    last_ns: u64,
    last_mass: DMatrix<f64>,
    p0: Vec<f64>,
    integral: Vec<f64>,
    residual: Vec<f64>,
    /// 1 − e^{−K_O Δt} of the last update (0 at the first).
    weight: f64,
}

impl MomentumObserver {
    /// An observer for `dof` joints with gain `gain` (1/s).
    pub fn new(dof: usize, gain: f64) -> Self {
        Self {
            gain,
            started: false,
            last_ns: 0,
            last_mass: DMatrix::zeros(dof, dof),
            p0: vec![0.0; dof],
            integral: vec![0.0; dof],
            residual: vec![0.0; dof],
            weight: 0.0,
        }
    }

    /// The weight 1 − e^{−K_O Δt} of the last update: a signal through this
    /// first-order low-pass matches the residual's lag.
    pub fn filter_weight(&self) -> f64 {
        self.weight
    }

    /// Whether the last update was the first (the observer started there).
    pub fn started_now(&self) -> bool {
        self.weight == 0.0
    }

    /// One sample at `now_ns`, with `arm` updated to it; `impulse` is ∫ τ dt since the
    /// last sample.
    pub fn update(&mut self, now_ns: u64, arm: &ArmDynamics, impulse: &[f64]) {
        let m = arm.mass_matrix();
        let (qd, c, g) = (arm.qd(), arm.coriolis_torques(), arm.gravity_torques());
        let n = self.residual.len();
        if !self.started {
            self.started = true;
            self.weight = 0.0;
            for k in 0..n {
                self.p0[k] = (0..n).map(|j| m[(k, j)] * qd[j]).sum();
                self.integral[k] = 0.0;
                self.residual[k] = 0.0;
            }
        } else {
            let dt = now_ns.saturating_sub(self.last_ns) as f64 * 1e-9;
            self.weight = 1.0 - (-self.gain * dt).exp();
            for k in 0..n {
                let mut p = 0.0;
                let mut mdot_qd = 0.0;
                for j in 0..n {
                    p += m[(k, j)] * qd[j];
                    mdot_qd += (m[(k, j)] - self.last_mass[(k, j)]) * qd[j];
                }
                self.integral[k] += impulse[k] + mdot_qd + dt * (self.residual[k] - c[k] - g[k]);
                self.residual[k] = self.gain * (p - self.p0[k] - self.integral[k]);
            }
        }
        self.last_mass.copy_from(m);
        self.last_ns = now_ns;
    }

    /// r ≈ τ_ext, the torque the model does not explain, N·m.
    pub fn residual(&self) -> &[f64] {
        &self.residual
    }
}

/// The wrench (J Jᵀ)⁻¹ J r at the tip that best explains joint torques `r` (τ = Jᵀh
/// solved in the least-squares sense; exact for six joints away from singularities).
pub fn tip_wrench_of(arm: &ArmDynamics, r: &[f64]) -> Option<Vector6<f64>> {
    let j = arm.jacobian();
    let mut jjt = Matrix6::zeros();
    let mut jr = Vector6::zeros();
    for (k, r_k) in r.iter().enumerate().take(j.ncols()) {
        let col = j.column(k);
        jjt += col * col.transpose();
        jr += col * *r_k;
    }
    jjt.lu().solve(&jr)
}

/// The tool's weight as the wrist sensor reads it: [f; m] in the tip frame, exerted on
/// the end-effector, for gravity `g` (world) and the tip's rotation `r_tip`.
pub fn tool_weight(
    tool: &RigidInertia,
    r_tip: &nalgebra::UnitQuaternion<f64>,
    g: &Vector3<f64>,
) -> Vector6<f64> {
    let f = r_tip.inverse() * (g * tool.mass);
    let m = tool.com.cross(&f);
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

/// The wrist sensor's zero: the tool's weight subtracted on every sample, the offset
/// learned while the gripper is open (tare) and frozen while it is closed.
#[derive(Debug, Clone)]
pub struct WristZero {
    tool: Option<RigidInertia>,
    filter_ns: Option<u64>,
    offset: Vector6<f64>,
    taring: bool,
    tared: bool,
    last_ns: Option<u64>,
    /// The gripper was last asked to open (or never asked: the tool is free).
    open: bool,
}

impl WristZero {
    /// The zero for `tool` with a tare low-pass of `filter_ns` (None: no tare),
    /// starting at a calibrated `bias` if there is one. With both, the tare goes on
    /// from the bias while the gripper is open: the tool is then the measured one,
    /// so what it learns is the sensor's drift since the calibration.
    pub fn new(
        tool: Option<RigidInertia>,
        filter_ns: Option<u64>,
        bias: Option<Vector6<f64>>,
    ) -> Self {
        Self {
            tool,
            filter_ns,
            offset: bias.unwrap_or_else(Vector6::zeros),
            taring: false,
            tared: bias.is_some(),
            last_ns: None,
            open: true,
        }
    }

    /// The gripper was asked to open (`true`: tare from now on) or to close (freeze).
    pub fn set_gripper_open(&mut self, open: bool) {
        self.taring = open && self.filter_ns.is_some();
        self.open = open;
    }

    /// Whether the gripper was last asked to open (or never asked).
    pub fn gripper_open(&self) -> bool {
        self.open
    }

    /// The offset learned so far (tip frame).
    pub fn offset(&self) -> &Vector6<f64> {
        &self.offset
    }

    /// Whether a tare has run.
    pub fn tared(&self) -> bool {
        self.tared
    }

    /// The corrected reading (tip frame) of `raw` at `now_ns`, tip rotation `r_tip`.
    pub fn correct(
        &mut self,
        now_ns: u64,
        raw: &Vector6<f64>,
        r_tip: &nalgebra::UnitQuaternion<f64>,
        g: &Vector3<f64>,
    ) -> Vector6<f64> {
        let weight = self
            .tool
            .as_ref()
            .map_or(Vector6::zeros(), |t| tool_weight(t, r_tip, g));
        let unloaded = raw - weight;
        if let (true, Some(tau)) = (self.taring, self.filter_ns) {
            let a = match self.last_ns {
                Some(t) if self.tared => {
                    1.0 - (-(now_ns.saturating_sub(t) as f64) / tau.max(1) as f64).exp()
                }
                _ => 1.0,
            };
            self.offset += (unloaded - self.offset) * a;
            self.tared = true;
        }
        self.last_ns = Some(now_ns);
        unloaded - self.offset
    }
}

/// The inverse of a wrist sensor's known first-order low-pass (time constant τ_s):
/// x̂ = y + τ_s ẏ, with ẏ the difference between samples through a low-pass at
/// 2.5 times the sensor's bandwidth (which bounds the noise the lead amplifies). A sensor of 100 Hz
/// bandwidth lags 1.6 ms; the decoupling cancels the measured wrench (eq. 32), so a
/// lagged wrench is a cancellation error whenever the load changes fast (the weight
/// coming onto the arms at lift-off). The lead multiplies the sensor noise by about
/// √2 τ_s/Δt: the price, measured in docs/control.md.
#[derive(Debug, Clone)]
pub struct SensorLead {
    lag_s: f64,
    last: Option<(u64, Vector6<f64>)>,
    /// ẏ through a low-pass at 2.5× the sensor's bandwidth (the lead's noise gain).
    rate: Vector6<f64>,
}

impl SensorLead {
    /// A lead for a sensor of time constant `lag_ns`.
    pub fn new(lag_ns: u64) -> Self {
        Self {
            lag_s: lag_ns as f64 * 1e-9,
            last: None,
            rate: Vector6::zeros(),
        }
    }

    /// The reading `y` at `now_ns`, its lag undone.
    pub fn apply(&mut self, now_ns: u64, y: &Vector6<f64>) -> Vector6<f64> {
        let out = match self.last {
            Some((t, prev)) if now_ns > t => {
                let dt = (now_ns - t) as f64 * 1e-9;
                let a = 1.0 - (-2.5 * dt / self.lag_s).exp();
                self.rate += ((y - prev) / dt - self.rate) * a;
                y + self.rate * self.lag_s
            }
            _ => *y,
        };
        self.last = Some((now_ns, *y));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order-lagged ramp comes back unlagged.
    #[test]
    fn the_lead_undoes_a_first_order_lag() {
        let tau = 1.6e-3;
        let mut lead = SensorLead::new(1_600_000);
        let (mut y, dt) = (0.0, 1e-5);
        let mut worst = 0.0_f64;
        for k in 1..=20_000u64 {
            let t = k as f64 * dt;
            let x = 100.0 * t; // 100 N/s
            y += (x - y) * (1.0 - (-dt / tau).exp());
            if k % 100 == 0 {
                let out = lead.apply(k * 10_000, &Vector6::repeat(y));
                if t > 0.02 {
                    worst = worst.max((out[0] - x).abs());
                }
            }
        }
        // Lagged, the reading is 0.16 N behind; the lead leaves a small residue.
        assert!(worst < 0.02, "{worst}");
    }

    #[test]
    fn velocity_estimate_follows_a_ramp_and_filters_quantisation() {
        let mut raw = VelocityEstimator::new(1, 0.0);
        let mut filtered = VelocityEstimator::new(1, 50.0);
        let res = 1e-4;
        let (mut e_raw, mut e_f) = (0.0_f64, 0.0_f64);
        for k in 0..2000u64 {
            let t = k as f64 * 1e-3;
            let q = ((0.37 * t) / res).round() * res; // 0.37 rad/s, quantised
            let v = raw.update(k * 1_000_000, &[q], None)[0];
            let w = filtered.update(k * 1_000_000, &[q], None)[0];
            if k > 500 {
                e_raw = e_raw.max((v - 0.37).abs());
                e_f = e_f.max((w - 0.37).abs());
            }
        }
        assert!(e_raw < 0.11 && e_raw > 0.05, "raw difference error {e_raw}");
        assert!(e_f < e_raw / 3.0, "filtered {e_f} against raw {e_raw}");
    }

    #[test]
    fn tool_weight_pulls_down_in_the_world() {
        let tool = RigidInertia {
            mass: 1.0,
            com: Vector3::new(0.0, 0.0, 0.05),
            inertia: nalgebra::Matrix3::identity() * 1e-3,
        };
        let g = Vector3::new(0.0, 0.0, -9.81);
        // Tip z pointing along world x: the weight is −z world = some tip axis.
        let r = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.0);
        let w = tool_weight(&tool, &r, &g);
        let f_world = r * Vector3::new(w[0], w[1], w[2]);
        assert!((f_world - g).norm() < 1e-12, "{f_world}");
        let m_world = r * Vector3::new(w[3], w[4], w[5]);
        let com_world = r * tool.com;
        assert!((m_world - com_world.cross(&g)).norm() < 1e-12);
    }
}
