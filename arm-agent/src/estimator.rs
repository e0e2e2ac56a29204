//! The agent's estimation as one part: what it works out each cycle because a real arm
//! does not tell it, built from the pieces of `estimation.rs` — q̇ from encoders (with
//! the model's acceleration), the wrist sensor's lead, tare and tool weight, the
//! momentum observer (its residual as the contact where there is no sensor), the
//! contact through the observer's low-pass, and the joint bias (friction fed forward,
//! the unmodelled torque cancelled) — and the torque it believes reaches the links.
//! The core calls it in the order of a sample (`begin_sample`, `velocity`,
//! `wrist_wrench`, `observe`) and after each torque (`torque_applied`).

use arm_dynamics::{ArmDynamics, RigidInertia, StateError};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

use crate::estimation::{
    AppliedTorque, EstimationConfig, MomentumObserver, SensorLead, VelocityEstimator, WrenchSource,
    WristZero, tip_wrench_of,
};

/// The estimators of one agent and what they produced this cycle.
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimationConfig,
    velocity: VelocityEstimator,
    observer: Option<MomentumObserver>,
    zero: WristZero,
    lead: Option<SensorLead>,
    /// The torque applied between samples, as the observer and the velocity model
    /// integrate it.
    applied: AppliedTorque,
    /// Joint torques added to every command this cycle: friction fed forward, the
    /// observer's unmodelled torque cancelled.
    joint_bias: Vec<f64>,
    /// Jᵀh of the measured contact through the observer's low-pass.
    contact_filtered: Vec<f64>,
    /// The torque the model believes reaches the links (τ − modelled friction).
    observer_tau: Vec<f64>,
    /// The model's mean torque and joint acceleration over the last interval (for
    /// the velocity estimate).
    tau_mean: Vec<f64>,
    qdd: Vec<f64>,
}

impl Estimator {
    /// The estimators `config` switches on, for an arm of `n` joints (checked by the
    /// core's constructor).
    pub fn new(n: usize, config: EstimationConfig) -> Self {
        Self {
            velocity: VelocityEstimator::new(n, config.velocity_filter_hz),
            observer: config.observer_gain.map(|k| MomentumObserver::new(n, k)),
            zero: WristZero::new(config.tool, config.tare_filter_ns, config.wrist_bias),
            lead: config.wrist_lag_ns.map(SensorLead::new),
            applied: AppliedTorque::new(n),
            joint_bias: vec![0.0; n],
            contact_filtered: vec![0.0; n],
            observer_tau: vec![0.0; n],
            tau_mean: vec![0.0; n],
            qdd: vec![0.0; n],
            config,
        }
    }

    /// A sample arrives at `now_ns` (the last at `last_sample_ns`): the applied
    /// torque's interval closes.
    pub fn begin_sample(&mut self, now_ns: u64, last_sample_ns: Option<u64>) {
        self.applied.sample(now_ns, last_sample_ns);
    }

    /// q̇ for a sample with positions `q` only, at `now_ns`: the velocity tracker,
    /// driven by the model's acceleration over the interval that ended when asked
    /// for (`dynamics` still at the last sample's state — its workspace computes the
    /// acceleration — and `wrench` that sample's contact).
    pub fn velocity(
        &mut self,
        now_ns: u64,
        q: &[f64],
        (dynamics, wrench): (&mut ArmDynamics, &Vector6<f64>),
        sampled_before: bool,
    ) -> &[f64] {
        let accel = self.model_acceleration(dynamics, wrench, sampled_before);
        self.velocity
            .update(now_ns, q, accel.then_some(self.qdd.as_slice()));
        self.velocity.qd()
    }

    /// The last velocity update is undone (its sample was refused).
    pub fn revert_velocity(&mut self) {
        self.velocity.revert();
    }

    /// The wrist reading `raw` (tip frame) at `now_ns`, the tip at attitude `r`, in
    /// `gravity`: the sensor's lag led, its zero and the tool's weight taken out.
    pub fn wrist_wrench(
        &mut self,
        now_ns: u64,
        raw: Vector6<f64>,
        r: &UnitQuaternion<f64>,
        gravity: &Vector3<f64>,
    ) -> Vector6<f64> {
        let raw = match self.lead.as_mut() {
            Some(lead) => lead.apply(now_ns, &raw),
            None => raw,
        };
        self.zero.correct(now_ns, &raw, r, gravity)
    }

    /// After the model's update at `now_ns`: the observer's residual, the contact
    /// the agent reports (`wrench`, world frame, or the residual mapped to the tip
    /// where there is no sensor), its low-passed Jᵀh and this cycle's joint bias.
    /// Returns the contact.
    pub fn observe(
        &mut self,
        now_ns: u64,
        dynamics: &ArmDynamics,
        mut wrench: Vector6<f64>,
    ) -> Vector6<f64> {
        if let Some(o) = self.observer.as_mut() {
            o.update(now_ns, dynamics, self.applied.impulse());
            if self.config.wrench_source == WrenchSource::Observer {
                // Arms without a wrist sensor: the residual is the contact.
                if let Some(h) = tip_wrench_of(dynamics, o.residual()) {
                    wrench = h;
                }
            }
        }
        self.filter_contact(dynamics, &wrench);
        self.update_joint_bias(dynamics);
        wrench
    }

