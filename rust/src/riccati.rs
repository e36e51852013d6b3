//! Continuous algebraic Riccati equation  AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0  (LQR).
//!
//! Two stages, both on dense faer kernels:
//! 1. **Start: the matrix sign function of the Hamiltonian** H = [A −G; −Q −Aᵀ], G = BR⁻¹Bᵀ
//!    (Roberts 1971; Byers 1987): Z ← ½(μZ + (μZ)⁻¹) with determinant scaling
//!    μ = |det Z|^(−1/2n), every iterate Hamiltonian by construction. Its limit W =
//!    sign(H) has the stable invariant subspace [I; P] as the null space of W + I, so P is the
//!    solution of [W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁] (its lower half by LU when that leaves
//!    a negligible residual, else least squares). About 15 inversions of
//!    a 2n × 2n matrix: no Schur form, and no stable A needed. The iterates are kept as their
//!    n × n blocks, and while Q ≻ 0 each is inverted through the symmetric, quasi-definite
//!    J·Z (two Cholesky factorisations of n × n blocks: half the flops of LU), by LU
//!    otherwise; a probe of the backward error decides. H is first balanced by
//!    P = βP̃ (G → βG, Q → Q/β, β = √(‖Q‖/‖G‖) as a power of 2), so that sign(H) is not
//!    dominated by ‖P‖. Assumptions (as for every CARE solver): Q ⪰ 0, R ≻ 0, (A, B)
//!    stabilisable and (Q, A) detectable; together they imply that H has no eigenvalue on the
//!    imaginary axis (the converse does not hold).
//! 2. **Polish: Newton–Kleinman** (Kleinman 1968) on [`crate::lyapunov::lyap_with`]: given a
//!    stabilising gain K_k, solve (A − B K_k)ᵀ P_k + P_k (A − B K_k) + Q + K_kᵀ R K_k = 0, then
//!    K_{k+1} = R⁻¹ Bᵀ P_k. Convergence is quadratic near P, so from the sign-function start
//!    one or two steps reach rounding level; every closed loop's stability is read off its
//!    Schur form.
//! 3. **The returned gain's closed loop** A − B K (K = R⁻¹BᵀP from the last P) is proved
//!    stable by P itself when it can be ([`stability_certificate`]: P ≻ 0 and
//!    −((A − BK)ᵀP + P(A − BK)) ⪰ 2μP, two Cholesky factorisations and the product AᵀP the
//!    residual needs anyway); otherwise ([`Care::certified`] false) the caller decides from
//!    the eigenvalues.
//!
//! Without the sign start (`Start::Newton`) the iteration begins at a user gain K₀, or at
//! K₀ = 0 when A is stable. The sign start falls back to that only when its own iteration
//! fails or its gain does not stabilise the first closed loop (the result's `start` says
//! so); any later failure of Newton–Kleinman is reported as it is.

use crate::check;
use crate::error::{Error, Result};
use crate::lyapunov::{LyapOptions, balance, lyap_with};
pub use crate::schur::spectral_abscissa;
use crate::sylvester::mirror_upper;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
use faer::linalg::solvers::DenseSolveCore;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::prelude::*;
use faer::{Accum, Mat, MatRef, Par, Side};

/// Result of [`care`].
#[derive(Debug, Clone)]
pub struct Care {
    /// Stabilising solution P (symmetric, ⪰ 0).
    pub p: Mat<f64>,
    /// Optimal gain K = R⁻¹ Bᵀ P (u = −K x).
    pub k: Mat<f64>,
    /// Newton steps taken.
    pub iterations: usize,
    /// Sign-function steps of the start (0 when Newton–Kleinman started from K₀).
    pub sign_iterations: usize,
    /// How Newton–Kleinman started: `"sign"`, `"K0"`, `"zero"`, or `"zero (…why the sign
    /// start was abandoned…)"`.
    pub start: String,
    /// Largest real part of the eigenvalues of the last closed loop A − B·K_k checked
    /// (from its Schur form; the returned K is K_{k+1}).
    pub closed_loop_abscissa: f64,
    /// Relative Riccati residual ‖AᵀP+PA−PBR⁻¹BᵀP+Q‖_F / (2‖A‖_F‖P‖_F + ‖PBR⁻¹BᵀP‖_F + ‖Q‖_F).
    pub residual: f64,
    /// Last relative step ‖P_k − P_{k−1}‖_F / ‖P_k‖_F.
    pub step: f64,
    /// Whether P proves the returned gain's A − B·K stable with the margin
    /// [`CERTIFICATE_MARGIN`] ([`stability_certificate`]); when it does not, the caller
    /// decides from the eigenvalues.
    pub certified: bool,
    /// AᵀP of the returned P (the product its residual was computed from), for the final
    /// checks; taken by [`care_with`].
    pub(crate) at_p: Option<Mat<f64>>,
}

/// The decay margin the stability certificate of [`care`] proves: every eigenvalue of the
/// returned A − B·K has Re λ ≤ −CERTIFICATE_MARGIN · ρ(A − B·K).
pub const CERTIFICATE_MARGIN: f64 = 1e-8;

/// Below this relative step, a step that no longer shrinks by 4× while the Riccati residual
/// no longer halves is the rounding floor of the problem: stop (the Python layer then
/// requires a residual ≤ 1e-9).
pub const STAGNATION: f64 = 1e-6;

/// The sign iteration stops when the relative change ‖Z_{k+1} − Z_k‖_F / ‖Z_{k+1}‖_F is at
/// most this (Newton–Kleinman then polishes P to rounding level).
pub const SIGN_TOL: f64 = 1e-10;

/// Most sign-function steps (determinant scaling needs ~15 for lightly damped structures,
/// ~35 for nearly undamped, weakly controlled ones).
pub const SIGN_MAX_ITER: usize = 60;

/// Relative Riccati residual regarded as rounding level (64 ε).
pub const RESIDUAL_FLOOR: f64 = 64.0 * f64::EPSILON;

/// How [`care_with`] starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// Sign function of the Hamiltonian, then Newton–Kleinman (falls back to `Newton` when
    /// the sign-function gain does not stabilise).
    Sign,
    /// Newton–Kleinman from the given K₀, or from K₀ = 0 (A must then be stable).
    Newton,
}

/// A Hamiltonian sign iterate Z = [A −G; −Q −Aᵀ] (G, Q symmetric), kept as its three n × n
/// blocks: every iterate of the sign function of a Hamiltonian is Hamiltonian.
struct Hamiltonian {
    a: Mat<f64>,
    g: Mat<f64>,
    q: Mat<f64>,
}

impl Hamiltonian {
    fn n(&self) -> usize {
        self.a.nrows()
    }

