//! MuJoCo against `arm-dynamics`, on the models coop generates for it
//! (`sim::mjcf`): at random joint positions and velocities of every arm model the
//! shipped scenarios use (the world's true ones: bases off and turned, tools heavier)
//! and of the DH tables in config/arms (PUMA 560's is refused, saying why), MuJoCo's mass matrix (armature included),
//! its bias forces C(q, q̇) q̇ + g(q), the tip's pose and its Jacobian agree with
//! coop's own to 1e-9 relative. Two codes that share nothing agree, so neither has a
//! sign, a frame or an inertia convention the other lacks; and a joint axis mirrored
//! in the model alone is caught. Needs the Python of scripts/franka-sim-test.sh
//! (mujoco, numpy); without it the test is skipped and counted in the gate log.

use arm_dynamics::{ArmDynamics, ArmModel};
use nalgebra::{DMatrix, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common;

/// MuJoCo's figures for one state: M, bias, and per tip its position, rotation
/// (row-major) and Jacobian rows [jacp; jacr].
struct MujocoState {
    mass: DMatrix<f64>,
    bias: Vec<f64>,
    tips: Vec<(Vector3<f64>, [f64; 9], DMatrix<f64>)>,
}

fn mujoco(
    python: &std::path::Path,
    mjcf: &str,
    sites: &[String],
    states: &[(Vec<f64>, Vec<f64>)],
) -> Vec<MujocoState> {
    let job = serde_json::json!({
        "mjcf": mjcf,
        "sites": sites,
        "states": states.iter().map(|(q, qd)| serde_json::json!({"q": q, "qd": qd})).collect::<Vec<_>>(),
    });
    let v = common::mujoco_script(python, "dynamics_check.py", &[], Some(&job));
    let matrix = |m: &serde_json::Value| {
        let rows: Vec<Vec<f64>> = serde_json::from_value(m.clone()).unwrap();
        DMatrix::from_fn(rows.len(), rows[0].len(), |r, c| rows[r][c])
    };
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| MujocoState {
            mass: matrix(&s["M"]),
            bias: serde_json::from_value(s["bias"].clone()).unwrap(),
            tips: s["sites"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| {
                    let p: [f64; 3] = serde_json::from_value(t["pos"].clone()).unwrap();
                    let jp = matrix(&t["jacp"]);
                    let jr = matrix(&t["jacr"]);
                    let mut j = DMatrix::zeros(6, jp.ncols());
                    j.rows_mut(0, 3).copy_from(&jp);
                    j.rows_mut(3, 3).copy_from(&jr);
                    (
                        Vector3::from(p),
                        serde_json::from_value(t["xmat"].clone()).unwrap(),
                        j,
                    )
                })
                .collect(),
        })
        .collect()
}

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-12)
}

/// The largest relative difference between MuJoCo and arm-dynamics over `states` of
/// `arms` (each arm's q and qd concatenated), for M, bias, tip pose and Jacobian.
fn worst(
    python: &std::path::Path,
    mjcf: &str,
    arms: &[ArmModel],
    gravity: &Vector3<f64>,
    states: &[(Vec<f64>, Vec<f64>)],
) -> [f64; 4] {
    let sites: Vec<String> = (0..arms.len())
        .map(|i| sim::mjcf::arm::tip_site(&sim::mjcf::arm::prefix(i)))
        .collect();
    let theirs = mujoco(python, mjcf, &sites, states);
    let mut worst = [0.0f64; 4];
    let n: usize = arms.iter().map(ArmModel::dof).sum();
    for ((q, qd), m) in states.iter().zip(&theirs) {
        let mut mass = DMatrix::zeros(n, n);
        let mut bias = DMatrix::zeros(n, 1);
        let mut at = 0;
        for (i, a) in arms.iter().enumerate() {
            let k = a.dof();
            let mut d = ArmDynamics::new(a.clone());
            d.set_gravity(*gravity);
            d.update_joint_space(&q[at..at + k], &qd[at..at + k])
                .unwrap();
            mass.view_mut((at, at), (k, k)).copy_from(d.mass_matrix());
            bias.view_mut((at, 0), (k, 1))
                .copy_from(&(d.coriolis_torques() + d.gravity_torques()));
            let (p, xmat, j) = &m.tips[i];
            let tip = d.tip_pose();
            let r = tip.rotation.to_rotation_matrix();
            let ours_r = DMatrix::from_fn(3, 3, |a, b| r[(a, b)]);
            let theirs_r = DMatrix::from_fn(3, 3, |a, b| xmat[3 * a + b]);
            let pose_err = (tip.translation.vector - p).norm()
                / tip.translation.vector.norm().max(1e-12)
                + relative(&theirs_r, &ours_r);
            let ours_j = DMatrix::from_fn(6, k, |r, c| d.jacobian()[(r, c)]);
            worst[2] = worst[2].max(pose_err);
            worst[3] = worst[3].max(relative(&j.columns(at, k).into_owned(), &ours_j));
            at += k;
        }
        worst[0] = worst[0].max(relative(&m.mass, &mass));
        let theirs_b = DMatrix::from_column_slice(n, 1, &m.bias);
        worst[1] = worst[1].max(relative(&theirs_b, &bias));
    }
    worst
}

