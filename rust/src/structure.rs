//! Elementary rank-one terms, the structure matrices M, D, K, the ideal closed loop and L.
//!
//! A term t is a vector a_t over the n_q coordinates and a kind (stiffness acts on q,
//! damping on q', mass on q''); a change w_t of the term adds w_t a_t a_tᵀ to K, D or M
//! (paper Eqs. 10–15: the columns of Bk, Bd, Bm are the terms of a lumped structure).
//! The passive force of the changes is F x with F = Σ_t w_t a_t l_tᵀ, where
//! l_tᵀ = a_tᵀ L_κ picks q, q' or the ideal q'' = M⁻¹(BGH − [K D]) x (paper Eq. 21).

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use crate::check;
use crate::error::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::DenseSolveCore;
use faer::{Accum, Mat, MatRef, Side};

/// What a term acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Adds w a aᵀ to K (acts on q).
    Stiffness,
    /// Adds w a aᵀ to D (acts on q').
    Damping,
    /// Adds w a aᵀ to M (acts on q'').
    Mass,
}

impl Kind {
    /// 0 = stiffness, 1 = damping, 2 = mass (the Python convention).
    pub fn from_code(c: i64) -> Option<Kind> {
        match c {
            0 => Some(Kind::Stiffness),
            1 => Some(Kind::Damping),
            2 => Some(Kind::Mass),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Kind::Stiffness => "stiffness",
            Kind::Damping => "damping",
            Kind::Mass => "mass",
        }
    }
}

/// Σ_t w_t a_t a_tᵀ over the terms of one kind (n_q × n_q).
pub fn term_sum(a: MatRef<'_, f64>, kinds: &[Kind], w: &[f64], kind: Kind) -> Mat<f64> {
    let nq = a.nrows();
    let mut out = Mat::<f64>::zeros(nq, nq);
    for (t, (&kd, &wt)) in kinds.iter().zip(w).enumerate() {
        if kd != kind || wt == 0.0 {
            continue;
        }
        let col = a.col(t);
        for j in 0..nq {
            let aj = col[j] * wt;
            if aj == 0.0 {
                continue;
            }
            for i in 0..nq {
                out[(i, j)] += col[i] * aj;
            }
        }
    }
    out
}

/// Relative tolerance for the rank of B and H (singular values ≤ tol·σ_max·max(n, m) are zero).
pub const RANK_RTOL: f64 = 1e-12;

/// B⁺ and an orthonormal basis of range(B), for B of full column rank (`name` for messages).
pub fn pinv_full_column_rank(name: &str, b: MatRef<'_, f64>) -> Result<(Mat<f64>, Mat<f64>)> {
    let (n, m) = (b.nrows(), b.ncols());
    if m == 0 {
        return Err(Error::input(format!("{name}: has no columns")));
    }
    if m > n {
        return Err(Error::input(format!(
            "{name}: must have full column rank, but it has more columns ({m}) than rows ({n})"
        )));
    }
    let svd = b.thin_svd().map_err(|e| {
        Error::numerical(format!(
            "{name}: singular value decomposition failed ({e:?})"
        ))
    })?;
    let s = svd.S();
    let smax = (0..m).map(|i| s[i]).fold(0.0, f64::max);
    let smin = (0..m).map(|i| s[i]).fold(f64::INFINITY, f64::min);
    if !(smax > 0.0) || smin <= RANK_RTOL * smax * (n.max(m) as f64) {
        return Err(Error::input(format!(
            "{name}: must have full column rank (independent actuators); smallest singular value {smin:.3e}, largest {smax:.3e}"
        )));
    }
    let u = svd.U().to_owned(); // n × m orthonormal, range(B)
    let v = svd.V();
    // B⁺ = V S⁻¹ Uᵀ
    let pinv = Mat::<f64>::from_fn(m, n, |i, j| {
        let mut acc = 0.0;
        for k in 0..m {
            acc += v[(i, k)] * u[(j, k)] / s[k];
        }
        acc
    });
    Ok((pinv, u))
}

/// H⁺ and an orthonormal basis (as columns) of the row space of H, for H of full row rank.
pub fn pinv_full_row_rank(name: &str, h: MatRef<'_, f64>) -> Result<(Mat<f64>, Mat<f64>)> {
    let (nz, nx) = (h.nrows(), h.ncols());
    if nz == 0 {
        return Err(Error::input(format!("{name}: has no rows")));
    }
    if nz > nx {
        return Err(Error::input(format!(
            "{name}: must have full row rank (independent sensors), but it has more rows ({nz}) than columns ({nx})"
        )));
    }
    if is_identity(h) {
        // H = I (full-state feedback): no factorisation needed.
        return Ok((Mat::identity(nx, nx), Mat::identity(nx, nx)));
    }
    let ht = h.transpose().to_owned();
    let (pinv_t, basis) = pinv_full_column_rank(name, ht.as_ref()).map_err(|e| {
        Error::input(e.msg.replace(
            "full column rank (independent actuators)",
            "full row rank (independent sensors)",
        ))
    })?;
    // (Hᵀ)⁺ = (H⁺)ᵀ
    Ok((pinv_t.transpose().to_owned(), basis))
}

