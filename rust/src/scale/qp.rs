//! The small bound-constrained QP on the feasible subspace, solved exactly by a primal
//! active-set method (Nocedal & Wright, Algorithm 16.3) with a KKT certificate.
//!
//! ```text
//! min_y  yᵀ P_r y + 2 q_rᵀ y    subject to   lower − s ≤ N y ≤ upper − s
//! ```
//!
//! y has d entries (the dimension of the feasible subspace, small); there are n_t (or 2 n_t)
//! inequality rows c_jᵀ y ≤ e_j. The start is y = 0 (the current structure), which must
//! satisfy the bounds. Each step solves the equality-constrained problem on the null space
//! of the working rows (a d × d eigenproblem: zero-curvature directions are followed until a
//! bound blocks), adds the blocking row, or drops the row with the most negative multiplier.
//! Degenerate vertices (many bounds active at once, e.g. the uniform-scaling corner) are
//! handled by admitting only rows independent of the working set.
//! Tolerances: a step is zero when ‖p‖ ≤ 1e-13 (1 + ‖y‖); multipliers count as
//! non-negative above −1e-10 · (‖Q‖‖y‖ + ‖c‖) / ‖c_j‖.

use crate::error::{Error, Result};
use faer::prelude::*;
use faer::{Mat, MatRef, Side};

/// The QP's KKT certificate and counters.
#[derive(Clone, Debug, Default)]
pub struct QpInfo {
    /// Active-set iterations.
    pub iterations: usize,
    /// Bounds active at the solution.
    pub active: usize,
    /// ‖∇ + Cᵀμ‖ / (‖Q‖‖y‖ + ‖c‖) (stationarity).
    pub stationarity: f64,
    /// Largest violation of c_jᵀ y ≤ e_j over (1 + max|e|).
    pub primal_infeasibility: f64,
    /// max_j μ_j · slack_j (complementarity).
    pub complementarity: f64,
    /// Smallest multiplier (≥ 0 up to tolerance at an optimum).
    pub min_multiplier: f64,
    /// Indices of active bound rows: term t as lower (t) or upper (n_t + t).
    pub active_rows: Vec<usize>,
    /// Multipliers of the active rows (same order).
    pub multipliers: Vec<f64>,
}

