//! Continuous Lyapunov equation  A X + X Aᵀ + Q = 0  (python-control's `lyap`, paper Eq. 30).
//!
//! Balanced Bartels–Stewart with a recursive (level-3) quasi-triangular solve:
//! 0. a diagonal similarity Â = D⁻¹ A D by powers of two ([`balance`], LAPACK's xGEBAL 'S'):
//!    exact in floating point, and it brings ‖Â‖ to the scale of the spectrum (a structural
//!    state matrix in SI units has ‖A‖_F up to 10⁵ × its spectral radius); the equation
//!    solved is Â X̂ + X̂ Âᵀ + Q̂ = 0 with Q̂ = D⁻¹ Q D⁻¹ and X = D X̂ D;
//! 1. real Schur form Â = U T Uᵀ (pamix's own, `schur/`);
//! 2. C = −Uᵀ Q̂ U (from the rows and columns of Q that are not zero, upper triangle);
//! 3. T Y + Y Tᵀ + C = 0 by the recursive kernel of `sylvester.rs` (RECSY-style: the work
//!    is in matrix products, 1×1/2×2 diagonal blocks are never split);
//! 4. X̂ = U Y Uᵀ (the second product only its upper triangle, mirrored: exactly symmetric);
//! 5. the relative residual ‖Â X̂ + X̂ Âᵀ + Q̂‖_F / (2‖Â‖_F‖X̂‖_F + ‖Q̂‖_F), one more product:
//!    a GEMM, or — when Â has at most one entry in [`SPARSE_BELOW`] non-zero, as structural
//!    state matrices [0 I; −M⁻¹K −M⁻¹D] with sparse K and D do — a product over Â's
//!    non-zeros ([`SparseCols`]), O(nnz · n) instead of 2n³; the dense Â is then not kept.
//!
//! When is there no unique solution? The equation is decided by its own conditioning, never
//! by the norm of an unbalanced A. The operator X ↦ ÂX + XÂᵀ has the eigenvalues λi + λj;
//! with sep_λ = min |λi + λj| and ρ = max |λi| (read off T), 2ρ / sep_λ is a lower bound of
//! its condition number. The equation is refused (`Singular`) when that bound, or
//! 2‖Â‖_F‖X̂‖_F/‖Q̂‖_F (the bound X itself gives), exceeds [`CONDITION_MAX`] = 0.1/ε: then
//! rounding alone could move X by more than its size, and X would be noise. Below it the
//! answer is returned with `LyapInfo::condition` and `LyapInfo::digits` (≈ the significant
//! digits left, −log₁₀(ε·condition)). The small block systems of the kernel never refuse:
//! a pivot below ε × the block's own scale is replaced by that floor (as LAPACK's xLASY2
//! does), and the residual test catches an answer it spoiled. An X whose relative residual
//! exceeds [`RESIDUAL_TOL`] (default 1e-10) is refused (`Numerical`).

use crate::check;
use crate::error::{Error, ErrorKind, Result};
use crate::schur::real_schur;
use crate::split::{matmul_halves, upper_product};
use crate::sylvester::{Ctx, refuse_if_noise, spectral_separation, trlyap};
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};
use std::time::Instant;

/// Default largest accepted relative residual of the computed X.
pub const RESIDUAL_TOL: f64 = 1e-10;

/// Largest accepted lower bound of the condition number of X ↦ Â X + X Âᵀ (balanced):
/// beyond 0.1/ε the equation is singular to working precision (λi + λj = 0 perturbed by
/// rounding, or extreme non-normality), and X is noise.
pub const CONDITION_MAX: f64 = 0.1 / f64::EPSILON;

/// The parallelism of every product and factorisation in the core: as many tasks as the
/// machine has cores, whatever size rayon's pool has (RAYON_NUM_THREADS). The split of the
/// work — and so the order of every floating-point sum — then depends on the machine only,
/// not on the thread count: results are the same bits with 1 thread or 8.
pub fn default_parallelism() -> Par {
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    if n > 1 { Par::rayon(n) } else { Par::Seq }
}

/// Options of [`lyap_with`].
#[derive(Clone, Copy)]
pub struct LyapOptions {
    /// Par of the matrix products and of the Schur factorisation.
    pub parallelism: Par,
    /// Refuse (error `Numerical`) an X whose relative residual exceeds this; `f64::INFINITY`
    /// accepts any finite X (the residual is still computed and reported).
    pub residual_tol: f64,
    /// One step of iterative refinement (the residual of the balanced equation solved with the
    /// same Schur form, X̂ ← X̂ + δ): `None` decides by itself — refine when the spectral
    /// condition leaves fewer than [`REFINE_BELOW_DIGITS`] digits —, `Some(b)` always / never.
    pub refine: Option<bool>,
    /// The refinement's two transforms (C = Uᵀ R U and δ = U Y Uᵀ) in single precision when
    /// n ≥ [`SINGLE_CORRECTION_MIN_N`], its quasi-triangular solve and the residual in double
    /// (`LyapSolver::correction_single`); `false`: all in double.
    pub mixed_precision: bool,
}

/// With `refine: None`, a solve whose spectral digit estimate is below this is refined once.
/// Lightly damped structures with wide spectra lose digits in the unrefined solve beyond what
/// their spectrum predicts (a 1,600-state SI tower: 9.5e-7 relative error unrefined, 3e-9
/// after the step, against an extended-precision reference).
pub const REFINE_BELOW_DIGITS: f64 = 10.0;

impl Default for LyapOptions {
    fn default() -> Self {
        Self {
            parallelism: default_parallelism(),
            residual_tol: RESIDUAL_TOL,
            refine: None,
            mixed_precision: true,
        }
    }
}

/// Smallest order whose refinement step runs its two transforms in single precision (with
/// [`LyapOptions::mixed_precision`]): below it they take milliseconds, and double precision
/// throughout costs nothing.
pub const SINGLE_CORRECTION_MIN_N: usize = 500;

/// What [`lyap_with`] measured: the conditioning, the relative residual and the seconds
/// spent in each phase. Norms and residual are those of the balanced equation (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LyapInfo {
    /// ‖Â X̂ + X̂ Âᵀ + Q̂‖_F / (2‖Â‖_F‖X̂‖_F + ‖Q̂‖_F) of the returned X (balanced frame).
    pub residual: f64,
    /// 2‖Â‖_F‖X̂‖_F / ‖Q̂‖_F, the normwise condition bound X itself gives (0 when Q = 0).
    /// For structural loops it is orders above the error actually made (arbitrary
    /// perturbations of the zero blocks of A, which rounding never makes): reported, not
    /// used to refuse.
    pub cond_lower: f64,
    /// min |λi + λj| over all pairs of eigenvalues of A (the separation of the spectrum
    /// from the imaginary-axis mirror; 0: no unique solution).
    pub separation: f64,
    /// max |λi|, the spectral radius of A.
    pub spectral_radius: f64,
    /// ‖Â‖_F of the balanced A (‖A‖_F of the unbalanced one can be orders larger).
    pub balanced_norm: f64,
    /// The spectral condition estimate 2ρ / sep_λ: X carries about −log₁₀(ε · condition)
    /// significant digits ([`LyapInfo::digits`]).
    pub condition: f64,
    /// ‖δ‖_F / ‖X̂‖_F of the refinement step when one was taken (a measured estimate of the
    /// unrefined solve's error), else 0.
    pub correction: f64,
    /// Whether a refinement step was taken.
    pub refined: bool,
    /// Largest real part of the eigenvalues of A, read from its real Schur form (free: the
    /// Newton–Kleinman iteration uses it to check that each closed loop is stable).
    pub max_re_eig: f64,
    /// Real Schur factorisation A = U T Uᵀ.
    pub t_schur: f64,
    /// C = Uᵀ Q U.
    pub t_transform: f64,
    /// Quasi-triangular solve T Y + Y Tᵀ + C = 0.
    pub t_solve: f64,
    /// X = U Y Uᵀ.
    pub t_back: f64,
    /// Residual check.
    pub t_residual: f64,
}

