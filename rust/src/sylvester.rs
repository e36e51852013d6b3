//! Quasi-triangular Sylvester and Lyapunov kernels (recursive, RECSY-style), and a dense
//! Sylvester solver  A X + X B + C = 0  built on them.
//!
//! With `S`, `T` upper quasi-triangular (real Schur forms) the kernels solve
//! `S Y + Y Tᵀ = R` and `T Y + Y Tᵀ = R` in place of `R`. The recursion halves the larger
//! dimension (never inside a 2×2 block) and does all off-diagonal work in faer matrix
//! products (level 3); blocks of at most `BASE` rows and columns are solved by the
//! unblocked Bartels–Stewart sweep with 1×1, 2×2 or 4×4 dense solves per pair of
//! diagonal blocks. Those small solves never refuse: a pivot below ε × the block system's
//! largest entry is replaced by that floor (LAPACK's xLASY2 way). Whether the equation has a
//! unique solution is decided before, from the spectra (`lyapunov.rs`, [`sylvester`]), and
//! the answer is checked after, by its residual.

use crate::check;
use crate::error::{Error, Result};
use crate::schur::small::solve_small;
use crate::schur::{quasi_blocks, real_schur};
use crate::split::{matmul_halves, upper_product};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// Largest block dimension solved by the unblocked base case.
pub const BASE: usize = 48;

/// Settings shared by the recursive kernels.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'a> {
    /// Parallelism of the solve: with more than one thread, independent blocks and the
    /// halves of large products run as rayon tasks ([`crate::split`]).
    pub par: Par,
    /// Start of an error message (names the arguments).
    pub what: &'a str,
}

impl Ctx<'_> {
    fn tasks(&self) -> bool {
        self.par.degree() > 1
    }
}

/// Smallest dimension from which [`trsyl`] splits both dimensions over two tasks.
const TASK_MIN: usize = 2 * BASE;

/// Split point near the middle of a quasi-triangular `t` (n ≥ 2) that does not cut a 2×2 block.
fn split_point(t: MatRef<'_, f64>) -> usize {
    let n = t.nrows();
    let mut k = n / 2;
    if k > 0 && k < n && t[(k, k - 1)] != 0.0 {
        k += 1;
    }
    k
}

/// min |λi + μj| over all pairs, and ρ_λ + ρ_μ (the largest moduli), of two spectra closed
/// under conjugation; `mu = None` means μ = λ (pairs i ≤ j: the Lyapunov operator).
///
/// The operator Y ↦ S Y + Y Tᵀ has the eigenvalues λi + μj, so `scale / sep` is a lower
/// bound of its condition number (sharp for normal S, T). O(m·p) work.
pub(crate) fn spectral_separation(lam: &[(f64, f64)], mu: Option<&[(f64, f64)]>) -> (f64, f64) {
    let rho = |ev: &[(f64, f64)]| ev.iter().fold(0.0f64, |r, &(a, b)| r.max(a.hypot(b)));
    let mut sep2 = f64::INFINITY;
    for (i, &(ai, bi)) in lam.iter().enumerate() {
        let others = match mu {
            Some(mu) => mu,
            None => &lam[i..],
        };
        for &(aj, bj) in others {
            let (s, t) = (ai + aj, bi + bj);
            sep2 = sep2.min(s * s + t * t);
        }
    }
    let scale = rho(lam) + mu.map_or_else(|| rho(lam), rho);
    (sep2.sqrt(), scale)
}

/// `scale / sep` (∞ when sep = 0, also for 0/0: an all-zero spectrum).
pub(crate) fn spectral_condition(sep: f64, scale: f64) -> f64 {
    if sep > 0.0 {
        scale / sep
    } else {
        f64::INFINITY
    }
}

