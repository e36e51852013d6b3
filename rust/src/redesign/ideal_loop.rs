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
    /// How X was found: "general", "observer form" (a dynamic controller in observer form,
    /// from two Schur forms of order n_x) or "reused" (checked against the equation).
    pub lyapunov: &'static str,
    /// The general solve's condition estimate of X ↦ A X + X Aᵀ in the balanced frame
    /// ([`lyapunov::LyapInfo::condition`]); None when X came another way.
    pub lyap_condition: Option<f64>,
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
    let unstable_msg = |abscissa: f64| {
        if dynamic {
            format!(
                "controller: the augmented closed loop of the structure (M, D, K, B, H) and the controller (Ac, Bc, Cc, Dc) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
            )
        } else {
            format!(
                "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
            )
        }
    };
    // an observer-form controller (LQG and every full-order observer with state feedback)
    // splits the augmented loop: solved from two Schur forms of order n_x, else the
    // general solve below
    let observer = match known {
        None if dynamic && plant.nc == 2 * nq => {
            observer_form(&plant, &tx[..2 * nq], p, o.check_stability, &unstable_msg)?
        }
        _ => None,
    };
    let (observer_x, observer_t) = match observer {
        Some((x, t)) => (Some(x), Some(t)),
        None => (None, None),
    };
    let mut lyap_info: Option<lyapunov::LyapInfo> = None;
    let mut xt = if let Some(xo) = observer_x {
        xo
    } else if let Some(xk) = known {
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
        let (x, info) = if o.check_stability {
            lyapunov::lyap_stable_owned(
                acl_t(),
                x0_t,
                if dynamic {
                    "the ideal augmented closed loop (structure and controller)"
                } else {
                    "the ideal closed loop A + B·G·H"
                },
                unstable_msg,
            )?
        } else {
            lyapunov::LyapSolver::from_owned(acl_t(), &opts)?.solve_owned(x0_t(), &opts)?
        };
        lyap_info = Some(info);
        x
    };
    let lyap_strategy = match (&observer_t, known) {
        (Some(_), _) => "observer form",
        (None, Some(_)) => "reused",
        _ => "general",
    };
    let txv: &[f64] = observer_t.as_deref().unwrap_or(&tx);
    for j in 0..nx {
        for i in 0..nx {
            xt[(i, j)] /= txv[i] * txv[j];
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
            if dynamic {
                // H_ξ = blkdiag(H, I): H_ξ⁺ = blkdiag(H⁺, I) and, by blocks of X over (x, xc),
                // Y = [H Xxx Hᵀ, H Xxc; Xcx Hᵀ, Xcc]
                let nc = plant.nc;
                let (nxx, nz) = (hp.nrows(), hp.ncols());
                let hpx = Mat::<f64>::from_fn(nxx + nc, nz + nc, |i, j| match (i < nxx, j < nz) {
                    (true, true) => hp[(i, j)],
                    (false, false) => f64::from(u8::from(i - nxx == j - nz)),
                    _ => 0.0,
                });
                let hx = mm(h, x.as_ref().subrows(0, nxx));
                let yxx = mm(hx.as_ref().subcols(0, nxx), h.transpose());
                let mut y = Mat::<f64>::from_fn(nz + nc, nz + nc, |i, j| match (i < nz, j < nz) {
                    (true, true) => yxx[(i, j)],
                    (true, false) => hx[(i, nxx + j - nz)],
                    (false, true) => hx[(j, nxx + i - nz)],
                    (false, false) => x[(nxx + i - nz, nxx + j - nz)],
                });
                crate::structure::symmetrize(&mut y);
                (Some(hpx), Some(y))
            } else {
                let hx = mm(h, x.as_ref());
                let mut y = mm(hx.as_ref(), h.transpose());
                crate::structure::symmetrize(&mut y);
                (Some(hp), Some(y))
            }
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
        lyapunov: lyap_strategy,
        lyap_condition: lyap_info.map(|i| i.condition),
    };
    let gain = ideal.gain(p).to_owned();
    let rg = mm(ideal.r.as_ref(), gain.as_ref());
    ideal.u0 = fro_dot(mm(rg.as_ref(), ideal.y()).as_ref(), gain.as_ref());
    Ok(ideal)
}

/// Relative size (Frobenius, in the frame) below which the estimation error's coupling to
/// the state is taken as rounding: the loop is then in observer form.
pub const OBSERVER_FORM_TOL: f64 = 1e-12;

