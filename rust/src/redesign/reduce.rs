//! Phase 4, the reduced QP: Zᵀ P̂ Z and Zᵀ q̂, from the explicit Hadamard-assembled P or
//! matrix-free from W(v) = Â diag(T v) Λ, scaled to the dimensionless problem every solver
//! works on ([`Reduced`]).

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use super::ideal_loop::{Ideal, fro_dot};
use super::problem::{DISPATCH_TERMS, Method, Options, Problem, Products};
use super::qp::exact;
use super::rows::{Rows, w_of_all};
use super::subspace;
use crate::assembly::{mm, power_qp};
use crate::error::{Error, Result};
use faer::{Mat, MatRef};

/// Rows of Z with norm ≤ this are "this variable cannot change" (Z is orthonormal in ĝ).
pub const ZERO_ROW_TOL: f64 = 1e-10;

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
            let ws = w_of_all(p, rows, ideal, &vs);
            // [R G; R W_1; …; R W_f] · Y in one product (Y is read once, not f + 1 times).
            let gain = ideal.gain(p);
            let nu = gain.nrows();
            let r = ideal.r.as_ref();
            let rg = mm(r, gain);
            let rws: Vec<Mat<f64>> = ws.iter().map(|w| mm(r, w.as_ref())).collect();
            let stacked = Mat::<f64>::from_fn(nu * (nf + 1), gain.ncols(), |i, j| {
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
            // Λ = L H⁺ dense: the explicit products are for small problems
            let lr = rows.op(p, ideal).dense(false);
            let lam = match ideal.hp.as_ref() {
                Some(hp) => mm(lr.as_ref(), hp.as_ref()),
                None => lr,
            };
            let qp = power_qp(
                rows.ahat.as_ref(),
                lam.as_ref(),
                ideal.y(),
                ideal.r.as_ref(),
                ideal.gain(p),
            );
            drop(lam);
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

/// The full (scaled) QP data over the design variables, when formed explicitly.
pub struct Full {
    pub p: Mat<f64>,
    pub q: Vec<f64>,
    /// ÊᵀÊ (dense subspace strategy only).
    pub ete: Option<Mat<f64>>,
}

/// The reduced problem every solver works on, in the scaled variables ĝ = g/σ with
/// U normalised by U0 (dimensionless; [`super::units`]).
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
