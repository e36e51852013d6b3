//! Structure redesign for minimum active control power (paper Sections II–IV): the one
//! pipeline, for every model (lumped, truss, frame) and every size.
//!
//! Given M, D, K, the controller u = G H x and elementary terms (a_t, kind) moved by design
//! variables g through w = T g, find the change that keeps the closed loop exactly and
//! minimises U = trace(R Ga H X Hᵀ Gaᵀ) subject to lower ≤ s + g ≤ upper (paper Eqs. 31–34).
//!
//! Phases, in data-flow order (each timed in [`Outcome::timings`]; none goes back):
//! 1. [`ideal_loop`]: validate, the ideal closed loop, X (Lyapunov, Eq. 30; its Schur form
//!    also proves the loop stable), Y = H X Hᵀ, U0.
//! 2. [`rows`]: the rows l_tᵀ of L, Â = B⁺[a_t], Λ = L H⁺, and the nondimensional frame
//!    ([`units`]: coordinate and time scales, variable scales σ).
//! 3. [`feasible_subspace`]: an orthonormal basis Z of {ĝ : Ê ĝ = 0} ([`subspace`]: the dense
//!    Hadamard Gram or the structured sparse one, chosen from the problem or forced).
//! 4. [`reduce`]: Zᵀ P̂ Z and Zᵀ q̂ — from the explicit Hadamard-assembled P (small problems,
//!    and always for Algorithms 1 and 2, which need the full P and EᵀE) or matrix-free from
//!    W(v) = Â diag(T v) Λ (large problems): (ZᵀPZ)_{lk} = ⟨W(z_l), R W(z_k) Y⟩.
//! 5. the QP: the exact active-set method ([`exact`]) or the paper's Algorithms 1 and 2, on
//!    the same scaled reduced problem, with one KKT certificate ([`certificate`]).
//! 6. [`self_check`]: U recomputed from Ga, the closed loop of the rebuilt M', D', K' with Ga
//!    (in the nondimensional frame, position and velocity blocks each against its own
//!    scale), the bounds, M' ≻ 0. A converged answer that fails raises `NumericalError`
//!    (or, with [`Options::accept_failed`], is returned marked not converged).

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

pub mod algorithm1;
pub mod algorithm2;
pub mod exact;
pub mod law;
pub mod subspace;
pub mod units;

use crate::assembly::{Linking, mm, power_qp};
use crate::check;
use crate::error::{Error, Result};
use crate::lyapunov;
use crate::structure::{
    Kind, Plant, is_identity, pinv_full_column_rank, pinv_full_row_rank, require_spd, term_sum,
};
use faer::{Mat, MatRef, Side};
use std::time::Instant;
pub use subspace::{DEFAULT_RANK_TOL, Strategy};
pub use units::Scales;

/// Problems with at least this many terms take the large-problem strategies under "auto"
/// (structured subspace when B selects coordinates, matrix-free products).
pub const DISPATCH_TERMS: usize = 1000;

/// Rows of Z with norm ≤ this are "this variable cannot change" (Z is orthonormal in ĝ).
pub const ZERO_ROW_TOL: f64 = 1e-10;

/// Default tolerance of the self-check's closed-loop residual (nondimensional, per block).
pub const DEFAULT_CHECK_TOL: f64 = 1e-8;

/// Which solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Exact,
    Algorithm1,
    Algorithm2,
}

impl Method {
    pub fn parse(s: &str) -> Result<Method> {
        match s {
            "exact" => Ok(Method::Exact),
            "algorithm1" => Ok(Method::Algorithm1),
            "algorithm2" => Ok(Method::Algorithm2),
            _ => Err(Error::input(format!(
                "method: must be one of \"exact\", \"algorithm1\", \"algorithm2\", got {s:?}"
            ))),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Algorithm1 => "algorithm1",
            Method::Algorithm2 => "algorithm2",
        }
    }
}

/// How the reduced QP's matrices are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Products {
    /// Explicit below [`DISPATCH_TERMS`] terms or for Algorithms 1 and 2, matrix-free above.
    Auto,
    /// Hadamard assembly of the full P (n_t × n_t), then Zᵀ P Z.
    Explicit,
    /// Zᵀ P Z from W(z_k), never forming P (method "exact" only).
    MatrixFree,
}

impl Products {
    pub fn parse(s: &str) -> Result<Products> {
        match s {
            "auto" => Ok(Products::Auto),
            "explicit" => Ok(Products::Explicit),
            "matrix_free" => Ok(Products::MatrixFree),
            _ => Err(Error::input(format!(
                "products: must be 'auto', 'explicit' or 'matrix_free', got {s:?}"
            ))),
        }
    }
}

/// Solver settings; `Default` holds the documented defaults (defined once, here).
#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Rank tolerance on the eigenvalues of the scaled constraint Gram ÊᵀÊ ([`subspace`]).
    pub rank_tol: f64,
    /// Iteration limit (0 = the method's default).
    pub max_iter: usize,
    /// Algorithm 1: exponent α of the multiplier update.
    pub alpha: f64,
    /// Algorithm 1: stop when max_j |ĝ_j(n+1) − ĝ_j(n)| < eps·max_j |ŝ_j| (scaled variables).
    pub eps: f64,
    /// Algorithm 1 / 2: use the rules exactly as printed (no correction).
    pub printed: bool,
    /// Algorithm 2: first and largest dimensionless penalty ρ (multiplied by 10 each round).
    pub rho0: f64,
    pub rho_max: f64,
    /// Check the ideal closed loop is stable (read off the Schur form of the Lyapunov solve: free).
    pub check_stability: bool,
    /// Feasible-subspace strategy.
    pub subspace: Strategy,
    /// Reduced-QP products.
    pub products: Products,
    /// Tolerance of the self-check's closed-loop residual.
    pub check_tol: f64,
    /// Return an answer that fails its self-check (marked not converged) instead of raising.
    pub accept_failed: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Exact,
            rank_tol: DEFAULT_RANK_TOL,
            max_iter: 0,
            alpha: 1.0,
            eps: 1e-10,
            printed: false,
            rho0: 1e2,
            rho_max: 1e14,
            check_stability: true,
            subspace: Strategy::Auto,
            products: Products::Auto,
            check_tol: DEFAULT_CHECK_TOL,
            accept_failed: false,
        }
    }
}

