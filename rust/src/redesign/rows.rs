//! Phase 2, the rows of L: l_tᵀ of every term, Â = B⁺[a_t], and the nondimensional frame
//! of the design variables ([`super::units`]).
//!
//! The rows are never stored as an n_t × n_x matrix. They have structure:
//! l_tᵀ = a_tᵀ L_κ is the sparse a_t placed in the position block (stiffness) or the velocity
//! block (damping), and a_tᵀ acc for a mass term — every mass term of a coordinate shares
//! that coordinate's row of the ideal acceleration map acc (n_q × n_x). [`RowOp`] gives the
//! consumers what they need from that operator: inner products of two scaled rows (through
//! the Gram ãcc ãccᵀ of the scaled acceleration rows, n_q × n_q), single rows, the force map
//! W(v) = Â diag(T v) Λ, and — for the dense strategies of small problems only — the dense
//! rows.
//!
//! With a dynamic controller the rows are over the loop's state ξ = (q, q', xc): the
//! stiffness and damping rows are zero on the controller states, a mass row is a_tᵀ acc over
//! all of ξ (acc includes the columns M⁻¹B Cc of the controller states).

use super::ideal_loop::Ideal;
use super::problem::Problem;
use super::units::{self, Scales};
use crate::assembly::mm;
use crate::structure::{Kind, Terms};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef};

/// Phase 2: Â, the scaled terms' non-zeros, the Gram of the scaled acceleration rows, the
/// scales.
pub struct Rows {
    /// Â = B⁺[a_t] (n_u × n_t).
    pub ahat: Mat<f64>,
    /// Non-zeros of each ã_t = S⁻¹a_t.
    pub nz_terms: Vec<Vec<(usize, f64)>>,
    /// c_j with l̃_j = l_j c_j over the state ([`Scales::state_factor`]).
    pub c: Vec<f64>,
    /// ãcc ãccᵀ (n_q × n_q), ãcc = acc diag(c); 0 × 0 when no term is a mass term.
    gacc: Mat<f64>,
    pub scales: Scales,
}

/// The rows l̃_t (nondimensional frame) and l_t (user units) as an operator (module docs).
pub struct RowOp<'a> {
    terms: &'a Terms,
    kinds: &'a [Kind],
    /// acc in user units (n_q × n_x).
    acc: MatRef<'a, f64>,
    c: &'a [f64],
    gacc: MatRef<'a, f64>,
}

impl Rows {
    /// The row operator of this problem.
    pub fn op<'a>(&'a self, p: &'a Problem<'_>, ideal: &'a Ideal) -> RowOp<'a> {
        RowOp {
            terms: p.terms,
            kinds: &p.kinds,
            acc: ideal.plant.acc.as_ref(),
            c: &self.c,
            gacc: self.gacc.as_ref(),
        }
    }
}

impl RowOp<'_> {
    fn nq(&self) -> usize {
        self.acc.nrows()
    }

    /// Non-zeros (state index, value) of the scaled row of a stiffness or damping term.
    fn sparse_row(&self, t: usize) -> Vec<(usize, f64)> {
        let off = if self.kinds[t] == Kind::Damping {
            self.nq()
        } else {
            0
        };
        let (ix, vx) = self.terms.col(t);
        ix.iter()
            .zip(vx)
            .map(|(&i, &v)| (off + i, v * self.c[off + i]))
            .collect()
    }

    /// l̃_tᵀ l̃_u.
    pub fn dot(&self, t: usize, u: usize) -> f64 {
        let (mt, mu) = (self.kinds[t] == Kind::Mass, self.kinds[u] == Kind::Mass);
        match (mt, mu) {
            (false, false) => units::sparse_dot(&self.sparse_row(t), &self.sparse_row(u)),
            (true, true) => {
                let (it, vt) = self.terms.col(t);
                let (iu, vu) = self.terms.col(u);
                let mut s = 0.0;
                for (&i, &a) in it.iter().zip(vt) {
                    for (&k, &b) in iu.iter().zip(vu) {
                        s += a * b * self.gacc[(i, k)];
                    }
                }
                s
            }
            _ => {
                let (m, o) = if mt { (t, u) } else { (u, t) };
                let (im, vm) = self.terms.col(m);
                self.sparse_row(o)
                    .iter()
                    .map(|&(j, lv)| {
                        let cj = self.c[j];
                        let row: f64 = im
                            .iter()
                            .zip(vm)
                            .map(|(&i, &a)| a * self.acc[(i, j)] * cj)
                            .sum();
                        row * lv
                    })
                    .sum()
            }
        }
    }

    /// The dense scaled row l̃_t (length n_ξ = 2n_q + n_c) into `out`.
    pub fn row_into(&self, t: usize, out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        if self.kinds[t] == Kind::Mass {
            let (ix, vx) = self.terms.col(t);
            for (j, o) in out.iter_mut().enumerate() {
                let s: f64 = ix.iter().zip(vx).map(|(&i, &a)| a * self.acc[(i, j)]).sum();
                *o = s * self.c[j];
            }
        } else {
            for (j, v) in self.sparse_row(t) {
                out[j] = v;
            }
        }
    }

    /// All rows, dense: l̃ (scaled, n_t × n_x) when `scaled`, else l (user units). For the
    /// dense subspace strategy and the explicit products of small problems.
    pub fn dense(&self, scaled: bool) -> Mat<f64> {
        let (nq, nt) = (self.nq(), self.terms.ncols());
        let nx = self.acc.ncols();
        let mut l = Mat::<f64>::zeros(nt, nx);
        for t in 0..nt {
            let (ix, vx) = self.terms.col(t);
            match self.kinds[t] {
                Kind::Stiffness => ix.iter().zip(vx).for_each(|(&i, &v)| l[(t, i)] = v),
                Kind::Damping => ix.iter().zip(vx).for_each(|(&i, &v)| l[(t, nq + i)] = v),
                Kind::Mass => {
                    for j in 0..nx {
                        l[(t, j)] = ix.iter().zip(vx).map(|(&i, &a)| a * self.acc[(i, j)]).sum();
                    }
                }
            }
        }
        if scaled {
            for j in 0..nx {
                for t in 0..nt {
                    l[(t, j)] *= self.c[j];
                }
            }
        }
        l
    }
}