/// The one decision "no unique solution to working precision" of the Sylvester and Lyapunov
/// solvers: `Singular` when the spectral condition bound exceeds
/// [`crate::lyapunov::CONDITION_MAX`] = 0.1/ε (rounding alone could then move the solution
/// by more than its size).
pub(crate) fn refuse_if_noise(what: &str, sep: f64, scale: f64) -> Result<()> {
    let kappa = spectral_condition(sep, scale);
    if kappa > crate::lyapunov::CONDITION_MAX || kappa.is_nan() {
        return Err(Error::singular(format!(
            "{what}: no unique solution to working precision — eigenvalues with λi + λj ≈ 0: min |λi + λj| = {sep:.3e} against max |λi| + max |λj| = {scale:.3e}, a condition number of at least {kappa:.2e} > {:.1e} = 0.1/ε, so the solution would be noise",
            crate::lyapunov::CONDITION_MAX
        )));
    }
    Ok(())
}

/// Column-major copy of a view.
fn to_local(a: MatRef<'_, f64>) -> Vec<f64> {
    let (m, n) = (a.nrows(), a.ncols());
    let mut v = Vec::with_capacity(m * n);
    for j in 0..n {
        for i in 0..m {
            v.push(a[(i, j)]);
        }
    }
    v
}

/// Unblocked solve of `a y + y bᵀ = y` (in place) on column-major buffers.
#[allow(clippy::too_many_arguments)]
fn base_sylv(
    a: &[f64],
    m: usize,
    ablk: &[(usize, usize)],
    b: &[f64],
    p: usize,
    bblk: &[(usize, usize)],
    y: &mut [f64],
    ctx: &Ctx<'_>,
) -> Result<()> {
    for &(l0, ls) in bblk.iter().rev() {
        for &(i0, is) in ablk.iter().rev() {
            let k = is * ls;
            let mut sys = [[0.0f64; 4]; 4];
            let mut rhs = [0.0f64; 4];
            for c in 0..ls {
                for r in 0..is {
                    let row = r + c * is;
                    rhs[row] = y[(i0 + r) + (l0 + c) * m];
                    for r2 in 0..is {
                        sys[row][r2 + c * is] += a[(i0 + r) + (i0 + r2) * m];
                    }
                    for c2 in 0..ls {
                        sys[row][r + c2 * is] += b[(l0 + c) + (l0 + c2) * p];
                    }
                }
            }
            let scale = sys.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
            if !scale.is_finite() || !rhs.iter().all(|v| v.is_finite()) {
                return Err(Error::numerical(format!(
                    "{}: non-finite entries in the quasi-triangular solve (overflow: λi + λj nearly zero relative to the right-hand side?)",
                    ctx.what
                )));
            }
            solve_small(
                k,
                &mut sys,
                &mut rhs,
                (f64::EPSILON * scale).max(f64::MIN_POSITIVE),
            );
            for c in 0..ls {
                let col = (l0 + c) * m;
                for r in 0..is {
                    y[i0 + r + col] = rhs[r + c * is];
                }
                // rows above in this column: y[i, ·] -= a[i, i0..] y[i0.., ·]
                for r2 in 0..is {
                    let v = rhs[r2 + c * is];
                    if v != 0.0 {
                        let acol = (i0 + r2) * m;
                        for i in 0..i0 {
                            y[i + col] -= a[i + acol] * v;
                        }
                    }
                }
            }
        }
        // columns to the left: y[:, j] -= y[:, l0 + c] b[j, l0 + c]
        for c in 0..ls {
            let src = (l0 + c) * m;
            for j in 0..l0 {
                let f = b[j + (l0 + c) * p];
                if f != 0.0 {
                    for i in 0..m {
                        let v = y[i + src];
                        y[i + j * m] -= f * v;
                    }
                }
            }
        }
    }
    Ok(())
}

fn base_sylv_view(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    mut y: MatMut<'_, f64>,
    ctx: &Ctx<'_>,
) -> Result<()> {
    let (m, p) = (a.nrows(), b.nrows());
    let al = to_local(a);
    let bl = to_local(b);
    let mut yl = to_local(y.rb());
    let ab = quasi_blocks(a)?;
    let bb = quasi_blocks(b)?;
    base_sylv(&al, m, &ab, &bl, p, &bb, &mut yl, ctx)?;
    for j in 0..p {
        for i in 0..m {
            y[(i, j)] = yl[i + j * m];
        }
    }
    Ok(())
}

