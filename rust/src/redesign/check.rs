//! Phase 6, the self-check: U recomputed from Ga, the closed loop of the rebuilt M', D', K'
//! with Ga (nondimensional, per block), the bounds, M' ≻ 0.

use super::ideal_loop::Ideal;
use super::problem::Problem;
use super::rows::Rows;
use crate::assembly::mm;
use crate::structure::{Kind, term_sum};
use faer::{Mat, MatRef, Side};

/// Default tolerance of the self-check's closed-loop residual (nondimensional, per block).
pub const DEFAULT_CHECK_TOL: f64 = 1e-8;

/// The self-check of an answer (phase 6).
#[derive(Debug, Clone, Default)]
pub struct Checks {
    /// max over the position and velocity blocks (and the controller states' block) of
    /// ‖R̃_blk‖_F / ‖(M' acc)~_blk‖_F with R = B Ga H − [K' D' 0] − M' acc in the
    /// nondimensional frame (NaN when M' is singular).
    pub closed_loop_residual: f64,
    /// |U(QP) − trace(R Ga Y Gaᵀ)| / max(U0, U).
    pub power_mismatch: f64,
    /// Largest relative bound violation (≥ 0).
    pub bound_violation: f64,
    /// Smallest pivot² of the Cholesky factor of S⁻¹M'S⁻¹ (unit diagonal for M' = M).
    pub mass_min_pivot: f64,
    /// The closed-loop tolerance used.
    pub tol: f64,
    /// Every check passed.
    pub passed: bool,
    /// What failed, one line each.
    pub failures: Vec<String>,
}

/// Phase 6: the self-check of a change g (user units) with its gain Ga ([`Checks`]).
#[allow(clippy::too_many_arguments)]
pub fn self_check(
    p: &Problem<'_>,
    ideal: &Ideal,
    rows: &Rows,
    g: &[f64],
    w: &[f64],
    ga: MatRef<'_, f64>,
    u: f64,
    u_qp: f64,
    tol: f64,
) -> Checks {
    let plant = &ideal.plant;
    let sc = &rows.scales;
    let nq = plant.nq;
    let nx = plant.n_state();
    let mut out = Checks {
        tol,
        ..Default::default()
    };
    let m2 = p.m + term_sum(p.terms, &p.kinds, w, Kind::Mass);
    let d2 = p.d + term_sum(p.terms, &p.kinds, w, Kind::Damping);
    let k2 = p.k + term_sum(p.terms, &p.kinds, w, Kind::Stiffness);
    // M' ≻ 0, in the frame where M has unit diagonal.
    let mt = Mat::<f64>::from_fn(nq, nq, |i, j| {
        0.5 * (m2[(i, j)] + m2[(j, i)]) / (sc.coord[i] * sc.coord[j])
    });
    out.mass_min_pivot = match mt.llt(Side::Lower) {
        Ok(ch) => {
            let l = ch.L();
            (0..nq)
                .map(|i| l[(i, i)].powi(2))
                .fold(f64::INFINITY, f64::min)
        }
        Err(_) => 0.0,
    };
    // R = B Ga H − [K' D' 0] − M' acc, nondimensional, per block (positions, velocities and,
    // with a controller, its states: Ga = [Dc' Cc'], H = H_ξ over ξ). The controller's own
    // rows [Bc H, Ac] are not changed by the redesign.
    let bgah = match ideal.sensors(p) {
        Some(h) if !crate::structure::is_identity(h) => mm(p.b, mm(ga, h).as_ref()),
        _ => mm(p.b, ga),
    };
    // M' acc over M''s non-zeros when it is sparse (a lumped or banded mass matrix): the
    // dense product is nq² · nx multiply–adds, the largest of this phase.
    let macc = match crate::lyapunov::SparseCols::if_sparse(m2.as_ref()) {
        Some(sp) => {
            let mut out = Mat::<f64>::zeros(nq, plant.acc.ncols());
            sp.mul_into(plant.acc.as_ref(), out.as_mut(), crate::assembly::par());
            out
        }
        None => mm(m2.as_ref(), plant.acc.as_ref()),
    };
    let mut num = [0.0f64; 3];
    let mut den = [0.0f64; 3];
    for j in 0..nx {
        let cj = sc.factor(j);
        let blk = usize::from(j >= nq) + usize::from(j >= 2 * nq);
        for i in 0..nq {
            let kd = if j < nq {
                k2[(i, j)]
            } else if j < 2 * nq {
                d2[(i, j - nq)]
            } else {
                0.0
            };
            let e = (bgah[(i, j)] - kd - macc[(i, j)]) * cj / sc.coord[i];
            let r = macc[(i, j)] * cj / sc.coord[i];
            num[blk] += e * e;
            den[blk] += r * r;
        }
    }
    let block = |b: usize| {
        if den[b] > 0.0 {
            (num[b] / den[b]).sqrt()
        } else if num[b] > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    };
    out.closed_loop_residual = if out.mass_min_pivot > 1e-10 {
        let xv = block(0).max(block(1));
        if plant.nc > 0 { xv.max(block(2)) } else { xv }
    } else {
        f64::NAN
    };
    out.power_mismatch = (u - u_qp).abs() / ideal.u0.max(u).max(f64::MIN_POSITIVE);
    let mut worst = (0.0f64, 0usize);
    for j in 0..g.len() {
        let v = p.s[j] + g[j];
        let scale = |b: f64| {
            let x = b.abs().max(p.s[j].abs());
            if x > 0.0 { x } else { sc.var[j] }
        };
        let mut vj = 0.0f64;
        if p.lower[j].is_finite() {
            vj = vj.max((p.lower[j] - v) / scale(p.lower[j]));
        }
        if p.upper[j].is_finite() {
            vj = vj.max((v - p.upper[j]) / scale(p.upper[j]));
        }
        if vj > worst.0 {
            worst = (vj, j);
        }
    }
    out.bound_violation = worst.0;
    if !(out.closed_loop_residual <= tol) && out.mass_min_pivot > 1e-10 {
        out.failures.push(format!(
            "closed loop not kept: residual {:.3e} > {tol:.0e} (nondimensional, worst of the position and velocity blocks)",
            out.closed_loop_residual
        ));
    }
    if !(out.power_mismatch <= 1e-8) {
        out.failures.push(format!(
            "power: the QP's U and trace(R Ga Y Gaᵀ) differ by {:.3e} relative (> 1e-8)",
            out.power_mismatch
        ));
    }
    if worst.0 > 1e-7 {
        out.failures.push(format!(
            "bounds: {} violated by {:.3e} relative (> 1e-7)",
            ideal.names[worst.1], worst.0
        ));
    }
    out.passed = out.failures.is_empty();
    out
}
