//! The feasible subspace {g : E g = 0} of the closed-loop constraint (Lemma 1, Eq. 23).
//!
//! One decision, two strategies for computing it. Both work in the nondimensional frame of
//! [`super::units`]: the constraint of term t is built from ã_t = S⁻¹a_t, l̃_t = l_t T_x⁻¹/ω_c²,
//! B̃ = S⁻¹B and H̃ = H T_x⁻¹, and the design variables are scaled, ĝ_j = g_j/σ_j with
//! σ_j = 1/‖F̃_j‖_F, so that ÊᵀÊ = Σ Tᵀ(EᵀE)_terms T Σ is dimensionless and a unit change
//! of any single variable moves the force map by one unit.
//!
//! **Rank rule.** A direction ĝ (‖ĝ‖ = 1) is feasible when ĝᵀÊᵀÊĝ ≤ `rank_tol` (default
//! 1e-10): the part of its force map that no actuator and sensor combination can reproduce
//! is at most √rank_tol = 1e-5 of the unit force change. The threshold is absolute in this
//! frame (not relative to λ_max, which would make a constraint that is everywhere nearly
//! satisfied look violated). The report gives the largest eigenvalue taken as zero and the
//! smallest one kept; their ratio (the gap) says how clear the decision was.
//!
//! **Dense** (any B): (EᵀE)_terms by the Hadamard formula ([`crate::assembly::constraint_gram`]),
//! the congruence with T and Σ, a dense symmetric eigendecomposition. O(n_t² n_x + n_v³).
//!
//! **Structured** (B selects coordinates: one non-zero per column, distinct rows). Then the
//! constraint splits by coordinate i,
//! Σ_{t : ã_{t,i} ≠ 0} g_t ã_{t,i} r_tᵀ = 0 with r_t = l̃_t (i unactuated) or
//! (I − H̃⁺H̃) l̃_t (i actuated), so EᵀE is sparse. It is assembled from small Gram blocks,
//! carried to the scaled variables, factored (S = ÊᵀÊ + τI, sparse Cholesky, AMD order) and
//! its null space found by block inverse subspace iteration with Rayleigh–Ritz. The sweep
//! stops when every Ritz pair declared null has ‖ÊᵀÊ n − θ n‖ ≤ 1e-12·λ_max and the first
//! kept Ritz value is resolved (residual < (θ − τ)/2), after one more sweep.

#![allow(clippy::needless_range_loop)] // index loops over matrix rows read best here

use super::ideal_loop::Ideal;
use super::problem::{DISPATCH_TERMS, Method, Options, Problem};
use super::rows::{RowOp, Rows};
use super::units;
use crate::assembly::{Linking, constraint_gram};
use crate::error::{Error, Result};
use crate::structure::{pinv_full_column_rank, pinv_full_row_rank};
use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::sparse::SparseColMat;
use faer::sparse::Triplet;
use faer::{Accum, Mat, MatRef, Par, Side};

/// Default rank tolerance on the eigenvalues of the scaled constraint Gram ÊᵀÊ.
pub const DEFAULT_RANK_TOL: f64 = 1e-10;

/// Which strategy computes the feasible subspace.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Structured when B selects coordinates and the problem is large, dense otherwise.
    Auto,
    Dense,
    Structured,
}

impl Strategy {
    /// Every strategy, by name.
    pub const ALL: [Strategy; 3] = [Strategy::Auto, Strategy::Dense, Strategy::Structured];

    pub fn name(self) -> &'static str {
        match self {
            Strategy::Auto => "auto",
            Strategy::Dense => "dense",
            Strategy::Structured => "structured",
        }
    }

    pub fn parse(s: &str) -> Result<Strategy> {
        let names = Strategy::ALL.map(Strategy::name);
        Strategy::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                Error::input(format!(
                    "subspace: {}, got {s:?}",
                    super::problem::one_of(&names)
                ))
            })
    }
}

/// What the subspace phase decided.
#[derive(Clone, Debug, Default)]
pub struct Info {
    /// "dense" or "structured".
    pub strategy: &'static str,
    /// Dimension of the feasible subspace.
    pub dim: usize,
    /// The tolerance used (on eigenvalues of ÊᵀÊ).
    pub rank_tol: f64,
    /// Largest eigenvalue of ÊᵀÊ, for reference.
    pub lambda_max: f64,
    /// Largest eigenvalue taken as zero (0 when none; exact zeros show as ~1e-30).
    pub largest_null: f64,
    /// Smallest eigenvalue kept (∞ when every direction is feasible).
    pub smallest_kept: f64,
    /// Subspace-iteration sweeps (0 for dense).
    pub iterations: usize,
    /// Stored non-zeros of ÊᵀÊ.
    pub nnz: usize,
}