use faer::reborrow::*;

/// Solve `S Y + Y Tᵀ = R` in place of `R` (`y`), `S` m×m and `T` p×p upper quasi-triangular.
pub(crate) fn trsyl(
    s: MatRef<'_, f64>,
    t: MatRef<'_, f64>,
    mut y: MatMut<'_, f64>,
    ctx: &Ctx<'_>,
) -> Result<()> {
    let (m, p) = (s.nrows(), t.nrows());
    if m == 0 || p == 0 {
        return Ok(());
    }
    if m <= BASE && p <= BASE {
        return base_sylv_view(s, t, y, ctx);
    }
    if ctx.tasks() && m >= TASK_MIN && p >= TASK_MIN && m <= 2 * p && p <= 2 * m {
        return trsyl_tasks(s, t, y, ctx);
    }
    if m >= p {
        let k = split_point(s);
        let (s11, s12, _, s22) = s.split_at(k, k);
        let (mut y1, mut y2) = y.rb_mut().split_at_row_mut(k);
        trsyl(s22, t, y2.rb_mut(), ctx)?;
        matmul_halves(y1.rb_mut(), Accum::Add, s12, y2.rb(), -1.0, ctx.par);
        trsyl(s11, t, y1, ctx)
    } else {
        let k = split_point(t);
        let (t11, t12, _, t22) = t.split_at(k, k);
        let (mut y1, mut y2) = y.rb_mut().split_at_col_mut(k);
        trsyl(s, t22, y2.rb_mut(), ctx)?;
        matmul_halves(
            y1.rb_mut(),
            Accum::Add,
            y2.rb(),
            t12.transpose(),
            -1.0,
            ctx.par,
        );
        trsyl(s, t11, y1, ctx)
    }
}

/// [`trsyl`] split in both dimensions, Y = [Y11 Y12; Y21 Y22] by the blocks of S and T:
/// Y22 first, then Y12 and Y21, which depend on Y22 only, on two tasks, then Y11. The two
/// updates of each stage run on the two tasks too, and every product on one thread, so
/// both threads work also where the blocks are too small for a parallel product.
fn trsyl_tasks(
    s: MatRef<'_, f64>,
    t: MatRef<'_, f64>,
    y: MatMut<'_, f64>,
    ctx: &Ctx<'_>,
) -> Result<()> {
    let (k, l) = (split_point(s), split_point(t));
    let (s11, s12, _, s22) = s.split_at(k, k);
    let (t11, t12, _, t22) = t.split_at(l, l);
    let (mut y11, mut y12, mut y21, mut y22) = y.split_at_mut(k, l);
    trsyl(s22, t22, y22.rb_mut(), ctx)?;
    let y22 = y22.rb();
    // S11 Y12 + Y12 T22ᵀ = R12 − S12 Y22  and  S22 Y21 + Y21 T11ᵀ = R21 − Y22 T12ᵀ
    let (r12, r21) = rayon::join(
        || {
            matmul_halves(y12.rb_mut(), Accum::Add, s12, y22, -1.0, ctx.par);
            trsyl(s11, t22, y12.rb_mut(), ctx)
        },
        || {
            matmul_halves(
                y21.rb_mut(),
                Accum::Add,
                y22,
                t12.transpose(),
                -1.0,
                ctx.par,
            );
            trsyl(s22, t11, y21.rb_mut(), ctx)
        },
    );
    r12?;
    r21?;
    // S11 Y11 + Y11 T11ᵀ = R11 − S12 Y21 − Y12 T12ᵀ
    matmul_halves(y11.rb_mut(), Accum::Add, s12, y21.rb(), -1.0, ctx.par);
    matmul_halves(
        y11.rb_mut(),
        Accum::Add,
        y12.rb(),
        t12.transpose(),
        -1.0,
        ctx.par,
    );
    trsyl(s11, t11, y11, ctx)
}

