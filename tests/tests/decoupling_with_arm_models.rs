//! Eq. (33) with real arm models: the coordinator's d, turned into joint torques by
//! the agent's torque output and fed to each arm's joint-space dynamics (the arms'
//! eq. 29), makes ẏ = α — to machine precision through Ṫv + T v̇, and by finite
//! differences of y along the arms' motion. Also: the RPY path gives the same τ.

#![allow(clippy::needless_range_loop)] // block-indexed math reads clearer with indices

use arm_agent::{TorqueConfig, TorqueOutput};
use arm_dynamics::ArmDynamics;
use coop_tests::mounted;
use coordinator::{
    ArmInput, Controller, ControllerConfig, Formulation, Gains, InverseKind, Reference,
};
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

struct Cell {
    arms: Vec<ArmDynamics>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    wrench: Vec<Vector6<f64>>,
}

fn cells() -> Vec<Cell> {
    let pick = |i: usize, n: usize, s: f64| -> Vec<f64> {
        (0..n)
            .map(|k| s * (((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5))
            .collect()
    };
    let specs: Vec<Vec<(&str, [f64; 4])>> = vec![
        vec![
            ("ur5.toml", [0.0, -0.5, 0.0, 0.0]),
            ("ur5.urdf", [0.0, 0.5, 0.0, 3.1]),
        ],
        vec![
            ("panda.toml", [0.0, -0.4, 0.0, 0.0]),
            ("panda.toml", [0.0, 0.4, 0.0, 3.0]),
        ],
        vec![
            ("ur5.toml", [0.0, -0.6, 0.0, 0.3]),
            ("panda.toml", [0.6, 0.2, 0.0, 2.0]),
            ("puma560.toml", [-0.5, 0.4, 0.0, -1.0]),
        ],
    ];
    specs
        .into_iter()
        .map(|spec| {
            let mut arms = Vec::new();
            let (mut q, mut qd) = (Vec::new(), Vec::new());
            for (i, (file, [x, y, z, yaw])) in spec.iter().enumerate() {
                let mut a = mounted(file, *x, *y, *z, *yaw);
                let n = a.dof();
                let mut qi = pick(i, n, 1.2);
                if n == 7 {
                    qi[3] = -1.8; // keep the Panda's elbow inside its range, away from singularity
                }
                qi[4] += 0.9;
                let qdi = pick(i + 3, n, 0.8);
                a.update(&qi, &qdi).unwrap();
                q.push(qi);
                qd.push(qdi);
                arms.push(a);
            }
            let wrench = (0..arms.len())
                .map(|i| Vector6::from_fn(|r, _| ((i * 5 + r * 3) % 7) as f64 - 3.0))
                .collect();
            Cell {
                arms,
                q,
                qd,
                wrench,
            }
        })
        .collect()
}

fn controller(
    cell: &Cell,
    inverse: InverseKind,
    formulation: Formulation,
) -> (Controller, Reference) {
    let k = cell.arms.len();
    let object = Isometry3::from_parts(
        Translation3::new(0.1, 0.0, 0.5),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
    );
    // Grasp offsets consistent with the current end-effector poses, up to a small error.
    let offsets: Vec<_> = cell
        .arms
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let wobble = Isometry3::from_parts(
                Translation3::new(0.002 * i as f64, 0.0, -0.001),
                UnitQuaternion::from_euler_angles(0.004, 0.0, -0.003 * i as f64),
            );
            object.inverse() * a.tip_pose() * wobble
        })
        .collect();
    let gains = Gains::critically_damped(
        15.0,
        [2.0, 2.0, 2.0, 0.1, 0.1, 0.1],
        [60.0, 60.0, 60.0, 2.0, 2.0, 2.0],
    );
    let config = ControllerConfig {
        inverse,
        formulation,
        ..ControllerConfig::with_gains(gains)
    };
    let reference = Reference {
        position: object.translation.vector + Vector3::new(0.01, -0.02, 0.03),
        orientation: UnitQuaternion::from_euler_angles(0.02, 0.0, -0.05) * object.rotation,
        twist: Vector6::new(0.05, 0.0, -0.02, 0.0, 0.1, 0.0),
        acceleration: Vector6::new(0.1, 0.2, 0.0, 0.0, 0.0, -0.3),
        internal: (0..k - 1)
            .map(|p| Vector6::new(-20.0, 0.0, 0.0, 0.0, 1.0 + p as f64, 0.0))
            .collect(),
    };
    (Controller::new(config, offsets).unwrap(), reference)
}

fn inputs(cell: &Cell) -> Vec<ArmInput> {
    cell.arms
        .iter()
        .zip(&cell.wrench)
        .map(|(a, h)| ArmInput::from_dynamics(a, *h).unwrap())
        .collect()
}

