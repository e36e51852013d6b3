//! Phase 1, the ideal closed loop: X from the Lyapunov equation (Eq. 30) in the
//! nondimensional frame (its Schur form also proves the loop stable), Y = H X Hᵀ, U0.
//!
//! With a dynamic controller the loop's state is ξ = (q, q', xc) and everything here is the
//! augmented loop's: X over ξ (X0 over x is padded with zeros: the controller starts at
//! rest), Y = H_ξ X H_ξᵀ with H_ξ = blkdiag(H, I), U0 = trace(R G_ξ Y G_ξᵀ), G_ξ = [Dc Cc].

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
    /// The frame's scales τ of the controller states (empty for a static gain).
    pub ctrl_scale: Vec<f64>,
}

impl Ideal {
    pub fn y(&self) -> MatRef<'_, f64> {
        self.y.as_ref().unwrap_or(&self.x).as_ref()
    }

    /// The loop's sensors: H for a static gain, H_ξ = blkdiag(H, I) with a controller (None:
    /// the identity, never formed).
    pub fn sensors<'s>(&'s self, p: &'s Problem<'_>) -> Option<MatRef<'s, f64>> {
        if self.plant.nc == 0 {
            p.h
        } else {
            self.plant.sensors.as_ref().map(|h| h.as_ref())
        }
    }

    /// The loop's gain: G for a static gain, G_ξ = [Dc Cc] with a controller.
    pub fn gain<'s>(&'s self, p: &'s Problem<'_>) -> MatRef<'s, f64> {
        match self.plant.gain.as_ref() {
            Some(g) => g.as_ref(),
            None => p.g,
        }
    }

    /// The frame's factor c_j over the loop's state ([`Scales::state_factor`]).
    pub fn factor(&self, j: usize) -> f64 {
        Scales::state_factor(&self.coord, self.omega, &self.ctrl_scale, j)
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
    let ctrl_scale = Scales::controller(&coord, omega, plant.acc.as_ref(), plant.ctrl.as_ref());
    let nq = plant.nq;
    let nx = plant.n_state();
    let tx: Vec<f64> = (0..nx)
        .map(|j| 1.0 / Scales::state_factor(&coord, omega, &ctrl_scale, j))
        .collect();
    let acl_t = || Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * plant.loop_entry(i, j) / tx[j]);
    // X̃0 = T_x X0 T_xᵀ; the default X0 = diag(0, M⁻¹M⁻ᵀ) is formed in the frame directly;
    // an X0 over x only is padded with zeros (the controller starts at rest)
    let x0_t = || -> Mat<f64> {
        match p.x0 {
            Some(x0) => Mat::<f64>::from_fn(nx, nx, |i, j| {
                if i < x0.nrows() && j < x0.ncols() {
                    tx[i] * x0[(i, j)] * tx[j]
                } else {
                    0.0
                }
            }),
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
    let dynamic = plant.nc > 0;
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
                if dynamic {
                    "the ideal augmented closed loop (structure and controller)"
                } else {
                    "the ideal closed loop A + B·G·H"
                },
                |abscissa| {
                    if dynamic {
                        format!(
                            "controller: the augmented closed loop of the structure (M, D, K, B, H) and the controller (Ac, Bc, Cc, Dc) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
                        )
                    } else {
                        format!(
                            "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
                        )
                    }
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
            // H_ξ⁺ = blkdiag(H⁺, I) with a controller
            let (hp, hxi) = if dynamic {
                let nc = plant.nc;
                let (nxx, nz) = (hp.nrows(), hp.ncols());
                let hpx = Mat::<f64>::from_fn(nxx + nc, nz + nc, |i, j| match (i < nxx, j < nz) {
                    (true, true) => hp[(i, j)],
                    (false, false) => f64::from(u8::from(i - nxx == j - nz)),
                    _ => 0.0,
                });
                (hpx, plant.sensors.as_ref().map(|s| s.as_ref()).unwrap_or(h))
            } else {
                (hp, h)
            };
            let hx = mm(hxi, x.as_ref());
            let mut y = mm(hx.as_ref(), hxi.transpose());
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
        ctrl_scale,
    };
    let gain = ideal.gain(p).to_owned();
    let rg = mm(ideal.r.as_ref(), gain.as_ref());
    ideal.u0 = fro_dot(mm(rg.as_ref(), ideal.y()).as_ref(), gain.as_ref());
    Ok(ideal)
}
