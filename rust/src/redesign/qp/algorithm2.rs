//! Structure Redesign Algorithm 2 (paper Sec. IV, Eqs. 47–50): penalty + active set.
//!
//! For a penalty ρ, minimise U + ρ Σ_i z_i (g_i + s_i − c_i)² + ρ ‖E g‖² (Eq. 47):
//! P1 g = r1 with P1 = P + ρ EᵀE + ρ Z, r1 = −q − ρ Z (s − c) (Eqs. 48–50), then
//! z_i = 1 if g_i + s_i − c_i < 0 else 0, until g (i.e. z) no longer changes; repeat for
//! growing ρ ("the solution corresponds to the limit ρ → ∞").
//!
//! Implementation notes. ρ is dimensionless: the constraint penalty is ρ·(‖P‖/‖EᵀE‖)·EᵀE
//! and bound i is weighted by ρ·P_ii, so the same ρ means the same thing in any units.
//! The OCR'd Eq. 49 reads "+ Z" where Eq. 50 has "ρ Z": consistency of 48–50 with 47
//! requires ρ Z (the default); `Options::printed` uses "+ Z" literally. After each ρ the
//! limit ρ → ∞ for the current active set is evaluated exactly (the equality-constrained
//! QP with the active bounds held, on the feasible subspace); the iteration stops when that
//! limit is feasible with multipliers ≥ 0 (then it is the global optimum), else ρ grows ×10.
//! Upper bounds (an extension) get the mirrored rule.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use super::exact::eqp;
use super::{Options, Reduced, Solve};
use crate::error::{Error, Result};
use faer::linalg::solvers::Solve as _;
use faer::{Mat, Side};

pub fn solve(red: &Reduced<'_>, o: &Options) -> Result<Solve> {
    let nv = red.s.len();
    let (a, b, list) = red.rows()?;
    let (h, c) = red.hc();
    let full = red.full("algorithm2")?;
    let ete = full.ete.as_ref().ok_or_else(|| {
        Error::input("subspace: algorithm2 needs the dense EᵀE (subspace='dense' or 'auto')")
    })?;
    let max_inner = if o.max_iter > 0 {
        o.max_iter
    } else {
        100 + 4 * nv
    };
    let pscale = full.p.norm_l2().max(f64::MIN_POSITIVE);
    let escale = ete.norm_l2();
    let ew = if escale > 0.0 { pscale / escale } else { 0.0 };
    let pdmax = (0..nv).map(|i| full.p[(i, i)]).fold(0.0, f64::max);
    let wb: Vec<f64> = (0..nv)
        .map(|i| {
            let d = full.p[(i, i)];
            if d > 1e-12 * pdmax {
                d
            } else if pdmax > 0.0 {
                pdmax
            } else {
                1.0
            }
        })
        .collect();
    let mut zl = vec![false; nv];
    let mut zu = vec![false; nv];
    let mut rho = o.rho0;
    let mut iterations = 0;
    let mut history = Vec::new();
    let mut result: Option<(Vec<f64>, Vec<f64>, Vec<f64>)> = None;
    let mut message = String::new();
    let mut converged = false;
    let mut last_limit: Option<(Vec<f64>, Vec<f64>, Vec<f64>)> = None;
    while rho <= o.rho_max {
        let mut seen: Vec<(Vec<bool>, Vec<bool>)> = vec![(zl.clone(), zu.clone())];
        let mut g = vec![0.0; nv];
        let mut cycled = false;
        for _ in 0..max_inner {
            iterations += 1;
            let mut p1 =
                Mat::<f64>::from_fn(nv, nv, |i, j| full.p[(i, j)] + rho * ew * ete[(i, j)]);
            let mut r1: Vec<f64> = full.q.iter().map(|x| -x).collect();
            for j in 0..nv {
                let wz = if o.printed { 1.0 } else { rho * wb[j] };
                let wr = if o.printed { rho } else { rho * wb[j] };
                if zl[j] {
                    p1[(j, j)] += wz;
                    r1[j] -= wr * (red.s[j] - red.lower[j]);
                }
                if zu[j] {
                    p1[(j, j)] += wz;
                    r1[j] += wr * (red.upper[j] - red.s[j]);
                }
            }
            let rhs = Mat::<f64>::from_fn(nv, 1, |i, _| r1[i]);
            let sol = match p1.llt(Side::Lower) {
                Ok(ch) => ch.solve(&rhs),
                Err(_) => p1.full_piv_lu().solve(&rhs),
            };
            g = (0..nv).map(|i| sol[(i, 0)]).collect();
            if !g.iter().all(|x| x.is_finite()) {
                return Err(Error::numerical(format!(
                    "algorithm2: P1 is singular at rho = {rho:.1e} (the paper assumes it invertible)"
                )));
            }
            let nzl: Vec<bool> = (0..nv)
                .map(|j| red.lower[j].is_finite() && g[j] + red.s[j] - red.lower[j] < 0.0)
                .collect();
            let nzu: Vec<bool> = (0..nv)
                .map(|j| red.upper[j].is_finite() && red.s[j] + g[j] - red.upper[j] > 0.0)
                .collect();
            if nzl == zl && nzu == zu {
                break;
            }
            zl = nzl;
            zu = nzu;
            if seen.iter().any(|(l, u)| *l == zl && *u == zu) {
                cycled = true;
                break;
            }
            seen.push((zl.clone(), zu.clone()));
        }
        history.push(red.u_of(&g));
        // exact limit ρ → ∞ for this active set
        let w: Vec<usize> = (0..list.len())
            .filter(|&i| {
                let bd = list[i];
                if bd.upper { zu[bd.var] } else { zl[bd.var] }
            })
            .collect();
        if let Ok((y, lw)) = eqp(h.as_ref(), &c, a.as_ref(), &b, &w) {
            let gl = red.g_of(&y);
            let mut ll = vec![0.0; nv];
            let mut lu = vec![0.0; nv];
            for (k, &i) in w.iter().enumerate() {
                let bd = list[i];
                if bd.upper {
                    lu[bd.var] = lw[k];
                } else {
                    ll[bd.var] = lw[k];
                }
            }
            let scale = red.s.iter().fold(1.0f64, |a, &b| a.max(b.abs()));
            let feas = (0..nv).all(|j| {
                let v = red.s[j] + gl[j];
                (!red.lower[j].is_finite() || v >= red.lower[j] - 1e-12 * scale)
                    && (!red.upper[j].is_finite() || v <= red.upper[j] + 1e-12 * scale)
            });
            let gs = full.q.iter().map(|x| x * x).sum::<f64>().sqrt() + pscale * scale;
            let dual = lw.iter().all(|&l| l >= -1e-9 * gs);
            last_limit = Some((gl.clone(), ll.clone(), lu.clone()));
            if feas && dual && !cycled {
                converged = true;
                message = format!(
                    "converged: active set stable at rho = {rho:.0e}; U at that rho {:.6e}, returned the exact limit rho -> inf for its {} active bounds",
                    history.last().copied().unwrap_or(f64::NAN),
                    w.len()
                );
                result = Some((gl, ll, lu));
                break;
            }
        }
        rho *= 10.0;
    }
    let (g, ll, lu) = match result {
        Some(r) => r,
        None => {
            message = format!(
                "not converged: no feasible active set with nonnegative multipliers up to rho = {:.0e}",
                o.rho_max
            );
            last_limit.unwrap_or((vec![0.0; nv], vec![0.0; nv], vec![0.0; nv]))
        }
    };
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
