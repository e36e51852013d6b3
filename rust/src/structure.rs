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

/// The term vectors a_t (n_q × n_t) in compressed sparse columns: column t holds the
/// non-zeros of a_t, rows strictly increasing. A finite-element term touches the few DOFs of
/// its element (a truss member ≤ 6), so the n_q × n_t dense array would be almost all zeros.
#[derive(Debug, Clone, PartialEq)]
pub struct Terms {
    nq: usize,
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
}

impl Terms {
    /// From CSC arrays (`ptr` of length n_t + 1); checks the structure and the values
    /// (`Input` errors name `terms`). Explicit zeros are dropped.
    pub fn from_csc(nq: usize, ptr: Vec<usize>, idx: Vec<usize>, val: Vec<f64>) -> Result<Terms> {
        if ptr.is_empty() || ptr[0] != 0 || *ptr.last().unwrap_or(&0) != idx.len() {
            return Err(Error::input(
                "terms: column pointers must start at 0 and end at the number of stored entries",
            ));
        }
        if idx.len() != val.len() {
            return Err(Error::input(format!(
                "terms: {} row indices but {} values",
                idx.len(),
                val.len()
            )));
        }
        let nt = ptr.len() - 1;
        let mut out = Terms {
            nq,
            ptr: Vec::with_capacity(nt + 1),
            idx: Vec::with_capacity(idx.len()),
            val: Vec::with_capacity(val.len()),
        };
        out.ptr.push(0);
        for t in 0..nt {
            let (a, b) = (ptr[t], ptr[t + 1]);
            if b < a {
                return Err(Error::input(format!(
                    "terms: column pointers decrease at column {t}"
                )));
            }
            let mut last: Option<usize> = None;
            for k in a..b {
                let (i, v) = (idx[k], val[k]);
                if i >= nq || last.is_some_and(|l| i <= l) {
                    return Err(Error::input(format!(
                        "terms: column {t}: row index {i} out of range (n_q = {nq}) or not increasing"
                    )));
                }
                if !v.is_finite() {
                    return Err(Error::input(format!(
                        "terms: entry ({i}, {t}) is not finite ({v})"
                    )));
                }
                last = Some(i);
                if v != 0.0 {
                    out.idx.push(i);
                    out.val.push(v);
                }
            }
            out.ptr.push(out.idx.len());
        }
        Ok(out)
    }

    /// The non-zeros of a dense n_q × n_t array (non-finite entries are kept and refused by
    /// the problem's validation).
    pub fn from_dense(a: MatRef<'_, f64>) -> Terms {
        let mut ptr = vec![0usize];
        let (mut idx, mut val) = (Vec::new(), Vec::new());
        for t in 0..a.ncols() {
            for i in 0..a.nrows() {
                let v = a[(i, t)];
                if v != 0.0 {
                    idx.push(i);
                    val.push(v);
                }
            }
            ptr.push(idx.len());
        }
        Terms {
            nq: a.nrows(),
            ptr,
            idx,
            val,
        }
    }

    /// n_q.
    pub fn nrows(&self) -> usize {
        self.nq
    }

    /// n_t.
    pub fn ncols(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Stored non-zeros.
    pub fn nnz(&self) -> usize {
        self.idx.len()
    }

    /// Row indices and values of a_t.
    pub fn col(&self, t: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.ptr[t], self.ptr[t + 1]);
        (&self.idx[a..b], &self.val[a..b])
    }

    /// The first non-finite value, as (row, column, value).
    pub fn first_non_finite(&self) -> Option<(usize, usize, f64)> {
        (0..self.ncols()).find_map(|t| {
            let (ix, vx) = self.col(t);
            ix.iter()
                .zip(vx)
                .find(|(_, v)| !v.is_finite())
                .map(|(&i, &v)| (i, t, v))
        })
    }

    /// The dense n_q × n_t array (for the dense strategies of small problems).
    pub fn to_dense(&self) -> Mat<f64> {
        let mut a = Mat::<f64>::zeros(self.nq, self.ncols());
        for t in 0..self.ncols() {
            let (ix, vx) = self.col(t);
            for (&i, &v) in ix.iter().zip(vx) {
                a[(i, t)] = v;
            }
        }
        a
    }

    /// Bytes held.
    pub fn bytes(&self) -> f64 {
        (8 * (self.ptr.len() + 2 * self.idx.len())) as f64
    }
}