impl LyapInfo {
    /// Significant digits of X that rounding leaves, −log₁₀(ε · condition), in [0, 16].
    pub fn digits(&self) -> f64 {
        digits_of(self.condition)
    }
}

/// The significant digits a condition estimate leaves in X: −log₁₀(ε · condition), in [0, 16].
pub fn digits_of(condition: f64) -> f64 {
    if condition <= 0.0 {
        return 16.0;
    }
    (-(f64::EPSILON * condition).log10()).clamp(0.0, 16.0)
}

/// Diagonal balancing (powers of 2, no permutation): LAPACK's xGEBAL with job 'S' (the
/// 2-norm criterion of LAPACK ≥ 3.5). Returns d such that D⁻¹ A D, D = diag(d), has rows
/// and columns of comparable 2-norms. Exact in floating point (only exponents change).
///
/// Structural state matrices A = [0 I; −M⁻¹K −M⁻¹D] have ‖A‖ ~ ω_max² while their spectrum
/// has modulus ≤ ω_max; balancing removes that gap. One sweep is O(n²); sweeps stop when no
/// scaling lowers a row-plus-column norm by 5 %.
pub fn balance(a: MatRef<'_, f64>) -> Vec<f64> {
    const RADIX: f64 = 2.0;
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    if n < 2 {
        return d;
    }
    let (sfmin, sfmax) = (
        f64::MIN_POSITIVE / f64::EPSILON,
        f64::EPSILON / f64::MIN_POSITIVE,
    );
    for _sweep in 0..100 {
        let mut changed = false;
        for i in 0..n {
            // 2-norms of column i and row i of D⁻¹ A D (diagonal included, as LAPACK 3.5+).
            let (mut c2, mut r2) = (0.0f64, 0.0f64);
            for j in 0..n {
                let vc = a[(j, i)] * (d[i] / d[j]);
                let vr = a[(i, j)] * (d[j] / d[i]);
                c2 += vc * vc;
                r2 += vr * vr;
            }
            let (mut c, mut r) = (c2.sqrt(), r2.sqrt());
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0f64;
            let mut g = r / RADIX;
            while c < g && f < sfmax && c < sfmax && r > sfmin && g > sfmin {
                f *= RADIX;
                c *= RADIX;
                r /= RADIX;
                g /= RADIX;
            }
            g = c / RADIX;
            while g >= r && r < sfmax && f > sfmin && c > sfmin && g > sfmin {
                f /= RADIX;
                c /= RADIX;
                g /= RADIX;
                r *= RADIX;
            }
            if c + r >= 0.95 * s {
                continue;
            }
            let di = d[i] * f;
            if !(di.is_normal() && (1.0 / di).is_normal()) {
                continue;
            }
            d[i] = di;
            changed = true;
        }
        if !changed {
            break;
        }
    }
    d
}

/// Relative residual ‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F) (any square X).
pub fn residual(a: MatRef<'_, f64>, x: MatRef<'_, f64>, q: MatRef<'_, f64>) -> f64 {
    let n = a.nrows();
    let par = default_parallelism();
    let mut r = q.to_owned();
    matmul(r.as_mut(), Accum::Add, a, x, 1.0, par);
    matmul(r.as_mut(), Accum::Add, x, a.transpose(), 1.0, par);
    let den = 2.0 * a.norm_l2() * x.norm_l2() + q.norm_l2();
    let _ = n;
    if den == 0.0 { 0.0 } else { r.norm_l2() / den }
}

/// The same residual for a symmetric X, with one product: A X + X Aᵀ = W + Wᵀ, W = A X
/// (over A's non-zeros when it is sparse, [`SparseCols`]).
pub(crate) fn residual_sym(
    a: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    par: Par,
) -> f64 {
    let n = a.nrows();
    let mut w = Mat::<f64>::zeros(n, n);
    let sparse = SparseCols::if_sparse(a);
    let ar = match &sparse {
        Some(s) => ARef::Sparse(s),
        None => ARef::Dense(a),
    };
    residual_sym_in(ar, x, q, None, par, w.as_mut())
}

/// Share of non-zero entries below which [`SparseCols`] holds a matrix: at most one in 16.
/// The product over the non-zeros costs nnz · n multiply–adds with indexed access, about
/// 5·10⁹ per second on two cores against 2.5·10¹⁰ for a GEMM's: at 1/16 it is still about
/// three times cheaper than the GEMM, and structural state matrices are far sparser.
pub const SPARSE_BELOW: usize = 16;

/// A square matrix by its non-zero entries, column by column (compressed sparse columns).
pub struct SparseCols {
    n: usize,
    ptr: Vec<usize>,
    idx: Vec<u32>,
    val: Vec<f64>,
}

impl SparseCols {
    /// `a` by its non-zeros when at most n²/[`SPARSE_BELOW`] of its entries are non-zero
    /// (and n fits the 32-bit row indices), else None. O(n²).
    pub fn if_sparse(a: MatRef<'_, f64>) -> Option<SparseCols> {
        let n = a.nrows();
        if n != a.ncols() || n == 0 || n > u32::MAX as usize {
            return None;
        }
        let limit = n * n / SPARSE_BELOW;
        let mut nnz = 0usize;
        for j in 0..n {
            for i in 0..n {
                if a[(i, j)] != 0.0 {
                    nnz += 1;
                }
            }
            if nnz > limit {
                return None;
            }
        }
        let mut ptr = Vec::with_capacity(n + 1);
        let mut idx = Vec::with_capacity(nnz);
        let mut val = Vec::with_capacity(nnz);
        ptr.push(0);
        for j in 0..n {
            for i in 0..n {
                let v = a[(i, j)];
                if v != 0.0 {
                    idx.push(i as u32);
                    val.push(v);
                }
            }
            ptr.push(idx.len());
        }
        Some(SparseCols { n, ptr, idx, val })
    }

