//! Structure redesign for minimum active control power (paper Sections II–IV).
//!
//! Given M, D, K, the controller u = G H x and elementary terms (a_t, kind) moved by design
//! variables g through w = T g, find the change that keeps the closed loop exactly and
//! minimises U = trace(R Ga H X Hᵀ Gaᵀ) subject to lower ≤ s + g ≤ upper (paper Eqs. 31–34).
//! Three methods: the exact optimum ([`exact`]), Algorithm 1 ([`algorithm1`]) and
//! Algorithm 2 ([`algorithm2`]). Every outcome carries a KKT certificate and the
//! closed-loop residual of the redesigned structure.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

pub mod algorithm1;
pub mod algorithm2;
pub mod exact;

use crate::assembly::{self, constraint_gram, mm, power_qp, Linking};
use crate::check;
use crate::error::{Error, Result};
use crate::lyapunov;
use crate::structure::{
    closed_loop, pinv_full_column_rank, pinv_full_row_rank, require_spd, term_sum, Kind, Plant,
};
use faer::prelude::*;
use faer::{Mat, MatRef, Side};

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

/// Solver settings; `Default` holds the documented defaults (defined once, here).
#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Relative rank tolerance of the scaled constraint Gram matrix (exact::DEFAULT_RANK_TOL).
    pub rank_tol: f64,
    /// Iteration limit (0 = the method's default).
    pub max_iter: usize,
    /// Algorithm 1: exponent α of the multiplier update.
    pub alpha: f64,
    /// Algorithm 1: stop when max_j |g_j(n+1) − g_j(n)| < eps·max_j |s_j|.
    pub eps: f64,
    /// Algorithm 1 / 2: use the rules exactly as printed (no correction).
    pub printed: bool,
    /// Algorithm 2: first and largest dimensionless penalty ρ (multiplied by 10 each round).
    pub rho0: f64,
    pub rho_max: f64,
    /// Check the ideal closed loop is stable (read off the Schur form of the Lyapunov solve: free).
    pub check_stability: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Exact,
            rank_tol: exact::DEFAULT_RANK_TOL,
            max_iter: 0,
            alpha: 1.0,
            eps: 1e-10,
            printed: false,
            rho0: 1e2,
            rho_max: 1e14,
            check_stability: true,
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

/// KKT certificate of the returned change (all residuals relative unless stated).
#[derive(Debug, Clone, Default)]
pub struct Kkt {
    /// ‖Zᵀ(Pg + q − λ_l + λ_u)‖ / (‖ZᵀPg‖ + ‖Zᵀq‖).
    pub stationarity: f64,
    /// max bound violation / max(1, |bound|).
    pub bound_violation: f64,
    /// ‖E g‖ / sqrt(Σ g_j² (EᵀE)_jj): the closed-loop constraint (Lemma 1).
    pub equality: f64,
    /// max_j λ_j · slack_j / U0.
    pub complementarity: f64,
    /// smallest multiplier (must be ≥ 0).
    pub min_multiplier: f64,
    /// multipliers of the lower and upper bounds (units: ½U per unit of the variable).
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
}

/// What a solver returns: the change in the design variables and its bookkeeping.
#[derive(Debug, Clone)]
pub struct Solve {
    pub g: Vec<f64>,
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    /// U after each iteration (or each penalty round) when the method tracks it.
    pub history: Vec<f64>,
}

/// The redesign outcome.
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
    /// U0 + 2qᵀg + gᵀPg (the QP's value; agrees with `u` up to rounding).
    pub u_qp: f64,
    pub ga: Mat<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    pub history: Vec<f64>,
    pub null_dim: usize,
    pub largest_null: f64,
    pub smallest_kept: f64,
    pub kkt: Kkt,
    /// ‖A'cl − Acl‖_F / ‖Acl‖_F of the redesigned structure with Ga (NaN if M' is singular).
    pub closed_loop_residual: f64,
    /// Smallest eigenvalue of M' over the largest of M.
    pub mass_min_eig: f64,
    /// M' not positive definite, or the change is the uniform-scaling direction g ≈ −s.
    pub degenerate: bool,
    pub degenerate_reason: String,
    pub x: Mat<f64>,
    /// P, q, EᵀE over the design variables.
    pub p: Mat<f64>,
    pub q: Vec<f64>,
    pub ete: Mat<f64>,
}

