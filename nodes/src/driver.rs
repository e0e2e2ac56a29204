//! The hardware interface of one arm as an agent sees it, and the shipped
//! implementation: the simulated arm served by `sim world` over Zenoh. A driver for a
//! real robot implements [`Driver`] over the vendor's interface.

use std::time::Duration;

use coop_protocol::sim_io::{SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, encode};
use zenoh::Wait;

/// One sample of an arm: joint positions, joint velocities, and the wrist wrench
/// `[f; m]` on the end-effector in the end-effector frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSample {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Wrist wrench, end-effector frame.
    pub wrench: [f64; 6],
}

/// The hardware interface of one arm.
pub trait Driver {
    /// Waits for the arm's next sample (it paces the agent). `None` on timeout.
    fn next_sample(&mut self, timeout: Duration) -> anyhow::Result<Option<ArmSample>>;
    /// Applies joint torques until the next call.
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()>;
}

type Fifo = zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>;

/// The simulated arm, served by `sim world` over Zenoh.
pub struct SimDriver<'a> {
    arm: u16,
    sensors: zenoh::pubsub::Subscriber<Fifo>,
    torque: zenoh::pubsub::Publisher<'a>,
    seq: u64,
    buf: Vec<u8>,
}

impl<'a> SimDriver<'a> {
    /// Subscribes to arm `arm`'s sensors and declares its torque publisher.
    pub fn new(
        session: &'a zenoh::Session,
        arm: u16,
        sensor_key: &'a str,
        torque_key: &'a str,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            arm,
            sensors: session
                .declare_subscriber(sensor_key)
                .wait()
                .map_err(|e| anyhow::anyhow!("subscribing to {sensor_key}: {e}"))?,
            torque: coop_link::control_publisher(session, torque_key)?,
            seq: 0,
            buf: Vec::new(),
        })
    }
}

impl Driver for SimDriver<'_> {
    fn next_sample(&mut self, timeout: Duration) -> anyhow::Result<Option<ArmSample>> {
        let Some(mut sample) = self
            .sensors
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("{e}"))?
        else {
            return Ok(None);
        };
        // Only the newest sample matters.
        while let Ok(Some(newer)) = self.sensors.try_recv() {
            sample = newer;
        }
        let s: SimSensors = decode_any(&sample.payload().to_bytes())?;
        Ok(Some(ArmSample {
            q: s.q,
            qd: s.qd,
            wrench: s.wrench,
        }))
    }

    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        self.seq += 1;
        encode(
            &SimTorque {
                arm: self.arm,
                seq: self.seq,
                tau: tau.to_vec(),
            },
            &mut self.buf,
        );
        self.torque
            .put(self.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("sending torques: {e}"))
    }
}
