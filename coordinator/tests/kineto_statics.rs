//! Kineto-statics for random geometries, K ∈ {2, 3, 4}, both right inverses and both
//! pair topologies: W V = 0, W W† = I, U U⁻¹ = I, power identity, rigid motion, the
//! 10 N lift example of docs/paper.md, the sign of h_r, and Ṫ against finite
//! differences.

use coordinator::{ArmInput, CooperativeState, Grasp, RightInverse, Topology};
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};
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

fn inverses(r: &mut ChaCha8Rng, k: usize) -> Vec<RightInverse> {
    let raw: Vec<f64> = (0..k).map(|_| r.random_range(0.1..1.0)).collect();
    let sum: f64 = raw.iter().sum();
    vec![
        RightInverse::MoorePenrose,
        Grasp::equal_weights(k),
        RightInverse::NonSqueezing {
            weights: raw.iter().map(|w| w / sum).collect(),
        },
    ]
}

/// Every (K, topology, inverse) combination with random grasp vectors.
fn geometries() -> Vec<Grasp> {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let mut out = Vec::new();
    for k in 2..=4 {
        for topology in [Topology::Chain, Topology::Star] {
            for inverse in inverses(&mut r, k) {
                let mut g = Grasp::new(k, topology, inverse).unwrap();
                let vectors: Vec<_> = (0..k).map(|_| v3(&mut r, 0.6)).collect();
                g.set_vectors(&vectors);
                out.push(g);
            }
        }
    }
    out
}

fn stack(blocks: &[Vector6<f64>]) -> DVector<f64> {
    DVector::from_iterator(
        6 * blocks.len(),
        blocks.iter().flat_map(|b| b.iter().copied()),
    )
}
fn split(v: &DVector<f64>) -> Vec<Vector6<f64>> {
    (0..v.len() / 6)
        .map(|i| Vector6::from_column_slice(&v.as_slice()[6 * i..6 * i + 6]))
        .collect()
}

#[test]
fn grasp_and_internal_bases_are_complementary() {
    for g in geometries() {
        let k = g.arms();
        let (w, v, wp) = (g.w_matrix(), g.v_matrix(), g.pinv_matrix());
        assert_eq!(
            (w.nrows(), w.ncols(), v.nrows(), v.ncols()),
            (6, 6 * k, 6 * k, 6 * (k - 1))
        );
        assert!((&w * &v).norm() < 1e-12, "W V ≠ 0");
        assert!(
            (&w * &wp - DMatrix::identity(6, 6)).norm() < 1e-12,
            "W W† ≠ I"
        );
    }
}

#[test]
fn structural_u_inverse_inverts_the_dense_u() {
    for mut g in geometries() {
        let n = 6 * g.arms();
        let u = g.u_matrix();
        let u_inv = g.u_inverse_matrix();
        assert!(
            (&u * &u_inv - DMatrix::identity(n, n)).norm() < 1e-10,
            "U U⁻¹"
        );
        assert!(
            (&u_inv * &u - DMatrix::identity(n, n)).norm() < 1e-10,
            "U⁻¹ U"
        );
    }
}

#[test]
fn wrench_decomposition_and_power_identity_hold() {
    let mut r = ChaCha8Rng::seed_from_u64(2);
    for mut g in geometries() {
        let k = g.arms();
        let h: Vec<_> = (0..k).map(|_| v6(&mut r, 10.0)).collect();
        let v: Vec<_> = (0..k).map(|_| v6(&mut r, 1.0)).collect();
        let h_a = g.absolute_wrench(&h);
        let mut h_r = vec![Vector6::zeros(); k - 1];
        g.internal_wrench(&h, &mut h_r);
        // h = W† h_a + V h_r (eq. 8) and h_r = lower block of U⁻¹ h.
        let (mut share, mut internal) = (vec![Vector6::zeros(); k], vec![Vector6::zeros(); k]);
        g.distribute(&h_a, &mut share);
        g.from_internal(&h_r, &mut internal);
        let rebuilt: Vec<_> = (0..k).map(|i| share[i] + internal[i]).collect();
        assert!((stack(&rebuilt) - stack(&h)).norm() < 1e-10);
        let dense = g.u_inverse_matrix() * stack(&h);
        assert!((dense.rows(6, 6 * (k - 1)) - stack(&h_r)).norm() < 1e-10);
        // hᵀ v = h_aᵀ v_a + h_rᵀ v_r.
        let v_a = g.absolute_twist(&v);
        let mut v_r = vec![Vector6::zeros(); k - 1];
        g.relative_twist(&v, &mut v_r);
        let lhs: f64 = h.iter().zip(&v).map(|(a, b)| a.dot(b)).sum();
        let rhs = h_a.dot(&v_a) + h_r.iter().zip(&v_r).map(|(a, b)| a.dot(b)).sum::<f64>();
        assert!(
            (lhs - rhs).abs() < 1e-10 * (1.0 + lhs.abs()),
            "{lhs} vs {rhs}"
        );
        // [v_a; v_r] = Uᵀ v.
        let ut_v = g.u_matrix().transpose() * stack(&v);
        assert!((ut_v.rows(0, 6) - v_a).norm() < 1e-12);
        assert!((ut_v.rows(6, 6 * (k - 1)) - stack(&v_r)).norm() < 1e-12);
    }
}

