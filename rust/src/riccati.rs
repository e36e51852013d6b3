//! Continuous algebraic Riccati equation  AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0  (LQR), by
//! Newton–Kleinman iterations on [`crate::lyapunov::lyap`].
//!
//! Iteration (Kleinman 1968): given a stabilising gain K_k, solve the Lyapunov equation
//!   (A − B K_k)ᵀ P_k + P_k (A − B K_k) + Q + K_kᵀ R K_k = 0,   then K_{k+1} = R⁻¹ Bᵀ P_k.
//! Every iterate is stabilising and P_k decreases monotonically to the stabilising solution;
//! convergence is quadratic near it. The start K_0 = 0 is stabilising when A is stable
//! (damped structures); otherwise the caller must supply a stabilising K_0.

use crate::check;
use crate::error::{Error, Result};
use crate::lyapunov::lyap;
use faer::complex_native::c64;
use faer::prelude::SpSolver;
use faer::{Mat, MatRef, Side};

/// Result of [`care`].
#[derive(Debug, Clone)]
pub struct Care {
    /// Stabilising solution P (symmetric, ⪰ 0).
    pub p: Mat<f64>,
    /// Optimal gain K = R⁻¹ Bᵀ P (u = −K x).
    pub k: Mat<f64>,
    /// Newton steps taken.
    pub iterations: usize,
    /// Relative Riccati residual ‖AᵀP+PA−PBR⁻¹BᵀP+Q‖_F / (2‖A‖_F‖P‖_F + ‖PBR⁻¹BᵀP‖_F + ‖Q‖_F).
    pub residual: f64,
    /// Last relative step ‖P_k − P_{k−1}‖_F / ‖P_k‖_F.
    pub step: f64,
}

/// A relative step below this that no longer shrinks by 4× is rounding noise: stop.
pub const STAGNATION: f64 = 1e-9;

