//! A 2-link planar arm against its textbook closed form (Spong, Hutchinson &
//! Vidyasagar, "Robot Modeling and Control", §7.4.1), built from a standard DH table.

use std::path::Path;

use arm_dynamics::parse_dh;
use nalgebra::{Vector3, Vector6};

const L1: f64 = 0.7;
const L2: f64 = 0.5;
const LC1: f64 = 0.3;
const LC2: f64 = 0.2;
const M1: f64 = 2.0;
const M2: f64 = 1.5;
const I1: f64 = 0.05; // about the COM, normal to the plane
const I2: f64 = 0.03;
const G: f64 = 9.81;

fn arm() -> arm_dynamics::ArmModel {
    // DH frame i sits at the far end of link i, so the COM is at x = −(l − lc).
    let text = format!(
        r#"
name = "planar 2R"
convention = "standard"
[[links]]
a = {L1}
alpha = 0.0
d = 0.0
lower = -4.0
upper = 4.0
effort = 100.0
mass = {M1}
com = [{c1}, 0.0, 0.0]
inertia = {{ xx = 0.01, yy = 0.05, zz = {I1} }}
[[links]]
a = {L2}
alpha = 0.0
d = 0.0
lower = -4.0
upper = 4.0
effort = 100.0
mass = {M2}
com = [{c2}, 0.0, 0.0]
inertia = {{ xx = 0.01, yy = 0.03, zz = {I2} }}
"#,
        c1 = LC1 - L1,
        c2 = LC2 - L2
    );
    parse_dh(&text, Path::new("planar.toml")).unwrap()
}

#[test]
fn two_link_planar_arm_matches_the_closed_form() {
    let model = arm();
    for &(q1, q2, qd1, qd2) in &[
        (0.3, -0.7, 0.5, -1.2),
        (1.9, 2.2, -0.8, 0.3),
        (0.0, 0.0, 1.0, 1.0),
    ] {
        let mut dynamics = arm_dynamics::ArmDynamics::new(model.clone());
        // Gravity along −y: the arm moves in the x–y plane.
        dynamics.set_gravity(Vector3::new(0.0, -G, 0.0));
        dynamics.update(&[q1, q2], &[qd1, qd2]).unwrap();
        let (c2, s2) = (f64::cos(q2), f64::sin(q2));
        let m11 = M1 * LC1 * LC1 + M2 * (L1 * L1 + LC2 * LC2 + 2.0 * L1 * LC2 * c2) + I1 + I2;
        let m12 = M2 * (LC2 * LC2 + L1 * LC2 * c2) + I2;
        let m22 = M2 * LC2 * LC2 + I2;
        let m = dynamics.mass_matrix();
        assert!((m[(0, 0)] - m11).abs() < 1e-12 && (m[(0, 1)] - m12).abs() < 1e-12);
        assert!((m[(1, 0)] - m12).abs() < 1e-12 && (m[(1, 1)] - m22).abs() < 1e-12);
        let h = M2 * L1 * LC2 * s2;
        let c = dynamics.coriolis_torques();
        assert!(
            (c[0] - (-h * (2.0 * qd1 * qd2 + qd2 * qd2))).abs() < 1e-12,
            "c1 {}",
            c[0]
        );
        assert!((c[1] - h * qd1 * qd1).abs() < 1e-12, "c2 {}", c[1]);
        let g = dynamics.gravity_torques();
        let g1 = (M1 * LC1 + M2 * L1) * G * q1.cos() + M2 * LC2 * G * (q1 + q2).cos();
        let g2 = M2 * LC2 * G * (q1 + q2).cos();
        assert!(
            (g[0] - g1).abs() < 1e-12 && (g[1] - g2).abs() < 1e-12,
            "g {g}"
        );
        // Tip position and Jacobian.
        let p = dynamics.tip_pose().translation.vector;
        let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q2).sin(), (q1 + q2).cos());
        assert!((p - Vector3::new(L1 * c1 + L2 * c12, L1 * s1 + L2 * s12, 0.0)).norm() < 1e-12);
        let j = dynamics.jacobian();
        let col0 = Vector6::new(-L1 * s1 - L2 * s12, L1 * c1 + L2 * c12, 0.0, 0.0, 0.0, 1.0);
        let col1 = Vector6::new(-L2 * s12, L2 * c12, 0.0, 0.0, 0.0, 1.0);
        assert!((j.column(0) - col0).norm() < 1e-12 && (j.column(1) - col1).norm() < 1e-12);
    }
}

#[test]
fn gravity_sign_a_horizontal_link_needs_torque_against_the_fall() {
    // Link 1 horizontal along +x, gravity −y: holding it needs +τ about +z.
    let mut d = arm_dynamics::ArmDynamics::new(arm());
    d.set_gravity(Vector3::new(0.0, -G, 0.0));
    d.update(&[0.0, 0.0], &[0.0, 0.0]).unwrap();
    assert!(d.gravity_torques()[0] > 0.0);
    // With the standard gravity (0, 0, −9.81) the plane is horizontal: no torque.
    let mut d = arm_dynamics::ArmDynamics::new(arm());
    d.update(&[0.4, 0.2], &[0.0, 0.0]).unwrap();
    assert!(d.gravity_torques().norm() < 1e-12);
}