    /// The 2n × 2n matrix.
    fn full(&self) -> Mat<f64> {
        let n = self.n();
        Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => self.a[(i, j)],
            (true, false) => -self.g[(i, j - n)],
            (false, true) => -self.q[(i - n, j)],
            (false, false) => -self.a[(j - n, i - n)],
        })
    }

    /// The Hamiltonian part of a 2n × 2n matrix Z: A = ½(Z₁₁ − Z₂₂ᵀ), G = −½(Z₁₂ + Z₁₂ᵀ),
    /// Q = −½(Z₂₁ + Z₂₁ᵀ) (the nearest Hamiltonian matrix in the Frobenius norm).
    fn part_of(z: MatRef<'_, f64>) -> Self {
        let n = z.nrows() / 2;
        Hamiltonian {
            a: Mat::from_fn(n, n, |i, j| 0.5 * (z[(i, j)] - z[(j + n, i + n)])),
            g: Mat::from_fn(n, n, |i, j| -0.5 * (z[(i, j + n)] + z[(j, i + n)])),
            q: Mat::from_fn(n, n, |i, j| -0.5 * (z[(i + n, j)] + z[(j + n, i)])),
        }
    }

    /// ‖Z‖²_F.
    fn norm_sq(&self) -> f64 {
        2.0 * self.a.squared_norm_l2() + self.g.squared_norm_l2() + self.q.squared_norm_l2()
    }

    /// Z x for a 2n-vector x (as a column).
    fn apply(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let n = self.n();
        let (top, bot) = (x.subrows(0, n), x.subrows(n, n));
        let yt = &self.a * top - &self.g * bot;
        let yb = -(&self.q * top) - self.a.transpose() * bot;
        Mat::from_fn(
            2 * n,
            1,
            |i, _| if i < n { yt[(i, 0)] } else { yb[(i - n, 0)] },
        )
    }
}

/// Z⁻¹ and ln |det Z| of a Hamiltonian iterate with Q ≻ 0, by the block factorisation of the
/// symmetric S = JZ = [−Q −Aᵀ; −A G] (J = [0 I; −I 0]; Byers 1987). With Q ≻ 0 and the Schur
/// complement C = G + A Q⁻¹ Aᵀ ≻ 0, S is quasi-definite: two Cholesky factorisations of n × n
/// blocks, no pivoting, and
/// Z⁻¹ = [Y C⁻¹  −(Q⁻¹ − Y C⁻¹ Yᵀ); −C⁻¹  −(Y C⁻¹)ᵀ],  Y = Q⁻¹ Aᵀ,  |det Z| = det Q · det C:
/// about N³ flops for N = 2n, half of an LU inversion of Z. An inverse of the same form with
/// Q ⪰ 0 (and then C ≻ 0 once Q ≻ 0) keeps every later iterate quasi-definite. `None` when a
/// Cholesky factorisation fails (Q or C not numerically positive definite); the caller checks
/// the accuracy (the blocks' conditioning enters it, unlike LU's).
fn inverse_quasi_definite(z: &Hamiltonian, par: Par) -> Option<(Hamiltonian, f64)> {
    let l = cholesky_lower(&z.q, par)?;
    // W = L⁻¹ Aᵀ, C = G + WᵀW (lower triangle), then Y = L⁻ᵀ W = Q⁻¹ Aᵀ.
    let mut w = z.a.transpose().to_owned();
    solve_lower_triangular_in_place(l.as_ref(), w.as_mut(), par);
    let mut c = z.g.clone();
    tri_matmul(
        c.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Add,
        w.transpose(),
        BlockStructure::Rectangular,
        w.as_ref(),
        BlockStructure::Rectangular,
        1.0,
        par,
    );
    solve_upper_triangular_in_place(l.transpose(), w.as_mut(), par);
    let y = w;
    let lc = cholesky_lower(&c, par)?;
    let mut logdet = 0.0;
    for d in [&l, &lc] {
        for i in 0..d.nrows() {
            logdet += 2.0 * d[(i, i)].ln();
        }
    }
    if !logdet.is_finite() {
        return None;
    }
    let ci = spd_inverse(lc.as_ref(), par);
    let mut ai = Mat::<f64>::zeros(z.n(), z.n());
    matmul(
        ai.as_mut(),
        Accum::Replace,
        y.as_ref(),
        ci.as_ref(),
        1.0,
        par,
    );
    // G' = Q⁻¹ − (Y C⁻¹) Yᵀ, lower triangle, mirrored.
    let mut gi = spd_inverse(l.as_ref(), par);
    tri_matmul(
        gi.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Add,
        ai.as_ref(),
        BlockStructure::Rectangular,
        y.transpose(),
        BlockStructure::Rectangular,
        -1.0,
        par,
    );
    // lower triangle onto the upper one
    mirror_upper(gi.as_mut().transpose_mut());
    Some((
        Hamiltonian {
            a: ai,
            g: gi,
            q: ci,
        },
        logdet,
    ))
}

/// The Cholesky factor L (lower, A = LLᵀ) of a symmetric matrix from its lower triangle, with
/// the given parallelism; `None` unless A is numerically positive definite.
fn cholesky_lower(a: &Mat<f64>, par: Par) -> Option<Mat<f64>> {
    use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
    let n = a.nrows();
    let mut l = a.clone();
    let mut mem = faer::dyn_stack::MemBuffer::new(cholesky_in_place_scratch::<f64>(
        n,
        par,
        Default::default(),
    ));
    let stack = faer::dyn_stack::MemStack::new(&mut mem);
    cholesky_in_place(
        l.as_mut(),
        Default::default(),
        par,
        stack,
        Default::default(),
    )
    .ok()?;
    for j in 1..n {
        for i in 0..j {
            l[(i, j)] = 0.0;
        }
    }
    Some(l)
}

/// (LLᵀ)⁻¹ from the Cholesky factor L, symmetric (lower triangle computed, mirrored).
fn spd_inverse(l: MatRef<'_, f64>, par: Par) -> Mat<f64> {
    use faer::linalg::cholesky::llt::inverse::{inverse, inverse_scratch};
    let n = l.nrows();
    let mut out = Mat::<f64>::zeros(n, n);
    let mut mem = faer::dyn_stack::MemBuffer::new(inverse_scratch::<f64>(n, par));
    inverse(
        out.as_mut(),
        l,
        par,
        faer::dyn_stack::MemStack::new(&mut mem),
    );
    mirror_upper(out.as_mut().transpose_mut());
    out
}

/// Z⁻¹ (its Hamiltonian part) and ln |det Z| by LU with partial pivoting of the 2n × 2n
/// matrix. Errors: `Singular` when a pivot vanishes.
fn inverse_lu(z: &Hamiltonian) -> Result<(Hamiltonian, f64)> {
    let lu = z.full().partial_piv_lu();
    let u = lu.U();
    let mut logdet = 0.0;
    for i in 0..u.nrows() {
        let d = u[(i, i)].abs();
        if !(d > 0.0 && d.is_finite()) {
            return Err(Error::singular(
                "sign function of the Hamiltonian: singular iterate (an eigenvalue of H on the imaginary axis: \
                 (A, B) not stabilisable or (Q, A) not detectable)",
            ));
        }
        logdet += d.ln();
    }
    Ok((Hamiltonian::part_of(lu.inverse().as_ref()), logdet))
}