impl Info {
    /// √(smallest kept / largest null), in singular values of Ê (∞ when either side is empty).
    pub fn gap(&self) -> f64 {
        if self.dim == 0 || !self.smallest_kept.is_finite() {
            return f64::INFINITY;
        }
        let lo = self.largest_null.max(f64::EPSILON * f64::EPSILON);
        (self.smallest_kept / lo).sqrt()
    }
}

/// The constraint's ingredients in the nondimensional frame.
pub struct Input<'a> {
    /// The terms a_t (user units) and the coordinate scales S (ã = S⁻¹a).
    pub terms: &'a crate::structure::Terms,
    pub coord: &'a [f64],
    /// Non-zeros of each ã_t.
    pub nz_terms: &'a [Vec<(usize, f64)>],
    /// Term kinds.
    pub kinds: &'a [crate::structure::Kind],
    /// The rows l̃_t.
    pub lt: &'a RowOp<'a>,
    /// Orthonormal basis of range(B̃) (n_q × n_u).
    pub ub: MatRef<'a, f64>,
    /// Actuated coordinates when B selects coordinates.
    pub selection: Option<&'a [bool]>,
    /// Orthonormal basis of the row space of H̃ as columns (n_x × n_z); None when H is square.
    /// With a controller, of H̃_ξ: blkdiag(V_H̃, I_nc) (n_ξ × (n_z + n_c)).
    pub vh: Option<MatRef<'a, f64>>,
    /// Controller states n_c (the last n_c entries of ξ; 0 for a static gain).
    pub nc: usize,
    pub link: &'a Linking,
    /// σ_j.
    pub sigma: &'a [f64],
}

/// Orthonormal basis Z (n_v × d, in the scaled variables ĝ), the report, and ÊᵀÊ itself
/// when the dense strategy formed it.
pub struct Subspace {
    pub z: Mat<f64>,
    pub info: Info,
    pub ete: Option<Mat<f64>>,
}

/// Whether B selects coordinates; returns the actuated flags.
pub fn coordinate_selection(b: MatRef<'_, f64>) -> Option<Vec<bool>> {
    let mut act = vec![false; b.nrows()];
    for j in 0..b.ncols() {
        let nzr: Vec<usize> = (0..b.nrows()).filter(|&i| b[(i, j)] != 0.0).collect();
        if nzr.len() != 1 || act[nzr[0]] {
            return None;
        }
        act[nzr[0]] = true;
    }
    Some(act)
}

/// The feasible subspace by the chosen strategy (Auto must be resolved by the caller).
pub fn feasible(inp: &Input<'_>, strategy: Strategy, rank_tol: f64, par: Par) -> Result<Subspace> {
    if !(rank_tol > 0.0 && rank_tol < 1.0) {
        return Err(Error::input(format!(
            "rank_tol: must lie in (0, 1), got {rank_tol}"
        )));
    }
    match (strategy, inp.selection) {
        (Strategy::Structured, Some(act)) => structured(inp, act, rank_tol, par),
        (Strategy::Structured, None) => Err(Error::input(
            "subspace: 'structured' needs B to select coordinates (one non-zero per column, distinct rows); use 'dense' or 'auto'",
        )),
        _ => dense(inp, rank_tol),
    }
}

fn dense(inp: &Input<'_>, rank_tol: f64) -> Result<Subspace> {
    let at = units::scale_terms(inp.terms, inp.coord);
    let lt = inp.lt.dense(true);
    let ete_t = constraint_gram(at.as_ref(), lt.as_ref(), inp.ub, inp.vh);
    drop((at, lt));
    let ete_v = inp.link.congruence(ete_t.as_ref());
    drop(ete_t);
    let nv = ete_v.nrows();
    let sg = inp.sigma;
    let ete = Mat::<f64>::from_fn(nv, nv, |i, j| {
        0.5 * sg[i] * sg[j] * (ete_v[(i, j)] + ete_v[(j, i)])
    });
    if !ete.norm_l2().is_finite() {
        return Err(Error::numerical(
            "the constraint Gram matrix EᵀE is not finite",
        ));
    }
    let mut info = Info {
        strategy: "dense",
        rank_tol,
        nnz: nv * nv,
        largest_null: 0.0,
        smallest_kept: f64::INFINITY,
        ..Default::default()
    };
    if nv == 0 {
        return Ok(Subspace {
            z: Mat::zeros(0, 0),
            info,
            ete: Some(ete),
        });
    }
    let (w, evu) = crate::structure::sym_eigen(ete.as_ref(), "feasible subspace: constraint Gram")?;
    let mut order: Vec<usize> = (0..nv).collect();
    order.sort_by(|&x, &y| w[x].total_cmp(&w[y]));
    info.lambda_max = w[order[nv - 1]].max(0.0);
    let keep: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&j| w[j] <= rank_tol)
        .collect();
    let r = keep.len();
    info.dim = r;
    if r > 0 {
        info.largest_null = w[keep[r - 1]].max(0.0);
    }
    if r < nv {
        info.smallest_kept = w[order[r]];
    }
    let z = Mat::from_fn(nv, r, |i, j| evu[(i, keep[j])]);
    Ok(Subspace {
        z,
        info,
        ete: Some(ete),
    })
}

