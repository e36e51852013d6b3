//! The feasible subspace {g : E g = 0} without a dense n_t × n_t eigendecomposition.
//!
//! **Structured path** (B selects coordinates: every column of B has exactly one non-zero,
//! in distinct rows). Then BB⁺ = diag(1 on actuated coordinates) and the constraint
//! (I − BB⁺)F = 0, BB⁺F(I − H⁺H) = 0 splits by coordinate i:
//!
//! ```text
//! Σ_{t : a_{t,i} ≠ 0} g_t a_{t,i} r_tᵀ = 0,   r_t = l_t (i unactuated), (I − H⁺H) l_t (i actuated)
//! ```
//!
//! Each block couples only the few terms touching coordinate i, so
//! EᵀE = Σ_i E_iᵀE_i is sparse (a term couples to the terms sharing a coordinate). We
//! assemble it from the small Gram blocks (sparse dot products: stiffness and damping rows
//! have ≤ 2·dim non-zeros), factor S = EᵀE + σI by sparse Cholesky (faer, AMD ordering) and
//! run block inverse subspace iteration with Rayleigh–Ritz on EᵀE.
//!
//! **Rank decision** (both paths, the same rule as the reference pipeline): an eigenvalue λ of
//! EᵀE is zero when λ ≤ τ = rank_rtol · λ_max(EᵀE) (default rank_rtol = 1e-10, i.e. singular
//! values of E below 1e-5 · σ_max(E)). λ_max comes from 60 power iterations on the sparse
//! matrix (an under-estimate by at most a few per cent, which moves τ by as much). The shift
//! is σ = τ, so S⁻¹ amplifies null directions by ≥ 1/(2τ) and damps an eigenvalue λ by
//! (τ + λ_null)/(τ + λ). The iteration stops when every Ritz pair declared null has
//! ‖EᵀE n − θ n‖ ≤ 1e-12 · λ_max and the first Ritz value above τ (the guard) is resolved
//! (residual < (θ − τ)/2), after which one more sweep is done. The report gives λ_max, τ,
//! the largest eigenvalue declared zero and the smallest one kept: a ratio
//! smallest_kept / τ close to 1 means the rank is ambiguous at this tolerance.
//!
//! **Dense path** (any B): EᵀE by the Hadamard formula of DESIGN.md §1 and a dense symmetric
//! eigendecomposition, O(n_t² n_x) time and O(n_t²) memory.

use super::{Options, Prepared, DAMPING, STIFFNESS};
use crate::error::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::sparse::SparseColMat;
use faer::{Mat, MatRef, Parallelism, Side};

/// What the null-space phase did.
#[derive(Clone, Debug, Default)]
pub struct NullInfo {
    /// "structured" or "dense".
    pub method: &'static str,
    /// Dimension d of the feasible subspace.
    pub dim: usize,
    /// λ_max(EᵀE) used for the rank decision.
    pub lambda_max: f64,
    /// τ = rank_rtol · λ_max.
    pub threshold: f64,
    /// Largest eigenvalue (Ritz value) declared zero (NaN when d = 0).
    pub largest_null: f64,
    /// Smallest eigenvalue (Ritz value) above τ found (NaN when none was computed).
    pub smallest_kept: f64,
    /// Subspace-iteration sweeps (0 for dense).
    pub iterations: usize,
    /// max_j ‖EᵀE n_j‖ / λ_max over the basis vectors.
    pub residual: f64,
    /// Stored non-zeros of EᵀE (structured) or n_t² (dense).
    pub nnz: usize,
}

/// Whether B selects coordinates; returns the actuated flags.
pub fn coordinate_selection(b: MatRef<'_, f64>) -> Option<Vec<bool>> {
    let mut act = vec![false; b.nrows()];
    for j in 0..b.ncols() {
        let nzr: Vec<usize> = (0..b.nrows()).filter(|&i| b.read(i, j) != 0.0).collect();
        if nzr.len() != 1 || act[nzr[0]] {
            return None;
        }
        act[nzr[0]] = true;
    }
    Some(act)
}

