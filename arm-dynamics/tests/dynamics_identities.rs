//! Identities every correct rigid-body model satisfies, on the shipped arms and on
//! random chains: RNEA = M q̈ + c + g, M symmetric positive definite, the
//! skew-symmetry of Ṁ − 2C, J and J̇q̇ against finite differences of FK, and the
//! task-space model Λ v̇ + μ = d.

mod common;

use arm_dynamics::StateError;
use common::*;
use nalgebra::{DMatrix, Vector6};

#[test]
fn rnea_equals_mass_matrix_times_qdd_plus_bias() {
    let mut r = rng(1);
    for model in test_arms() {
        let n = model.dof();
        for _ in 0..5 {
            let (q, qd, qdd) = (
                random_q(&mut r, n, 2.0),
                random_q(&mut r, n, 1.5),
                random_q(&mut r, n, 3.0),
            );
            let mut arm = updated(&model, &q, &qd);
            let mut tau = vec![0.0; n];
            arm.inverse_dynamics(&qdd, &mut tau).unwrap();
            let expected =
                arm.mass_matrix() * dvec(&qdd) + arm.coriolis_torques() + arm.gravity_torques();
            let err = max_abs((dvec(&tau) - &expected).iter().copied());
            assert!(
                err < 1e-10 * (1.0 + max_abs(expected.iter().copied())),
                "{}: {err}",
                model.name
            );
        }
    }
}

#[test]
fn gravity_from_composites_matches_rnea_at_rest() {
    let mut r = rng(2);
    for model in test_arms() {
        let n = model.dof();
        let q = random_q(&mut r, n, 2.0);
        let mut arm = updated(&model, &q, &vec![0.0; n]);
        let mut tau = vec![0.0; n];
        arm.inverse_dynamics(&vec![0.0; n], &mut tau).unwrap();
        let err = max_abs((dvec(&tau) - arm.gravity_torques()).iter().copied());
        assert!(err < 1e-10, "{}: {err}", model.name);
        assert!(
            arm.coriolis_torques().norm() == 0.0,
            "{}: c at rest",
            model.name
        );
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut r = rng(3);
    for model in test_arms() {
        let n = model.dof();
        for _ in 0..5 {
            let arm = updated(&model, &random_q(&mut r, n, 3.0), &vec![0.0; n]);
            let m = arm.mass_matrix();
            assert!((m - m.transpose()).norm() < 1e-12, "{}", model.name);
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "{}: eigenvalues {eig}", model.name);
        }
    }
}

/// Christoffel symbols of the first kind from finite differences of M.
fn coriolis_matrix(model: &arm_dynamics::ArmModel, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    let n = q.len();
    let h = 1e-6;
    let dm: Vec<DMatrix<f64>> = (0..n)
        .map(|i| {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            let plus = updated(model, &shifted(q, &e, h), qd).mass_matrix().clone();
            let minus = updated(model, &shifted(q, &e, -h), qd)
                .mass_matrix()
                .clone();
            (plus - minus) / (2.0 * h)
        })
        .collect();
    DMatrix::from_fn(n, n, |k, j| {
        (0..n)
            .map(|i| 0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i])
            .sum()
    })
}

#[test]
fn coriolis_vector_matches_christoffel_matrix_and_mdot_minus_2c_is_skew() {
    let mut r = rng(4);
    for model in test_arms() {
        let n = model.dof();
        let (q, qd) = (random_q(&mut r, n, 2.0), random_q(&mut r, n, 1.0));
        let arm = updated(&model, &q, &qd);
        let c = coriolis_matrix(&model, &q, &qd);
        let h = 1e-6;
        let mdot = (updated(&model, &shifted(&q, &qd, h), &qd).mass_matrix()
            - updated(&model, &shifted(&q, &qd, -h), &qd).mass_matrix())
            / (2.0 * h);
        let cq = &c * dvec(&qd);
        let scale = 1.0 + max_abs(arm.coriolis_torques().iter().copied());
        let err = max_abs((cq - arm.coriolis_torques()).iter().copied());
        assert!(err < 1e-6 * scale, "{}: C q̇ vs c: {err}", model.name);
        let n_mat = &mdot - &c * 2.0;
        let skew_err = max_abs((&n_mat + n_mat.transpose()).iter().copied());
        assert!(
            skew_err < 1e-6 * (1.0 + max_abs(mdot.iter().copied())),
            "{}: {skew_err}",
            model.name
        );
    }
}

