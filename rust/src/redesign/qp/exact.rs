//! The exact optimum: a primal
//! active-set method for the bound-constrained convex QP on it (with a KKT certificate).
//!
//! The QP lives on the feasible subspace (basis Z from [`crate::redesign::subspace`], in the scaled
//! variables of [`crate::redesign::units`]: every quantity here is dimensionless), g = Z y.
//!
//! QP. minimize f(y) = ½ yᵀ H y + cᵀ y, H = Zᵀ P Z, c = Zᵀ q (so U = U0 + 2 f),
//! subject to a_iᵀ y ≥ b_i (a_i = ±Z_j, the rows of the bounds lower_j ≤ s_j + g_j ≤ upper_j).
//! Primal active-set method (Nocedal & Wright, Alg. 16.3) that accepts a singular H:
//! along directions of zero curvature it moves to the nearest blocking bound. A phase 1
//! (minimize ½t² s.t. a_iᵀy + ‖a_i‖ t ≥ b_i, t ≥ 0) finds a feasible start when y = 0
//! is not one; if t stays positive the bounds conflict and the active rows name them.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use crate::error::{Error, Result};
use faer::linalg::triangular_solve::solve_upper_triangular_in_place;
use faer::{Mat, MatRef, Par};

/// Outcome of the active-set QP.
#[derive(Debug, Clone)]
pub struct QpSolution {
    pub y: Vec<f64>,
    /// One multiplier per constraint row (≥ 0; zero off the working set).
    pub lambda: Vec<f64>,
    /// Working set at the optimum.
    pub active: Vec<usize>,
    pub iterations: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn matvec(h: MatRef<'_, f64>, y: &[f64]) -> Vec<f64> {
    (0..h.nrows())
        .map(|i| (0..h.ncols()).map(|j| h[(i, j)] * y[j]).sum())
        .collect()
}

/// Null basis of the working-set rows and the thin QR of A_Wᵀ for the multipliers.
struct WorkingFactor {
    nb: Mat<f64>,
    q1: Mat<f64>,
    r: Mat<f64>,
}

fn factor_working(a: MatRef<'_, f64>, w: &[usize], n: usize) -> WorkingFactor {
    let k = w.len();
    if k == 0 {
        return WorkingFactor {
            nb: Mat::<f64>::identity(n, n),
            q1: Mat::<f64>::zeros(n, 0),
            r: Mat::<f64>::zeros(0, 0),
        };
    }
    let awt = Mat::<f64>::from_fn(n, k, |i, c| a[(w[c], i)]);
    let qr = awt.qr();
    let q = qr.compute_Q();
    let r = qr.thin_R().to_owned();
    let nb = q.as_ref().submatrix(0, k, n, n - k).to_owned();
    let q1 = q.as_ref().submatrix(0, 0, n, k).to_owned();
    WorkingFactor { nb, q1, r }
}

/// Primal active-set method from a feasible `y` (module docs). `a`: m × n rows a_iᵀ, `b`: m.
pub fn active_set(
    h: MatRef<'_, f64>,
    c: &[f64],
    a: MatRef<'_, f64>,
    b: &[f64],
    y0: Vec<f64>,
    max_iter: usize,
) -> Result<QpSolution> {
    let n = h.nrows();
    let m = a.nrows();
    let mut y = y0;
    let rn: Vec<f64> = (0..m).map(|i| a.row(i).norm_l2()).collect();
    let hscale = h.norm_l2().max(f64::MIN_POSITIVE);
    let cscale = norm(c);
    let curv_tol = 1e-12 * hscale;
    let mut w: Vec<usize> = Vec::new();
    let mut in_w = vec![false; m];
    let mut at_min = false;
    for it in 0..max_iter {
        let hy = matvec(h, &y);
        let grad: Vec<f64> = hy.iter().zip(c).map(|(x, y)| x + y).collect();
        let gscale = norm(&hy) + cscale + f64::MIN_POSITIVE;
        let fac = factor_working(a, &w, n);
        if !at_min {
            let nb = fac.nb.as_ref();
            let nf = nb.ncols();
            let mut p = vec![0.0; n];
            let mut full = true;
            if nf > 0 {
                let hr = nb.transpose() * h * nb;
                let gr: Vec<f64> = (0..nf)
                    .map(|j| (0..n).map(|i| nb[(i, j)] * grad[i]).sum())
                    .collect();
                let (s, u) = crate::structure::sym_eigen(hr.as_ref(), "exact QP: reduced Hessian")?;
                // coefficients in the eigenbasis
                let mut coef = vec![0.0; nf];
                let mut zero_part = vec![0.0; nf];
                let mut zero_norm2 = 0.0;
                for k in 0..nf {
                    let gk: f64 = (0..nf).map(|j| u[(j, k)] * gr[j]).sum();
                    if s[k] > curv_tol {
                        coef[k] = -gk / s[k];
                    } else {
                        zero_part[k] = -gk;
                        zero_norm2 += gk * gk;
                    }
                }
                if zero_norm2.sqrt() > 1e-10 * gscale {
                    full = false;
                    coef = zero_part;
                }
                // p = nb · u · coef
                let uc: Vec<f64> = (0..nf)
                    .map(|j| (0..nf).map(|k| u[(j, k)] * coef[k]).sum())
                    .collect();
                for (i, pi) in p.iter_mut().enumerate() {
                    *pi = (0..nf).map(|j| nb[(i, j)] * uc[j]).sum();
                }
            }
            let pn = norm(&p);
            let ynorm = norm(&y);
            if !(full && pn <= 1e-14 * (1.0 + ynorm)) {
                // ratio test
                let mut alpha = if full { 1.0 } else { f64::INFINITY };
                let mut block: Option<usize> = None;
                for i in 0..m {
                    if in_w[i] {
                        continue;
                    }
                    let ai = a.row(i);
                    let ap: f64 = (0..n).map(|j| ai[j] * p[j]).sum();
                    if ap < -1e-14 * rn[i] * pn {
                        let ay: f64 = (0..n).map(|j| ai[j] * y[j]).sum();
                        let step = (ay - b[i]).max(0.0) / (-ap);
                        if step < alpha {
                            alpha = step;
                            block = Some(i);
                        }
                    }
                }
                if !alpha.is_finite() {
                    return Err(Error::numerical(
                        "exact QP: the power is unbounded below along a feasible direction (P is not positive semidefinite?)",
                    ));
                }
                for j in 0..n {
                    y[j] += alpha * p[j];
                }
                match block {
                    Some(i) => {
                        w.push(i);
                        in_w[i] = true;
                        at_min = false;
                    }
                    None => at_min = full,
                }
                continue;
            }
        }
        // at the minimum on the working set: multipliers A_Wᵀ λ = grad
        let k = w.len();
        let mut lam =
            Mat::<f64>::from_fn(k, 1, |i, _| (0..n).map(|j| fac.q1[(j, i)] * grad[j]).sum());
        if k > 0 {
            solve_upper_triangular_in_place(fac.r.as_ref(), lam.as_mut(), Par::Seq);
        }
        let lam_tol = 1e-10 * gscale;
        let mut worst: Option<(usize, f64)> = None;
        for c_i in 0..k {
            let v = lam[(c_i, 0)] * rn[w[c_i]];
            if v < -lam_tol && worst.is_none_or(|(_, wv)| v < wv) {
                worst = Some((c_i, v));
            }
        }
        match worst {
            None => {
                let mut lambda = vec![0.0; m];
                for c_i in 0..k {
                    lambda[w[c_i]] = lam[(c_i, 0)].max(0.0);
                }
                return Ok(QpSolution {
                    y,
                    lambda,
                    active: w,
                    iterations: it + 1,
                });
            }
            Some((c_i, _)) => {
                let i = w.remove(c_i);
                in_w[i] = false;
                at_min = false;
            }
        }
    }
    Err(Error::convergence(format!(
        "exact QP: the active-set method did not finish in {max_iter} iterations (degenerate bounds?)"
    )))
}

/// Phase 1: a point with a_iᵀy ≥ b_i, or the indices of conflicting rows.
pub fn phase1(
    a: MatRef<'_, f64>,
    b: &[f64],
    max_iter: usize,
) -> Result<std::result::Result<Vec<f64>, Vec<usize>>> {
    let (m, n) = (a.nrows(), a.ncols());
    let rn: Vec<f64> = (0..m).map(|i| a.row(i).norm_l2()).collect();
    let t0 = (0..m).map(|i| b[i] / rn[i]).fold(0.0, f64::max);
    let bscale = (0..m).map(|i| (b[i] / rn[i]).abs()).fold(1.0, f64::max);
    if t0 <= 1e-14 * bscale {
        return Ok(Ok(vec![0.0; n]));
    }
    let mut aa = Mat::<f64>::zeros(m + 1, n + 1);
    for i in 0..m {
        for j in 0..n {
            aa[(i, j)] = a[(i, j)];
        }
        aa[(i, n)] = rn[i];
    }
    aa[(m, n)] = 1.0;
    let mut bb = b.to_vec();
    bb.push(0.0);
    let mut hh = Mat::<f64>::zeros(n + 1, n + 1);
    hh[(n, n)] = 1.0;
    let c = vec![0.0; n + 1];
    let mut y0 = vec![0.0; n + 1];
    y0[n] = t0;
    let sol = active_set(hh.as_ref(), &c, aa.as_ref(), &bb, y0, max_iter)?;
    let t = sol.y[n];
    if t <= 1e-9 * bscale {
        // Feasible up to rounding: pull the point inside by the tiny residual.
        return Ok(Ok(sol.y[..n].to_vec()));
    }
    let mut conflict: Vec<usize> = sol
        .active
        .iter()
        .cloned()
        .filter(|&i| i < m && sol.lambda[i] > 0.0)
        .collect();
    conflict.sort_unstable();
    Ok(Err(conflict))
}

/// Equality-constrained QP on a working set: min ½yᵀHy + cᵀy s.t. a_iᵀy = b_i (i ∈ w).
/// Returns y and the multipliers of the rows in `w` (A_Wᵀλ = Hy + c).
pub fn eqp(
    h: MatRef<'_, f64>,
    c: &[f64],
    a: MatRef<'_, f64>,
    b: &[f64],
    w: &[usize],
) -> Result<(Vec<f64>, Vec<f64>)> {
    use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
    let n = h.nrows();
    let k = w.len();
    if k > n {
        return Err(Error::numerical(
            "more active bounds than free directions (dependent active set)",
        ));
    }
    let fac = factor_working(a, w, n);
    let mut yp = vec![0.0; n];
    if k > 0 {
        let rmin = (0..k)
            .map(|i| fac.r[(i, i)].abs())
            .fold(f64::INFINITY, f64::min);
        let rmax = (0..k).map(|i| fac.r[(i, i)].abs()).fold(0.0, f64::max);
        if !(rmin > 1e-12 * rmax) {
            return Err(Error::numerical("the active bounds are linearly dependent"));
        }
        let mut t = Mat::<f64>::from_fn(k, 1, |i, _| b[w[i]]);
        solve_lower_triangular_in_place(fac.r.as_ref().transpose(), t.as_mut(), Par::Seq);
        for (i, yi) in yp.iter_mut().enumerate() {
            *yi = (0..k).map(|j| fac.q1[(i, j)] * t[(j, 0)]).sum();
        }
    }
    let nb = fac.nb.as_ref();
    let nf = nb.ncols();
    let mut y = yp.clone();
    if nf > 0 {
        let grad0: Vec<f64> = matvec(h, &yp).iter().zip(c).map(|(x, y)| x + y).collect();
        let hr = nb.transpose() * h * nb;
        let gr: Vec<f64> = (0..nf)
            .map(|j| (0..n).map(|i| nb[(i, j)] * grad0[i]).sum())
            .collect();
        let (s, u) = crate::structure::sym_eigen(hr.as_ref(), "exact QP: reduced Hessian")?;
        let smax = (0..nf).map(|i| s[i]).fold(0.0, f64::max);
        let mut uc = vec![0.0; nf];
        for kk in 0..nf {
            let sk = s[kk];
            if sk > 1e-12 * smax.max(f64::MIN_POSITIVE) {
                let gk: f64 = (0..nf).map(|j| u[(j, kk)] * gr[j]).sum();
                for (j, ucj) in uc.iter_mut().enumerate() {
                    *ucj -= u[(j, kk)] * gk / sk;
                }
            }
        }
        for (i, yi) in y.iter_mut().enumerate() {
            *yi += (0..nf).map(|j| nb[(i, j)] * uc[j]).sum::<f64>();
        }
    }
    let grad: Vec<f64> = matvec(h, &y).iter().zip(c).map(|(x, y)| x + y).collect();
    let mut lam = Mat::<f64>::from_fn(k, 1, |i, _| (0..n).map(|j| fac.q1[(j, i)] * grad[j]).sum());
    if k > 0 {
        solve_upper_triangular_in_place(fac.r.as_ref(), lam.as_mut(), Par::Seq);
    }
    Ok((y, (0..k).map(|i| lam[(i, 0)]).collect()))
}

/// The exact optimum (module docs).
pub fn solve(red: &super::Reduced<'_>, o: &super::Options) -> Result<super::Solve> {
    let nv = red.s.len();
    let nf = red.z.ncols();
    let (a, b, list) = red.rows()?;
    let (h, c) = red.hc();
    let m = list.len();
    let max_iter = if o.max_iter > 0 {
        o.max_iter
    } else {
        50 * (m + nf + 10)
    };
    let y0 = red.feasible_start(a.as_ref(), &b, &list)?;
    let sol = active_set(h.as_ref(), &c, a.as_ref(), &b, y0, max_iter)?;
    let g = red.g_of(&sol.y);
    let mut ll = vec![0.0; nv];
    let mut lu = vec![0.0; nv];
    for (i, bd) in list.iter().enumerate() {
        if bd.upper {
            lu[bd.var] = sol.lambda[i];
        } else {
            ll[bd.var] = sol.lambda[i];
        }
    }
    let u = red.u_of(&g);
    Ok(super::Solve {
        g,
        lambda_lower: ll,
        lambda_upper: lu,
        iterations: sol.iterations,
        converged: true,
        message: format!(
            "optimal: active-set QP on the {nf}-dimensional feasible subspace, {} active bounds",
            sol.active.len()
        ),
        history: vec![u],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_qp_against_closed_form() {
        // min ½‖y − (2, −3)‖² s.t. −1 ≤ y ≤ 1 → y = (1, −1), λ = (1, 2)
        let h = Mat::<f64>::identity(2, 2);
        let c = vec![-2.0, 3.0];
        let a = Mat::<f64>::from_fn(4, 2, |i, j| match (i, j) {
            (0, 0) | (1, 1) => 1.0,
            (2, 0) | (3, 1) => -1.0,
            _ => 0.0,
        });
        let b = vec![-1.0, -1.0, -1.0, -1.0];
        let s = active_set(h.as_ref(), &c, a.as_ref(), &b, vec![0.0, 0.0], 100).unwrap();
        assert!((s.y[0] - 1.0).abs() < 1e-14 && (s.y[1] + 1.0).abs() < 1e-14);
        assert!((s.lambda[2] - 1.0).abs() < 1e-14 && (s.lambda[1] - 2.0).abs() < 1e-14);
    }

    #[test]
    fn singular_hessian() {
        // min ½ y0² − y1... bounded by y1 ≤ 2: H singular along y1 with slope → moves to bound
        let mut h = Mat::<f64>::zeros(2, 2);
        h[(0, 0)] = 1.0;
        let c = vec![-1.0, -1.0];
        let a = Mat::<f64>::from_fn(1, 2, |_, j| if j == 1 { -1.0 } else { 0.0 });
        let s = active_set(h.as_ref(), &c, a.as_ref(), &[-2.0], vec![0.0, 0.0], 100).unwrap();
        assert!((s.y[0] - 1.0).abs() < 1e-14 && (s.y[1] - 2.0).abs() < 1e-14);
    }

    #[test]
    fn phase1_conflict() {
        // y ≥ 1 and y ≤ 0 conflict; y ≥ −5 does not
        let a = Mat::<f64>::from_fn(3, 1, |i, _| [1.0, -1.0, 1.0][i]);
        let r = phase1(a.as_ref(), &[1.0, 0.0, -5.0], 100).unwrap();
        assert_eq!(r.unwrap_err(), vec![0, 1]);
        let r = phase1(a.as_ref(), &[1.0, -3.0, -5.0], 100)
            .unwrap()
            .unwrap();
        assert!(r[0] >= 1.0 - 1e-12 && r[0] <= 3.0 + 1e-12);
    }
}
