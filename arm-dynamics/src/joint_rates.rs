//! The joint rates that move the tip at a given twist: q̇ = J⁺ v = Jᵀ (J Jᵀ)⁻¹ v, the
//! minimum-norm solution (for six joints J⁻¹ v; for a redundant arm the one with no
//! null-space motion, which is what the agents' null-space damping drives towards).
//! Used to check a planned motion against each joint's speed limit, in the task
//! validation and in the coordinator's guard every cycle; it allocates nothing.

use nalgebra::{Matrix6, Vector6};

/// q̇ = J⁺ v into `out` (length n), for the 6 × n Jacobian whose entry (row r,
/// column k) is `jac(r, k)`. None where J Jᵀ is not positive definite (a singular
/// configuration: no finite joint rate gives every twist).
pub fn min_norm_joint_rates(
    n: usize,
    jac: impl Fn(usize, usize) -> f64,
    v: &Vector6<f64>,
    out: &mut [f64],
) -> Option<()> {
    debug_assert_eq!(out.len(), n);
    let mut jjt = Matrix6::zeros();
    for r in 0..6 {
        for c in r..6 {
            let s: f64 = (0..n).map(|k| jac(r, k) * jac(c, k)).sum();
            jjt[(r, c)] = s;
            jjt[(c, r)] = s;
        }
    }
    let y = jjt.cholesky()?.solve(v);
    for (k, o) in out.iter_mut().enumerate() {
        *o = (0..6).map(|r| jac(r, k) * y[r]).sum();
    }
    out.iter().all(|x| x.is_finite()).then_some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// For a square J it is J⁻¹ v; for a redundant one it solves J q̇ = v with the
    /// smallest |q̇| (orthogonal to J's null space).
    #[test]
    fn solves_the_twist_with_the_smallest_rates() {
        let j6 = DMatrix::from_fn(6, 6, |r, c| {
            ((r * 7 + c * 3) % 5) as f64 + if r == c { 4.0 } else { 0.0 }
        });
        let v = Vector6::new(0.1, -0.2, 0.3, 0.05, 0.0, -0.4);
        let mut q = [0.0; 6];
        min_norm_joint_rates(6, |r, k| j6[(r, k)], &v, &mut q).unwrap();
        let back = &j6 * nalgebra::DVector::from_column_slice(&q);
        assert!((back - nalgebra::DVector::from_column_slice(v.as_slice())).norm() < 1e-12);
        let j7 = DMatrix::from_fn(6, 7, |r, c| {
            ((r * 5 + c * 2) % 7) as f64 - 2.0 + if r == c { 5.0 } else { 0.0 }
        });
        let mut q = [0.0; 7];
        min_norm_joint_rates(7, |r, k| j7[(r, k)], &v, &mut q).unwrap();
        let qd = nalgebra::DVector::from_column_slice(&q);
        assert!((&j7 * &qd - nalgebra::DVector::from_column_slice(v.as_slice())).norm() < 1e-10);
        let pinv = j7.clone().pseudo_inverse(1e-12).unwrap();
        let expected = pinv * nalgebra::DVector::from_column_slice(v.as_slice());
        assert!((qd - expected).norm() < 1e-10);
        // A singular J: no answer.
        let mut flat = j6.clone();
        flat.row_mut(5).fill(0.0);
        assert!(min_norm_joint_rates(6, |r, k| flat[(r, k)], &v, &mut [0.0; 6]).is_none());
    }
}
