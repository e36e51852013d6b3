//! Small-bulge multishift QR with aggressive early deflation (Braman–Byers–Mathias), in the
//! structure of LAPACK's xLAQR0/3/5: chains of 3×3 bulges chased in windows whose
//! orthogonal transformation is accumulated and applied to the rest of H and to Z by GEMM;
//! AED on a trailing window solved by a recursive call (or the small double-shift QR),
//! with reordering by block swaps and a spike reflected back to Hessenberg form.

use super::lahqr::{lahqr, negligible, smlnum_for};
use super::reorder::{block_size_at, move_up};
use super::small::{Raw, ULP, lanv2, larfg, quasi_eigs};
use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use std::cell::RefCell;

fn aed_lahqr_max() -> usize {
    NMIN
}

fn ublk() -> usize {
    6
}
fn nstep_factor() -> f64 {
    1.5
}

/// Blocks smaller than this go to the double-shift QR.
pub const NMIN: usize = 75;
/// Percentage of the AED window that must deflate to skip the sweep.
pub const NIBBLE: usize = 14;
const KEXSH: usize = 6;
const KEXNW: usize = 5;

#[derive(Clone, Copy, Debug, Default)]
pub struct QrParams {
    /// shift count as a function of the active block size (0 = LAPACK's iparmq table)
    pub ns_override: usize,
    pub nw_override: usize,
}

/// LAPACK iparmq-like number of shifts.
pub fn rec_shifts(nh: usize) -> usize {
    if nh < 30 {
        2
    } else if nh < 60 {
        4
    } else if nh < 150 {
        10
    } else if nh < 590 {
        let l = (nh as f64).log2().round() as usize;
        10.max(nh / l)
    } else if nh < 3000 {
        64
    } else if nh < 6000 {
        128
    } else {
        256
    }
}
pub fn rec_window(nh: usize, ns: usize) -> usize {
    if nh <= 500 { ns } else { 3 * ns / 2 }
}

/// Apply the orthogonal `u` (size w) acting on indices lo..lo+w of the similarity:
/// rows lo..lo+w of H right of the window (columns hi_col..n), columns lo..lo+w of H above
/// the window (rows 0..lo), and columns lo..lo+w of Z.
fn apply_window(
    h: &mut MatMut<'_, f64>,
    z: &mut MatMut<'_, f64>,
    u: &Mat<f64>,
    lo: usize,
    active: (usize, usize),
    par: Par,
) {
    let w = u.nrows();
    apply_window_blocks(h, z, u.as_ref(), &[(0, w, 0, w)], lo, active, par);
}

/// The part of H that a transformation of the active block [ktop, kbot] must update outside
/// its window: rows from `rstart` above it and columns up to `cend` beyond it. With Schur
/// vectors (Z has rows) that is all of H (T is wanted); for eigenvalues only (Z has no rows)
/// it is the active block itself, as LAPACK's xLAQR0 without T: the couplings to the blocks
/// above and below do not change the eigenvalues, and nothing reads them afterwards.
fn far_range(z: &MatMut<'_, f64>, n: usize, active: (usize, usize)) -> (usize, usize) {
    if z.nrows() == 0 {
        (active.0, active.1 + 1)
    } else {
        (0, n)
    }
}

/// Column blocks of U with their nonzero row ranges: (c0, c1, r0, r1).
fn u_blocks(ulo: &[usize], uhi: &[usize], p: usize) -> Vec<(usize, usize, usize, usize)> {
    let w = ulo.len();
    let p = p.max(1).min(w);
    let mut out = Vec::with_capacity(p);
    for b in 0..p {
        let c0 = b * w / p;
        let c1 = (b + 1) * w / p;
        if c1 <= c0 {
            continue;
        }
        let r0 = ulo[c0..c1].iter().copied().min().unwrap();
        let r1 = uhi[c0..c1].iter().copied().max().unwrap();
        out.push((c0, c1, r0, r1));
    }
    out
}

