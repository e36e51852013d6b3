//! Input checks shared by every entry point of the core. Each names the argument.

use crate::error::{Error, Result};
use faer::MatRef;

/// `a` must be `nrows × ncols` (`None` = any).
pub fn shape(
    name: &str,
    a: MatRef<'_, f64>,
    nrows: Option<usize>,
    ncols: Option<usize>,
) -> Result<()> {
    let ok_r = nrows.is_none_or(|r| r == a.nrows());
    let ok_c = ncols.is_none_or(|c| c == a.ncols());
    if ok_r && ok_c {
        return Ok(());
    }
    let show = |d: Option<usize>| d.map_or("any".to_string(), |v| v.to_string());
    Err(Error::input(format!(
        "{name}: expected shape ({}, {}), found ({}, {})",
        show(nrows),
        show(ncols),
        a.nrows(),
        a.ncols()
    )))
}

/// `a` must be square.
pub fn square(name: &str, a: MatRef<'_, f64>) -> Result<usize> {
    if a.nrows() != a.ncols() {
        return Err(Error::input(format!(
            "{name}: must be square, found shape ({}, {})",
            a.nrows(),
            a.ncols()
        )));
    }
    Ok(a.nrows())
}

/// Every entry of `a` must be finite.
pub fn finite(name: &str, a: MatRef<'_, f64>) -> Result<()> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(Error::input(format!(
                    "{name}: entry ({i}, {j}) is not finite ({v})"
                )));
            }
        }
    }
    Ok(())
}

/// Frobenius norm.
pub fn fro(a: MatRef<'_, f64>) -> f64 {
    a.norm_l2()
}

/// Relative asymmetry ‖a − aᵀ‖_F / ‖a‖_F (0 for the zero matrix).
pub fn asymmetry(a: MatRef<'_, f64>) -> f64 {
    let n = a.nrows();
    let mut d = 0.0;
    for j in 0..n {
        for i in 0..j {
            let e = a[(i, j)] - a[(j, i)];
            d += 2.0 * e * e;
        }
    }
    let s = fro(a);
    if s == 0.0 { 0.0 } else { d.sqrt() / s }
}

/// Default relative tolerance for "symmetric" inputs.
pub const SYMMETRY_TOL: f64 = 1e-10;

/// `a` must be square, finite and symmetric to `SYMMETRY_TOL` (relative, Frobenius).
pub fn symmetric(name: &str, a: MatRef<'_, f64>) -> Result<usize> {
    let n = square(name, a)?;
    finite(name, a)?;
    let asym = asymmetry(a);
    if asym > SYMMETRY_TOL {
        return Err(Error::input(format!(
            "{name}: must be symmetric (relative asymmetry ‖{name}−{name}ᵀ‖/‖{name}‖ = {asym:.3e} > {SYMMETRY_TOL:.0e})"
        )));
    }
    Ok(n)
}
