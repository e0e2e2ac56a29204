//! The hardware interface of one arm as an agent sees it, and the shipped
//! implementation: the simulated arm served by `sim world` over Zenoh. A driver for a
//! real robot implements [`Driver`] over the vendor's interface.

use std::sync::{Arc, Mutex};

use coop_protocol::GripperCommand;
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

/// Called by a driver whenever a new sample is ready (from any thread).
pub type Wake = Box<dyn Fn() + Send + Sync>;

/// The hardware interface of one arm. The arm paces its agent: the agent takes each
/// sample as soon as the driver says it is ready.
pub trait Driver {
    /// Starts the arm's samples; `wake` is called each time a new one is ready.
    fn start(&mut self, wake: Wake) -> anyhow::Result<()>;
    /// The newest sample not taken yet (older ones are dropped: only the newest
    /// matters to a control loop).
    fn take_sample(&mut self) -> Option<ArmSample>;
    /// Applies joint torques until the next call.
    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()>;
    /// Opens or closes the gripper (with the next torques at the latest).
    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()>;
}

/// The simulated arm, served by `sim world` over Zenoh.
pub struct SimDriver<'a> {
    arm: u16,
    session: &'a zenoh::Session,
    sensor_key: String,
    sensors: Option<zenoh::pubsub::Subscriber<()>>,
    newest: Arc<Mutex<Option<ArmSample>>>,
    torque: zenoh::pubsub::Publisher<'a>,
    seq: u64,
    buf: Vec<u8>,
    /// The gripper change to send with the next torques.
    gripper: GripperCommand,
}

impl<'a> SimDriver<'a> {
    /// Arm `arm`'s sensors on `sensor_key`, its torques on `torque_key`.
    pub fn new(
        session: &'a zenoh::Session,
        arm: u16,
        sensor_key: &str,
        torque_key: &'a str,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            arm,
            session,
            sensor_key: sensor_key.into(),
            sensors: None,
            newest: Arc::new(Mutex::new(None)),
            torque: coop_link::control_publisher(session, torque_key)?,
            seq: 0,
            buf: Vec::new(),
            gripper: GripperCommand::Keep,
        })
    }
}

impl Driver for SimDriver<'_> {
    fn start(&mut self, wake: Wake) -> anyhow::Result<()> {
        let newest = self.newest.clone();
        let key = self.sensor_key.clone();
        let sub = self
            .session
            .declare_subscriber(&key)
            .callback(move |sample| {
                // The world's own messages; one that does not decode is dropped here
                // (the agent would refuse its wrench anyway).
                if let Ok(s) = decode_any::<SimSensors>(&sample.payload().to_bytes()) {
                    let s = ArmSample {
                        q: s.q,
                        qd: s.qd,
                        wrench: s.wrench,
                    };
                    *newest.lock().unwrap_or_else(|p| p.into_inner()) = Some(s);
                    wake();
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        self.sensors = Some(sub);
        Ok(())
    }

    fn take_sample(&mut self) -> Option<ArmSample> {
        self.newest.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()> {
        // The simulated world takes the gripper with the torques.
        self.gripper = command;
        Ok(())
    }

    fn apply(&mut self, tau: &[f64]) -> anyhow::Result<()> {
        self.seq += 1;
        encode(
            &SimTorque {
                arm: self.arm,
                seq: self.seq,
                tau: tau.to_vec(),
                gripper: std::mem::take(&mut self.gripper),
            },
            &mut self.buf,
        );
        self.torque
            .put(self.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("sending torques: {e}"))
    }
}
