//! Absolute and relative quantities of the K-arm system from the arms' poses, twists
//! and wrenches (paper eqs. 8, 17, 25–28), and the terms of the output map
//! y = T v = R Uᵀ v (E = I) that the decoupling law needs: T, T⁻¹ and Ṫ v.
//!
//! Frames: each arm's estimate of the object frame is its end-effector pose composed
//! with the inverse grasp offset; the absolute frame (p_a, R_a) is their weighted mean
//! (`docs/paper.md`, signs coop fixed). ᵃR_o = R_aᵀ.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::law::arm_input::ArmInput;
use crate::law::grasp::{Grasp, RightInverse};
use arm_dynamics::skew;

/// Everything the coordinator derives from one set of arm states. Outputs are stacked
/// in K blocks of 6: block 0 is absolute, blocks 1…K−1 are the pairs.
#[derive(Debug, Clone)]
pub struct CooperativeState {
    grasp: Grasp,
    offsets: Vec<Isometry3<f64>>,
    weights: Vec<f64>,
    object_estimates: Vec<Isometry3<f64>>,
    absolute_pose: Isometry3<f64>,
    frame_rate: Vector3<f64>,
    v: Vec<Vector6<f64>>,
    v_a: Vector6<f64>,
    v_r: Vec<Vector6<f64>>,
    h: Vec<Vector6<f64>>,
    h_a: Vector6<f64>,
    h_r: Vec<Vector6<f64>>,
    h_r_object: Vec<Vector6<f64>>,
    y: Vec<Vector6<f64>>,
    tdot_v: Vec<Vector6<f64>>,
    scratch: Vec<Vector6<f64>>,
    r_buf: Vec<Vector3<f64>>,
    /// Per-grasp compliance (1/stiffness, grasp-frame axes) for the deflection correction.
    compliance: Option<Vec<Vector6<f64>>>,
}

/// The grasp frame implied by the end-effector pose and the spring wrench h̃ it feels:
/// p_g = p_e + R C_t Rᵀ f, R_g = exp(R C_r Rᵀ m) R_e (C: compliance, R ≈ R_g ≈ R_e).
pub(crate) fn deflected(
    pose: &Isometry3<f64>,
    wrench: &Vector6<f64>,
    compliance: &Vector6<f64>,
) -> Isometry3<f64> {
    let r = pose.rotation;
    let f_local = r.inverse() * lin(wrench);
    let m_local = r.inverse() * ang(wrench);
    let dp = r * f_local.component_mul(&compliance.fixed_rows::<3>(0));
    let dth = r * m_local.component_mul(&compliance.fixed_rows::<3>(3));
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + dp),
        UnitQuaternion::from_scaled_axis(dth) * r,
    )
}

