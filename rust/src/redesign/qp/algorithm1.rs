//! Structure Redesign Algorithm 1 (paper Sec. IV): a Lagrange-multiplier iteration.
//!
//! 1) λ_i(0) = 1/s_i.  2) Solve the stationarity conditions (Eq. 44) with the closed-loop
//!    constraint for g (here: on the feasible subspace, H y + c = Aᵀλ, g = Z y).
//! 3) λ_i ← λ_i r_i^α with, for the lower bound s_i + g_i ≥ c_i (δ_i = s_i − c_i > 0),
//!    r_i = |g_i|/δ_i if |g_i| ≤ δ_i,  δ_i/g_i if g_i > δ_i,  −g_i/δ_i if g_i < −δ_i;
//!    stop when max_i |g_i(n+1) − g_i(n)| < ε. (Upper bounds, an extension, mirror the rule.)
//!
//! As printed the rule is undefined when a bound equals the current value (δ_i = 0: 0/0 and
//! x/0, e.g. the masses of Example 2), and with a fixed α it may oscillate (Example 1 with
//! α = 1). The default ("corrected") rule changes only that: for δ_i ≤ 0 it measures the
//! slack σ_i = g_i + δ_i against δ̃_i = 0.01·|s_i|, r_i = (δ̃_i − σ_i)/δ̃_i if σ_i ≤ 0 else
//! δ̃_i/(δ̃_i + σ_i) (same fixed point σ_i = 0, same direction of change), and each bound
//! has its own exponent α_i ≤ α, halved when log r_i changes sign and grown by 1.2 otherwise.
//! `Options::printed` selects the rule exactly as printed.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use super::{Options, Reduced, Solve};
use crate::error::Result;
use faer::Mat;

