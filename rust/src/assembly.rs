//! Hadamard assembly of the redesign QP (paper Lemma 3, Eqs. 42–43, 49–50).
//!
//!   U(w) = U0 + 2 qᵀ w + wᵀ P w,   P = (ÂᵀRÂ) ∘ (Λ Y Λᵀ),   q_t = (ÂᵀRG Y Λᵀ)_tt,
//!   ‖E w‖² = wᵀ (EᵀE) w,  EᵀE = (A⊥ᵀA⊥) ∘ (Lr Lrᵀ) + (A_BᵀA_B) ∘ (Lr⊥ Lr⊥ᵀ),
//!
//! with Â = B⁺A, Λ = Lr H⁺ (rows l_tᵀH⁺), Y = H X Hᵀ, A⊥ = (I − BB⁺)A, A_B = U_Bᵀ A and
//! Lr⊥ = Lr (I − H⁺H). Cost: GEMMs of size n_t × n_z × n_z and n_t × n_t × n_z (the second
//! one only its lower triangle) plus n_t² work; no n_t × n_t × n_q tensor is ever formed.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use crate::structure::symmetrize;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
use faer::{Accum, Mat, MatRef, Par};

/// Par used by the big products.
pub fn par() -> Par {
    crate::lyapunov::default_parallelism()
}

/// out = lhs · rhs (dense).
pub fn mm(lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(lhs.nrows(), rhs.ncols());
    matmul(out.as_mut(), Accum::Replace, lhs, rhs, 1.0, par());
    out
}

/// a · aᵀ, symmetric by construction: over a's non-zeros when they are few (each column j
/// adds its c_j² products; chosen when Σ c_j² is below 1/[`SPARSE_GRAM_GAIN`] of the dense
/// product's m²·n/2, as for the acceleration rows of a structure with a local controller),
/// else on the lower triangle by GEMM and mirrored.
pub fn gram_rows(a: MatRef<'_, f64>) -> Mat<f64> {
    let (m, n) = (a.nrows(), a.ncols());
    let mut cols: Vec<Vec<(usize, f64)>> = Vec::with_capacity(n);
    let mut work = 0.0f64;
    let dense_work = 0.5 * (m as f64) * (m as f64) * (n as f64);
    for j in 0..n {
        let c: Vec<(usize, f64)> = (0..m)
            .filter(|&i| a[(i, j)] != 0.0)
            .map(|i| (i, a[(i, j)]))
            .collect();
        work += (c.len() * c.len()) as f64;
        if work * SPARSE_GRAM_GAIN > dense_work {
            return sym_product(a, a);
        }
        cols.push(c);
    }
    let mut out = Mat::<f64>::zeros(m, m);
    for c in &cols {
        for &(k, vk) in c {
            for &(i, vi) in c.iter().filter(|&&(i, _)| i >= k) {
                out[(i, k)] += vi * vk;
            }
        }
    }
    for k in 0..m {
        for i in k + 1..m {
            out[(k, i)] = out[(i, k)];
        }
    }
    out
}

/// How many times fewer multiply–adds the sparse path of [`gram_rows`] must need than the
/// dense one to be taken (it runs on one thread, without SIMD).
pub const SPARSE_GRAM_GAIN: f64 = 64.0;

/// lhs · rhsᵀ where the result is known to be symmetric (lower triangle computed, mirrored).
pub fn sym_product(lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>) -> Mat<f64> {
    let n = lhs.nrows();
    let mut out = Mat::<f64>::zeros(n, n);
    tri_matmul(
        out.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        lhs,
        BlockStructure::Rectangular,
        rhs.transpose(),
        BlockStructure::Rectangular,
        1.0,
        par(),
    );
    for j in 0..n {
        for i in 0..j {
            out[(i, j)] = out[(j, i)];
        }
    }
    out
}

/// Rows of Λ with at most this fraction of nonzeros take the sparse path in [`lam_y_lamt`].
pub const SPARSE_ROW_FRACTION: f64 = 0.125;