/// Solve `T Y + Y Tᵀ = R` in place of `R` (`y`), `T` upper quasi-triangular, `R` symmetric.
///
/// On entry only the upper triangle of `y` is read; on exit `y` holds the full symmetric `Y`.
pub(crate) fn trlyap(t: MatRef<'_, f64>, mut y: MatMut<'_, f64>, ctx: &Ctx<'_>) -> Result<()> {
    crate::guard::check()?;
    let n = t.nrows();
    if n == 0 {
        return Ok(());
    }
    if n <= BASE {
        mirror_upper(y.rb_mut());
        let tl = to_local(t);
        let mut yl = to_local(y.rb());
        let tb = quasi_blocks(t)?;
        base_sylv(&tl, n, &tb, &tl, n, &tb, &mut yl, ctx)?;
        for j in 0..n {
            for i in 0..=j {
                let v = 0.5 * (yl[i + j * n] + yl[j + i * n]);
                y[(i, j)] = v;
                y[(j, i)] = v;
            }
        }
        return Ok(());
    }
    let k = split_point(t);
    let (t11, t12, _, t22) = t.split_at(k, k);
    let (mut y11, mut y12, mut y21, mut y22) = y.rb_mut().split_at_mut(k, k);
    // (2,2): T22 Y22 + Y22 T22ᵀ = R22
    trlyap(t22, y22.rb_mut(), ctx)?;
    // (1,2): T11 Y12 + Y12 T22ᵀ = R12 − T12 Y22
    matmul_halves(y12.rb_mut(), Accum::Add, t12, y22.rb(), -1.0, ctx.par);
    trsyl(t11, t22, y12.rb_mut(), ctx)?;
    // (1,1): T11 Y11 + Y11 T11ᵀ = R11 − T12 Y12ᵀ − Y12 T12ᵀ (upper triangle only)
    upper_product(
        y11.rb_mut(),
        Accum::Add,
        t12,
        y12.rb().transpose(),
        -1.0,
        ctx.par,
    );
    upper_product(
        y11.rb_mut(),
        Accum::Add,
        y12.rb(),
        t12.transpose(),
        -1.0,
        ctx.par,
    );
    trlyap(t11, y11, ctx)?;
    y21.copy_from(y12.rb().transpose());
    Ok(())
}

/// Solve `T Y + Y Tᵀ = R` for upper quasi-triangular `T` (a real Schur form, see
/// [`crate::schur::real_schur`]) and symmetric `R`; returns the symmetric `Y`.
///
/// Entries below the first subdiagonal are not read. Errors: `Singular` if λi + λj ≈ 0
/// relative to the spectrum ([`refuse_if_noise`]); `Numerical` if two 2×2 blocks overlap.
pub fn lyap_quasi_triangular(t: MatRef<'_, f64>, r: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = check::square("T", t)?;
    check::shape("R", r, Some(n), Some(n))?;
    let blocks = quasi_blocks(t)?;
    let (sep, scale) = spectral_separation(&crate::schur::quasi_eigenvalues(t, &blocks), None);
    refuse_if_noise("T", sep, scale)?;
    let ctx = Ctx {
        par: crate::lyapunov::default_parallelism(),
        what: "T",
    };
    let mut y = r.to_owned();
    trlyap(t, y.as_mut(), &ctx)?;
    Ok(y)
}