fn mat_vec(a: MatRef<'_, f64>, x: &[f64]) -> Vec<f64> {
    (0..a.nrows())
        .map(|i| (0..a.ncols()).map(|j| a.read(i, j) * x[j]).sum())
        .collect()
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Orthonormal basis of {p : C_W p = 0} (rows `w` of C), by an eigendecomposition of C_WᵀC_W.
fn null_of_rows(c: &dyn Fn(usize, usize) -> f64, w: &[usize], d: usize) -> Mat<f64> {
    if w.is_empty() {
        return Mat::identity(d, d);
    }
    let g = Mat::from_fn(d, d, |a, b| {
        w.iter().map(|&j| c(j, a) * c(j, b)).sum::<f64>()
    });
    let evd = g.selfadjoint_eigendecomposition(Side::Lower);
    let s: Vec<f64> = (0..d).map(|i| evd.s().column_vector().read(i)).collect();
    let smax = s.iter().fold(0.0, |a: f64, &b| a.max(b));
    let keep: Vec<usize> = (0..d).filter(|&i| s[i] <= 1e-12 * smax).collect();
    Mat::from_fn(d, keep.len(), |i, j| evd.u().read(i, keep[j]))
}

/// Solve the bounded QP; returns y and the certificate.
pub fn solve_bounded(
    pr: MatRef<'_, f64>,
    qr: &[f64],
    basis: MatRef<'_, f64>,
    s: &[f64],
    lower: &[f64],
    upper: Option<&[f64]>,
    max_iter: usize,
) -> Result<(Vec<f64>, QpInfo)> {
    let d = pr.nrows();
    let nt = basis.nrows();
    let mut info = QpInfo::default();
    if d == 0 {
        return Ok((Vec::new(), info));
    }
    // Rows: j < nt: −N_j y ≤ s_j − lower_j ; j ≥ nt: N_j y ≤ upper_j − s_j.
    let nrow = if upper.is_some() { 2 * nt } else { nt };
    let crow = |j: usize, a: usize| -> f64 {
        if j < nt {
            -basis.read(j, a)
        } else {
            basis.read(j - nt, a)
        }
    };
    let e: Vec<f64> = (0..nrow)
        .map(|j| {
            if j < nt {
                s[j] - lower[j]
            } else {
                upper.map_or(0.0, |u| u[j - nt] - s[j - nt])
            }
        })
        .collect();
    let emax = e.iter().fold(0.0, |a: f64, &b| a.max(b.abs()));
    if let Some(j) = (0..nrow).find(|&j| e[j] < -1e-12 * (1.0 + emax)) {
        let (t, side) = if j < nt {
            (j, "lower")
        } else {
            (j - nt, "upper")
        };
        return Err(Error::input(format!(
            "lower, upper: the current value s[{t}] = {} violates its {side} bound; the scale path starts from the current structure",
            s[t]
        )));
    }
    let cnorm: Vec<f64> = (0..nrow)
        .map(|j| (0..d).map(|a| crow(j, a).powi(2)).sum::<f64>().sqrt())
        .collect();
    let q2 = Mat::from_fn(d, d, |i, j| 2.0 * pr.read(i, j));
    let c: Vec<f64> = qr.iter().map(|v| 2.0 * v).collect();
    let qn = q2.norm_l2();
    let mut y = vec![0.0; d];
    let mut work: Vec<usize> = Vec::new();
    let mut cy = vec![0.0; nrow];
    for it in 1..=max_iter {
        info.iterations = it;
        let qy = mat_vec(q2.as_ref(), &y);
        let grad: Vec<f64> = (0..d).map(|i| qy[i] + c[i]).collect();
        let scale = qn * norm(&y) + norm(&c);
        let z = null_of_rows(&crow, &work, d);
        let nz = z.ncols();
        let mut p = vec![0.0; d];
        let mut unbounded_dir = false;
        if nz > 0 {
            let zq = Mat::from_fn(nz, nz, |a, b| {
                let mut v = 0.0;
                for i in 0..d {
                    for j in 0..d {
                        v += z.read(i, a) * q2.read(i, j) * z.read(j, b);
                    }
                }
                v
            });
            let gz: Vec<f64> = (0..nz)
                .map(|a| (0..d).map(|i| z.read(i, a) * grad[i]).sum())
                .collect();
            let evd = zq.selfadjoint_eigendecomposition(Side::Lower);
            let th: Vec<f64> = (0..nz).map(|i| evd.s().column_vector().read(i)).collect();
            let thmax = th.iter().fold(0.0, |a: f64, &b| a.max(b)).max(qn * 1e-300);
            let mut pz = vec![0.0; nz];
            let mut flat = vec![0.0; nz];
            for k in 0..nz {
                let uk: Vec<f64> = (0..nz).map(|a| evd.u().read(a, k)).collect();
                let comp: f64 = (0..nz).map(|a| uk[a] * gz[a]).sum();
                if th[k] > 1e-12 * thmax {
                    for a in 0..nz {
                        pz[a] -= comp / th[k] * uk[a];
                    }
                } else if comp.abs() > 1e-12 * scale.max(f64::MIN_POSITIVE) {
                    for a in 0..nz {
                        flat[a] -= comp * uk[a];
                    }
                    unbounded_dir = true;
                }
            }
            let src = if unbounded_dir { &flat } else { &pz };
            for i in 0..d {
                p[i] = (0..nz).map(|a| z.read(i, a) * src[a]).sum();
            }
        }
        if !unbounded_dir && norm(&p) <= 1e-13 * (1.0 + norm(&y)) {
            // Multipliers: C_Wᵀ μ = −grad (least squares over the working rows).
            let mu = multipliers(&crow, &work, &grad, d);
            let tolmu: Vec<f64> = work
                .iter()
                .map(|&j| -1e-10 * scale / cnorm[j].max(f64::MIN_POSITIVE))
                .collect();
            let worst = (0..work.len())
                .filter(|&k| mu[k] < tolmu[k])
                .min_by(|&a, &b| (mu[a] * cnorm[work[a]]).total_cmp(&(mu[b] * cnorm[work[b]])));
            match worst {
                Some(k) => {
                    work.remove(k);
                    continue;
                }
                None => {
                    // Optimal: certificate.
                    let mut r = grad.clone();
                    for (k, &j) in work.iter().enumerate() {
                        for (a, ra) in r.iter_mut().enumerate() {
                            *ra += mu[k] * crow(j, a);
                        }
                    }
                    for j in 0..nrow {
                        cy[j] = (0..d).map(|a| crow(j, a) * y[a]).sum();
                    }
                    info.stationarity = norm(&r) / scale.max(f64::MIN_POSITIVE);
                    info.primal_infeasibility = (0..nrow)
                        .map(|j| (cy[j] - e[j]).max(0.0))
                        .fold(0.0, f64::max)
                        / (1.0 + emax);
                    info.complementarity = work
                        .iter()
                        .enumerate()
                        .map(|(k, &j)| (mu[k] * (e[j] - cy[j])).abs())
                        .fold(0.0, f64::max);
                    info.min_multiplier = mu.iter().copied().fold(f64::INFINITY, f64::min);
                    if work.is_empty() {
                        info.min_multiplier = 0.0;
                    }
                    info.active = work.len();
                    info.active_rows = work.clone();
                    info.multipliers = mu;
                    return Ok((y, info));
                }
            }
        }
        // Step length to the first blocking row.
        let mut alpha = if unbounded_dir { f64::INFINITY } else { 1.0 };
        let mut block = None;
        for j in 0..nrow {
            if work.contains(&j) {
                continue;
            }
            let cp: f64 = (0..d).map(|a| crow(j, a) * p[a]).sum();
            if cp <= 1e-14 * cnorm[j] * norm(&p) {
                continue;
            }
            // A row (numerically) in the span of the working rows cannot block: it keeps its
            // value along p. Only rows with ‖Zᵀc_j‖ > 1e-9 ‖c_j‖ enter the working set, which
            // therefore stays linearly independent (≤ d rows) at degenerate vertices.
            let zc = (0..z.ncols())
                .map(|a| {
                    (0..d)
                        .map(|i| z.read(i, a) * crow(j, i))
                        .sum::<f64>()
                        .powi(2)
                })
                .sum::<f64>()
                .sqrt();
            if zc > 1e-9 * cnorm[j] {
                let cyj: f64 = (0..d).map(|a| crow(j, a) * y[a]).sum();
                let aj = ((e[j] - cyj) / cp).max(0.0);
                if aj < alpha {
                    alpha = aj;
                    block = Some(j);
                }
            }
        }
        if !alpha.is_finite() {
            return Err(Error::numerical(
                "qp: unbounded direction of zero curvature (the reduced power matrix is singular and no bound blocks)",
            ));
        }
        for a in 0..d {
            y[a] += alpha * p[a];
        }
        if let Some(j) = block {
            work.push(j);
        }
    }
    Err(Error::convergence(format!(
        "qp: active set did not converge in {max_iter} iterations"
    )))
}

fn multipliers(c: &dyn Fn(usize, usize) -> f64, w: &[usize], grad: &[f64], d: usize) -> Vec<f64> {
    let k = w.len();
    if k == 0 {
        return Vec::new();
    }
    // Normal equations of C_Wᵀ μ = −grad (C_W has full row rank: rows are added only when
    // independent of the working set).
    let g = Mat::from_fn(k, k, |a, b| {
        (0..d).map(|i| c(w[a], i) * c(w[b], i)).sum::<f64>()
    });
    let rhs = Mat::from_fn(k, 1, |a, _| {
        -(0..d).map(|i| c(w[a], i) * grad[i]).sum::<f64>()
    });
    let sol = g.full_piv_lu().solve(rhs.as_ref());
    (0..k).map(|a| sol.read(a, 0)).collect()
}
