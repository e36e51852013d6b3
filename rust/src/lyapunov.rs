//! Continuous Lyapunov equation  A X + X Aᵀ + Q = 0  (python-control's `lyap`, paper Eq. 30).
//!
//! Bartels–Stewart with a recursive (level-3) quasi-triangular solve:
//! 1. real Schur form A = U T Uᵀ (faer's Hessenberg reduction + multishift QR, `schur.rs`);
//! 2. C = Uᵀ Q U (two matrix products, the second one only its upper triangle);
//! 3. T Y + Y Tᵀ + C = 0 by the recursive kernel of `sylvester.rs` (RECSY-style: the work
//!    is in matrix products, 1×1/2×2 diagonal blocks are never split);
//! 4. X = U Y Uᵀ (the second product only its upper triangle, mirrored: X is exactly symmetric);
//! 5. the relative residual ‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F), one more product.
//!
//! Tolerances: λi + λj is treated as zero (no unique solution, `Singular`) when a pivot of a
//! 1×1/2×2/4×4 diagonal-block system is at most 10·ε·‖A‖_F, or when the computed X has
//! 2‖A‖_F‖X‖_F/‖Q‖_F > 0.1/ε (a lower bound of the condition number: singular to working
//! precision); an answer whose relative residual exceeds [`RESIDUAL_TOL`] (default 1e-10)
//! is refused (`Numerical`).

use crate::check;
use crate::error::{Error, ErrorKind, Result};
use crate::schur::real_schur;
use crate::sylvester::{Ctx, trlyap};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use std::time::Instant;

/// Default largest accepted relative residual of the computed X.
pub const RESIDUAL_TOL: f64 = 1e-10;

/// A pivot of a diagonal-block system (the discrete analogue of λi + λj) at most
/// `SINGULAR_PIVOT · ε · ‖A‖_F` means λi + λj = 0 to working precision.
pub const SINGULAR_PIVOT: f64 = 10.0;

/// Largest accepted lower bound 2‖A‖_F‖X‖_F / ‖Q‖_F of the condition number of
/// X ↦ A X + X Aᵀ: beyond 0.1/ε the equation is singular to working precision
/// (λi + λj = 0 perturbed by rounding), and X is noise.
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
    /// A pivot of a diagonal-block system at most `singular_pivot · ε · ‖A‖_F` is an error
    /// (`Singular`; default [`SINGULAR_PIVOT`]). 0 refuses only exact zeros and leaves a
    /// nearly singular equation to the condition bound ([`CONDITION_MAX`]) and the residual
    /// test — for callers that verify the answer themselves (Newton–Kleinman's closed loops,
    /// where ‖A − B·K‖ can be 1e7 × the smallest |λi + λj| of a lightly damped mode).
    pub singular_pivot: f64,
}

impl Default for LyapOptions {
    fn default() -> Self {
        Self {
            parallelism: default_parallelism(),
            residual_tol: RESIDUAL_TOL,
            singular_pivot: SINGULAR_PIVOT,
        }
    }
}

/// What [`lyap_with`] measured: the relative residual and the seconds spent in each phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LyapInfo {
    /// ‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F) of the returned X.
    pub residual: f64,
    /// 2‖A‖_F‖X‖_F / ‖Q‖_F, a lower bound of the condition number of X ↦ A X + X Aᵀ
    /// (0 when Q = 0).
    pub cond_lower: f64,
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

/// The same residual for a symmetric X, with one product: A X + X Aᵀ = W + Wᵀ, W = A X.
pub(crate) fn residual_sym(
    a: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    par: Par,
) -> f64 {
    let n = a.nrows();
    let mut w = Mat::<f64>::zeros(n, n);
    residual_sym_in(a, x, q, par, w.as_mut())
}

/// [`residual_sym`] with `w` (n × n) as its workspace (no allocation).
fn residual_sym_in(
    a: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    par: Par,
    mut w: MatMut<'_, f64>,
) -> f64 {
    let n = a.nrows();
    matmul(w.rb_mut(), Accum::Replace, a, x, 1.0, par);
    let mut s = 0.0;
    for j in 0..n {
        for i in 0..n {
            let v = w[(i, j)] + w[(j, i)] + q[(i, j)];
            s += v * v;
        }
    }
    let den = 2.0 * a.norm_l2() * x.norm_l2() + q.norm_l2();
    if den == 0.0 { 0.0 } else { s.sqrt() / den }
}

fn mirror_upper(y: MatMut<'_, f64>) {
    crate::sylvester::mirror_upper(y)
}