/// Phase 2: Â, the scaled terms, the Gram of the scaled acceleration rows, the scales.
pub fn rows(p: &Problem<'_>, ideal: &Ideal) -> Rows {
    let plant = &ideal.plant;
    let (nq, nt) = (plant.nq, p.terms.ncols());
    let nx = plant.n_state();
    let nu = ideal.bp.nrows();
    // Â = B⁺ A from the non-zeros of A
    let mut ahat = Mat::<f64>::zeros(nu, nt);
    for t in 0..nt {
        let (ix, vx) = p.terms.col(t);
        for (&i, &v) in ix.iter().zip(vx) {
            for r in 0..nu {
                ahat[(r, t)] += ideal.bp[(r, i)] * v;
            }
        }
    }
    let (coord, omega) = (ideal.coord.clone(), ideal.omega);
    let c: Vec<f64> = (0..nx).map(|j| ideal.factor(j)).collect();
    let nz_terms: Vec<Vec<(usize, f64)>> = (0..nt)
        .map(|t| {
            let (ix, vx) = p.terms.col(t);
            ix.iter()
                .zip(vx)
                .map(|(&i, &v)| (i, v / coord[i]))
                .collect()
        })
        .collect();
    let gacc = if p.kinds.contains(&Kind::Mass) {
        let acc_s = Mat::<f64>::from_fn(nq, nx, |i, j| plant.acc[(i, j)] * c[j]);
        crate::assembly::gram_rows(acc_s.as_ref())
    } else {
        Mat::zeros(0, 0)
    };
    let mut out = Rows {
        ahat,
        nz_terms,
        c,
        gacc,
        scales: Scales {
            coord,
            omega,
            var: Vec::new(),
            ctrl: ideal.ctrl_scale.clone(),
        },
    };
    let var = Scales::variables(&out.nz_terms, &out.op(p, ideal), &p.link, &p.s);
    out.scales.var = var;
    out
}

