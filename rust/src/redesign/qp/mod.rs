//! Phase 5, the QP on the reduced problem: the exact active-set method ([`exact`]) or the
//! paper's Algorithms 1 and 2, and one KKT certificate for every answer ([`certificate`]).

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

pub mod algorithm1;
pub mod algorithm2;
pub mod constraints;
pub mod exact;

use super::problem::Method;
pub(crate) use super::problem::Options;
pub(crate) use super::reduce::{Bound, Reduced};
use crate::error::{Error, Result};
pub use constraints::{Linear, Scaled};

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
    /// multipliers of the lower and upper sides of the design constraints (units: ½U per
    /// unit of the constraint's value; an equality's multiplier is lower − upper).
    pub lambda_constraint_lower: Vec<f64>,
    pub lambda_constraint_upper: Vec<f64>,
    /// max violation of the design constraints, each relative to max(|bound|, ρ_i) with
    /// ρ_i = ‖a_i ∘ σ‖ (a scale in the constraint's own units; 0 without constraints).
    pub constraint_violation: f64,
}

/// What a solver returns (in the scaled variables ĝ of the reduced problem).
#[derive(Debug, Clone)]
pub struct Solve {
    pub g: Vec<f64>,
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
    /// Multipliers of the constraint sides (scaled rows; empty without constraints).
    pub lambda_c_lower: Vec<f64>,
    pub lambda_c_upper: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    /// Û after each iteration (or each penalty round) when the method tracks it.
    pub history: Vec<f64>,
}

/// The chosen method on the reduced problem, with the design constraints `cons` (scaled).
pub fn solve(red: &Reduced<'_>, o: &Options, cons: &Scaled) -> Result<Solve> {
    refuse_constraints(o.method, cons.len())?;
    let mut sol = match o.method {
        Method::Exact => exact::solve(red, o, cons)?,
        Method::Algorithm1 => algorithm1::solve(red, o)?,
        Method::Algorithm2 => algorithm2::solve(red, o)?,
    };
    sol.lambda_c_lower.resize(cons.len(), 0.0);
    sol.lambda_c_upper.resize(cons.len(), 0.0);
    Ok(sol)
}

/// Algorithms 1 and 2 handle bounds on single variables only: refuse design constraints
/// (before any work is done).
pub fn refuse_constraints(method: Method, n_constraints: usize) -> Result<()> {
    if n_constraints > 0 && method != Method::Exact {
        return Err(Error::input(format!(
            "constraints: {} honours only bounds on single variables (lower/upper); the {n_constraints} design constraint row(s) (constraints=, groups=) need method='exact'",
            method.name()
        )));
    }
    Ok(())
}

/// KKT residuals of a solver's answer, in the scaled variables ([`Kkt`]), with the rows of
/// the design constraints `cons`.
pub fn certificate(red: &Reduced<'_>, sol: &Solve, cons: &Scaled) -> Kkt {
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
    let mut lamv: Vec<f64> = (0..nv)
        .map(|i| sol.lambda_lower[i] - sol.lambda_upper[i])
        .collect();
    // the constraint rows' share of the gradient: Σ_i (μ_l,i − μ_u,i) â_i
    for i in 0..cons.len() {
        let mu = sol.lambda_c_lower.get(i).copied().unwrap_or(0.0)
            - sol.lambda_c_upper.get(i).copied().unwrap_or(0.0);
        if mu != 0.0 {
            for (j, l) in lamv.iter_mut().enumerate() {
                *l += mu * cons.a[(i, j)];
            }
        }
    }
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
    // the design constraints: violation relative to max(|bound|, 1) in the scaled rows
    // (= max(|bound|, ρ_i) in the constraint's units), complementarity, multipliers ≥ 0
    let cv = cons.values(g);
    let mut cviol = 0.0f64;
    for i in 0..cons.len() {
        let (lo, hi) = (cons.lower[i], cons.upper[i]);
        let (ml, mu) = (
            sol.lambda_c_lower.get(i).copied().unwrap_or(0.0),
            sol.lambda_c_upper.get(i).copied().unwrap_or(0.0),
        );
        if lo.is_finite() {
            let slack = cv[i] - lo;
            cviol = cviol.max(-slack / lo.abs().max(1.0));
            if !cons.is_equality(i) {
                comp = comp.max((ml * slack).abs());
            }
            minl = minl.min(ml);
        }
        if hi.is_finite() {
            let slack = hi - cv[i];
            cviol = cviol.max(-slack / hi.abs().max(1.0));
            if !cons.is_equality(i) {
                comp = comp.max((mu * slack).abs());
            }
            minl = minl.min(mu);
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
        lambda_constraint_lower: sol.lambda_c_lower.clone(),
        lambda_constraint_upper: sol.lambda_c_upper.clone(),
        constraint_violation: cviol.max(0.0),
    }
}