/// Σ_t w_t a_t a_tᵀ over the terms of one kind (n_q × n_q).
pub fn term_sum(a: &Terms, kinds: &[Kind], w: &[f64], kind: Kind) -> Mat<f64> {
    let nq = a.nrows();
    let mut out = Mat::<f64>::zeros(nq, nq);
    for (t, (&kd, &wt)) in kinds.iter().zip(w).enumerate() {
        if kd != kind || wt == 0.0 {
            continue;
        }
        let (ix, vx) = a.col(t);
        for (&j, &vj) in ix.iter().zip(vx) {
            let aj = vj * wt;
            for (&i, &vi) in ix.iter().zip(vx) {
                out[(i, j)] += vi * aj;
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

/// A dynamic output-feedback controller xc' = Ac xc + Bc y, u = Cc xc + Dc y with y = H x
/// (Dc is the problem's gain G): Ac (n_c × n_c), Bc (n_c × n_z), Cc (n_u × n_c).
#[derive(Debug, Clone, Copy)]
pub struct Controller<'a> {
    pub a: MatRef<'a, f64>,
    pub b: MatRef<'a, f64>,
    pub c: MatRef<'a, f64>,
}

/// Validated structure + controller: M⁻¹ and the ideal acceleration map over the loop's
/// state ξ = (q, q', xc) (ξ = x = (q, q') for a static gain, n_c = 0). The ideal closed loop
/// is [0 I 0; acc; ctrl] and is never stored whole; the inputs themselves are not copied.
#[derive(Debug, Clone)]
pub struct Plant {
    pub nq: usize,
    /// Controller states n_c (0 for a static gain u = G H x).
    pub nc: usize,
    /// M⁻¹
    pub minv: Mat<f64>,
    /// Ideal q'' map over ξ: M⁻¹(B G_ξ H_ξ − [K D 0]) (n_q × (2n_q + n_c)), the lower block of L
    /// (paper Eq. 21); G_ξ = [Dc Cc], H_ξ = blkdiag(H, I).
    pub acc: Mat<f64>,
    /// The controller's rows of the loop, [Bc H, Ac] (n_c × (2n_q + n_c); 0 rows when static).
    pub ctrl: Mat<f64>,
    /// G_ξ = [Dc Cc] (n_u × (n_z + n_c)) when n_c > 0.
    pub gain: Option<Mat<f64>>,
    /// H_ξ = blkdiag(H, I_nc) when n_c > 0 and H is given and not the identity (with the full
    /// state H_ξ is the identity and is not formed).
    pub sensors: Option<Mat<f64>>,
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

/// The acceleration map M⁻¹(B G H − [K D]) (n_q × 2n_q) for any M⁻¹, D, K; `h` = None is
/// full-state measurement (H = I, never formed).
pub fn acceleration_map(
    minv: MatRef<'_, f64>,
    d: MatRef<'_, f64>,
    k: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    gain: MatRef<'_, f64>,
    h: Option<MatRef<'_, f64>>,
) -> Mat<f64> {
    let nq = minv.nrows();
    let par = crate::lyapunov::default_parallelism();
    // rhs = B (G H) − [K D], built in one n_q × 2n_q buffer
    let mut rhs = Mat::<f64>::zeros(nq, 2 * nq);
    match h {
        Some(h) if !is_identity(h) => {
            let gh = gain * h;
            matmul(rhs.as_mut(), Accum::Replace, b, gh.as_ref(), 1.0, par);
        }
        _ => matmul(rhs.as_mut(), Accum::Replace, b, gain, 1.0, par),
    }
    for j in 0..nq {
        for i in 0..nq {
            rhs[(i, j)] -= k[(i, j)];
            rhs[(i, nq + j)] -= d[(i, j)];
        }
    }
    let mut acc = Mat::<f64>::zeros(nq, 2 * nq);
    matmul(acc.as_mut(), Accum::Replace, minv, rhs.as_ref(), 1.0, par);
    acc
}

impl Plant {
    /// Check M (SPD), D, K (symmetric), B (n_q × n_u, full column rank), H (n_z × 2n_q, full row
    /// rank; None: full state), G (n_u × n_z), and the controller's Ac, Bc, Cc when given;
    /// build M⁻¹ and the ideal q'' map over ξ.
    pub fn new(
        m: MatRef<'_, f64>,
        d: MatRef<'_, f64>,
        k: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        h: Option<MatRef<'_, f64>>,
        g: MatRef<'_, f64>,
        controller: Option<Controller<'_>>,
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
        let nz = match h {
            Some(h) => {
                check::shape("H", h, None, Some(2 * nq))?;
                check::finite("H", h)?;
                h.nrows()
            }
            None => 2 * nq,
        };
        let nu = b.ncols();
        let gname = if controller.is_some() {
            "controller D (Dc)"
        } else {
            "G"
        };
        check::shape(gname, g, Some(nu), Some(nz))?;
        check::finite(gname, g)?;
        let nc = match controller {
            Some(c) => {
                let nc = check::square("controller A (Ac)", c.a)?;
                check::finite("controller A (Ac)", c.a)?;
                check::shape("controller B (Bc)", c.b, Some(nc), Some(nz))?;
                check::finite("controller B (Bc)", c.b)?;
                check::shape("controller C (Cc)", c.c, Some(nu), Some(nc))?;
                check::finite("controller C (Cc)", c.c)?;
                nc
            }
            None => 0,
        };
        pinv_full_column_rank("B", b)?;
        if let Some(h) = h {
            if !is_identity(h) {
                pinv_full_row_rank("H", h)?;
            }
        }
        let chol = m
            .llt(Side::Lower)
            .map_err(|_| Error::input("M: must be positive definite"))?;
        let minv = chol.inverse();
        let Some(c) = controller.filter(|_| nc > 0) else {
            let acc = acceleration_map(minv.as_ref(), d, k, b, g, h);
            return Ok(Plant {
                nq,
                nc: 0,
                minv,
                acc,
                ctrl: Mat::zeros(0, 2 * nq),
                gain: None,
                sensors: None,
            });
        };
        let nx = 2 * nq;
        let nxi = nx + nc;
        let gain = Mat::<f64>::from_fn(nu, nz + nc, |i, j| {
            if j < nz { g[(i, j)] } else { c.c[(i, j - nz)] }
        });
        let sensors = match h {
            Some(h) if !is_identity(h) => Some(Mat::<f64>::from_fn(nz + nc, nxi, |i, j| {
                match (i < nz, j < nx) {
                    (true, true) => h[(i, j)],
                    (false, false) => f64::from(u8::from(i - nz == j - nx)),
                    _ => 0.0,
                }
            })),
            _ => None,
        };
        // K and D act on the first 2n_q columns only: pad them with the n_c zero columns
        let acc = acceleration_map_xi(
            minv.as_ref(),
            d,
            k,
            b,
            gain.as_ref(),
            sensors.as_ref().map(|s| s.as_ref()),
            nc,
        );
        // [Bc H, Ac]
        let bch = match h {
            Some(h) if !is_identity(h) => c.b * h,
            _ => c.b.to_owned(),
        };
        let ctrl = Mat::<f64>::from_fn(nc, nxi, |i, j| {
            if j < nx {
                bch[(i, j)]
            } else {
                c.a[(i, j - nx)]
            }
        });
        Ok(Plant {
            nq,
            nc,
            minv,
            acc,
            ctrl,
            gain: Some(gain),
            sensors,
        })
    }

    /// 2n_q + n_c, the size of the loop's state ξ.
    pub fn n_state(&self) -> usize {
        2 * self.nq + self.nc
    }

    /// Entry (i, j) of the ideal closed-loop state matrix [0 I 0; acc; ctrl].
    pub fn loop_entry(&self, i: usize, j: usize) -> f64 {
        let nq = self.nq;
        if i < nq {
            if j == nq + i { 1.0 } else { 0.0 }
        } else if i < 2 * nq {
            self.acc[(i - nq, j)]
        } else {
            self.ctrl[(i - 2 * nq, j)]
        }
    }

    /// The ideal closed-loop state matrix [0 I 0; acc; ctrl] (n_ξ × n_ξ), formed on request.
    pub fn closed_loop(&self) -> Mat<f64> {
        let n = self.n_state();
        Mat::from_fn(n, n, |i, j| self.loop_entry(i, j))
    }

    /// Largest real part of the closed-loop eigenvalues.
    pub fn spectral_abscissa(&self) -> f64 {
        crate::schur::spectral_abscissa(self.closed_loop().as_ref())
    }
}

/// The acceleration map over ξ = (q, q', xc): M⁻¹(B G_ξ H_ξ − [K D 0]) (n_q × (2n_q + n_c));
/// `h` = None is the identity H_ξ.
fn acceleration_map_xi(
    minv: MatRef<'_, f64>,
    d: MatRef<'_, f64>,
    k: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    gain: MatRef<'_, f64>,
    h: Option<MatRef<'_, f64>>,
    nc: usize,
) -> Mat<f64> {
    let nq = minv.nrows();
    let par = crate::lyapunov::default_parallelism();
    let nxi = 2 * nq + nc;
    let mut rhs = Mat::<f64>::zeros(nq, nxi);
    match h {
        Some(h) => {
            let gh = gain * h;
            matmul(rhs.as_mut(), Accum::Replace, b, gh.as_ref(), 1.0, par);
        }
        None => matmul(rhs.as_mut(), Accum::Replace, b, gain, 1.0, par),
    }
    for j in 0..nq {
        for i in 0..nq {
            rhs[(i, j)] -= k[(i, j)];
            rhs[(i, nq + j)] -= d[(i, j)];
        }
    }
    let mut acc = Mat::<f64>::zeros(nq, nxi);
    matmul(acc.as_mut(), Accum::Replace, minv, rhs.as_ref(), 1.0, par);
    acc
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