#[test]
fn end_effectors_moving_as_one_body_have_no_relative_twist() {
    let mut r = ChaCha8Rng::seed_from_u64(3);
    for g in geometries() {
        let v_o = v6(&mut r, 1.0);
        // Rigid motion: v_i = [ṗ_o + ω × r_i; ω] = W_iᵀ v_o.
        let v = split(&(g.w_matrix().transpose() * DVector::from_column_slice(v_o.as_slice())));
        let mut v_r = vec![Vector6::zeros(); g.arms() - 1];
        g.relative_twist(&v, &mut v_r);
        assert!(stack(&v_r).norm() < 1e-12);
        assert!((g.absolute_twist(&v) - v_o).norm() < 1e-12);
        for (i, vi) in v.iter().enumerate() {
            let w = vi.fixed_rows::<3>(3).into_owned();
            let expect = v_o.fixed_rows::<3>(0) + w.cross(&g.vectors()[i]);
            assert!((vi.fixed_rows::<3>(0) - expect).norm() < 1e-12);
        }
    }
}

#[test]
fn ten_newton_lift_example_of_the_notes() {
    let r = [Vector3::new(0.5, 0.0, 0.0), Vector3::new(-0.3, 0.1, 0.0)];
    let lift = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    // Moore–Penrose: 4.84 N / 5.16 N and opposing ±1.98 N·m at the centre of mass.
    let mut mp = Grasp::new(2, Topology::Chain, RightInverse::MoorePenrose).unwrap();
    mp.set_vectors(&r);
    let mut share = vec![Vector6::zeros(); 2];
    mp.distribute(&lift, &mut share);
    let (f1, f2) = (share[0][2], share[1][2]);
    assert!(
        (f1 - 4.84).abs() < 0.005 && (f2 - 5.16).abs() < 0.005,
        "{f1} {f2}"
    );
    // The internal moment the MP split implies, seen at the centre of mass:
    let m_com: Vec<Vector3<f64>> = (0..2)
        .map(|i| {
            share[i].fixed_rows::<3>(3) + r[i].cross(&share[i].fixed_rows::<3>(0).into_owned())
        })
        .collect();
    // About y (the axis of the lever arms' x offsets): −1.98 and +1.98 N·m.
    assert!(
        (m_com[0].y + 1.98).abs() < 0.005 && (m_com[1].y - 1.98).abs() < 0.005,
        "{m_com:?}"
    );
    assert!(
        ((m_com[0] + m_com[1]) - lift.fixed_rows::<3>(3)).norm() < 1e-12,
        "they cancel"
    );
    // Non-squeezing, equal weights: 5 N each and nothing internal at the centre of mass.
    let mut ns = Grasp::new(2, Topology::Chain, Grasp::equal_weights(2)).unwrap();
    ns.set_vectors(&r);
    ns.distribute(&lift, &mut share);
    for (i, s) in share.iter().enumerate() {
        assert!((s[2] - 5.0).abs() < 1e-12);
        let m = s.fixed_rows::<3>(3) + r[i].cross(&s.fixed_rows::<3>(0).into_owned());
        assert!(m.norm() < 1e-12, "arm {i} moment at COM {m}");
    }
    let mut h_r = vec![Vector6::zeros(); 1];
    ns.internal_wrench(&share, &mut h_r);
    assert!(h_r[0].norm() < 1e-12);
}

