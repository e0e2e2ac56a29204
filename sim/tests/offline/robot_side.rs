//! The robot side of each agent in simulated time: `sim run` drives every agent
//! through a simulated `coop_hardware::Driver` (`sim::sim_arm::SimArm`), so a robot
//! that compensates gravity itself and a robot that stops itself on a fault run as
//! they would on hardware.

use coop_protocol::{AgentMode, CellMode};
use sim::scenario::RobotFaultToml;
use sim::{ClosedLoop, NoObserver, Scenario};

use crate::common::scenario;

fn run(s: &Scenario) -> (ClosedLoop, sim::Metrics) {
    sim::run(s, &mut NoObserver).unwrap()
}

#[test]
fn a_robot_that_compensates_gravity_itself_is_sent_the_torques_less_its_gravity_and_carries_alike()
{
    let s = scenario("two-arm-carry");
    let (_, m0) = run(&s);
    let mut by_robot = s.clone();
    by_robot.plant.gravity_by_robot = true;
    let mut cl = ClosedLoop::new(&by_robot).unwrap();
    let mut largest_g = 0.0_f64;
    for _ in 0..by_robot.cycles() {
        // What the robot is sent is the agent's torque less the robot's g(q) at the
        // sample: checked at the cycle's start, before the world moves.
        cl.cycle(&mut NoObserver).unwrap();
        for (i, a) in cl.agents.iter().enumerate() {
            let (tau, sent) = (a.last_torques(), &cl.world.arms[i].tau_command);
            let g = cl.world.arm_dynamics(i).gravity_torques();
            for j in 0..tau.len() {
                largest_g = largest_g.max((tau[j] - sent[j]).abs());
                // g moves with q over one period: within 1 % of it, or 0.05 N·m.
                let tol = 0.05 + 0.01 * g[j].abs();
                assert!(
                    (tau[j] - sent[j] - g[j]).abs() < tol,
                    "arm {i} joint {j}: τ {} sent {} g {}",
                    tau[j],
                    sent[j],
                    g[j]
                );
            }
        }
    }
    // The robot's own compensation is not zero: the arms carry their links' weight.
    assert!(largest_g > 10.0, "largest g(q) {largest_g} N·m");
    let m1 = cl.metrics(0.0);
    println!(
        "in the torques: {:.4} mm, {:.4} N; by the robot: {:.4} mm, {:.4} N",
        m0.absolute_position_rms_m * 1e3,
        m0.internal_force_rms_n,
        m1.absolute_position_rms_m * 1e3,
        m1.internal_force_rms_n
    );
    assert!(m1.trip.is_none(), "{:?}", m1.trip);
    // The same carry within 5 % (+ 10 µm, 0.05 N): the robot adds g at its own rate.
    assert!(m1.absolute_position_rms_m < 1.05 * m0.absolute_position_rms_m + 1e-5);
    assert!(m1.internal_force_rms_n < 1.05 * m0.internal_force_rms_n + 0.05);
}

#[test]
fn a_robot_fault_holds_the_cell_until_the_operator_releases_the_stop_and_the_robot_recovers() {
    let mut s = scenario("two-arm-carry");
    s.plant.robot_faults = vec![RobotFaultToml {
        arm: 0,
        at: 2.0,
        kind: "collision".into(),
        detail: "cartesian_reflex".into(),
    }];
    let mut cl = ClosedLoop::new(&s).unwrap();
    let period = s.control_period_ns;
    let cycles_to = |t: f64| (t * 1e9) as u64 / period;
    while cl.time_ns() < 2_000_000_000 {
        cl.cycle(&mut NoObserver).unwrap();
    }
    assert_eq!(cl.coordinator.mode(), CellMode::Running);
    let z_before = cl.world.object.pose.translation.z;
    for _ in 0..cycles_to(0.1) {
        cl.cycle(&mut NoObserver).unwrap();
    }
    // The robot stopped itself: on its brakes, its agent safe and saying why, the
    // cell holding on that arm.
    assert!(cl.agents[0].driver().faulted());
    assert!(cl.world.arms[0].braked);
    assert_eq!(cl.agents[0].mode(), AgentMode::Safe);
    let fault = cl.agents[0].state().health.robot_fault.clone();
    assert!(
        fault
            .as_deref()
            .is_some_and(|f| f.contains("cartesian_reflex")),
        "{fault:?}"
    );
    assert_eq!(cl.coordinator.mode(), CellMode::Holding);
    let why = cl.coordinator.hold_reason().unwrap_or_default();
    assert!(why.contains("arm 0"), "{why}");
    // It stays so: no recovery without the operator.
    for _ in 0..cycles_to(0.5) {
        cl.cycle(&mut NoObserver).unwrap();
    }
    assert!(cl.agents[0].driver().faulted());
    assert_eq!(cl.agents[0].driver().recoveries(), 0);
    assert_eq!(cl.coordinator.mode(), CellMode::Holding);
    let sag = (cl.world.object.pose.translation.z - z_before).abs();
    assert!(sag < 2e-3, "the object moved {sag} m in the hold");
    // The operator's stop and release: the robot is asked to recover, the cell
    // resumes on the coordinator's word.
    cl.estop(true).unwrap();
    cl.cycle(&mut NoObserver).unwrap();
    cl.estop(false).unwrap();
    assert_eq!(cl.agents[0].driver().recoveries(), 1);
    assert!(!cl.agents[0].driver().faulted());
    assert_eq!(cl.agents[1].driver().recoveries(), 0, "arm 1 had no fault");
    for _ in 0..cycles_to(1.0) {
        cl.cycle(&mut NoObserver).unwrap();
    }
    assert!(!cl.world.arms[0].braked);
    assert_eq!(cl.agents[0].state().health.robot_fault, None);
    assert_eq!(cl.coordinator.mode(), CellMode::Running);
    assert!(
        cl.agents.iter().all(|a| a.mode() == AgentMode::Following),
        "{:?}",
        cl.agents.iter().map(|a| a.mode()).collect::<Vec<_>>()
    );
    let m = cl.metrics(0.0);
    assert!(m.trip.is_none(), "{:?}", m.trip);
}

#[test]
fn the_world_over_zenoh_refuses_the_robot_sides_it_does_not_simulate() {
    let mut s = scenario("two-arm-carry");
    assert!(sim::world_node::refuse_simulated_robot_sides(&s).is_ok());
    s.plant.gravity_by_robot = true;
    let e = sim::world_node::refuse_simulated_robot_sides(&s).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("two-arm-carry.toml") && e.contains("plant.gravity_by_robot"),
        "{e}"
    );
    s.plant.gravity_by_robot = false;
    s.plant.robot_faults = vec![RobotFaultToml {
        arm: 1,
        at: 0.5,
        kind: "limit".into(),
        detail: String::new(),
    }];
    let e = sim::world_node::refuse_simulated_robot_sides(&s).unwrap_err();
    assert!(e.to_string().contains("plant.robot_faults"), "{e}");
}