/// Joint torques the agents would send, and the resulting joint accelerations.
fn torques_and_accelerations(
    cell: &mut Cell,
    d: &[Vector6<f64>],
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (mut taus, mut qdds) = (Vec::new(), Vec::new());
    for (i, a) in cell.arms.iter_mut().enumerate() {
        let n = a.dof();
        let cfg = TorqueConfig {
            effort: vec![f64::INFINITY; n],
            max_rate: f64::INFINITY,
            null_space_damping: 3.0,
        };
        let mut out = TorqueOutput::new(n, cfg).unwrap();
        let mut tau = vec![0.0; n];
        out.compute(a, &d[i], 1e-3, &mut tau).unwrap();
        let mut qdd = vec![0.0; n];
        a.forward_dynamics(&tau, &cell.wrench[i], &mut qdd).unwrap();
        taus.push(tau);
        qdds.push(qdd);
    }
    (taus, qdds)
}

#[test]
fn joint_space_arms_driven_by_d_follow_ydot_equals_alpha() {
    for mut cell in cells() {
        for inverse in [InverseKind::NonSqueezing, InverseKind::MoorePenrose] {
            let (mut c, reference) = controller(&cell, inverse, Formulation::Twist);
            let d = c.step(&inputs(&cell), &reference).unwrap().to_vec();
            let (_, qdds) = torques_and_accelerations(&mut cell, &d);
            let vdot: Vec<Vector6<f64>> = cell
                .arms
                .iter()
                .zip(&qdds)
                .map(|(a, qdd)| a.jacobian() * DVector::from_column_slice(qdd) + a.jdot_qdot())
                .collect();
            let k = cell.arms.len();
            let mut t_vdot = vec![Vector6::zeros(); k];
            c.state_mut().apply_t(&vdot, &mut t_vdot);
            for b in 0..k {
                let ydot = c.state().tdot_v()[b] + t_vdot[b];
                let err = (ydot - c.alpha()[b]).norm();
                assert!(
                    err < 1e-8 * (1.0 + c.alpha()[b].norm()),
                    "K={k} {inverse:?} block {b}: |ẏ − α| = {err:e}"
                );
            }
            // The same by finite differences of y along the arms' motion.
            let h = 1e-5;
            let y_at = |cell: &Cell, t: f64| {
                let shifted: Vec<ArmInput> = cell
                    .arms
                    .iter()
                    .enumerate()
                    .map(|(i, a)| {
                        let mut a = a.clone();
                        let q: Vec<f64> = (0..a.dof())
                            .map(|j| cell.q[i][j] + t * cell.qd[i][j] + 0.5 * t * t * qdds[i][j])
                            .collect();
                        let qd: Vec<f64> = (0..a.dof())
                            .map(|j| cell.qd[i][j] + t * qdds[i][j])
                            .collect();
                        a.update(&q, &qd).unwrap();
                        ArmInput::from_dynamics(&a, cell.wrench[i]).unwrap()
                    })
                    .collect();
                let (mut c2, _) = controller(cell, inverse, Formulation::Twist);
                let _ = c2.step(&shifted, &reference).unwrap();
                c2.state().y().to_vec()
            };
            let (yp, ym) = (y_at(&cell, h), y_at(&cell, -h));
            for b in 0..k {
                let fd = (yp[b] - ym[b]) / (2.0 * h);
                let err = (fd - c.alpha()[b]).norm();
                assert!(
                    err < 1e-4 * (1.0 + c.alpha()[b].norm()),
                    "K={k} {inverse:?} block {b}: FD |ẏ − α| = {err:e}"
                );
            }
        }
    }
}

#[test]
fn rpy_path_gives_the_same_joint_torques_as_the_twist_path() {
    for mut cell in cells() {
        let (mut twist, reference) =
            controller(&cell, InverseKind::NonSqueezing, Formulation::Twist);
        let (mut rpy, _) = controller(&cell, InverseKind::NonSqueezing, Formulation::RollPitchYaw);
        let d1 = twist.step(&inputs(&cell), &reference).unwrap().to_vec();
        let d2 = rpy.step(&inputs(&cell), &reference).unwrap().to_vec();
        let (t1, _) = torques_and_accelerations(&mut cell, &d1);
        let (t2, _) = torques_and_accelerations(&mut cell, &d2);
        for (a, b) in t1.iter().zip(&t2) {
            let (a, b) = (DVector::from_column_slice(a), DVector::from_column_slice(b));
            assert!(
                (&a - &b).norm() < 1e-9 * (1.0 + a.norm()),
                "τ differs: {a} vs {b}"
            );
        }
    }
}