/// The problem over elementary terms (see module docs).
pub struct Problem<'a> {
    pub m: MatRef<'a, f64>,
    pub d: MatRef<'a, f64>,
    pub k: MatRef<'a, f64>,
    pub b: MatRef<'a, f64>,
    pub h: MatRef<'a, f64>,
    pub g: MatRef<'a, f64>,
    /// n_q × n_t: column t is a_t.
    pub terms: MatRef<'a, f64>,
    pub kinds: Vec<Kind>,
    pub link: Linking,
    /// Current values of the design variables (n_v).
    pub s: Vec<f64>,
    /// Bounds on s + g (−∞ / +∞ for none).
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub r: Option<MatRef<'a, f64>>,
    pub x0: Option<MatRef<'a, f64>>,
    /// Names of the design variables for messages (default "g[i]").
    pub names: Option<Vec<String>>,
}

/// KKT certificate of the returned change (residuals relative, in the scaled variables).
#[derive(Debug, Clone, Default)]
pub struct Kkt {
    /// ‖Zᵀ(P̂ĝ + q̂ − λ̂_l + λ̂_u)‖ / (‖ZᵀP̂ĝ‖ + ‖Zᵀq̂‖).
    pub stationarity: f64,
    /// max bound violation, relative to max(|bound|, |s_j|) (σ_j when both are 0).
    pub bound_violation: f64,
    /// ‖Ê ĝ‖ / ‖ĝ‖ (the scaled closed-loop constraint, Lemma 1); the self-check's
    /// closed-loop residual when ÊᵀÊ was not formed.
    pub equality: f64,
    /// max_j λ̂_j · slack_j / Û0 (dimensionless).
    pub complementarity: f64,
    /// smallest scaled multiplier (must be ≥ 0).
    pub min_multiplier: f64,
    /// multipliers of the lower and upper bounds (units: ½U per unit of the variable).
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
}

/// What a solver returns (in the scaled variables ĝ of the reduced problem).
#[derive(Debug, Clone)]
pub struct Solve {
    pub g: Vec<f64>,
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    /// Û after each iteration (or each penalty round) when the method tracks it.
    pub history: Vec<f64>,
}

/// The self-check of an answer (phase 6).
#[derive(Debug, Clone, Default)]
pub struct Checks {
    /// max over the position and velocity blocks of ‖R̃_blk‖_F / ‖(M' acc)~_blk‖_F with
    /// R = B Ga H − [K' D'] − M' acc in the nondimensional frame (NaN when M' is singular).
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

/// The redesign outcome (user units unless stated).
#[derive(Debug, Clone)]
pub struct Outcome {
    pub method: Method,
    /// Change of the design variables (n_v).
    pub g: Vec<f64>,
    /// Change of the terms, w = T g (n_t).
    pub w: Vec<f64>,
    pub u0: f64,
    /// trace(R Ga Y Gaᵀ) evaluated directly.
    pub u: f64,
    /// The QP's value U0 + 2qᵀg + gᵀPg (agrees with `u` up to rounding).
    pub u_qp: f64,
    pub ga: Mat<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    /// U after each iteration.
    pub history: Vec<f64>,
    /// Basis of the feasible subspace in the user's variables (columns σ∘z_k, not orthonormal).
    pub basis: Mat<f64>,
    /// Whether each design variable can change at all (its row of Z is not zero).
    pub movable: Vec<bool>,
    pub subspace: subspace::Info,
    /// "explicit" or "matrix_free".
    pub products: &'static str,
    pub kkt: Kkt,
    pub checks: Checks,
    /// M' not positive definite (the structure is deleted or a mass vanishes).
    pub degenerate: bool,
    pub degenerate_reason: String,
    pub x: Mat<f64>,
    /// P, q over the design variables (explicit products only).
    pub p: Option<Mat<f64>>,
    pub q: Option<Vec<f64>>,
    /// EᵀE of the nondimensional constraint over the design variables (dense subspace only).
    pub ete: Option<Mat<f64>>,
    pub scales: Scales,
    /// (phase, seconds) in execution order.
    pub timings: Vec<(&'static str, f64)>,
}

/// The full (scaled) QP data over the design variables, when formed explicitly.
pub struct Full {
    pub p: Mat<f64>,
    pub q: Vec<f64>,
    /// ÊᵀÊ (dense subspace strategy only).
    pub ete: Option<Mat<f64>>,
}

/// The reduced problem every solver works on, in the scaled variables ĝ = g/σ with
/// U normalised by U0 (dimensionless; [`units`]).
pub struct Reduced<'a> {
    /// n_v × n_f orthonormal basis of the feasible subspace (ĝ = Z y).
    pub z: MatRef<'a, f64>,
    /// Zᵀ P̂ Z and Zᵀ q̂.
    pub h: Mat<f64>,
    pub c: Vec<f64>,
    /// The full P̂, q̂, ÊᵀÊ (explicit products only).
    pub full: Option<&'a Full>,
    pub s: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub names: &'a [String],
    /// σ: the user's value of variable j is σ_j times its scaled value (for messages).
    pub sigma: &'a [f64],
    /// Û0 (1 unless U0 = 0).
    pub u0: f64,
}

/// One bound as a QP row a_iᵀ y ≥ b_i over y (g = Z y).
#[derive(Debug, Clone, Copy)]
pub struct Bound {
    pub var: usize,
    pub upper: bool,
}

impl Reduced<'_> {
    /// H = ZᵀPZ, c = Zᵀq.
    pub fn hc(&self) -> (Mat<f64>, Vec<f64>) {
        (self.h.clone(), self.c.clone())
    }

    /// The full P̂, q̂, ÊᵀÊ, or an error naming the method that needs them.
    pub fn full(&self, who: &str) -> Result<&Full> {
        self.full.ok_or_else(|| {
            Error::input(format!(
                "products: {who} needs the explicit P and EᵀE (products='explicit')"
            ))
        })
    }

