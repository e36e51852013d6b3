//! Bartels–Stewart:  A X + X Aᵀ + Q = 0.

use faer::prelude::*;
use crate::schur::{real_schur, RealSchur};
use crate::sylv::{mirror_upper, trlyap, Ctx, Singular};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Mat, MatRef, Par};
use std::time::Instant;

#[derive(Debug, Default, Clone, Copy)]
pub struct LyapTimes {
    pub schur: f64,
    pub transform: f64,
    pub solve: f64,
    pub back: f64,
}

/// Solve with a precomputed Schur form A = Z T Zᵀ (reuse across right-hand sides).
pub fn lyap_with_schur(
    s: &RealSchur,
    anorm: f64,
    q: MatRef<'_, f64>,
    par: Par,
    times: &mut LyapTimes,
) -> Result<Mat<f64>, Singular> {
    let n = q.nrows();
    let (t, z) = (s.t.as_ref(), s.z.as_ref());
    let t0 = Instant::now();
    // C = −Zᵀ Q Z: W = Q Z, upper triangle of −Zᵀ W
    let mut w = Mat::<f64>::zeros(n, n);
    matmul(w.as_mut(), Accum::Replace, q, z, 1.0, par);
    let mut y = Mat::<f64>::zeros(n, n);
    triangular::matmul(
        y.as_mut(),
        BlockStructure::TriangularUpper,
        Accum::Replace,
        z.transpose(),
        BlockStructure::Rectangular,
        w.as_ref(),
        BlockStructure::Rectangular,
        -1.0,
        par,
    );
    times.transform = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let ctx = Ctx { smin: 10.0 * f64::EPSILON * anorm, par };
    trlyap(t, y.as_mut(), &ctx)?;
    times.solve = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    // X = Z Y Zᵀ: W = Z Y, upper triangle of W Zᵀ, mirrored
    matmul(w.as_mut(), Accum::Replace, z, y.as_ref(), 1.0, par);
    let mut x = y; // reuse storage
    triangular::matmul(
        x.as_mut(),
        BlockStructure::TriangularUpper,
        Accum::Replace,
        w.as_ref(),
        BlockStructure::Rectangular,
        z.transpose(),
        BlockStructure::Rectangular,
        1.0,
        par,
    );
    mirror_upper(x.as_mut());
    times.back = t0.elapsed().as_secs_f64();
    Ok(x)
}

pub fn lyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>, par: Par) -> Result<(Mat<f64>, LyapTimes), String> {
    let mut times = LyapTimes::default();
    let t0 = Instant::now();
    let (s, _) = real_schur(a, par).map_err(|i| format!("QR did not converge at {i}"))?;
    times.schur = t0.elapsed().as_secs_f64();
    let x = lyap_with_schur(&s, a.norm_l2(), q, par, &mut times).map_err(|e| format!("singular {e:?}"))?;
    Ok((x, times))
}

/// ‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F) for symmetric X (one product).
pub fn residual(a: MatRef<'_, f64>, x: MatRef<'_, f64>, q: MatRef<'_, f64>, par: Par) -> f64 {
    let n = a.nrows();
    let mut w = Mat::<f64>::zeros(n, n);
    matmul(w.as_mut(), Accum::Replace, a, x, 1.0, par);
    let mut s = 0.0;
    for j in 0..n {
        for i in 0..n {
            let v = w[(i, j)] + w[(j, i)] + q[(i, j)];
            s += v * v;
        }
    }
    s.sqrt() / (2.0 * a.norm_l2() * x.norm_l2() + q.norm_l2())
}
