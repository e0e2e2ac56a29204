//! The FR3 driver against franka-sim, a server that speaks the robot's own network
//! protocol (FCI v10) over a MuJoCo FR3: the model the robot serves is the one coop
//! computes, torque control holds and moves the arm, and the robot's reflex is
//! reported and recovered. Needs franka-sim's Python (`scripts/franka-sim-test.sh`);
//! without it each test is skipped and counted in the gate log.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use arm_dynamics::{ArmDynamics, parse_urdf};
use coop_franka::{Fr3Driver, Fr3Options, JOINTS};
use coop_hardware::Driver as _;
use coop_hardware::{ArmSample, FaultKind, Gravity, WrenchFrom};
use coop_testkit::franka_sim::FrankaSim;

/// One simulator at a time: each steps MuJoCo at 1 kHz in real time on a core of its
/// own, and a starved one misses commands as a robot would (its reflex).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The simulator (held with the lock), or `None` after logging the skip.
fn simulator(test: &str) -> Option<(std::sync::MutexGuard<'static, ()>, FrankaSim)> {
    let python = coop_testkit::franka_sim::python_or_skip(test, "FR3 driver against franka-sim")?;
    let turn = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    Some((turn, FrankaSim::start(&python, &[])))
}

fn connect(sim: &FrankaSim) -> Fr3Driver {
    connect_with(sim, |_| {})
}

fn connect_with(sim: &FrankaSim, set: impl FnOnce(&mut Fr3Options)) -> Fr3Driver {
    let mut options = Fr3Options::new(sim.address());
    options.realtime = false;
    set(&mut options);
    Fr3Driver::connect(options).expect("connecting to franka-sim")
}

/// coop's model of the arm, from the URDF the robot served.
fn coop_model(driver: &Fr3Driver) -> ArmDynamics {
    let urdf = driver
        .info()
        .description
        .as_deref()
        .expect("an FR3 serves its URDF");
    let model = parse_urdf(urdf, "served.urdf".as_ref(), Some("base"), "link8")
        .expect("coop reads the served URDF");
    ArmDynamics::new(model)
}

/// Runs `law(sample, t) -> τ` as the agent would, for `seconds`, paced by the robot.
fn drive(
    driver: &mut Fr3Driver,
    seconds: f64,
    mut law: impl FnMut(&ArmSample, f64) -> [f64; JOINTS],
) -> ArmSample {
    let (tx, rx) = mpsc::channel();
    driver
        .start(Box::new(move || {
            let _ = tx.send(());
        }))
        .expect("torque control starts");
    let start = Instant::now();
    let mut last = None;
    while start.elapsed().as_secs_f64() < seconds {
        if rx.recv_timeout(Duration::from_millis(100)).is_err() {
            continue;
        }
        if let Some(s) = driver.take_sample() {
            let tau = law(&s, start.elapsed().as_secs_f64());
            driver.apply(&tau).expect("torques accepted");
            last = Some(s);
        }
    }
    last.expect("samples came")
}

#[test]
fn the_robot_serves_the_model_coop_computes() {
    let Some((_turn, sim)) = simulator("the_robot_serves_the_model_coop_computes") else {
        return;
    };
    let driver = connect(&sim);
    let info = driver.info();
    assert_eq!(info.gravity, Gravity::ByRobot);
    assert_eq!(info.wrench, WrenchFrom::Nothing);
    assert_eq!(info.rate_hz, 1000.0);
    let robot = franka::Model::from_urdf(info.description.as_deref().unwrap()).unwrap();
    let mut coop = coop_model(&driver);
    assert_eq!(coop.model().dof(), JOINTS);
    let state = driver.read_once().expect("a robot state");
    let mut worst: f64 = 0.0;
    for k in 0..6 {
        let mut q = state.q;
        for (j, x) in q.iter_mut().enumerate() {
            *x += 0.3 * ((k * 7 + j) as f64).sin();
        }
        coop.update(&q, &[0.0; JOINTS]).unwrap();
        let g = coop.gravity_torques();
        let ge = arm_dynamics::STANDARD_GRAVITY;
        let r = robot.gravity_q(&q, state.m_total, &state.F_x_Ctotal, &[ge.x, ge.y, ge.z]);
        for j in 0..JOINTS {
            worst = worst.max((g[j] - r[j]).abs());
        }
    }
    println!("gravity, coop's model against the robot's: worst {worst:.2e} N·m");
    assert!(
        worst < 1e-3,
        "coop's gravity differs from the robot's by {worst} N·m"
    );
}