/// (Λ Y, Λ Y Λᵀ) for symmetric Y. Dense rows of Λ go through GEMMs (the symmetric product
/// on its lower triangle); sparse rows (stiffness and damping terms touch a few coordinates)
/// cost nnz·(n_z + n_t) instead of n_z²  + n_t·n_z each.
pub fn lam_y_lamt(lam: MatRef<'_, f64>, y: MatRef<'_, f64>) -> (Mat<f64>, Mat<f64>) {
    let (nt, nz) = (lam.nrows(), lam.ncols());
    let limit = ((nz as f64) * SPARSE_ROW_FRACTION) as usize;
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::with_capacity(nt);
    let mut dense: Vec<usize> = Vec::new();
    for t in 0..nt {
        let mut r = Vec::new();
        for k in 0..nz {
            let v = lam[(t, k)];
            if v != 0.0 {
                r.push((k, v));
                if r.len() > limit {
                    break;
                }
            }
        }
        if r.len() > limit {
            dense.push(t);
            rows.push(Vec::new());
        } else {
            rows.push(r);
        }
    }
    if dense.len() * 4 > nt * 3 {
        // mostly dense: two GEMMs
        let ly = mm(lam, y);
        let p = sym_product(ly.as_ref(), lam);
        return (ly, p);
    }
    // Λ Y, stored transposed (n_z × n_t) so every sparse row is a sum of contiguous columns
    let mut lyt = Mat::<f64>::zeros(nz, nt);
    let lam_d = Mat::<f64>::from_fn(dense.len(), nz, |i, k| lam[(dense[i], k)]);
    if !dense.is_empty() {
        let ydt = mm(y, lam_d.transpose()); // Y Λ_Dᵀ = (Λ_D Y)ᵀ
        for (c, &t) in dense.iter().enumerate() {
            lyt.as_mut().col_mut(t).copy_from(ydt.as_ref().col(c));
        }
    }
    for t in 0..nt {
        for &(k, v) in &rows[t] {
            let src = y.col(k);
            let mut dst = lyt.as_mut().col_mut(t);
            for i in 0..nz {
                dst[i] += v * src[i];
            }
        }
    }
    let ly = lyt.transpose().to_owned(); // n_t × n_z
    // P = (ΛY) Λᵀ: column t = Σ_k λ_tk (ΛY)[:, k] for sparse t; GEMM for the dense ones
    let mut p = Mat::<f64>::zeros(nt, nt);
    if !dense.is_empty() {
        let pd = mm(ly.as_ref(), lam_d.transpose()); // n_t × n_D
        for (c, &t) in dense.iter().enumerate() {
            p.as_mut().col_mut(t).copy_from(pd.as_ref().col(c));
        }
    }
    for t in 0..nt {
        for &(k, v) in &rows[t] {
            let src = ly.col(k);
            let mut dst = p.as_mut().col_mut(t);
            for i in 0..nt {
                dst[i] += v * src[i];
            }
        }
    }
    symmetrize(&mut p);
    (ly, p)
}

/// P, q and U0 of the power (paper Eqs. 42–43 with the multipliers removed).
#[derive(Debug, Clone)]
pub struct PowerQp {
    /// n_t × n_t, symmetric positive semidefinite.
    pub p: Mat<f64>,
    /// n_t.
    pub q: Vec<f64>,
    /// U0 = trace(R G Y Gᵀ), the power before redesign.
    pub u0: f64,
}