/// Solve A X + X Aᵀ + Q = 0 for square real A and symmetric Q; returns symmetric X.
///
/// Errors: shapes, non-finite entries, non-symmetric Q (`Input`); λi(A) + λj(A) ≈ 0
/// (`Singular`); residual above [`RESIDUAL_TOL`] (`Numerical`); QR non-convergence
/// (`Convergence`).
pub fn lyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    lyap_with(a, q, &LyapOptions::default()).map(|(x, _)| x)
}

/// [`lyap`] with options, also returning the residual and the time of each phase.
pub fn lyap_with(
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    opts: &LyapOptions,
) -> Result<(Mat<f64>, LyapInfo)> {
    LyapSolver::new(a, opts)?.solve(q, opts)
}

/// A Lyapunov solver for one A: its real Schur form, computed once, serves every right-hand
/// side (`lqr`'s Newton steps with a repeated closed loop, OVC, repeated redesigns of one
/// loop). [`lyap_with`] is `LyapSolver::new(a)?.solve(q)`.
pub struct LyapSolver {
    a: Mat<f64>,
    schur: crate::schur::RealSchur,
    t_schur: f64,
}

impl LyapSolver {
    /// Check A (square, finite) and compute its real Schur form A = U T Uᵀ.
    pub fn new(a: MatRef<'_, f64>, opts: &LyapOptions) -> Result<LyapSolver> {
        let n = check::square("A", a)?;
        check::finite("A", a)?;
        crate::guard::require("lyap", crate::guard::lyap_bytes(n))?;
        crate::guard::check()?;
        let t0 = Instant::now();
        let schur = real_schur(a, opts.parallelism)?;
        let t_schur = t0.elapsed().as_secs_f64();
        crate::guard::check()?;
        Ok(LyapSolver {
            a: a.to_owned(),
            schur,
            t_schur,
        })
    }

    /// The order n of A.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }

    /// Largest real part of the eigenvalues of A (from its Schur form).
    pub fn max_re_eig(&self) -> f64 {
        self.schur.max_re_eig()
    }

    /// Solve A X + X Aᵀ + Q = 0 with the stored Schur form (module docs for the checks).
    pub fn solve(&self, q: MatRef<'_, f64>, opts: &LyapOptions) -> Result<(Mat<f64>, LyapInfo)> {
        let a = self.a.as_ref();
        let n = a.nrows();
        check::shape("Q", q, Some(n), Some(n))?;
        check::symmetric("Q", q)?;
        let mut info = LyapInfo {
            max_re_eig: f64::NEG_INFINITY,
            ..LyapInfo::default()
        };
        if n == 0 {
            return Ok((Mat::zeros(0, 0), info));
        }
        let par = opts.parallelism;
        info.t_schur = self.t_schur;
        let (t, u) = (self.schur.t.as_ref(), self.schur.z.as_ref());
        info.max_re_eig = self.schur.max_re_eig();
        // C = −Uᵀ Q U, upper triangle (the kernel reads only that).
        let t0 = Instant::now();
        let mut y = Mat::<f64>::zeros(n, n);
        congruence_upper(q, u, y.as_mut(), par);
        info.t_transform = t0.elapsed().as_secs_f64();
        crate::guard::check()?;

        let t0 = Instant::now();
        let ctx = Ctx {
            smin: opts.singular_pivot * f64::EPSILON * a.norm_l2(),
            par,
            what: "A",
        };
        trlyap(t, y.as_mut(), &ctx)?;
        info.t_solve = t0.elapsed().as_secs_f64();
        crate::guard::check()?;

        // X = U Y Uᵀ, upper triangle, mirrored.
        let t0 = Instant::now();
        let mut w = Mat::<f64>::zeros(n, n);
        matmul(w.as_mut(), Accum::Replace, u, y.as_ref(), 1.0, par);
        let mut x = y; // reuse the storage
        triangular::matmul(
            x.as_mut(),
            BlockStructure::TriangularUpper,
            Accum::Replace,
            w.as_ref(),
            BlockStructure::Rectangular,
            u.transpose(),
            BlockStructure::Rectangular,
            1.0,
            par,
        );
        mirror_upper(x.as_mut());
        info.t_back = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        if !x.norm_l2().is_finite() {
            return Err(Error::numerical(
                "A: the Lyapunov solution overflowed (λi + λj nearly zero relative to ‖Q‖?)",
            ));
        }
        let (na, nx, nq) = (a.norm_l2(), x.norm_l2(), q.norm_l2());
        info.cond_lower = if nq > 0.0 { 2.0 * na * nx / nq } else { 0.0 };
        if info.cond_lower > CONDITION_MAX {
            return Err(Error::singular(format!(
                "A: the Lyapunov equation is singular to working precision: its condition number is at least 2‖A‖‖X‖/‖Q‖ = {:.2e} > {:.1e} = 0.1/ε (eigenvalues with λi + λj ≈ 0, or extreme non-normality)",
                info.cond_lower, CONDITION_MAX
            )));
        }
        info.residual = residual_sym_in(a, x.as_ref(), q, par, w.as_mut());
        info.t_residual = t0.elapsed().as_secs_f64();
        if info.residual.is_nan() || info.residual > opts.residual_tol {
            return Err(Error::numerical(format!(
                "A: Lyapunov solution rejected: relative residual {:.3e} > tolerance {:.1e} (A badly conditioned: λi + λj nearly zero?)",
                info.residual, opts.residual_tol
            )));
        }
        Ok((x, info))
    }
}

