//! The exact redesign at scale: O(n²) memory, no n_p × n_p matrices on the fast path.
//!
//! Notation (DESIGN.md §1): terms t = 1..n_t with vectors a_t (columns of `terms`,
//! n_q × n_t) and kinds stiffness / damping / mass; rows l_tᵀ of L:
//! k: (a_tᵀ, 0), d: (0, a_tᵀ), m: a_tᵀ acc with acc = M⁻¹(B G H − [K D]).
//! F(g) = Σ_t g_t a_t l_tᵀ; feasible ⇔ (I − BB⁺) F = 0 and BB⁺ F (I − H⁺H) = 0.
//!
//! Phases (each timed in [`Outcome::timings`]):
//! 1. `lyapunov`: X from the ideal closed loop (crate::lyapunov::lyap).
//! 2. `assembly`: acc, the rows l_t (n_t × n_x), Â = B⁺[a_t], Z = H X Hᵀ.
//! 3. `null_space`: an orthonormal basis N (n_t × d) of the feasible subspace
//!    ([`nullspace`]: block-sparse when B selects coordinates, dense otherwise).
//! 4. `reduction`: Nᵀ P N and Nᵀ q matrix-free. With W(v) = Â diag(v) L H⁺ (n_u × n_z),
//!    (Nᵀ P N)_{lk} = ⟨W(N_l), R W(N_k) Z⟩_F and (Nᵀ q)_k = ⟨W(N_k), R G Z⟩_F
//!    (paper Lemma 3, Eqs. 42–43, summed against N instead of formed).
//! 5. `qp`: min yᵀ P_r y + 2 q_rᵀ y subject to lower ≤ s + N y ≤ upper ([`qp`]).
//! 6. `checks`: U recomputed from Ga directly, constraint residual, closed-loop residual
//!    of the rebuilt M', D', K' with Ga, bounds, M' ≻ 0.

#![allow(clippy::needless_range_loop)] // dense numerical loops read best with indices

pub mod nullspace;
pub mod qp;

use crate::check;
use crate::error::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::{Mat, MatRef, Parallelism, Side};
use std::time::Instant;

/// Kind code of a term: stiffness.
pub const STIFFNESS: u8 = 0;
/// Kind code of a term: damping.
pub const DAMPING: u8 = 1;
/// Kind code of a term: mass.
pub const MASS: u8 = 2;

/// Which null-space method to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NullMethod {
    /// Structured when B selects coordinates, dense otherwise.
    Auto,
    /// Block-sparse Gram + sparse Cholesky + inverse subspace iteration (B must select coordinates).
    Structured,
    /// Dense EᵀE (Hadamard formula) + symmetric eigendecomposition.
    Dense,
}

impl NullMethod {
    /// Parse "auto" | "structured" | "dense".
    pub fn parse(s: &str) -> Result<NullMethod> {
        match s {
            "auto" => Ok(NullMethod::Auto),
            "structured" => Ok(NullMethod::Structured),
            "dense" => Ok(NullMethod::Dense),
            _ => Err(Error::input(format!(
                "nullspace: must be 'auto', 'structured' or 'dense', got {s:?}"
            ))),
        }
    }
}

/// The redesign problem over elementary terms (element values `s`, bounds on s + g).
pub struct Problem<'a> {
    /// Term vectors a_t as columns (n_q × n_t).
    pub terms: MatRef<'a, f64>,
    /// Kind of each term ([`STIFFNESS`], [`DAMPING`], [`MASS`]).
    pub kinds: &'a [u8],
    /// Current element values.
    pub s: &'a [f64],
    /// Lower bounds on s + g.
    pub lower: &'a [f64],
    /// Upper bounds on s + g (None: unbounded above).
    pub upper: Option<&'a [f64]>,
    /// Actuator input matrix B (n_q × n_u), full column rank.
    pub b: MatRef<'a, f64>,
    /// Measurement matrix H (n_z × 2n_q), full row rank.
    pub h: MatRef<'a, f64>,
    /// Ideal gain G (n_u × n_z).
    pub g: MatRef<'a, f64>,
    /// Control weight R (n_u × n_u), identity when None.
    pub r: Option<MatRef<'a, f64>>,
    /// Disturbance intensity X0 (2n_q × 2n_q); [0; M⁻¹][0; M⁻¹]ᵀ when None.
    pub x0: Option<MatRef<'a, f64>>,
}

