//! Real Schur factorisation  A = Z T Zᵀ  (T upper quasi-triangular, Z orthogonal).
//!
//! pamix's own implementation on faer's public kernels (faer keeps its real Schur form
//! private):
//! 1. blocked Householder reduction to Hessenberg form H = Q₀ᵀ A Q₀ in the structure of
//!    LAPACK's xGEHRD/xLAHR2 (the memory-bound matrix–vector products of each panel split
//!    over two threads, the trailing updates by GEMM), and the explicit Q₀ from its block
//!    reflectors ([`hessenberg`]);
//! 2. the small-bulge multishift QR iteration with aggressive early deflation
//!    (Braman, Byers and Mathias 2002), in the structure of LAPACK's xLAQR0/3/5
//!    ([`multishift`]): chains of 3×3 bulges chased in windows whose orthogonal
//!    transformation is accumulated and applied to the rest of H and to Z by GEMM; the AED
//!    window is reduced recursively (or by the double-shift QR of [`lahqr`] below
//!    [`multishift::NMIN`]), reordered by block swaps ([`reorder`]) and returned to
//!    Hessenberg form;
//! 3. every 2×2 block standardised (complex-conjugate pair, equal diagonal), as LAPACK's
//!    dlanv2 does, so that the quasi-triangular solves see the same shapes as LAPACK's.
//!
//! Deterministic: the work split depends on the parallelism passed in, not on timing.

// The kernels index rows and columns of raw column-major storage in explicit loops.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod hessenberg;
pub mod lahqr;
pub mod multishift;
pub mod reorder;
pub mod small;

use crate::error::{Error, Result};
use faer::{Mat, MatRef, Par};
use std::time::Instant;

/// A real Schur factorisation `A = Z T Zᵀ`.
///
/// `t` is upper quasi-triangular: exactly zero below the first subdiagonal, and its
/// subdiagonal is non-zero only at the first row of a 2×2 diagonal block; two 2×2
/// blocks never overlap (checked). `blocks` lists the diagonal blocks as `(start, size)`.
#[derive(Debug, Clone)]
pub struct RealSchur {
    pub t: Mat<f64>,
    pub z: Mat<f64>,
    pub blocks: Vec<(usize, usize)>,
}

/// Wall time of the two phases of [`real_schur_timed`], in seconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct SchurTimes {
    /// Hessenberg reduction and the explicit Q₀.
    pub hessenberg: f64,
    /// Multishift QR iteration (accumulating into Z).
    pub qr: f64,
}

/// Largest real part of the eigenvalues of `a`, from its Schur form computed without Schur
/// vectors (about a third of the work of [`real_schur`]).
///
/// NaN if the QR iteration fails or `a` is not finite.
pub fn spectral_abscissa(a: MatRef<'_, f64>) -> f64 {
    if !(0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite())) {
        return f64::NAN;
    }
    match schur_impl(a, default_par(), false) {
        Ok((s, _)) => s.max_re_eig(),
        Err(_) => f64::NAN,
    }
}

/// Eigenvalues of a finite square matrix as `(re, im)` pairs, from its Schur form computed
/// without Schur vectors (Hessenberg reduction and the multishift QR of this module); a
/// complex pair appears as two entries, `im > 0` first.
///
/// Errors: `Input` for a non-finite matrix, `Convergence` if the QR iteration fails,
/// `Interrupted` when this thread's cancellation token is set.
pub fn eigenvalues(a: MatRef<'_, f64>, par: Par) -> Result<Vec<(f64, f64)>> {
    if !(0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite())) {
        return Err(Error::input("A: must be finite"));
    }
    let (s, _) = schur_impl(a, par, false)?;
    Ok(s.eigenvalues())
}

fn default_par() -> Par {
    crate::lyapunov::default_parallelism()
}