/// Solve A X + X Aᵀ + Q = 0 for a block upper-triangular A = [A11 A12; 0 A22] (symmetric
/// Q) from the real Schur forms of the two diagonal blocks — two factorisations of orders
/// n1 and n2 instead of one of order n1 + n2 — by block back substitution:
///
/// ```text
///   A22 X22 + X22 A22ᵀ = −Q22,
///   A11 X12 + X12 A22ᵀ = −(Q12 + A12 X22),
///   A11 X11 + X11 A11ᵀ = −(Q11 + A12 X12ᵀ + X12 A12ᵀ),
/// ```
///
/// each on the quasi-triangular kernels. Returns X and the largest real part of the
/// eigenvalues of A (those of A11 and A22). Errors: `Singular` when λi + λj ≈ 0 over the
/// union of the two spectra ([`refuse_if_noise`]), as for the unstructured solve.
pub fn lyap_block_triangular(
    a11: MatRef<'_, f64>,
    a12: MatRef<'_, f64>,
    a22: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
) -> Result<(Mat<f64>, f64)> {
    let n1 = check::square("A11", a11)?;
    let n2 = check::square("A22", a22)?;
    check::shape("A12", a12, Some(n1), Some(n2))?;
    let n = n1 + n2;
    check::shape("Q", q, Some(n), Some(n))?;
    let par = crate::lyapunov::default_parallelism();
    let s1 = real_schur(a11, par)?;
    crate::guard::check()?;
    let s2 = real_schur(a22, par)?;
    crate::guard::check()?;
    let max_re = s1.max_re_eig().max(s2.max_re_eig());
    let mut eig = s1.eigenvalues();
    eig.extend(s2.eigenvalues());
    let (sep, scale) = spectral_separation(&eig, None);
    refuse_if_noise("A", sep, scale)?;
    let ctx = Ctx { par, what: "A" };
    let (u1, t1) = (s1.z.as_ref(), s1.t.as_ref());
    let (u2, t2) = (s2.z.as_ref(), s2.t.as_ref());
    let mm = |a: MatRef<'_, f64>, b: MatRef<'_, f64>, alpha: f64| {
        let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
        matmul(out.as_mut(), Accum::Replace, a, b, alpha, par);
        out
    };
    // X22: T2 Y + Y T2ᵀ = −U2ᵀ Q22 U2
    let q22 = q.submatrix(n1, n1, n2, n2);
    let mut y = mm(u2.transpose(), mm(q22, u2, 1.0).as_ref(), -1.0);
    trlyap(t2, y.as_mut(), &ctx)?;
    let x22 = mm(mm(u2, y.as_ref(), 1.0).as_ref(), u2.transpose(), 1.0);
    crate::guard::check()?;
    // X12: T1 Y + Y T2ᵀ = −U1ᵀ (Q12 + A12 X22) U2
    let mut c12 = q.submatrix(0, n1, n1, n2).to_owned();
    matmul(c12.as_mut(), Accum::Add, a12, x22.as_ref(), 1.0, par);
    let mut y = mm(u1.transpose(), mm(c12.as_ref(), u2, 1.0).as_ref(), -1.0);
    trsyl(t1, t2, y.as_mut(), &ctx)?;
    let x12 = mm(mm(u1, y.as_ref(), 1.0).as_ref(), u2.transpose(), 1.0);
    crate::guard::check()?;
    // X11: T1 Y + Y T1ᵀ = −U1ᵀ (Q11 + W + Wᵀ) U1, W = A12 X12ᵀ
    let w = mm(a12, x12.transpose(), 1.0);
    let c11 = Mat::<f64>::from_fn(n1, n1, |i, j| q[(i, j)] + w[(i, j)] + w[(j, i)]);
    let mut y = mm(u1.transpose(), mm(c11.as_ref(), u1, 1.0).as_ref(), -1.0);
    for j in 0..n1 {
        for i in 0..j {
            let v = 0.5 * (y[(i, j)] + y[(j, i)]);
            y[(i, j)] = v;
            y[(j, i)] = v;
        }
    }
    trlyap(t1, y.as_mut(), &ctx)?;
    let x11 = mm(mm(u1, y.as_ref(), 1.0).as_ref(), u1.transpose(), 1.0);
    let mut x = Mat::<f64>::from_fn(n, n, |i, j| match (i < n1, j < n1) {
        (true, true) => x11[(i, j)],
        (true, false) => x12[(i, j - n1)],
        (false, true) => x12[(j, i - n1)],
        (false, false) => x22[(i - n1, j - n1)],
    });
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
    if !x.norm_l2().is_finite() {
        return Err(Error::numerical("A: the Lyapunov solution overflowed"));
    }
    Ok((x, max_re))
}

/// Copy the strict upper triangle of a square matrix onto its lower triangle.
pub(crate) fn mirror_upper<T: Copy>(mut y: MatMut<'_, T>) {
    let n = y.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = y[(j, i)];
            y[(i, j)] = v;
        }
    }
}

