//! The out-of-process hardware boundary: a driver in another process (`sim world`,
//! the Python example in `examples/python-driver/`, a vendor bridge in any language)
//! publishes an arm's [`SimSensors`] on `<prefix>/<cell>/sim/arm/<i>/sensors` and
//! takes its [`SimTorque`] from `…/torque`. [`ZenohDriver`] is the agent's side of
//! it, one [`Driver`] among the others (`docs/hardware.md`).

use std::sync::{Arc, Mutex};

use coop_hardware::{
    ArmSample, Driver, DriverInfo, FaultKind, Gravity, GripperCommand, RobotFault, Wake, WrenchFrom,
};
use coop_protocol::sim_io::{SimFault, SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, encode};
use zenoh::Wait;

/// What the sensor subscription hands the agent: the newest sample, and the fault
/// the newest message reported.
#[derive(Default)]
struct Inbox {
    sample: Option<ArmSample>,
    fault: Option<SimFault>,
}

/// An arm served over Zenoh by another process.
pub struct ZenohDriver<'a> {
    arm: u16,
    info: DriverInfo,
    session: &'a zenoh::Session,
    sensor_key: String,
    sensors: Option<zenoh::pubsub::Subscriber<()>>,
    inbox: Arc<Mutex<Inbox>>,
    torque: zenoh::pubsub::Publisher<'a>,
    seq: u64,
    buf: Vec<u8>,
    /// The gripper change to send with the next torques.
    gripper: GripperCommand,
    /// A recovery to ask for with the next torques.
    recover: bool,
}

impl<'a> ZenohDriver<'a> {
    /// Arm `arm`'s sensors on `sensor_key`, its torques on `torque_key`; `rate_hz` is
    /// the scenario's control rate (the other process paces it).
    pub fn new(
        session: &'a zenoh::Session,
        arm: u16,
        sensor_key: &str,
        torque_key: &'a str,
        rate_hz: f64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            arm,
            info: DriverInfo {
                name: format!("Zenoh driver on {sensor_key}"),
                rate_hz,
                wrench: WrenchFrom::WristSensor,
                gravity: Gravity::InTorques,
                description: None,
            },
            session,
            sensor_key: sensor_key.into(),
            sensors: None,
            inbox: Arc::new(Mutex::new(Inbox::default())),
            torque: coop_link::control_publisher(session, torque_key)?,
            seq: 0,
            buf: Vec::new(),
            gripper: GripperCommand::Keep,
            recover: false,
        })
    }
}

fn robot_fault(f: &SimFault) -> RobotFault {
    RobotFault {
        kind: FaultKind::from_name(&f.kind),
        detail: f.detail.clone(),
    }
}

impl Driver for ZenohDriver<'_> {
    fn info(&self) -> &DriverInfo {
        &self.info
    }

    fn start(&mut self, wake: Wake) -> anyhow::Result<()> {
        let inbox = self.inbox.clone();
        let key = self.sensor_key.clone();
        let sub = self
            .session
            .declare_subscriber(&key)
            .callback(move |sample| {
                // The driver's own messages; one that does not decode is dropped here
                // (the agent would refuse its wrench anyway).
                if let Ok(s) = decode_any::<SimSensors>(&sample.payload().to_bytes()) {
                    let mut inbox = inbox.lock().unwrap_or_else(|p| p.into_inner());
                    inbox.fault = s.fault;
                    inbox.sample = Some(ArmSample {
                        q: s.q,
                        qd: s.qd,
                        wrench: s.wrench,
                    });
                    drop(inbox);
                    wake();
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        self.sensors = Some(sub);
        Ok(())
    }

    fn take_sample(&mut self) -> Option<ArmSample> {
        self.inbox
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .sample
            .take()
    }

    fn fault(&mut self) -> Option<RobotFault> {
        let inbox = self.inbox.lock().unwrap_or_else(|p| p.into_inner());
        inbox.fault.as_ref().map(robot_fault)
    }

    fn recover(&mut self) -> anyhow::Result<()> {
        self.recover = true;
        Ok(())
    }

    fn set_gripper(&mut self, command: GripperCommand) -> anyhow::Result<()> {
        // The other process takes the gripper with the torques.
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
                recover: std::mem::take(&mut self.recover),
            },
            &mut self.buf,
        );
        self.torque
            .put(self.buf.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("sending torques: {e}"))
    }
}