    /// Number of stored (non-zero) entries.
    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    /// W = A X (X: n × p; W: n × p, column-major as an owned matrix is), column by column of
    /// X; the columns are split over the threads of `par`, each computed by the same loop
    /// whatever thread runs it (the same bits on every thread count).
    pub(crate) fn mul_into(&self, x: MatRef<'_, f64>, w: MatMut<'_, f64>, par: Par) {
        assert!(x.nrows() == self.n && w.nrows() == self.n && w.ncols() == x.ncols());
        let p = x.ncols();
        if par.degree() > 1 && p >= 64 {
            let h = p / 2;
            let (w0, w1) = w.split_at_col_mut(h);
            let (x0, x1) = x.split_at_col(h);
            let half = Par::rayon(par.degree().div_ceil(2));
            rayon::join(
                || self.mul_into(x0, w0, half),
                || self.mul_into(x1, w1, half),
            );
            return;
        }
        let mut w = w;
        for j in 0..p {
            let mut wc = w.rb_mut().col_mut(j);
            wc.fill(0.0);
            let wc = wc
                .try_as_col_major_mut()
                .expect("a column of a faer matrix is contiguous");
            let wc = wc.as_slice_mut();
            let xc = x.col(j);
            for k in 0..self.n {
                let xk = xc[k];
                if xk == 0.0 {
                    continue;
                }
                let (p0, p1) = (self.ptr[k], self.ptr[k + 1]);
                for (&i, &v) in self.idx[p0..p1].iter().zip(&self.val[p0..p1]) {
                    wc[i as usize] += v * xk;
                }
            }
        }
    }
}

/// A read-only A for the residual: dense, or by its non-zeros.
#[derive(Clone, Copy)]
enum ARef<'a> {
    Dense(MatRef<'a, f64>),
    Sparse(&'a SparseCols),
}

impl ARef<'_> {
    fn nrows(&self) -> usize {
        match self {
            ARef::Dense(a) => a.nrows(),
            ARef::Sparse(s) => s.n,
        }
    }

    fn norm_l2(&self) -> f64 {
        match self {
            ARef::Dense(a) => a.norm_l2(),
            ARef::Sparse(s) => s.val.iter().map(|v| v * v).sum::<f64>().sqrt(),
        }
    }

    /// W = A X.
    fn mul_into(&self, x: MatRef<'_, f64>, w: MatMut<'_, f64>, par: Par) {
        match self {
            ARef::Dense(a) => matmul(w, Accum::Replace, *a, x, 1.0, par),
            ARef::Sparse(s) => s.mul_into(x, w, par),
        }
    }
}

/// The balanced Â a solver keeps for its residual check.
enum Kept {
    Dense(Mat<f64>),
    Sparse(SparseCols),
}

impl Kept {
    fn get(&self) -> ARef<'_> {
        match self {
            Kept::Dense(a) => ARef::Dense(a.as_ref()),
            Kept::Sparse(s) => ARef::Sparse(s),
        }
    }
}

/// [`residual_sym`] with `w` (n × n) as its workspace (no allocation), for Q̂ = D⁻¹ Q D⁻¹
/// when `dq` = Some(d) (Q is read scaled on the fly: no copy of it).
fn residual_sym_in(
    a: ARef<'_>,
    x: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    dq: Option<&[f64]>,
    par: Par,
    mut w: MatMut<'_, f64>,
) -> f64 {
    let n = a.nrows();
    a.mul_into(x, w.rb_mut(), par);
    let qs = |i: usize, j: usize| match dq {
        Some(d) => q[(i, j)] / (d[i] * d[j]),
        None => q[(i, j)],
    };
    let (mut s, mut nq) = (0.0, 0.0);
    for j in 0..n {
        for i in 0..n {
            let qij = qs(i, j);
            let v = w[(i, j)] + w[(j, i)] + qij;
            s += v * v;
            nq += qij * qij;
        }
    }
    let den = 2.0 * a.norm_l2() * x.norm_l2() + nq.sqrt();
    if den == 0.0 { 0.0 } else { s.sqrt() / den }
}

/// Solve A X + X Aᵀ + Q = 0 for square real A and symmetric Q; returns symmetric X.
///
/// Errors: shapes, non-finite entries, non-symmetric Q (`Input`); no unique solution to
/// working precision (`Singular`, module docs); residual above [`RESIDUAL_TOL`]
/// (`Numerical`); QR non-convergence (`Convergence`).
pub fn lyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    lyap_with(a, q, &LyapOptions::default()).map(|(x, _)| x)
}

/// [`lyap`] with options, also returning the conditioning, the residual and the time of
/// each phase.
pub fn lyap_with(
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    opts: &LyapOptions,
) -> Result<(Mat<f64>, LyapInfo)> {
    LyapSolver::new(a, opts)?.solve_last(Rhs::Borrowed(q), opts)
}

/// A Lyapunov solver for one A: its balancing and real Schur form, computed once, serve
/// every right-hand side (`lqr`'s Newton steps with a repeated closed loop, OVC, repeated
/// redesigns of one loop). [`lyap_with`] is `LyapSolver::new(a)?.solve(q)`.
pub struct LyapSolver {
    /// The balanced Â = D⁻¹ A D (for the residual check), by its non-zeros when sparse.
    ab: Kept,
    /// The diagonal of D (powers of two).
    d: Vec<f64>,
    schur: crate::schur::RealSchur,
    separation: f64,
    spectral_radius: f64,
    balanced_norm: f64,
    t_schur: f64,
}

/// A right-hand side Q borrowed from the caller, or handed over (then its storage is freed,
/// or reused as workspace, as soon as the solve no longer reads it).
enum Rhs<'q> {
    Borrowed(MatRef<'q, f64>),
    Owned(Mat<f64>),
}

impl Rhs<'_> {
    fn get(&self) -> MatRef<'_, f64> {
        match self {
            Rhs::Borrowed(q) => *q,
            Rhs::Owned(q) => q.as_ref(),
        }
    }
}

impl LyapSolver {
    /// Check A (square, finite), balance it and compute the real Schur form Â = U T Uᵀ.
    pub fn new(a: MatRef<'_, f64>, opts: &LyapOptions) -> Result<LyapSolver> {
        let n = check::square("A", a)?;
        // before the copy (from_owned checks again, for its own callers)
        crate::guard::require("lyap", crate::guard::lyap_bytes(n) + 8.0 * (n * n) as f64)?;
        Self::from_owned(a.to_owned(), opts)
    }

    /// [`LyapSolver::new`] taking A over: it is balanced in place (no second copy of it).
    pub fn from_owned(mut ab: Mat<f64>, opts: &LyapOptions) -> Result<LyapSolver> {
        let n = check::square("A", ab.as_ref())?;
        check::finite("A", ab.as_ref())?;
        crate::guard::require("lyap", crate::guard::lyap_bytes(n))?;
        crate::guard::check()?;
        let t0 = Instant::now();
        let d = balance(ab.as_ref());
        for j in 0..n {
            for i in 0..n {
                ab[(i, j)] *= d[j] / d[i];
            }
        }
        let schur = real_schur(ab.as_ref(), opts.parallelism)?;
        let (separation, scale) = spectral_separation(&schur.eigenvalues(), None);
        let spectral_radius = 0.5 * scale;
        let t_schur = t0.elapsed().as_secs_f64();
        crate::guard::check()?;
        let balanced_norm = ab.norm_l2();
        let ab = match SparseCols::if_sparse(ab.as_ref()) {
            Some(s) => Kept::Sparse(s), // the dense Â is freed here
            None => Kept::Dense(ab),
        };
        Ok(LyapSolver {
            balanced_norm,
            ab,
            d,
            schur,
            separation,
            spectral_radius,
            t_schur,
        })
    }

    /// The order n of A.
    pub fn n(&self) -> usize {
        self.d.len()
    }

    /// Largest real part of the eigenvalues of A (from its Schur form).
    pub fn max_re_eig(&self) -> f64 {
        self.schur.max_re_eig()
    }