#[test]
fn internal_force_sign_tension_positive_squeeze_negative() {
    // Arm 1 at −x, arm 2 at +x of the object. The object pulls each arm toward itself
    // under tension: h_1 = +x, h_2 = −x.
    let r = [Vector3::new(-0.2, 0.0, 0.0), Vector3::new(0.2, 0.0, 0.0)];
    for topology in [Topology::Chain, Topology::Star] {
        let mut g = Grasp::new(2, topology, Grasp::equal_weights(2)).unwrap();
        g.set_vectors(&r);
        let mut h_r = vec![Vector6::zeros(); 1];
        let tension = [
            Vector6::new(20.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            Vector6::new(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        ];
        g.internal_wrench(&tension, &mut h_r);
        assert!((h_r[0][0] - 20.0).abs() < 1e-12, "tension {}", h_r[0]);
        let squeeze = [tension[1], tension[0]];
        g.internal_wrench(&squeeze, &mut h_r);
        assert!((h_r[0][0] + 20.0).abs() < 1e-12, "squeeze {}", h_r[0]);
        // Relative twist: arm 1 moving toward arm 2 gives v_r > 0 along x.
        let mut v_r = vec![Vector6::zeros(); 1];
        g.relative_twist(
            &[Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0), Vector6::zeros()],
            &mut v_r,
        );
        assert!(v_r[0][0] > 0.0);
    }
}

fn random_arms(
    r: &mut ChaCha8Rng,
    k: usize,
    consistent: bool,
) -> (Vec<Isometry3<f64>>, Vec<ArmInput>) {
    let object = Isometry3::from_parts(
        Translation3::from(v3(r, 1.0)),
        UnitQuaternion::from_scaled_axis(v3(r, 2.0)),
    );
    let offsets: Vec<_> = (0..k)
        .map(|_| {
            Isometry3::from_parts(
                Translation3::from(v3(r, 0.4)),
                UnitQuaternion::from_scaled_axis(v3(r, 2.0)),
            )
        })
        .collect();
    let arms = offsets
        .iter()
        .map(|o| {
            let mut pose = object * o;
            if !consistent {
                pose = Isometry3::from_parts(
                    Translation3::from(v3(r, 0.01)),
                    UnitQuaternion::from_scaled_axis(v3(r, 0.02)),
                ) * pose;
            }
            ArmInput {
                pose,
                twist: v6(r, 1.0),
                lambda: Matrix6::identity(),
                mu: Vector6::zeros(),
                wrench: v6(r, 5.0),
            }
        })
        .collect();
    (offsets, arms)
}

/// Moves every arm along its twist for time h (world-frame twist, constant).
fn advance(arms: &[ArmInput], h: f64) -> Vec<ArmInput> {
    arms.iter()
        .map(|a| {
            let w = a.twist.fixed_rows::<3>(3).into_owned();
            let p = a.pose.translation.vector + a.twist.fixed_rows::<3>(0) * h;
            let q = UnitQuaternion::from_scaled_axis(w * h) * a.pose.rotation;
            ArmInput {
                pose: Isometry3::from_parts(Translation3::from(p), q),
                ..*a
            }
        })
        .collect()
}

#[test]
fn tdot_v_matches_finite_differences_of_the_output_map() {
    let mut r = ChaCha8Rng::seed_from_u64(4);
    for k in 2..=4 {
        for inverse in inverses(&mut r, k) {
            for topology in [Topology::Chain, Topology::Star] {
                for consistent in [true, false] {
                    let (offsets, arms) = random_arms(&mut r, k, consistent);
                    let mk = || {
                        CooperativeState::new(
                            Grasp::new(k, topology, inverse.clone()).unwrap(),
                            offsets.clone(),
                        )
                    };
                    let mut s = mk();
                    s.update(&arms);
                    // d/dt [T(x(t)) v] at constant v, central differences.
                    let h = 1e-6;
                    let y_at = |t: f64| {
                        let mut st = mk();
                        let moved = advance(&arms, t);
                        st.update(&moved);
                        let v: Vec<_> = arms.iter().map(|a| a.twist).collect();
                        let mut y = vec![Vector6::zeros(); k];
                        st.apply_t(&v, &mut y);
                        y
                    };
                    let (yp, ym) = (y_at(h), y_at(-h));
                    for b in 0..k {
                        let fd = (yp[b] - ym[b]) / (2.0 * h);
                        let err = (fd - s.tdot_v()[b]).norm();
                        assert!(
                            err < 1e-6 * (1.0 + fd.norm()),
                            "K={k} {topology:?} {inverse:?} consistent={consistent} block {b}: {err}"
                        );
                    }
                    // T T⁻¹ = I through the structural maps.
                    let z: Vec<_> = (0..k).map(|_| v6(&mut r, 1.0)).collect();
                    let (mut x, mut back) = (vec![Vector6::zeros(); k], vec![Vector6::zeros(); k]);
                    s.apply_t_inverse(&z, &mut x);
                    s.apply_t(&x, &mut back);
                    assert!((stack(&back) - stack(&z)).norm() < 1e-10);
                    // y is T v.
                    let v: Vec<_> = arms.iter().map(|a| a.twist).collect();
                    s.apply_t(&v, &mut back);
                    assert!((stack(&back) - stack(s.y())).norm() < 1e-12);
                }
            }
        }
    }
}

#[test]
fn absolute_frame_of_consistent_estimates_is_the_object_frame() {
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let (offsets, arms) = random_arms(&mut r, 3, true);
    let mut s = CooperativeState::new(
        Grasp::new(3, Topology::Chain, Grasp::equal_weights(3)).unwrap(),
        offsets.clone(),
    );
    s.update(&arms);
    for est in s.object_estimates() {
        assert!((est.to_homogeneous() - s.absolute_pose().to_homogeneous()).norm() < 1e-12);
    }
    // r_i points from the object's centre to end-effector i.
    for (i, a) in arms.iter().enumerate() {
        let expect = a.pose.translation.vector - s.absolute_pose().translation.vector;
        assert!((s.grasp().vectors()[i] - expect).norm() < 1e-12);
    }
}
