//! Robustness of a closed loop  ẋ = (A_open + κ W) x,  W = B_s G H: the stability interval
//! of the gain factor κ ([`gain`]) and Monte-Carlo spectra under element and gain errors
//! ([`montecarlo`]).
//!
//! Every spectrum is computed without eigenvectors by the core's own Hessenberg reduction
//! and multishift QR ([`crate::schur::eigenvalues`]). A matrix is *stable* when its
//! spectral abscissa is below `−STAB_TOL · ρ` (ρ the spectral radius): a relative test, the
//! same in every unit system.

pub mod gain;
pub mod montecarlo;

use crate::error::{Error, Result};
use faer::{MatRef, Par};
use rayon::prelude::*;

/// A matrix is stable iff max Re λ < −STAB_TOL · max |λ|.
pub const STAB_TOL: f64 = 1e-12;

/// Eigenvalues `(re, im)` of `a` after diagonal balancing (powers of two, an exact
/// similarity; [`crate::lyapunov::balance`]), computed on `par` without Schur vectors.
/// Structural state matrices have ‖A‖ ~ ω_max² but eigenvalues of modulus ω_max; balancing
/// makes the rounding of the eigenvalues relative to the spectrum, not to ‖A‖.
///
/// Errors: `Input` for a non-finite matrix, `Convergence` if the QR iteration fails,
/// `Interrupted`.
pub fn eigenvalues(a: MatRef<'_, f64>, par: Par) -> Result<Vec<(f64, f64)>> {
    crate::check::finite("A", a)?;
    let n = crate::check::square("A", a)?;
    let d = crate::lyapunov::balance(a);
    let ab = faer::Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    crate::schur::eigenvalues(ab.as_ref(), par)
}

/// max Re λ + STAB_TOL · max |λ| of `a` (negative: stable), from its [`eigenvalues`].
/// −∞ for an empty matrix.
///
/// Errors: as [`eigenvalues`].
pub fn stability_margin(a: MatRef<'_, f64>, par: Par) -> Result<f64> {
    if a.nrows() == 0 {
        return Ok(f64::NEG_INFINITY);
    }
    let ev = eigenvalues(a, par)?;
    let re = ev.iter().map(|z| z.0).fold(f64::NEG_INFINITY, f64::max);
    let rho = ev.iter().map(|z| z.0.hypot(z.1)).fold(0.0, f64::max);
    Ok(re + STAB_TOL * rho)
}

/// `f(0), …, f(count − 1)` on rayon's pool, in order. Each item runs on one thread with the
/// caller's cancellation token ([`crate::guard`]), so the results do not depend on the
/// number of threads; the first error (in item order) is returned.
pub(crate) fn par_map<T: Send>(
    count: usize,
    f: impl Fn(usize) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    let token = crate::guard::current();
    let run = |i: usize| -> Result<T> {
        crate::guard::check()?;
        f(i)
    };
    let out: Vec<Result<T>> = (0..count)
        .into_par_iter()
        .map(|i| match &token {
            Some(t) => crate::guard::with_token(t.clone(), || run(i)),
            None => run(i),
        })
        .collect();
    out.into_iter().collect()
}

/// `Input` error unless every entry of `a` is finite.
pub(crate) fn finite(name: &str, a: &[f64]) -> Result<()> {
    if a.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::input(format!("{name}: contains non-finite entries")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    #[test]
    fn margin_is_relative_and_workers_see_the_token() {
        // eigenvalues −1 ± 1000 i: margin −1 + 1e-12·√(1 + 1e6)
        let a = faer::Mat::from_fn(2, 2, |i, j| [[-1.0, 1000.0], [-1000.0, -1.0]][i][j]);
        let m = stability_margin(a.as_ref(), Par::Seq).unwrap();
        assert!((m - (-1.0 + STAB_TOL * 1_000_000.5f64.sqrt())).abs() < 1e-12);
        // a set token stops every item, on whichever thread it runs
        let tok = Arc::new(AtomicBool::new(true));
        let e = crate::guard::with_token(tok, || par_map(64, Ok)).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Interrupted);
        // without one, all items run, in order
        assert_eq!(par_map(5, |i| Ok(2 * i)).unwrap(), vec![0, 2, 4, 6, 8]);
    }
}