/// Options of [`solve`].
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Rank decision: an eigenvalue of EᵀE ≤ `rank_rtol` · λ_max(EᵀE) counts as zero.
    pub rank_rtol: f64,
    /// Null-space method.
    pub nullspace: NullMethod,
    /// Iteration cap of the active-set QP.
    pub max_qp_iter: usize,
    /// Parallelism of the dense products.
    pub par: Parallelism<'static>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rank_rtol: 1e-10,
            nullspace: NullMethod::Auto,
            max_qp_iter: 10_000,
            par: crate::lyapunov::default_parallelism(),
        }
    }
}

/// Self-checks of the answer.
#[derive(Clone, Debug, Default)]
pub struct Checks {
    /// ‖(I − BB⁺)F‖ + ‖BB⁺F(I − H⁺H)‖ over ‖Σ|g_t| ‖a_t‖‖l_t‖‖ (0 for g = 0).
    pub constraint_residual: f64,
    /// ‖B Ga H − [K' D'] − M' acc‖_F over (‖B Ga H‖ + ‖[K' D']‖ + ‖M'‖‖acc‖).
    pub closed_loop_residual: f64,
    /// |U(QP) − trace(R Ga Z Gaᵀ)| / max(U0, U).
    pub power_mismatch: f64,
    /// Largest bound violation (≥ 0).
    pub bound_violation: f64,
    /// M' = M + ΔM is positive definite (Cholesky succeeded).
    pub mass_pd: bool,
}

/// Result of [`solve`].
pub struct Outcome {
    /// The changes g over the terms.
    pub g: Vec<f64>,
    /// Power before and after.
    pub u0: f64,
    /// Power after (from the reduced QP).
    pub u: f64,
    /// Power after, recomputed as trace(R Ga Z Gaᵀ).
    pub u_direct: f64,
    /// New active gain Ga = G + B⁺ F H⁺ (paper Eq. 24).
    pub ga: Mat<f64>,
    /// Orthonormal basis of the feasible subspace (n_t × d).
    pub basis: Mat<f64>,
    /// Null-space report.
    pub null: nullspace::NullInfo,
    /// QP report (with KKT certificate).
    pub qp: qp::QpInfo,
    /// Self-checks.
    pub checks: Checks,
    /// (phase, seconds) in execution order.
    pub timings: Vec<(&'static str, f64)>,
}

/// The sparsity pattern of a term vector: (coordinate, value) of its non-zeros.
pub(crate) fn column_nz(a: MatRef<'_, f64>, t: usize) -> Vec<(usize, f64)> {
    (0..a.nrows())
        .filter_map(|i| {
            let v = a.read(i, t);
            (v != 0.0).then_some((i, v))
        })
        .collect()
}

/// Shared data of the phases after the Lyapunov solve.
pub(crate) struct Prepared {
    pub nq: usize,
    pub nt: usize,
    pub nz: usize,
    /// Non-zeros of each a_t.
    pub nz_terms: Vec<Vec<(usize, f64)>>,
    pub kinds: Vec<u8>,
    /// Rows l_tᵀ (n_t × n_x).
    pub lr: Mat<f64>,
    /// acc = M⁻¹(B G H − [K D]) (n_q × n_x).
    pub acc: Mat<f64>,
    /// Â = B⁺ [a_t] (n_u × n_t).
    pub ahat: Mat<f64>,
    /// B⁺ (n_u × n_q).
    pub bp: Mat<f64>,
    /// H⁺ (n_x × n_z), None when H = I.
    pub hp: Option<Mat<f64>>,
}

fn is_identity(a: MatRef<'_, f64>) -> bool {
    a.nrows() == a.ncols()
        && (0..a.ncols())
            .all(|j| (0..a.nrows()).all(|i| a.read(i, j) == if i == j { 1.0 } else { 0.0 }))
}

fn is_diagonal(a: MatRef<'_, f64>) -> bool {
    (0..a.ncols()).all(|j| (0..a.nrows()).all(|i| i == j || a.read(i, j) == 0.0))
}

fn mm(a: MatRef<'_, f64>, b: MatRef<'_, f64>, par: Parallelism<'_>) -> Mat<f64> {
    let mut c = Mat::zeros(a.nrows(), b.ncols());
    matmul(c.as_mut(), a, b, None, 1.0, par);
    c
}

fn fro_dot(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a.read(i, j) * b.read(i, j);
        }
    }
    s
}