/// Symmetric sparse matrix in compressed columns (full pattern), for products.
struct Csc {
    n: usize,
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
}

impl Csc {
    fn from_sorted(n: usize, trip: &[(usize, usize, f64)]) -> Csc {
        // trip sorted by (col, row), no duplicates
        let mut ptr = vec![0usize; n + 1];
        for &(_, c, _) in trip {
            ptr[c + 1] += 1;
        }
        for c in 0..n {
            ptr[c + 1] += ptr[c];
        }
        Csc {
            n,
            ptr,
            idx: trip.iter().map(|x| x.0).collect(),
            val: trip.iter().map(|x| x.2).collect(),
        }
    }

    fn mul(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let mut y = Mat::<f64>::zeros(self.n, x.ncols());
        for k in 0..x.ncols() {
            for c in 0..self.n {
                let xc = x[(c, k)];
                if xc == 0.0 {
                    continue;
                }
                for p in self.ptr[c]..self.ptr[c + 1] {
                    let r = self.idx[p];
                    y[(r, k)] += self.val[p] * xc;
                }
            }
        }
        y
    }
}

/// Deterministic xorshift generator for start blocks.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn orthonormalize(v: Mat<f64>) -> Mat<f64> {
    v.qr().compute_thin_Q()
}

/// Sort by (col, row) and add duplicates: deterministic summation order.
fn merge(mut trip: Vec<(usize, usize, f64)>) -> Vec<(usize, usize, f64)> {
    trip.sort_by_key(|a| (a.1, a.0));
    let mut merged: Vec<(usize, usize, f64)> = Vec::with_capacity(trip.len());
    for (r, c, v) in trip {
        match merged.last_mut() {
            Some(last) if last.0 == r && last.1 == c => last.2 += v,
            _ => merged.push((r, c, v)),
        }
    }
    merged
}