pub(crate) fn null_space(
    prep: &Prepared,
    b: MatRef<'_, f64>,
    h: MatRef<'_, f64>,
    o: &Options,
) -> Result<(Mat<f64>, NullInfo)> {
    use super::NullMethod::*;
    let sel = coordinate_selection(b);
    match (o.nullspace, sel) {
        (Dense, _) | (Auto, None) => dense(prep, b, h, o),
        (Structured, None) => Err(Error::input(
            "nullspace: 'structured' needs B to select coordinates (one non-zero per column, distinct rows); use 'dense' or 'auto'",
        )),
        (_, Some(act)) => structured(prep, &act, h, o),
    }
}

enum Row {
    Sparse(Vec<(usize, f64)>),
    Dense(Vec<f64>),
}

fn dot(a: &Row, b: &Row) -> f64 {
    match (a, b) {
        (Row::Sparse(x), Row::Sparse(y)) => {
            let (mut i, mut j, mut s) = (0, 0, 0.0);
            while i < x.len() && j < y.len() {
                match x[i].0.cmp(&y[j].0) {
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                    std::cmp::Ordering::Equal => {
                        s += x[i].1 * y[j].1;
                        i += 1;
                        j += 1;
                    }
                }
            }
            s
        }
        (Row::Sparse(x), Row::Dense(y)) | (Row::Dense(y), Row::Sparse(x)) => {
            x.iter().map(|&(i, v)| v * y[i]).sum()
        }
        (Row::Dense(x), Row::Dense(y)) => x.iter().zip(y).map(|(a, b)| a * b).sum(),
    }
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
                let xc = x.read(c, k);
                if xc == 0.0 {
                    continue;
                }
                for p in self.ptr[c]..self.ptr[c + 1] {
                    let r = self.idx[p];
                    y.write(r, k, y.read(r, k) + self.val[p] * xc);
                }
            }
        }
        y
    }
}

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
    v.qr().compute_thin_q()
}