#[test]
fn torque_control_holds_and_moves_the_arm() {
    let Some((_turn, sim)) = simulator("torque_control_holds_and_moves_the_arm") else {
        return;
    };
    let mut driver = connect(&sim);
    let mut coop = coop_model(&driver);
    let q0 = driver.read_once().unwrap().q;
    // Joint PD about q0, then joint 4 0.15 rad further after 1.5 s; gravity from
    // coop's model (the driver takes it out again: the robot adds its own).
    let kp = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
    let kd = [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0];
    let mut held = 0.0f64;
    let last = drive(&mut driver, 3.0, |s, t| {
        let mut target = q0;
        if t > 1.5 {
            // A smooth 0.15 rad over 0.8 s (the robot refuses torque steps).
            let x = ((t - 1.5) / 0.8).min(1.0);
            target[3] += 0.15 * x * x * (3.0 - 2.0 * x);
        } else if t > 0.5 {
            for (q, q0) in s.q.iter().zip(&q0) {
                held = held.max((q - q0).abs());
            }
        }
        coop.update(&s.q, &s.qd).unwrap();
        let g = coop.gravity_torques();
        std::array::from_fn(|j| g[j] + kp[j] * (target[j] - s.q[j]) - kd[j] * s.qd[j])
    });
    let c = driver.counters();
    let cycles = c.cycles.load(std::sync::atomic::Ordering::Relaxed);
    let late = c.late.load(std::sync::atomic::Ordering::Relaxed);
    let moved = last.q[3] - q0[3];
    println!(
        "held within {held:.2e} rad; joint 4 moved {moved:.4} rad of 0.15; {cycles} cycles, {late} late"
    );
    assert!(driver.fault().is_none(), "{:?}", driver.fault());
    assert!(held < 2e-3, "the hold drifted {held} rad");
    assert!(
        (moved - 0.15).abs() < 5e-3,
        "joint 4 moved {moved} rad of 0.15"
    );
    assert!(cycles > 2000, "{cycles} cycles in 3 s");
}

#[test]
fn a_robot_reflex_is_reported_and_recovered() {
    let Some((_turn, sim)) = simulator("a_robot_reflex_is_reported_and_recovered") else {
        return;
    };
    // The driver's own torque-rate limit off: the step reaches the robot.
    let mut driver = connect_with(&sim, |o| o.max_step = f64::INFINITY);
    let mut coop = coop_model(&driver);
    let q0 = driver.read_once().unwrap().q;
    let (tx, rx) = mpsc::channel();
    driver
        .start(Box::new(move || {
            let _ = tx.send(());
        }))
        .unwrap();
    let start = Instant::now();
    let mut fault = None;
    let mut recovered_at = None;
    while start.elapsed() < Duration::from_secs(6) {
        if rx.recv_timeout(Duration::from_millis(100)).is_err() {
            continue;
        }
        let Some(s) = driver.take_sample() else {
            continue;
        };
        let t = start.elapsed().as_secs_f64();
        coop.update(&s.q, &s.qd).unwrap();
        let g = coop.gravity_torques();
        let mut tau: [f64; JOINTS] =
            std::array::from_fn(|j| g[j] + 300.0 * (q0[j] - s.q[j]) - 30.0 * s.qd[j]);
        // A 60 N·m step on joint 1 at 0.5 s, once: far beyond the robot's torque rate.
        if t > 0.5 && fault.is_none() {
            tau[0] += 60.0;
        }
        driver.apply(&tau).unwrap();
        match (driver.fault(), &fault) {
            (Some(f), None) => {
                fault = Some(f);
                driver.recover().unwrap();
            }
            (None, Some(_)) if recovered_at.is_none() => recovered_at = Some(t),
            _ => {}
        }
        if recovered_at.is_some_and(|r| t > r + 1.0) {
            break;
        }
    }
    let fault = fault.expect("the torque step drew a reflex");
    println!("reflex: {fault}; recovered at {recovered_at:?} s");
    assert!(
        matches!(fault.kind, FaultKind::Discontinuity | FaultKind::Limit),
        "{fault}"
    );
    assert!(!fault.detail.is_empty());
    assert!(recovered_at.is_some(), "the robot did not recover");
    let c = driver.counters();
    assert_eq!(
        c.starts.load(std::sync::atomic::Ordering::Relaxed),
        2,
        "torque control restarted once"
    );
    assert!(driver.fault().is_none());
}

#[test]
fn the_drivers_torque_rate_limit_keeps_a_step_from_drawing_the_reflex() {
    let Some((_turn, sim)) =
        simulator("the_drivers_torque_rate_limit_keeps_a_step_from_drawing_the_reflex")
    else {
        return;
    };
    let mut driver = connect(&sim);
    let mut coop = coop_model(&driver);
    let q0 = driver.read_once().unwrap().q;
    // The same 60 N·m step as above, for 50 ms: the driver ramps it at 0.95 N·m a cycle.
    drive(&mut driver, 1.5, |s, t| {
        coop.update(&s.q, &s.qd).unwrap();
        let g = coop.gravity_torques();
        let mut tau: [f64; JOINTS] =
            std::array::from_fn(|j| g[j] + 300.0 * (q0[j] - s.q[j]) - 30.0 * s.qd[j]);
        if (0.5..0.55).contains(&t) {
            tau[0] += 60.0;
        }
        tau
    });
    let limited = driver
        .counters()
        .rate_limited
        .load(std::sync::atomic::Ordering::Relaxed);
    println!("{limited} cycles rate-limited by the driver");
    assert!(driver.fault().is_none(), "{:?}", driver.fault());
    assert!(limited >= 50, "{limited}");
}