/// `count` states of `arms`: positions within each joint's limits (±π where none),
/// velocities up to 2 rad/s.
fn states(arms: &[ArmModel], count: usize, seed: u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let mut q = Vec::new();
            let mut qd = Vec::new();
            for j in arms.iter().flat_map(|a| &a.joints) {
                let (lo, hi) = (j.limits.lower.max(-3.1), j.limits.upper.min(3.1));
                q.push(rng.random_range(lo..hi));
                qd.push(rng.random_range(-2.0..2.0));
            }
            (q, qd)
        })
        .collect()
}

#[test]
fn mujoco_and_arm_dynamics_agree_on_every_arm_coop_ships() {
    let test = "mujoco_and_arm_dynamics_agree_on_every_arm_coop_ships";
    let Some(python) = common::mujoco_python() else {
        coop_testkit::gate::skip(test, "MuJoCo against arm-dynamics", common::NO_MUJOCO);
        return;
    };
    let root = coop_testkit::paths::root();
    let mut cells: Vec<(String, Vec<ArmModel>, Vector3<f64>)> = Vec::new();
    for name in ["two-arm-uncalibrated", "two-fr3-carry"] {
        // The world's arms: the true bases, the tools lumped in, their errors.
        let s = common::scenario(name);
        let world = sim::world::World::new(&s);
        let arms = (0..s.arms.len())
            .map(|i| world.arm_dynamics(i).model().clone())
            .collect();
        cells.push((name.into(), arms, s.gravity));
    }
    // PUMA 560's consensus parameters (Corke and Armstrong-Hélouvry) give its elbow
    // principal inertias no rigid body has (0.066 + 0.0125 < 0.086 kg·m²): MuJoCo
    // cannot hold it, and the model says so rather than change the arm.
    let puma = arm_dynamics::load_arm(root.join("config/arms/puma560.toml"), None, None).unwrap();
    let err = sim::mjcf::arms_only("puma", &[puma], &Vector3::zeros()).unwrap_err();
    assert!(
        err.body == "link3" && err.reason.contains("A + B ≥ C"),
        "{err}"
    );
    for dh in ["panda", "ur5"] {
        let m = arm_dynamics::load_arm(root.join(format!("config/arms/{dh}.toml")), None, None)
            .unwrap();
        // Mounted turned and tilted, gravity off the base's axes.
        let base =
            nalgebra::Isometry3::new(Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.2, -0.1, 0.7));
        cells.push((
            dh.into(),
            vec![m.with_base(base)],
            Vector3::new(0.0, 0.0, -9.81),
        ));
    }
    for (name, arms, gravity) in &cells {
        let mjcf = sim::mjcf::arms_only(name, arms, gravity).unwrap();
        let w = worst(&python, &mjcf, arms, gravity, &states(arms, 25, 7));
        println!(
            "{name}: relative difference M {:.1e}, bias {:.1e}, tip pose {:.1e}, Jacobian {:.1e}",
            w[0], w[1], w[2], w[3]
        );
        assert!(w.iter().all(|&e| e < 1e-9), "{name}: {w:?}\n{mjcf}");
    }

    // One joint axis mirrored in the model alone (coop's own arm unchanged): the
    // second world disagrees, by far.
    let (name, arms, gravity) = &cells[0];
    let mut mirrored = arms.clone();
    let j = &mut mirrored[1].joints[2];
    j.axis = -j.axis;
    let mjcf = sim::mjcf::arms_only(name, &mirrored, gravity).unwrap();
    let w = worst(&python, &mjcf, arms, gravity, &states(arms, 5, 8));
    println!("{name}, arm 1's third axis mirrored in the model: {w:?}");
    assert!(w[1] > 1e-2 && w[2] > 1e-2 && w[3] > 1e-2, "{w:?}");
}