/// The augmented Lyapunov solve for a controller in observer form, or None.
///
/// With n_c = n_x and the controller states in the units of x, the change of variables
/// (x, e = x − xc) makes the loop block upper-triangular exactly when
/// Ac = A + B_s(Cc + Dc H) − Bc H — a full-order observer driven by u, with any state
/// feedback (LQG: Ac = A − B_sK − LC, Cc = −K, Bc = L, Dc = 0): then
/// e' = (Ac − B_s Cc) e alone, and X follows from the Schur forms of A + B_s(Cc + Dc H) and
/// Ac − B_s Cc (order n_x each) by block back substitution
/// ([`crate::sylvester::lyap_block_triangular`]), a quarter of the work of one Schur form of
/// order 2n_x. The loop's eigenvalues are those of the two blocks (the stability proof). The
/// coupling must be ≤ [`OBSERVER_FORM_TOL`] of the loop, and the answer must meet the
/// Lyapunov residual [`lyapunov::RESIDUAL_TOL`] of the full loop (the coupling included),
/// else None: the caller solves the general equation. Returns X̃ in the frame of `tx_x`
/// (both halves of ξ) and that frame.
fn observer_form(
    plant: &Plant,
    tx_x: &[f64],
    p: &Problem<'_>,
    check_stability: bool,
    unstable: &dyn Fn(f64) -> String,
) -> Result<Option<(Mat<f64>, Vec<f64>)>> {
    let n = tx_x.len();
    let nxi = 2 * n;
    let t: Vec<f64> = tx_x.iter().chain(tx_x.iter()).copied().collect();
    let a = |i: usize, j: usize| t[i] * plant.loop_entry(i, j) / t[j];
    // blocks of Ã over (x, xc), then over (x, e): A11 = Axx + Axc, A12 = −Axc,
    // A21 = Axx + Axc − Acx − Acc, A22 = Acc − Axc
    let a11 = Mat::<f64>::from_fn(n, n, |i, j| a(i, j) + a(i, n + j));
    let a12 = Mat::<f64>::from_fn(n, n, |i, j| -a(i, n + j));
    let a22 = Mat::<f64>::from_fn(n, n, |i, j| a(n + i, n + j) - a(i, n + j));
    let mut c2 = 0.0;
    let mut a2 = 0.0;
    for j in 0..n {
        for i in 0..n {
            let v = a(i, j) + a(i, n + j) - a(n + i, j) - a(n + i, n + j);
            c2 += v * v;
            for (r, c) in [(i, j), (i, n + j), (n + i, j), (n + i, n + j)] {
                a2 += a(r, c).powi(2);
            }
        }
    }
    if !(c2.sqrt() <= OBSERVER_FORM_TOL * a2.sqrt()) {
        return Ok(None);
    }
    // X̃0 over ξ in this frame, then over (x, e): Q' = T X̃0 T, T = [I 0; I −I] (T = T⁻¹)
    let minv2 = mm(plant.minv.as_ref(), plant.minv.as_ref());
    let nq = plant.nq;
    let x0 = |i: usize, j: usize| -> f64 {
        match p.x0 {
            Some(x0) if i < x0.nrows() && j < x0.ncols() => t[i] * x0[(i, j)] * t[j],
            Some(_) => 0.0,
            None if (nq..n).contains(&i) && (nq..n).contains(&j) => {
                t[i] * 0.5 * (minv2[(i - nq, j - nq)] + minv2[(j - nq, i - nq)]) * t[j]
            }
            None => 0.0,
        }
    };
    let q = split_congruence(nxi, n, x0);
    let (xp, max_re) = match crate::sylvester::lyap_block_triangular(
        a11.as_ref(),
        a12.as_ref(),
        a22.as_ref(),
        q.as_ref(),
    ) {
        Ok(v) => v,
        Err(e) if e.kind == crate::error::ErrorKind::Singular && check_stability => {
            return Err(Error::input(format!(
                "{} — numerically marginal: {}",
                unstable(f64::NAN),
                e.msg
            )));
        }
        Err(_) => return Ok(None),
    };
    if check_stability && (max_re.is_nan() || max_re >= 0.0) {
        return Err(Error::input(unstable(max_re)));
    }
    // the residual of the full loop over (x, e), its coupling A21 included
    let afull = Mat::<f64>::from_fn(nxi, nxi, |i, j| match (i < n, j < n) {
        (true, true) => a11[(i, j)],
        (true, false) => a12[(i, j - n)],
        (false, true) => {
            let (r, c) = (i - n, j);
            a(r, c) + a(r, n + c) - a(n + r, c) - a(n + r, n + c)
        }
        (false, false) => a22[(i - n, j - n)],
    });
    let res = lyapunov::residual_sym(
        afull.as_ref(),
        xp.as_ref(),
        q.as_ref(),
        lyapunov::default_parallelism(),
    );
    if !(res <= lyapunov::RESIDUAL_TOL) {
        return Ok(None);
    }
    // back to ξ: X̃ = T X' T
    let xt = split_congruence(nxi, n, |r, c| xp[(r, c)]);
    Ok(Some((xt, t)))
}

/// T M T for the split T = [I 0; I −I] of (x, x_c) into (x, x − x_c) (T = T⁻¹; n = n_x):
/// row i of T picks x_i (i < n) or x_{i−n} − x_i, so each entry sums at most four of M's.
fn split_congruence(nxi: usize, n: usize, m: impl Fn(usize, usize) -> f64) -> Mat<f64> {
    let pick = |i: usize| -> ([(usize, f64); 2], usize) {
        if i < n {
            ([(i, 1.0), (0, 0.0)], 1)
        } else {
            ([(i - n, 1.0), (i, -1.0)], 2)
        }
    };
    Mat::<f64>::from_fn(nxi, nxi, |i, j| {
        let (rows, nr) = pick(i);
        let (cols, nc) = pick(j);
        let mut v = 0.0;
        for &(r, wr) in &rows[..nr] {
            for &(c, wc) in &cols[..nc] {
                v += wr * wc * m(r, c);
            }
        }
        v
    })
}