/// Everything the solvers need, over the design variables.
pub struct Reduced<'a> {
    pub p: MatRef<'a, f64>,
    pub q: &'a [f64],
    pub ete: MatRef<'a, f64>,
    pub z: MatRef<'a, f64>,
    pub s: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    pub names: &'a [String],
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
        let z = self.z;
        let pz = mm(self.p, z);
        let mut h = mm(z.transpose(), pz.as_ref());
        crate::structure::symmetrize(&mut h);
        let nf = z.ncols();
        let c = (0..nf)
            .map(|j| (0..z.nrows()).map(|i| z.read(i, j) * self.q[i]).sum())
            .collect();
        (h, c)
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
                if rn <= exact::ZERO_ROW_TOL {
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
                            bound,
                            self.s[j]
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
            let v = self.z.read(bd.var, k);
            if bd.upper {
                -v
            } else {
                v
            }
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
            .map(|i| (0..self.z.ncols()).map(|k| self.z.read(i, k) * y[k]).sum())
            .collect()
    }

    /// U0 + 2 qᵀg + gᵀPg.
    pub fn u_of(&self, g: &[f64]) -> f64 {
        let n = g.len();
        let mut u = self.u0;
        for i in 0..n {
            u += 2.0 * self.q[i] * g[i];
            let mut pg = 0.0;
            for j in 0..n {
                pg += self.p.read(i, j) * g[j];
            }
            u += g[i] * pg;
        }
        u
    }

    /// Human-readable list of conflicting bounds.
    pub fn describe(&self, bounds: &[Bound]) -> String {
        bounds
            .iter()
            .map(|bd| {
                let j = bd.var;
                if bd.upper {
                    format!("{} <= {} (now {})", self.names[j], self.upper[j], self.s[j])
                } else {
                    format!("{} >= {} (now {})", self.names[j], self.lower[j], self.s[j])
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
fn validate(p: &Problem<'_>) -> Result<(Plant, Vec<String>)> {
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
            )))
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
        check::symmetric("X0", x0)?;
    }
    Ok((plant, names))
}

