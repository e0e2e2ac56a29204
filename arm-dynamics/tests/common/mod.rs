//! Shared helpers of the arm-dynamics tests: shipped arms, random arms, finite differences.
#![allow(dead_code)]

use arm_dynamics::{
    ArmDynamics, ArmModel, Joint, JointKind, JointLimits, RigidInertia, load_dh_file,
    load_urdf_file,
};
use nalgebra::{DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn config(path: &str) -> std::path::PathBuf {
    coop_testkit::paths::config(&format!("arms/{path}"))
}

pub fn puma() -> ArmModel {
    load_dh_file(config("puma560.toml")).unwrap()
}
pub fn ur5() -> ArmModel {
    load_dh_file(config("ur5.toml")).unwrap()
}
pub fn ur5_urdf() -> ArmModel {
    load_urdf_file(config("ur5.urdf"), None, "tool0").unwrap()
}
pub fn panda() -> ArmModel {
    load_dh_file(config("panda.toml")).unwrap()
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn vec3(rng: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
    Vector3::new(
        rng.random_range(-s..s),
        rng.random_range(-s..s),
        rng.random_range(-s..s),
    )
}

pub fn rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(vec3(rng, 3.0))
}

/// A random physical body: principal moments satisfying the triangle inequality.
pub fn body(rng: &mut ChaCha8Rng) -> RigidInertia {
    let a: f64 = rng.random_range(0.01..0.2);
    let b: f64 = rng.random_range(0.01..0.2);
    let c = rng.random_range((a - b).abs() + 0.001..a + b);
    let r = rotation(rng).to_rotation_matrix();
    RigidInertia {
        mass: rng.random_range(0.3..5.0),
        com: vec3(rng, 0.2),
        inertia: r.matrix()
            * Matrix3::from_diagonal(&Vector3::new(a, b, c))
            * r.matrix().transpose(),
    }
}

/// A random n-joint chain with arbitrary joint placements and axes; about one joint in
/// four is prismatic when `prismatic` is set.
pub fn random_arm(rng: &mut ChaCha8Rng, n: usize, prismatic: bool) -> ArmModel {
    let joints = (0..n)
        .map(|i| Joint {
            name: format!("j{i}"),
            kind: if prismatic && rng.random_range(0.0..1.0) < 0.25 {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            origin: Isometry3::from_parts(Translation3::from(vec3(rng, 0.3)), rotation(rng)),
            axis: Unit::new_normalize(vec3(rng, 1.0) + Vector3::new(0.0, 0.0, 0.1)),
            offset: rng.random_range(-0.5..0.5),
            limits: JointLimits::unbounded(),
            armature: if i % 2 == 0 {
                rng.random_range(0.0..0.1)
            } else {
                0.0
            },
        })
        .collect();
    ArmModel {
        name: format!("random-{n}"),
        joints,
        bodies: (0..n).map(|_| body(rng)).collect(),
        tip: Isometry3::from_parts(Translation3::from(vec3(rng, 0.2)), rotation(rng)),
        base: Isometry3::from_parts(Translation3::from(vec3(rng, 1.0)), rotation(rng)),
        visuals: Vec::new(),
        collision: Vec::new(),
        body_names: (1..=n).map(|i| format!("link{i}")).collect(),
        base_name: "base".into(),
    }
}

pub fn random_q(rng: &mut ChaCha8Rng, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-s..s)).collect()
}

pub fn updated(model: &ArmModel, q: &[f64], qd: &[f64]) -> ArmDynamics {
    let mut a = ArmDynamics::new(model.clone());
    a.update(q, qd).unwrap();
    a
}

pub fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
}

pub fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

pub fn dvec(v: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(v)
}

/// All shipped arms plus random chains of 2…8 joints (with prismatic joints).
pub fn test_arms() -> Vec<ArmModel> {
    let mut arms = vec![puma(), ur5(), ur5_urdf(), panda()];
    let mut r = rng(7);
    for n in 2..=8 {
        arms.push(random_arm(&mut r, n, true));
    }
    arms
}