impl RealSchur {
    /// Largest real part of the eigenvalues (the spectral abscissa), from the diagonal blocks.
    pub fn max_re_eig(&self) -> f64 {
        let t = &self.t;
        self.blocks
            .iter()
            .map(|&(k, size)| {
                if size == 1 {
                    t[(k, k)]
                } else {
                    let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
                    let disc = 0.25 * (a - d) * (a - d) + b * c;
                    0.5 * (a + d) + if disc > 0.0 { disc.sqrt() } else { 0.0 }
                }
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The eigenvalues (re, im), one per row of T ([`quasi_eigenvalues`]).
    pub fn eigenvalues(&self) -> Vec<(f64, f64)> {
        quasi_eigenvalues(self.t.as_ref(), &self.blocks)
    }
}

/// The eigenvalues (re, im) of an upper quasi-triangular `t` with diagonal blocks `blocks`
/// ([`quasi_blocks`]), one per row; a 2×2 block gives the pair a ± i·√(−bc) of its
/// standardised form (equal diagonal), or its two real roots if it is not standardised.
pub fn quasi_eigenvalues(t: MatRef<'_, f64>, blocks: &[(usize, usize)]) -> Vec<(f64, f64)> {
    let mut ev = Vec::with_capacity(t.nrows());
    for &(k, size) in blocks {
        if size == 1 {
            ev.push((t[(k, k)], 0.0));
        } else {
            let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
            let re = 0.5 * (a + d);
            let disc = 0.25 * (a - d) * (a - d) + b * c;
            if disc >= 0.0 {
                ev.push((re + disc.sqrt(), 0.0));
                ev.push((re - disc.sqrt(), 0.0));
            } else {
                let im = (-disc).sqrt();
                ev.push((re, im));
                ev.push((re, -im));
            }
        }
    }
    ev
}

/// Diagonal blocks `(start, size)` (size 1 or 2) of an upper quasi-triangular matrix,
/// read from its subdiagonal. Errors if two non-zero subdiagonal entries are adjacent
/// (a 3×3 unreduced block: the QR iteration did not finish).
pub fn quasi_blocks(t: MatRef<'_, f64>) -> Result<Vec<(usize, usize)>> {
    let n = t.nrows();
    let mut blocks = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        if k + 1 < n && t[(k + 1, k)] != 0.0 {
            if k + 2 < n && t[(k + 2, k + 1)] != 0.0 {
                return Err(Error::numerical(format!(
                    "A: real Schur form has an unreduced block at rows {k}..{} (QR iteration incomplete)",
                    k + 2
                )));
            }
            blocks.push((k, 2));
            k += 2;
        } else {
            blocks.push((k, 1));
            k += 1;
        }
    }
    Ok(blocks)
}

/// Hessenberg reduction H = Q₀ᵀ A Q₀ of a copy of `a`, and the explicit Q₀
/// ([`hessenberg::reduce`], [`hessenberg::form_q`]). Entries of H below the subdiagonal are
/// zero.
pub fn hessenberg(a: MatRef<'_, f64>, par: Par) -> (Mat<f64>, Mat<f64>) {
    hessenberg_impl(a, par, true)
}

/// [`hessenberg`]; without `want_q` the returned Q is 0 × n.
fn hessenberg_impl(a: MatRef<'_, f64>, par: Par, want_q: bool) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let mut h = a.to_owned();
    let panels = hessenberg::reduce(h.as_mut(), par);
    let q = if want_q {
        hessenberg::form_q(n, &panels, par)
    } else {
        Mat::<f64>::zeros(0, n)
    };
    (h, q)
}

/// Compute the real Schur factorisation of a finite square matrix.
///
/// Errors: `Convergence` if the QR iteration does not converge (the iteration limit is
/// 30 sweeps per eigenvalue, as LAPACK's).
pub fn real_schur(a: MatRef<'_, f64>, par: Par) -> Result<RealSchur> {
    real_schur_timed(a, par).map(|(s, _)| s)
}

/// [`real_schur`] with the wall time of its two phases.
pub fn real_schur_timed(a: MatRef<'_, f64>, par: Par) -> Result<(RealSchur, SchurTimes)> {
    schur_impl(a, par, true)
}

/// The factorisation; without `want_z` the returned Z is 0 × n (eigenvalues only).
fn schur_impl(a: MatRef<'_, f64>, par: Par, want_z: bool) -> Result<(RealSchur, SchurTimes)> {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    if n <= 1 {
        let s = RealSchur {
            t: a.to_owned(),
            z: Mat::identity(n, n),
            blocks: (0..n).map(|k| (k, 1)).collect(),
        };
        return Ok((s, SchurTimes::default()));
    }
    let t0 = Instant::now();
    // As LAPACK's dgees: a matrix whose largest entry is outside [smlnum, 1/smlnum]
    // (smlnum = √safmin/ε ≈ 6.7e-139) is scaled by a power of two first (exact), so that
    // squares of its entries neither underflow nor overflow in the QR iteration.
    let amax = (0..n)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .fold(0.0f64, |m, (i, j)| m.max(a[(i, j)].abs()));
    let smlnum = f64::MIN_POSITIVE.sqrt() / f64::EPSILON;
    let scale = if amax > 0.0 && (amax < smlnum || amax > 1.0 / smlnum) {
        2f64.powi(-(amax.log2().round() as i32).clamp(-1000, 1000))
    } else {
        1.0
    };
    let (mut h, mut z) = if scale == 1.0 {
        hessenberg_impl(a, par, want_z)
    } else {
        let scaled = Mat::from_fn(n, n, |i, j| a[(i, j)] * scale);
        hessenberg_impl(scaled.as_ref(), par, want_z)
    };
    let t1 = Instant::now();
    multishift::multishift_qr(h.as_mut(), z.as_mut(), par, multishift::QrParams::default())
        .map_err(|i| {
            if i == multishift::INTERRUPTED {
                Error::new(crate::error::ErrorKind::Interrupted, "interrupted")
            } else {
                Error::convergence(format!(
                    "A: the QR iteration for the real Schur form did not converge (eigenvalue {i})"
                ))
            }
        })?;
    for j in 0..n {
        for i in j + 2..n {
            h[(i, j)] = 0.0;
        }
    }
    if scale != 1.0 {
        let inv = 1.0 / scale;
        for j in 0..n {
            for i in 0..(j + 2).min(n) {
                h[(i, j)] *= inv;
            }
        }
    }
    let times = SchurTimes {
        hessenberg: (t1 - t0).as_secs_f64(),
        qr: t1.elapsed().as_secs_f64(),
    };
    let blocks = quasi_blocks(h.as_ref())?;
    Ok((RealSchur { t: h, z, blocks }, times))
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    fn rand_mat(n: usize, seed: u64) -> Mat<f64> {
        let mut rng = TestRng::seed_from_u64(seed);
        Mat::from_fn(n, n, |_, _| rng.uniform::<f64>() - 0.5)
    }

    #[test]
    fn hessenberg_reduces_on_both_paths() {
        // n = 600 with two threads takes the two-thread panel path, n = 100 the serial one
        for (n, par) in [(100, Par::Seq), (600, Par::rayon(2)), (600, Par::Seq)] {
            let a = rand_mat(n, 40 + n as u64);
            let (h, q) = hessenberg(a.as_ref(), par);
            for j in 0..n {
                for i in j + 2..n {
                    assert_eq!(h[(i, j)], 0.0);
                }
            }
            let rec = &q * &h * q.transpose();
            let err = (&rec - &a).norm_l2() / a.norm_l2();
            let orth = (q.transpose() * &q - Mat::<f64>::identity(n, n)).norm_l2();
            assert!(
                err < 1e-14 * n as f64 && orth < 1e-14 * n as f64,
                "n={n}: {err:e} {orth:e}"
            );
        }
    }

    #[test]
    fn same_bits_every_run() {
        let a = rand_mat(700, 77);
        let s1 = real_schur(a.as_ref(), Par::rayon(2)).unwrap();
        let s2 = real_schur(a.as_ref(), Par::rayon(2)).unwrap();
        assert!(s1.t == s2.t && s1.z == s2.z);
    }

    #[test]
    fn abscissa_without_vectors_matches() {
        for (n, seed) in [(1, 1), (2, 2), (9, 3), (80, 4), (260, 5)] {
            let a = rand_mat(n, seed);
            let full = real_schur(a.as_ref(), Par::Seq).unwrap().max_re_eig();
            let quick = spectral_abscissa(a.as_ref());
            let ev = a.eigenvalues().unwrap();
            let faer = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            let tol = 1e-12 * a.norm_l2();
            assert!((full - quick).abs() <= tol, "n={n}: {full} vs {quick}");
            assert!(
                (faer - quick).abs() <= 1e-8 * a.norm_l2(),
                "n={n}: {faer} vs {quick}"
            );
        }
        let mut bad = rand_mat(4, 9);
        bad[(1, 2)] = f64::NAN;
        assert!(spectral_abscissa(bad.as_ref()).is_nan());
    }

    #[test]
    fn schur_reconstructs() {
        for (n, seed) in [(2, 1), (3, 2), (10, 3), (40, 4), (150, 5), (300, 6)] {
            let a = rand_mat(n, seed);
            let s = real_schur(a.as_ref(), Par::Seq).unwrap();
            let rec = &s.z * &s.t * s.z.transpose();
            let err = (&rec - &a).norm_l2() / a.norm_l2();
            assert!(err < 1e-14 * n as f64, "n={n} err={err}");
            let orth = (s.z.transpose() * &s.z - Mat::<f64>::identity(n, n)).norm_l2();
            assert!(orth < 1e-14 * n as f64, "n={n} orth={orth}");
            let covered: usize = s.blocks.iter().map(|b| b.1).sum();
            assert_eq!(covered, n);
        }
    }
}