/// Backward error of an inverse, probed with one fixed vector x: ‖Z y − x‖ / (‖Z‖_F ‖y‖ + ‖x‖)
/// for y = Z⁻¹ x (O(n²)). LU's is at rounding level (≤ 1e-14 in practice).
fn probe_backward_error(z: &Hamiltonian, zi: &Hamiltonian) -> f64 {
    let n2 = 2 * z.n();
    // a fixed, sign-mixed vector (no structure that Z could annihilate)
    let x = Mat::from_fn(n2, 1, |i, _| ((i as f64) * 0.618_034 + 0.1).sin());
    let y = zi.apply(x.as_ref());
    let r = z.apply(y.as_ref()) - &x;
    let e = r.norm_l2() / (z.norm_sq().sqrt() * y.norm_l2() + x.norm_l2());
    if e.is_nan() { f64::INFINITY } else { e }
}

/// Largest probed backward error ([`probe_backward_error`]) accepted from the quasi-definite
/// inverse; above it (ill-conditioned blocks: Q of low rank, say) the iteration continues by LU.
const PROBE_TOL: f64 = 1e-12;

/// Stabilising CARE solution from the matrix sign function of the Hamiltonian (module docs).
/// `g` = B R⁻¹ Bᵀ. Returns P (symmetric) and the number of sign steps.
///
/// Each step inverts the iterate through the quasi-definite J·Z (half the flops of LU) while
/// its Q block is positive definite and the inverse passes the backward-error probe
/// (backward error ≤ 1e-12); otherwise by LU with partial pivoting, and by LU for the rest of the
/// iteration once the probe has failed.
///
/// Errors: `Singular` when an LU pivot of an iterate vanishes (an eigenvalue of H on the
/// imaginary axis), `Convergence` when the change does not fall below [`SIGN_TOL`] in
/// [`SIGN_MAX_ITER`] steps, `Numerical` for non-finite iterates or P.
pub fn care_sign(
    a: MatRef<'_, f64>,
    g: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
) -> Result<(Mat<f64>, usize)> {
    let n = a.nrows();
    if n == 0 {
        return Ok((Mat::zeros(0, 0), 0));
    }
    let par = crate::lyapunov::default_parallelism();
    // P = β P̃ solves the CARE of (A, βG, Q/β): ‖βG‖ ≈ ‖Q/β‖ (β a power of 2: exact).
    let (ng, nq) = (g.norm_l2(), q.norm_l2());
    let beta = if ng > 0.0 && nq > 0.0 {
        (0.5 * (nq / ng).log2()).round().exp2()
    } else {
        1.0
    };
    let mut z = Hamiltonian {
        a: a.to_owned(),
        g: Mat::from_fn(n, n, |i, j| beta * g[(i, j)]),
        q: Mat::from_fn(n, n, |i, j| q[(i, j)] / beta),
    };
    let mut quasi_definite = true;
    let mut iterations = 0;
    let mut prev = f64::INFINITY;
    loop {
        crate::guard::check()?;
        if iterations == SIGN_MAX_ITER {
            return Err(Error::convergence(format!(
                "sign function of the Hamiltonian: no convergence in {SIGN_MAX_ITER} steps (last relative change {prev:.2e}): \
                 eigenvalues of H near the imaginary axis ((A, B) nearly not stabilisable or (Q, A) nearly not detectable)"
            )));
        }
        iterations += 1;
        let qd = if quasi_definite {
            inverse_quasi_definite(&z, par)
        } else {
            None
        };
        let (zi, logdet) = match qd {
            Some(inv) if probe_backward_error(&z, &inv.0) <= PROBE_TOL => inv,
            Some(_) => {
                quasi_definite = false;
                inverse_lu(&z)?
            }
            None => inverse_lu(&z)?,
        };
        // Z⁺ = ½(μZ + Z⁻¹/μ), μ = |det Z|^(−1/2n), block by block.
        let mu = (-logdet / (2 * n) as f64).exp();
        let (half_mu, half_inv) = (0.5 * mu, 0.5 / mu);
        let (mut dz2, mut nz2) = (0.0f64, 0.0f64);
        for (cur, inv, weight) in [
            (&mut z.a, &zi.a, 2.0),
            (&mut z.g, &zi.g, 1.0),
            (&mut z.q, &zi.q, 1.0),
        ] {
            let (mut d2, mut v2) = (0.0f64, 0.0f64);
            for j in 0..n {
                for i in 0..n {
                    let old = cur[(i, j)];
                    let v = half_mu * old + half_inv * inv[(i, j)];
                    d2 += (v - old) * (v - old);
                    v2 += v * v;
                    cur[(i, j)] = v;
                }
            }
            dz2 += weight * d2;
            nz2 += weight * v2;
        }
        let nz = nz2.sqrt();
        if !nz.is_finite() {
            return Err(Error::numerical(
                "sign function of the Hamiltonian: the iterates overflowed",
            ));
        }
        let change = dz2.sqrt() / nz;
        // Stop at SIGN_TOL; or once the convergence is seen to be quadratic (the change at
        // most 10× the square of the previous one) and the error of this iterate, about the
        // square of its change, is below SIGN_TOL (the next step would only confirm it); or
        // at the rounding floor (the change no longer shrinks).
        let quadratic = change <= 10.0 * prev * prev;
        if change <= SIGN_TOL
            || (quadratic && change * change <= SIGN_TOL)
            || (change <= 1e-6 && change >= prev)
        {
            break;
        }
        prev = change;
    }
    // W = sign(H) = [A −G; −Q −Aᵀ]:  [W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁], i.e.
    // [−G; I − Aᵀ] P = [−A − I; Q]  (2n × n, consistent up to the iterate's error).
    let p = stable_subspace_solve(&z);
    let p = Mat::from_fn(n, n, |i, j| 0.5 * beta * (p[(i, j)] + p[(j, i)]));
    if !p.norm_l2().is_finite() {
        return Err(Error::numerical(
            "sign function of the Hamiltonian: P is not finite",
        ));
    }
    Ok((p, iterations))
}