    /// The lower bound 2ρ / min |λi + λj| of the condition number that the spectrum gives
    /// (∞ when some λi + λj = 0 exactly).
    pub fn spectral_condition(&self) -> f64 {
        crate::sylvester::spectral_condition(self.separation, 2.0 * self.spectral_radius)
    }

    /// `Singular` when the spectrum alone shows that X would be noise (module docs).
    fn check_unique(&self) -> Result<()> {
        refuse_if_noise("A", self.separation, 2.0 * self.spectral_radius)
    }

    /// Solve A X + X Aᵀ + Q = 0 with the stored Schur form (module docs for the checks).
    pub fn solve(&self, q: MatRef<'_, f64>, opts: &LyapOptions) -> Result<(Mat<f64>, LyapInfo)> {
        let mut keep = None;
        self.solve_impl(Rhs::Borrowed(q), &mut keep, opts)
    }

    /// [`LyapSolver::solve`] for the last right-hand side of this A: the solver and Q are
    /// consumed, and their storage is released as soon as the solve stops reading it (the
    /// balanced A after the residual, Q once the refinement's residual is formed).
    pub fn solve_owned(self, q: Mat<f64>, opts: &LyapOptions) -> Result<(Mat<f64>, LyapInfo)> {
        self.solve_last(Rhs::Owned(q), opts)
    }

    /// The last solve with this A: the balanced A is released after the residual.
    fn solve_last(mut self, q: Rhs<'_>, opts: &LyapOptions) -> Result<(Mat<f64>, LyapInfo)> {
        let mut ab = Some(std::mem::replace(
            &mut self.ab,
            Kept::Dense(Mat::zeros(0, 0)),
        ));
        self.solve_impl(q, &mut ab, opts)
    }

    /// The balanced A: the solver's own, or `owned` when [`LyapSolver::solve_owned`] moved it
    /// out.
    fn balanced<'s>(&'s self, owned: &'s Option<Kept>) -> ARef<'s> {
        match owned {
            Some(a) => a.get(),
            None => self.ab.get(),
        }
    }

    fn solve_impl(
        &self,
        q: Rhs<'_>,
        owned_ab: &mut Option<Kept>,
        opts: &LyapOptions,
    ) -> Result<(Mat<f64>, LyapInfo)> {
        let n = self.d.len();
        check::shape("Q", q.get(), Some(n), Some(n))?;
        check::symmetric("Q", q.get())?;
        let mut info = LyapInfo {
            max_re_eig: f64::NEG_INFINITY,
            ..LyapInfo::default()
        };
        if n == 0 {
            return Ok((Mat::zeros(0, 0), info));
        }
        info.separation = self.separation;
        info.spectral_radius = self.spectral_radius;
        info.balanced_norm = self.balanced_norm;
        info.max_re_eig = self.schur.max_re_eig();
        self.check_unique()?;
        let par = opts.parallelism;
        let d = self.d.as_slice();
        info.t_schur = self.t_schur;
        info.condition = self.spectral_condition();
        let refine = opts.refine.unwrap_or(info.digits() < REFINE_BELOW_DIGITS);
        // X̂ from the balanced right-hand side D⁻¹ Q D⁻¹ (read scaled, never copied).
        let (y, w) = self.schur_frame_solve(Rhs::Borrowed(q.get()), d, &mut info, par)?;
        let t0 = Instant::now();
        let (mut x, mut w) = back_transform(self.schur.z.as_ref(), y, w, par);
        info.t_back += t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let nx = x.norm_l2();
        if !nx.is_finite() {
            return Err(Error::numerical(
                "A: the Lyapunov solution overflowed (λi + λj nearly zero relative to ‖Q‖?)",
            ));
        }
        let qr = q.get();
        let nq = {
            let mut s = 0.0;
            for j in 0..n {
                for i in 0..n {
                    let v = qr[(i, j)] / (d[i] * d[j]);
                    s += v * v;
                }
            }
            s.sqrt()
        };
        info.cond_lower = if nq > 0.0 {
            2.0 * self.balanced_norm * nx / nq
        } else {
            0.0
        };
        info.residual = residual_sym_in(
            self.balanced(owned_ab),
            x.as_ref(),
            qr,
            Some(d),
            par,
            w.as_mut(),
        );
        *owned_ab = None; // the balanced A is not read again
        info.t_residual = t0.elapsed().as_secs_f64();
        if info.residual.is_nan() || info.residual > opts.residual_tol {
            return Err(Error::numerical(format!(
                "A: Lyapunov solution rejected: relative residual {:.3e} > tolerance {:.1e} (balanced frame; condition estimate {:.2e})",
                info.residual, opts.residual_tol, info.condition
            )));
        }
        if refine && nx > 0.0 {
            // R = Q̂ + Â X̂ + X̂ Âᵀ in place of W = Â X̂ (left there by the residual).
            for j in 0..n {
                for i in 0..=j {
                    let v = w[(i, j)] + w[(j, i)] + qr[(i, j)] / (d[i] * d[j]);
                    w[(i, j)] = v;
                    w[(j, i)] = v;
                }
            }
            drop(q); // an owned Q is freed here
            let nd = if opts.mixed_precision && n >= SINGLE_CORRECTION_MIN_N {
                let (delta, s) = self.correction_single(w, &mut info, par)?;
                let mut nd = 0.0;
                for j in 0..n {
                    for i in 0..n {
                        let v = s * f64::from(delta[(i, j)]);
                        nd += v * v;
                        x[(i, j)] += v;
                    }
                }
                nd.sqrt()
            } else {
                let (y, w) = self.schur_frame_solve(Rhs::Owned(w), &[], &mut info, par)?;
                let t0 = Instant::now();
                let (delta, _) = back_transform(self.schur.z.as_ref(), y, w, par);
                info.t_back += t0.elapsed().as_secs_f64();
                x += &delta;
                delta.norm_l2()
            };
            info.correction = nd / nx;
            if !info.correction.is_finite() {
                return Err(Error::numerical(
                    "A: the refinement step of the Lyapunov solve is not finite",
                ));
            }
            info.refined = true;
        }
        // X = D X̂ D (exact: powers of two).
        for j in 0..n {
            for i in 0..n {
                x[(i, j)] *= d[i] * d[j];
            }
        }
        Ok((x, info))
    }