/// Rotates both 3-vector halves of a twist or wrench by `r`.
pub fn rotate6(r: &Matrix3<f64>, x: &Vector6<f64>) -> Vector6<f64> {
    let a = r * x.fixed_rows::<3>(0);
    let b = r * x.fixed_rows::<3>(3);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn lin(x: &Vector6<f64>) -> Vector3<f64> {
    x.fixed_rows::<3>(0).into_owned()
}
fn ang(x: &Vector6<f64>) -> Vector3<f64> {
    x.fixed_rows::<3>(3).into_owned()
}
fn stack(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

impl CooperativeState {
    /// State for the arms grasping at `offsets` (ᵒT_g_i: pose of grasp frame i in the
    /// object frame, which the end-effector frame i coincides with when unloaded).
    pub fn new(grasp: Grasp, offsets: Vec<Isometry3<f64>>) -> Self {
        let k = grasp.arms();
        assert_eq!(offsets.len(), k, "one grasp offset per arm");
        let weights = match grasp.inverse() {
            RightInverse::NonSqueezing { weights } => weights.clone(),
            RightInverse::MoorePenrose => vec![1.0 / k as f64; k],
        };
        let z = vec![Vector6::zeros(); k];
        Self {
            grasp,
            offsets,
            weights,
            object_estimates: vec![Isometry3::identity(); k],
            absolute_pose: Isometry3::identity(),
            frame_rate: Vector3::zeros(),
            v: z.clone(),
            v_a: Vector6::zeros(),
            v_r: z[1..].to_vec(),
            h: z.clone(),
            h_a: Vector6::zeros(),
            h_r: z[1..].to_vec(),
            h_r_object: z[1..].to_vec(),
            y: z.clone(),
            tdot_v: z.clone(),
            scratch: z,
            r_buf: vec![Vector3::zeros(); k],
            compliance: None,
        }
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.offsets.len()
    }

    /// Recomputes everything from the arms' poses, twists and wrenches.
    pub fn update(&mut self, arms: &[ArmInput]) {
        let k = self.arms();
        debug_assert_eq!(arms.len(), k);
        // Per-arm object estimates and grasp vectors r_i (object COM → end-effector i).
        let mut p_a = Vector3::zeros();
        for (i, arm) in arms.iter().enumerate() {
            let grasp_frame = match &self.compliance {
                Some(c) => deflected(&arm.pose, &arm.wrench, &c[i]),
                None => arm.pose,
            };
            let est = grasp_frame * self.offsets[i].inverse();
            self.object_estimates[i] = est;
            p_a += est.translation.vector * self.weights[i];
            self.v[i] = arm.twist;
            self.h[i] = arm.wrench;
        }
        let (q_a, frame_rate) = self.mean_rotation();
        self.absolute_pose = Isometry3::from_parts(Translation3::from(p_a), q_a);
        self.frame_rate = frame_rate;
        self.set_grasp_vectors(arms);
        // eq. (17) and eq. (8).
        self.v_a = self.grasp.absolute_twist(&self.v);
        self.grasp.relative_twist(&self.v, &mut self.v_r);
        self.h_a = self.grasp.absolute_wrench(&self.h);
        self.grasp.internal_wrench(&self.h, &mut self.h_r);
        // eq. (26): relative quantities in the object (absolute) frame.
        let rt = self.r_a_transpose();
        for p in 0..k - 1 {
            self.h_r_object[p] = rotate6(&rt, &self.h_r[p]);
        }
        self.y[0] = self.v_a;
        for p in 0..k - 1 {
            self.y[p + 1] = rotate6(&rt, &self.v_r[p]);
        }
        self.compute_tdot_v();
    }

    fn set_grasp_vectors(&mut self, arms: &[ArmInput]) {
        for (i, r) in self.r_buf.iter_mut().enumerate() {
            *r = arms[i].pose.translation.vector - self.object_estimates[i].translation.vector;
        }
        self.grasp.set_vectors(&self.r_buf);
    }

    /// Corrects the object estimates for grasp deflection: with per-grasp stiffness
    /// [k_x, k_y, k_z, k_rx, k_ry, k_rz] (grasp-frame axes), the grasp frame sits at
    /// the end-effector displaced by K⁻¹ h̃ (quasi-static spring). `None` turns it off.
    pub fn set_grasp_stiffness(&mut self, stiffness: Option<&[[f64; 6]]>) {
        self.compliance = stiffness.map(|s| {
            s.iter()
                .map(|k| Vector6::from_fn(|r, _| 1.0 / k[r]))
                .collect()
        });
    }

    /// Weighted quaternion mean of the per-arm object attitudes and its exact rate of
    /// change given the end-effector angular velocities (q̇_i = ½ ω_i ⊗ q_i).
    fn mean_rotation(&self) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let q0 = self.object_estimates[0].rotation.into_inner();
        let mut sum = Quaternion::new(0.0, 0.0, 0.0, 0.0);
        let mut rate = Quaternion::new(0.0, 0.0, 0.0, 0.0);
        for (i, est) in self.object_estimates.iter().enumerate() {
            let q = est.rotation.into_inner();
            let s = if q.coords.dot(&q0.coords) < 0.0 {
                -1.0
            } else {
                1.0
            };
            let w = ang(&self.v[i]);
            let qdot = Quaternion::from_parts(0.0, w) * q * 0.5;
            sum += q * (s * self.weights[i]);
            rate += qdot * (s * self.weights[i]);
        }
        let n = sum.norm();
        let qm = sum / n;
        let qm_dot = (rate - qm * qm.coords.dot(&rate.coords)) / n;
        let omega = (qm_dot * qm.conjugate()).vector() * 2.0;
        (UnitQuaternion::new_unchecked(qm), omega.into_owned())
    }

    fn r_a_transpose(&self) -> Matrix3<f64> {
        self.absolute_pose
            .rotation
            .to_rotation_matrix()
            .matrix()
            .transpose()
    }

    /// Ṫ v for y = R Uᵀ v (eq. 30's first term), with ṙ_i = ω_i × r_i and
    /// d(R_aᵀ)/dt = −R_aᵀ S(ω_f), ω_f the absolute frame's angular velocity.
    fn compute_tdot_v(&mut self) {
        let k = self.arms();
        let r = self.grasp.vectors();
        let rdot = |i: usize| ang(&self.v[i]).cross(&r[i]);
        self.tdot_v[0] = match self.grasp.inverse() {
            RightInverse::NonSqueezing { weights } => (0..k)
                .map(|i| stack(rdot(i).cross(&ang(&self.v[i])), Vector3::zeros()) * weights[i])
                .sum(),
            RightInverse::MoorePenrose => {
                // v_a = G⁻¹ s with s = Σ W_i v_i, G = Σ W_i W_iᵀ.
                let g_inv = self.grasp.g_inverse();
                let mut s = Vector6::zeros();
                let mut wdot_v = Vector6::zeros();
                let mut gdot = Matrix6::zeros();
                for (i, (ri, vi)) in r.iter().zip(&self.v).enumerate() {
                    s += crate::law::grasp::w_apply(ri, vi);
                    let rd = rdot(i);
                    wdot_v += stack(Vector3::zeros(), rd.cross(&lin(vi)));
                    let (si, sdi) = (skew(ri), skew(&rd));
                    // Ẇ_i W_iᵀ + W_i Ẇ_iᵀ with Ẇ_i = [0 0; S(ṙ_i) 0].
                    let mut b = Matrix6::zeros();
                    b.fixed_view_mut::<3, 3>(3, 0).copy_from(&sdi);
                    b.fixed_view_mut::<3, 3>(3, 3)
                        .copy_from(&(sdi * si.transpose()));
                    gdot += b + b.transpose();
                }
                g_inv * (wdot_v - gdot * (g_inv * s))
            }
        };
        let rt = self.r_a_transpose();
        let wf = self.frame_rate;
        for (p, &(a, b)) in self.grasp.pairs().iter().enumerate() {
            let u = rdot(a).cross(&ang(&self.v[a])) - rdot(b).cross(&ang(&self.v[b]));
            let vr = &self.v_r[p];
            let frame_term = stack(-(rt * wf.cross(&lin(vr))), -(rt * wf.cross(&ang(vr))));
            self.tdot_v[p + 1] = stack(rt * u, Vector3::zeros()) + frame_term;
        }
    }

    /// T x = R Uᵀ x for end-effector twists (or accelerations) x, into K output blocks.
    pub fn apply_t(&mut self, x: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        out[0] = self.grasp.absolute_twist(x);
        let rt = self.r_a_transpose();
        let mut rel = std::mem::take(&mut self.scratch);
        self.grasp.relative_twist(x, &mut rel[..self.arms() - 1]);
        for p in 0..self.arms() - 1 {
            out[p + 1] = rotate6(&rt, &rel[p]);
        }
        self.scratch = rel;
    }

    /// x = T⁻¹ z = U⁻ᵀ R⁻¹ z, by block structure (no 6K × 6K inverse).
    pub fn apply_t_inverse(&mut self, z: &[Vector6<f64>], out: &mut [Vector6<f64>]) {
        let ra = *self.absolute_pose.rotation.to_rotation_matrix().matrix();
        let mut rel = std::mem::take(&mut self.scratch);
        for p in 0..self.arms() - 1 {
            rel[p] = rotate6(&ra, &z[p + 1]);
        }
        self.grasp.twists_from(&z[0], &rel[..self.arms() - 1], out);
        self.scratch = rel;
    }

    /// The grasps' modelled compliance, per arm (1/stiffness, grasp-frame axes; None:
    /// the grasps are taken as rigid).
    pub fn compliance(&self) -> Option<&[Vector6<f64>]> {
        self.compliance.as_deref()
    }

    /// The grasp geometry at the current grasp vectors.
    pub fn grasp(&self) -> &Grasp {
        &self.grasp
    }
    /// Mutable grasp geometry (for the structural maps that use scratch space).
    pub fn grasp_mut(&mut self) -> &mut Grasp {
        &mut self.grasp
    }
    /// Each arm's estimate of the object frame (end-effector pose · grasp offset⁻¹).
    pub fn object_estimates(&self) -> &[Isometry3<f64>] {
        &self.object_estimates
    }
    /// Absolute frame (p_a, R_a) in the world.
    pub fn absolute_pose(&self) -> &Isometry3<f64> {
        &self.absolute_pose
    }
    /// Angular velocity of the absolute frame R_a, world frame.
    pub fn frame_rate(&self) -> &Vector3<f64> {
        &self.frame_rate
    }
    /// Absolute twist v_a (eq. 17), world frame.
    pub fn v_a(&self) -> &Vector6<f64> {
        &self.v_a
    }
    /// Relative twists v_r (eq. 17), world frame, one per pair.
    pub fn v_r(&self) -> &[Vector6<f64>] {
        &self.v_r
    }
    /// Resultant object wrench h_a = W h (eq. 4).
    pub fn h_a(&self) -> &Vector6<f64> {
        &self.h_a
    }
    /// Internal wrenches h_r (eq. 8), world frame; > 0 along a pair's line is tension.
    pub fn h_r(&self) -> &[Vector6<f64>] {
        &self.h_r
    }
    /// Internal wrenches in the object frame ᵃh_r (eq. 26).
    pub fn h_r_object(&self) -> &[Vector6<f64>] {
        &self.h_r_object
    }
    /// Output y = [v_a; ᵃv_r] (eq. 26), K blocks.
    pub fn y(&self) -> &[Vector6<f64>] {
        &self.y
    }
    /// Ṫ v, K blocks.
    pub fn tdot_v(&self) -> &[Vector6<f64>] {
        &self.tdot_v
    }
    /// Weights of the absolute-pose mean.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
}
