//! Real Schur factorisation A = Z T Zᵀ: faer's blocked Hessenberg reduction, Z formed from
//! the block reflectors (exploiting the identity's structure), then the multishift QR.

use faer::prelude::*;
use crate::multishift::{multishift_qr, QrParams, STATS};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::evd::hessenberg::{hessenberg_in_place, hessenberg_in_place_scratch};
use faer::linalg::householder::{
    apply_block_householder_on_the_left_in_place_scratch,
    apply_block_householder_on_the_left_in_place_with_conj,
};
use faer::linalg::qr::no_pivoting::factor::recommended_block_size;
use faer::{Conj, Mat, MatRef, Par};

thread_local! { pub static FORMZ: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) }; }

#[derive(Debug, Clone)]
pub struct RealSchur {
    pub t: Mat<f64>,
    pub z: Mat<f64>,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct SchurTimes {
    pub hessenberg: f64,
    pub form_z: f64,
    pub qr: f64,
    pub sweep_local: f64,
    pub sweep_gemm: f64,
    pub aed_local: f64,
    pub aed_gemm: f64,
    pub small: f64,
    pub sweeps: usize,
    pub aeds: usize,
    pub top_sweeps: usize,
    pub top_aeds: usize,
    pub top_aed_defl: usize,
    pub top_shifts: usize,
    pub form_z_s: f64,
}

/// Hessenberg reduction H = Qᵀ A Q (in place of a copy) and the explicit Q.
pub fn hessenberg(a: MatRef<'_, f64>, par: Par) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let mut h = a.to_owned();
    let mut q = Mat::<f64>::identity(n, n);
    if n <= 2 {
        return (h, q);
    }
    let bs = std::env::var("HBS").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| recommended_block_size::<f64>(n - 1, n - 1)).min(n - 1);
    let mut hh = Mat::<f64>::zeros(bs, n - 1);
    let req = StackReq::any_of(&[
        hessenberg_in_place_scratch::<f64>(n, bs, par, Default::default()),
        apply_block_householder_on_the_left_in_place_scratch::<f64>(n - 1, bs, n - 1),
    ]);
    let mut buf = MemBuffer::new(req);
    let stack = MemStack::new(&mut buf);
    hessenberg_in_place(h.as_mut(), hh.as_mut(), par, stack, Default::default());
    let tz = crate::multishift::now();
    // Q = H_0 H_1 … H_{n-2} (reflector j acts on rows j+1..n); applied to I from the left
    // in reverse block order, block j only touches Q[j+1.., j+1..].
    {
        let basis = h.as_ref().submatrix(1, 0, n - 1, n - 1);
        let size = n - 1;
        let nb = hh.nrows();
        let mut j = size;
        let mut block = size % nb;
        if block == 0 {
            block = nb;
        }
        while j > 0 {
            let jp = j - block;
            block = nb;
            let ess = basis.submatrix(jp, jp, size - jp, j - jp);
            let fac = hh.as_ref().submatrix(0, jp, j - jp, j - jp);
            let target = q.as_mut().submatrix_mut(1 + jp, 1 + jp, size - jp, size - jp);
            apply_block_householder_on_the_left_in_place_with_conj(
                ess,
                fac,
                Conj::No,
                target,
                par,
                stack,
            );
            j = jp;
        }
    }
    FORMZ.with(|f| f.set((crate::multishift::now() - tz)));
    for j in 0..n {
        for i in j + 2..n {
            h[(i, j)] = 0.0;
        }
    }
    (h, q)
}

pub fn real_schur(a: MatRef<'_, f64>, par: Par) -> Result<(RealSchur, SchurTimes), usize> {
    real_schur_with(a, par, QrParams::default())
}

pub fn real_schur_with(
    a: MatRef<'_, f64>,
    par: Par,
    params: QrParams,
) -> Result<(RealSchur, SchurTimes), usize> {
    let mut times = SchurTimes::default();
    let t0 = crate::multishift::now();
    let n = a.nrows();
    let (mut h, mut z) = hessenberg_timed(a, par, &mut times);
    STATS.with(|s| *s.borrow_mut() = Default::default());
    let t1 = crate::multishift::now();
    multishift_qr(h.as_mut(), z.as_mut(), par, params)?;
    times.qr = (crate::multishift::now() - t1);
    STATS.with(|s| {
        let s = s.borrow();
        times.sweep_local = s.t_sweep_local;
        times.sweep_gemm = s.t_sweep_gemm;
        times.aed_local = s.t_aed_local;
        times.aed_gemm = s.t_aed_gemm;
        times.small = s.t_small;
        times.sweeps = s.sweeps;
        times.aeds = s.aeds;
        times.top_sweeps = s.top_sweeps;
        times.top_aeds = s.top_aeds;
        times.top_aed_defl = s.top_aed_defl;
        times.top_shifts = s.top_shifts;
    });
    for j in 0..n {
        for i in j + 2..n {
            h[(i, j)] = 0.0;
        }
    }
    let _ = t0;
    Ok((RealSchur { t: h, z }, times))
}

fn hessenberg_timed(a: MatRef<'_, f64>, par: Par, times: &mut SchurTimes) -> (Mat<f64>, Mat<f64>) {
    let t0 = crate::multishift::now();
    let r = hessenberg(a, par);
    times.hessenberg = (crate::multishift::now() - t0);
    times.form_z_s = FORMZ.with(|f| f.get());
    r
}