/// P from the converged sign iterate W = [A −G; −Q −Aᵀ]: the solution of
/// [−G; I − Aᵀ] P = [−A − I; Q]. First its square lower half (I − Aᵀ) P = Q by LU (about a
/// third of the least-squares flops), kept when the whole system's relative residual
/// ‖[−G; I − Aᵀ] P − [−A − I; Q]‖_F / (‖[−G; I − Aᵀ]‖_F ‖P‖_F + ‖[−A − I; Q]‖_F), estimated
/// from its product with two fixed vectors, is at most [`HALF_SOLVE_RESIDUAL`]; otherwise
/// the least-squares solution of the whole (QR), which does not need I − Aᵀ to be well
/// conditioned. Newton–Kleinman polishes either, and the answer is checked after it.
fn stable_subspace_solve(z: &Hamiltonian) -> Mat<f64> {
    let n = z.n();
    let lower = Mat::from_fn(n, n, |i, j| (if i == j { 1.0 } else { 0.0 }) - z.a[(j, i)]);
    let pb = lower.partial_piv_lu().solve(&z.q);
    // The residual R of the whole system, probed with two fixed vectors (O(n²) instead of
    // two n × n products): ‖R‖_F ≈ ‖R X‖_F √n / ‖X‖_F. Top block −G P + A + I; the lower
    // block's is LU's backward error.
    let x = Mat::from_fn(n, 2, |i, j| {
        ((i as f64) * [0.618_034, 0.414_214][j] + 0.1 + j as f64).sin()
    });
    let px = &pb * &x;
    let top = &z.a * &x + &x - &z.g * &px;
    let bottom = &lower * &px - &z.q * &x;
    let probe =
        (top.squared_norm_l2() + bottom.squared_norm_l2()).sqrt() * (n as f64).sqrt() / x.norm_l2();
    let m1_norm = (z.g.squared_norm_l2() + lower.squared_norm_l2()).sqrt();
    let a_plus_i = Mat::from_fn(n, n, |i, j| z.a[(i, j)] + if i == j { 1.0 } else { 0.0 });
    let rhs_norm = (a_plus_i.squared_norm_l2() + z.q.squared_norm_l2()).sqrt();
    let res = probe / (m1_norm * pb.norm_l2() + rhs_norm);
    if res <= HALF_SOLVE_RESIDUAL {
        return pb;
    }
    let m1 = Mat::from_fn(2 * n, n, |i, j| {
        if i < n {
            -z.g[(i, j)]
        } else {
            lower[(i - n, j)]
        }
    });
    let rhs = Mat::from_fn(2 * n, n, |i, j| {
        if i < n {
            -a_plus_i[(i, j)]
        } else {
            z.q[(i - n, j)]
        }
    });
    m1.qr().solve_lstsq(&rhs)
}

/// Largest relative residual at which [`stable_subspace_solve`] keeps the LU solution of the
/// lower half (the least-squares solution's is 1e-16–1e-12 on converged iterates).
const HALF_SOLVE_RESIDUAL: f64 = 1e-12;

fn sym(m: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// Relative residual of the CARE (see [`Care::residual`]).
pub fn care_residual(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    p: MatRef<'_, f64>,
) -> Result<f64> {
    let ch = r
        .llt(Side::Lower)
        .map_err(|_| Error::input("R: must be symmetric positive definite"))?;
    Ok(residual_with_product(a, b, q, &ch, p).0)
}

/// The residual matrix AᵀP + PA − PGP + Q of the CARE (G = BR⁻¹Bᵀ) and its quadratic term
/// PGP, from the one n × n product AᵀP (P symmetric: PA = (AᵀP)ᵀ).
fn residual_parts(
    at_p: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    ch: &faer::linalg::solvers::Llt<f64>,
    p: MatRef<'_, f64>,
) -> (Mat<f64>, Mat<f64>) {
    let bt_p = b.transpose() * p;
    let quad = bt_p.transpose() * ch.solve(&bt_p);
    let res = at_p + at_p.transpose() - &quad + q;
    (res, quad)
}

/// ‖R‖_F / (2‖A‖_F‖P‖_F + ‖PGP‖_F + ‖Q‖_F) from those norms (0 for a zero denominator).
fn relative_residual(res: f64, quad: f64, a: f64, p: f64, q: f64) -> f64 {
    let den = 2.0 * a * p + quad + q;
    if den == 0.0 { 0.0 } else { res / den }
}

/// ‖D⁻¹ M D⁻¹‖_F, without forming it.
fn unbalanced_norm(m: &Mat<f64>, d: &[f64]) -> f64 {
    let mut s = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)] / (d[i] * d[j]);
            s += v * v;
        }
    }
    s.sqrt()
}

/// The relative residual of P and the product AᵀP it came from.
fn residual_with_product(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    ch: &faer::linalg::solvers::Llt<f64>,
    p: MatRef<'_, f64>,
) -> (f64, Mat<f64>) {
    let at_p = transpose_times(a, p, crate::lyapunov::default_parallelism());
    let (res, quad) = residual_parts(at_p.as_ref(), b, q, ch, p);
    let rel = relative_residual(
        res.norm_l2(),
        quad.norm_l2(),
        a.norm_l2(),
        p.norm_l2(),
        q.norm_l2(),
    );
    (rel, at_p)
}

/// Solve the CARE on the (balanced) problem that [`care_with`] checked and passes on.
#[allow(clippy::too_many_arguments)]
fn care_plain(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    k0: Option<MatRef<'_, f64>>,
    start: Start,
    tol: f64,
    max_iter: usize,
) -> Result<Care> {
    // Inputs were checked by `care_with` before balancing.
    let (n, m) = (a.nrows(), b.ncols());
    let ch = r
        .llt(Side::Lower)
        .map_err(|_| Error::input("R: must be symmetric positive definite"))?;
    if let Some(k0) = k0 {
        let acl = a - b * k0;
        let s = spectral_abscissa(acl.as_ref());
        if s.is_nan() || s >= 0.0 {
            return Err(Error::input(format!(
                "K0: A − B·K0 is not stable (max Re λ = {s:.3e}); Newton–Kleinman needs a stabilising start"
            )));
        }
        return finish(
            newton(a, b, q, r, &ch, k0.to_owned(), None, tol, max_iter),
            "K0",
        );
    }
    let mut why_not_sign: Option<String> = None;
    if start == Start::Sign {
        let rib = ch.solve(b.transpose());
        let g = sym(&(b * &rib));
        match care_sign(a, g.as_ref(), q) {
            Ok((p0, its)) => {
                let k1 = ch.solve(&(b.transpose() * &p0));
                match newton(a, b, q, r, &ch, k1, Some(p0), tol, max_iter) {
                    Ok(mut c) => {
                        c.sign_iterations = its;
                        c.start = "sign".into();
                        return Ok(c);
                    }
                    // Only a start that does not stabilise is abandoned; later failures are real.
                    Err(NewtonError::Start(e))
                        if e.kind != crate::error::ErrorKind::Interrupted =>
                    {
                        why_not_sign = Some(format!("its gain fails at the first step: {}", e.msg))
                    }
                    Err(NewtonError::Start(e) | NewtonError::Other(e)) => return Err(e),
                }
            }
            Err(e) if e.kind == crate::error::ErrorKind::Interrupted => return Err(e),
            Err(e) => why_not_sign = Some(e.msg),
        }
    }
    // Stable to working precision: −s above rounding of the eigenvalues (8 n ε ‖A‖_F).
    let s = spectral_abscissa(a);
    if s.is_nan() || s >= -8.0 * n as f64 * f64::EPSILON * a.norm_l2() {
        let why = match &why_not_sign {
            Some(w) => format!(
                ". The sign-function start failed ({w}): (A, B) not stabilisable or (Q, A) not \
                 detectable, or a very ill-conditioned problem"
            ),
            None => String::new(),
        };
        return Err(Error::input(format!(
            "A: not stable to working precision (max Re λ = {s:.3e}), so the zero gain cannot start \
             Newton–Kleinman; give a stabilising initial gain K0 (e.g. from pole placement){why}"
        )));
    }
    let label = match why_not_sign {
        Some(w) => format!("zero (sign start abandoned: {w})"),
        None => "zero".into(),
    };
    finish(
        newton(a, b, q, r, &ch, Mat::zeros(m, n), None, tol, max_iter),
        &label,
    )
}