thread_local! {
    static WORK: RefCell<Mat<f64>> = const { RefCell::new(Mat::new()) };
}
fn with_work<R>(r: usize, c: usize, f: impl FnOnce(MatMut<'_, f64>) -> R) -> R {
    WORK.with(|w| {
        let mut w = w.borrow_mut();
        if w.nrows() < r || w.ncols() < c {
            *w = Mat::zeros(r.max(w.nrows()), c.max(w.ncols()));
        }
        f(w.as_mut().submatrix_mut(0, 0, r, c))
    })
}
/// Row/column panel size of the cache-blocked window updates.
fn panel() -> usize {
    256
}

/// blk ← blk · U exploiting U's zero structure (column blocks with row ranges), in row
/// panels that stay in cache; the two halves of the rows run on two threads.
fn gemm_right_blocks(
    u: MatRef<'_, f64>,
    blocks: &[(usize, usize, usize, usize)],
    blk: MatMut<'_, f64>,
    par: Par,
) {
    let (m, w) = (blk.nrows(), blk.ncols());
    if m == 0 || w == 0 {
        return;
    }
    let pb = panel();
    if par.degree() > 1 && m >= 2 * pb {
        let half = (m / 2 / 8) * 8;
        let (a, b) = blk.split_at_row_mut(half);
        rayon::join(
            || gemm_right_blocks(u, blocks, a, Par::Seq),
            || gemm_right_blocks(u, blocks, b, Par::Seq),
        );
        return;
    }
    let mut blk = blk;
    let mut r = 0;
    while r < m {
        let rb = pb.min(m - r);
        let mut x = blk.rb_mut().submatrix_mut(r, 0, rb, w);
        with_work(rb, w, |mut tmp| {
            for &(c0, c1, r0, r1) in blocks {
                matmul(
                    tmp.rb_mut().submatrix_mut(0, c0, rb, c1 - c0),
                    Accum::Replace,
                    x.as_ref().submatrix(0, r0, rb, r1 - r0),
                    u.submatrix(r0, c0, r1 - r0, c1 - c0),
                    1.0,
                    par,
                );
            }
            x.copy_from(tmp.rb());
        });
        r += rb;
    }
}
/// blk ← Uᵀ · blk exploiting U's zero structure: [`gemm_right_blocks`] on the transpose
/// (blkᵀ ← blkᵀ · U).
fn gemm_left_t_blocks(
    u: MatRef<'_, f64>,
    blocks: &[(usize, usize, usize, usize)],
    blk: MatMut<'_, f64>,
    par: Par,
) {
    gemm_right_blocks(u, blocks, blk.transpose_mut(), par)
}

#[allow(clippy::too_many_arguments)]
fn apply_window_blocks(
    h: &mut MatMut<'_, f64>,
    z: &mut MatMut<'_, f64>,
    u: MatRef<'_, f64>,
    blocks: &[(usize, usize, usize, usize)],
    lo: usize,
    active: (usize, usize),
    par: Par,
) {
    let n = h.ncols();
    let w = u.nrows();
    let hi = lo + w;
    let (rstart, cend) = far_range(z, n, active);
    if cend > hi {
        gemm_left_t_blocks(
            u,
            blocks,
            h.rb_mut().submatrix_mut(lo, hi, w, cend - hi),
            par,
        );
    }
    if lo > rstart {
        gemm_right_blocks(
            u,
            blocks,
            h.rb_mut().submatrix_mut(rstart, lo, lo - rstart, w),
            par,
        );
    }
    let zr = z.nrows();
    gemm_right_blocks(u, blocks, z.rb_mut().submatrix_mut(0, lo, zr, w), par);
}

/// Solve a small active block [ktop, kbot] by the double-shift QR on a local copy, then
/// apply its orthogonal factor by GEMM.
fn small_block(
    h: &mut MatMut<'_, f64>,
    z: &mut MatMut<'_, f64>,
    ktop: usize,
    kbot: usize,
    par: Par,
) -> Result<(), usize> {
    let w = kbot - ktop + 1;
    let mut t = h.as_ref().submatrix(ktop, ktop, w, w).to_owned();
    let mut v = Mat::<f64>::identity(w, w);
    lahqr(Raw::new(t.as_mut()), Raw::new(v.as_mut()), 0, w - 1).map_err(|i| i + ktop)?;
    h.rb_mut()
        .submatrix_mut(ktop, ktop, w, w)
        .copy_from(t.as_ref());
    apply_window(h, z, &v, ktop, (ktop, kbot), par);
    Ok(())
}

/// Real Schur form of the whole Hessenberg matrix `h` (n×n), accumulating into `z`
/// (any number of rows, n columns): on return h is standardised quasi-triangular.
pub fn multishift_qr(
    mut h: MatMut<'_, f64>,
    mut z: MatMut<'_, f64>,
    par: Par,
    params: QrParams,
) -> Result<(), usize> {
    let n = h.nrows();
    if n == 0 {
        return Ok(());
    }
    if n < NMIN {
        return lahqr(Raw::new(h.rb_mut()), Raw::new(z.rb_mut()), 0, n - 1);
    }
    multishift_inner(h, z, par, params)
}

fn multishift_inner(
    mut h: MatMut<'_, f64>,
    mut z: MatMut<'_, f64>,
    par: Par,
    params: QrParams,
) -> Result<(), usize> {
    let n = h.nrows();
    let ilo = 0usize;
    let ihi = n - 1;
    let nh_all = n;
    let mut nsr = if params.ns_override > 0 {
        params.ns_override
    } else {
        rec_shifts(nh_all)
    };
    nsr = nsr.min((n - 3) / 6).min(ihi - ilo);
    nsr = 2usize.max(nsr - nsr % 2);
    let mut nwr = if params.nw_override > 0 {
        params.nw_override
    } else {
        rec_window(nh_all, rec_shifts(nh_all))
    };
    nwr = 2usize.max(nwr).min(ihi - ilo + 1).min((n - 1) / 3);
    let nwmax = ((n - 1) / 3).min(nwr.max(2 * nwr));
    let itmax = 30 * 10usize.max(nh_all);
    let smlnum = smlnum_for(nh_all);

    let mut kbot = ihi as isize;
    let mut ndfl = 1usize;
    let mut nw = nwr;
    let mut it = 0usize;
    let mut sr: Vec<f64> = Vec::new();
    let mut si: Vec<f64> = Vec::new();
    while kbot >= ilo as isize {
        it += 1;
        if it > itmax {
            return Err(kbot as usize);
        }
        if crate::guard::check().is_err() {
            return Err(INTERRUPTED);
        }
        let kb = kbot as usize;
        // locate the active block (deflate negligible subdiagonals on the way)
        let hr = Raw::new(h.rb_mut());
        let mut k = kb;
        while k > ilo {
            if hr.get(k, k - 1) == 0.0 {
                break;
            }
            if negligible(hr, k, ilo, kb, smlnum) {
                hr.set(k, k - 1, 0.0);
                break;
            }
            k -= 1;
        }
        let ktop = k;
        let nh = kb - ktop + 1;
        if nh < NMIN || nh <= 4 {
            small_block(&mut h, &mut z, ktop, kb, par)?;
            kbot = ktop as isize - 1;
            ndfl = 1;
            continue;
        }
        // AED window size
        let nwupbd = nh.min(nwmax);
        if ndfl < KEXNW {
            nw = nwupbd.min(nwr);
        } else {
            nw = nwupbd.min(2 * nw);
        }
        if nw < nwmax && nw >= nh - 1 {
            nw = nh;
        }
        let (ls, ld) = aed(&mut h, &mut z, ktop, kb, nw, par, params, &mut sr, &mut si)?;
        kbot -= ld as isize;
        let kb2 = kbot;
        let do_sweep = ld == 0
            || (100 * ld <= nw * NIBBLE && (kb2 - ktop as isize + 1) > NMIN.min(nwmax) as isize);
        if do_sweep && kb2 >= ktop as isize + 2 {
            let kb2 = kb2 as usize;
            let mut ns = nsr.min(2.max(kb2 - ktop));
            ns -= ns % 2;
            let mut shr: Vec<f64>;
            let mut shi: Vec<f64>;
            if ndfl.is_multiple_of(KEXSH) {
                // exceptional shifts
                shr = Vec::new();
                shi = Vec::new();
                let hr = Raw::new(h.rb_mut());
                let ks = kb2 + 1 - ns;
                let mut i = kb2;
                while i >= (ks + 1).max(ktop + 2) {
                    let ss = hr.get(i, i - 1).abs() + hr.get(i - 1, i - 2).abs();
                    let aa = 0.75 * ss + hr.get(i, i);
                    let (_, _, _, _, r1, i1, r2, i2, _, _) = lanv2(aa, ss, -0.4375 * ss, aa);
                    shr.push(r1);
                    shi.push(i1);
                    shr.push(r2);
                    shi.push(i2);
                    if i < 2 {
                        break;
                    }
                    i -= 2;
                }
                while shr.len() < ns {
                    let x = hr.get(kb2, kb2);
                    shr.push(x);
                    shi.push(0.0);
                }
                shr.truncate(ns);
                shi.truncate(ns);
            } else {
                // AED shifts (last ls entries of sr/si correspond to the undeflated window)
                if ls <= ns / 2 || sr.len() < ns {
                    // eigenvalues of the trailing ns×ns submatrix
                    let ks = kb2 + 1 - ns;
                    let mut t = h.as_ref().submatrix(ks, ks, ns, ns).to_owned();
                    let mut v = Mat::<f64>::zeros(0, ns);
                    let res = if ns < NMIN {
                        lahqr(Raw::new(t.as_mut()), Raw::new(v.as_mut()), 0, ns - 1)
                    } else {
                        multishift_qr(t.as_mut(), v.as_mut(), par, params)
                    };
                    sr.clear();
                    si.clear();
                    if res.is_ok() {
                        quasi_eigs(Raw::new(t.as_mut()), 0, ns, &mut sr, &mut si);
                    } else {
                        // fall back to the diagonal
                        for i in 0..ns {
                            sr.push(t[(i, i)]);
                            si.push(0.0);
                        }
                    }
                }
                // take whole units (real shifts, conjugate pairs) from the bottom
                let mut idx: Vec<usize> = Vec::new();
                let mut i = sr.len();
                let mut singles = Vec::new();
                while i > 0 && idx.len() < ns {
                    if si[i - 1] < 0.0 && i >= 2 {
                        if idx.len() + 2 > ns {
                            break;
                        }
                        idx.push(i - 1);
                        idx.push(i - 2);
                        i -= 2;
                    } else {
                        singles.push(idx.len());
                        idx.push(i - 1);
                        i -= 1;
                    }
                }
                if idx.len() % 2 == 1 {
                    let pos = *singles.last().unwrap();
                    idx.remove(pos);
                }
                idx.reverse();
                shr = idx.iter().map(|&i| sr[i]).collect();
                shi = idx.iter().map(|&i| si[i]).collect();
                ns = shr.len();
                // sort by decreasing magnitude (keeps conjugate pairs together)
                let m = shr.len();
                for kk in (1..m).rev() {
                    let mut sorted = true;
                    for i in 0..kk {
                        if shr[i].abs() + shi[i].abs() < shr[i + 1].abs() + shi[i + 1].abs() {
                            shr.swap(i, i + 1);
                            shi.swap(i, i + 1);
                            sorted = false;
                        }
                    }
                    if sorted {
                        break;
                    }
                }
            }
            if ns >= 2 {
                // two real shifts: use the one closer to h[kbot,kbot] twice
                if ns == 2 && shi[0] == 0.0 {
                    let x = h[(kb2, kb2)];
                    let s = if (shr[0] - x).abs() < (shr[1] - x).abs() {
                        shr[0]
                    } else {
                        shr[1]
                    };
                    shr[0] = s;
                    shr[1] = s;
                }
                // shuffle into pairs of real shifts and conjugate pairs
                let mut i = 0;
                while i + 2 < ns {
                    if shi[i] != -shi[i + 1] {
                        shr.swap(i + 1, i + 2);
                        shi.swap(i + 1, i + 2);
                    }
                    i += 2;
                }
                sweep(&mut h, &mut z, ktop, kb2, &shr[..ns], &shi[..ns], par);
            }
        }
        if ld > 0 {
            ndfl = 1;
        } else {
            ndfl += 1;
        }
    }
    Ok(())
}

/// Aggressive early deflation on the trailing nw×nw window of the active block
/// [ktop, kbot]. Returns (undeflated count ls, deflated count ld); `sr`/`si` receive the
/// eigenvalues of the undeflated part (candidate shifts).
#[allow(clippy::too_many_arguments)]
fn aed(
    h: &mut MatMut<'_, f64>,
    z: &mut MatMut<'_, f64>,
    ktop: usize,
    kbot: usize,
    nw: usize,
    par: Par,
    params: QrParams,
    sr: &mut Vec<f64>,
    si: &mut Vec<f64>,
) -> Result<(usize, usize), usize> {
    let nw = nw.min(kbot - ktop + 1);
    let kwtop = kbot + 1 - nw;
    let mut s = if kwtop == ktop {
        0.0
    } else {
        h[(kwtop, kwtop - 1)]
    };
    sr.clear();
    si.clear();
    let smlnum = smlnum_for(kbot - ktop + 1);
    if nw == 1 {
        let x = h[(kwtop, kwtop)];
        if s.abs() <= smlnum.max(ULP * x.abs()) {
            if kwtop > ktop {
                h[(kwtop, kwtop - 1)] = 0.0;
            }
            return Ok((0, 1));
        }
        sr.push(x);
        si.push(0.0);
        return Ok((1, 0));
    }
    let mut t = h.as_ref().submatrix(kwtop, kwtop, nw, nw).to_owned();
    for j in 0..nw {
        for i in j + 2..nw {
            t[(i, j)] = 0.0;
        }
    }
    let mut v = Mat::<f64>::identity(nw, nw);
    let res = if nw < aed_lahqr_max() {
        lahqr(Raw::new(t.as_mut()), Raw::new(v.as_mut()), 0, nw - 1)
    } else {
        let wpar = if nw >= 400 { par } else { Par::Seq };
        multishift_qr(t.as_mut(), v.as_mut(), wpar, QrParams::default())
    };
    let _ = params;
    if res.is_err() {
        // no deflation; shifts from the diagonal
        for i in 0..nw {
            sr.push(h[(kwtop + i, kwtop + i)]);
            si.push(0.0);
        }
        return Ok((nw, 0));
    }
    let tr = Raw::new(t.as_mut());
    let vr = Raw::new(v.as_mut());
    // deflation detection
    let mut ns = nw;
    let mut ilst = 0usize;
    while ilst < ns {
        let bulge = ns >= 2 && tr.get(ns - 1, ns - 2) != 0.0;
        if !bulge {
            let mut tnorm = tr.get(ns - 1, ns - 1).abs();
            if tnorm == 0.0 {
                tnorm = s.abs();
            }
            if (s * vr.get(0, ns - 1)).abs() <= smlnum.max(ULP * tnorm) {
                ns -= 1;
            } else {
                let here = move_up(tr, vr, ns - 1, ilst);
                let _ = here;
                ilst += 1;
            }
        } else {
            let mut tnorm = tr.get(ns - 1, ns - 1).abs()
                + tr.get(ns - 1, ns - 2).abs().sqrt() * tr.get(ns - 2, ns - 1).abs().sqrt();
            if tnorm == 0.0 {
                tnorm = s.abs();
            }
            let sp = (s * vr.get(0, ns - 1))
                .abs()
                .max((s * vr.get(0, ns - 2)).abs());
            if sp <= smlnum.max(ULP * tnorm) {
                ns -= 2;
            } else {
                move_up(tr, vr, ns - 2, ilst);
                ilst += 2;
            }
        }
    }
    // if a 2×2 block straddles the boundary after failed swaps, keep it undeflated
    if ns > 0 && ns < nw && tr.get(ns, ns - 1) != 0.0 {
        ns += 1;
    }
    if ns == 0 {
        s = 0.0;
    }
    // shifts: eigenvalues of the undeflated part
    quasi_eigs(tr, 0, ns, sr, si);
    let ld = nw - ns;
    if ns < nw || s == 0.0 {
        if ns > 1 && s != 0.0 {
            // reflect the spike back: w = V[0, 0..ns]
            let mut x: Vec<f64> = (0..ns).map(|j| vr.get(0, j)).collect();
            let tau = super::small::larfg_slice(&mut x);
            let mut u = x.clone();
            u[0] = 1.0;
            if tau != 0.0 {
                // T[0..ns, :] ← (I − τuuᵀ) T[0..ns, :]
                for c in 0..nw {
                    let mut d = 0.0;
                    for i in 0..ns {
                        d += u[i] * tr.get(i, c);
                    }
                    let d = d * tau;
                    for i in 0..ns {
                        tr.set(i, c, tr.get(i, c) - d * u[i]);
                    }
                }
                // T[0..ns, 0..ns] ← T (I − τuuᵀ);  V[:, 0..ns] likewise
                for m in [tr, vr] {
                    let rows = if m.ptr == tr.ptr { ns } else { nw };
                    for r in 0..rows {
                        let mut d = 0.0;
                        for j in 0..ns {
                            d += m.get(r, j) * u[j];
                        }
                        let d = d * tau;
                        for j in 0..ns {
                            m.set(r, j, m.get(r, j) - d * u[j]);
                        }
                    }
                }
            }
            // Hessenberg reduction of T[0..ns, 0..ns], transformations applied to
            // T[0..ns, ns..nw] and V[:, 0..ns]
            small_hessenberg(tr, vr, ns);
        }
        if kwtop > ktop {
            h[(kwtop, kwtop - 1)] = s * vr.get(0, 0);
        }
        for j in 0..nw {
            for i in 0..nw {
                if i > j + 1 {
                    t[(i, j)] = 0.0;
                }
            }
        }
        h.rb_mut()
            .submatrix_mut(kwtop, kwtop, nw, nw)
            .copy_from(t.as_ref());
        apply_window(h, z, &v, kwtop, (ktop, kbot), par);
    }
    Ok((ns, ld))
}

/// Unblocked Householder reduction of the leading ns×ns part of `t` to Hessenberg form;
/// applied from the left to all columns of t (rows 0..ns), from the right to the first ns
/// columns of t (rows 0..ns) and of v (all rows).
fn small_hessenberg(t: Raw, v: Raw, ns: usize) {
    let nw = t.ncols;
    let mut x = vec![0.0f64; ns];
    for j in 0..ns.saturating_sub(2) {
        let len = ns - j - 1;
        for i in 0..len {
            x[i] = t.get(j + 1 + i, j);
        }
        let tau = super::small::larfg_slice(&mut x[..len]);
        let beta = x[0];
        x[0] = 1.0;
        if tau == 0.0 {
            continue;
        }
        t.set(j + 1, j, beta);
        for i in 1..len {
            t.set(j + 1 + i, j, 0.0);
        }
        // left: rows j+1..ns, columns j+1..nw
        for c in j + 1..nw {
            let mut d = 0.0;
            for i in 0..len {
                d += x[i] * t.get(j + 1 + i, c);
            }
            let d = d * tau;
            for i in 0..len {
                t.set(j + 1 + i, c, t.get(j + 1 + i, c) - d * x[i]);
            }
        }
        // right: columns j+1..ns of t (rows 0..ns) and of v (all rows)
        for (m, rows) in [(t, ns), (v, v.nrows)] {
            for r in 0..rows {
                let mut d = 0.0;
                for i in 0..len {
                    d += m.get(r, j + 1 + i) * x[i];
                }
                let d = d * tau;
                for i in 0..len {
                    m.set(r, j + 1 + i, m.get(r, j + 1 + i) - d * x[i]);
                }
            }
        }
    }
}

/// First column of (H − s1)(H − s2) at the top-left corner (k0) of the active block,
/// scaled (dlaqr1 semantics for n = 3).
fn shift_col3(h: Raw, k0: usize, sr1: f64, si1: f64, sr2: f64, si2: f64) -> [f64; 3] {
    let h11 = h.get(k0, k0);
    let h21 = h.get(k0 + 1, k0);
    let h12 = h.get(k0, k0 + 1);
    let h22 = h.get(k0 + 1, k0 + 1);
    let h32 = h.get(k0 + 2, k0 + 1);
    let s = (h11 - sr2).abs() + si2.abs() + h21.abs();
    if s == 0.0 {
        return [0.0; 3];
    }
    let h21s = h21 / s;
    [
        h21s * h12 + (h11 - sr1) * ((h11 - sr2) / s) - si1 * (si2 / s),
        h21s * (h11 + h22 - sr1 - sr2),
        h21s * h32,
    ]
}

/// Apply I − τ u uᵀ (u = [1, v1, v2] or [1, v1]) from the left to rows r0..r0+len of
/// columns c0..c1.
#[inline]
fn refl_left(h: Raw, r0: usize, len: usize, c0: usize, c1: usize, tau: f64, v: [f64; 2]) {
    unsafe {
        if len == 3 {
            for c in c0..c1 {
                let p = h.ptr.add(r0 + c * h.ld);
                let s = (*p + v[0] * *p.add(1) + v[1] * *p.add(2)) * tau;
                *p -= s;
                *p.add(1) -= s * v[0];
                *p.add(2) -= s * v[1];
            }
        } else {
            for c in c0..c1 {
                let p = h.ptr.add(r0 + c * h.ld);
                let s = (*p + v[0] * *p.add(1)) * tau;
                *p -= s;
                *p.add(1) -= s * v[0];
            }
        }
    }
}
/// Apply I − τ u uᵀ from the right to columns c0..c0+len of rows r0..r1.
#[inline]
fn refl_right(h: Raw, c0: usize, len: usize, r0: usize, r1: usize, tau: f64, v: [f64; 2]) {
    super::small::refl_right_cols(h, c0, len, r0, r1, tau, v);
}

/// Deferred left updates of one chase step: column c (cstart ≤ c < c1) gets, bottom first,
/// every reflector (r0, len, τ, v) of `refl` (sorted by decreasing r0) with r0 < c. The
/// reflectors of neighbouring bulges share a row, so one column is a serial chain; four
/// columns are processed together to overlap their chains.
fn left_deferred(h: Raw, refl: &[(usize, usize, f64, [f64; 2])], cstart: usize, c1: usize) {
    #[cfg(target_arch = "x86_64")]
    if super::small::fma_available() {
        // SAFETY: the CPU has AVX2 and FMA
        return unsafe { left_deferred_fma(h, refl, cstart, c1) };
    }
    left_deferred_impl::<false>(h, refl, cstart, c1)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn left_deferred_fma(
    h: Raw,
    refl: &[(usize, usize, f64, [f64; 2])],
    cstart: usize,
    c1: usize,
) {
    left_deferred_impl::<true>(h, refl, cstart, c1)
}

#[inline(always)]
fn fm<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// One reflector on rows r0.. of the column at p.
#[inline(always)]
unsafe fn refl_col<const FMA: bool>(p: *mut f64, len: usize, tau: f64, v: [f64; 2]) {
    unsafe {
        if len == 3 {
            let (x, y, z) = (*p, *p.add(1), *p.add(2));
            let s = fm::<FMA>(v[1], z, fm::<FMA>(v[0], y, x)) * tau;
            *p = x - s;
            *p.add(1) = fm::<FMA>(-s, v[0], y);
            *p.add(2) = fm::<FMA>(-s, v[1], z);
        } else {
            let (x, y) = (*p, *p.add(1));
            let s = fm::<FMA>(v[0], y, x) * tau;
            *p = x - s;
            *p.add(1) = fm::<FMA>(-s, v[0], y);
        }
    }
}

#[inline(always)]
fn left_deferred_impl<const FMA: bool>(
    h: Raw,
    refl: &[(usize, usize, f64, [f64; 2])],
    cstart: usize,
    c1: usize,
) {
    let nr = refl.len();
    // first(c): index of the first reflector active for column c (suffix refl[first..])
    let first_for = |c: usize| refl.partition_point(|r| r.0 >= c);
    let mut c = cstart;
    unsafe {
        while c + 4 <= c1 {
            let f0 = first_for(c);
            // extras of columns c+1..c+3 (active for them, not for c): bottom ones, first
            for k in 1..4 {
                let fk = first_for(c + k);
                let col = h.col(c + k);
                for &(r0, len, tau, v) in &refl[fk..f0] {
                    refl_col::<FMA>(col.add(r0), len, tau, v);
                }
            }
            // common suffix, four columns interleaved
            let (p0, p1, p2, p3) = (h.col(c), h.col(c + 1), h.col(c + 2), h.col(c + 3));
            for &(r0, len, tau, v) in &refl[f0..nr] {
                refl_col::<FMA>(p0.add(r0), len, tau, v);
                refl_col::<FMA>(p1.add(r0), len, tau, v);
                refl_col::<FMA>(p2.add(r0), len, tau, v);
                refl_col::<FMA>(p3.add(r0), len, tau, v);
            }
            c += 4;
        }
        while c < c1 {
            let f = first_for(c);
            let col = h.col(c);
            for &(r0, len, tau, v) in &refl[f..nr] {
                refl_col::<FMA>(col.add(r0), len, tau, v);
            }
            c += 1;
        }
    }
}

/// One multishift QR sweep on the active block [ktop, kbot] with the given shifts (even
/// count, conjugate pairs adjacent): nb = ns/2 bulges chased in a chain, two rows apart,
/// in windows of `nstep` chase steps; each window's transformation U is accumulated and
/// applied outside the window by GEMM.
pub fn sweep(
    h: &mut MatMut<'_, f64>,
    z: &mut MatMut<'_, f64>,
    ktop: usize,
    kbot: usize,
    sr: &[f64],
    si: &[f64],
    par: Par,
) {
    let nb = sr.len() / 2;
    if nb == 0 {
        return;
    }
    // chain of nb bulges two rows apart (bulge m sits at k = krcol + 2m), moved nstep
    // columns per window; the window spans the chain plus nstep (≈ 4·nb)
    let nstep = ((2.0 * nb as f64 * nstep_factor()) as usize).max(8) as isize;
    let ktop_i = ktop as isize;
    let kbot_i = kbot as isize;
    let kr_first = ktop_i - 1 - 2 * (nb as isize - 1);
    let kr_last = kbot_i - 2;
    let mut kr0 = kr_first;
    let wmax = (nstep as usize + 2 * nb + 4).min(kbot - ktop + 2);
    let mut ubufs = [Mat::<f64>::zeros(wmax, wmax), Mat::<f64>::zeros(wmax, wmax)];
    // pipelining (two threads): the far updates of chunk i (Z, the rows above the window and
    // the columns beyond it) run (partly) on a second thread while the first chases the
    // bulges of chunk i+1 (disjoint memory); on with ≥ 2 threads when those updates are
    // large (Z has rows, or the active block is wide: eigenvalues only). The split into
    // panels is fixed, not timed, so results are deterministic.
    let two = par.degree() > 1 && (z.nrows() >= 256 || kbot - ktop >= 256);
    type Blocks = Vec<(usize, usize, usize, usize)>;
    let mut pending: Option<(usize, usize, Blocks)> = None; // (w0, w, blocks) in ubufs[1 - cur]
    // previous step's reflector of each bulge: its right update of the row below the bulge
    // (row k+3) is delayed to the next step, when that row's first two entries are still zero
    let mut prev: Vec<(f64, [f64; 2])> = vec![(0.0, [0.0; 2]); nb];
    let mut chunk = 0usize;
    while kr0 <= kr_last {
        let kr1 = (kr0 + nstep).min(kr_last + 1);
        let w0 = kr0.max(ktop_i) as usize;
        let kmax = (kr1 - 1 + 2 * (nb as isize - 1)).min(kbot_i - 2);
        let w1 = ((kmax + 4).min(kbot_i + 1)) as usize;
        let w = w1 - w0;
        let cur = chunk % 2;
        let (ucur, uprev) = {
            let (x, y) = ubufs.split_at_mut(1);
            if cur == 0 {
                (&mut x[0], &y[0])
            } else {
                (&mut y[0], &x[0])
            }
        };
        let mut u = ucur.as_mut().submatrix_mut(0, 0, w, w);
        u.fill(0.0);
        u.rb_mut().diagonal_mut().fill(1.0);
        let ur = Raw::new(u.rb_mut());
        // nonzero row range [lo, hi) of each column of U
        let mut ulo: Vec<usize> = (0..w).collect();
        let mut uhi: Vec<usize> = (1..=w).collect();
        let hr = Raw::new(h.rb_mut());
        let zraw = Raw::new(z.rb_mut());
        let prev = &mut prev;
        let mut local = |ulo: &mut Vec<usize>, uhi: &mut Vec<usize>| {
            // per chase step, bulges bottom first: delayed row, reflector, right update (rows
            // up to k+3), left update of column k+1; the left updates of columns ≥ k+2 are
            // deferred and applied column by column, bottom bulge first (row sets overlap)
            let mut refl: Vec<(usize, usize, f64, [f64; 2])> = Vec::with_capacity(nb);
            for krcol in kr0..kr1 {
                refl.clear();
                for m in (0..nb).rev() {
                    let k = krcol + 2 * m as isize;
                    if k < ktop_i - 1 || k > kbot_i - 2 {
                        continue;
                    }
                    let (tau, v, len);
                    if k == ktop_i - 1 {
                        let c = shift_col3(
                            hr,
                            ktop,
                            sr[2 * m],
                            si[2 * m],
                            sr[2 * m + 1],
                            si[2 * m + 1],
                        );
                        let (_, t, vv) = larfg(c[0], [c[1], c[2]]);
                        tau = t;
                        v = vv;
                        len = 3;
                    } else {
                        let ku = k as usize;
                        if k == kbot_i - 2 {
                            let (beta, t, vv) = larfg(hr.get(ku + 1, ku), [hr.get(ku + 2, ku)]);
                            hr.set(ku + 1, ku, beta);
                            hr.set(ku + 2, ku, 0.0);
                            tau = t;
                            v = [vv[0], 0.0];
                            len = 2;
                        } else {
                            // delayed right update of row k+3 by the previous reflector (which
                            // acted on k..k+2); that row is (0, 0, h) in those columns
                            let (pt, pv) = prev[m];
                            if pt != 0.0 {
                                let hh = hr.get(ku + 3, ku + 2);
                                let s = pt * pv[1] * hh;
                                hr.set(ku + 3, ku, -s);
                                hr.set(ku + 3, ku + 1, -s * pv[0]);
                                hr.set(ku + 3, ku + 2, hh - s * pv[1]);
                            }
                            let (beta, t, vv) =
                                larfg(hr.get(ku + 1, ku), [hr.get(ku + 2, ku), hr.get(ku + 3, ku)]);
                            hr.set(ku + 1, ku, beta);
                            hr.set(ku + 2, ku, 0.0);
                            hr.set(ku + 3, ku, 0.0);
                            tau = t;
                            v = vv;
                            len = 3;
                        }
                    }
                    prev[m] = (tau, v);
                    if tau == 0.0 {
                        continue;
                    }
                    let r0 = (k + 1) as usize;
                    // right: columns r0..r0+len, rows w0..=min(k+3, kbot)
                    let rmax = (r0 + 2).min(kbot);
                    refl_right(hr, r0, len, w0, rmax + 1, tau, v);
                    // left, column r0 (= k+1) now
                    refl_left(hr, r0, len, r0, r0 + 1, tau, v);
                    // U ← U P on local columns (only rows that can be nonzero)
                    let c = r0 - w0;
                    let lo = (c..c + len).map(|j| ulo[j]).min().unwrap();
                    let hi = (c..c + len).map(|j| uhi[j]).max().unwrap();
                    for j in c..c + len {
                        ulo[j] = lo;
                        uhi[j] = hi;
                    }
                    refl_right(ur, c, len, lo, hi, tau, v);
                    refl.push((r0, len, tau, v));
                }
                if refl.is_empty() {
                    continue;
                }
                // deferred left updates: refl is in bottom-first order (decreasing r0);
                // column c gets, bottom first, every reflector with r0 + 1 <= c, i.e. a suffix
                let cstart = refl[refl.len() - 1].0 + 1;
                left_deferred(hr, &refl, cstart, w1);
            }
        };
        let n = h.ncols();
        let zr = z.nrows();
        let (rstart, cend) = far_range(z, n, (ktop, kbot));
        match pending.take() {
            Some((pw0, pw, pblocks)) => {
                // the previous window's U: first its left update of the columns this window
                // adds (needed by the chase), then, overlapped with the chase, the rest: its
                // left update of the columns beyond this window, its right update of the
                // rows above it and of Z — all disjoint from this window's block of H
                let up = uprev.as_ref().submatrix(0, 0, pw, pw);
                let pw1 = pw0 + pw;
                if w1 > pw1 {
                    debug_assert!(cend >= w1);
                    gemm_left_t_blocks(
                        up,
                        &pblocks,
                        h.rb_mut().submatrix_mut(pw0, pw1, pw, w1 - pw1),
                        Par::Seq,
                    );
                }
                let (left, right) = h.rb_mut().split_at_col_mut(w1);
                let vert = left.submatrix_mut(rstart, pw0, pw0 - rstart, pw);
                let far = right.submatrix_mut(pw0, 0, pw, cend - w1);
                let zs = z.rb_mut().submatrix_mut(0, pw0, zr, pw);
                if two {
                    // dynamic split: the GEMM work in fixed panels (Z rows, rows above, far
                    // columns) taken from a shared counter by thread b at once and by thread a
                    // after its chase; a panel's result does not depend on which thread
                    // computes it, so the result is deterministic
                    let _ = (vert, far, zs);
                    let pbsz = panel();
                    let nz_t = zr.div_ceil(pbsz);
                    let nv_t = (pw0 - rstart).div_ceil(pbsz);
                    let nf_t = (cend - w1).div_ceil(pbsz);
                    let ntask = nz_t + nv_t + nf_t;
                    let next = std::sync::atomic::AtomicUsize::new(0);
                    let pb = &pblocks;
                    let (hp, hld, zp, zld) = (hr.ptr as usize, hr.ld, zraw.ptr as usize, zraw.ld);
                    let run = move |t: usize| {
                        // SAFETY: the panels are disjoint from each other and from the block
                        // of H the chase works on (rows/columns ≥ w0 and < w1)
                        unsafe {
                            let (hp, zp) = (hp as *mut f64, zp as *mut f64);
                            if t < nz_t {
                                let r = t * pbsz;
                                let rb = pbsz.min(zr - r);
                                let x = MatMut::from_raw_parts_mut(
                                    zp.add(r + pw0 * zld),
                                    rb,
                                    pw,
                                    1,
                                    zld as isize,
                                );
                                gemm_right_blocks(up, pb, x, Par::Seq);
                            } else if t < nz_t + nv_t {
                                let r = rstart + (t - nz_t) * pbsz;
                                let rb = pbsz.min(pw0 - r);
                                let x = MatMut::from_raw_parts_mut(
                                    hp.add(r + pw0 * hld),
                                    rb,
                                    pw,
                                    1,
                                    hld as isize,
                                );
                                gemm_right_blocks(up, pb, x, Par::Seq);
                            } else {
                                let c = (t - nz_t - nv_t) * pbsz;
                                let cb = pbsz.min(cend - w1 - c);
                                let x = MatMut::from_raw_parts_mut(
                                    hp.add(pw0 + (w1 + c) * hld),
                                    pw,
                                    cb,
                                    1,
                                    hld as isize,
                                );
                                gemm_left_t_blocks(up, pb, x, Par::Seq);
                            }
                        }
                    };
                    let worker = || {
                        loop {
                            let t = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if t >= ntask {
                                break;
                            }
                            run(t);
                        }
                    };
                    rayon::join(
                        || {
                            local(&mut ulo, &mut uhi);
                            worker();
                        },
                        worker,
                    );
                } else {
                    gemm_right_blocks(up, &pblocks, zs, par);
                    gemm_right_blocks(up, &pblocks, vert, par);
                    gemm_left_t_blocks(up, &pblocks, far, par);
                    local(&mut ulo, &mut uhi);
                }
            }
            None => {
                local(&mut ulo, &mut uhi);
            }
        }
        let blocks = u_blocks(&ulo, &uhi, ublk());
        if !two {
            // one thread: apply this window's U at once
            apply_window_blocks(h, z, u.rb(), &blocks, w0, (ktop, kbot), par);
            kr0 = kr1;
            chunk += 1;
            continue;
        }
        pending = Some((w0, w, blocks));
        kr0 = kr1;
        chunk += 1;
    }
    if let Some((pw0, pw, pblocks)) = pending.take() {
        let cur = chunk % 2;
        let up = ubufs[1 - cur].as_ref().submatrix(0, 0, pw, pw);
        apply_window_blocks(h, z, up, &pblocks, pw0, (ktop, kbot), par);
    }
    let _ = block_size_at;
}

/// The error value of an iteration stopped by cancellation (`crate::guard`).
pub const INTERRUPTED: usize = usize::MAX;
