//! The control law on synthetic task-space arms: eq. (33) ẏ = α to machine precision,
//! the RPY path against the twist path, input validation, and the sign of the
//! internal-force loop in a small closed-loop simulation.

#![allow(clippy::needless_range_loop)] // block-indexed math reads clearer with indices

use coordinator::{
    ArmInput, ControlError, Controller, ControllerConfig, Formulation, Gains, InverseKind,
    OrientationErrorKind, Reference, Topology,
};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn v3(r: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
    Vector3::new(
        r.random_range(-s..s),
        r.random_range(-s..s),
        r.random_range(-s..s),
    )
}
fn v6(r: &mut ChaCha8Rng, s: f64) -> Vector6<f64> {
    Vector6::from_fn(|_, _| r.random_range(-s..s))
}
fn spd(r: &mut ChaCha8Rng) -> Matrix6<f64> {
    let a = Matrix6::from_fn(|_, _| r.random_range(-1.0..1.0));
    a * a.transpose() + Matrix6::identity() * 0.5
}

fn gains() -> Gains {
    Gains {
        kp: [100.0, 120.0, 90.0, 80.0, 70.0, 60.0],
        kv: [20.0, 22.0, 19.0, 18.0, 17.0, 16.0],
        m: [2.0, 2.5, 3.0, 0.1, 0.2, 0.3],
        d: [40.0, 45.0, 50.0, 2.0, 3.0, 4.0],
    }
}

fn config(
    inverse: InverseKind,
    topology: Topology,
    formulation: Formulation,
    orientation: OrientationErrorKind,
) -> ControllerConfig {
    ControllerConfig {
        inverse,
        topology,
        formulation,
        orientation_error: orientation,
        ..ControllerConfig::with_gains(gains())
    }
}

fn scene(r: &mut ChaCha8Rng, k: usize) -> (Vec<Isometry3<f64>>, Vec<ArmInput>, Reference) {
    let object = Isometry3::from_parts(
        Translation3::from(v3(r, 1.0)),
        UnitQuaternion::from_scaled_axis(v3(r, 1.0)),
    );
    let offsets: Vec<_> = (0..k)
        .map(|_| {
            Isometry3::from_parts(
                Translation3::from(v3(r, 0.4)),
                UnitQuaternion::from_scaled_axis(v3(r, 1.0)),
            )
        })
        .collect();
    let arms = offsets
        .iter()
        .map(|o| {
            // Slightly inconsistent estimates, as with a compliant grasp.
            let noise = Isometry3::from_parts(
                Translation3::from(v3(r, 0.005)),
                UnitQuaternion::from_scaled_axis(v3(r, 0.01)),
            );
            ArmInput {
                pose: noise * object * o,
                twist: v6(r, 0.5),
                lambda: spd(r),
                mu: v6(r, 5.0),
                wrench: v6(r, 20.0),
            }
        })
        .collect();
    let reference = Reference {
        position: object.translation.vector + v3(r, 0.05),
        orientation: UnitQuaternion::from_scaled_axis(v3(r, 0.1)) * object.rotation,
        twist: v6(r, 0.2),
        acceleration: v6(r, 0.5),
        internal: (0..k - 1).map(|_| v6(r, 10.0)).collect(),
    };
    (offsets, arms, reference)
}

