//! The out-of-process boundary's own messages, through `ZenohDriver`: samples taken,
//! a robot-side fault reported while the driver reports it and cleared when it stops,
//! the recovery asked once with the next torques, torques in order.

use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

use coop_hardware::{Driver, FaultKind};
use coop_nodes::driver::ZenohDriver;
use coop_protocol::sim_io::{SimFault, SimSensors, SimTorque};
use coop_protocol::wire::{decode_any, encode};
use zenoh::Wait;

use crate::common::{free_endpoint, peer_session};

#[test]
fn the_zenoh_driver_passes_samples_faults_and_recoveries() {
    let endpoint = free_endpoint();
    let robot = peer_session(Some(&endpoint), &[]);
    let agent = peer_session(None, &[&endpoint]);
    let (sensors, torque) = ("coop/zd/sim/arm/0/sensors", "coop/zd/sim/arm/0/torque");
    let taken: Arc<Mutex<Vec<SimTorque>>> = Arc::default();
    let sink = taken.clone();
    let _torques = robot
        .declare_subscriber(torque)
        .callback(move |s| {
            sink.lock()
                .unwrap()
                .push(decode_any(&s.payload().to_bytes()).unwrap())
        })
        .wait()
        .unwrap();
    let mut driver = ZenohDriver::new(&agent, 0, sensors, torque, 1000.0).unwrap();
    let (tx, rx) = mpsc::channel();
    driver
        .start(Box::new(move || {
            let _ = tx.send(());
        }))
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut buf = Vec::new();
    let mut tell = |fault: Option<SimFault>| {
        let s = SimSensors {
            arm: 0,
            time_ns: 1,
            q: vec![0.1; 6],
            qd: vec![],
            wrench: [0.0; 6],
            fault,
        };
        encode(&s, &mut buf);
        robot.put(sensors, buf.clone()).wait().unwrap();
        rx.recv_timeout(Duration::from_secs(5))
            .expect("the sample woke the agent");
    };
    tell(None);
    let s = driver.take_sample().expect("a sample");
    assert_eq!((s.q.len(), s.qd.len()), (6, 0));
    assert!(driver.fault().is_none());
    tell(Some(SimFault {
        kind: "collision".into(),
        detail: "joint_reflex".into(),
    }));
    let f = driver
        .fault()
        .expect("the fault, while the driver reports it");
    assert_eq!(
        (f.kind, f.detail.as_str()),
        (FaultKind::Collision, "joint_reflex")
    );
    driver.recover().unwrap();
    driver.apply(&[1.0; 6]).unwrap();
    driver.apply(&[2.0; 6]).unwrap();
    tell(None);
    assert!(
        driver.fault().is_none(),
        "cleared when the driver stops reporting it"
    );
    std::thread::sleep(Duration::from_millis(300));
    let t = taken.lock().unwrap();
    assert_eq!(t.len(), 2, "{t:?}");
    assert_eq!((t[0].seq, t[0].recover, t[0].tau[0]), (1, true, 1.0));
    assert_eq!((t[1].seq, t[1].recover, t[1].tau[0]), (2, false, 2.0));
}