    /// The bound rows (skipping infinite bounds and variables the constraint pins to 0);
    /// errors when a pinned variable's bounds exclude its current value.
    pub fn rows(&self) -> Result<(Mat<f64>, Vec<f64>, Vec<Bound>)> {
        let (nv, nf) = (self.z.nrows(), self.z.ncols());
        let mut list: Vec<Bound> = Vec::new();
        let mut pinned_bad: Vec<String> = Vec::new();
        for j in 0..nv {
            let rn = self.z.row(j).norm_l2();
            for (upper, bound) in [(false, self.lower[j]), (true, self.upper[j])] {
                if !bound.is_finite() {
                    continue;
                }
                if rn <= ZERO_ROW_TOL {
                    let ok = if upper {
                        self.s[j] <= bound
                    } else {
                        self.s[j] >= bound
                    };
                    if !ok {
                        pinned_bad.push(format!(
                            "{} ({} bound {} but the closed-loop constraint allows no change from {})",
                            self.names[j],
                            if upper { "upper" } else { "lower" },
                            bound * self.sigma[j],
                            self.s[j] * self.sigma[j]
                        ));
                    }
                    continue;
                }
                list.push(Bound { var: j, upper });
            }
        }
        if !pinned_bad.is_empty() {
            return Err(Error::infeasible(format!(
                "bounds: no feasible change meets {}",
                pinned_bad.join("; ")
            )));
        }
        let a = Mat::<f64>::from_fn(list.len(), nf, |i, k| {
            let bd = list[i];
            let v = self.z[(bd.var, k)];
            if bd.upper { -v } else { v }
        });
        let b = list
            .iter()
            .map(|bd| {
                if bd.upper {
                    self.s[bd.var] - self.upper[bd.var]
                } else {
                    self.lower[bd.var] - self.s[bd.var]
                }
            })
            .collect();
        Ok((a, b, list))
    }

    /// g = Z y.
    pub fn g_of(&self, y: &[f64]) -> Vec<f64> {
        (0..self.z.nrows())
            .map(|i| (0..self.z.ncols()).map(|k| self.z[(i, k)] * y[k]).sum())
            .collect()
    }

    /// y = Zᵀ g.
    pub fn y_of(&self, g: &[f64]) -> Vec<f64> {
        (0..self.z.ncols())
            .map(|k| (0..self.z.nrows()).map(|i| self.z[(i, k)] * g[i]).sum())
            .collect()
    }

    /// Û0 + 2 q̂ᵀĝ + ĝᵀP̂ĝ (with the full P̂ when formed, else on the subspace).
    pub fn u_of(&self, g: &[f64]) -> f64 {
        let mut u = self.u0;
        match self.full {
            Some(f) => {
                let n = g.len();
                for i in 0..n {
                    u += 2.0 * f.q[i] * g[i];
                    let mut pg = 0.0;
                    for j in 0..n {
                        pg += f.p[(i, j)] * g[j];
                    }
                    u += g[i] * pg;
                }
            }
            None => {
                let y = self.y_of(g);
                let nf = y.len();
                for a in 0..nf {
                    u += 2.0 * self.c[a] * y[a];
                    for b in 0..nf {
                        u += y[a] * self.h[(a, b)] * y[b];
                    }
                }
            }
        }
        u
    }