pub fn solve(red: &Reduced<'_>, o: &Options) -> Result<Solve> {
    let nv = red.s.len();
    let nf = red.z.ncols();
    let (a, _b, list) = red.rows()?;
    let (h, c) = red.hc();
    let m = list.len();
    let max_iter = if o.max_iter > 0 { o.max_iter } else { 20_000 };
    // pseudo-inverse of H (PSD; zero curvature directions have zero slope)
    let (ev, u) = crate::structure::sym_eigen(h.as_ref(), "Algorithm 1: reduced Hessian")?;
    let emax = (0..nf).map(|i| ev[i]).fold(0.0, f64::max);
    let hpinv = Mat::<f64>::from_fn(nf, nf, |i, j| {
        (0..nf)
            .filter(|&k| ev[k] > 1e-12 * emax)
            .map(|k| u[(i, k)] * u[(j, k)] / ev[k])
            .sum()
    });
    let smax = red.s.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let sref = if smax > 0.0 { smax } else { 1.0 };
    let mut lam: Vec<f64> = list
        .iter()
        .map(|bd| {
            let s = red.s[bd.var];
            if s > 0.0 { 1.0 / s } else { 1.0 / sref }
        })
        .collect();
    let dist: Vec<f64> = list
        .iter()
        .map(|bd| {
            if bd.upper {
                red.upper[bd.var] - red.s[bd.var]
            } else {
                red.s[bd.var] - red.lower[bd.var]
            }
        })
        .collect();
    let dtil: Vec<f64> = list
        .iter()
        .map(|bd| {
            0.01 * if red.s[bd.var].abs() > 0.0 {
                red.s[bd.var].abs()
            } else {
                sref
            }
        })
        .collect();
    let mut alpha = vec![o.alpha; m];
    let mut prev_log = vec![0.0; m];
    let tol = o.eps * sref;
    let mut g_old: Option<Vec<f64>> = None;
    let mut history = Vec::new();
    let mut g = vec![0.0; nv];
    let mut lam_used = lam.clone();
    let mut converged = false;
    let mut message = String::new();
    let mut iterations = 0;
    for it in 0..max_iter {
        iterations = it + 1;
        // y = H⁺(Aᵀλ − c)
        let rhs: Vec<f64> = (0..nf)
            .map(|k| (0..m).map(|i| a[(i, k)] * lam[i]).sum::<f64>() - c[k])
            .collect();
        let y: Vec<f64> = (0..nf)
            .map(|i| (0..nf).map(|j| hpinv[(i, j)] * rhs[j]).sum())
            .collect();
        g = red.g_of(&y);
        lam_used.clone_from(&lam);
        history.push(red.u_of(&g));
        if let Some(go) = &g_old {
            let dg = g
                .iter()
                .zip(go)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            if dg < tol {
                let viol = max_violation(red, &g);
                // KKT: stationarity holds by construction and λ ≥ 0; require feasibility
                // and complementarity max λ_i·slack_i ≤ 1e-10·U0 before calling it optimal.
                let comp = (0..m)
                    .map(|i| {
                        let bd = list[i];
                        let mv = if bd.upper { -g[bd.var] } else { g[bd.var] };
                        (lam[i] * (mv + dist[i])).abs()
                    })
                    .fold(0.0f64, f64::max);
                let comp_tol = 1e-10 * red.u0.abs().max(f64::MIN_POSITIVE);
                if viol <= 1e-8 && comp <= comp_tol {
                    converged = true;
                    message = format!(
                        "converged: max |Δg| = {dg:.2e} < {tol:.2e} after {iterations} iterations"
                    );
                    break;
                }
                // |Δg| is small but the point is not yet a KKT point: keep iterating.
                message = format!(
                    "not converged in {max_iter} iterations: |Δg| small but not at a KKT point (bound violation {viol:.2e}, complementarity {comp:.2e} > {comp_tol:.2e})"
                );
            }
        }
        g_old = Some(g.clone());
        // multiplier update
        let mut undefined: Option<usize> = None;
        for i in 0..m {
            let bd = list[i];
            let mv = if bd.upper { -g[bd.var] } else { g[bd.var] };
            let d = dist[i];
            let r = if o.printed || d > 0.0 {
                if mv.abs() <= d {
                    mv.abs() / d
                } else if mv > d {
                    d / mv
                } else {
                    -mv / d
                }
            } else {
                let sigma = mv + d;
                let dt = dtil[i];
                if sigma <= 0.0 {
                    (dt - sigma) / dt
                } else {
                    dt / (dt + sigma)
                }
            };
            if !r.is_finite() || r < 0.0 {
                undefined = Some(i);
                break;
            }
            if o.printed {
                lam[i] *= r.powf(o.alpha);
            } else {
                let lr = if r > 0.0 { r.ln() } else { f64::NEG_INFINITY };
                if lr.is_finite() {
                    if lr * prev_log[i] < 0.0 {
                        alpha[i] *= 0.5;
                    } else if lr * prev_log[i] > 0.0 {
                        alpha[i] = (alpha[i] * 1.2).min(o.alpha);
                    }
                    prev_log[i] = lr;
                    lam[i] *= (alpha[i] * lr).exp();
                } else {
                    lam[i] = 0.0;
                }
            }
        }
        if let Some(i) = undefined {
            message = format!(
                "stopped: the printed update rule is undefined for the bound {} (its bound equals its current value: 0/0 or x/0)",
                red.describe(&[list[i]])
            );
            break;
        }
    }
    if !converged && message.is_empty() {
        message = format!("not converged in {max_iter} iterations");
    }
    let mut ll = vec![0.0; nv];
    let mut lu = vec![0.0; nv];
    for (i, bd) in list.iter().enumerate() {
        if bd.upper {
            lu[bd.var] = lam_used[i];
        } else {
            ll[bd.var] = lam_used[i];
        }
    }
    Ok(Solve {
        g,
        lambda_lower: ll,
        lambda_upper: lu,
        lambda_c_lower: Vec::new(),
        lambda_c_upper: Vec::new(),
        iterations,
        converged,
        message,
        history,
    })
}

/// Largest relative bound violation of s + g.
fn max_violation(red: &Reduced<'_>, g: &[f64]) -> f64 {
    let mut v = 0.0f64;
    for j in 0..g.len() {
        let x = red.s[j] + g[j];
        if red.lower[j].is_finite() {
            v = v.max((red.lower[j] - x) / red.lower[j].abs().max(1.0));
        }
        if red.upper[j].is_finite() {
            v = v.max((x - red.upper[j]) / red.upper[j].abs().max(1.0));
        }
    }
    v
}
