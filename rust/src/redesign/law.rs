//! The exact section law of finite-element member variables (`law="exact"`), by
//! re-linearisation around the pipeline.
//!
//! Every term weight follows w_t(x) = w0_t (x_m / x0_m)^p_t, m the member of term t (p = 1
//! for areas; for the depth b of a rectangular section of fixed width, p = 1 on axial and
//! mass terms and 3 on bending terms). At iterate x_k the weights are linearised,
//! w(x) ≈ w(x_k) + T_k (x − x_k); the constant part c_k = w(x_k) − w(x_0) − T_k (x_k − x_0)
//! enters the same QP as one extra design variable fixed to 1 (bounds [1, 1]), so the change
//! of the terms is w(x_k) − w(x_0) + T_k (x − x_k). The loop stops when the variables stop
//! moving (max |x_{k+1} − x_k| ≤ 1e-10 (1 + max |x|)); the change of the terms is then the
//! exact law's to first order in that step, and the last solve's self-check certifies the
//! closed loop of exactly those weights.

use super::{Options, Outcome, Problem, redesign_with};
use crate::assembly::Linking;
use crate::error::{Error, Result};
use faer::Mat;

/// Relative step below which the re-linearisation has settled.
pub const STEP_TOL: f64 = 1e-10;

/// The section law of the terms and which members are design variables.
#[derive(Debug, Clone)]
pub struct SectionLaw {
    /// Member of each term.
    pub member: Vec<usize>,
    /// Exponent p_t of each term.
    pub power: Vec<f64>,
    /// Current weight w0_t of each term.
    pub w0: Vec<f64>,
    /// Current value x0_m of every member's variable (> 0).
    pub x0: Vec<f64>,
    /// The member of each design variable (the members that may change).
    pub vars: Vec<usize>,
}

impl SectionLaw {
    fn validate(&self, nt: usize, nv: usize) -> Result<()> {
        let nm = self.x0.len();
        if self.member.len() != nt || self.power.len() != nt || self.w0.len() != nt {
            return Err(Error::input(format!(
                "law: member, power and w0 need one entry per term ({nt})"
            )));
        }
        if self.vars.len() != nv {
            return Err(Error::input(format!(
                "law: vars needs one member per design variable ({nv}), found {}",
                self.vars.len()
            )));
        }
        if let Some(&m) = self.member.iter().chain(&self.vars).find(|&&m| m >= nm) {
            return Err(Error::input(format!(
                "law: member {m} out of range ({nm} members)"
            )));
        }
        if let Some(m) = self.x0.iter().position(|&v| !(v.is_finite() && v > 0.0)) {
            return Err(Error::input(format!(
                "law: the current value of member {m} must be finite and > 0, got {}",
                self.x0[m]
            )));
        }
        if self.power.iter().chain(&self.w0).any(|v| !v.is_finite()) {
            return Err(Error::input("law: power and w0 must be finite"));
        }
        Ok(())
    }
}

/// Redesign with the exact section law (module docs). `p.link` is not used: the linking
/// matrix of each step comes from the law. Returns the last step's outcome, trimmed to the
/// member variables, and the number of QP solves.
pub fn redesign_exact_law(
    p: &Problem<'_>,
    law: &SectionLaw,
    o: &Options,
    max_iter: usize,
    known_x: Option<faer::MatRef<'_, f64>>,
) -> Result<(Outcome, usize)> {
    let nt = p.terms.ncols();
    let nv = p.s.len();
    law.validate(nt, nv)?;
    let nm = law.x0.len();
    let mut var_of: Vec<Option<usize>> = vec![None; nm];
    for (j, &m) in law.vars.iter().enumerate() {
        var_of[m] = Some(j);
    }
    let names: Vec<String> = match &p.names {
        Some(n) => n.clone(),
        None => (0..nv).map(|i| format!("g[{i}]")).collect(),
    };
    let ext = |v: &[f64], last: f64| -> Vec<f64> {
        let mut out = v.to_vec();
        out.push(last);
        out
    };
    let s = &p.s;
    let mut x = s.clone();
    let mut first = true;
    // The closed loop is the same in every re-linearisation: one Lyapunov solve serves all.
    let mut x_ideal: Option<Mat<f64>> = known_x.map(|x| x.to_owned());
    for it in 1..=max_iter.max(1) {
        crate::guard::check()?;
        let mut xa = law.x0.clone();
        for (j, &m) in law.vars.iter().enumerate() {
            xa[m] = x[j].max(0.0);
        }
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        for t in 0..nt {
            let (m, pt, w0) = (law.member[t], law.power[t], law.w0[t]);
            let r = xa[m] / law.x0[m];
            let dw = w0 * (r.powf(pt) - 1.0);
            let mut ck = dw;
            if let Some(j) = var_of[m] {
                let dwdx = w0 * pt * r.powf(pt - 1.0) / law.x0[m];
                if dwdx != 0.0 {
                    entries.push((t, j, dwdx));
                }
                ck -= dwdx * (xa[m] - s[j]);
            }
            if ck != 0.0 {
                entries.push((t, nv, ck));
            }
        }
        let step_problem = Problem {
            m: p.m,
            d: p.d,
            k: p.k,
            b: p.b,
            h: p.h,
            g: p.g,
            terms: p.terms,
            kinds: p.kinds.clone(),
            link: Linking::from_triplets(nt, nv + 1, entries),
            s: ext(s, 0.0),
            lower: ext(&p.lower, 1.0),
            upper: ext(&p.upper, 1.0),
            r: p.r,
            x0: p.x0,
            names: Some(ext_names(&names)),
            controller: p.controller,
        };
        let out = redesign_with(&step_problem, o, x_ideal.as_ref().map(|x| x.as_ref()))?;
        if x_ideal.is_none() {
            x_ideal = Some(out.x.clone());
        }
        let x_new: Vec<f64> = (0..nv).map(|j| s[j] + out.g[j]).collect();
        let step = x_new
            .iter()
            .zip(&x)
            .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
        let size = x_new.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        x = x_new;
        if !first && step <= STEP_TOL * (1.0 + size) {
            return Ok((trim(out, nv), it));
        }
        first = false;
    }
    Err(Error::convergence(format!(
        "law: the exact section law did not settle in {max_iter} re-linearisations"
    )))
}

fn ext_names(names: &[String]) -> Vec<String> {
    let mut n = names.to_vec();
    n.push("(exact-law constant)".into());
    n
}

/// Drop the extra (constant) variable from an outcome over nv + 1 variables.
fn trim(mut out: Outcome, nv: usize) -> Outcome {
    out.g.truncate(nv);
    out.movable.truncate(nv);
    out.kkt.lambda_lower.truncate(nv);
    out.kkt.lambda_upper.truncate(nv);
    out.scales.var.truncate(nv);
    let sub = |m: &Mat<f64>| Mat::from_fn(nv, nv, |i, j| m[(i, j)]);
    out.p = out.p.as_ref().map(sub);
    out.ete = out.ete.as_ref().map(sub);
    if let Some(q) = out.q.as_mut() {
        q.truncate(nv);
    }
    let b = &out.basis;
    out.basis = Mat::from_fn(nv, b.ncols(), |i, k| b[(i, k)]);
    out
}