/// Sum of s_t a_t a_tᵀ over the terms of one kind (dense n_q × n_q, built from non-zeros).
fn assemble(nq: usize, nz: &[Vec<(usize, f64)>], kinds: &[u8], w: &[f64], kind: u8) -> Mat<f64> {
    let mut m = Mat::<f64>::zeros(nq, nq);
    for (t, col) in nz.iter().enumerate() {
        if kinds[t] != kind || w[t] == 0.0 {
            continue;
        }
        for &(i, ai) in col {
            for &(j, aj) in col {
                m.write(i, j, m.read(i, j) + w[t] * ai * aj);
            }
        }
    }
    m
}

/// (BᵀB)⁻¹Bᵀ, checking full column rank (Cholesky of BᵀB with a relative pivot test).
fn pinv_cols(name: &str, b: MatRef<'_, f64>, par: Parallelism<'_>) -> Result<Mat<f64>> {
    let btb = mm(b.transpose(), b, par);
    let scale = (0..btb.nrows()).map(|i| btb.read(i, i)).fold(0.0, f64::max);
    let chol = btb
        .cholesky(Side::Lower)
        .map_err(|_| Error::input(format!("{name}: does not have full column rank")))?;
    let l = chol.compute_l();
    let minpiv = (0..l.nrows())
        .map(|i| l.read(i, i).powi(2))
        .fold(f64::INFINITY, f64::min);
    if minpiv.is_nan() || minpiv <= 1e-12 * scale {
        return Err(Error::input(format!(
            "{name}: does not have full column rank (Gram pivot {minpiv:.3e} vs {scale:.3e})"
        )));
    }
    Ok(chol.solve(b.transpose()))
}

fn check_vec(name: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::input(format!(
            "{name}: expected length {n}, found {}",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::input(format!("{name}: entry {i} is not finite")));
    }
    Ok(())
}

