//! The least-squares pieces the estimators share.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The cross-product matrix: [u]× v = u × v.
pub(crate) fn skew(u: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0)
}

/// A least-squares solution of `a x = y` with its columns scaled to unit norm.
pub(crate) struct Solved {
    /// The solution.
    pub x: DVector<f64>,
    /// (AᵀA)⁻¹ of the unscaled columns: the covariance up to the residual's variance.
    pub cov: DMatrix<f64>,
    /// The scaled design's condition number.
    pub condition: f64,
    /// The unknown the weakest singular direction weighs most.
    pub weakest: usize,
}

/// Solves `a x = y` by SVD with the columns scaled to unit norm (so the condition
/// number compares unknowns of different units fairly).
pub(crate) fn solve_scaled(a: &DMatrix<f64>, y: &DVector<f64>) -> Solved {
    let scale = DVector::from_iterator(
        a.ncols(),
        a.column_iter().map(|c| 1.0 / c.norm().max(1e-300)),
    );
    let svd = scale_columns(a, &scale).svd(true, true);
    let s = &svd.singular_values;
    let condition = s.max() / s.min().max(1e-300);
    let v = svd.v_t.as_ref().expect("V was computed").transpose();
    let weakest = v.column(s.imin()).iamax();
    let x = svd
        .solve(y, 1e-300)
        .expect("U and V were computed")
        .component_mul(&scale);
    let inv_s2 = DMatrix::from_diagonal(&s.map(|x| 1.0 / (x * x).max(1e-300)));
    let d = DMatrix::from_diagonal(&scale);
    let cov = &d * (&v * inv_s2 * v.transpose()) * &d;
    Solved {
        x,
        cov,
        condition,
        weakest,
    }
}

/// `first` refined with each kind of row (force, moment: six per sample) weighted
/// by its own residual — a newton and a newton-metre are not the same size of
/// error — and the weighted residual's squared norm (its variance per degree of
/// freedom scales [`Solved::cov`]).
pub(crate) fn reweighted_by_kind(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    first: &Solved,
) -> (Solved, f64) {
    let (rf, rm) = rms_by_kind(&(y - a * &first.x));
    let (wf, wm) = (1.0 / rf.max(1e-9), 1.0 / rm.max(1e-9));
    let w = DVector::from_iterator(
        a.nrows(),
        (0..a.nrows()).map(|i| if i % 6 < 3 { wf } else { wm }),
    );
    let aw = scale_rows(a, &w);
    let yw = y.component_mul(&w);
    let solved = solve_scaled(&aw, &yw);
    let residual = (&yw - &aw * &solved.x).norm_squared();
    (solved, residual)
}

/// `a` with column j scaled by `s[j]`.
fn scale_columns(a: &DMatrix<f64>, s: &DVector<f64>) -> DMatrix<f64> {
    let mut out = a.clone();
    for (mut col, sj) in out.column_iter_mut().zip(s.iter()) {
        col *= *sj;
    }
    out
}

/// `a` with row i scaled by `w[i]` (a diagonal weighting, without forming it).
fn scale_rows(a: &DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
    let mut out = a.clone();
    for (mut row, wi) in out.row_iter_mut().zip(w.iter()) {
        row *= *wi;
    }
    out
}

/// The RMS of the force rows and of the moment rows of stacked wrench residuals
/// (six rows per sample: force, then moment).
pub(crate) fn rms_by_kind(r: &DVector<f64>) -> (f64, f64) {
    let (mut f, mut m) = (0.0, 0.0);
    for (i, v) in r.iter().enumerate() {
        if i % 6 < 3 { f += v * v } else { m += v * v }
    }
    let n = (r.len() / 2) as f64;
    ((f / n).sqrt(), (m / n).sqrt())
}
