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
    active_set_eq(h, c, a, b, 0, y0, max_iter)
}

/// [`active_set`] where the first `n_eq` rows are equalities a_iᵀy = b_i (linearly
/// independent, met by `y0`): they stay in the working set and their multipliers may have
/// either sign.
pub fn active_set_eq(
    h: MatRef<'_, f64>,
    c: &[f64],
    a: MatRef<'_, f64>,
    b: &[f64],
    n_eq: usize,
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
    let mut w: Vec<usize> = (0..n_eq).collect();
    let mut in_w = vec![false; m];
    for flag in in_w.iter_mut().take(n_eq) {
        *flag = true;
    }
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
        for c_i in n_eq..k {
            let v = lam[(c_i, 0)] * rn[w[c_i]];
            if v < -lam_tol && worst.is_none_or(|(_, wv)| v < wv) {
                worst = Some((c_i, v));
            }
        }
        match worst {
            None => {
                let mut lambda = vec![0.0; m];
                for c_i in 0..k {
                    lambda[w[c_i]] = if c_i < n_eq {
                        lam[(c_i, 0)]
                    } else {
                        lam[(c_i, 0)].max(0.0)
                    };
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
    phase1_from(a, b, 0, vec![0.0; n], m, max_iter)
}

/// Phase 1 with the first `n_eq` rows equalities (linearly independent): start from the
/// least-norm point meeting them, then as [`phase1`] with the equalities held. Conflicts
/// list the inequality rows with positive multipliers and the equalities that take part.
pub fn phase1_eq(
    a: MatRef<'_, f64>,
    b: &[f64],
    n_eq: usize,
    max_iter: usize,
) -> Result<std::result::Result<Vec<f64>, Vec<usize>>> {
    let (m, n) = (a.nrows(), a.ncols());
    if n_eq == 0 {
        return phase1(a, b, max_iter);
    }
    let w: Vec<usize> = (0..n_eq).collect();
    let fac = factor_working(a, &w, n);
    let mut t = Mat::<f64>::from_fn(n_eq, 1, |i, _| b[i]);
    {
        use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
        solve_lower_triangular_in_place(fac.r.as_ref().transpose(), t.as_mut(), Par::Seq);
    }
    let y0: Vec<f64> = (0..n)
        .map(|i| (0..n_eq).map(|j| fac.q1[(i, j)] * t[(j, 0)]).sum())
        .collect();
    phase1_from(a, b, n_eq, y0, m, max_iter)
}

/// Phase 1 from a point `y0` that meets the first `n_eq` rows (equalities).
fn phase1_from(
    a: MatRef<'_, f64>,
    b: &[f64],
    n_eq: usize,
    y0: Vec<f64>,
    m: usize,
    max_iter: usize,
) -> Result<std::result::Result<Vec<f64>, Vec<usize>>> {
    let n = a.ncols();
    if n_eq > 0 {
        let mut bad = false;
        let bscale = (0..m).map(|i| b[i].abs()).fold(1.0, f64::max);
        for i in 0..n_eq {
            let ay: f64 = (0..n).map(|j| a[(i, j)] * y0[j]).sum();
            bad |= !((ay - b[i]).abs() <= 1e-10 * bscale);
        }
        if bad {
            return Ok(Err((0..n_eq).collect()));
        }
        return phase1_general(a, b, n_eq, y0, max_iter);
    }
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

/// Phase 1 with equalities (module docs): min ½t² s.t. the equalities, a_iᵀy + ‖a_i‖ t ≥ b_i,
/// t ≥ 0, from a point `y0` that meets the equalities.
fn phase1_general(
    a: MatRef<'_, f64>,
    b: &[f64],
    n_eq: usize,
    y0: Vec<f64>,
    max_iter: usize,
) -> Result<std::result::Result<Vec<f64>, Vec<usize>>> {
    let (m, n) = (a.nrows(), a.ncols());
    let rn: Vec<f64> = (0..m).map(|i| a.row(i).norm_l2()).collect();
    let slack = |i: usize| -> f64 {
        let ay: f64 = (0..n).map(|j| a[(i, j)] * y0[j]).sum();
        (b[i] - ay) / rn[i]
    };
    let t0 = (n_eq..m).map(slack).fold(0.0, f64::max);
    let bscale = (0..m).map(|i| (b[i] / rn[i]).abs()).fold(1.0, f64::max);
    if t0 <= 1e-14 * bscale {
        return Ok(Ok(y0));
    }
    let mut aa = Mat::<f64>::zeros(m + 1, n + 1);
    for i in 0..m {
        for j in 0..n {
            aa[(i, j)] = a[(i, j)];
        }
        if i >= n_eq {
            aa[(i, n)] = rn[i];
        }
    }
    aa[(m, n)] = 1.0;
    let mut bb = b.to_vec();
    bb.push(0.0);
    let mut hh = Mat::<f64>::zeros(n + 1, n + 1);
    hh[(n, n)] = 1.0;
    let c = vec![0.0; n + 1];
    let mut y = y0;
    y.push(t0);
    let sol = active_set_eq(hh.as_ref(), &c, aa.as_ref(), &bb, n_eq, y, max_iter)?;
    let t = sol.y[n];
    if t <= 1e-9 * bscale {
        return Ok(Ok(sol.y[..n].to_vec()));
    }
    let mut conflict: Vec<usize> = sol
        .active
        .iter()
        .cloned()
        .filter(|&i| {
            i < m
                && (if i < n_eq {
                    sol.lambda[i] != 0.0
                } else {
                    sol.lambda[i] > 0.0
                })
        })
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

/// One row of the exact QP: a bound of a variable or a side of a constraint row.
#[derive(Debug, Clone, Copy)]
enum Row {
    Bound(usize),
    /// Constraint i, its lower side (an equality when it is one), or its upper side.
    Lower(usize),
    Upper(usize),
}

/// The exact optimum (module docs), with the design constraints `cons` (scaled rows).
pub fn solve(
    red: &super::Reduced<'_>,
    o: &super::Options,
    cons: &super::constraints::Scaled,
) -> Result<super::Solve> {
    let nv = red.s.len();
    let nf = red.z.ncols();
    let (ab, bb, list) = red.rows()?;
    let (h, c) = red.hc();
    if cons.is_empty() {
        // bounds only (the rows and the start exactly as without constraints)
        let m = list.len();
        let max_iter = if o.max_iter > 0 {
            o.max_iter
        } else {
            50 * (m + nf + 10)
        };
        let y0 = red.feasible_start(ab.as_ref(), &bb, &list)?;
        let sol = active_set(h.as_ref(), &c, ab.as_ref(), &bb, y0, max_iter)?;
        return finish(red, &sol, &list, 0, nv, nf, cons.len());
    }
    // constraint rows over y: âᵀ Z
    let nc = cons.len();
    let az: Vec<Vec<f64>> = (0..nc)
        .map(|i| {
            (0..nf)
                .map(|k| (0..nv).map(|j| cons.a[(i, j)] * red.z[(j, k)]).sum())
                .collect()
        })
        .collect();
    let mut rows: Vec<(Vec<f64>, f64, Row)> = Vec::new();
    let mut unreachable: Vec<String> = Vec::new();
    let mut eq_rows: Vec<(Vec<f64>, f64, Row)> = Vec::new();
    for i in 0..nc {
        let rn = norm(&az[i]);
        let (lo, hi) = (cons.lower[i], cons.upper[i]);
        if rn <= super::super::ZERO_ROW_TOL {
            // no change that keeps the closed loop moves this row: it stays 0
            if lo > 1e-12 || hi < -1e-12 {
                unreachable.push(format!(
                    "{} (must lie in [{}, {}] but no change that keeps the closed loop moves it from 0)",
                    cons.names[i],
                    lo * cons.rho[i],
                    hi * cons.rho[i]
                ));
            }
            continue;
        }
        if cons.is_equality(i) {
            eq_rows.push((az[i].clone(), lo, Row::Lower(i)));
            continue;
        }
        if lo.is_finite() {
            rows.push((az[i].clone(), lo, Row::Lower(i)));
        }
        if hi.is_finite() {
            rows.push((az[i].iter().map(|x| -x).collect(), -hi, Row::Upper(i)));
        }
    }
    if !unreachable.is_empty() {
        return Err(Error::infeasible(format!(
            "constraints: {}",
            unreachable.join("; ")
        )));
    }
    // equalities: keep a linearly independent set (a dependent one must agree with them)
    let eq = independent(eq_rows, cons)?;
    let n_eq = eq.len();
    let mut all: Vec<(Vec<f64>, f64, Row)> = eq;
    for i in 0..list.len() {
        all.push(((0..nf).map(|k| ab[(i, k)]).collect(), bb[i], Row::Bound(i)));
    }
    all.extend(rows);
    let m = all.len();
    let a = Mat::<f64>::from_fn(m, nf, |i, k| all[i].0[k]);
    let b: Vec<f64> = all.iter().map(|r| r.1).collect();
    let kinds: Vec<Row> = all.iter().map(|r| r.2).collect();
    let max_iter = if o.max_iter > 0 {
        o.max_iter
    } else {
        50 * (m + nf + 10)
    };
    let y0 = match phase1_eq(a.as_ref(), &b, n_eq, max_iter)? {
        Ok(y) => y,
        Err(conf) => {
            let mut what: Vec<String> = Vec::new();
            let bounds: Vec<super::Bound> = conf
                .iter()
                .filter_map(|&i| match kinds[i] {
                    Row::Bound(k) => Some(list[k]),
                    _ => None,
                })
                .collect();
            if !bounds.is_empty() {
                what.push(red.describe(&bounds));
            }
            for &i in &conf {
                match kinds[i] {
                    Row::Lower(k) if cons.is_equality(k) => what.push(format!(
                        "{} = {}",
                        cons.names[k],
                        cons.lower[k] * cons.rho[k]
                    )),
                    Row::Lower(k) => what.push(format!(
                        "{} >= {}",
                        cons.names[k],
                        cons.lower[k] * cons.rho[k]
                    )),
                    Row::Upper(k) => what.push(format!(
                        "{} <= {}",
                        cons.names[k],
                        cons.upper[k] * cons.rho[k]
                    )),
                    Row::Bound(_) => {}
                }
            }
            return Err(Error::infeasible(format!(
                "constraints: no change that keeps the closed loop meets the bounds and constraints; these conflict: {}",
                what.join(", ")
            )));
        }
    };
    let sol = active_set_eq(h.as_ref(), &c, a.as_ref(), &b, n_eq, y0, max_iter)?;
    // multipliers: back to the bound list and the constraint sides
    let mut lam_b = vec![0.0; list.len()];
    let mut cl = vec![0.0; nc];
    let mut cu = vec![0.0; nc];
    for (i, kind) in kinds.iter().enumerate() {
        let l = sol.lambda[i];
        match *kind {
            Row::Bound(k) => lam_b[k] = l,
            Row::Lower(k) if cons.is_equality(k) => {
                if l >= 0.0 {
                    cl[k] = l;
                } else {
                    cu[k] = -l;
                }
            }
            Row::Lower(k) => cl[k] = l,
            Row::Upper(k) => cu[k] = l,
        }
    }
    let bsol = QpSolution {
        y: sol.y.clone(),
        lambda: lam_b,
        active: sol.active.clone(),
        iterations: sol.iterations,
    };
    let mut out = finish(red, &bsol, &list, n_eq, nv, nf, nc)?;
    out.lambda_c_lower = cl;
    out.lambda_c_upper = cu;
    Ok(out)
}

/// The answer in the scaled variables with the bound multipliers by variable.
#[allow(clippy::too_many_arguments)]
fn finish(
    red: &super::Reduced<'_>,
    sol: &QpSolution,
    list: &[super::Bound],
    n_eq: usize,
    nv: usize,
    nf: usize,
    nc: usize,
) -> Result<super::Solve> {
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
    let active = sol.active.len() - n_eq;
    let message = if nc == 0 {
        format!(
            "optimal: active-set QP on the {nf}-dimensional feasible subspace, {active} active bounds"
        )
    } else {
        format!(
            "optimal: active-set QP on the {nf}-dimensional feasible subspace, {active} active bounds and constraint sides, {n_eq} equalities"
        )
    };
    Ok(super::Solve {
        g,
        lambda_lower: ll,
        lambda_upper: lu,
        lambda_c_lower: vec![0.0; nc],
        lambda_c_upper: vec![0.0; nc],
        iterations: sol.iterations,
        converged: true,
        message,
        history: vec![u],
    })
}

/// A linearly independent subset of the equality rows (modified Gram–Schmidt, relative
/// tolerance 1e-10); a dependent row must agree with the kept ones, else InfeasibleError.
fn independent(
    rows: Vec<(Vec<f64>, f64, Row)>,
    cons: &super::constraints::Scaled,
) -> Result<Vec<(Vec<f64>, f64, Row)>> {
    let mut kept: Vec<(Vec<f64>, f64, Row)> = Vec::new();
    let mut basis: Vec<(Vec<f64>, f64)> = Vec::new(); // orthonormal rows and their rhs
    for (r, b, kind) in rows {
        let mut v = r.clone();
        let mut rhs = b;
        for (q, qb) in &basis {
            let d = dot(q, &v);
            for (x, y) in v.iter_mut().zip(q) {
                *x -= d * y;
            }
            rhs -= d * qb;
        }
        let nv = norm(&v);
        if nv > 1e-10 * norm(&r) {
            let inv = 1.0 / nv;
            basis.push((v.iter().map(|x| x * inv).collect(), rhs * inv));
            kept.push((r, b, kind));
        } else if rhs.abs() > 1e-9 * (1.0 + b.abs()) {
            let name = match kind {
                Row::Lower(k) | Row::Upper(k) => cons.names[k].clone(),
                Row::Bound(_) => String::new(),
            };
            return Err(Error::infeasible(format!(
                "constraints: {name} contradicts the other equalities on the changes that keep the closed loop"
            )));
        }
    }
    Ok(kept)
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
    fn equality_rows_stay_in_the_working_set() {
        // min ½‖y − (2, −3)‖² s.t. y0 + y1 = 0, y0 ≤ 1 → y = (1, −1); multipliers: the
        // equality 2 (either sign allowed), the bound 3
        let h = Mat::<f64>::identity(2, 2);
        let c = vec![-2.0, 3.0];
        let a = Mat::<f64>::from_fn(2, 2, |i, j| [[1.0, 1.0], [-1.0, 0.0]][i][j]);
        let b = vec![0.0, -1.0];
        let y0 = phase1_eq(a.as_ref(), &b, 1, 100).unwrap().unwrap();
        assert!((y0[0] + y0[1]).abs() < 1e-14 && y0[0] <= 1.0 + 1e-14);
        let s = active_set_eq(h.as_ref(), &c, a.as_ref(), &b, 1, y0, 100).unwrap();
        assert!((s.y[0] - 1.0).abs() < 1e-14 && (s.y[1] + 1.0).abs() < 1e-14);
        assert!((s.lambda[0] - 2.0).abs() < 1e-13 && (s.lambda[1] - 3.0).abs() < 1e-13);
        // an equality whose multiplier is negative stays active
        let c2 = vec![-2.0, -2.0]; // pulls y to (2, 2): the equality pulls back (λ = −2)
        let y0 = phase1_eq(a.as_ref(), &b, 1, 100).unwrap().unwrap();
        let s = active_set_eq(h.as_ref(), &c2, a.as_ref(), &b, 1, y0, 100).unwrap();
        assert!(s.y[0].abs() < 1e-14 && s.y[1].abs() < 1e-14);
        assert!((s.lambda[0] + 2.0).abs() < 1e-13 && s.lambda[1] == 0.0);
    }

    #[test]
    fn phase1_with_equalities_finds_conflicts() {
        // y0 + y1 = 4 with y0 ≤ 1, y1 ≤ 1: conflict naming all three rows
        let a = Mat::<f64>::from_fn(3, 2, |i, j| [[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]][i][j]);
        let r = phase1_eq(a.as_ref(), &[4.0, -1.0, -1.0], 1, 100).unwrap();
        assert_eq!(r.unwrap_err(), vec![0, 1, 2]);
        // with room: y0 + y1 = 1.5 is met inside the box
        let y = phase1_eq(a.as_ref(), &[1.5, -1.0, -1.0], 1, 100)
            .unwrap()
            .unwrap();
        assert!((y[0] + y[1] - 1.5).abs() < 1e-12 && y[0] <= 1.0 + 1e-12 && y[1] <= 1.0 + 1e-12);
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