#[test]
fn decoupled_system_is_a_bank_of_integrators_eq_33() {
    let mut r = ChaCha8Rng::seed_from_u64(10);
    for k in 2..=4 {
        for inverse in [InverseKind::NonSqueezing, InverseKind::MoorePenrose] {
            for topology in [Topology::Chain, Topology::Star] {
                for formulation in [Formulation::Twist, Formulation::RollPitchYaw] {
                    let (offsets, arms, reference) = scene(&mut r, k);
                    let mut c = Controller::new(
                        config(
                            inverse,
                            topology,
                            formulation,
                            OrientationErrorKind::Quaternion,
                        ),
                        offsets,
                    )
                    .unwrap();
                    let d = c.step(&arms, &reference).unwrap().to_vec();
                    // Plant: Λ_i v̇_i + μ_i = d_i + h_i (eq. 24 with E = I, h̃ = h).
                    let vdot: Vec<_> = arms
                        .iter()
                        .zip(&d)
                        .map(|(a, d)| a.lambda.try_inverse().unwrap() * (d + a.wrench - a.mu))
                        .collect();
                    // ẏ = Ṫ v + T v̇ (eq. 30).
                    let mut t_vdot = vec![Vector6::zeros(); k];
                    c.state_mut().apply_t(&vdot, &mut t_vdot);
                    for b in 0..k {
                        let ydot = c.state().tdot_v()[b] + t_vdot[b];
                        let err = (ydot - c.alpha()[b]).norm();
                        assert!(
                            err < 1e-9 * (1.0 + c.alpha()[b].norm()),
                            "K={k} {inverse:?} {topology:?} {formulation:?} block {b}: {err}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn roll_pitch_yaw_path_gives_the_same_commands_as_the_twist_path() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for k in 2..=4 {
        let (offsets, arms, reference) = scene(&mut r, k);
        let mut twist = Controller::new(
            config(
                InverseKind::NonSqueezing,
                Topology::Chain,
                Formulation::Twist,
                OrientationErrorKind::Quaternion,
            ),
            offsets.clone(),
        )
        .unwrap();
        let mut rpy = Controller::new(
            config(
                InverseKind::NonSqueezing,
                Topology::Chain,
                Formulation::RollPitchYaw,
                OrientationErrorKind::Quaternion,
            ),
            offsets,
        )
        .unwrap();
        let a = twist.step(&arms, &reference).unwrap().to_vec();
        let b = rpy.step(&arms, &reference).unwrap().to_vec();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).norm() < 1e-9 * (1.0 + x.norm()), "{x} vs {y}");
        }
    }
}

#[test]
fn rpy_singularity_is_refused() {
    let mut r = ChaCha8Rng::seed_from_u64(12);
    let (offsets, mut arms, reference) = scene(&mut r, 2);
    arms[1].pose.rotation =
        UnitQuaternion::from_euler_angles(0.3, std::f64::consts::FRAC_PI_2, 0.2);
    let mut c = Controller::new(
        config(
            InverseKind::NonSqueezing,
            Topology::Chain,
            Formulation::RollPitchYaw,
            OrientationErrorKind::Paper,
        ),
        offsets,
    )
    .unwrap();
    assert!(matches!(
        c.step(&arms, &reference),
        Err(ControlError::RpySingular { arm: 1, .. })
    ));
}

#[test]
fn bad_inputs_are_refused_and_the_last_commands_kept() {
    let mut r = ChaCha8Rng::seed_from_u64(13);
    let (offsets, arms, reference) = scene(&mut r, 3);
    let mut c = Controller::new(ControllerConfig::with_gains(gains()), offsets).unwrap();
    let good = c.step(&arms, &reference).unwrap().to_vec();
    let mut bad = arms.clone();
    bad[2].wrench[4] = f64::NAN;
    assert_eq!(
        c.step(&bad, &reference).unwrap_err(),
        ControlError::NonFiniteInput {
            arm: 2,
            field: "wrench"
        }
    );
    bad = arms.clone();
    bad[0].lambda[(1, 1)] = f64::INFINITY;
    assert_eq!(
        c.step(&bad, &reference).unwrap_err(),
        ControlError::NonFiniteInput {
            arm: 0,
            field: "lambda"
        }
    );
    assert_eq!(
        c.step(&arms[..2], &reference).unwrap_err(),
        ControlError::WrongArmCount {
            expected: 3,
            got: 2
        }
    );
    let mut short = reference.clone();
    short.internal.pop();
    assert_eq!(
        c.step(&arms, &short).unwrap_err(),
        ControlError::WrongPairCount {
            expected: 2,
            got: 1
        }
    );
    let mut nan_ref = reference.clone();
    nan_ref.twist[0] = f64::NAN;
    assert_eq!(
        c.step(&arms, &nan_ref).unwrap_err(),
        ControlError::NonFiniteReference
    );
    assert_eq!(c.commands(), good.as_slice());
    // A huge but finite Λ overflows to ∞ in d: the command is withheld.
    bad = arms.clone();
    bad[1].lambda *= 1e307;
    assert_eq!(
        c.step(&bad, &reference).unwrap_err(),
        ControlError::NonFiniteCommand { arm: 1 }
    );
    assert_eq!(c.commands(), good.as_slice());
}

#[test]
fn bad_configurations_name_the_field() {
    let offsets = vec![Isometry3::identity(); 2];
    let mut g = gains();
    g.kv[4] = 0.0;
    let e = Controller::new(ControllerConfig::with_gains(g), offsets.clone()).unwrap_err();
    assert_eq!(e.field, "gains.kv[4]");
    assert!(e.reason.contains("positive definite"));
    let mut g = gains();
    g.m[0] = f64::NAN;
    assert_eq!(
        Controller::new(ControllerConfig::with_gains(g), offsets.clone())
            .unwrap_err()
            .field,
        "gains.m[0]"
    );
    let c = ControllerConfig {
        weights: Some(vec![0.7, 0.7]),
        ..ControllerConfig::with_gains(gains())
    };
    let e = Controller::new(c, offsets.clone()).unwrap_err();
    assert!(
        e.field == "weights" && e.reason.contains("sum to 1.4"),
        "{e}"
    );
    let c = ControllerConfig {
        weights: Some(vec![1.0]),
        ..ControllerConfig::with_gains(gains())
    };
    assert!(
        Controller::new(c, offsets)
            .unwrap_err()
            .reason
            .contains("1 weights for 2 arms")
    );
    let e = Controller::new(
        ControllerConfig::with_gains(gains()),
        vec![Isometry3::identity()],
    )
    .unwrap_err();
    assert!(e.reason.contains("at least 2 arms"), "{e}");
}

/// Two free 6-DOF end-effectors (Λ = diag(m, m, m, j, j, j), μ = 0) hold a fixed object
/// through linear springs; the controller regulates the squeeze. Returns the history
/// of ᵃh_r along the grasp axis.
fn squeeze_run(h_rd: f64, stiffness: f64, m: f64, d: f64, seconds: f64) -> Vec<f64> {
    let (mass, inertia, k_rot) = (3.0, 0.05, 200.0);
    let offsets = vec![
        Isometry3::translation(-0.2, 0.0, 0.0),
        Isometry3::from_parts(
            Translation3::new(0.2, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
        ),
    ];
    let gains = Gains {
        m: [m, m, m, 0.05, 0.05, 0.05],
        d: [d, d, d, 1.0, 1.0, 1.0],
        ..Gains::critically_damped(20.0, [1.0; 6], [1.0; 6])
    };
    let mut c = Controller::new(ControllerConfig::with_gains(gains), offsets.clone()).unwrap();
    let lambda = Matrix6::from_diagonal(&Vector6::new(mass, mass, mass, inertia, inertia, inertia));
    let mut poses = offsets.clone();
    let mut twists = [Vector6::zeros(); 2];
    let reference = Reference::hold(
        &Isometry3::identity(),
        vec![Vector6::new(h_rd, 0.0, 0.0, 0.0, 0.0, 0.0)],
    );
    let dt = 1e-4;
    let mut history = Vec::new();
    for _ in 0..(seconds / dt) as usize {
        // Spring wrench of grasp i on end-effector i (object fixed at the origin).
        let wrench: Vec<Vector6<f64>> = (0..2)
            .map(|i| {
                let f = (offsets[i].translation.vector - poses[i].translation.vector) * stiffness;
                let tau = (offsets[i].rotation * poses[i].rotation.inverse()).scaled_axis() * k_rot;
                Vector6::new(f.x, f.y, f.z, tau.x, tau.y, tau.z)
            })
            .collect();
        let arms: Vec<ArmInput> = (0..2)
            .map(|i| ArmInput {
                pose: poses[i],
                twist: twists[i],
                lambda,
                mu: Vector6::zeros(),
                wrench: wrench[i],
            })
            .collect();
        let d = c.step(&arms, &reference).unwrap().to_vec();
        history.push(c.state().h_r_object()[0][0]);
        for i in 0..2 {
            let vdot = lambda.try_inverse().unwrap() * (d[i] + wrench[i]);
            twists[i] += vdot * dt;
            let w = twists[i].fixed_rows::<3>(3).into_owned();
            poses[i] = Isometry3::from_parts(
                Translation3::from(poses[i].translation.vector + twists[i].fixed_rows::<3>(0) * dt),
                UnitQuaternion::from_scaled_axis(w * dt) * poses[i].rotation,
            );
        }
    }
    history
}

#[test]
fn internal_force_loop_converges_with_the_predicted_frequency() {
    // docs/paper.md (signs): M ë + D ė + (k_g / 2) e = 0 along the grasp axis.
    let (k_g, m, d) = (2.0e4, 1.0, 20.0);
    let h = squeeze_run(-20.0, k_g, m, d, 2.0);
    let settled = &h[h.len() - 1000..];
    assert!(
        settled.iter().all(|x| (x + 20.0).abs() < 0.01),
        "not settled at −20 N: {:?}",
        &settled[..3]
    );
    // Damped frequency from the zero crossings of the error.
    let omega_n = (k_g / (2.0 * m)).sqrt();
    let zeta = d / (2.0 * (k_g / 2.0 * m).sqrt());
    let omega_d = omega_n * (1.0 - zeta * zeta).sqrt();
    let crossings: Vec<usize> = (1..h.len())
        .filter(|&i| (h[i - 1] + 20.0).signum() != (h[i] + 20.0).signum())
        .collect();
    assert!(crossings.len() >= 4, "no oscillation: {crossings:?}");
    let half_period = (crossings[3] - crossings[1]) as f64 * 1e-4 / 2.0;
    let measured = std::f64::consts::PI / half_period;
    assert!(
        (measured / omega_d - 1.0).abs() < 0.02,
        "ω_d measured {measured:.2}, predicted {omega_d:.2}"
    );
}