/// W_k = Â diag(T v_k) Λ (n_u × n_z) for every change v_k of the design variables (user
/// units), Λ = L H⁺ (L when H = I); over ξ with a controller (Λ = L H_ξ⁺, n_u × (n_z + n_c)).
///
/// From the structure of L: the stiffness and damping terms add Â_t w_t a_tᵀ to the
/// position or velocity columns, the mass terms C = Σ_t Â_t w_t a_tᵀ (n_u × n_q), times acc
/// — one product for all directions (acc is read once), then H⁺ once when H is not I.
pub(super) fn w_of_all(
    p: &Problem<'_>,
    rows: &Rows,
    ideal: &Ideal,
    vs: &[Vec<f64>],
) -> Vec<Mat<f64>> {
    let nu = rows.ahat.nrows();
    let nq = ideal.plant.nq;
    let nx = ideal.plant.n_state();
    let nd = vs.len();
    let mut wx = Mat::<f64>::zeros(nu * nd, nx);
    let mut cm = Mat::<f64>::zeros(nu * nd, nq);
    let mut any_mass = false;
    for (dir, v) in vs.iter().enumerate() {
        let w = p.link.apply(v);
        for (t, &wt) in w.iter().enumerate() {
            if wt == 0.0 {
                continue;
            }
            let (ix, vx) = p.terms.col(t);
            let (dst, off) = match p.kinds[t] {
                Kind::Stiffness => (&mut wx, 0),
                Kind::Damping => (&mut wx, nq),
                Kind::Mass => {
                    any_mass = true;
                    (&mut cm, 0)
                }
            };
            for (&i, &a) in ix.iter().zip(vx) {
                for r in 0..nu {
                    dst[(dir * nu + r, off + i)] += rows.ahat[(r, t)] * wt * a;
                }
            }
        }
    }
    if any_mass {
        matmul(
            wx.as_mut(),
            Accum::Add,
            cm.as_ref(),
            ideal.plant.acc.as_ref(),
            1.0,
            crate::assembly::par(),
        );
    }
    let all = match ideal.hp.as_ref() {
        Some(hp) => mm(wx.as_ref(), hp.as_ref()),
        None => wx,
    };
    (0..nd)
        .map(|dir| all.as_ref().subrows(dir * nu, nu).to_owned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::Linking;
    use crate::redesign::{Options, ideal_loop};
    use crate::structure::term_sum;

    /// A 4-mass chain (ground spring at mass 0) with spring, damper and mass terms and one
    /// collocated PD actuator at mass 3; H = I (None) or a row-permuted full H.
    fn chain(permuted: bool, f: impl FnOnce(&Problem<'_>)) {
        let nq = 4;
        let mut dense = Mat::<f64>::zeros(nq, 3 * nq);
        let mut kinds = Vec::new();
        let mut s = Vec::new();
        for (blk, kind) in [Kind::Stiffness, Kind::Damping, Kind::Mass]
            .iter()
            .enumerate()
        {
            for e in 0..nq {
                let t = blk * nq + e;
                if *kind == Kind::Mass {
                    dense[(e, t)] = 1.0;
                } else {
                    dense[(e, t)] = 1.0;
                    if e > 0 {
                        dense[(e - 1, t)] = -1.0;
                    }
                }
                kinds.push(*kind);
                s.push(match kind {
                    Kind::Stiffness => 100.0 + 10.0 * e as f64,
                    Kind::Damping => 0.3 + 0.1 * e as f64,
                    Kind::Mass => 1.0 + 0.5 * e as f64,
                });
            }
        }
        let terms = Terms::from_dense(dense.as_ref());
        let m = term_sum(&terms, &kinds, &s, Kind::Mass);
        let d = term_sum(&terms, &kinds, &s, Kind::Damping);
        let k = term_sum(&terms, &kinds, &s, Kind::Stiffness);
        let b = Mat::<f64>::from_fn(nq, 1, |i, _| if i == 3 { 1.0 } else { 0.0 });
        let g0 = Mat::<f64>::from_fn(1, 2 * nq, |_, j| match j {
            3 => -50.0,
            7 => -5.0,
            _ => 0.0,
        });
        let perm: Vec<usize> = vec![5, 0, 7, 2, 1, 6, 3, 4];
        let h = Mat::<f64>::from_fn(8, 8, |i, j| if perm[i] == j { 1.0 } else { 0.0 });
        // G H = g0  ⇔  G = g0 Hᵀ
        let g = if permuted {
            Mat::<f64>::from_fn(1, 8, |_, i| g0[(0, perm[i])])
        } else {
            g0.clone()
        };
        let nt = s.len();
        let p = Problem {
            m: m.as_ref(),
            d: d.as_ref(),
            k: k.as_ref(),
            b: b.as_ref(),
            h: permuted.then(|| h.as_ref()),
            g: g.as_ref(),
            terms: &terms,
            kinds,
            link: Linking::identity(nt),
            s,
            lower: vec![f64::NEG_INFINITY; nt],
            upper: vec![f64::INFINITY; nt],
            r: None,
            x0: None,
            names: None,
            controller: None,
        };
        f(&p);
    }

    #[test]
    fn row_operator_matches_the_dense_rows() {
        for permuted in [false, true] {
            chain(permuted, |p| {
                let ideal = ideal_loop(p, &Options::default()).unwrap();
                let r = rows(p, &ideal);
                let op = r.op(p, &ideal);
                let lt = op.dense(true);
                let lr = op.dense(false);
                let nt = p.terms.ncols();
                let nx = lt.ncols();
                let scale = lt.norm_l2().powi(2);
                let mut buf = vec![0.0; nx];
                for t in 0..nt {
                    op.row_into(t, &mut buf);
                    for j in 0..nx {
                        assert_eq!(buf[j], lt[(t, j)]);
                        assert!((lt[(t, j)] - lr[(t, j)] * r.c[j]).abs() <= 1e-15 * scale.sqrt());
                    }
                    for u in 0..nt {
                        let want: f64 = (0..nx).map(|j| lt[(t, j)] * lt[(u, j)]).sum();
                        let got = op.dot(t, u);
                        assert!(
                            (got - want).abs() <= 1e-13 * scale,
                            "({t},{u}) {got} {want}"
                        );
                    }
                }
                // W(v) = Â diag(v) Λ, Λ = L H⁺, against the dense product
                let v: Vec<f64> = (0..nt).map(|t| 0.1 * (t as f64 + 1.0).sin()).collect();
                let w = &w_of_all(p, &r, &ideal, std::slice::from_ref(&v))[0];
                let lam = match ideal.hp.as_ref() {
                    Some(hp) => mm(lr.as_ref(), hp.as_ref()),
                    None => lr.clone(),
                };
                let aw = Mat::<f64>::from_fn(r.ahat.nrows(), nt, |i, t| r.ahat[(i, t)] * v[t]);
                let want = mm(aw.as_ref(), lam.as_ref());
                let err = (w - &want).norm_l2();
                assert!(
                    err <= 1e-13 * want.norm_l2(),
                    "permuted {permuted}: {err:e}"
                );
            });
        }
    }
}