/// Why [`newton`] returned no answer.
enum NewtonError {
    /// At the first step: the start does not stabilise, or its Lyapunov solve failed.
    Start(Error),
    /// Later (no convergence, a failed solve).
    Other(Error),
}

fn finish(r: std::result::Result<Care, NewtonError>, start: &str) -> Result<Care> {
    match r {
        Ok(mut c) => {
            c.start = start.into();
            Ok(c)
        }
        Err(NewtonError::Start(e)) | Err(NewtonError::Other(e)) => Err(e),
    }
}

/// Newton–Kleinman from the gain `k` (and, if known, the P it came from). Every closed loop's
/// stability is checked from the Schur form of its Lyapunov solve; by Kleinman's theorem
/// (Q ⪰ 0, (Q, A) detectable) a stabilising first gain makes all later ones stabilising, so
/// an unstable later loop is reported as a numerical failure.
#[allow(clippy::too_many_arguments)]
fn newton(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    ch: &faer::linalg::solvers::Llt<f64>,
    mut k: Mat<f64>,
    mut p_old: Option<Mat<f64>>,
    tol: f64,
    max_iter: usize,
) -> std::result::Result<Care, NewtonError> {
    let n = a.nrows();
    let opts = LyapOptions::default();
    let mut step = f64::INFINITY;
    let mut prev_step = f64::INFINITY;
    let mut prev_res = f64::INFINITY;
    // AᵀP of the returned P (from its residual)
    let mut at_p: Option<Mat<f64>> = None;
    let fail = |it: usize, e: Error| {
        if it == 1 {
            NewtonError::Start(e)
        } else {
            NewtonError::Other(e)
        }
    };
    for it in 1..=max_iter {
        crate::guard::check().map_err(NewtonError::Other)?;
        let acl = a - b * &k;
        let rhs = sym(&(q.to_owned() + k.transpose() * r * &k));
        // The solve balances A − B·K_k itself (K_k changes its scaling at every step).
        let (p, info) = lyap_with(acl.transpose(), rhs.as_ref(), &opts).map_err(|e| {
            let msg = format!(
                "closed loop A − B·K of Newton–Kleinman step {it}: {}",
                e.msg
            );
            fail(it, Error::new(e.kind, msg))
        })?;
        if info.max_re_eig >= 0.0 || info.max_re_eig.is_nan() {
            let msg = format!(
                "Newton–Kleinman step {it}: A − B·K is not stable (max Re λ = {:.3e})",
                info.max_re_eig
            );
            return Err(fail(
                it,
                if it == 1 {
                    Error::input(msg)
                } else {
                    Error::numerical(msg)
                },
            ));
        }
        let p = sym(&p);
        let pn = p.norm_l2();
        if let Some(po) = &p_old {
            step = if pn == 0.0 {
                0.0
            } else {
                (&p - po).norm_l2() / pn
            };
        }
        k = ch.solve(&(b.transpose() * &p));
        // Stop at `tol`; from a step ≤ STAGNATION on, also when the Riccati residual is at
        // rounding level, or when neither the step shrinks 4× nor the residual halves (the
        // rounding floor; the caller checks the residual).
        let mut done = step <= tol;
        let mut residual = f64::NAN;
        if !done && step <= STAGNATION {
            let (rel, m) = residual_with_product(a, b, q, ch, p.as_ref());
            residual = rel;
            done = residual <= RESIDUAL_FLOOR
                || (step > 0.25 * prev_step && residual > 0.5 * prev_res);
            prev_res = residual;
            // kept only for the P that is returned (not through another Lyapunov solve)
            if done {
                at_p = Some(m);
            }
        }
        prev_step = step;
        p_old = Some(p);
        if done {
            let p = p_old.take().unwrap_or_else(|| Mat::zeros(n, n));
            if residual.is_nan() {
                let (rel, m) = residual_with_product(a, b, q, ch, p.as_ref());
                (residual, at_p) = (rel, Some(m));
            }
            return Ok(Care {
                p,
                k,
                iterations: it,
                sign_iterations: 0,
                start: String::new(),
                closed_loop_abscissa: info.max_re_eig,
                residual,
                step,
                certified: false,
                at_p,
            });
        }
    }
    Err(NewtonError::Other(Error::convergence(format!(
        "Newton–Kleinman: no convergence in {max_iter} iterations (last relative step {step:.2e} > {tol:.0e})"
    ))))
}

/// Solve the CARE after diagonal balancing of A ([`balance`]): sign-function start, then
/// Newton–Kleinman (module docs); with `k0`, Newton–Kleinman from it.
///
/// With x̃ = D⁻¹x: Ã = D⁻¹AD, B̃ = D⁻¹B, Q̃ = DQD, K̃0 = K0·D; then P = D⁻¹P̃D⁻¹, K = K̃D⁻¹.
/// `tol`: stop when the relative step ‖P̃_k − P̃_{k−1}‖_F / ‖P̃_k‖_F ≤ tol (1e-13 is a good
/// default: the iteration is quadratic, so the step after that is at rounding level), or,
/// from a step ≤ [`STAGNATION`] on, when the (balanced) Riccati residual is ≤
/// [`RESIDUAL_FLOOR`] or neither the step shrinks 4× nor the residual halves (rounding floor
/// of an ill-conditioned problem; the Python layer then requires a residual ≤ 1e-9).
/// The residual reported is that of the original (unbalanced) equation.
/// Errors: shapes/finiteness/symmetry (`Input`); R not positive definite (`Input`); `k0` not
/// stabilising, or no stabilising start found (A unstable, no `k0`, and the sign-function
/// start failed: (A, B) not stabilisable or (Q, A) not detectable?) (`Input`); no convergence
/// in `max_iter` steps (`Convergence`); a failed Lyapunov solve of a closed loop (its kind,
/// the step named).
pub fn care(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    k0: Option<MatRef<'_, f64>>,
    tol: f64,
    max_iter: usize,
) -> Result<Care> {
    care_with(a, b, q, r, k0, Start::Sign, tol, max_iter)
}

