//! The arm's sensors as the agent sees them: joint encoders with optional noise, and
//! a wrist force/torque sensor that reads the grasp spring's wrench in the
//! end-effector frame, with optional first-order low-pass, bias and noise.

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
    /// Measured joint velocities.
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
}

fn noise(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        Normal::new(0.0, sigma).expect("σ ≥ 0").sample(rng)
    } else {
        0.0
    }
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
                    qd: vec![0.0; a.q.len()],
                    wrench: [0.0; 6],
                })
                .collect(),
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

    /// Samples arm i's sensors now.
    pub fn read(&mut self, i: usize, world: &World) -> &Reading {
        let arm = &world.arms[i];
        let wrench = if self.alpha < 1.0 {
            self.filtered[i]
        } else {
            world.tip_frame_wrench(i)
        };
        let s = &self.spec;
        let r = &mut self.readings[i];
        for k in 0..arm.q.len() {
            r.q[k] = arm.q[k] + noise(&mut self.rng, s.encoder_noise);
            r.qd[k] = arm.qd[k] + noise(&mut self.rng, s.velocity_noise);
        }
        for c in 0..6 {
            let sigma = if c < 3 {
                s.force_noise[0]
            } else {
                s.force_noise[1]
            };
            r.wrench[c] = wrench[c] + s.force_bias[c] + noise(&mut self.rng, sigma);
        }
        &self.readings[i]
    }
}