/// Assemble P, q, U0 from Â = B⁺A (n_u × n_t), Λ = Lr H⁺ (n_t × n_z), Y = H X Hᵀ, R, G.
pub fn power_qp(
    ahat: MatRef<'_, f64>,
    lam: MatRef<'_, f64>,
    y: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    g: MatRef<'_, f64>,
) -> PowerQp {
    let nt = ahat.ncols();
    let (ly, mut p) = lam_y_lamt(lam, y);
    // ÂᵀRÂ (inner dimension n_u, cheap)
    let ra = mm(r, ahat); // n_u × n_t
    let ar = ahat.transpose().to_owned();
    let p1 = mm(ar.as_ref(), ra.as_ref());
    for j in 0..nt {
        for i in j..nt {
            let v = p[(i, j)] * 0.5 * (p1[(i, j)] + p1[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
    // q_t = Σ_z (ÂᵀRG)_{tz} (ΛY)_{tz}
    let rg = mm(r, g); // n_u × n_z
    let w = mm(ar.as_ref(), rg.as_ref()); // n_t × n_z
    let nz = lam.ncols();
    let q: Vec<f64> = (0..nt)
        .map(|t| (0..nz).map(|z| w[(t, z)] * ly[(t, z)]).sum())
        .collect();
    // U0 = trace(R G Y Gᵀ) = Σ (RG) ∘ (G Y)
    let gy = mm(g, y);
    let mut u0 = 0.0;
    for j in 0..gy.ncols() {
        for i in 0..gy.nrows() {
            u0 += rg[(i, j)] * gy[(i, j)];
        }
    }
    PowerQp { p, q, u0 }
}

/// Columns (or rows) whose norm is at most this fraction of the original's are exact zeros
/// after a projection (cancellation noise), so the Gram matrices skip them.
pub const PROJECTION_ZERO_RTOL: f64 = 1e-13;

/// EᵀE, the Gram matrix of the closed-loop constraint (Lemma 1, Eq. 23) over the terms.
///
/// `a`: n_q × n_t terms; `lr`: n_t × 2n_q rows l_tᵀ; `ub`: orthonormal basis of range(B);
/// `vh`: orthonormal basis of the row space of H (2n_q × n_z), `None` when H is square
/// (invertible: the second part vanishes). Only the terms whose
/// projections are nonzero enter the big products (actuated terms drop out of the first
/// part; with H invertible the second part vanishes).
pub fn constraint_gram(
    a: MatRef<'_, f64>,
    lr: MatRef<'_, f64>,
    ub: MatRef<'_, f64>,
    vh: Option<MatRef<'_, f64>>,
) -> Mat<f64> {
    let nt = a.ncols();
    let nq = a.nrows();
    let nx = lr.ncols();
    let mut ete = Mat::<f64>::zeros(nt, nt);
    // A_B = U_Bᵀ A, A⊥ = A − U_B A_B
    let ab = mm(ub.transpose(), a);
    let aperp = a - ub * &ab;
    let anorm: Vec<f64> = (0..nt).map(|t| a.col(t).norm_l2()).collect();
    // Part 1: (A⊥ᵀA⊥) ∘ (Lr Lrᵀ) on the terms with A⊥ e_t ≠ 0.
    let idx1: Vec<usize> = (0..nt)
        .filter(|&t| aperp.col(t).norm_l2() > PROJECTION_ZERO_RTOL * anorm[t])
        .collect();
    if !idx1.is_empty() {
        let ap = Mat::<f64>::from_fn(nq, idx1.len(), |i, c| aperp[(i, idx1[c])]);
        let l1 = Mat::<f64>::from_fn(idx1.len(), nx, |r, j| lr[(idx1[r], j)]);
        let g_a = gram_rows(ap.transpose());
        let g_l = gram_rows(l1.as_ref());
        for (cj, &j) in idx1.iter().enumerate() {
            for (ci, &i) in idx1.iter().enumerate() {
                ete[(i, j)] += g_a[(ci, cj)] * g_l[(ci, cj)];
            }
        }
    }
    // Part 2: (A_BᵀA_B) ∘ (Lr⊥ Lr⊥ᵀ), Lr⊥ = Lr − (Lr V_H) V_Hᵀ, when H is not invertible.
    if let Some(vh) = vh.filter(|v| v.ncols() < nx) {
        let lv = mm(lr, vh);
        let lperp = lr - &lv * vh.transpose();
        let idx2: Vec<usize> = (0..nt)
            .filter(|&t| {
                let ln = lr.row(t).norm_l2();
                ab.col(t).norm_l2() > PROJECTION_ZERO_RTOL * anorm[t]
                    && lperp.row(t).norm_l2() > PROJECTION_ZERO_RTOL * ln
            })
            .collect();
        if !idx2.is_empty() {
            let a2 = Mat::<f64>::from_fn(ab.nrows(), idx2.len(), |i, c| ab[(i, idx2[c])]);
            let l2 = Mat::<f64>::from_fn(idx2.len(), nx, |r, j| lperp[(idx2[r], j)]);
            let g_a = gram_rows(a2.transpose());
            let g_l = gram_rows(l2.as_ref());
            for (cj, &j) in idx2.iter().enumerate() {
                for (ci, &i) in idx2.iter().enumerate() {
                    ete[(i, j)] += g_a[(ci, cj)] * g_l[(ci, cj)];
                }
            }
        }
    }
    symmetrize(&mut ete);
    ete
}

/// Sparse linking matrix T (n_terms × n_vars) from design variables to term changes: w = T g.
#[derive(Debug, Clone)]
pub struct Linking {
    pub n_terms: usize,
    pub n_vars: usize,
    /// (term, variable, weight) triplets; duplicates add up.
    pub entries: Vec<(usize, usize, f64)>,
    identity: bool,
}

impl Linking {
    /// T = I (lumped structures: one design variable per term).
    pub fn identity(n: usize) -> Linking {
        Linking {
            n_terms: n,
            n_vars: n,
            entries: (0..n).map(|i| (i, i, 1.0)).collect(),
            identity: true,
        }
    }
    /// From triplets (checked by the caller: indices in range, weights finite).
    pub fn from_triplets(
        n_terms: usize,
        n_vars: usize,
        entries: Vec<(usize, usize, f64)>,
    ) -> Linking {
        Linking {
            n_terms,
            n_vars,
            entries,
            identity: false,
        }
    }
    pub fn is_identity(&self) -> bool {
        self.identity
    }
    /// w = T g.
    pub fn apply(&self, g: &[f64]) -> Vec<f64> {
        if self.identity {
            return g.to_vec();
        }
        let mut w = vec![0.0; self.n_terms];
        for &(t, v, x) in &self.entries {
            w[t] += x * g[v];
        }
        w
    }
    /// Tᵀ w.
    pub fn apply_t(&self, w: &[f64]) -> Vec<f64> {
        if self.identity {
            return w.to_vec();
        }
        let mut g = vec![0.0; self.n_vars];
        for &(t, v, x) in &self.entries {
            g[v] += x * w[t];
        }
        g
    }
    /// Tᵀ S T for a symmetric n_t × n_t matrix S (sparse T: cost nnz·(n_t + n_v)).
    pub fn congruence(&self, s: MatRef<'_, f64>) -> Mat<f64> {
        if self.identity {
            return s.to_owned();
        }
        let nt = self.n_terms;
        // S T: n_t × n_v
        let mut st = Mat::<f64>::zeros(nt, self.n_vars);
        for &(t, v, x) in &self.entries {
            for i in 0..nt {
                st[(i, v)] += x * s[(i, t)];
            }
        }
        let mut out = Mat::<f64>::zeros(self.n_vars, self.n_vars);
        for &(t, v, x) in &self.entries {
            for j in 0..self.n_vars {
                out[(v, j)] += x * st[(t, j)];
            }
        }
        symmetrize(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det_mat(r: usize, c: usize, seed: u64) -> Mat<f64> {
        let mut x = seed;
        Mat::from_fn(r, c, |_, _| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    #[test]
    fn power_qp_matches_dense_formula() {
        // U(w) = trace(R Ga Y Gaᵀ) with Ga = G + Â diag(w) Λ
        let (nu, nz, nt) = (2, 4, 5);
        let ahat = det_mat(nu, nt, 1);
        let lam = det_mat(nt, nz, 2);
        let c = det_mat(nz, nz, 3);
        let y = &c * c.transpose();
        let r = Mat::<f64>::identity(nu, nu);
        let g = det_mat(nu, nz, 4);
        let qp = power_qp(
            ahat.as_ref(),
            lam.as_ref(),
            y.as_ref(),
            r.as_ref(),
            g.as_ref(),
        );
        let w = [0.3, -0.2, 0.5, 0.1, -0.4];
        let mut ga = g.clone();
        for t in 0..nt {
            for i in 0..nu {
                for j in 0..nz {
                    ga[(i, j)] += w[t] * ahat[(i, t)] * lam[(t, j)];
                }
            }
        }
        let m = &r * &ga * &y * ga.transpose();
        let u_direct: f64 = (0..nu).map(|i| m[(i, i)]).sum();
        let mut u = qp.u0;
        for i in 0..nt {
            u += 2.0 * qp.q[i] * w[i];
            for j in 0..nt {
                u += w[i] * qp.p[(i, j)] * w[j];
            }
        }
        assert!((u - u_direct).abs() < 1e-12 * u_direct.abs().max(1.0));
    }

    #[test]
    fn sparse_rows_match_dense_products() {
        let (nt, nz) = (40, 24);
        let dense = det_mat(nt, nz, 11);
        // rows 0..30 sparse (2 nonzeros), the rest dense
        let lam = Mat::<f64>::from_fn(nt, nz, |t, k| {
            if t >= 30 || k == t % nz || k == (t * 7 + 3) % nz {
                dense[(t, k)]
            } else {
                0.0
            }
        });
        let c = det_mat(nz, nz, 12);
        let y = &c * c.transpose();
        let (ly, p) = lam_y_lamt(lam.as_ref(), y.as_ref());
        let ly0 = &lam * &y;
        let p0 = &ly0 * lam.transpose();
        assert!((ly - &ly0).norm_l2() <= 1e-13 * ly0.norm_l2());
        assert!((p - &p0).norm_l2() <= 1e-13 * p0.norm_l2());
    }

    #[test]
    fn linking_congruence() {
        let s = det_mat(3, 3, 9);
        let s = &s * s.transpose();
        let t = Linking::from_triplets(3, 2, vec![(0, 0, 1.0), (1, 0, 2.0), (2, 1, -1.0)]);
        let td = Mat::<f64>::from_fn(3, 2, |i, j| match (i, j) {
            (0, 0) => 1.0,
            (1, 0) => 2.0,
            (2, 1) => -1.0,
            _ => 0.0,
        });
        let want = td.transpose() * &s * &td;
        assert!((t.congruence(s.as_ref()) - want).norm_l2() < 1e-12);
    }

    #[test]
    fn gram_rows_sparse_and_dense_agree() {
        // a banded 80 × 400 (3 non-zeros per column: the sparse path) and a dense one (the
        // GEMM path), each against a · aᵀ
        let dense = det_mat(80, 400, 5);
        let banded = Mat::<f64>::from_fn(80, 400, |i, j| {
            if (j / 5).abs_diff(i) <= 1 {
                dense[(i, j)]
            } else {
                0.0
            }
        });
        for a in [&banded, &dense] {
            let g = gram_rows(a.as_ref());
            let want = a * a.transpose();
            assert!((&g - &want).norm_l2() <= 1e-14 * want.norm_l2());
            assert_eq!(g, g.transpose(), "exactly symmetric");
        }
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use std::time::Instant;

    /// `cargo test --release --lib assembly::timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn assembly_phases_3000_2000() {
        let (nt, nz, nu) = (3000, 2000, 6);
        let mut x = 1u64;
        let mut rnd = |r: usize, c: usize| {
            Mat::<f64>::from_fn(r, c, |_, _| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            })
        };
        let ahat = rnd(nu, nt);
        let lam = rnd(nt, nz);
        let w = rnd(nz, nz);
        let y = &w * w.transpose();
        let r = Mat::<f64>::identity(nu, nu);
        let g = rnd(nu, nz);
        let t = Instant::now();
        let ly = mm(lam.as_ref(), y.as_ref());
        eprintln!("GEMM1 {:?}", t.elapsed());
        let t = Instant::now();
        let _p = sym_product(ly.as_ref(), lam.as_ref());
        eprintln!("tri GEMM2 + mirror {:?}", t.elapsed());
        let t = Instant::now();
        let _p2 = mm(ly.as_ref(), lam.transpose());
        eprintln!("full GEMM2 {:?}", t.elapsed());
        let t = Instant::now();
        let _qp = power_qp(
            ahat.as_ref(),
            lam.as_ref(),
            y.as_ref(),
            r.as_ref(),
            g.as_ref(),
        );
        eprintln!("power_qp total {:?}", t.elapsed());
    }
}