/// Solve the exact redesign (global optimum of the convex QP) on the scale path.
pub fn solve(p: &Problem<'_>, o: &Options) -> Result<Outcome> {
    let par = o.par;
    let mut timings: Vec<(&'static str, f64)> = Vec::new();
    let nq = p.terms.nrows();
    let nt = p.terms.ncols();
    let nx = 2 * nq;
    check::finite("terms", p.terms)?;
    if p.kinds.len() != nt {
        return Err(Error::input(format!(
            "kinds: expected length {nt} (columns of terms), found {}",
            p.kinds.len()
        )));
    }
    if let Some(t) = p.kinds.iter().position(|&k| k > MASS) {
        return Err(Error::input(format!("kinds: entry {t} is not 0, 1 or 2")));
    }
    check_vec("s", p.s, nt)?;
    check_vec("lower", p.lower, nt)?;
    if let Some(t) = p.s.iter().position(|&v| v < 0.0) {
        return Err(Error::input(format!(
            "s: element value {t} is negative ({})",
            p.s[t]
        )));
    }
    if let Some(u) = p.upper {
        check_vec("upper", u, nt)?;
        if let Some(t) = (0..nt).find(|&t| p.lower[t] > u[t]) {
            return Err(Error::input(format!(
                "lower, upper: lower[{t}] = {} > upper[{t}] = {}",
                p.lower[t], u[t]
            )));
        }
    }
    if o.rank_rtol.is_nan() || o.rank_rtol <= 0.0 || o.rank_rtol >= 1.0 {
        return Err(Error::input(format!(
            "rank_rtol: must be in (0, 1), got {}",
            o.rank_rtol
        )));
    }
    check::shape("B", p.b, Some(nq), None)?;
    check::finite("B", p.b)?;
    let nu = p.b.ncols();
    check::shape("H", p.h, None, Some(nx))?;
    check::finite("H", p.h)?;
    let nz = p.h.nrows();
    check::shape("G", p.g, Some(nu), Some(nz))?;
    check::finite("G", p.g)?;
    let r = match p.r {
        Some(r) => {
            check::shape("R", r, Some(nu), Some(nu))?;
            check::symmetric("R", r)?;
            r.to_owned()
        }
        None => Mat::identity(nu, nu),
    };

    // ---- lyapunov ---------------------------------------------------------------
    let t0 = Instant::now();
    let nz_terms: Vec<Vec<(usize, f64)>> = (0..nt).map(|t| column_nz(p.terms, t)).collect();
    let kinds = p.kinds.to_vec();
    let k = assemble(nq, &nz_terms, &kinds, p.s, STIFFNESS);
    let d = assemble(nq, &nz_terms, &kinds, p.s, DAMPING);
    let m = assemble(nq, &nz_terms, &kinds, p.s, MASS);
    let m_diag = is_diagonal(m.as_ref());
    let m_chol = m
        .cholesky(Side::Lower)
        .map_err(|_| Error::input("m, Bm: the mass matrix M is not positive definite"))?;
    let bp = pinv_cols("B", p.b, par)?;
    let h_id = is_identity(p.h);
    let hp = if h_id {
        None
    } else {
        Some(
            pinv_cols("H", p.h.transpose(), par)
                .map_err(|_| Error::input("H: does not have full row rank"))?
                .transpose()
                .to_owned(),
        )
    };
    // acc = M⁻¹(B G H − [K D])
    let gh = if h_id {
        p.g.to_owned()
    } else {
        mm(p.g, p.h, par)
    };
    let mut rhs = mm(p.b, gh.as_ref(), par);
    for j in 0..nq {
        for i in 0..nq {
            rhs.write(i, j, rhs.read(i, j) - k.read(i, j));
            rhs.write(i, nq + j, rhs.read(i, nq + j) - d.read(i, j));
        }
    }
    let acc = if m_diag {
        Mat::from_fn(nq, nx, |i, j| rhs.read(i, j) / m.read(i, i))
    } else {
        m_chol.solve(rhs.as_ref())
    };
    drop(rhs);
    let acl = Mat::from_fn(nx, nx, |i, j| {
        if i < nq {
            if j == i + nq {
                1.0
            } else {
                0.0
            }
        } else {
            acc.read(i - nq, j)
        }
    });
    let x0 = match p.x0 {
        Some(x0) => {
            check::shape("X0", x0, Some(nx), Some(nx))?;
            check::symmetric("X0", x0)?;
            x0.to_owned()
        }
        None => {
            let minv = if m_diag {
                Mat::from_fn(nq, nq, |i, j| if i == j { 1.0 / m.read(i, i) } else { 0.0 })
            } else {
                m_chol.inverse()
            };
            let m2 = mm(minv.as_ref(), minv.transpose(), par);
            Mat::from_fn(nx, nx, |i, j| {
                if i >= nq && j >= nq {
                    m2.read(i - nq, j - nq)
                } else {
                    0.0
                }
            })
        }
    };
    let x = crate::lyapunov::lyap_stable(
        acl.as_ref(),
        x0.as_ref(),
        "the ideal closed loop A + B·G·H",
        |abscissa| {
            format!(
            "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
        )
        },
    )?;
    drop(x0);
    timings.push(("lyapunov", t0.elapsed().as_secs_f64()));

    // ---- assembly (rows l_t, Â, Z) ----------------------------------------------
    let t0 = Instant::now();
    let mut lr = Mat::<f64>::zeros(nt, nx);
    for (t, col) in nz_terms.iter().enumerate() {
        match kinds[t] {
            STIFFNESS => col.iter().for_each(|&(i, v)| lr.write(t, i, v)),
            DAMPING => col.iter().for_each(|&(i, v)| lr.write(t, nq + i, v)),
            _ => {
                for &(i, v) in col {
                    for j in 0..nx {
                        lr.write(t, j, lr.read(t, j) + v * acc.read(i, j));
                    }
                }
            }
        }
    }
    let ahat = Mat::from_fn(nu, nt, |u, t| {
        nz_terms[t].iter().map(|&(i, v)| bp.read(u, i) * v).sum()
    });
    let z = if h_id {
        x
    } else {
        let hx = mm(p.h, x.as_ref(), par);
        drop(x);
        let z = mm(hx.as_ref(), p.h.transpose(), par);
        Mat::from_fn(nz, nz, |i, j| 0.5 * (z.read(i, j) + z.read(j, i)))
    };
    let rg = mm(r.as_ref(), p.g, par);
    let u0 = fro_dot(mm(rg.as_ref(), z.as_ref(), par).as_ref(), p.g);
    let prep = Prepared {
        nq,
        nt,
        nz,
        nz_terms,
        kinds,
        lr,
        acc,
        ahat,
        bp,
        hp,
    };
    timings.push(("assembly", t0.elapsed().as_secs_f64()));

    // ---- null space -------------------------------------------------------------
    let t0 = Instant::now();
    let (basis, null) = nullspace::null_space(&prep, p.b, p.h, o)?;
    timings.push(("null_space", t0.elapsed().as_secs_f64()));
    let dim = basis.ncols();

    // ---- reduction: Nᵀ P N and Nᵀ q matrix-free ----------------------------------
    let t0 = Instant::now();
    let w_of = |v: &[f64]| -> Mat<f64> {
        let av = Mat::from_fn(nu, nt, |u, t| prep.ahat.read(u, t) * v[t]);
        let wl = mm(av.as_ref(), prep.lr.as_ref(), par);
        match &prep.hp {
            None => wl,
            Some(hp) => mm(wl.as_ref(), hp.as_ref(), par),
        }
    };
    let cols: Vec<Vec<f64>> = (0..dim)
        .map(|c| (0..nt).map(|t| basis.read(t, c)).collect())
        .collect();
    let ws: Vec<Mat<f64>> = cols.iter().map(|v| w_of(v)).collect();
    let rgz = mm(rg.as_ref(), z.as_ref(), par);
    let mut pr = Mat::<f64>::zeros(dim, dim);
    let mut qr = vec![0.0; dim];
    for kk in 0..dim {
        let rw = mm(r.as_ref(), ws[kk].as_ref(), par);
        let rwz = mm(rw.as_ref(), z.as_ref(), par);
        for l in 0..=kk {
            let v = fro_dot(ws[l].as_ref(), rwz.as_ref());
            pr.write(l, kk, v);
            pr.write(kk, l, v);
        }
        qr[kk] = fro_dot(ws[kk].as_ref(), rgz.as_ref());
    }
    timings.push(("reduction", t0.elapsed().as_secs_f64()));

    // ---- QP ---------------------------------------------------------------------
    let t0 = Instant::now();
    let (y, qinfo) = qp::solve_bounded(
        pr.as_ref(),
        &qr,
        basis.as_ref(),
        p.s,
        p.lower,
        p.upper,
        o.max_qp_iter,
    )?;
    let g: Vec<f64> = (0..nt)
        .map(|t| (0..dim).map(|c| basis.read(t, c) * y[c]).sum())
        .collect();
    let mut u = u0;
    for a in 0..dim {
        u += 2.0 * qr[a] * y[a];
        for b in 0..dim {
            u += y[a] * pr.read(a, b) * y[b];
        }
    }
    timings.push(("qp", t0.elapsed().as_secs_f64()));

    // ---- checks -----------------------------------------------------------------
    let t0 = Instant::now();
    let w = w_of(&g); // B⁺ F H⁺
    let ga = Mat::from_fn(nu, nz, |i, j| p.g.read(i, j) + w.read(i, j));
    let rga = mm(r.as_ref(), ga.as_ref(), par);
    let u_direct = fro_dot(mm(rga.as_ref(), z.as_ref(), par).as_ref(), ga.as_ref());
    let checks = run_checks(p, &prep, &g, ga.as_ref(), &k, &d, &m, u, u_direct, u0, par);
    timings.push(("checks", t0.elapsed().as_secs_f64()));
    Ok(Outcome {
        g,
        u0,
        u,
        u_direct,
        ga,
        basis,
        null,
        qp: qinfo,
        checks,
        timings,
    })
}

#[allow(clippy::too_many_arguments)]
fn run_checks(
    p: &Problem<'_>,
    prep: &Prepared,
    g: &[f64],
    ga: MatRef<'_, f64>,
    k: &Mat<f64>,
    d: &Mat<f64>,
    m: &Mat<f64>,
    u: f64,
    u_direct: f64,
    u0: f64,
    par: Parallelism<'_>,
) -> Checks {
    let (nq, nt) = (prep.nq, prep.nt);
    let nx = 2 * nq;
    // F = Σ g_t a_t l_tᵀ, built from the non-zeros of a_t.
    let mut f = Mat::<f64>::zeros(nq, nx);
    let mut fscale = 0.0;
    for t in 0..nt {
        if g[t] == 0.0 {
            continue;
        }
        let an: f64 = prep.nz_terms[t]
            .iter()
            .map(|x| x.1 * x.1)
            .sum::<f64>()
            .sqrt();
        let ln = prep.lr.as_ref().row(t).norm_l2();
        fscale += g[t].abs() * an * ln;
        for &(i, v) in &prep.nz_terms[t] {
            for j in 0..nx {
                f.write(i, j, f.read(i, j) + g[t] * v * prep.lr.read(t, j));
            }
        }
    }
    // Feasibility: F − B B⁺ F H⁺ H = 0 (Lemma 1, Eq. 23).
    let bpf = mm(prep.bp.as_ref(), f.as_ref(), par);
    let bbf = mm(p.b, bpf.as_ref(), par);
    let proj = match &prep.hp {
        None => bbf,
        Some(hp) => {
            let t1 = mm(bbf.as_ref(), hp.as_ref(), par);
            mm(t1.as_ref(), p.h, par)
        }
    };
    let cres = Mat::from_fn(nq, nx, |i, j| f.read(i, j) - proj.read(i, j)).norm_l2();
    let constraint_residual = if fscale > 0.0 { cres / fscale } else { 0.0 };
    // Closed loop: (M+ΔM) acc = B Ga H − [K+ΔK  D+ΔD].
    let kp = add(k, &assemble(nq, &prep.nz_terms, &prep.kinds, g, STIFFNESS));
    let dp = add(d, &assemble(nq, &prep.nz_terms, &prep.kinds, g, DAMPING));
    let mp = add(m, &assemble(nq, &prep.nz_terms, &prep.kinds, g, MASS));
    let gah = if prep.hp.is_none() {
        ga.to_owned()
    } else {
        mm(ga, p.h, par)
    };
    let bgah = mm(p.b, gah.as_ref(), par);
    // M' acc: M' from the terms is usually sparse (diagonal for lumped masses): use its non-zeros.
    let mnz: Vec<(usize, usize, f64)> = (0..nq)
        .flat_map(|j| (0..nq).map(move |i| (i, j)))
        .filter_map(|(i, j)| {
            let v = mp.read(i, j);
            (v != 0.0).then_some((i, j, v))
        })
        .collect();
    let macc = if mnz.len() * 10 < nq * nq {
        let mut out = Mat::<f64>::zeros(nq, nx);
        for &(i, j, v) in &mnz {
            for c in 0..nx {
                out.write(i, c, out.read(i, c) + v * prep.acc.read(j, c));
            }
        }
        out
    } else {
        mm(mp.as_ref(), prep.acc.as_ref(), par)
    };
    let mut num = 0.0;
    for j in 0..nx {
        for i in 0..nq {
            let kd = if j < nq {
                kp.read(i, j)
            } else {
                dp.read(i, j - nq)
            };
            let e = bgah.read(i, j) - kd - macc.read(i, j);
            num += e * e;
        }
    }
    let kdn = (kp.norm_l2().powi(2) + dp.norm_l2().powi(2)).sqrt();
    let den = bgah.norm_l2() + kdn + mp.norm_l2() * prep.acc.norm_l2();
    let closed_loop_residual = num.sqrt() / den.max(f64::MIN_POSITIVE);
    let mut bound_violation: f64 = 0.0;
    for t in 0..nt {
        let v = p.s[t] + g[t];
        bound_violation = bound_violation.max(p.lower[t] - v);
        if let Some(up) = p.upper {
            bound_violation = bound_violation.max(v - up[t]);
        }
    }
    let mass_pd = mp.cholesky(Side::Lower).is_ok();
    Checks {
        constraint_residual,
        closed_loop_residual,
        power_mismatch: (u - u_direct).abs() / u0.max(u).max(f64::MIN_POSITIVE),
        bound_violation: bound_violation.max(0.0),
        mass_pd,
    }
}

fn add(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a.read(i, j) + b.read(i, j))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of `n` masses tied to the ground and to each other (springs + dampers).
    fn chain(n: usize) -> (Mat<f64>, Vec<u8>, Vec<f64>) {
        let nt = 3 * n;
        let terms = Mat::from_fn(n, nt, |i, t| {
            let e = t % n; // element index within its kind
            if t < 2 * n {
                if i == e {
                    1.0
                } else if e > 0 && i == e - 1 {
                    -1.0
                } else {
                    0.0
                }
            } else if i == e {
                1.0
            } else {
                0.0
            }
        });
        let kinds = (0..nt).map(|t| (t / n) as u8).collect();
        let s = (0..nt)
            .map(|t| match t / n {
                0 => 1.0 + 0.1 * (t % n) as f64,
                1 => 0.02,
                _ => 1.0 + 0.05 * (t % n) as f64,
            })
            .collect();
        (terms, kinds, s)
    }

    fn problem_solve(n: usize, method: NullMethod) -> Outcome {
        let (terms, kinds, s) = chain(n);
        let b = Mat::from_fn(n, 1, |i, _| if i == n - 1 { 1.0 } else { 0.0 });
        let h = Mat::<f64>::identity(2 * n, 2 * n);
        let g = Mat::from_fn(1, 2 * n, |_, j| {
            if j == n - 1 || j == 2 * n - 1 {
                -0.5
            } else {
                0.0
            }
        });
        let lower: Vec<f64> = s
            .iter()
            .zip(&kinds)
            .map(|(v, &k)| if k == MASS { 0.9 * v } else { 0.3 * v })
            .collect();
        let p = Problem {
            terms: terms.as_ref(),
            kinds: &kinds,
            s: &s,
            lower: &lower,
            upper: None,
            b: b.as_ref(),
            h: h.as_ref(),
            g: g.as_ref(),
            r: None,
            x0: None,
        };
        solve(
            &p,
            &Options {
                nullspace: method,
                ..Default::default()
            },
        )
        .expect("solve")
    }

    #[test]
    fn structured_and_dense_agree_and_checks_pass() {
        let a = problem_solve(6, NullMethod::Structured);
        let b = problem_solve(6, NullMethod::Dense);
        assert_eq!(a.null.dim, b.null.dim);
        assert!(a.null.dim > 0);
        assert!((a.u - b.u).abs() <= 1e-10 * a.u0);
        assert!(a.u < a.u0);
        assert!(a.checks.closed_loop_residual < 1e-12);
        assert!(a.checks.constraint_residual < 1e-12);
        assert!(a.checks.power_mismatch < 1e-10);
        assert!(a.checks.mass_pd);
        assert!(a.qp.stationarity < 1e-10 && a.qp.min_multiplier >= -1e-10);
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let (terms, kinds, s) = chain(3);
        let b = Mat::<f64>::zeros(3, 1); // rank deficient
        let h = Mat::<f64>::identity(6, 6);
        let g = Mat::<f64>::zeros(1, 6);
        let lower = vec![0.0; 9];
        let p = Problem {
            terms: terms.as_ref(),
            kinds: &kinds,
            s: &s,
            lower: &lower,
            upper: None,
            b: b.as_ref(),
            h: h.as_ref(),
            g: g.as_ref(),
            r: None,
            x0: None,
        };
        let e = solve(&p, &Options::default()).err().expect("error");
        assert!(e.msg.starts_with("B:"), "{}", e.msg);
        let short = vec![0.0; 8];
        let p2 = Problem { lower: &short, ..p };
        let e = solve(&p2, &Options::default()).err().expect("error");
        assert!(e.msg.starts_with("lower:"), "{}", e.msg);
    }
}