/// Validated structure + controller, with the ideal closed loop precomputed.
#[derive(Debug, Clone)]
pub struct Plant {
    pub nq: usize,
    pub m: Mat<f64>,
    pub d: Mat<f64>,
    pub k: Mat<f64>,
    pub b: Mat<f64>,
    pub h: Mat<f64>,
    pub g: Mat<f64>,
    /// M⁻¹
    pub minv: Mat<f64>,
    /// Ideal q'' map: M⁻¹(BGH − [K D]) (n_q × 2n_q), the lower block of L (paper Eq. 21).
    pub acc: Mat<f64>,
    /// Ideal closed-loop state matrix A + Bs G H (2n_q × 2n_q, paper Eq. 29–30).
    pub acl: Mat<f64>,
}

/// Symmetric positive definiteness by Cholesky; names the argument.
pub fn require_spd(name: &str, a: MatRef<'_, f64>) -> Result<()> {
    check::symmetric(name, a)?;
    if a.nrows() == 0 {
        return Ok(());
    }
    if a.llt(Side::Lower).is_err() {
        return Err(Error::input(format!("{name}: must be positive definite")));
    }
    Ok(())
}

/// State matrix [0 I; −M⁻¹K −M⁻¹D] + [0; M⁻¹B] G H for any M, D, K (M invertible).
pub fn closed_loop(
    minv: MatRef<'_, f64>,
    d: MatRef<'_, f64>,
    k: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    gain: MatRef<'_, f64>,
    h: MatRef<'_, f64>,
) -> Mat<f64> {
    let nq = minv.nrows();
    let mut kd = Mat::<f64>::zeros(nq, 2 * nq);
    kd.as_mut().submatrix_mut(0, 0, nq, nq).copy_from(k);
    kd.as_mut().submatrix_mut(0, nq, nq, nq).copy_from(d);
    // full-state feedback (H = I, the common case): skip the n_x³ product with the identity
    let bgh = if is_identity(h) {
        b * gain
    } else {
        b * gain * h
    };
    let lower = minv * (&bgh - &kd);
    let mut acl = Mat::<f64>::zeros(2 * nq, 2 * nq);
    for i in 0..nq {
        acl[(i, nq + i)] = 1.0;
    }
    acl.as_mut()
        .submatrix_mut(nq, 0, nq, 2 * nq)
        .copy_from(&lower);
    acl
}

impl Plant {
    /// Check M (SPD), D, K (symmetric), B (n_q × n_u, full column rank), H (n_z × 2n_q, full row
    /// rank), G (n_u × n_z); build M⁻¹, the ideal q'' map and the closed-loop matrix.
    pub fn new(
        m: MatRef<'_, f64>,
        d: MatRef<'_, f64>,
        k: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        h: MatRef<'_, f64>,
        g: MatRef<'_, f64>,
    ) -> Result<Plant> {
        let nq = check::square("M", m)?;
        if nq == 0 {
            return Err(Error::input(
                "M: the structure has no coordinates (n_q = 0)",
            ));
        }
        check::symmetric("M", m)?;
        check::shape("D", d, Some(nq), Some(nq))?;
        check::symmetric("D", d)?;
        check::shape("K", k, Some(nq), Some(nq))?;
        check::symmetric("K", k)?;
        check::shape("B", b, Some(nq), None)?;
        check::finite("B", b)?;
        check::shape("H", h, None, Some(2 * nq))?;
        check::finite("H", h)?;
        let (nu, nz) = (b.ncols(), h.nrows());
        check::shape("G", g, Some(nu), Some(nz))?;
        check::finite("G", g)?;
        pinv_full_column_rank("B", b)?;
        pinv_full_row_rank("H", h)?;
        let chol = m
            .llt(Side::Lower)
            .map_err(|_| Error::input("M: must be positive definite"))?;
        let minv = chol.inverse();
        let acl = closed_loop(minv.as_ref(), d, k, b, g, h);
        let acc = acl.as_ref().submatrix(nq, 0, nq, 2 * nq).to_owned();
        Ok(Plant {
            nq,
            m: m.to_owned(),
            d: d.to_owned(),
            k: k.to_owned(),
            b: b.to_owned(),
            h: h.to_owned(),
            g: g.to_owned(),
            minv,
            acc,
            acl,
        })
    }