/// Redesign (the whole pipeline of the module docs).
pub fn redesign(p: &Problem<'_>, o: &Options) -> Result<Outcome> {
    let (plant, names) = validate(p)?;
    let nq = plant.nq;
    let x0 = match p.x0 {
        Some(x0) => x0.to_owned(),
        None => plant.default_x0(),
    };
    let mut x = if o.check_stability {
        lyapunov::lyap_stable(
            plant.acl.as_ref(),
            x0.as_ref(),
            "the ideal closed loop A + B·G·H",
            |abscissa| {
                format!(
                "G: the ideal closed loop (M, D, K, B, G, H) is not asymptotically stable (largest real part of its eigenvalues {abscissa:.4e})"
            )
            },
        )?
    } else {
        lyapunov::lyap(plant.acl.as_ref(), x0.as_ref())?
    };
    crate::structure::symmetrize(&mut x);
    let r = match p.r {
        Some(r) => r.to_owned(),
        None => Mat::<f64>::identity(p.b.ncols(), p.b.ncols()),
    };
    // Hadamard assembly over the terms
    let lr = plant.term_rows(p.terms, &p.kinds);
    let (bp, ub) = pinv_full_column_rank("B", p.b)?;
    let (hp, vh) = pinv_full_row_rank("H", p.h)?;
    let ahat = mm(bp.as_ref(), p.terms);
    let lam = mm(lr.as_ref(), hp.as_ref());
    let hx = mm(p.h, x.as_ref());
    let mut y = mm(hx.as_ref(), p.h.transpose());
    crate::structure::symmetrize(&mut y);
    let qp = power_qp(ahat.as_ref(), lam.as_ref(), y.as_ref(), r.as_ref(), p.g);
    let ete_t = constraint_gram(p.terms, lr.as_ref(), ub.as_ref(), vh.as_ref());
    // to the design variables
    let pd = p.link.congruence(qp.p.as_ref());
    let qd = p.link.apply_t(&qp.q);
    let ed = p.link.congruence(ete_t.as_ref());
    let sub = exact::feasible_subspace(ed.as_ref(), o.rank_tol)?;
    let red = Reduced {
        p: pd.as_ref(),
        q: &qd,
        ete: ed.as_ref(),
        z: sub.z.as_ref(),
        s: &p.s,
        lower: &p.lower,
        upper: &p.upper,
        names: &names,
        u0: qp.u0,
    };
    let sol = match o.method {
        Method::Exact => exact::solve(&red, o)?,
        Method::Algorithm1 => algorithm1::solve(&red, o)?,
        Method::Algorithm2 => algorithm2::solve(&red, o)?,
    };
    let g = sol.g.clone();
    let w = p.link.apply(&g);
    // Ga = G + Â diag(w) Λ   (paper Eq. 24)
    let nt = w.len();
    let (nu, nz) = (p.g.nrows(), p.g.ncols());
    let aw = Mat::<f64>::from_fn(nu, nt, |i, t| ahat.read(i, t) * w[t]);
    let ga = p.g.to_owned() + mm(aw.as_ref(), lam.as_ref());
    // U = trace(R Ga Y Gaᵀ)
    let gy = mm(ga.as_ref(), y.as_ref());
    let rg = mm(r.as_ref(), ga.as_ref());
    let mut u = 0.0;
    for j in 0..nz {
        for i in 0..nu {
            u += rg.read(i, j) * gy.read(i, j);
        }
    }
    let u_qp = red.u_of(&g);
    let kkt = certificate(&red, &sol);
    // redesigned structure
    let mut m2 = plant.m.clone() + term_sum(p.terms, &p.kinds, &w, Kind::Mass);
    let d2 = plant.d.clone() + term_sum(p.terms, &p.kinds, &w, Kind::Damping);
    let k2 = plant.k.clone() + term_sum(p.terms, &p.kinds, &w, Kind::Stiffness);
    crate::structure::symmetrize(&mut m2);
    let mmax = plant
        .m
        .selfadjoint_eigendecomposition(Side::Lower)
        .s()
        .column_vector()
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    let e2 = m2.selfadjoint_eigendecomposition(Side::Lower);
    let mmin2 = e2
        .s()
        .column_vector()
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let mass_min_eig = mmin2 / mmax;
    let mut degenerate = false;
    let mut reason = String::new();
    let closed_loop_residual = if mass_min_eig > 1e-10 {
        match m2.cholesky(Side::Lower) {
            Ok(ch) => {
                let minv2 = ch.inverse();
                let a2 = closed_loop(
                    minv2.as_ref(),
                    d2.as_ref(),
                    k2.as_ref(),
                    p.b,
                    ga.as_ref(),
                    p.h,
                );
                (&a2 - &plant.acl).norm_l2() / plant.acl.norm_l2()
            }
            Err(_) => f64::NAN,
        }
    } else {
        f64::NAN
    };
    if !(mass_min_eig > 1e-10) || closed_loop_residual.is_nan() {
        degenerate = true;
        reason = format!(
            "the redesigned mass matrix M' is singular or indefinite (smallest eigenvalue {:.3e} x the largest of M): the structure is deleted or a mass vanishes (the uniform-scaling direction g = -s, DESIGN.md §3). Bound at least one mass away from zero.",
            mass_min_eig
        );
    }
    let _ = nq;
    Ok(Outcome {
        method: o.method,
        g,
        w,
        u0: qp.u0,
        u,
        u_qp,
        ga,
        iterations: sol.iterations,
        converged: sol.converged,
        message: sol.message,
        history: sol.history,
        null_dim: sub.z.ncols(),
        largest_null: sub.largest_null,
        smallest_kept: sub.smallest_kept,
        kkt,
        closed_loop_residual,
        mass_min_eig,
        degenerate,
        degenerate_reason: reason,
        x,
        p: pd,
        q: qd,
        ete: ed,
    })
}