#[test]
fn jacobian_and_jdot_qdot_match_finite_differences_of_forward_kinematics() {
    let mut r = rng(5);
    let h = 1e-6;
    for model in test_arms() {
        let n = model.dof();
        let (q, qd) = (random_q(&mut r, n, 2.0), random_q(&mut r, n, 1.0));
        let arm = updated(&model, &q, &qd);
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            let plus = model.forward_kinematics(&shifted(&q, &e, h));
            let minus = model.forward_kinematics(&shifted(&q, &e, -h));
            let lin = (plus.translation.vector - minus.translation.vector) / (2.0 * h);
            let ang = (plus.rotation * minus.rotation.inverse()).scaled_axis() / (2.0 * h);
            let col = arm.jacobian().column(i);
            assert!(
                (col.fixed_rows::<3>(0) - lin).norm() < 1e-7,
                "{} linear column {i}",
                model.name
            );
            assert!(
                (col.fixed_rows::<3>(3) - ang).norm() < 1e-7,
                "{} angular column {i}",
                model.name
            );
        }
        // d/dt (J q̇) along q(t) = q + t q̇ at constant q̇.
        let jp = updated(&model, &shifted(&q, &qd, h), &qd);
        let jm = updated(&model, &shifted(&q, &qd, -h), &qd);
        let fd = (jp.jacobian() * dvec(&qd) - jm.jacobian() * dvec(&qd)) / (2.0 * h);
        assert!((fd - arm.jdot_qdot()).norm() < 1e-6, "{} J̇q̇", model.name);
        assert!((arm.jacobian() * dvec(&qd) - arm.tip_twist()).norm() < 1e-14);
        assert!(
            (arm.tip_pose().to_homogeneous() - model.forward_kinematics(&q).to_homogeneous())
                .norm()
                < 1e-12
        );
    }
}

#[test]
fn task_space_model_reproduces_forward_dynamics() {
    // τ = Jᵀ d, no contact: the tip must obey Λ v̇ + μ = d with v̇ = J q̈ + J̇ q̇.
    let mut r = rng(6);
    for model in [puma(), ur5(), panda()] {
        let n = model.dof();
        let (q, qd) = (random_q(&mut r, n, 1.0), random_q(&mut r, n, 1.0));
        let mut arm = updated(&model, &q, &qd);
        let d = Vector6::new(3.0, -2.0, 5.0, 0.4, -0.3, 0.2);
        let mut tau = vec![0.0; n];
        arm.joint_torques(&d, None, &mut tau);
        let mut qdd = vec![0.0; n];
        arm.forward_dynamics(&tau, &Vector6::zeros(), &mut qdd)
            .unwrap();
        let vdot = arm.jacobian() * dvec(&qdd) + arm.jdot_qdot();
        let ts = *arm.task_space().unwrap();
        let err = (ts.lambda * vdot + ts.mu - d).norm();
        assert!(
            err < 1e-8 * (1.0 + d.norm() + ts.mu.norm()),
            "{}: {err}",
            model.name
        );
        let sym = (ts.lambda - ts.lambda.transpose()).norm();
        assert!(sym < 1e-9 * ts.lambda.norm(), "{}", model.name);
    }
}

