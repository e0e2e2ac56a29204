//! The least-squares pieces the estimators share.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The cross-product matrix: [u]× v = u × v.
pub(crate) fn skew(u: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0)
}

/// `a` with row i scaled by `w[i]` (a diagonal weighting, without forming it).
pub(crate) fn scale_rows(a: &DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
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