    /// The refinement's correction δ of Â δ + δ Âᵀ + R = 0 (R symmetric, balanced frame)
    /// with its two transforms in single precision: C = Uᵀ (−R/s) U and δ/s = U Y Uᵀ in f32
    /// (U rounded to f32), the quasi-triangular solve for Y in f64. Returns δ/s and
    /// s, a power of two at least max |R| (so R/s rounds to f32 without underflow whatever
    /// the units).
    ///
    /// Why single precision is enough: δ is the error of X̂, of relative size 10⁻⁶ or less
    /// where a refinement is taken; the transforms by the orthogonal U are well conditioned
    /// and add a relative error of about √n·2⁻²⁴ to δ, a few units in 10¹² of X̂. The solve
    /// with T, where the conditioning of the equation acts, stays in f64. The two transforms
    /// are 6n³ of the step's 7n³ flops, and run at twice the rate.
    fn correction_single(
        &self,
        r: Mat<f64>,
        info: &mut LyapInfo,
        par: Par,
    ) -> Result<(Mat<f32>, f64)> {
        let n = self.n();
        let t0 = Instant::now();
        let mut amax = 0.0f64;
        for j in 0..n {
            for i in 0..n {
                amax = amax.max(r[(i, j)].abs());
            }
        }
        if !amax.is_finite() {
            return Err(Error::numerical(
                "A: the residual of the Lyapunov solution is not finite",
            ));
        }
        if amax == 0.0 {
            return Ok((Mat::zeros(n, n), 0.0));
        }
        let s = 2f64.powi(amax.log2().ceil() as i32);
        let u = self.schur.z.as_ref();
        let u32 = Mat::<f32>::from_fn(n, n, |i, j| u[(i, j)] as f32);
        let r32 = Mat::<f32>::from_fn(n, n, |i, j| (-r[(i, j)] / s) as f32);
        drop(r);
        // C = Uᵀ (−R/s) U is the back-transformation with Uᵀ in place of U
        // (its workspace is dropped at once: the peak stays at x, U, T, U₃₂, C₃₂ and Y)
        let (c32, _) = back_transform(u32.transpose(), r32, Mat::zeros(0, 0), par);
        let mut y = Mat::<f64>::from_fn(n, n, |i, j| f64::from(c32[(i, j)]));
        drop(c32);
        info.t_transform += t0.elapsed().as_secs_f64();
        crate::guard::check()?;
        self.triangular_solve(y.as_mut(), info, par)?;

        let t0 = Instant::now();
        let y32 = Mat::<f32>::from_fn(n, n, |i, j| y[(i, j)] as f32);
        drop(y);
        let (delta, _) = back_transform(u32.as_ref(), y32, Mat::zeros(0, 0), par);
        info.t_back += t0.elapsed().as_secs_f64();
        Ok((delta, s))
    }

    /// Y solving T Y + Y Tᵀ + Uᵀ Q̂ U = 0 with Q̂ = D⁻¹ Q D⁻¹ (`d` empty: D = I), and an
    /// n × n workspace (an owned Q's storage, reused once C is formed; else empty); adds
    /// the phases' seconds to `info`.
    fn schur_frame_solve(
        &self,
        q: Rhs<'_>,
        d: &[f64],
        info: &mut LyapInfo,
        par: Par,
    ) -> Result<(Mat<f64>, Mat<f64>)> {
        let n = self.n();
        // C = −Uᵀ Q̂ U, upper triangle (the kernel reads only that).
        let t0 = Instant::now();
        let mut y = Mat::<f64>::zeros(n, n);
        congruence_upper(q.get(), d, self.schur.z.as_ref(), y.as_mut(), par);
        let w = match q {
            Rhs::Owned(m) => m,
            Rhs::Borrowed(_) => Mat::<f64>::zeros(0, 0),
        };
        info.t_transform += t0.elapsed().as_secs_f64();
        crate::guard::check()?;
        self.triangular_solve(y.as_mut(), info, par)?;
        Ok((y, w))
    }

    /// T Y + Y Tᵀ = C in place of C (upper triangle read, full Y written), timed.
    fn triangular_solve(&self, y: MatMut<'_, f64>, info: &mut LyapInfo, par: Par) -> Result<()> {
        let t0 = Instant::now();
        trlyap(self.schur.t.as_ref(), y, &Ctx { par, what: "A" })?;
        info.t_solve += t0.elapsed().as_secs_f64();
        crate::guard::check()
    }
}

/// The two precisions of the transforms: double, and single for the refinement's correction.
pub(crate) trait Real: faer::traits::ComplexField + Copy {
    /// `x` rounded to this precision.
    fn of(x: f64) -> Self;
}

impl Real for f64 {
    fn of(x: f64) -> f64 {
        x
    }
}

impl Real for f32 {
    fn of(x: f64) -> f32 {
        x as f32
    }
}

/// X = U Y Uᵀ for symmetric Y: W = U Y, then the upper triangle of W Uᵀ, mirrored (exactly
/// symmetric). `w` is an n × n workspace when it has that shape (allocated otherwise); the
/// result takes Y's storage and W is handed back.
fn back_transform<T: Real>(
    u: MatRef<'_, T>,
    y: Mat<T>,
    mut w: Mat<T>,
    par: Par,
) -> (Mat<T>, Mat<T>) {
    let n = u.nrows();
    if w.nrows() != n || w.ncols() != n {
        w = Mat::<T>::zeros(n, n);
    }
    matmul_halves(w.as_mut(), Accum::Replace, u, y.as_ref(), T::of(1.0), par);
    let mut x = y; // reuse the storage
    upper_product(
        x.as_mut(),
        Accum::Replace,
        w.as_ref(),
        u.transpose(),
        T::of(1.0),
        par,
    );
    crate::sylvester::mirror_upper(x.as_mut());
    (x, w)
}

/// `dst` ← −Uᵀ Q̂ U on and above the diagonal (below it: unspecified), Q̂ = D⁻¹ Q D⁻¹
/// symmetric (`d` the diagonal of D; empty: D = I).
///
/// Only the rows and columns of Q that are not identically zero (its support S, r of the n)
/// take part: −U_Sᵀ (Q̂_SS U_S) with U_S the rows S of U, 2r²n + r n² flops instead of
/// 3n³; a diagonal Q_SS is a row scaling (r n). Structural covariances are like that: the
/// default X₀ = diag(0, M⁻¹M⁻ᵀ) and B Bᵀ with force inputs have no position rows.
///
/// Memory: the product is formed in blocks of [`CONGRUENCE_BLOCK`] columns, dst[0..c₁, J] =
/// −U_S[:, 0..c₁]ᵀ (Q̂_SS U_S[:, J]), so no r × n intermediate is held; U_S is a view of U when
/// S is a range of indices (a copy otherwise), Q̂_SS is read from Q (scaled on the fly) when
/// S is everything.
fn congruence_upper(
    q: MatRef<'_, f64>,
    d: &[f64],
    u: MatRef<'_, f64>,
    mut dst: MatMut<'_, f64>,
    par: Par,
) {
    let n = q.nrows();
    let support: Vec<usize> = (0..n)
        .filter(|&i| (0..n).any(|j| q[(i, j)] != 0.0))
        .collect();
    let r = support.len();
    if r == 0 {
        dst.fill(0.0);
        return;
    }
    let diagonal = support
        .iter()
        .all(|&i| support.iter().all(|&j| i == j || q[(i, j)] == 0.0));
    let dinv = |i: usize| if d.is_empty() { 1.0 } else { 1.0 / d[i] };
    let qs = |i: usize, j: usize| q[(i, j)] * dinv(i) * dinv(j);
    let range = support.windows(2).all(|w| w[1] == w[0] + 1);
    let us_copy;
    let us: MatRef<'_, f64> = if range {
        u.subrows(support[0], r)
    } else {
        us_copy = Mat::<f64>::from_fn(r, n, |k, j| u[(support[k], j)]);
        us_copy.as_ref()
    };
    // Q̂_SS as a matrix when it is neither diagonal nor all of Q (then r < n)
    let qss =
        (!diagonal && r < n).then(|| Mat::<f64>::from_fn(r, r, |k, l| qs(support[k], support[l])));
    let mut wj = Mat::<f64>::zeros(r, CONGRUENCE_BLOCK.min(n));
    let mut tmp = Mat::<f64>::zeros(0, 0);
    for c0 in (0..n).step_by(CONGRUENCE_BLOCK) {
        let c1 = (c0 + CONGRUENCE_BLOCK).min(n);
        let nb = c1 - c0;
        let mut w = wj.as_mut().subcols_mut(0, nb);
        let ub = us.subcols(c0, nb);
        if diagonal {
            for j in 0..nb {
                for k in 0..r {
                    let i = support[k];
                    w[(k, j)] = qs(i, i) * ub[(k, j)];
                }
            }
        } else if let Some(qss) = qss.as_ref() {
            matmul(w.rb_mut(), Accum::Replace, qss.as_ref(), ub, 1.0, par);
        } else {
            // r = n: Q̂ U_J = D⁻¹ Q (D⁻¹ U_J)
            if tmp.nrows() != n || tmp.ncols() < nb {
                tmp = Mat::<f64>::zeros(n, nb);
            }
            let mut t = tmp.as_mut().subcols_mut(0, nb);
            for j in 0..nb {
                for i in 0..n {
                    t[(i, j)] = ub[(i, j)] * dinv(i);
                }
            }
            matmul(w.rb_mut(), Accum::Replace, q, t.rb(), 1.0, par);
            for j in 0..nb {
                for i in 0..n {
                    w[(i, j)] *= dinv(i);
                }
            }
        }
        matmul_halves(
            dst.rb_mut().submatrix_mut(0, c0, c1, nb),
            Accum::Replace,
            us.subcols(0, c1).transpose(),
            w.rb(),
            -1.0,
            par,
        );
    }
}