fn structured(inp: &Input<'_>, act: &[bool], rank_tol: f64, par: Par) -> Result<Subspace> {
    let nq = inp.terms.nrows();
    let nt = inp.terms.ncols();
    let nx = 2 * nq + inp.nc;
    let lt = inp.lt;
    // Terms touching each coordinate.
    let mut touching: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nq];
    for (t, col) in inp.nz_terms.iter().enumerate() {
        for &(i, v) in col {
            touching[i].push((t, v));
        }
    }
    // (I − H̃⁺H̃) l̃_t for the terms at actuated coordinates, when H is not square (dense:
    // only the terms touching an actuated coordinate).
    let mut prow: Vec<Option<Vec<f64>>> = (0..nt).map(|_| None).collect();
    if let Some(vh) = inp.vh {
        // vh = blkdiag(V, I_nc): the projection (I − vh vhᵀ) l̃ is ((I − V Vᵀ) l̃_x, 0)
        let nxx = nx - inp.nc;
        let vh = vh.submatrix(0, 0, nxx, vh.ncols() - inp.nc);
        let mut l = Mat::<f64>::zeros(nxx, 1);
        let mut buf = vec![0.0; nx];
        for i in (0..nq).filter(|&i| act[i]) {
            for &(t, _) in &touching[i] {
                if prow[t].is_some() {
                    continue;
                }
                lt.row_into(t, &mut buf);
                for j in 0..nxx {
                    l[(j, 0)] = buf[j];
                }
                let mut c = Mat::<f64>::zeros(vh.ncols(), 1);
                matmul(
                    c.as_mut(),
                    Accum::Replace,
                    vh.transpose(),
                    l.as_ref(),
                    1.0,
                    Par::Seq,
                );
                let mut pl = Mat::<f64>::zeros(nxx, 1);
                matmul(pl.as_mut(), Accum::Replace, vh, c.as_ref(), 1.0, Par::Seq);
                prow[t] = Some(
                    (0..nx)
                        .map(|j| if j < nxx { l[(j, 0)] - pl[(j, 0)] } else { 0.0 })
                        .collect(),
                );
            }
        }
    }
    let dense_dot = |x: &[f64], y: &[f64]| -> f64 { x.iter().zip(y).map(|(a, b)| a * b).sum() };
    // EᵀE over the terms.
    let mut trip: Vec<(usize, usize, f64)> = Vec::new();
    for i in 0..nq {
        if act[i] && inp.vh.is_none() {
            continue; // H square: no constraint on actuated rows
        }
        let list = &touching[i];
        for (x, &(t, at)) in list.iter().enumerate() {
            for &(s, as_) in &list[..=x] {
                let d = match (act[i], &prow[t], &prow[s]) {
                    (true, Some(pt), Some(ps)) => dense_dot(pt, ps),
                    _ => lt.dot(t, s),
                };
                let v = at * as_ * d;
                if v != 0.0 {
                    trip.push((t, s, v));
                    if s != t {
                        trip.push((s, t, v));
                    }
                }
            }
        }
    }
    let trip = merge(trip);
    // To the scaled design variables: Σ Tᵀ (EᵀE) T Σ.
    let nv = inp.link.n_vars;
    let mut of_term: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nt];
    for &(t, v, x) in &inp.link.entries {
        of_term[t].push((v, x * inp.sigma[v]));
    }
    let mut vt: Vec<(usize, usize, f64)> = (0..nv).map(|v| (v, v, 0.0)).collect();
    for &(r, c, v) in &trip {
        for &(a, x) in &of_term[r] {
            for &(b, y) in &of_term[c] {
                vt.push((a, b, x * y * v));
            }
        }
    }
    let merged = merge(vt);
    let ete = Csc::from_sorted(nv, &merged);
    let nnz = merged.len();

    // λ_max by power iteration (deterministic start), for the report.
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut v = Mat::from_fn(nv, 1, |_, _| 1.0 + 0.1 * rng.next());
    let mut lmax = 0.0;
    for _ in 0..60 {
        let n = v.norm_l2();
        if n == 0.0 {
            break;
        }
        v = Mat::from_fn(nv, 1, |i, _| v[(i, 0)] / n);
        let w = ete.mul(v.as_ref());
        lmax = (0..nv).map(|i| v[(i, 0)] * w[(i, 0)]).sum::<f64>();
        v = w;
    }
    if !lmax.is_finite() {
        return Err(Error::numerical(
            "the constraint Gram matrix EᵀE is not finite",
        ));
    }
    let mut info = Info {
        strategy: "structured",
        rank_tol,
        nnz,
        lambda_max: lmax.max(0.0),
        largest_null: 0.0,
        smallest_kept: f64::INFINITY,
        ..Default::default()
    };
    if lmax <= rank_tol {
        // Every direction is feasible (no constraint, or all of it below the tolerance).
        info.dim = nv;
        return Ok(Subspace {
            z: Mat::identity(nv, nv),
            info,
            ete: None,
        });
    }
    let tau = rank_tol;
    let shifted: Vec<Triplet<usize, usize, f64>> = merged
        .iter()
        .map(|&(r, c, v)| Triplet::new(r, c, if r == c { v + tau } else { v }))
        .collect();
    let smat = SparseColMat::<usize, f64>::try_new_from_triplets(nv, nv, &shifted)
        .map_err(|e| Error::numerical(format!("subspace: sparse EᵀE assembly failed: {e:?}")))?;
    let chol = smat
        .as_ref()
        .sp_cholesky(Side::Lower)
        .map_err(|e| Error::numerical(format!("subspace: Cholesky of EᵀE + τI failed: {e:?}")))?;

    let mut bsz = nv.min(12);
    let mut vb = orthonormalize(Mat::from_fn(nv, bsz, |_, _| rng.next()));
    let mut prev_r = usize::MAX;
    let mut done_extra = false;
    for it in 1..=200 {
        let y = chol.solve(vb.as_ref());
        let q = orthonormalize(y);
        let ay = ete.mul(q.as_ref());
        let mut tm = Mat::<f64>::zeros(bsz, bsz);
        matmul(
            tm.as_mut(),
            Accum::Replace,
            q.transpose(),
            ay.as_ref(),
            1.0,
            Par::Seq,
        );
        let tm = Mat::from_fn(bsz, bsz, |i, j| 0.5 * (tm[(i, j)] + tm[(j, i)]));
        let (theta, evu) =
            crate::structure::sym_eigen(tm.as_ref(), "feasible subspace: Rayleigh–Ritz")?;
        let mut order: Vec<usize> = (0..bsz).collect();
        order.sort_by(|&a, &b| theta[a].total_cmp(&theta[b]));
        let u = Mat::from_fn(bsz, bsz, |i, j| evu[(i, order[j])]);
        let th: Vec<f64> = order.iter().map(|&j| theta[j]).collect();
        let mut vn = Mat::<f64>::zeros(nv, bsz);
        matmul(
            vn.as_mut(),
            Accum::Replace,
            q.as_ref(),
            u.as_ref(),
            1.0,
            par,
        );
        let mut an = Mat::<f64>::zeros(nv, bsz);
        matmul(
            an.as_mut(),
            Accum::Replace,
            ay.as_ref(),
            u.as_ref(),
            1.0,
            par,
        );
        let r = th.iter().filter(|&&x| x <= tau).count();
        let res: Vec<f64> = (0..bsz)
            .map(|j| {
                (0..nv)
                    .map(|i| (an[(i, j)] - th[j] * vn[(i, j)]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        vb = vn;
        info.iterations = it;
        if r + 3 > bsz && bsz < nv {
            // Block too small to hold the null space plus guards: enlarge and continue.
            let nb = (2 * bsz).min(nv);
            let old = vb.clone();
            vb = orthonormalize(Mat::from_fn(nv, nb, |i, j| {
                if j < bsz { old[(i, j)] } else { rng.next() }
            }));
            bsz = nb;
            prev_r = usize::MAX;
            done_extra = false;
            continue;
        }
        let null_ok = res[..r].iter().all(|&x| x <= 1e-12 * lmax);
        let guard_ok = r == bsz || res[r] < 0.5 * (th[r] - tau);
        if null_ok && guard_ok && r == prev_r {
            if done_extra {
                info.dim = r;
                if r > 0 {
                    info.largest_null = th[r - 1].max(0.0);
                }
                if r < bsz {
                    info.smallest_kept = th[r];
                }
                let z = Mat::from_fn(nv, r, |i, j| vb[(i, j)]);
                return Ok(Subspace { z, info, ete: None });
            }
            done_extra = true;
        }
        prev_r = r;
    }
    Err(Error::convergence(format!(
        "subspace: inverse subspace iteration did not converge in {} sweeps (block {bsz})",
        info.iterations
    )))
}

/// Phase 3: the feasible subspace in the scaled variables.
pub fn feasible_subspace(
    p: &Problem<'_>,
    rows: &Rows,
    ideal: &Ideal,
    o: &Options,
) -> Result<Subspace> {
    let sc = &rows.scales;
    let nq = p.b.nrows();
    let bt = Mat::from_fn(nq, p.b.ncols(), |i, j| p.b[(i, j)] / sc.coord[i]);
    let (_, ub) = pinv_full_column_rank("B", bt.as_ref())?;
    let nc = ideal.plant.nc;
    let vh = match p.h {
        Some(h) if h.nrows() < h.ncols() => {
            let ht = units::scale_state_rows(h, sc);
            let v = pinv_full_row_rank("H", ht.as_ref())?.1;
            if nc == 0 {
                Some(v)
            } else {
                // the row space of H̃_ξ = blkdiag(H̃, diag(c_xc)) is blkdiag(V, I)
                let (nxx, nz) = (v.nrows(), v.ncols());
                Some(Mat::<f64>::from_fn(nxx + nc, nz + nc, |i, j| {
                    match (i < nxx, j < nz) {
                        (true, true) => v[(i, j)],
                        (false, false) => f64::from(u8::from(i - nxx == j - nz)),
                        _ => 0.0,
                    }
                }))
            }
        }
        _ => None,
    };
    let selection = coordinate_selection(p.b);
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
    let op = rows.op(p, ideal);
    let inp = Input {
        terms: p.terms,
        coord: &sc.coord,
        nz_terms: &rows.nz_terms,
        kinds: &p.kinds,
        lt: &op,
        ub: ub.as_ref(),
        selection: selection.as_deref(),
        vh: vh.as_ref().map(|v| v.as_ref()),
        nc,
        link: &p.link,
        sigma: &sc.var,
    };
    feasible(&inp, strategy, o.rank_tol, crate::assembly::par())
}
