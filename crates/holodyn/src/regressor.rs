//! The Slotine–Li regressor Y(q, q̇, q̇_r, q̈_r) with
//! Y Θ = M q̈_r + C(q, q̇) q̇_r + G ([P3]).
//!
//! STUB: a slow but correct placeholder (one reference pass per parameter,
//! allocating). The real recursive O(n²) version replaces it with the same
//! signatures.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::{check_matrix, check_vector, Result};
use crate::model::{Model, PARAMS_PER_BODY};

/// Writes Y (n × 10n) with Y Θ = M(q) q̈_r + C(q, q̇) q̇_r + G(q) into `out`.
pub fn regressor(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    out: &mut DMatrix<f64>,
) -> Result<()> {
    let n = model.n();
    for (name, x) in [("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)] {
        check_vector(name, x, n)?;
    }
    check_matrix(
        "regressor output",
        out.nrows(),
        out.ncols(),
        n,
        PARAMS_PER_BODY * n,
    )?;
    crate::kinematics::fk_unchecked(model, data, q);
    regressor_after_fk(model, data, qd, qd_r, qdd_r, out);
    Ok(())
}

/// [`regressor`] after forward kinematics has filled `data` for q.
pub(crate) fn regressor_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    out: &mut DMatrix<f64>,
) {
    let n = model.n();
    let mut theta = vec![0.0; PARAMS_PER_BODY * n];
    let mut tau = vec![0.0; n];
    for j in 0..PARAMS_PER_BODY * n {
        theta.iter_mut().for_each(|t| *t = 0.0);
        theta[j] = 1.0;
        let m = model
            .with_parameters(&theta)
            .expect("unit parameters are finite");
        crate::dynamics::rnea_reference_after_fk(&m, data, qd, qd_r, qdd_r, true, &mut tau);
        for i in 0..n {
            out[(i, j)] = tau[i];
        }
    }
}