fn structured(
    prep: &Prepared,
    act: &[bool],
    h: MatRef<'_, f64>,
    o: &Options,
) -> Result<(Mat<f64>, NullInfo)> {
    let (nq, nt) = (prep.nq, prep.nt);
    let nx = 2 * nq;
    // Terms touching each coordinate.
    let mut touching: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nq];
    for (t, col) in prep.nz_terms.iter().enumerate() {
        for &(i, v) in col {
            touching[i].push((t, v));
        }
    }
    let rows: Vec<Row> = (0..nt)
        .map(|t| match prep.kinds[t] {
            STIFFNESS => Row::Sparse(prep.nz_terms[t].clone()),
            DAMPING => Row::Sparse(prep.nz_terms[t].iter().map(|&(i, v)| (nq + i, v)).collect()),
            _ => Row::Dense((0..nx).map(|j| prep.lr.read(t, j)).collect()),
        })
        .collect();
    // (I − H⁺H) l_t for the terms at actuated coordinates, when H has fewer rows than columns.
    let mut prow: Vec<Option<Row>> = (0..nt).map(|_| None).collect();
    if prep.nz < nx {
        let hp = prep
            .hp
            .as_ref()
            .ok_or_else(|| Error::numerical("H⁺ missing for a non-square H"))?;
        for i in (0..nq).filter(|&i| act[i]) {
            for &(t, _) in &touching[i] {
                if prow[t].is_some() {
                    continue;
                }
                let l = Mat::from_fn(nx, 1, |j, _| prep.lr.read(t, j));
                let mut hl = Mat::<f64>::zeros(h.nrows(), 1);
                matmul(hl.as_mut(), h, l.as_ref(), None, 1.0, Parallelism::None);
                let mut phl = Mat::<f64>::zeros(nx, 1);
                matmul(
                    phl.as_mut(),
                    hp.as_ref(),
                    hl.as_ref(),
                    None,
                    1.0,
                    Parallelism::None,
                );
                prow[t] = Some(Row::Dense(
                    (0..nx).map(|j| l.read(j, 0) - phl.read(j, 0)).collect(),
                ));
            }
        }
    }
    let mut trip: Vec<(usize, usize, f64)> = Vec::new();
    for t in 0..nt {
        trip.push((t, t, 0.0));
    }
    for i in 0..nq {
        if act[i] && prep.nz >= nx {
            continue; // H full column rank: no constraint on actuated rows
        }
        let list = &touching[i];
        for (x, &(t, at)) in list.iter().enumerate() {
            let rt = if act[i] {
                prow[t].as_ref().unwrap_or(&rows[t])
            } else {
                &rows[t]
            };
            for &(s, as_) in &list[..=x] {
                let rs = if act[i] {
                    prow[s].as_ref().unwrap_or(&rows[s])
                } else {
                    &rows[s]
                };
                let v = at * as_ * dot(rt, rs);
                if v != 0.0 || s == t {
                    trip.push((t, s, v));
                    if s != t {
                        trip.push((s, t, v));
                    }
                }
            }
        }
    }
    // Sort by (col, row) and merge duplicates: deterministic summation order.
    trip.sort_by(|a, b| (a.1, a.0).cmp(&(b.1, b.0)));
    let mut merged: Vec<(usize, usize, f64)> = Vec::with_capacity(trip.len());
    for (r, c, v) in trip {
        match merged.last_mut() {
            Some(last) if last.0 == r && last.1 == c => last.2 += v,
            _ => merged.push((r, c, v)),
        }
    }
    let ete = Csc::from_sorted(nt, &merged);
    let nnz = merged.len();

    // λ_max by power iteration (deterministic start).
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut v = Mat::from_fn(nt, 1, |_, _| 1.0 + 0.1 * rng.next());
    let mut lmax = 0.0;
    for _ in 0..60 {
        let nv = v.norm_l2();
        if nv == 0.0 {
            break;
        }
        v = Mat::from_fn(nt, 1, |i, _| v.read(i, 0) / nv);
        let w = ete.mul(v.as_ref());
        lmax = (0..nt).map(|i| v.read(i, 0) * w.read(i, 0)).sum::<f64>();
        v = w;
    }
    let mut info = NullInfo {
        method: "structured",
        nnz,
        lambda_max: lmax,
        ..Default::default()
    };
    if !(lmax > 0.0) {
        // No constraint at all: every direction is feasible.
        info.dim = nt;
        info.threshold = 0.0;
        return Ok((Mat::identity(nt, nt), info));
    }
    let tau = o.rank_rtol * lmax;
    info.threshold = tau;
    let shifted: Vec<(usize, usize, f64)> = merged
        .iter()
        .map(|&(r, c, v)| (r, c, if r == c { v + tau } else { v }))
        .collect();
    let smat = SparseColMat::<usize, f64>::try_new_from_triplets(nt, nt, &shifted)
        .map_err(|e| Error::numerical(format!("null space: sparse EᵀE assembly failed: {e:?}")))?;
    let chol = smat
        .as_ref()
        .sp_cholesky(Side::Lower)
        .map_err(|e| Error::numerical(format!("null space: Cholesky of EᵀE + τI failed: {e:?}")))?;

    let mut bsz = nt.min(12);
    let mut vb = orthonormalize(Mat::from_fn(nt, bsz, |_, _| rng.next()));
    let mut prev_r = usize::MAX;
    let mut done_extra = false;
    for it in 1..=200 {
        let y = chol.solve(vb.as_ref());
        let q = orthonormalize(y);
        let ay = ete.mul(q.as_ref());
        let mut tm = Mat::<f64>::zeros(bsz, bsz);
        matmul(
            tm.as_mut(),
            q.transpose(),
            ay.as_ref(),
            None,
            1.0,
            Parallelism::None,
        );
        let tm = Mat::from_fn(bsz, bsz, |i, j| 0.5 * (tm.read(i, j) + tm.read(j, i)));
        let evd = tm.selfadjoint_eigendecomposition(Side::Lower);
        let mut order: Vec<usize> = (0..bsz).collect();
        let theta: Vec<f64> = (0..bsz).map(|i| evd.s().column_vector().read(i)).collect();
        order.sort_by(|&a, &b| theta[a].total_cmp(&theta[b]));
        let u = Mat::from_fn(bsz, bsz, |i, j| evd.u().read(i, order[j]));
        let th: Vec<f64> = order.iter().map(|&j| theta[j]).collect();
        let mut vn = Mat::<f64>::zeros(nt, bsz);
        matmul(vn.as_mut(), q.as_ref(), u.as_ref(), None, 1.0, o.par);
        let mut an = Mat::<f64>::zeros(nt, bsz);
        matmul(an.as_mut(), ay.as_ref(), u.as_ref(), None, 1.0, o.par);
        let r = th.iter().filter(|&&x| x <= tau).count();
        let res: Vec<f64> = (0..bsz)
            .map(|j| {
                (0..nt)
                    .map(|i| (an.read(i, j) - th[j] * vn.read(i, j)).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        vb = vn;
        info.iterations = it;
        if r + 3 > bsz && bsz < nt {
            // Block too small to hold the null space plus guards: enlarge and continue.
            let nb = (2 * bsz).min(nt);
            let old = vb.clone();
            vb = orthonormalize(Mat::from_fn(nt, nb, |i, j| {
                if j < bsz {
                    old.read(i, j)
                } else {
                    rng.next()
                }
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
                info.largest_null = if r > 0 { th[r - 1] } else { f64::NAN };
                info.smallest_kept = if r < bsz { th[r] } else { f64::NAN };
                info.residual = res[..r].iter().fold(0.0, |a: f64, &b| a.max(b)) / lmax;
                let basis = Mat::from_fn(nt, r, |i, j| vb.read(i, j));
                return Ok((basis, info));
            }
            done_extra = true;
        }
        prev_r = r;
    }
    Err(Error::convergence(format!(
        "null space: inverse subspace iteration did not converge in {} sweeps (block {bsz})",
        info.iterations
    )))
}

fn dense(
    prep: &Prepared,
    b: MatRef<'_, f64>,
    h: MatRef<'_, f64>,
    o: &Options,
) -> Result<(Mat<f64>, NullInfo)> {
    let (nq, nt) = (prep.nq, prep.nt);
    let nx = 2 * nq;
    let par = o.par;
    let mm = |a: MatRef<'_, f64>, c: MatRef<'_, f64>| {
        let mut out = Mat::<f64>::zeros(a.nrows(), c.ncols());
        matmul(out.as_mut(), a, c, None, 1.0, par);
        out
    };
    let a = Mat::from_fn(nq, nt, |i, t| {
        prep.nz_terms[t]
            .iter()
            .find(|x| x.0 == i)
            .map_or(0.0, |x| x.1)
    });
    let ata = mm(a.transpose(), a.as_ref());
    let btb = mm(b.transpose(), b);
    let c2 = mm(
        prep.ahat.transpose(),
        mm(btb.as_ref(), prep.ahat.as_ref()).as_ref(),
    );
    let llt = mm(prep.lr.as_ref(), prep.lr.transpose());
    let pp = match (&prep.hp, prep.nz < nx) {
        (Some(hp), true) => {
            let lh = mm(mm(prep.lr.as_ref(), hp.as_ref()).as_ref(), h);
            let lph = Mat::from_fn(nt, nx, |i, j| prep.lr.read(i, j) - lh.read(i, j));
            Some(mm(lph.as_ref(), lph.transpose()))
        }
        _ => None,
    };
    let ete = Mat::from_fn(nt, nt, |i, j| {
        let v = (ata.read(i, j) - c2.read(i, j)) * llt.read(i, j);
        match &pp {
            Some(pp) => v + c2.read(i, j) * pp.read(i, j),
            None => v,
        }
    });
    let ete = Mat::from_fn(nt, nt, |i, j| 0.5 * (ete.read(i, j) + ete.read(j, i)));
    let evd = ete.selfadjoint_eigendecomposition(Side::Lower);
    let w: Vec<f64> = (0..nt).map(|i| evd.s().column_vector().read(i)).collect();
    let mut order: Vec<usize> = (0..nt).collect();
    order.sort_by(|&x, &y| w[x].total_cmp(&w[y]));
    let lmax = w[order[nt - 1]].max(0.0);
    let tau = o.rank_rtol * lmax;
    let keep: Vec<usize> = order.iter().copied().filter(|&j| w[j] <= tau).collect();
    let r = keep.len();
    let basis = Mat::from_fn(nt, r, |i, j| evd.u().read(i, keep[j]));
    let ab = mm(ete.as_ref(), basis.as_ref());
    let residual = (0..r)
        .map(|j| ab.as_ref().col(j).norm_l2())
        .fold(0.0, f64::max)
        / lmax.max(f64::MIN_POSITIVE);
    let info = NullInfo {
        method: "dense",
        dim: r,
        lambda_max: lmax,
        threshold: tau,
        largest_null: if r > 0 { w[keep[r - 1]] } else { f64::NAN },
        smallest_kept: if r < nt { w[order[r]] } else { f64::NAN },
        iterations: 0,
        residual,
        nnz: nt * nt,
    };
    Ok((basis, info))
}