/// KKT residuals of a solver's answer (module [`Kkt`]).
pub fn certificate(red: &Reduced<'_>, sol: &Solve) -> Kkt {
    let nv = red.s.len();
    let z = red.z;
    let nf = z.ncols();
    let g = &sol.g;
    let pg: Vec<f64> = (0..nv)
        .map(|i| (0..nv).map(|j| red.p.read(i, j) * g[j]).sum())
        .collect();
    let proj = |v: &[f64]| -> Vec<f64> {
        (0..nf)
            .map(|k| (0..nv).map(|i| z.read(i, k) * v[i]).sum())
            .collect()
    };
    let zpg = proj(&pg);
    let zq = proj(red.q);
    let lamv: Vec<f64> = (0..nv)
        .map(|i| sol.lambda_lower[i] - sol.lambda_upper[i])
        .collect();
    let zl = proj(&lamv);
    let res: f64 = (0..nf)
        .map(|k| (zpg[k] + zq[k] - zl[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let nrm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let den = nrm(&zpg) + nrm(&zq) + f64::MIN_POSITIVE;
    let mut viol = 0.0f64;
    let mut comp = 0.0f64;
    let mut minl = f64::INFINITY;
    for j in 0..nv {
        let v = red.s[j] + g[j];
        if red.lower[j].is_finite() {
            let slack = v - red.lower[j];
            viol = viol.max((-slack) / red.lower[j].abs().max(1.0));
            comp = comp.max((sol.lambda_lower[j] * slack).abs());
            minl = minl.min(sol.lambda_lower[j]);
        }
        if red.upper[j].is_finite() {
            let slack = red.upper[j] - v;
            viol = viol.max((-slack) / red.upper[j].abs().max(1.0));
            comp = comp.max((sol.lambda_upper[j] * slack).abs());
            minl = minl.min(sol.lambda_upper[j]);
        }
    }
    let eg: f64 = (0..nv)
        .map(|i| g[i] * (0..nv).map(|j| red.ete.read(i, j) * g[j]).sum::<f64>())
        .sum();
    let eden: f64 = (0..nv).map(|i| g[i] * g[i] * red.ete.read(i, i)).sum();
    Kkt {
        stationarity: res / den,
        bound_violation: viol.max(0.0),
        equality: if eden > 0.0 {
            (eg.max(0.0) / eden).sqrt()
        } else {
            0.0
        },
        complementarity: comp / red.u0.abs().max(f64::MIN_POSITIVE),
        min_multiplier: if minl.is_finite() { minl } else { 0.0 },
        lambda_lower: sol.lambda_lower.clone(),
        lambda_upper: sol.lambda_upper.clone(),
    }
}

/// Keep `assembly` reachable for the doc links.
pub use assembly::PowerQp;

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's Examples 1 and 2 (Sec. V), lumped: terms = columns of Bk, Bd, Bm.
    fn example(lower_m: [f64; 3], method: Method) -> Outcome {
        let bk = [
            [1.0, 0.0, 0.0, 1.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, -1.0, 0.0, -1.0],
            [0.0, 0.0, 1.0, 0.0, 1.0, 1.0],
        ];
        let k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0];
        let d = [0.42, 0.22, 1.04, 0.01, 0.03, 0.01];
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
        let g = Mat::<f64>::from_fn(2, 6, |i, j| gv[i][j]);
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
                e1.closed_loop_residual < 1e-9,
                "{}",
                e1.closed_loop_residual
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
}
