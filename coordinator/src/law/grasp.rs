//! Grasp geometry of K arms holding one object (paper eqs. 4–12, 17, with the errata
//! of `docs/paper.md`): the grasp matrix W, the internal-force basis V, a right
//! inverse W† of W, and U = [W† V] with its inverse applied by block structure.
//!
//! All maps work on slices of 6-vectors (one per arm or per pair) in O(K); nothing
//! here forms a 6K × 6K matrix except the `*_matrix` functions used by tests and docs.
//!
//! Blocks (r_i: from the object's centre of mass to end-effector i, S(r) f = r × f):
//! W_i = [I 0; S(r_i) I] (eq. 6–7), V_i = [I 0; −S(r_i) I] = W_i⁻¹ (eq. 12).

use arm_dynamics::skew;
use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};
use serde::Deserialize;

/// Which K−1 pairs of end-effectors the internal forces are defined between (eq. 10–11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Topology {
    /// Pairs (1,2), (2,3), …, (K−1,K).
    #[default]
    Chain,
    /// Pairs (1,2), (1,3), …, (1,K).
    Star,
}

/// The right inverse of W used to share the object wrench among the arms (eq. 8).
#[derive(Debug, Clone, PartialEq)]
pub enum RightInverse {
    /// Moore–Penrose W† = Wᵀ (W Wᵀ)⁻¹.
    MoorePenrose,
    /// Non-squeezing W‡ = [λ₁V₁; …; λ_K V_K], λ_i ≥ 0, Σλ_i = 1: arm i carries exactly
    /// λ_i of the object wrench and no internal load (`docs/paper.md`, W†).
    NonSqueezing {
        /// Load-sharing weights λ_i.
        weights: Vec<f64>,
    },
}

/// Invalid grasp set-ups.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// Fewer than two arms.
    #[error("a cooperative grasp needs at least 2 arms, got {0}")]
    TooFewArms(usize),
    /// Weights of the wrong count, negative, non-finite or not summing to one.
    #[error("load-sharing weights: {0}")]
    BadWeights(String),
}

/// Grasp geometry for K arms; update with [`Grasp::set_vectors`] every cycle.
#[derive(Debug, Clone)]
pub struct Grasp {
    topology: Topology,
    inverse: RightInverse,
    r: Vec<Vector3<f64>>,
    pairs: Vec<(usize, usize)>,
    /// (W Wᵀ)⁻¹, kept for the Moore–Penrose inverse.
    g_inv: Matrix6<f64>,
    scratch: Vec<Vector6<f64>>,
}

/// W_i h: the wrench h at end-effector i moved to the centre of mass.
pub fn w_apply(r: &Vector3<f64>, h: &Vector6<f64>) -> Vector6<f64> {
    let f = h.fixed_rows::<3>(0);
    let m = r.cross(&f.into_owned()) + h.fixed_rows::<3>(3);
    Vector6::new(f[0], f[1], f[2], m[0], m[1], m[2])
}
/// V_i h = W_i⁻¹ h: a wrench at the centre of mass moved to end-effector i.
pub fn v_apply(r: &Vector3<f64>, h: &Vector6<f64>) -> Vector6<f64> {
    w_apply(&-r, h)
}
/// W_iᵀ v = [ṗ − r × ω; ω].
pub fn wt_apply(r: &Vector3<f64>, v: &Vector6<f64>) -> Vector6<f64> {
    vt_apply(&-r, v)
}
/// V_iᵀ v = [ṗ + r × ω; ω]: the velocity of the object point at the centre of mass
/// as seen from end-effector i's twist.
pub fn vt_apply(r: &Vector3<f64>, v: &Vector6<f64>) -> Vector6<f64> {
    let w = v.fixed_rows::<3>(3).into_owned();
    let p = v.fixed_rows::<3>(0) + r.cross(&w);
    Vector6::new(p[0], p[1], p[2], w[0], w[1], w[2])
}

fn w_block(r: &Vector3<f64>) -> Matrix6<f64> {
    let mut w = Matrix6::identity();
    w.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(r));
    w
}