    /// The torque `tau` was applied from `now_ns` at joint rates `qd`: the model
    /// includes the configured friction, so the torque it believes reaches the links
    /// is τ minus the modelled friction, and the observer's r is only what the
    /// friction model (and the rest) does not explain.
    pub fn torque_applied(&mut self, now_ns: u64, tau: &[f64], qd: &[f64]) {
        let friction = self.config.friction.as_ref();
        for (k, t) in self.observer_tau.iter_mut().enumerate() {
            *t = tau[k] - friction.map_or(0.0, |f| f.torque(k, qd[k]));
        }
        self.applied.set(now_ns, &self.observer_tau);
    }

    /// Whether the gripper was last asked to open (or never asked).
    pub fn gripper_open(&self) -> bool {
        self.zero.gripper_open()
    }

    /// The wrist sensor's zero from now on: the calibrated `bias` under the
    /// calibrated `tool`, the gripper as it was asked; a configured tare goes on
    /// from there while the gripper is open (it follows the sensor's drift).
    pub fn believe_wrist(&mut self, tool: RigidInertia, bias: Vector6<f64>) {
        let open = self.zero.gripper_open();
        self.zero = WristZero::new(Some(tool), self.config.tare_filter_ns, Some(bias));
        self.zero.set_gripper_open(open);
    }

    /// The gripper was asked to open (`true`) or close: the tare follows only while
    /// it is open.
    pub fn set_gripper_open(&mut self, open: bool) {
        self.zero.set_gripper_open(open);
    }

    /// This cycle's joint bias.
    pub fn joint_bias(&self) -> &[f64] {
        &self.joint_bias
    }

    /// The momentum observer's residual r ≈ τ_ext (None: no observer).
    pub fn observer_residual(&self) -> Option<&[f64]> {
        self.observer.as_ref().map(MomentumObserver::residual)
    }

    /// The wrist sensor's tare offset (tip frame), once a tare has run.
    pub fn tare_offset(&self) -> Option<&Vector6<f64>> {
        self.zero.tared().then(|| self.zero.offset())
    }

    /// This cycle's joint bias: friction fed forward at the (estimated) velocity, and
    /// the observer's unmodelled torque r − Jᵀh cancelled (the measured contact is
    /// the coordinator's business, so it is taken out of the residual first).
    fn update_joint_bias(&mut self, dynamics: &ArmDynamics) {
        let e = &self.config;
        let qd = dynamics.qd();
        for (k, b) in self.joint_bias.iter_mut().enumerate() {
            *b = e.friction.as_ref().map_or(0.0, |f| f.torque(k, qd[k]));
        }
        let compensate = e.observer_compensation && e.wrench_source == WrenchSource::Sensor;
        if let (true, Some(o)) = (compensate, self.observer.as_ref()) {
            for (k, b) in self.joint_bias.iter_mut().enumerate() {
                *b -= o.residual()[k] - self.contact_filtered[k];
            }
        }
    }

    /// Jᵀh of this sample's contact wrench through the observer's own low-pass, for
    /// the unmodelled torque r − LPF(Jᵀh): r is τ_ext through that first-order
    /// low-pass, so the contact must be too, or every change of the contact wrench
    /// would look unmodelled for a few time constants. Used by the compensation and
    /// by the velocity tracker's model acceleration.
    fn filter_contact(&mut self, dynamics: &ArmDynamics, wrench: &Vector6<f64>) {
        let Some(o) = self.observer.as_ref() else {
            return;
        };
        let j = dynamics.jacobian();
        let a = o.filter_weight();
        for (k, cf) in self.contact_filtered.iter_mut().enumerate() {
            let contact = j.column(k).dot(wrench);
            *cf = if o.started_now() {
                contact
            } else {
                *cf + (contact - *cf) * a
            };
        }
    }

    /// The model's joint acceleration over the interval that just ended, into
    /// `self.qdd`: q̈ = M⁻¹(τ̄ − F̂ − c − g + Jᵀh + (r − r_h)) at the last sample's state,
    /// with τ̄ the mean applied torque and r − r_h the observer's unmodelled torque.
    /// False when it is not asked for or not known yet.
    fn model_acceleration(
        &mut self,
        dynamics: &mut ArmDynamics,
        wrench: &Vector6<f64>,
        sampled_before: bool,
    ) -> bool {
        let dt = self.applied.dt();
        if !self.config.velocity_model || dt <= 0.0 || !sampled_before {
            return false;
        }
        let impulse = self.applied.impulse();
        for (k, t) in self.tau_mean.iter_mut().enumerate() {
            *t = impulse[k] / dt;
            if let Some(o) = &self.observer {
                *t += o.residual()[k] - self.contact_filtered[k];
            }
        }
        dynamics
            .forward_dynamics(&self.tau_mean, wrench, &mut self.qdd)
            .is_ok()
    }
}

/// The tip-frame wrench `tip` in the world frame, the tip at attitude `r`; an error
/// names the first entry that is not finite.
pub fn world_wrench(
    tip: &Vector6<f64>,
    r: &UnitQuaternion<f64>,
) -> Result<Vector6<f64>, StateError> {
    let f = r * tip.fixed_rows::<3>(0);
    let m = r * tip.fixed_rows::<3>(3);
    let wrench = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
    match wrench.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, value)) => Err(StateError::NotFinite {
            what: "wrench in the world frame",
            index,
            value: *value,
        }),
        None => Ok(wrench),
    }
}
