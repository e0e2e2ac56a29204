//! The wrist estimator (`coop_calibration::wrist`) against the world's own sensor
//! model: two-arm-real's wrist sensor (bias, random-walk drift, white noise, a
//! 100 Hz low-pass, the gripper's weight in the reading, 19-bit encoders) under a
//! gripper 15 % heavier than the scenario says with its centre of mass 5 mm off.
//! The arm is held still at each of the eight wrist orientations `wrist_poses`
//! chooses (the world's brake: the controller's part — moving there and settling —
//! is the service task's), the
//! readings averaged after the low-pass settles, gravity in the sensor frame taken
//! from the controller's own forward kinematics at the encoders' angles.

use arm_dynamics::ArmDynamics;
use coop_calibration::{StaticSample, estimate_wrist, wrist_poses};
use nalgebra::{Vector3, Vector6};
use sim::scenario::imperfections::ArmErrorToml;
use sim::sensors::Sensors;
use sim::world::World;

use crate::common::scenario;

/// Settling after each move (the 100 Hz low-pass: 1.6 ms; the rest for margin), s.
const SETTLE_S: f64 = 0.2;
/// Averaging at each pose at 1 kHz, s.
const DWELL_S: f64 = 0.5;

struct Run {
    samples: Vec<StaticSample>,
    /// The sensor's true zero over the run (bias plus the drift's mean), N, N·m.
    zero: Vector6<f64>,
    /// The tool as the world has it: mass, centre of mass (tip frame).
    tool: (f64, Vector3<f64>),
}

fn measure(seed: u64) -> Run {
    let mut s = scenario("two-arm-real");
    s.seed = seed;
    s.plant.arms = vec![ArmErrorToml {
        tool_com: [0.004, -0.003, 0.002],
        ..Default::default()
    }];
    let mut world = World::new(&s);
    let mut sensors = Sensors::new(s.sensors.clone(), &world, 2e-4, seed);
    let mut fk = ArmDynamics::new(s.arms[0].model.clone());
    let steps_per_ms = (1_000_000 / world.step_ns()) as usize;
    let start = world.arms[0].q.clone();
    // The poses the procedure chooses, checked before anything moves.
    let poses = wrist_poses(&mut fk, &start, &s.gravity, [1.0; 3]).unwrap();
    assert_eq!(poses.len(), 8);
    world.arms[0].braked = true;
    let (mut samples, mut zero, mut zeros) = (Vec::new(), Vector6::zeros(), 0.0);
    for pose in poses {
        world.arms[0].q.copy_from_slice(&pose);
        let mut sum = Vector6::zeros();
        let mut q_sum = vec![0.0; start.len()];
        let (settle, dwell) = ((SETTLE_S * 1e3) as usize, (DWELL_S * 1e3) as usize);
        for ms in 0..settle + dwell {
            for _ in 0..steps_per_ms {
                world.step();
                sensors.track(&world);
            }
            let r = sensors.read(0, &world);
            if ms >= settle {
                sum += Vector6::from(r.wrench);
                for (a, q) in q_sum.iter_mut().zip(&r.q) {
                    *a += q;
                }
                zero += Vector6::from_column_slice(&s.sensors.force_bias) + sensors.drift(0);
                zeros += 1.0;
            }
        }
        // Gravity in the sensor frame from the controller's model at the encoders.
        let q: Vec<f64> = q_sum.iter().map(|v| v / dwell as f64).collect();
        fk.update_joint_space(&q, &vec![0.0; q.len()]).unwrap();
        let gravity = fk.tip_pose().rotation.inverse() * s.gravity;
        samples.push(StaticSample {
            gravity,
            wrench: sum / dwell as f64,
        });
    }
    let t = world.arms[0].tool.unwrap();
    Run {
        samples,
        zero: zero / zeros,
        tool: (t.mass, t.com),
    }
}

/// Goals: bias ≤ 0.1 N and ≤ 0.01 N·m, tool mass within 1 %, centre of mass within
/// 2 mm, from ≤ 8 poses; three seeds of the sensor's noise and drift.
#[test]
fn eight_held_poses_recover_the_sensors_bias_and_the_tool_within_the_goals() {
    for seed in [1, 2, 3] {
        let run = measure(seed);
        let e = estimate_wrist(&run.samples).unwrap();
        let d = e.bias - run.zero;
        let (df, dm) = (d.fixed_rows::<3>(0).norm(), d.fixed_rows::<3>(3).norm());
        let dmass = (e.mass - run.tool.0) / run.tool.0;
        let dcom = (e.com - run.tool.1).norm();
        println!(
            "seed {seed}: bias {df:.4} N, {dm:.5} N·m; mass {:.3} % ({:.4} kg, σ {:.4}); \
             centre of mass {:.3} mm; residual {:.4} N, {:.5} N·m; condition {:.1}",
            dmass * 100.0,
            e.mass,
            e.std.mass,
            dcom * 1e3,
            e.residual.0,
            e.residual.1,
            e.condition
        );
        assert!(
            df <= 0.1 && dm <= 0.01,
            "seed {seed}: bias off {df} N, {dm} N·m"
        );
        assert!(dmass.abs() <= 0.01, "seed {seed}: mass off {dmass}");
        assert!(dcom <= 0.002, "seed {seed}: centre of mass off {dcom} m");
    }
}

/// A pose set that never turns the tool — the arm moved along a line, the wrist
/// kept as it was — gives every reading the same gravity: the weight cannot be
/// told from the bias, and the estimator refuses rather than guess, saying so.
#[test]
fn poses_that_never_turn_the_tool_are_refused() {
    let s = scenario("two-arm-real");
    let world = World::new(&s);
    let mut fk = ArmDynamics::new(s.arms[0].model.clone());
    let start = world.arms[0].q.clone();
    let samples: Vec<StaticSample> = (0..6)
        .map(|_| {
            fk.update_joint_space(&start, &vec![0.0; start.len()])
                .unwrap();
            let gravity = fk.tip_pose().rotation.inverse() * s.gravity;
            let f = gravity * 1.15;
            StaticSample {
                gravity,
                wrench: Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0),
            }
        })
        .collect();
    let e = estimate_wrist(&samples).unwrap_err().to_string();
    assert!(
        e.contains("cannot separate") && e.contains("all the same") && e.contains("another axis"),
        "{e}"
    );
}