/// [`care`] with the choice of start: [`Start::Sign`] (the default of [`care`]; ignored when
/// `k0` is given) or [`Start::Newton`] (Newton–Kleinman from `k0`, or from 0).
#[allow(clippy::too_many_arguments)]
pub fn care_with(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    k0: Option<MatRef<'_, f64>>,
    start: Start,
    tol: f64,
    max_iter: usize,
) -> Result<Care> {
    let n = check::square("A", a)?;
    check::finite("A", a)?;
    check::shape("B", b, Some(n), None)?;
    check::finite("B", b)?;
    let m = b.ncols();
    check::shape("Q", q, Some(n), Some(n))?;
    check::symmetric("Q", q)?;
    check::shape("R", r, Some(m), Some(m))?;
    check::symmetric("R", r)?;
    if let Some(k) = k0 {
        check::shape("K0", k, Some(m), Some(n))?;
        check::finite("K0", k)?;
    }
    let d = balance(a);
    let ab = Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let bb = Mat::from_fn(n, m, |i, j| b[(i, j)] / d[i]);
    let qb = Mat::from_fn(n, n, |i, j| q[(i, j)] * d[i] * d[j]);
    let k0b = k0.map(|k| Mat::from_fn(m, n, |i, j| k[(i, j)] * d[j]));
    let mut s = care_plain(
        ab.as_ref(),
        bb.as_ref(),
        qb.as_ref(),
        r,
        k0b.as_ref().map(|k| k.as_ref()),
        start,
        tol,
        max_iter,
    )?;
    let par = crate::lyapunov::default_parallelism();
    let ch = r
        .llt(Side::Lower)
        .map_err(|_| Error::input("R: must be symmetric positive definite"))?;
    // One product ÃᵀP̃ serves the residual and the stability certificate (both in the
    // balanced frame, where the certificate is better scaled: a similarity, same eigenvalues).
    let at_p = match s.at_p.take() {
        Some(m) => m,
        None => transpose_times(ab.as_ref(), s.p.as_ref(), par),
    };
    let (res_b, quad_b) =
        residual_parts(at_p.as_ref(), bb.as_ref(), qb.as_ref(), &ch, s.p.as_ref());
    let certified = stability_certificate(
        ab.as_ref(),
        bb.as_ref(),
        s.p.as_ref(),
        s.k.as_ref(),
        Some(at_p.as_ref()),
        CERTIFICATE_MARGIN,
        par,
    );
    drop(at_p);
    let p = Mat::from_fn(n, n, |i, j| s.p[(i, j)] / (d[i] * d[j]));
    let k = Mat::from_fn(m, n, |i, j| s.k[(i, j)] / d[j]);
    // The residual of the original equation: its matrix and PGP are the balanced ones scaled
    // by D⁻¹ · D⁻¹ (powers of two: exactly what the products in the original frame give,
    // barring overflow), normalised by the original norms.
    let residual = relative_residual(
        unbalanced_norm(&res_b, &d),
        unbalanced_norm(&quad_b, &d),
        a.norm_l2(),
        p.norm_l2(),
        q.norm_l2(),
    );
    Ok(Care {
        p,
        k,
        residual,
        certified,
        ..s
    })
}

/// min(‖A_K‖₁, ‖A_K‖_∞, ‖A_K‖_F) for A_K = A − B·K (formed entry by entry, not stored): an
/// upper bound of its spectral radius.
fn closed_loop_radius_bound(a: MatRef<'_, f64>, b: MatRef<'_, f64>, k: MatRef<'_, f64>) -> f64 {
    let (n, m) = (a.nrows(), b.ncols());
    let mut rows = vec![0.0f64; n];
    let (mut one, mut fro) = (0.0f64, 0.0f64);
    for j in 0..n {
        let mut col = 0.0;
        for (i, r) in rows.iter_mut().enumerate() {
            let mut v = a[(i, j)];
            for l in 0..m {
                v -= b[(i, l)] * k[(l, j)];
            }
            let v = v.abs();
            col += v;
            *r += v;
            fro += v * v;
        }
        one = one.max(col);
    }
    let inf = rows.iter().fold(0.0f64, |acc, &v| acc.max(v));
    one.min(inf).min(fro.sqrt())
}

/// AᵀP, with the given parallelism.
fn transpose_times(a: MatRef<'_, f64>, p: MatRef<'_, f64>, par: Par) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.ncols(), p.ncols());
    matmul(out.as_mut(), Accum::Replace, a.transpose(), p, 1.0, par);
    out
}

