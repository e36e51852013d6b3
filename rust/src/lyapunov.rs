//! Continuous Lyapunov equation  A X + X Aᵀ + Q = 0  (python-control's `lyap`, paper Eq. 30).
//!
//! PLACEHOLDER: a dense Kronecker solve, only for small n, until the Bartels–Stewart
//! solver lands. The public signatures below are the contract other modules use.

use crate::check;
use crate::error::{Error, Result};
use faer::prelude::*;
use faer::{Mat, MatRef};

/// Largest n the placeholder Kronecker solver accepts.
const KRON_MAX_N: usize = 80;

/// Relative residual ‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F).
pub fn residual(a: MatRef<'_, f64>, x: MatRef<'_, f64>, q: MatRef<'_, f64>) -> f64 {
    let r = a * x + x * a.transpose() + q;
    let den = 2.0 * a.norm_l2() * x.norm_l2() + q.norm_l2();
    if den == 0.0 {
        0.0
    } else {
        r.norm_l2() / den
    }
}

/// Solve A X + X Aᵀ + Q = 0 for square real A and symmetric Q; returns symmetric X.
///
/// Errors: shapes, non-finite entries, non-symmetric Q (`Input`); λi(A) + λj(A) = 0 (`Singular`).
pub fn lyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = check::square("A", a)?;
    check::finite("A", a)?;
    check::shape("Q", q, Some(n), Some(n))?;
    check::symmetric("Q", q)?;
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    if n > KRON_MAX_N {
        return Err(Error::input(format!(
            "A: placeholder Lyapunov solver handles n <= {KRON_MAX_N}, got {n}"
        )));
    }
    let nn = n * n;
    let mut kmat = Mat::<f64>::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = i + j * n;
            for k in 0..n {
                // (A X)_{ij} = Σ_k A_ik X_kj ; (X Aᵀ)_{ij} = Σ_k X_ik A_jk
                kmat[(row, k + j * n)] += a.read(i, k);
                kmat[(row, i + k * n)] += a.read(j, k);
            }
        }
    }
    let mut rhs = Mat::<f64>::zeros(nn, 1);
    for j in 0..n {
        for i in 0..n {
            rhs[(i + j * n, 0)] = -q.read(i, j);
        }
    }
    let lu = kmat.full_piv_lu();
    let sol = lu.solve(&rhs);
    let mut x = Mat::<f64>::from_fn(n, n, |i, j| sol.read(i + j * n, 0));
    let xt = x.transpose().to_owned();
    x = (&x + &xt) * faer::scale(0.5);
    if !x.norm_l2().is_finite() || residual(a, x.as_ref(), q) > 1e-8 {
        return Err(Error::singular(
            "A: the Lyapunov equation has no unique solution (λi(A) + λj(A) ≈ 0)",
        ));
    }
    Ok(x)
}