/// Columns per block of [`congruence_upper`].
const CONGRUENCE_BLOCK: usize = 256;

/// X of a closed loop that must be stable: A X + X Aᵀ + Q = 0 with A's stability read off
/// the Schur form the solve computes anyway (no extra eigenvalue computation).
///
/// `what` names the matrix for the caller (e.g. "the ideal closed loop A + B G H"); errors of
/// the solve are reported with it. `unstable(abscissa)` is the message of the `Input` error
/// for max Re λ(A) ≥ 0 — also when A is stable by a margin that rounding can erase: its
/// equation then has no unique solution to working precision (a λi + λj ≈ 0 relative to
/// the spectrum, the same decision as [`lyap`]), and the loop is numerically marginal.
pub fn lyap_stable(
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    what: &str,
    unstable: impl Fn(f64) -> String,
) -> Result<Mat<f64>> {
    check::square("A", a)?;
    stable_impl(a.to_owned(), |_| Rhs::Borrowed(q), what, unstable).map(|(x, _)| x)
}

/// [`lyap_stable`] taking A over (balanced in place) and Q from `q` — called only once A is
/// known to be stable, its result handed over too: no copy of either is made. Returns the
/// solve's [`LyapInfo`] beside X (its condition estimate and digits).
pub fn lyap_stable_owned(
    a: Mat<f64>,
    q: impl FnOnce() -> Mat<f64>,
    what: &str,
    unstable: impl Fn(f64) -> String,
) -> Result<(Mat<f64>, LyapInfo)> {
    stable_impl(a, |_| Rhs::Owned(q()), what, unstable)
}