/// `dst` ← −Uᵀ Q U on and above the diagonal (below it: unspecified), Q symmetric.
///
/// Only the rows and columns of Q that are not identically zero (its support S, r of the n)
/// take part: −U_Sᵀ (Q_SS U_S) with U_S the rows S of U, 2r²n + r n² flops instead of
/// 3n³; a diagonal Q_SS is a row scaling (r n). Structural covariances are like that: the
/// default X₀ = diag(0, M⁻¹M⁻ᵀ) and B Bᵀ with force inputs have no position rows.
fn congruence_upper(q: MatRef<'_, f64>, u: MatRef<'_, f64>, dst: MatMut<'_, f64>, par: Par) {
    let n = q.nrows();
    let support: Vec<usize> = (0..n)
        .filter(|&i| (0..n).any(|j| q[(i, j)] != 0.0))
        .collect();
    let r = support.len();
    let diagonal = support
        .iter()
        .all(|&i| support.iter().all(|&j| i == j || q[(i, j)] == 0.0));
    let product = |dst: MatMut<'_, f64>, lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>| {
        triangular::matmul(
            dst,
            BlockStructure::TriangularUpper,
            Accum::Replace,
            lhs,
            BlockStructure::Rectangular,
            rhs,
            BlockStructure::Rectangular,
            -1.0,
            par,
        )
    };
    if r == n && !diagonal {
        let mut w = Mat::<f64>::zeros(n, n);
        matmul(w.as_mut(), Accum::Replace, q, u, 1.0, par);
        product(dst, u.transpose(), w.as_ref());
        return;
    }
    let us = Mat::<f64>::from_fn(r, n, |k, j| u[(support[k], j)]);
    let w = if diagonal {
        Mat::<f64>::from_fn(r, n, |k, j| q[(support[k], support[k])] * us[(k, j)])
    } else {
        let qs = Mat::<f64>::from_fn(r, r, |k, l| q[(support[k], support[l])]);
        let mut w = Mat::<f64>::zeros(r, n);
        matmul(
            w.as_mut(),
            Accum::Replace,
            qs.as_ref(),
            us.as_ref(),
            1.0,
            par,
        );
        w
    };
    product(dst, us.transpose(), w.as_ref());
}

/// X of a closed loop that must be stable: A X + X Aᵀ + Q = 0 with A's stability read off
/// the Schur form the solve computes anyway (no extra eigenvalue computation).
///
/// `what` names the matrix for the caller (e.g. "the ideal closed loop A + B G H"); errors of
/// the solve are reported with it. `unstable(abscissa)` is the message of the `Input` error
/// for max Re λ(A) ≥ 0 — also when the solve itself fails (`Singular`/`Numerical`) and the
/// spectral abscissa, then computed, is ≥ −8 n ε ‖A‖_F (numerically marginal: λi + λj ≈ 0
/// is what made the solve fail).
pub fn lyap_stable(
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    what: &str,
    unstable: impl Fn(f64) -> String,
) -> Result<Mat<f64>> {
    match lyap_with(a, q, &LyapOptions::default()) {
        Ok((x, info)) if info.max_re_eig < 0.0 => Ok(x),
        Ok((_, info)) => Err(Error::input(unstable(info.max_re_eig))),
        Err(e) => {
            let margin = 8.0 * a.nrows() as f64 * f64::EPSILON * a.norm_l2();
            if matches!(e.kind, ErrorKind::Singular | ErrorKind::Numerical) {
                let s = crate::schur::spectral_abscissa(a);
                if s >= -margin {
                    return Err(Error::input(format!(
                        "{} — numerically marginal: within rounding (8nε‖A‖_F = {margin:.1e}) of the imaginary axis, where the Lyapunov solve fails ({})",
                        unstable(s),
                        e.msg
                    )));
                }
            }
            Err(Error::new(e.kind, format!("{what}: {}", e.msg)))
        }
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
            congruence_upper(q.as_ref(), u.as_ref(), c.as_mut(), Par::Seq);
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
        assert!((info.residual - res).abs() <= 1e-3 * res + 1e-17);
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