/// Whether the symmetric P proves A_K = A − B·K stable, every eigenvalue with
/// Re λ ≤ −`margin` · ρ(A_K), by Lyapunov's theorem: with W = −(A_Kᵀ P + P A_K), an eigenpair
/// A_K v = λ v gives −2 Re λ · v*Pv = v*Wv, so P ≻ 0 and W ⪰ 2μ P give Re λ ≤ −μ (a test on
/// the pencil (W, P), unchanged by a change of state coordinates). It holds for the CARE's P
/// and K = R⁻¹BᵀP, where W = Q + KᵀRK minus the Riccati residual (Kleinman's argument),
/// whenever Q + KᵀRK is definite above that residual.
///
/// `at_p`: the product AᵀP when the caller has it (else it is computed here).
///
/// The test is two Cholesky factorisations: of P − τ_P I and of W − 2μP − τ I with
/// μ = margin · min(‖A_K‖₁, ‖A_K‖_∞, ‖A_K‖_F) (≥ margin · ρ), where τ and τ_P bound the
/// rounding of W and the backward error of a successful factorisation:
/// τ = 8 (n + m + 1) ε ((‖A‖_F + ‖B‖_F ‖K‖_F) ‖P‖_F + ‖W‖_F) + 2 (n + 1) ε |tr W|,
/// τ_P = 8 (n + 1) ε ‖P‖_F + 2 (n + 1) ε |tr P|. Cost: one n × n product and two Cholesky
/// factorisations, a fraction of the spectrum. `false` says only that this test does not
/// decide (a semidefinite Q + KᵀRK, a smaller margin): the eigenvalues then do.
pub fn stability_certificate(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    p: MatRef<'_, f64>,
    k: MatRef<'_, f64>,
    at_p: Option<MatRef<'_, f64>>,
    margin: f64,
    par: Par,
) -> bool {
    // W = −(AᵀP + PA − U K − KᵀUᵀ), U = P B, from AᵀP (given, or computed here)
    let owned;
    let at_p = match at_p {
        Some(m) => m,
        None => {
            owned = transpose_times(a, p, par);
            owned.as_ref()
        }
    };
    let (n, m) = (a.nrows(), b.ncols());
    if n == 0 {
        return true;
    }
    let uk = (p * b) * k;
    let mut w = Mat::from_fn(n, n, |i, j| {
        -(at_p[(i, j)] + at_p[(j, i)] - uk[(i, j)] - uk[(j, i)])
    });
    drop(uk);
    let (na, nb, nk, np) = (a.norm_l2(), b.norm_l2(), k.norm_l2(), p.norm_l2());
    let eps = f64::EPSILON;
    let trace = |x: MatRef<'_, f64>| (0..n).map(|i| x[(i, i)]).sum::<f64>().abs();
    // rounding of W, then the backward error of a Cholesky factorisation that succeeds
    // ((n + 1) ε trace, Demmel), doubled
    let tau = 8.0 * (n + m + 1) as f64 * eps * ((na + nb * nk) * np + w.norm_l2())
        + 2.0 * (n + 1) as f64 * eps * trace(w.as_ref());
    let two_mu = 2.0 * margin * closed_loop_radius_bound(a, b, k);
    let tau_p = 8.0 * (n + 1) as f64 * eps * np + 2.0 * (n + 1) as f64 * eps * trace(p);
    if !(tau.is_finite() && two_mu.is_finite() && tau_p.is_finite()) {
        return false;
    }
    for j in 0..n {
        for i in 0..n {
            w[(i, j)] -= two_mu * p[(i, j)];
        }
    }
    let mut pp = p.to_owned();
    for i in 0..n {
        pp[(i, i)] -= tau_p;
        w[(i, i)] -= tau;
    }
    cholesky_lower(&pp, par).is_some() && cholesky_lower(&w, par).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `care_with(a, b, q, r, k0, start, 1e-13, 60)`.
    fn solve(
        a: &Mat<f64>,
        b: &Mat<f64>,
        q: &Mat<f64>,
        r: &Mat<f64>,
        k0: Option<&Mat<f64>>,
        start: Start,
    ) -> Result<Care> {
        let k0 = k0.map(|k| k.as_ref());
        care_with(
            a.as_ref(),
            b.as_ref(),
            q.as_ref(),
            r.as_ref(),
            k0,
            start,
            1e-13,
            60,
        )
    }

    #[test]
    fn scalar_care() {
        // a = −1, b = 1, q = 3, r = 1: p² + 2p − 3 = 0 → p = 1.
        let a = Mat::from_fn(1, 1, |_, _| -1.0);
        let b = Mat::from_fn(1, 1, |_, _| 1.0);
        let q = Mat::from_fn(1, 1, |_, _| 3.0);
        let r = Mat::from_fn(1, 1, |_, _| 1.0);
        let s = solve(&a, &b, &q, &r, None, Start::Sign).unwrap();
        assert!((s.p[(0, 0)] - 1.0).abs() < 1e-12);
        assert!(s.residual < 1e-14);
    }

    fn scalar(v: f64) -> Mat<f64> {
        Mat::from_fn(1, 1, |_, _| v)
    }

    #[test]
    fn unstable_a_sign_start_and_k0() {
        // a = 1, b = q = r = 1: p² − 2p − 1 = 0 → p = 1 + √2 (stabilising root).
        let (a, b, q, r) = (scalar(1.0), scalar(1.0), scalar(1.0), scalar(1.0));
        let p_exact = 1.0 + 2f64.sqrt();
        // The sign-function start needs no stabilising gain.
        let s = solve(&a, &b, &q, &r, None, Start::Sign).unwrap();
        assert!(s.sign_iterations > 0);
        assert!((s.p[(0, 0)] - p_exact).abs() < 1e-12);
        // Newton–Kleinman from 0 cannot start: the error asks for K0.
        let e = solve(&a, &b, &q, &r, None, Start::Newton).unwrap_err();
        assert!(e.msg.contains("K0"), "{}", e.msg);
        // With K0 = 3 (a − b k0 = −2) it converges to the same P.
        let k0 = scalar(3.0);
        let s = solve(&a, &b, &q, &r, Some(&k0), Start::Sign).unwrap();
        assert_eq!(s.sign_iterations, 0);
        assert!((s.p[(0, 0)] - p_exact).abs() < 1e-12);
    }

    #[test]
    fn not_stabilisable_is_an_input_error() {
        // a = 1 unstable and b = 0: no gain stabilises; both starts fail, clearly.
        let (a, b, q, r) = (scalar(1.0), scalar(0.0), scalar(1.0), scalar(1.0));
        let e = solve(&a, &b, &q, &r, None, Start::Sign).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Input);
        assert!(e.msg.contains("stabilisable"), "{}", e.msg);
    }

    #[test]
    fn sign_start_matches_newton_from_zero() {
        // Lightly damped 2-mass chain with one force input.
        let a = Mat::from_fn(4, 4, |i, j| {
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-2.0, 1.0, -0.02, 0.01],
                [1.0, -1.0, 0.01, -0.01],
            ][i][j]
        });
        let b = Mat::from_fn(4, 1, |i, _| if i == 3 { 1.0 } else { 0.0 });
        let q = Mat::<f64>::identity(4, 4);
        let r = scalar(0.5);
        let s1 = solve(&a, &b, &q, &r, None, Start::Sign).unwrap();
        let s2 = solve(&a, &b, &q, &r, None, Start::Newton).unwrap();
        assert!(s1.sign_iterations > 0 && s2.sign_iterations == 0);
        assert!(
            s1.iterations < s2.iterations,
            "{} vs {}",
            s1.iterations,
            s2.iterations
        );
        let d = (&s1.p - &s2.p).norm_l2() / s2.p.norm_l2();
        assert!(d < 1e-12, "relative difference {d:.2e}");
        assert!(s1.residual < 1e-14 && s2.residual < 1e-14);
    }

    /// A random Hamiltonian iterate [A −G; −Q −Aᵀ] with Q ≻ 0 (or of rank `q_rank`) and G of
    /// rank 2, all of it multiplied by `scale` (a change of the time unit).
    fn random_hamiltonian(n: usize, q_rank: usize, scale: f64, seed: u64) -> Hamiltonian {
        let mut rng = crate::testutil::TestRng::seed_from_u64(seed);
        let mut u = |_: usize, _: usize| rng.uniform::<f64>() - 0.5;
        let a = Mat::from_fn(n, n, &mut u);
        let bg = Mat::from_fn(n, 2, &mut u);
        let cq = Mat::from_fn(n, q_rank, &mut u);
        let mut q = &cq * cq.transpose();
        if q_rank >= n {
            for i in 0..n {
                q[(i, i)] += 1.0;
            }
        }
        let g = sym(&(&bg * bg.transpose()));
        Hamiltonian {
            a: a * scale,
            g: g * scale,
            q: sym(&q) * scale,
        }
    }

    #[test]
    fn quasi_definite_inverse_matches_lu() {
        // The same iterate in two time scales (entries ~1 and ~1e4): the block inverse agrees
        // with LU's to 1e-11 relative, its log-determinant too, and it passes the probe.
        for scale in [1.0, 1e4] {
            let n = 40;
            let z = random_hamiltonian(n, n, scale, 11);
            let (qd, ld_qd) = inverse_quasi_definite(&z, Par::Seq).expect("Q ≻ 0: quasi-definite");
            let (lu, ld_lu) = inverse_lu(&z).unwrap();
            let zi_norm = lu.norm_sq().sqrt();
            let diff = (2.0 * (&qd.a - &lu.a).squared_norm_l2()
                + (&qd.g - &lu.g).squared_norm_l2()
                + (&qd.q - &lu.q).squared_norm_l2())
            .sqrt();
            assert!(
                diff <= 1e-11 * zi_norm,
                "scale {scale}: {:.2e}",
                diff / zi_norm
            );
            assert!(
                (ld_qd - ld_lu).abs() <= 1e-10 * ld_lu.abs().max(1.0),
                "{ld_qd} vs {ld_lu}"
            );
            let e = probe_backward_error(&z, &qd);
            assert!(e <= PROBE_TOL, "probe {e:.2e}");
            // the probe sees a wrong inverse
            let mut bad = qd;
            bad.q[(0, 0)] *= 1.0 + 1e-6;
            assert!(probe_backward_error(&z, &bad) > PROBE_TOL);
        }
        // Q of rank 3: no Cholesky factor, so no quasi-definite inverse (LU takes the step)
        let z = random_hamiltonian(30, 3, 1.0, 13);
        assert!(inverse_quasi_definite(&z, Par::Seq).is_none());
        // Q of rank 3 + 1e-9·I: Cholesky succeeds, but the unpivoted blocks lose everything
        // (Z itself is well conditioned): the probe rejects the inverse
        let mut z = random_hamiltonian(40, 3, 1.0, 14);
        for i in 0..40 {
            z.q[(i, i)] += 1e-9;
        }
        let (qd, _) = inverse_quasi_definite(&z, Par::Seq).expect("Cholesky passes");
        let e = probe_backward_error(&z, &qd);
        assert!(e > 1e3 * PROBE_TOL, "probe {e:.2e}");
        let (lu, _) = inverse_lu(&z).unwrap();
        assert!(probe_backward_error(&z, &lu) <= PROBE_TOL);
    }

    #[test]
    fn sign_start_with_semidefinite_q() {
        // Q = c cᵀ of rank 1 on a stable, lightly damped 3-mass chain: the first sign steps
        // cannot use the quasi-definite inverse (and with 1e-9·I added, it is not accurate).
        // The answer is the one of Newton–Kleinman from K = 0, in two time scales (ω ~ 1
        // and ω ~ 1e3).
        for w in [1.0, 1e3] {
            let k = [[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]];
            let a = Mat::from_fn(6, 6, |i, j| match (i < 3, j < 3) {
                (true, true) => 0.0,
                (true, false) => {
                    if i == j - 3 {
                        1.0
                    } else {
                        0.0
                    }
                }
                (false, true) => -w * w * k[i - 3][j],
                (false, false) => -0.02 * w * k[i - 3][j - 3],
            });
            let b = Mat::from_fn(6, 1, |i, _| if i == 5 { 1.0 } else { 0.0 });
            let c = Mat::from_fn(6, 1, |i, _| if i == 0 { w } else { 0.0 });
            // rank 1, and rank 1 plus 1e-9 of its norm (definite, but nearly singular)
            for shift in [0.0, 1e-9 * w * w] {
                let mut q = &c * c.transpose();
                for i in 0..6 {
                    q[(i, i)] += shift;
                }
                let r = scalar(1.0);
                let s1 = solve(&a, &b, &q, &r, None, Start::Sign).unwrap();
                let s2 = solve(&a, &b, &q, &r, None, Start::Newton).unwrap();
                assert_eq!(s1.start, "sign");
                let d = (&s1.p - &s2.p).norm_l2() / s2.p.norm_l2();
                assert!(d < 1e-10, "ω {w}: relative difference {d:.2e}");
                assert!(s1.residual < 1e-13, "ω {w}: residual {:.2e}", s1.residual);
            }
        }
    }

    #[test]
    fn stable_subspace_from_an_exact_sign() {
        // W = T [−I Z; 0 I] T⁻¹ with T = [I 0; X I] is the sign of a Hamiltonian whose
        // stabilising solution is X (Z ⪯ 0): A = −I − ZX, G = −Z, Q = 2X + XZX. With
        // Z = diag(−0.5, −1, −1.5) the lower half I − Aᵀ = XZ + 2I is regular (LU); with X = I
        // and Z = diag(−2, −1, −0.5) it is singular, and the least-squares solution is taken.
        let x1 = Mat::from_fn(3, 3, |i, j| {
            [[2.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 1.0]][i][j]
        });
        let regular = (x1, [-0.5, -1.0, -1.5]);
        let singular = (Mat::<f64>::identity(3, 3), [-2.0, -1.0, -0.5]);
        for (x, zd) in [regular, singular] {
            let zm = Mat::from_fn(3, 3, |i, j| if i == j { zd[i] } else { 0.0 });
            let a = -(Mat::<f64>::identity(3, 3) + &zm * &x);
            let q = sym(&(&x * 2.0 + &x * &zm * &x));
            let w = Hamiltonian {
                a,
                g: -zm.clone(),
                q,
            };
            let p = stable_subspace_solve(&w);
            let d = (&p - &x).norm_l2() / x.norm_l2();
            assert!(d < 1e-14, "Z = {zd:?}: {d:.2e}");
        }
    }

    /// The 2-mass chain of `sign_start_matches_newton_from_zero` with its time unit changed
    /// (A → A/t, B → B/t: the same structure in seconds and in t-second units).
    fn chain_in_units(t: f64) -> (Mat<f64>, Mat<f64>) {
        let a = Mat::from_fn(4, 4, |i, j| {
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-2.0, 1.0, -0.02, 0.01],
                [1.0, -1.0, 0.01, -0.01],
            ][i][j]
                / t
        });
        let b = Mat::from_fn(4, 1, |i, _| if i == 3 { 1.0 / t } else { 0.0 });
        (a, b)
    }

    #[test]
    fn stability_certificate_decides_only_what_it_proves() {
        let par = Par::Seq;
        for t in [1.0, 1e-3, 1e3] {
            let (a, b) = chain_in_units(t);
            let q = Mat::<f64>::identity(4, 4);
            let s = solve(&a, &b, &q, &scalar(0.5), None, Start::Sign).unwrap();
            // the CARE's own P and K: proved, in every time unit
            assert!(s.certified, "t = {t}");
            assert!(stability_certificate(
                a.as_ref(),
                b.as_ref(),
                s.p.as_ref(),
                s.k.as_ref(),
                None,
                CERTIFICATE_MARGIN,
                par
            ));
            // the same P cannot prove the gain 0 stable with a margin of 1e-2 ρ: the
            // chain's own decay (about 0.005 · ρ) is below it
            let k0 = Mat::<f64>::zeros(1, 4);
            assert!(!stability_certificate(
                a.as_ref(),
                b.as_ref(),
                s.p.as_ref(),
                k0.as_ref(),
                None,
                1e-2,
                par
            ));
            // an indefinite P proves nothing, even where A − BK is stable
            let mut p_bad = s.p.clone();
            p_bad[(0, 0)] = -p_bad[(0, 0)];
            assert!(!stability_certificate(
                a.as_ref(),
                b.as_ref(),
                p_bad.as_ref(),
                s.k.as_ref(),
                None,
                CERTIFICATE_MARGIN,
                par
            ));
            // a destabilising gain: no P proves it (here the CARE's P)
            let k_bad = Mat::from_fn(1, 4, |_, j| -100.0 * s.k[(0, j)]);
            let acl = &a - &b * &k_bad;
            assert!(spectral_abscissa(acl.as_ref()) > 0.0);
            assert!(!stability_certificate(
                a.as_ref(),
                b.as_ref(),
                s.p.as_ref(),
                k_bad.as_ref(),
                None,
                CERTIFICATE_MARGIN,
                par
            ));
        }
        // a weight of rank 1 on 4 states: Q + KᵀRK has rank 2, so the certificate does not
        // decide, though the closed loop is stable (the eigenvalues then decide)
        let (a, b) = chain_in_units(1.0);
        let q = Mat::from_fn(4, 4, |i, j| if i == 0 && j == 0 { 1.0 } else { 0.0 });
        let s = solve(&a, &b, &q, &scalar(0.5), None, Start::Sign).unwrap();
        assert!(!s.certified);
        let acl = &a - &b * &s.k;
        assert!(spectral_abscissa(acl.as_ref()) < 0.0);
    }
}