fn stable_impl<'q>(
    a: Mat<f64>,
    q: impl FnOnce(()) -> Rhs<'q>,
    what: &str,
    unstable: impl Fn(f64) -> String,
) -> Result<(Mat<f64>, LyapInfo)> {
    let opts = LyapOptions::default();
    let named = |e: Error| Error::new(e.kind, format!("{what}: {}", e.msg));
    let solver = LyapSolver::from_owned(a, &opts).map_err(named)?;
    let s = solver.max_re_eig();
    if s.is_nan() || s >= 0.0 {
        return Err(Error::input(unstable(s)));
    }
    match solver.solve_last(q(()), &opts) {
        Ok(solved) => Ok(solved),
        Err(e) if e.kind == ErrorKind::Singular => Err(Error::input(format!(
            "{} — numerically marginal: {}",
            unstable(s),
            e.msg
        ))),
        Err(e) => Err(named(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;
    use crate::testutil::TestRng;

    fn rng(seed: u64) -> TestRng {
        TestRng::seed_from_u64(seed)
    }

    /// Gaussian-ish non-normal matrix shifted to be stable (max Re λ < 0 by Gershgorin-free
    /// shift: −(‖A‖_F + 0.5)).
    fn random_stable(n: usize, seed: u64) -> Mat<f64> {
        let mut r = rng(seed);
        let s = 1.0 / (n as f64).sqrt();
        let mut a = Mat::from_fn(n, n, |_, _| (r.uniform::<f64>() - 0.5) * 3.4 * s);
        for i in 0..n {
            a[(i, i)] -= 2.5;
        }
        a
    }

    #[test]
    fn congruence_exploits_support_and_diagonal() {
        let n = 40;
        let u = crate::schur::real_schur(random_stable(n, 5).as_ref(), Par::Seq)
            .unwrap()
            .z;
        let full = spd(n, 6);
        let half = Mat::from_fn(n, n, |i, j| {
            if i >= n / 2 && j >= n / 2 {
                full[(i, j)]
            } else {
                0.0
            }
        });
        let diag_part = Mat::from_fn(n, n, |i, j| {
            if i == j && i % 3 != 0 {
                1.0 + i as f64
            } else {
                0.0
            }
        });
        let diag_full = Mat::from_fn(n, n, |i, j| if i == j { 2.0 } else { 0.0 });
        let zero = Mat::<f64>::zeros(n, n);
        for (name, q) in [
            ("full", &full),
            ("half", &half),
            ("diag_part", &diag_part),
            ("diag_full", &diag_full),
            ("zero", &zero),
        ] {
            let mut c = Mat::<f64>::zeros(n, n);
            congruence_upper(q.as_ref(), &vec![1.0; n], u.as_ref(), c.as_mut(), Par::Seq);
            let r = -(u.transpose() * q * &u);
            let mut err = 0.0f64;
            for j in 0..n {
                for i in 0..=j {
                    err = err.max((c[(i, j)] - r[(i, j)]).abs());
                }
            }
            assert!(err <= 1e-13 * (1.0 + q.norm_l2()), "{name}: {err:e}");
        }
    }

    fn spd(n: usize, seed: u64) -> Mat<f64> {
        let mut r = rng(seed);
        let c = Mat::from_fn(n, n, |_, _| r.uniform::<f64>() - 0.5);
        &c * c.transpose()
    }

    /// A = S diag(blocks) S⁻¹-free construction: a block-diagonal matrix of 2×2 rotations
    /// (complex pairs −σ ± iω) rotated by a random orthogonal matrix: all 2×2 Schur blocks.
    fn complex_heavy(n: usize, seed: u64) -> Mat<f64> {
        let mut r = rng(seed);
        let mut d = Mat::<f64>::zeros(n, n);
        let mut k = 0;
        while k + 1 < n {
            let sig = 0.01 + r.uniform::<f64>();
            let om = 0.5 + 3.0 * r.uniform::<f64>();
            d[(k, k)] = -sig;
            d[(k + 1, k + 1)] = -sig;
            d[(k, k + 1)] = om;
            d[(k + 1, k)] = -om;
            // a little upper coupling for non-normality
            if k + 2 < n {
                d[(k, k + 2)] = r.uniform::<f64>();
            }
            k += 2;
        }
        if k < n {
            d[(k, k)] = -1.0;
        }
        let g = Mat::from_fn(n, n, |_, _| r.uniform::<f64>() - 0.5);
        let qr = g.qr();
        let qm = qr.compute_Q();
        &qm * &d * qm.transpose()
    }

    fn check_solution(a: &Mat<f64>, q: &Mat<f64>, tol: f64) {
        let n = a.nrows();
        let (x, info) = lyap_with(a.as_ref(), q.as_ref(), &LyapOptions::default()).unwrap();
        let res = residual(a.as_ref(), x.as_ref(), q.as_ref());
        assert!(res <= tol, "n={n} residual {res:e} > {tol:e}");
        // the reported residual is the balanced equation's: recompute it independently
        let d = balance(a.as_ref());
        let ab = Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
        let xb = Mat::from_fn(n, n, |i, j| x[(i, j)] / (d[i] * d[j]));
        let qb = Mat::from_fn(n, n, |i, j| q[(i, j)] / (d[i] * d[j]));
        let resb = residual(ab.as_ref(), xb.as_ref(), qb.as_ref());
        assert!((info.residual - resb).abs() <= 1e-3 * resb + 1e-17);
        assert!(info.residual <= tol && info.digits() > 6.0, "{info:?}");
        assert!(info.condition >= 2.0 * info.spectral_radius / info.separation * (1.0 - 1e-12));
        let asym = (&x - x.transpose()).norm_l2();
        assert!(asym <= 1e-14 * x.norm_l2(), "n={n} asym {asym:e}");
    }

    #[test]
    fn random_nonnormal_sizes() {
        for (k, n) in [2usize, 3, 5, 17, 48, 49, 50, 97, 150, 260]
            .iter()
            .enumerate()
        {
            let a = random_stable(*n, k as u64);
            let q = spd(*n, 100 + k as u64);
            check_solution(&a, &q, 1e-15 * (*n as f64).max(10.0));
        }
    }

    #[test]
    fn two_by_two_block_heavy() {
        for (k, n) in [2usize, 4, 7, 49, 96, 131].iter().enumerate() {
            let a = complex_heavy(*n, 40 + k as u64);
            let q = spd(*n, 200 + k as u64);
            check_solution(&a, &q, 1e-15 * (*n as f64).max(10.0));
        }
    }

    #[test]
    fn lightly_damped_chain() {
        // fixed–free chain, unit masses and springs, modal-like damping D = 2ζ√K approx via
        // D = c K (Rayleigh) with c chosen for ζ = 0.5 % at the first mode.
        for m in [3usize, 30, 120] {
            let n = 2 * m;
            let mut kmat = Mat::<f64>::zeros(m, m);
            for i in 0..m {
                kmat[(i, i)] = if i + 1 < m { 2.0 } else { 1.0 };
                if i + 1 < m {
                    kmat[(i, i + 1)] = -1.0;
                    kmat[(i + 1, i)] = -1.0;
                }
            }
            let w1 = std::f64::consts::PI / (2.0 * m as f64 + 1.0); // ≈ first frequency
            let c = 2.0 * 0.005 / w1;
            let mut a = Mat::<f64>::zeros(n, n);
            for i in 0..m {
                a[(i, m + i)] = 1.0;
                for j in 0..m {
                    a[(m + i, j)] = -kmat[(i, j)];
                    a[(m + i, m + j)] = -c * kmat[(i, j)];
                }
            }
            let mut q = Mat::<f64>::zeros(n, n);
            for i in m..n {
                q[(i, i)] = 1.0;
            }
            check_solution(&a, &q, 1e-14);
        }
    }

    #[test]
    fn single_precision_correction_refines_as_double_does() {
        // a lightly damped chain (ζ = 0.2 % at the first mode, frequency ratio ~ 500) in three
        // time scales and three scales of Q: the refinement with its transforms in f32 gives
        // the X of the all-f64 refinement to far below the error it corrects.
        let m = SINGLE_CORRECTION_MIN_N.div_ceil(2);
        let n = 2 * m;
        let w1 = std::f64::consts::PI / (2.0 * m as f64 + 1.0);
        let c = 2.0 * 0.002 / w1;
        for (time, units) in [(1.0, 1.0), (1e-3, 1e6), (1e3, 1e-6)] {
            let mut a = Mat::<f64>::zeros(n, n);
            for i in 0..m {
                a[(i, m + i)] = 1.0;
                let diag = if i + 1 < m { 2.0 } else { 1.0 };
                a[(m + i, i)] = -diag * time * time;
                a[(m + i, m + i)] = -c * diag * time;
                if i + 1 < m {
                    for (r, col) in [(m + i, i + 1), (m + i + 1, i)] {
                        a[(r, col)] = time * time;
                        a[(r, m + col)] = c * time;
                    }
                }
            }
            let q = Mat::<f64>::from_fn(n, n, |i, j| if i == j && i >= m { units } else { 0.0 });
            let solve = |mixed: bool| {
                let opts = LyapOptions {
                    refine: Some(true),
                    mixed_precision: mixed,
                    ..Default::default()
                };
                lyap_with(a.as_ref(), q.as_ref(), &opts).expect("solve")
            };
            let (xs, is) = solve(true);
            let (xd, id) = solve(false);
            assert!(is.refined && id.refined);
            assert!(is.correction > 0.0, "the step corrected nothing");
            let gap = (&xs - &xd).norm_l2() / xd.norm_l2();
            assert!(
                gap <= 1e-3 * id.correction.max(1e-13),
                "time {time}, units {units}: f32 and f64 corrections differ by {gap:.2e} (correction {:.2e})",
                id.correction
            );
            assert!(residual(a.as_ref(), xs.as_ref(), q.as_ref()) < 1e-14);
        }
    }

    #[test]
    fn sparse_product_matches_the_gemm() {
        // a chain's state matrix [0 I; −K −cK] in two time scales (ω ~ 1 and ω ~ 1e4), and a
        // dense X: the product over the non-zeros is the GEMM's to rounding, with the same
        // bits on one thread and two; a dense matrix is not taken as sparse
        let m = 150;
        let n = 2 * m;
        for scale in [1.0, 1e4] {
            let mut a = Mat::<f64>::zeros(n, n);
            for i in 0..m {
                a[(i, m + i)] = 1.0;
                a[(m + i, i)] = -2.0 * scale * scale;
                a[(m + i, m + i)] = -0.02 * scale;
                if i + 1 < m {
                    a[(m + i, i + 1)] = scale * scale;
                    a[(m + i + 1, i)] = scale * scale;
                }
            }
            let sp = SparseCols::if_sparse(a.as_ref()).expect("a chain is sparse");
            assert_eq!(sp.nnz(), m + 2 * m + 2 * (m - 1));
            let x = random_stable(n, 9);
            let mut w = Mat::<f64>::zeros(n, n);
            matmul(
                w.as_mut(),
                Accum::Replace,
                a.as_ref(),
                x.as_ref(),
                1.0,
                Par::Seq,
            );
            let mut ws = Mat::<f64>::zeros(n, n);
            sp.mul_into(x.as_ref(), ws.as_mut(), Par::Seq);
            let mut wp = Mat::<f64>::zeros(n, n);
            sp.mul_into(x.as_ref(), wp.as_mut(), Par::rayon(2));
            assert!((&ws - &wp).norm_l2() == 0.0);
            let err = (&ws - &w).norm_l2() / w.norm_l2();
            assert!(err <= 1e-15, "scale {scale}: {err:e}");
            assert!((ARef::Sparse(&sp).norm_l2() - a.norm_l2()).abs() <= 1e-15 * a.norm_l2());
        }
        assert!(SparseCols::if_sparse(random_stable(64, 3).as_ref()).is_none());
    }

    #[test]
    fn unstable_but_unique() {
        let a = Mat::<f64>::from_fn(3, 3, |i, j| match (i, j) {
            (0, 0) => 1.0,
            (1, 1) => 2.0,
            (2, 2) => -4.0,
            (0, 2) => 3.0,
            _ => 0.0,
        });
        let q = Mat::<f64>::from_fn(3, 3, |i, j| if i == j { 1.0 } else { 0.5 });
        check_solution(&a, &q, 1e-15);
    }

    #[test]
    fn n0_and_n1() {
        let z = Mat::<f64>::zeros(0, 0);
        assert_eq!(lyap(z.as_ref(), z.as_ref()).unwrap().nrows(), 0);
        let a = Mat::<f64>::from_fn(1, 1, |_, _| -2.0);
        let q = Mat::<f64>::from_fn(1, 1, |_, _| 3.0);
        let x = lyap(a.as_ref(), q.as_ref()).unwrap();
        assert!((x[(0, 0)] - 0.75).abs() < 1e-15);
        let a0 = Mat::<f64>::zeros(1, 1);
        assert_eq!(
            lyap(a0.as_ref(), q.as_ref()).unwrap_err().kind,
            ErrorKind::Singular
        );
    }

    #[test]
    fn singular_cases() {
        // eigenvalues ±1 (λ1 + λ2 = 0)
        let a = Mat::<f64>::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) => 1.0,
            (1, 1) => -1.0,
            _ => 0.0,
        });
        let q = Mat::<f64>::identity(2, 2);
        let e = lyap(a.as_ref(), q.as_ref()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Singular, "{}", e.msg);
        assert!(e.msg.starts_with("A:"));
        // eigenvalues ±i
        let a = Mat::<f64>::from_fn(2, 2, |i, j| match (i, j) {
            (0, 1) => 1.0,
            (1, 0) => -1.0,
            _ => 0.0,
        });
        assert_eq!(
            lyap(a.as_ref(), q.as_ref()).unwrap_err().kind,
            ErrorKind::Singular
        );
        // a random orthogonal similarity of diag(−1, 1, −2, 3) ⊕ rotation(±2i): still singular
        let n = 6;
        let mut d = Mat::<f64>::zeros(n, n);
        for (i, v) in [-1.0, 1.0, -2.0, 3.0].iter().enumerate() {
            d[(i, i)] = *v;
        }
        d[(4, 5)] = 2.0;
        d[(5, 4)] = -2.0;
        let mut r = rng(9);
        let g = Mat::from_fn(n, n, |_, _| r.uniform::<f64>() - 0.5);
        let qm = g.qr().compute_Q();
        let a = &qm * &d * qm.transpose();
        let q = spd(n, 3);
        assert_eq!(
            lyap(a.as_ref(), q.as_ref()).unwrap_err().kind,
            ErrorKind::Singular
        );
    }

    #[test]
    fn input_errors() {
        let a = Mat::<f64>::zeros(2, 3);
        let q = Mat::<f64>::identity(2, 2);
        let e = lyap(a.as_ref(), q.as_ref()).unwrap_err();
        assert!(
            e.kind == ErrorKind::Input && e.msg.starts_with("A:"),
            "{}",
            e.msg
        );
        let a = Mat::<f64>::identity(3, 3) * faer::Scale(-1.0);
        let e = lyap(a.as_ref(), q.as_ref()).unwrap_err();
        assert!(
            e.kind == ErrorKind::Input && e.msg.starts_with("Q:"),
            "{}",
            e.msg
        );
        let mut a = Mat::<f64>::identity(2, 2) * faer::Scale(-1.0);
        a[(0, 1)] = f64::NAN;
        let e = lyap(a.as_ref(), q.as_ref()).unwrap_err();
        assert!(
            e.kind == ErrorKind::Input && e.msg.starts_with("A:"),
            "{}",
            e.msg
        );
        let a = Mat::<f64>::identity(2, 2) * faer::Scale(-1.0);
        let mut q2 = q.clone();
        q2[(0, 1)] = 1.0;
        let e = lyap(a.as_ref(), q2.as_ref()).unwrap_err();
        assert!(
            e.kind == ErrorKind::Input && e.msg.starts_with("Q:"),
            "{}",
            e.msg
        );
    }

    #[test]
    fn matches_kronecker_reference() {
        // small dense reference: (I ⊗ A + A ⊗ I) vec X = −vec Q
        let n = 9;
        let a = random_stable(n, 77);
        let q = spd(n, 78);
        let x = lyap(a.as_ref(), q.as_ref()).unwrap();
        let nn = n * n;
        let mut k = Mat::<f64>::zeros(nn, nn);
        for j in 0..n {
            for i in 0..n {
                for l in 0..n {
                    k[(i + j * n, l + j * n)] += a[(i, l)];
                    k[(i + j * n, i + l * n)] += a[(j, l)];
                }
            }
        }
        let rhs = Mat::<f64>::from_fn(nn, 1, |r, _| -q[(r % n, r / n)]);
        use faer::prelude::*;
        let sol = k.full_piv_lu().solve(&rhs);
        let xr = Mat::<f64>::from_fn(n, n, |i, j| sol[(i + j * n, 0)]);
        assert!((&x - &xr).norm_l2() <= 1e-12 * xr.norm_l2());
    }

    #[test]
    fn lyap_stable_reports_instability_with_the_callers_words() {
        let msg = |s: f64| format!("G: loop not stable ({s:.1e})");
        // unstable, uniquely solvable: caught from the Schur form
        let a = Mat::from_fn(2, 2, |i, j| [[1.0, 0.0], [0.0, -2.0]][i][j]);
        let q = Mat::<f64>::identity(2, 2);
        let e = lyap_stable(a.as_ref(), q.as_ref(), "the loop", msg).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Input);
        assert!(e.msg.starts_with("G: loop not stable (1.0e0)"), "{}", e.msg);
        // marginal (±i): the solve is singular, the abscissa ≈ 0 makes it "not stable"
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1.0, 0.0]][i][j]);
        let e = lyap_stable(a.as_ref(), q.as_ref(), "the loop", msg).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Input, "{}", e.msg);
        // stable: the answer, and the abscissa of an empty matrix is −∞
        let a = Mat::from_fn(2, 2, |i, j| [[-1.0, 5.0], [0.0, -2.0]][i][j]);
        assert!(lyap_stable(a.as_ref(), q.as_ref(), "the loop", msg).is_ok());
        let z = Mat::<f64>::zeros(0, 0);
        let (_, info) = lyap_with(z.as_ref(), z.as_ref(), &LyapOptions::default()).unwrap();
        assert_eq!(info.max_re_eig, f64::NEG_INFINITY);
    }
}
