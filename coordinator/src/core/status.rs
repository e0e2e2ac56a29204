//! The coordinator's status message: what it publishes for people and recorders (mode,
//! task time, links, errors, the cooperative state), built from the core's parts.

use coop_protocol::{ArmStatus, CoordinatorStatus, LinkStatus, PROTOCOL_VERSION, Pose};
use nalgebra::{Isometry3, Vector6};

use crate::core::arms::Arm;
use crate::core::supervisor::Supervisor;
use crate::law::control_law::Controller;

/// The status at `now_ns` (it allocates; `traffic` is the shell's to fill).
pub fn status(
    now_ns: u64,
    supervisor: &Supervisor,
    controller: &Controller,
    arms: &[Arm],
) -> CoordinatorStatus {
    let r = supervisor.reference();
    let blocks = |v: &[Vector6<f64>]| v.iter().map(|b| (*b).into()).collect();
    CoordinatorStatus {
        version: PROTOCOL_VERSION,
        time_ns: now_ns,
        task_time: supervisor.task_time(),
        mode: supervisor.mode(),
        trip: supervisor.trip().map(|(_, r)| r.to_string()),
        hold: None,
        phase: coop_protocol::task::Phase::Carry,
        task: None,
        holds: supervisor.holds(),
        links: arms
            .iter()
            .map(|a| LinkStatus {
                age_ns: a.link.age_at(now_ns),
                rtt_ns: a.link.rtt_ns.unwrap_or(-1.0),
                alive: a.link.alive,
                validity_ns: a.validity_ns,
            })
            .collect(),
        absolute_pose: Pose::from_isometry(controller.state().absolute_pose()),
        reference_pose: Pose::from_isometry(&Isometry3::from_parts(
            r.position.into(),
            r.orientation,
        )),
        e_a: (*controller.absolute_error()).into(),
        v_a: (*controller.state().v_a()).into(),
        y: blocks(controller.state().y()),
        h_r_object: blocks(controller.state().h_r_object()),
        h_r_desired: blocks(&r.internal),
        alpha: blocks(controller.alpha()),
        traffic: Default::default(),
        gains: None,
        arms: arms
            .iter()
            .map(|a| {
                a.latest.as_ref().map(|s| ArmStatus {
                    q: s.q.clone(),
                    wrench: s.wrench,
                    mode: s.mode,
                    pose: Some(s.pose),
                })
            })
            .collect(),
        clearance: None,
        calibration: None,
    }
}