    /// Human-readable list of conflicting bounds (scaled values: the names identify them).
    pub fn describe(&self, bounds: &[Bound]) -> String {
        bounds
            .iter()
            .map(|bd| {
                let j = bd.var;
                let sg = self.sigma[j];
                let (now, lo, up) = (self.s[j] * sg, self.lower[j] * sg, self.upper[j] * sg);
                if bd.upper {
                    format!("{} <= {up} (now {now})", self.names[j])
                } else {
                    format!("{} >= {lo} (now {now})", self.names[j])
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A feasible starting y (phase 1) or an InfeasibleError naming the conflicting bounds.
    pub fn feasible_start(
        &self,
        a: MatRef<'_, f64>,
        b: &[f64],
        list: &[Bound],
    ) -> Result<Vec<f64>> {
        let max_iter = 50 * (a.nrows() + a.ncols() + 10);
        match exact::phase1(a, b, max_iter)? {
            Ok(y) => Ok(y),
            Err(conf) => {
                let bl: Vec<Bound> = conf.iter().map(|&i| list[i]).collect();
                Err(Error::infeasible(format!(
                    "bounds: no change that keeps the closed loop meets them all; these conflict: {}",
                    self.describe(&bl)
                )))
            }
        }
    }
}

fn check_vec(name: &str, v: &[f64], n: usize, allow_inf: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::input(format!(
            "{name}: expected length {n}, found {}",
            v.len()
        )));
    }
    for (i, &x) in v.iter().enumerate() {
        if x.is_nan() || (!allow_inf && !x.is_finite()) {
            return Err(Error::input(format!(
                "{name}: entry {i} is not finite ({x})"
            )));
        }
    }
    Ok(())
}

/// Validate the problem and return the plant and names.
fn validate(p: &Problem<'_>, o: &Options) -> Result<(Plant, Vec<String>)> {
    let plant = Plant::new(p.m, p.d, p.k, p.b, p.h, p.g)?;
    let nq = plant.nq;
    check::shape("terms", p.terms, Some(nq), None)?;
    check::finite("terms", p.terms)?;
    let nt = p.terms.ncols();
    if p.kinds.len() != nt {
        return Err(Error::input(format!(
            "kinds: expected {nt} kinds (one per column of terms), found {}",
            p.kinds.len()
        )));
    }
    if p.link.n_terms != nt {
        return Err(Error::input(format!(
            "T: expected {nt} rows (one per term), found {}",
            p.link.n_terms
        )));
    }
    let nv = p.link.n_vars;
    for &(t, v, x) in &p.link.entries {
        if t >= nt || v >= nv || !x.is_finite() {
            return Err(Error::input(format!(
                "T: entry ({t}, {v}) = {x} is out of range or not finite"
            )));
        }
    }
    check_vec("s", &p.s, nv, false)?;
    check_vec("lower", &p.lower, nv, true)?;
    check_vec("upper", &p.upper, nv, true)?;
    let names: Vec<String> = match &p.names {
        Some(n) if n.len() == nv => n.clone(),
        Some(n) => {
            return Err(Error::input(format!(
                "names: expected {nv} names, found {}",
                n.len()
            )));
        }
        None => (0..nv).map(|i| format!("g[{i}]")).collect(),
    };
    for j in 0..nv {
        if p.lower[j] > p.upper[j] {
            return Err(Error::input(format!(
                "lower: lower bound of {} ({}) exceeds its upper bound ({})",
                names[j], p.lower[j], p.upper[j]
            )));
        }
        if p.lower[j] == f64::INFINITY || p.upper[j] == f64::NEG_INFINITY {
            return Err(Error::input(format!(
                "lower/upper: bounds of {} exclude every value",
                names[j]
            )));
        }
    }
    let nu = p.b.ncols();
    if let Some(r) = p.r {
        check::shape("R", r, Some(nu), Some(nu))?;
        require_spd("R", r)?;
    }
    if let Some(x0) = p.x0 {
        check::shape("X0", x0, Some(2 * nq), Some(2 * nq))?;
        check::finite("X0", x0)?;
        check::symmetric("X0", x0)?;
    }
    if !(o.check_tol > 0.0 && o.check_tol < 1.0) {
        return Err(Error::input(format!(
            "check_tol: must lie in (0, 1), got {}",
            o.check_tol
        )));
    }
    Ok((plant, names))
}

fn fro_dot(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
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
    /// The frame's coordinate scales S and frequency ω_c ([`units`]), computed once here.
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
    let x0 = match p.x0 {
        Some(x0) => x0.to_owned(),
        None => plant.default_x0(),
    };
    // Solve in the nondimensional frame x̃ = T_x x (units.rs): Ãcl = T_x Acl T_x⁻¹ is
    // balanced whatever the units of time and of each coordinate, so X = T_x⁻¹ X̃ T_x⁻ᵀ is
    // as accurate in SI as in unit-sized data.
    let (coord, omega) = Scales::frame(plant.m.as_ref(), plant.acc.as_ref());
    let nx = 2 * plant.nq;
    let tx: Vec<f64> = (0..nx)
        .map(|j| 1.0 / Scales::state_factor(&coord, omega, j))
        .collect();
    let acl_t = Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * plant.acl[(i, j)] / tx[j]);
    let x0_t = Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * x0[(i, j)] * tx[j]);
    let xt = if let Some(xk) = known {
        check::shape("reuse X", xk, Some(nx), Some(nx))?;
        check::finite("reuse X", xk)?;
        check::symmetric("reuse X", xk)?;
        let xt = Mat::<f64>::from_fn(nx, nx, |i, j| tx[i] * xk[(i, j)] * tx[j]);
        let par = lyapunov::default_parallelism();
        let res = lyapunov::residual_sym(acl_t.as_ref(), xt.as_ref(), x0_t.as_ref(), par);
        if !(res <= lyapunov::RESIDUAL_TOL) {
            return Err(Error::input(format!(
                "reuse: the given X does not solve the Lyapunov equation of this ideal closed loop (relative residual {res:.2e} > {:.0e}): it belongs to a different M, D, K, B, G, H or X0",
                lyapunov::RESIDUAL_TOL
            )));
        }
        xt
    } else if o.check_stability {
        lyapunov::lyap_stable(
            acl_t.as_ref(),
            x0_t.as_ref(),
            "the ideal closed loop A + B·G·H",
            |abscissa| {
                format!(
                    "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
                )
            },
        )?
    } else {
        lyapunov::lyap(acl_t.as_ref(), x0_t.as_ref())?
    };
    drop(acl_t);
    drop(x0_t);
    let mut x = Mat::<f64>::from_fn(nx, nx, |i, j| xt[(i, j)] / (tx[i] * tx[j]));
    drop(xt);
    drop(x0);
    crate::structure::symmetrize(&mut x);
    let r = match p.r {
        Some(r) => r.to_owned(),
        None => Mat::<f64>::identity(p.b.ncols(), p.b.ncols()),
    };
    let (bp, _) = pinv_full_column_rank("B", p.b)?;
    let h_id = is_identity(p.h);
    let (hp, y) = if h_id {
        (None, None)
    } else {
        let (hp, _) = pinv_full_row_rank("H", p.h)?;
        let hx = mm(p.h, x.as_ref());
        let mut y = mm(hx.as_ref(), p.h.transpose());
        crate::structure::symmetrize(&mut y);
        (Some(hp), Some(y))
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

/// Phase 2: rows of L and the nondimensional frame.
pub struct Rows {
    /// l_tᵀ (n_t × n_x), user units.
    pub lr: Mat<f64>,
    /// Â = B⁺[a_t] (n_u × n_t).
    pub ahat: Mat<f64>,
    /// Λ = L H⁺ (n_t × n_z); None when H = I (then Λ = L).
    lam: Option<Mat<f64>>,
    /// Non-zeros of each ã_t.
    pub nz_terms: Vec<Vec<(usize, f64)>>,
    /// ã = S⁻¹a (n_q × n_t) and l̃ = l T_x⁻¹/ω_c² (n_t × n_x).
    pub at: Mat<f64>,
    pub lt: Mat<f64>,
    pub scales: Scales,
}

impl Rows {
    pub fn lam(&self) -> MatRef<'_, f64> {
        self.lam.as_ref().unwrap_or(&self.lr).as_ref()
    }
}

/// Phase 2: l_t, Â, Λ and the scales (coordinates, time, design variables).
pub fn rows(p: &Problem<'_>, ideal: &Ideal) -> Rows {
    let plant = &ideal.plant;
    let lr = plant.term_rows(p.terms, &p.kinds);
    let ahat = mm(ideal.bp.as_ref(), p.terms);
    let lam = ideal.hp.as_ref().map(|hp| mm(lr.as_ref(), hp.as_ref()));
    let (coord, omega) = (ideal.coord.clone(), ideal.omega);
    let at = units::scale_terms(p.terms, &coord);
    let lt = units::scale_state_rows(lr.as_ref(), &coord, omega);
    let nz_terms: Vec<Vec<(usize, f64)>> = (0..at.ncols())
        .map(|t| {
            (0..at.nrows())
                .filter_map(|i| {
                    let v = at[(i, t)];
                    (v != 0.0).then_some((i, v))
                })
                .collect()
        })
        .collect();
    let var = Scales::variables(&nz_terms, lt.as_ref(), &p.link, &p.s);
    Rows {
        lr,
        ahat,
        lam,
        nz_terms,
        at,
        lt,
        scales: Scales { coord, omega, var },
    }
}

/// Phase 3: the feasible subspace in the scaled variables ([`subspace`]).
pub fn feasible_subspace(p: &Problem<'_>, rows: &Rows, o: &Options) -> Result<subspace::Subspace> {
    let sc = &rows.scales;
    let nq = p.b.nrows();
    let bt = Mat::from_fn(nq, p.b.ncols(), |i, j| p.b[(i, j)] / sc.coord[i]);
    let (_, ub) = pinv_full_column_rank("B", bt.as_ref())?;
    let vh = if p.h.nrows() < p.h.ncols() {
        let ht = units::scale_state_rows(p.h, &sc.coord, sc.omega);
        Some(pinv_full_row_rank("H", ht.as_ref())?.1)
    } else {
        None
    };
    let selection = subspace::coordinate_selection(p.b);
    let nt = p.terms.ncols();
    let strategy = match o.subspace {
        Strategy::Auto => {
            if o.method == Method::Exact && nt >= DISPATCH_TERMS && selection.is_some() {
                Strategy::Structured
            } else {
                Strategy::Dense
            }
        }
        s => s,
    };
    if strategy == Strategy::Structured && o.method != Method::Exact {
        return Err(Error::input(format!(
            "subspace: {} needs the dense EᵀE (subspace='dense' or 'auto')",
            o.method.name()
        )));
    }
    let inp = subspace::Input {
        at: rows.at.as_ref(),
        nz_terms: &rows.nz_terms,
        kinds: &p.kinds,
        lt: rows.lt.as_ref(),
        ub: ub.as_ref(),
        selection: selection.as_deref(),
        vh: vh.as_ref().map(|v| v.as_ref()),
        link: &p.link,
        sigma: &sc.var,
    };
    subspace::feasible(&inp, strategy, o.rank_tol, crate::assembly::par())
}

/// Phase 4 output: Zᵀ P̂ Z, Zᵀ q̂, the full data when explicit, and the normalisation.
pub struct Products4 {
    pub h: Mat<f64>,
    pub c: Vec<f64>,
    pub full: Option<Full>,
    /// P, q in user units (explicit only).
    pub p_user: Option<(Mat<f64>, Vec<f64>)>,
    /// U is divided by this (U0, or 1 when U0 = 0).
    pub u_ref: f64,
    pub name: &'static str,
}

/// W(v) = Â diag(T v) Λ (n_u × n_z) for a change v of the design variables (user units).
/// W_k = Â diag(T v_k) Λ for every direction v_k (the rows of one stacked product).
///
/// One GEMM for all directions, with only the terms some direction moves: Λ (n_t × n_z)
/// is read once, not once per direction (a GEMM with 3 rows per direction would repack it
/// every time).
fn w_of_all(p: &Problem<'_>, rows: &Rows, vs: &[Vec<f64>]) -> Vec<Mat<f64>> {
    let nu = rows.ahat.nrows();
    let ws: Vec<Vec<f64>> = vs.iter().map(|v| p.link.apply(v)).collect();
    let nt = ws.first().map_or(0, |w| w.len());
    let moved: Vec<usize> = (0..nt)
        .filter(|&t| ws.iter().any(|w| w[t] != 0.0))
        .collect();
    let lam = rows.lam();
    let aw = Mat::<f64>::from_fn(nu * ws.len(), moved.len(), |r, k| {
        let (dir, i) = (r / nu, r % nu);
        rows.ahat[(i, moved[k])] * ws[dir][moved[k]]
    });
    let lam_moved = Mat::<f64>::from_fn(moved.len(), lam.ncols(), |k, j| lam[(moved[k], j)]);
    let all = mm(aw.as_ref(), lam_moved.as_ref());
    (0..ws.len())
        .map(|dir| all.as_ref().subrows(dir * nu, nu).to_owned())
        .collect()
}

/// Phase 4: the reduced QP (explicit or matrix-free products), scaled (module docs).
pub fn reduce(
    p: &Problem<'_>,
    ideal: &Ideal,
    rows: &Rows,
    sub: &mut subspace::Subspace,
    o: &Options,
) -> Result<Products4> {
    let nt = p.terms.ncols();
    let products = match o.products {
        Products::Auto => {
            if o.method != Method::Exact || nt < DISPATCH_TERMS {
                Products::Explicit
            } else {
                Products::MatrixFree
            }
        }
        x => x,
    };
    if products == Products::MatrixFree && o.method != Method::Exact {
        return Err(Error::input(format!(
            "products: {} needs the explicit P (products='explicit' or 'auto')",
            o.method.name()
        )));
    }
    let u_ref = if ideal.u0.is_finite() && ideal.u0 > 0.0 {
        ideal.u0
    } else {
        1.0
    };
    let sg = &rows.scales.var;
    let z = sub.z.as_ref();
    let (nv, nf) = (z.nrows(), z.ncols());
    match products {
        Products::MatrixFree => {
            let vs: Vec<Vec<f64>> = (0..nf)
                .map(|k| (0..nv).map(|j| sg[j] * z[(j, k)]).collect())
                .collect();
            let ws = w_of_all(p, rows, &vs);
            // [R G; R W_1; …; R W_f] · Y in one product (Y is read once, not f + 1 times).
            let nu = p.g.nrows();
            let r = ideal.r.as_ref();
            let rg = mm(r, p.g);
            let rws: Vec<Mat<f64>> = ws.iter().map(|w| mm(r, w.as_ref())).collect();
            let stacked = Mat::<f64>::from_fn(nu * (nf + 1), p.g.ncols(), |i, j| {
                let (blk, row) = (i / nu, i % nu);
                if blk == 0 {
                    rg[(row, j)]
                } else {
                    rws[blk - 1][(row, j)]
                }
            });
            let sy = mm(stacked.as_ref(), ideal.y());
            let block = |b: usize| sy.as_ref().subrows(b * nu, nu);
            let mut h = Mat::<f64>::zeros(nf, nf);
            let mut c = vec![0.0; nf];
            for k in 0..nf {
                for l in 0..=k {
                    let v = fro_dot(ws[l].as_ref(), block(k + 1)) / u_ref;
                    h[(l, k)] = v;
                    h[(k, l)] = v;
                }
                c[k] = fro_dot(ws[k].as_ref(), block(0)) / u_ref;
            }
            Ok(Products4 {
                h,
                c,
                full: None,
                p_user: None,
                u_ref,
                name: "matrix_free",
            })
        }
        _ => {
            let qp = power_qp(
                rows.ahat.as_ref(),
                rows.lam(),
                ideal.y(),
                ideal.r.as_ref(),
                p.g,
            );
            let pv = p.link.congruence(qp.p.as_ref());
            drop(qp.p);
            let qv = p.link.apply_t(&qp.q);
            let ph = Mat::<f64>::from_fn(nv, nv, |i, j| sg[i] * pv[(i, j)] * sg[j] / u_ref);
            let qh: Vec<f64> = (0..nv).map(|i| sg[i] * qv[i] / u_ref).collect();
            let pz = mm(ph.as_ref(), z);
            let mut h = mm(z.transpose(), pz.as_ref());
            crate::structure::symmetrize(&mut h);
            let c: Vec<f64> = (0..nf)
                .map(|k| (0..nv).map(|i| z[(i, k)] * qh[i]).sum())
                .collect();
            let ete = sub.ete.take();
            Ok(Products4 {
                h,
                c,
                full: Some(Full { p: ph, q: qh, ete }),
                p_user: Some((pv, qv)),
                u_ref,
                name: "explicit",
            })
        }
    }
}

/// KKT residuals of a solver's answer, in the scaled variables ([`Kkt`]).
pub fn certificate(red: &Reduced<'_>, sol: &Solve) -> Kkt {
    let nv = red.s.len();
    let z = red.z;
    let nf = z.ncols();
    let g = &sol.g;
    let proj = |v: &[f64]| -> Vec<f64> {
        (0..nf)
            .map(|k| (0..nv).map(|i| z[(i, k)] * v[i]).sum())
            .collect()
    };
    // Zᵀ P̂ ĝ: from the full P̂ when formed (Algorithm 2's iterates may leave the subspace),
    // else H y.
    let zpg: Vec<f64> = match red.full {
        Some(f) => {
            let pg: Vec<f64> = (0..nv)
                .map(|i| (0..nv).map(|j| f.p[(i, j)] * g[j]).sum())
                .collect();
            proj(&pg)
        }
        None => {
            let y = red.y_of(g);
            (0..nf)
                .map(|a| (0..nf).map(|b| red.h[(a, b)] * y[b]).sum())
                .collect()
        }
    };
    let zq = &red.c;
    let lamv: Vec<f64> = (0..nv)
        .map(|i| sol.lambda_lower[i] - sol.lambda_upper[i])
        .collect();
    let zl = proj(&lamv);
    let res: f64 = (0..nf)
        .map(|k| (zpg[k] + zq[k] - zl[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let nrm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let den = nrm(&zpg) + nrm(zq) + f64::MIN_POSITIVE;
    let mut viol = 0.0f64;
    let mut comp = 0.0f64;
    let mut minl = f64::INFINITY;
    for j in 0..nv {
        let v = red.s[j] + g[j];
        let scale = |b: f64| {
            b.abs()
                .max(red.s[j].abs())
                .max(if b == 0.0 { 1.0 } else { 0.0 })
        };
        if red.lower[j].is_finite() {
            let slack = v - red.lower[j];
            viol = viol.max((-slack) / scale(red.lower[j]));
            comp = comp.max((sol.lambda_lower[j] * slack).abs());
            minl = minl.min(sol.lambda_lower[j]);
        }
        if red.upper[j].is_finite() {
            let slack = red.upper[j] - v;
            viol = viol.max((-slack) / scale(red.upper[j]));
            comp = comp.max((sol.lambda_upper[j] * slack).abs());
            minl = minl.min(sol.lambda_upper[j]);
        }
    }
    let equality = match red.full.and_then(|f| f.ete.as_ref()) {
        Some(ete) => {
            let eg: f64 = (0..nv)
                .map(|i| g[i] * (0..nv).map(|j| ete[(i, j)] * g[j]).sum::<f64>())
                .sum();
            let gn = nrm(g);
            if gn > 0.0 {
                eg.max(0.0).sqrt() / gn
            } else {
                0.0
            }
        }
        None => f64::NAN,
    };
    Kkt {
        stationarity: res / den,
        bound_violation: viol.max(0.0),
        equality,
        complementarity: comp / red.u0.abs().max(f64::MIN_POSITIVE),
        min_multiplier: if minl.is_finite() { minl } else { 0.0 },
        lambda_lower: sol.lambda_lower.clone(),
        lambda_upper: sol.lambda_upper.clone(),
    }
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
    let nx = 2 * nq;
    let mut out = Checks {
        tol,
        ..Default::default()
    };
    let m2 = &plant.m + term_sum(p.terms, &p.kinds, w, Kind::Mass);
    let d2 = &plant.d + term_sum(p.terms, &p.kinds, w, Kind::Damping);
    let k2 = &plant.k + term_sum(p.terms, &p.kinds, w, Kind::Stiffness);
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
    // R = B Ga H − [K' D'] − M' acc, nondimensional, per block.
    let gah = mm(ga, p.h);
    let bgah = mm(p.b, gah.as_ref());
    let macc = mm(m2.as_ref(), plant.acc.as_ref());
    let mut num = [0.0f64; 2];
    let mut den = [0.0f64; 2];
    for j in 0..nx {
        let cj = Scales::state_factor(&sc.coord, sc.omega, j);
        let blk = usize::from(j >= nq);
        for i in 0..nq {
            let kd = if j < nq { k2[(i, j)] } else { d2[(i, j - nq)] };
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
        block(0).max(block(1))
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

/// Estimated peak working memory of [`redesign`] in bytes: the Lyapunov solve and the
/// ideal loop (≈ 16 n_x² doubles), the rows of L in user and scaled units (3 n_t n_x), and
/// the explicit products or the dense subspace when they are used (≈ 4 n_t² + 3 n_v²).
pub fn working_memory(p: &Problem<'_>, o: &Options) -> f64 {
    let nq = p.m.nrows() as f64;
    let nx = 2.0 * nq;
    let nt = p.terms.ncols() as f64;
    let nv = p.link.n_vars as f64;
    let big = p.terms.ncols() >= DISPATCH_TERMS && o.method == Method::Exact;
    let explicit = match o.products {
        Products::Explicit => true,
        Products::MatrixFree => false,
        Products::Auto => !big,
    };
    let dense = match o.subspace {
        Strategy::Dense => true,
        Strategy::Structured => false,
        Strategy::Auto => !big || subspace::coordinate_selection(p.b).is_none(),
    };
    let mut doubles = 16.0 * nx * nx + 3.0 * nt * nx;
    if explicit || dense {
        doubles += 4.0 * nt * nt + 3.0 * nv * nv;
    }
    8.0 * doubles
}

/// Redesign: the whole pipeline of the module docs.
pub fn redesign(p: &Problem<'_>, o: &Options) -> Result<Outcome> {
    redesign_with(p, o, None)
}

/// [`redesign`] with the X of an earlier solve of the same closed loop ([`ideal_loop_with`]).
pub fn redesign_with(
    p: &Problem<'_>,
    o: &Options,
    known_x: Option<MatRef<'_, f64>>,
) -> Result<Outcome> {
    let mut timings: Vec<(&'static str, f64)> = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &'static str, timings: &mut Vec<(&'static str, f64)>| {
        timings.push((name, clock.elapsed().as_secs_f64()));
        clock = Instant::now();
        crate::guard::check()
    };
    crate::guard::require("redesign", working_memory(p, o))?;
    let ideal = ideal_loop_with(p, o, known_x)?;
    lap("ideal_loop", &mut timings)?;
    let rows = rows(p, &ideal);
    lap("rows", &mut timings)?;
    let mut sub = feasible_subspace(p, &rows, o)?;
    lap("subspace", &mut timings)?;
    let prod = reduce(p, &ideal, &rows, &mut sub, o)?;
    lap("reduce", &mut timings)?;
    let sg = rows.scales.var.clone();
    let nv = sg.len();
    let scaled = |v: &[f64]| -> Vec<f64> { (0..nv).map(|j| v[j] / sg[j]).collect() };
    let red = Reduced {
        z: sub.z.as_ref(),
        h: prod.h.clone(),
        c: prod.c.clone(),
        full: prod.full.as_ref(),
        s: scaled(&p.s),
        lower: scaled(&p.lower),
        upper: scaled(&p.upper),
        names: &ideal.names,
        sigma: &sg,
        u0: ideal.u0 / prod.u_ref,
    };
    let sol = match o.method {
        Method::Exact => exact::solve(&red, o)?,
        Method::Algorithm1 => algorithm1::solve(&red, o)?,
        Method::Algorithm2 => algorithm2::solve(&red, o)?,
    };
    let mut kkt = certificate(&red, &sol);
    let u_qp = prod.u_ref * red.u_of(&sol.g);
    lap("qp", &mut timings)?;
    // back to user units: g = σ ĝ, λ = λ̂ U_ref / σ
    // variables the constraint pins (zero rows of Z) get exactly 0, not rounding noise
    let z = sub.z.as_ref();
    let movable: Vec<bool> = (0..nv).map(|j| z.row(j).norm_l2() > ZERO_ROW_TOL).collect();
    let g: Vec<f64> = (0..nv)
        .map(|j| if movable[j] { sg[j] * sol.g[j] } else { 0.0 })
        .collect();
    for j in 0..nv {
        kkt.lambda_lower[j] *= prod.u_ref / sg[j];
        kkt.lambda_upper[j] *= prod.u_ref / sg[j];
    }
    let w = p.link.apply(&g);
    // Ga = G + Â diag(w) Λ   (paper Eq. 24)
    let ga = p.g.to_owned() + &w_of_all(p, &rows, std::slice::from_ref(&g))[0];
    let rga = mm(ideal.r.as_ref(), ga.as_ref());
    let u = fro_dot(mm(rga.as_ref(), ideal.y()).as_ref(), ga.as_ref());
    let checks = self_check(p, &ideal, &rows, &g, &w, ga.as_ref(), u, u_qp, o.check_tol);
    if kkt.equality.is_nan() {
        kkt.equality = checks.closed_loop_residual;
    }
    lap("check", &mut timings)?;
    let degenerate = !(checks.mass_min_pivot > 1e-10);
    let reason = if degenerate {
        format!(
            "the redesigned mass matrix M' is singular or indefinite (smallest Cholesky pivot {:.3e} of S⁻¹M'S⁻¹, unit for M): the structure is deleted or a mass vanishes (the uniform-scaling direction g = -s, DESIGN.md §3). Bound at least one mass away from zero.",
            checks.mass_min_pivot
        )
    } else {
        String::new()
    };
    let mut converged = sol.converged;
    let mut message = sol.message.clone();
    if sol.converged && !degenerate && !checks.passed {
        let what = checks.failures.join("; ");
        if !o.accept_failed {
            return Err(Error::numerical(format!(
                "redesign ({}): the answer failed its self-check: {what} (feasible subspace of dimension {}, rank gap {:.2e}; accept_failed=True returns it marked failed)",
                o.method.name(),
                sub.info.dim,
                sub.info.gap()
            )));
        }
        converged = false;
        message = format!("FAILED self-check: {what} (solver: {message})");
    }
    let basis = Mat::from_fn(nv, z.ncols(), |i, k| sg[i] * z[(i, k)]);
    let ete_user = prod
        .full
        .as_ref()
        .and_then(|f| f.ete.as_ref())
        .map(|e| Mat::<f64>::from_fn(nv, nv, |i, j| e[(i, j)] / (sg[i] * sg[j])));
    let (p_user, q_user) = match prod.p_user {
        Some((pp, qq)) => (Some(pp), Some(qq)),
        None => (None, None),
    };
    Ok(Outcome {
        method: o.method,
        g,
        w,
        u0: ideal.u0,
        u,
        u_qp,
        ga,
        iterations: sol.iterations,
        converged,
        message,
        history: sol.history.iter().map(|x| x * prod.u_ref).collect(),
        basis,
        movable,
        subspace: sub.info.clone(),
        products: prod.name,
        kkt,
        checks,
        degenerate,
        degenerate_reason: reason,
        x: ideal.x,
        p: p_user,
        q: q_user,
        ete: ete_user,
        scales: rows.scales,
        timings,
    })
}

/// Keep `assembly` reachable for the doc links.
pub use crate::assembly::PowerQp;

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's Examples 1 and 2 (Sec. V), lumped: terms = columns of Bk, Bd, Bm.
    fn example(lower_m: [f64; 3], method: Method) -> Outcome {
        example_scaled(lower_m, method, 1.0)
    }

    /// The example with time rescaled by τ: k·τ², d·τ, G's position columns ·τ², velocity ·τ.
    fn example_scaled(lower_m: [f64; 3], method: Method, tau: f64) -> Outcome {
        let bk = [
            [1.0, 0.0, 0.0, 1.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, -1.0, 0.0, -1.0],
            [0.0, 0.0, 1.0, 0.0, 1.0, 1.0],
        ];
        let k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0].map(|v| v * tau * tau);
        let d = [0.42, 0.22, 1.04, 0.01, 0.03, 0.01].map(|v| v * tau);
        let m = [4.0, 2.0, 10.0];
        let terms = Mat::<f64>::from_fn(3, 15, |i, t| {
            if t < 6 {
                bk[i][t]
            } else if t < 12 {
                bk[i][t - 6]
            } else if i == t - 12 {
                1.0
            } else {
                0.0
            }
        });
        let kinds: Vec<Kind> = (0..15)
            .map(|t| {
                if t < 6 {
                    Kind::Stiffness
                } else if t < 12 {
                    Kind::Damping
                } else {
                    Kind::Mass
                }
            })
            .collect();
        let s: Vec<f64> = k.iter().chain(d.iter()).chain(m.iter()).cloned().collect();
        let mm_ = term_sum(terms.as_ref(), &kinds, &s, Kind::Mass);
        let dd = term_sum(terms.as_ref(), &kinds, &s, Kind::Damping);
        let kk = term_sum(terms.as_ref(), &kinds, &s, Kind::Stiffness);
        let b = Mat::<f64>::from_fn(3, 2, |i, j| if i == j + 1 { 1.0 } else { 0.0 });
        let h = Mat::<f64>::identity(6, 6);
        let gv = [
            [0.0766, -0.1368, -0.1888, -0.0813, -1.0269, -0.1964],
            [0.0845, 0.0062, -0.1701, -0.0454, -0.0393, -1.2739],
        ];
        let g = Mat::<f64>::from_fn(2, 6, |i, j| gv[i][j] * if j < 3 { tau * tau } else { tau });
        let mut lower = vec![0.0; 15];
        lower[12..].copy_from_slice(&lower_m);
        let p = Problem {
            m: mm_.as_ref(),
            d: dd.as_ref(),
            k: kk.as_ref(),
            b: b.as_ref(),
            h: h.as_ref(),
            g: g.as_ref(),
            terms: terms.as_ref(),
            kinds,
            link: Linking::identity(15),
            s,
            lower,
            upper: vec![f64::INFINITY; 15],
            r: None,
            x0: None,
            names: None,
        };
        let o = Options {
            method,
            ..Options::default()
        };
        redesign(&p, &o).unwrap()
    }

    #[test]
    fn example1_and_2_all_methods() {
        let want1 = [
            -0.9701, -0.8903, -1.9518, -0.4850, -1.4551, -0.5213, -0.2037, 0.4102, 0.1038, -0.0049,
            -0.0146, -0.0100, -1.9401, -0.9848, -5.000,
        ];
        let want2 = [
            0.0599, 0.2194, 0.0965, 0.0299, 0.0898, -0.0426, 0.0126, 1.0405, 1.2476, 0.0003,
            0.0009, -0.0100, 0.1197, 0.0304, 0.0,
        ];
        for method in [Method::Exact, Method::Algorithm1, Method::Algorithm2] {
            let e1 = example([0.0, 0.0, 5.0], method);
            assert!((e1.u0 - 0.2792).abs() < 5e-5, "U0 {}", e1.u0);
            assert!((e1.u - 8.03e-4).abs() < 5e-7, "{method:?} U {}", e1.u);
            for (i, w) in want1.iter().enumerate() {
                assert!(
                    (e1.g[i] - w).abs() <= 2e-4,
                    "{method:?} ex1 g[{i}] {} vs {w}",
                    e1.g[i]
                );
            }
            assert!(
                e1.checks.closed_loop_residual < 1e-9,
                "{}",
                e1.checks.closed_loop_residual
            );
            assert!(e1.converged, "{}", e1.message);
            let e2 = example([4.0, 2.0, 10.0], method);
            assert!((e2.u - 0.0032).abs() < 5e-5, "U {}", e2.u);
            for (i, w) in want2.iter().enumerate() {
                assert!(
                    (e2.g[i] - w).abs() <= 2e-4,
                    "{method:?} ex2 g[{i}] {} vs {w}",
                    e2.g[i]
                );
            }
            if method == Method::Exact {
                assert!(e1.kkt.stationarity < 1e-10 && e1.kkt.min_multiplier >= 0.0);
                assert!((e1.u - e1.u_qp).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn example1_is_invariant_to_the_unit_of_time() {
        let base = example([0.0, 0.0, 5.0], Method::Exact);
        let red = 1.0 - base.u / base.u0;
        for tau in [1e-3, 1e3] {
            for method in [Method::Exact, Method::Algorithm1, Method::Algorithm2] {
                let e = example_scaled([0.0, 0.0, 5.0], method, tau);
                let r = 1.0 - e.u / e.u0;
                assert!((r - red).abs() < 1e-8, "{method:?} tau {tau}: {r} vs {red}");
                assert_eq!(e.subspace.dim, base.subspace.dim);
                assert!(e.converged && e.checks.passed, "{}", e.message);
                // Δk scales like k (τ²), Δm not at all
                assert!((e.g[0] / (tau * tau) - base.g[0]).abs() < 1e-6);
                assert!((e.g[14] - base.g[14]).abs() < 1e-6);
            }
        }
    }
}