#[test]
fn null_space_torque_does_not_move_the_tip_of_a_redundant_arm() {
    let mut r = rng(8);
    let model = panda();
    let n = model.dof();
    for _ in 0..5 {
        let (q, qd) = (random_q(&mut r, n, 1.0), random_q(&mut r, n, 1.0));
        let mut arm = updated(&model, &q, &qd);
        let d = Vector6::new(1.0, 2.0, -1.0, 0.1, 0.0, -0.2);
        let tau0: Vec<f64> = qd.iter().map(|v| -2.0 * v).collect();
        let (mut t_plain, mut t_null) = (vec![0.0; n], vec![0.0; n]);
        arm.joint_torques(&d, None, &mut t_plain);
        arm.joint_torques(&d, Some(&tau0), &mut t_null);
        assert!(
            (dvec(&t_plain) - dvec(&t_null)).norm() > 1e-3,
            "null-space torque is not zero"
        );
        let (mut a1, mut a2) = (vec![0.0; n], vec![0.0; n]);
        arm.forward_dynamics(&t_plain, &Vector6::zeros(), &mut a1)
            .unwrap();
        arm.forward_dynamics(&t_null, &Vector6::zeros(), &mut a2)
            .unwrap();
        let dv = arm.jacobian() * (dvec(&a1) - dvec(&a2));
        assert!(
            dv.norm() < 1e-9,
            "tip acceleration changed by {}",
            dv.norm()
        );
    }
}

#[test]
fn contact_wrench_enters_as_jacobian_transpose() {
    // h pushes on the tip; holding still needs τ = g − Jᵀ h (sign of h: on the arm).
    let model = ur5();
    let q = [0.3, -1.2, 1.4, -0.5, 1.2, 0.2];
    let mut arm = updated(&model, &q, &[0.0; 6]);
    let h = Vector6::new(5.0, -3.0, 10.0, 0.5, 0.2, -0.1);
    let tau: Vec<f64> = (arm.gravity_torques() - arm.jacobian().transpose() * h)
        .iter()
        .copied()
        .collect();
    let mut qdd = vec![0.0; 6];
    arm.forward_dynamics(&tau, &h, &mut qdd).unwrap();
    assert!(max_abs(qdd.iter().copied()) < 1e-10);
}

#[test]
fn singular_configurations_are_reported_not_panicked() {
    // UR5 wrist singularity: q5 = 0 aligns the axes of joints 4 and 6.
    let arm = updated(&ur5(), &[0.2, -1.0, 1.2, 0.3, 0.0, 0.4], &[0.0; 6]);
    let e = arm.task_space().unwrap_err();
    assert!(e.condition > e.limit, "{e}");
    // Fewer than six joints can never span the task space.
    let mut r = rng(9);
    let planar = random_arm(&mut r, 3, false);
    assert!(
        updated(&planar, &[0.1, 0.2, 0.3], &[0.0; 3])
            .task_space()
            .is_err()
    );
    // Away from the singularity Λ exists.
    let arm = updated(&ur5(), &[0.2, -1.0, 1.2, 0.3, 0.8, 0.4], &[0.0; 6]);
    assert!(arm.task_space().is_ok());
}

#[test]
fn bad_joint_states_are_refused_and_change_nothing() {
    let model = ur5();
    let mut arm = updated(&model, &[0.1; 6], &[0.0; 6]);
    let before = arm.mass_matrix().clone();
    assert_eq!(
        arm.update(&[0.0; 5], &[0.0; 6]),
        Err(StateError::WrongSize {
            what: "q",
            expected: 6,
            got: 5
        })
    );
    let err = arm
        .update(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0], &[0.0; 6])
        .unwrap_err();
    assert!(
        matches!(
            err,
            StateError::NotFinite {
                what: "q",
                index: 2,
                ..
            }
        ),
        "{err}"
    );
    let err = arm
        .update(&[0.0; 6], &[0.0, 0.0, 0.0, 0.0, 0.0, f64::INFINITY])
        .unwrap_err();
    assert!(
        matches!(
            err,
            StateError::NotFinite {
                what: "qd",
                index: 5,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(arm.mass_matrix(), &before);
    let mut tau = [0.0; 6];
    assert!(arm.inverse_dynamics(&[0.0; 7], &mut tau).is_err());
}