/// Largest real part of the eigenvalues of `a`.
pub fn spectral_abscissa(a: MatRef<'_, f64>) -> f64 {
    a.eigenvalues::<c64>()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Diagonal balancing (Parlett–Reinsch, powers of 2, no permutation): returns d such that
/// D⁻¹ A D, D = diag(d), has rows and columns of comparable 1-norms. Exact in floating point.
///
/// Structural state matrices A = [0 I; −M⁻¹K −M⁻¹D] have ‖A‖ ~ ω_max² while their spectrum
/// has modulus ≤ ω_max; balancing removes that gap, which keeps the Lyapunov solves' relative
/// tolerances meaningful.
pub fn balance(a: MatRef<'_, f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut m = a.to_owned();
    let mut d = vec![1.0; n];
    for _sweep in 0..200 {
        let mut changed = false;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let f = (0.5 * (r / c).log2()).round().exp2();
            if f != 1.0 && c * f + r / f < 0.95 * (c + r) {
                for j in 0..n {
                    m[(j, i)] *= f;
                    m[(i, j)] /= f;
                }
                d[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// Solve the Lyapunov equation A X + X Aᵀ + Q = 0 after diagonal balancing of A
/// (X = D X̃ D with D⁻¹AD X̃ + X̃ (D⁻¹AD)ᵀ + D⁻¹QD⁻¹ = 0).
pub fn lyap_balanced(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check::square("A", a)?;
    check::shape("Q", q, Some(a.nrows()), Some(a.nrows()))?;
    let d = balance(a);
    let n = a.nrows();
    let ab = Mat::from_fn(n, n, |i, j| a.read(i, j) * d[j] / d[i]);
    let qb = Mat::from_fn(n, n, |i, j| q.read(i, j) / (d[i] * d[j]));
    let xb = lyap(ab.as_ref(), qb.as_ref())?;
    Ok(Mat::from_fn(n, n, |i, j| xb[(i, j)] * d[i] * d[j]))
}

fn sym(m: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// Relative residual of the CARE (see [`Care::residual`]).
pub fn care_residual(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    p: MatRef<'_, f64>,
) -> Result<f64> {
    let ch = r
        .cholesky(Side::Lower)
        .map_err(|_| Error::input("R: must be symmetric positive definite"))?;
    let bt_p = b.transpose() * p;
    let quad = bt_p.transpose() * ch.solve(&bt_p);
    let res = a.transpose() * p + p * a - &quad + q;
    let den = 2.0 * a.norm_l2() * p.norm_l2() + quad.norm_l2() + q.norm_l2();
    Ok(if den == 0.0 { 0.0 } else { res.norm_l2() / den })
}

/// Solve the CARE by Newton–Kleinman on the unbalanced problem (see [`care`]).
///
/// `tol`: stop when the relative step ‖P_k − P_{k−1}‖_F / ‖P_k‖_F ≤ tol (1e-13 is a good
/// default: the iteration is quadratic, so the step after that is at rounding level).
/// Errors: shapes/finiteness/symmetry (`Input`); R not positive definite (`Input`); A unstable
/// with no `k0`, or `k0` not stabilising (`Input`); no convergence in `max_iter` steps
/// (`Convergence`).
fn care_plain(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    k0: Option<MatRef<'_, f64>>,
    tol: f64,
    max_iter: usize,
) -> Result<Care> {
    let n = check::square("A", a)?;
    check::finite("A", a)?;
    check::shape("B", b, Some(n), None)?;
    check::finite("B", b)?;
    let m = b.ncols();
    check::shape("Q", q, Some(n), Some(n))?;
    check::symmetric("Q", q)?;
    check::shape("R", r, Some(m), Some(m))?;
    check::symmetric("R", r)?;
    let ch = r
        .cholesky(Side::Lower)
        .map_err(|_| Error::input("R: must be symmetric positive definite"))?;
    let mut k = match k0 {
        Some(k0) => {
            check::shape("K0", k0, Some(m), Some(n))?;
            check::finite("K0", k0)?;
            let acl = a - b * k0;
            let s = spectral_abscissa(acl.as_ref());
            if s >= 0.0 {
                return Err(Error::input(format!(
                    "K0: A − B·K0 is not stable (max Re λ = {s:.3e}); Newton–Kleinman needs a stabilising start"
                )));
            }
            k0.to_owned()
        }
        None => {
            let s = spectral_abscissa(a);
            if s >= 0.0 {
                return Err(Error::input(format!(
                    "A: not stable (max Re λ = {s:.3e}), so the zero gain cannot start Newton–Kleinman; \
                     give a stabilising initial gain K0 (e.g. from pole placement)"
                )));
            }
            Mat::zeros(m, n)
        }
    };
    let mut p_old: Option<Mat<f64>> = None;
    let mut step = f64::INFINITY;
    let mut prev_step = f64::INFINITY;
    for it in 1..=max_iter {
        let acl = a - b * &k;
        let rhs = sym(&(q.to_owned() + k.transpose() * r * &k));
        let p = sym(&lyap(acl.transpose(), rhs.as_ref())?);
        let pn = p.norm_l2();
        if let Some(po) = &p_old {
            step = if pn == 0.0 {
                0.0
            } else {
                (&p - po).norm_l2() / pn
            };
        }
        k = ch.solve(&(b.transpose() * &p));
        // Quadratic convergence ends at rounding level: stop at `tol`, or when the step has
        // stopped shrinking below STAGNATION (the caller checks the Riccati residual).
        let done = step <= tol || (step <= STAGNATION && step > 0.25 * prev_step);
        prev_step = step;
        p_old = Some(p);
        if done {
            let p = p_old.take().unwrap_or_else(|| Mat::zeros(n, n));
            let residual = care_residual(a, b, q, r, p.as_ref())?;
            return Ok(Care {
                p,
                k,
                iterations: it,
                residual,
                step,
            });
        }
    }
    Err(Error::convergence(format!(
        "Newton–Kleinman: no convergence in {max_iter} iterations (last relative step {step:.2e} > {tol:.0e})"
    )))
}

/// Solve the CARE by Newton–Kleinman, after diagonal balancing of A ([`balance`]).
///
/// With x̃ = D⁻¹x: Ã = D⁻¹AD, B̃ = D⁻¹B, Q̃ = DQD, K̃0 = K0·D; then P = D⁻¹P̃D⁻¹, K = K̃D⁻¹.
/// `tol`: stop when the relative step ‖P̃_k − P̃_{k−1}‖_F / ‖P̃_k‖_F ≤ tol (1e-13 is a good
/// default: the iteration is quadratic, so the step after that is at rounding level), or
/// when a step below [`STAGNATION`] no longer shrinks by 4× (rounding floor of an
/// ill-conditioned problem; the Python layer then requires a residual ≤ 1e-9).
/// The residual reported is that of the original (unbalanced) equation.
/// Errors: shapes/finiteness/symmetry (`Input`); R not positive definite (`Input`); A unstable
/// with no `k0`, or `k0` not stabilising (`Input`); no convergence in `max_iter` steps
/// (`Convergence`).
pub fn care(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    k0: Option<MatRef<'_, f64>>,
    tol: f64,
    max_iter: usize,
) -> Result<Care> {
    let n = check::square("A", a)?;
    check::finite("A", a)?;
    check::shape("B", b, Some(n), None)?;
    check::shape("Q", q, Some(n), Some(n))?;
    let m = b.ncols();
    let d = balance(a);
    let ab = Mat::from_fn(n, n, |i, j| a.read(i, j) * d[j] / d[i]);
    let bb = Mat::from_fn(n, m, |i, j| b.read(i, j) / d[i]);
    let qb = Mat::from_fn(n, n, |i, j| q.read(i, j) * d[i] * d[j]);
    let k0b = match k0 {
        Some(k) => {
            check::shape("K0", k, Some(m), Some(n))?;
            Some(Mat::from_fn(m, n, |i, j| k.read(i, j) * d[j]))
        }
        None => None,
    };
    let s = care_plain(
        ab.as_ref(),
        bb.as_ref(),
        qb.as_ref(),
        r,
        k0b.as_ref().map(|k| k.as_ref()),
        tol,
        max_iter,
    )?;
    let p = Mat::from_fn(n, n, |i, j| s.p[(i, j)] / (d[i] * d[j]));
    let k = Mat::from_fn(m, n, |i, j| s.k[(i, j)] / d[j]);
    let residual = care_residual(a, b, q, r, p.as_ref())?;
    Ok(Care {
        p,
        k,
        residual,
        ..s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_care() {
        // a = −1, b = 1, q = 3, r = 1: p² + 2p − 3 = 0 → p = 1.
        let a = Mat::from_fn(1, 1, |_, _| -1.0);
        let b = Mat::from_fn(1, 1, |_, _| 1.0);
        let q = Mat::from_fn(1, 1, |_, _| 3.0);
        let r = Mat::from_fn(1, 1, |_, _| 1.0);
        let s = care(
            a.as_ref(),
            b.as_ref(),
            q.as_ref(),
            r.as_ref(),
            None,
            1e-13,
            50,
        )
        .unwrap();
        assert!((s.p[(0, 0)] - 1.0).abs() < 1e-12);
        assert!(s.residual < 1e-14);
    }

    #[test]
    fn unstable_needs_k0() {
        let a = Mat::from_fn(1, 1, |_, _| 1.0);
        let b = Mat::from_fn(1, 1, |_, _| 1.0);
        let q = Mat::from_fn(1, 1, |_, _| 1.0);
        let r = Mat::from_fn(1, 1, |_, _| 1.0);
        let e = care(
            a.as_ref(),
            b.as_ref(),
            q.as_ref(),
            r.as_ref(),
            None,
            1e-13,
            50,
        )
        .unwrap_err();
        assert!(e.msg.contains("K0"), "{}", e.msg);
        // With K0 = 3 (a − b k0 = −2): p² − 2p − 1 = 0 → p = 1 + √2.
        let k0 = Mat::from_fn(1, 1, |_, _| 3.0);
        let s = care(
            a.as_ref(),
            b.as_ref(),
            q.as_ref(),
            r.as_ref(),
            Some(k0.as_ref()),
            1e-13,
            50,
        )
        .unwrap();
        assert!((s.p[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-12);
    }
}