    /// Default disturbance X0 = [0; M⁻¹][0; M⁻¹]ᵀ (a unit impulse at each coordinate).
    pub fn default_x0(&self) -> Mat<f64> {
        let nq = self.nq;
        let mm = &self.minv * &self.minv; // M⁻¹ M⁻ᵀ (M⁻¹ symmetric)
        let mut x0 = Mat::<f64>::zeros(2 * nq, 2 * nq);
        x0.as_mut().submatrix_mut(nq, nq, nq, nq).copy_from(&mm);
        symmetrize(&mut x0);
        x0
    }

    /// Largest real part of the closed-loop eigenvalues.
    pub fn spectral_abscissa(&self) -> f64 {
        crate::schur::spectral_abscissa(self.acl.as_ref())
    }

    /// Rows l_tᵀ = a_tᵀ L_κ of the terms (n_t × 2n_q).
    pub fn term_rows(&self, a: MatRef<'_, f64>, kinds: &[Kind]) -> Mat<f64> {
        let nq = self.nq;
        let nt = a.ncols();
        let mut lr = Mat::<f64>::zeros(nt, 2 * nq);
        let mass: Vec<usize> = (0..nt).filter(|&t| kinds[t] == Kind::Mass).collect();
        for t in 0..nt {
            match kinds[t] {
                Kind::Stiffness => {
                    for i in 0..nq {
                        lr[(t, i)] = a[(i, t)];
                    }
                }
                Kind::Damping => {
                    for i in 0..nq {
                        lr[(t, nq + i)] = a[(i, t)];
                    }
                }
                Kind::Mass => {}
            }
        }
        if !mass.is_empty() {
            // Mass terms touch a few coordinates (FE element DOFs, one lumped mass): the rows
            // a_tᵀ acc from the non-zeros of a_t (rows of acc read contiguously from accᵀ),
            // one GEMM when the terms are dense.
            let nnz: usize = mass
                .iter()
                .map(|&t| (0..nq).filter(|&i| a[(i, t)] != 0.0).count())
                .sum();
            if nnz * 8 < mass.len() * nq {
                let acct = self.acc.transpose().to_owned(); // n_x × n_q: column i = row i of acc
                for &t in &mass {
                    for i in (0..nq).filter(|&i| a[(i, t)] != 0.0) {
                        let ai = a[(i, t)];
                        let col = acct.col(i);
                        for j in 0..2 * nq {
                            lr[(t, j)] += ai * col[j];
                        }
                    }
                }
            } else {
                let am = Mat::<f64>::from_fn(mass.len(), nq, |r, i| a[(i, mass[r])]);
                let mut rows = Mat::<f64>::zeros(mass.len(), 2 * nq);
                matmul(
                    rows.as_mut(),
                    Accum::Replace,
                    am.as_ref(),
                    self.acc.as_ref(),
                    1.0,
                    crate::lyapunov::default_parallelism(),
                );
                for (r, &t) in mass.iter().enumerate() {
                    for j in 0..2 * nq {
                        lr[(t, j)] = rows[(r, j)];
                    }
                }
            }
        }
        lr
    }
}

/// Whether `a` is exactly the identity (full-state measurement H = I takes shortcuts).
pub fn is_identity(a: MatRef<'_, f64>) -> bool {
    a.nrows() == a.ncols()
        && (0..a.ncols())
            .all(|j| (0..a.nrows()).all(|i| a[(i, j)] == if i == j { 1.0 } else { 0.0 }))
}

/// a ← (a + aᵀ)/2 in place.
pub fn symmetrize(a: &mut Mat<f64>) {
    let n = a.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}

/// Eigenvalues (ascending) and orthonormal eigenvectors (columns) of the symmetric matrix
/// `a`, whose lower triangle is read. `what` names the matrix in the error when the
/// eigenvalue iteration fails (non-finite entries or no convergence).
pub fn sym_eigen(a: MatRef<'_, f64>, what: &str) -> Result<(Vec<f64>, Mat<f64>)> {
    let evd = a.self_adjoint_eigen(Side::Lower).map_err(|e| {
        Error::numerical(format!(
            "{what}: symmetric eigenvalue solver failed ({e:?})"
        ))
    })?;
    let n = a.nrows();
    let s = evd.S();
    let w = (0..n).map(|i| s[i]).collect();
    Ok((w, evd.U().to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinv_and_rank() {
        let b = Mat::<f64>::from_fn(3, 2, |i, j| if i == j + 1 { 1.0 } else { 0.0 });
        let (bp, _) = pinv_full_column_rank("B", b.as_ref()).unwrap();
        let id = &bp * &b;
        assert!((id - Mat::<f64>::identity(2, 2)).norm_l2() < 1e-14);
        let bad = Mat::<f64>::from_fn(3, 2, |i, _| i as f64);
        let e = pinv_full_column_rank("B", bad.as_ref()).unwrap_err();
        assert!(e.msg.starts_with("B: must have full column rank"));
        let e = pinv_full_row_rank("H", bad.transpose()).unwrap_err();
        assert!(e.msg.contains("full row rank"), "{}", e.msg);
    }
}
