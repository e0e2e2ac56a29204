//! The arm's sensors as the agent sees them: joint encoders (noise, a resolution,
//! with or without velocities) and a wrist force/torque sensor between the flange and
//! the tool. It reads the grasp spring's wrench in the end-effector frame, with an
//! optional first-order low-pass, a constant bias, a drifting zero (random walk),
//! noise and, with `tool_weight`, the tool's own weight.

use nalgebra::Vector6;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::scenario::SensorToml;
use crate::world::World;

/// One sensor reading of arm i.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    /// Measured joint positions.
    pub q: Vec<f64>,
    /// Measured joint velocities (empty: the arm measures none).
    pub qd: Vec<f64>,
    /// Measured wrench on the end-effector, end-effector frame.
    pub wrench: [f64; 6],
}

/// Sensor models of all arms.
#[derive(Debug, Clone)]
pub struct Sensors {
    spec: SensorToml,
    filtered: Vec<Vector6<f64>>,
    alpha: f64,
    rng: ChaCha8Rng,
    readings: Vec<Reading>,
    /// The drifting part of each wrist sensor's zero, and when it last moved.
    drift: Vec<(Vector6<f64>, u64)>,
}

fn noise(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        Normal::new(0.0, sigma).expect("σ ≥ 0").sample(rng)
    } else {
        0.0
    }
}

/// The tool's weight as a wrist sensor under it reads it (tip frame, about the tip).
/// Written here apart from the agent's compensation (`arm_agent::estimation::
/// tool_weight`) on purpose: the plant's sensor must not share the code that cancels
/// it, or a mistake in one would cancel in the other.
pub fn tool_reading(world: &World, i: usize) -> Vector6<f64> {
    let arm = &world.arms[i];
    let Some(tool) = &arm.tool else {
        return Vector6::zeros();
    };
    let r = world.arm_dynamics(i).tip_pose().rotation;
    let f = r.inverse() * (world.gravity * tool.mass);
    let m = tool.com.cross(&f);
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

impl Sensors {
    /// Sensors for the arms of `world`, seeded.
    pub fn new(spec: SensorToml, world: &World, physics_step: f64, seed: u64) -> Self {
        let alpha = if spec.force_lowpass_hz > 0.0 {
            let tau = 1.0 / (std::f64::consts::TAU * spec.force_lowpass_hz);
            physics_step / (tau + physics_step)
        } else {
            1.0
        };
        let k = world.arms.len();
        Self {
            filtered: (0..k).map(|i| world.tip_frame_wrench(i)).collect(),
            alpha,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5e45_0125),
            readings: world
                .arms
                .iter()
                .map(|a| Reading {
                    q: vec![0.0; a.q.len()],
                    qd: if spec.joint_velocity {
                        vec![0.0; a.q.len()]
                    } else {
                        Vec::new()
                    },
                    wrench: [0.0; 6],
                })
                .collect(),
            drift: vec![(Vector6::zeros(), world.time_ns()); k],
            spec,
        }
    }

    /// Advances the wrist sensors' low-pass filters by one physics step.
    pub fn track(&mut self, world: &World) {
        if self.alpha < 1.0 {
            for (i, f) in self.filtered.iter_mut().enumerate() {
                *f += (world.tip_frame_wrench(i) - *f) * self.alpha;
            }
        }
    }

    /// Arm i's wrist sensor's true zero now: its bias plus its drift (tip frame).
    pub fn zero(&self, i: usize) -> Vector6<f64> {
        Vector6::from_column_slice(&self.spec.force_bias) + self.drift(i)
    }

    /// The drifting part of arm i's wrist sensor zero (tip frame).
    pub fn drift(&self, i: usize) -> &Vector6<f64> {
        &self.drift[i].0
    }

    /// Samples arm i's sensors now.
    pub fn read(&mut self, i: usize, world: &World) -> &Reading {
        let arm = &world.arms[i];
        let mut wrench = if self.alpha < 1.0 {
            self.filtered[i]
        } else {
            world.tip_frame_wrench(i)
        };
        if self.spec.tool_weight {
            wrench += tool_reading(world, i);
        }
        let s = &self.spec;
        let (drift, since) = &mut self.drift[i];
        if s.force_drift.iter().any(|d| *d > 0.0) {
            let dt = world.time_ns().saturating_sub(*since) as f64 * 1e-9;
            for c in 0..6 {
                let rate = s.force_drift[c / 3];
                drift[c] += noise(&mut self.rng, rate * dt.sqrt());
            }
        }
        *since = world.time_ns();
        let r = &mut self.readings[i];
        for k in 0..arm.q.len() {
            let q = arm.q[k] + noise(&mut self.rng, s.encoder_noise);
            r.q[k] = if s.encoder_resolution > 0.0 {
                (q / s.encoder_resolution).round() * s.encoder_resolution
            } else {
                q
            };
            if let Some(v) = r.qd.get_mut(k) {
                *v = arm.qd[k] + noise(&mut self.rng, s.velocity_noise);
            }
        }
        for c in 0..6 {
            let sigma = s.force_noise[c / 3];
            r.wrench[c] = wrench[c] + s.force_bias[c] + drift[c] + noise(&mut self.rng, sigma);
        }
        &self.readings[i]
    }
}