impl Grasp {
    /// Geometry for `k` arms (grasp vectors zero until [`Self::set_vectors`]).
    pub fn new(k: usize, topology: Topology, inverse: RightInverse) -> Result<Self, GraspError> {
        if k < 2 {
            return Err(GraspError::TooFewArms(k));
        }
        if let RightInverse::NonSqueezing { weights } = &inverse {
            if weights.len() != k {
                return Err(GraspError::BadWeights(format!(
                    "{} weights for {k} arms",
                    weights.len()
                )));
            }
            if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
                return Err(GraspError::BadWeights("each must be finite and ≥ 0".into()));
            }
            let sum: f64 = weights.iter().sum();
            if (sum - 1.0).abs() > 1e-9 {
                return Err(GraspError::BadWeights(format!("they sum to {sum}, not 1")));
            }
        }
        let pairs = match topology {
            Topology::Chain => (0..k - 1).map(|p| (p, p + 1)).collect(),
            Topology::Star => (1..k).map(|j| (0, j)).collect(),
        };
        let mut g = Self {
            topology,
            inverse,
            r: vec![Vector3::zeros(); k],
            pairs,
            g_inv: Matrix6::identity(),
            scratch: vec![Vector6::zeros(); k],
        };
        g.set_vectors(&vec![Vector3::zeros(); k]);
        Ok(g)
    }

    /// Equal load sharing λ_i = 1/K with the non-squeezing inverse (the default).
    pub fn equal_weights(k: usize) -> RightInverse {
        RightInverse::NonSqueezing {
            weights: vec![1.0 / k as f64; k],
        }
    }

    /// Number of arms K.
    pub fn arms(&self) -> usize {
        self.r.len()
    }
    /// The K−1 pairs (k, l) of eq. (11), zero-based.
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }
    /// Grasp vectors r_i (object centre of mass → end-effector i), world frame.
    pub fn vectors(&self) -> &[Vector3<f64>] {
        &self.r
    }
    /// The right inverse in use.
    pub fn inverse(&self) -> &RightInverse {
        &self.inverse
    }
    /// Pair topology.
    pub fn topology(&self) -> Topology {
        self.topology
    }

    /// Sets the grasp vectors r_i (len K, world frame).
    pub fn set_vectors(&mut self, r: &[Vector3<f64>]) {
        self.r.copy_from_slice(r);
        if self.inverse == RightInverse::MoorePenrose {
            let mut g = Matrix6::zeros();
            for ri in &self.r {
                let w = w_block(ri);
                g += w * w.transpose();
            }
            // G ⪰ W₁W₁ᵀ ≻ 0: always invertible.
            self.g_inv = g.cholesky().expect("W Wᵀ is positive definite").inverse();
        }
    }

    /// (W Wᵀ)⁻¹ (meaningful with the Moore–Penrose inverse).
    pub(crate) fn g_inverse(&self) -> &Matrix6<f64> {
        &self.g_inv
    }

    /// h_a = W h (eq. 4): the resultant wrench on the object at its centre of mass.
    pub fn absolute_wrench(&self, h: &[Vector6<f64>]) -> Vector6<f64> {
        self.r.iter().zip(h).map(|(r, h)| w_apply(r, h)).sum()
    }

    /// W† h_a: the share of the object wrench h_a at each end-effector.
    pub fn distribute(&self, h_a: &Vector6<f64>, out: &mut [Vector6<f64>]) {
        match &self.inverse {
            RightInverse::MoorePenrose => {
                let g = self.g_inv * h_a;
                for (o, r) in out.iter_mut().zip(&self.r) {
                    *o = wt_apply(r, &g);
                }
            }
            RightInverse::NonSqueezing { weights } => {
                for ((o, r), w) in out.iter_mut().zip(&self.r).zip(weights) {
                    *o = v_apply(r, h_a) * *w;
                }
            }
        }
    }

    /// V h_r (eq. 8, second term): end-effector wrenches of the internal forces h_r.
    pub fn from_internal(&self, h_r: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        out.iter_mut().for_each(|o| *o = Vector6::zeros());
        for (&(k, l), hr) in self.pairs.iter().zip(h_r) {
            out[k] += v_apply(&self.r[k], hr);
            out[l] -= v_apply(&self.r[l], hr);
        }
    }

    /// h_r from measured wrenches h: the unique h_r with h = W† W h + V h_r (eq. 8).
    /// h − W†W h lies in N(W) = R(V), so any left inverse of V recovers h_r exactly;
    /// the chain/star structure gives one in O(K).
    pub fn internal_wrench(&mut self, h: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        let h_a = self.absolute_wrench(h);
        let mut rho = std::mem::take(&mut self.scratch);
        self.distribute(&h_a, &mut rho);
        for (r, hi) in rho.iter_mut().zip(h) {
            *r = hi - *r;
        }
        self.left_inverse_v(&rho, out);
        self.scratch = rho;
    }

    /// L ρ with L V = I, for ρ in R(V).
    fn left_inverse_v(&self, rho: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        match self.topology {
            // ρ_j = −V_j h_{r,j} for j ≥ 1.
            Topology::Star => {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = -w_apply(&self.r[j + 1], &rho[j + 1]);
                }
            }
            // W_i ρ_i = h_{r,i} − h_{r,i−1}.
            Topology::Chain => {
                let mut acc = Vector6::zeros();
                for (p, o) in out.iter_mut().enumerate() {
                    acc += w_apply(&self.r[p], &rho[p]);
                    *o = acc;
                }
            }
        }
    }

    /// Lᵀ z for the structural left inverse L of [`Self::left_inverse_v`].
    fn left_inverse_v_transpose(&self, z: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        match self.topology {
            Topology::Star => {
                out[0] = Vector6::zeros();
                for (j, zj) in z.iter().enumerate() {
                    out[j + 1] = -wt_apply(&self.r[j + 1], zj);
                }
            }
            Topology::Chain => {
                let k = self.arms();
                out[k - 1] = Vector6::zeros();
                let mut acc = Vector6::zeros();
                for m in (0..k - 1).rev() {
                    acc += z[m];
                    out[m] = wt_apply(&self.r[m], &acc);
                }
            }
        }
    }

    /// v_a = W†ᵀ v (eq. 17, first block): the absolute twist of the object frame.
    pub fn absolute_twist(&self, v: &[Vector6<f64>]) -> Vector6<f64> {
        match &self.inverse {
            RightInverse::MoorePenrose => {
                let s: Vector6<f64> = self.r.iter().zip(v).map(|(r, v)| w_apply(r, v)).sum();
                self.g_inv * s
            }
            RightInverse::NonSqueezing { weights } => self
                .r
                .iter()
                .zip(v)
                .zip(weights)
                .map(|((r, v), w)| vt_apply(r, v) * *w)
                .sum(),
        }
    }

    /// v_r = Vᵀ v (eq. 17, second block): relative twists of the K−1 pairs.
    pub fn relative_twist(&self, v: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        for (o, &(k, l)) in out.iter_mut().zip(&self.pairs) {
            *o = vt_apply(&self.r[k], &v[k]) - vt_apply(&self.r[l], &v[l]);
        }
    }

    /// v = U⁻ᵀ [v_a; v_r]: the end-effector twists with given absolute and relative
    /// twists. U⁻¹ = [W; L (I − W† W)] for any right inverse W† (Uᵀ v then gives back
    /// [v_a; v_r]), applied in O(K).
    pub fn twists_from(
        &mut self,
        v_a: &Vector6<f64>,
        v_r: &[Vector6<f64>],
        out: &mut [Vector6<f64>],
    ) {
        let mut u = std::mem::take(&mut self.scratch);
        self.left_inverse_v_transpose(v_r, &mut u);
        let correction = v_a - self.absolute_twist(&u);
        for ((o, r), ui) in out.iter_mut().zip(&self.r).zip(&u) {
            *o = wt_apply(r, &correction) + ui;
        }
        self.scratch = u;
    }

    // ---- dense forms, for tests and documentation (they allocate) ----

    /// W (6 × 6K).
    pub fn w_matrix(&self) -> DMatrix<f64> {
        let k = self.arms();
        let mut w = DMatrix::zeros(6, 6 * k);
        for (i, r) in self.r.iter().enumerate() {
            w.view_mut((0, 6 * i), (6, 6)).copy_from(&w_block(r));
        }
        w
    }

    /// V (6K × 6(K−1)).
    pub fn v_matrix(&self) -> DMatrix<f64> {
        let k = self.arms();
        let mut v = DMatrix::zeros(6 * k, 6 * (k - 1));
        for (p, &(a, b)) in self.pairs.iter().enumerate() {
            v.view_mut((6 * a, 6 * p), (6, 6))
                .copy_from(&w_block(&-self.r[a]));
            v.view_mut((6 * b, 6 * p), (6, 6))
                .copy_from(&-w_block(&-self.r[b]));
        }
        v
    }

    /// W† (6K × 6).
    pub fn pinv_matrix(&self) -> DMatrix<f64> {
        let k = self.arms();
        let mut m = DMatrix::zeros(6 * k, 6);
        for c in 0..6 {
            let mut out = vec![Vector6::zeros(); k];
            self.distribute(&Vector6::ith(c, 1.0), &mut out);
            for (i, o) in out.iter().enumerate() {
                m.view_mut((6 * i, c), (6, 1)).copy_from(o);
            }
        }
        m
    }

    /// U = [W† V] (6K × 6K).
    pub fn u_matrix(&self) -> DMatrix<f64> {
        let k = self.arms();
        let mut u = DMatrix::zeros(6 * k, 6 * k);
        u.view_mut((0, 0), (6 * k, 6))
            .copy_from(&self.pinv_matrix());
        u.view_mut((0, 6), (6 * k, 6 * (k - 1)))
            .copy_from(&self.v_matrix());
        u
    }

    /// U⁻¹, assembled column by column from the structural map [`Self::twists_from`]
    /// (U⁻ᵀ), so that tests check the O(K) code against the dense U.
    pub fn u_inverse_matrix(&mut self) -> DMatrix<f64> {
        let k = self.arms();
        let mut u_inv_t = DMatrix::zeros(6 * k, 6 * k);
        let mut out = vec![Vector6::zeros(); k];
        for c in 0..6 * k {
            let mut z = vec![Vector6::zeros(); k];
            z[c / 6][c % 6] = 1.0;
            self.twists_from(&z[0].clone(), &z[1..], &mut out);
            for (i, o) in out.iter().enumerate() {
                u_inv_t.view_mut((6 * i, c), (6, 1)).copy_from(o);
            }
        }
        u_inv_t.transpose()
    }
}
