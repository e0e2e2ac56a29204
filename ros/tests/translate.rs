//! The cell as ROS messages: the frame tree puts each tool where the arm model's
//! forward kinematics puts it (and the wrench frame there, with the world's axes);
//! the wrenches, joint names and diagnostics say what the status says; goal poses
//! outside the world frame or not finite are refused with the reason.

use arm_dynamics::ArmDynamics;
use coop_protocol::task::Phase;
use coop_protocol::{AgentMode, ArmStatus, CellMode, CoordinatorStatus, LinkStatus, Pose};
use coop_ros::msgs::{DiagnosticStatus, Header, PoseStamped, Quaternion};
use coop_ros::translate::{GoalError, frame, goal_task, world_pose, wrench_frame};
use coop_scene::CellGeometry;
use nalgebra::Isometry3;

fn cell() -> CellGeometry {
    let s =
        coop_scenario::Scenario::load(coop_testkit::paths::scenario("two-arm-pick-place")).unwrap();
    CellGeometry::from_scenario(&s)
}

fn status(cell: &CellGeometry, right_alive: bool) -> CoordinatorStatus {
    let pose = Pose::from_isometry(&Isometry3::translation(0.3, 0.0, 0.35));
    let q = [0.3, -1.2, 1.4, -0.4, 1.3, 0.2];
    CoordinatorStatus {
        version: coop_protocol::PROTOCOL_VERSION,
        time_ns: 1,
        task_time: 2.5,
        mode: if right_alive {
            CellMode::Running
        } else {
            CellMode::Holding
        },
        holds: 0,
        links: (0..2)
            .map(|i| LinkStatus {
                alive: i == 0 || right_alive,
                age_ns: 1_000_000,
                rtt_ns: 212_000.0,
                validity_ns: 3_000_000,
            })
            .collect(),
        absolute_pose: pose,
        reference_pose: pose,
        e_a: [0.0; 6],
        v_a: [0.0; 6],
        y: Vec::new(),
        h_r_object: vec![[0.0, -19.5, 0.0, 0.0, 0.0, 0.1]],
        h_r_desired: vec![[0.0, -20.0, 0.0, 0.0, 0.0, 0.0]],
        alpha: Vec::new(),
        traffic: Default::default(),
        trip: None,
        hold: None,
        phase: Phase::Carry,
        task: None,
        gains: None,
        clearance: None,
        calibration: None,
        arms: cell
            .arms
            .iter()
            .enumerate()
            .map(|(i, _)| {
                (i == 0 || right_alive).then(|| ArmStatus {
                    q: q.to_vec(),
                    wrench: [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
                    mode: AgentMode::Following,
                    pose: None,
                })
            })
            .collect(),
    }
}

#[test]
fn tools_sit_where_forward_kinematics_puts_them() {
    let cell = cell();
    let s = status(&cell, true);
    let f = frame(&cell, &s, None, 5_000_000_123);
    for (i, arm) in cell.arms.iter().enumerate() {
        let mut d = ArmDynamics::new(arm.model.clone());
        let q = &s.arms[i].as_ref().unwrap().q;
        d.update(q, &vec![0.0; q.len()]).unwrap();
        let tool = world_pose(&f.tf.transforms, &format!("{}/tool", arm.name)).unwrap();
        assert!((tool.translation.vector - d.tip_pose().translation.vector).norm() < 1e-9);
        assert!(tool.rotation.angle_to(&d.tip_pose().rotation) < 1e-9);
        // The wrench frame: at the tool, the world's axes.
        let w = world_pose(&f.tf.transforms, &wrench_frame(&arm.name)).unwrap();
        assert!((w.translation.vector - tool.translation.vector).norm() < 1e-12);
        assert!(w.rotation.angle() < 1e-12);
        let ws = f.wrenches[i].as_ref().unwrap();
        assert_eq!(ws.header.frame_id, wrench_frame(&arm.name));
        assert_eq!((ws.wrench.force.z, ws.wrench.torque.x), (3.0, 0.1));
        let js = f.joints[i].as_ref().unwrap();
        assert_eq!(js.name[0], format!("{}/shoulder_pan_joint", arm.name));
        assert_eq!(&js.position, q);
        assert_eq!((js.header.stamp.sec, js.header.stamp.nanosec), (5, 123));
    }
    assert_eq!(f.internal.len(), 1);
    assert_eq!(f.internal[0].0.header.frame_id, "object/estimated");
    assert_eq!(f.internal[0].0.wrench.force.y, -19.5);
    assert_eq!(f.internal[0].1.wrench.force.y, -20.0);
}

#[test]
fn diagnostics_say_what_is_wrong() {
    let cell = cell();
    let running = frame(&cell, &status(&cell, true), None, 0).diagnostics;
    assert_eq!(running.status.len(), 3);
    assert!(
        running
            .status
            .iter()
            .all(|s| s.level == DiagnosticStatus::OK)
    );
    let holding = frame(&cell, &status(&cell, false), None, 0);
    let d = &holding.diagnostics.status;
    assert_eq!(
        (d[0].level, d[0].message.as_str()),
        (DiagnosticStatus::WARN, "holding")
    );
    assert_eq!(
        (d[2].level, d[2].message.as_str()),
        (DiagnosticStatus::ERROR, "not heard from")
    );
    // An arm not heard from has no joint state, no wrench, no chain.
    assert!(holding.joints[1].is_none() && holding.wrenches[1].is_none());
    assert!(world_pose(&holding.tf.transforms, "right/tool").is_none());
}

fn goal(frame: &str, w: f64) -> PoseStamped {
    let mut g = PoseStamped {
        header: Header {
            frame_id: frame.into(),
            ..Default::default()
        },
        ..Default::default()
    };
    g.pose.position.x = 0.45;
    g.pose.position.z = 0.35;
    g.pose.orientation = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w,
    };
    g
}

#[test]
fn goals_become_carries_or_are_refused_with_the_reason() {
    let t = goal_task(&goal("world", 2.0)).unwrap();
    assert_eq!(t.carry.len(), 1);
    assert_eq!(t.carry[0].position, [0.45, 0.0, 0.35]);
    // Normalised, scalar first.
    assert_eq!(t.carry[0].orientation, [1.0, 0.0, 0.0, 0.0]);
    assert!(t.place && t.pick.is_none());
    assert!(goal_task(&goal("", 1.0)).is_ok());
    assert_eq!(
        goal_task(&goal("left/tool", 1.0)),
        Err(GoalError::Frame("left/tool".into()))
    );
    assert_eq!(goal_task(&goal("world", 0.0)), Err(GoalError::NotFinite));
    let mut nan = goal("world", 1.0);
    nan.pose.position.y = f64::NAN;
    assert_eq!(goal_task(&nan), Err(GoalError::NotFinite));
    assert!(
        GoalError::Frame("x".into())
            .to_string()
            .contains("only \"world\"")
    );
}