/// Solve the Sylvester equation `A X + X B + C = 0` (A m×m, B p×p, C m×p).
///
/// Bartels–Stewart: real Schur forms `A = U S Uᵀ`, `Bᵀ = V T Vᵀ`, then the recursive
/// quasi-triangular solve of `S Y + Y Tᵀ = −Uᵀ C V`, and `X = U Y Vᵀ`.
/// Unique iff λi(A) + λj(B) ≠ 0 for all eigenvalue pairs.
///
/// Errors: shapes or non-finite entries (`Input`); λi(A) + μj(B) ≈ 0 relative to the
/// spectra ([`refuse_if_noise`], `Singular`).
pub fn sylvester(a: MatRef<'_, f64>, b: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let m = check::square("A", a)?;
    let p = check::square("B", b)?;
    check::finite("A", a)?;
    check::finite("B", b)?;
    check::shape("C", c, Some(m), Some(p))?;
    check::finite("C", c)?;
    if m == 0 || p == 0 {
        return Ok(Mat::zeros(m, p));
    }
    let par = crate::lyapunov::default_parallelism();
    let sa = real_schur(a, par)?;
    let sb = real_schur(b.transpose(), par)?;
    let mut w = Mat::<f64>::zeros(m, p);
    matmul(w.as_mut(), Accum::Replace, c, sb.z.as_ref(), 1.0, par);
    let mut y = Mat::<f64>::zeros(m, p);
    matmul(
        y.as_mut(),
        Accum::Replace,
        sa.z.transpose(),
        w.as_ref(),
        -1.0,
        par,
    );
    let (sep, scale) = spectral_separation(&sa.eigenvalues(), Some(&sb.eigenvalues()));
    refuse_if_noise("A, B", sep, scale)?;
    let ctx = Ctx { par, what: "A, B" };
    trsyl(sa.t.as_ref(), sb.t.as_ref(), y.as_mut(), &ctx)?;
    matmul(
        w.as_mut(),
        Accum::Replace,
        sa.z.as_ref(),
        y.as_ref(),
        1.0,
        par,
    );
    let mut x = Mat::<f64>::zeros(m, p);
    matmul(
        x.as_mut(),
        Accum::Replace,
        w.as_ref(),
        sb.z.transpose(),
        1.0,
        par,
    );
    if !x.norm_l2().is_finite() {
        return Err(Error::numerical("A, B: the Sylvester solution overflowed"));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    fn rand_mat(m: usize, n: usize, rng: &mut TestRng) -> Mat<f64> {
        Mat::from_fn(m, n, |_, _| rng.uniform::<f64>() - 0.5)
    }

    #[test]
    fn block_triangular_lyapunov_matches_the_dense_solve() {
        let mut rng = TestRng::seed_from_u64(11);
        for (n1, n2) in [(3, 2), (60, 70), (101, 99)] {
            let n = n1 + n2;
            let shift = |m: Mat<f64>, s: f64| {
                let k = m.nrows();
                Mat::from_fn(k, k, |i, j| m[(i, j)] - if i == j { s } else { 0.0 })
            };
            let a11 = shift(rand_mat(n1, n1, &mut rng), 0.6 * (n1 as f64).sqrt());
            let a22 = shift(rand_mat(n2, n2, &mut rng), 0.6 * (n2 as f64).sqrt());
            let a12 = rand_mat(n1, n2, &mut rng);
            let g = rand_mat(n, n, &mut rng);
            let q = &g * g.transpose();
            let (x, max_re) =
                lyap_block_triangular(a11.as_ref(), a12.as_ref(), a22.as_ref(), q.as_ref())
                    .unwrap();
            assert!(max_re < 0.0);
            let a = Mat::<f64>::from_fn(n, n, |i, j| match (i < n1, j < n1) {
                (true, true) => a11[(i, j)],
                (true, false) => a12[(i, j - n1)],
                (false, true) => 0.0,
                (false, false) => a22[(i - n1, j - n1)],
            });
            let res = crate::lyapunov::residual(a.as_ref(), x.as_ref(), q.as_ref());
            assert!(res < 1e-13, "({n1}, {n2}): residual {res:e}");
        }
    }

    #[test]
    fn sylvester_random_sizes() {
        let mut rng = TestRng::seed_from_u64(7);
        for (m, p) in [(1, 1), (1, 5), (7, 3), (60, 130), (130, 60), (101, 99)] {
            let a = rand_mat(m, m, &mut rng) - Mat::<f64>::identity(m, m) * faer::Scale(3.0);
            let b = rand_mat(p, p, &mut rng) - Mat::<f64>::identity(p, p) * faer::Scale(3.0);
            let c = rand_mat(m, p, &mut rng);
            let x = sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap();
            let r = &a * &x + &x * &b + &c;
            let rel = r.norm_l2() / ((a.norm_l2() + b.norm_l2()) * x.norm_l2() + c.norm_l2());
            assert!(rel < 1e-14 * (m + p) as f64, "m={m} p={p} rel={rel}");
        }
    }

    #[test]
    fn two_task_split_agrees_with_one_thread() {
        // both dimensions ≥ TASK_MIN: the two-task recursion, with products in halves, against
        // the one-thread recursion, on real Schur forms with 2×2 blocks
        let mut rng = TestRng::seed_from_u64(5);
        let (m, p) = (300, 250);
        let a = rand_mat(m, m, &mut rng) - Mat::<f64>::identity(m, m) * faer::Scale(3.0);
        let b = rand_mat(p, p, &mut rng) - Mat::<f64>::identity(p, p) * faer::Scale(3.0);
        let (sa, sb) = (
            real_schur(a.as_ref(), Par::Seq).unwrap(),
            real_schur(b.as_ref(), Par::Seq).unwrap(),
        );
        let (s, t) = (sa.t.as_ref(), sb.t.as_ref());
        assert!(sa.blocks.iter().any(|b| b.1 == 2));
        let c = rand_mat(m, p, &mut rng);
        let solve = |par: Par| {
            let mut y = c.clone();
            trsyl(s, t, y.as_mut(), &Ctx { par, what: "A" }).unwrap();
            y
        };
        let (y1, y2) = (solve(Par::Seq), solve(Par::rayon(2)));
        let rel = (&y1 - &y2).norm_l2() / y1.norm_l2();
        assert!(
            rel < 1e-13,
            "trsyl: one thread and two tasks differ by {rel:e}"
        );
        let r = s * &y2 + &y2 * t.transpose() - &c;
        let res = r.norm_l2() / ((s.norm_l2() + t.norm_l2()) * y2.norm_l2());
        assert!(res < 1e-14, "trsyl residual {res:e}");
        let g = rand_mat(m, m, &mut rng);
        let q = &g * g.transpose();
        let lyap = |par: Par| {
            let mut y = q.clone();
            trlyap(s, y.as_mut(), &Ctx { par, what: "A" }).unwrap();
            y
        };
        let (x1, x2) = (lyap(Par::Seq), lyap(Par::rayon(2)));
        let rel = (&x1 - &x2).norm_l2() / x1.norm_l2();
        assert!(
            rel < 1e-13,
            "trlyap: one thread and two tasks differ by {rel:e}"
        );
        let r = s * &x2 + &x2 * s.transpose() - &q;
        let res = r.norm_l2() / (2.0 * s.norm_l2() * x2.norm_l2());
        assert!(res < 1e-14, "trlyap residual {res:e}");
    }

    #[test]
    fn sylvester_singular() {
        let a = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.0 });
        let b = a.clone() * faer::Scale(-1.0);
        let c = Mat::<f64>::identity(2, 2);
        let e = sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Singular);
    }

    #[test]
    fn sylvester_shapes() {
        let a = Mat::<f64>::identity(2, 2);
        let b = Mat::<f64>::identity(3, 3);
        let c = Mat::<f64>::zeros(3, 2);
        let e = sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap_err();
        assert!(e.msg.starts_with("C:"), "{}", e.msg);
    }
}
