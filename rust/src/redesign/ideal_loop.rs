//! Phase 1, the ideal closed loop: X from the Lyapunov equation (Eq. 30) in the
//! nondimensional frame (its Schur form also proves the loop stable), Y = H X Hᵀ, U0.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use super::problem::{Options, Problem, validate};
use super::units::Scales;
use crate::assembly::mm;
use crate::check;
use crate::error::{Error, Result};
use crate::lyapunov;
use crate::structure::{Plant, is_identity, pinv_full_column_rank, pinv_full_row_rank};
use faer::{Mat, MatRef};

pub(super) fn fro_dot(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a[(i, j)] * b[(i, j)];
        }
    }
    s
}

/// Phase 1: the ideal closed loop.
pub struct Ideal {
    pub plant: Plant,
    pub names: Vec<String>,
    pub x: Mat<f64>,
    /// Y = H X Hᵀ (None when H = I: then Y = X).
    y: Option<Mat<f64>>,
    pub r: Mat<f64>,
    pub u0: f64,
    /// B⁺ (n_u × n_q).
    pub bp: Mat<f64>,
    /// H⁺ (n_x × n_z), None when H = I.
    pub hp: Option<Mat<f64>>,
    /// The frame's coordinate scales S and frequency ω_c ([`super::units`]), computed once here.
    pub coord: Vec<f64>,
    pub omega: f64,
}

impl Ideal {
    pub fn y(&self) -> MatRef<'_, f64> {
        self.y.as_ref().unwrap_or(&self.x).as_ref()
    }
}

/// Phase 1: validate, X from the ideal closed loop (proving it stable), Y, U0.
pub fn ideal_loop(p: &Problem<'_>, o: &Options) -> Result<Ideal> {
    ideal_loop_with(p, o, None)
}

/// [`ideal_loop`], optionally with the X of an earlier solve of the same closed loop
/// (`known`, user units): the Lyapunov solve is then replaced by a check that `known`
/// solves it — relative residual ≤ [`lyapunov::RESIDUAL_TOL`] in the balanced frame, else
/// `Input` error. The stability proof is the earlier solve's (the caller vouches that the
/// loop is the same: the exact-law iterations, or `pamix.redesign(reuse=)`, which compares
/// the inputs).
pub fn ideal_loop_with(
    p: &Problem<'_>,
    o: &Options,
    known: Option<MatRef<'_, f64>>,
) -> Result<Ideal> {
    let (plant, names) = validate(p, o)?;
    // Solve in the nondimensional frame x̃ = T_x x (units.rs): Ãcl = T_x Acl T_x⁻¹ is
    // balanced whatever the units of time and of each coordinate, so X = T_x⁻¹ X̃ T_x⁻ᵀ is
    // as accurate in SI as in unit-sized data. Ãcl is built from acc (Acl = [0 I; acc]) and
    // handed to the solver, which balances it in place; X̃ is brought back in place.
    let (coord, omega) = Scales::frame(p.m, plant.acc.as_ref());
    let nq = plant.nq;
    let nx = 2 * nq;
    let tx: Vec<f64> = (0..nx)
        .map(|j| 1.0 / Scales::state_factor(&coord, omega, j))
        .collect();
    let acl_t = || {
        Mat::<f64>::from_fn(nx, nx, |i, j| {
            let a = if i < nq {
                if j == nq + i { 1.0 } else { 0.0 }
            } else {
                plant.acc[(i - nq, j)]
            };
            tx[i] * a / tx[j]
        })
    };
    // X̃0 = T_x X0 T_xᵀ; the default X0 = diag(0, M⁻¹M⁻ᵀ) is formed in the frame directly
    let x0_t = || -> Mat<f64> {
        match p.x0 {
            Some(x0) => Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * x0[(i, j)] * tx[j]),
            None => {
                let m2 = mm(plant.minv.as_ref(), plant.minv.as_ref());
                let mut x0 = Mat::<f64>::zeros(nx, nx);
                for j in 0..nq {
                    for i in 0..nq {
                        let v = 0.5 * (m2[(i, j)] + m2[(j, i)]);
                        x0[(nq + i, nq + j)] = tx[nq + i] * v * tx[nq + j];
                    }
                }
                x0
            }
        }
    };
    let mut xt = if let Some(xk) = known {
        check::shape("reuse X", xk, Some(nx), Some(nx))?;
        check::finite("reuse X", xk)?;
        check::symmetric("reuse X", xk)?;
        let xt = Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * xk[(i, j)] * tx[j]);
        let par = lyapunov::default_parallelism();
        let res = lyapunov::residual_sym(acl_t().as_ref(), xt.as_ref(), x0_t().as_ref(), par);
        if !(res <= lyapunov::RESIDUAL_TOL) {
            return Err(Error::input(format!(
                "reuse: the given X does not solve the Lyapunov equation of this ideal closed loop (relative residual {res:.2e} > {:.0e}): it belongs to a different M, D, K, B, G, H or X0",
                lyapunov::RESIDUAL_TOL
            )));
        }
        xt
    } else {
        let opts = lyapunov::LyapOptions::default();
        if o.check_stability {
            lyapunov::lyap_stable_owned(
                acl_t(),
                x0_t,
                "the ideal closed loop A + B·G·H",
                |abscissa| {
                    format!(
                        "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
                    )
                },
            )?
        } else {
            lyapunov::LyapSolver::from_owned(acl_t(), &opts)?
                .solve_owned(x0_t(), &opts)?
                .0
        }
    };
    for j in 0..nx {
        for i in 0..nx {
            xt[(i, j)] /= tx[i] * tx[j];
        }
    }
    let mut x = xt;
    crate::structure::symmetrize(&mut x);
    let r = match p.r {
        Some(r) => r.to_owned(),
        None => Mat::<f64>::identity(p.b.ncols(), p.b.ncols()),
    };
    let (bp, _) = pinv_full_column_rank("B", p.b)?;
    let (hp, y) = match p.h {
        Some(h) if !is_identity(h) => {
            let (hp, _) = pinv_full_row_rank("H", h)?;
            let hx = mm(h, x.as_ref());
            let mut y = mm(hx.as_ref(), h.transpose());
            crate::structure::symmetrize(&mut y);
            (Some(hp), Some(y))
        }
        _ => (None, None),
    };
    let mut ideal = Ideal {
        plant,
        names,
        x,
        y,
        r,
        u0: 0.0,
        bp,
        hp,
        coord,
        omega,
    };
    let rg = mm(ideal.r.as_ref(), p.g);
    ideal.u0 = fro_dot(mm(rg.as_ref(), ideal.y()).as_ref(), p.g);
    Ok(ideal)
}
