//! Blocked Householder reduction to upper Hessenberg form, H = Qᵀ A Q, in the structure of
//! LAPACK's xGEHRD/xLAHR2: for a panel of nb columns the reflectors are generated one by one,
//! each needing one product of the not yet updated trailing matrix with the new reflector
//! (Level 2, memory bound: split over the row halves on two threads), giving
//! Y = A V T; the rest of the matrix is then updated by GEMM:
//! A ← (I − V T Vᵀ)ᵀ (A − Y Vᵀ). Q is formed from the block reflectors in reverse order.

use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Panel width (number of reflectors per block).
fn block_size(n: usize) -> usize {
    let b = 32;
    b.clamp(1, n.max(1))
}

/// Rows of the Level-2 products below which they stay on one thread.
const PAR_ROWS: usize = 256;

/// A second thread for the Level-2 products of the panels: it spins while a panel is being
/// factored (the products come every few microseconds, too often for a pool's sleep/wake
/// cycle) and parks during the GEMM updates, so at most two threads are busy at a time.
/// Protocol: the owner writes `job` only while no thread works on it (done == seq), then
/// publishes it by a Release store of seq + 1. Whoever claims the job first (a
/// compare-exchange of `claimed` from seq to seq + 1) computes it: the helper, which then
/// reads `job` and signals completion by a Release store to `done` that the owner waits for
/// (Acquire) before touching the job's memory again; or the owner itself, once its own half
/// is done and the helper has not started — so a helper that the operating system has
/// descheduled (a loaded machine) costs nothing but its half done serially, instead of a
/// wait of a scheduler quantum per product. Each row of y is computed by the same kernel
/// whichever thread computes it, so results do not depend on the split or its timing.
pub struct TeamRef<'s> {
    seq: &'s AtomicUsize,
    claimed: &'s AtomicUsize,
    done: &'s AtomicUsize,
    job: &'s std::cell::UnsafeCell<Job>,
    helper: std::thread::Thread,
}

#[derive(Clone, Copy)]
struct Job {
    y: *mut f64,
    a: *const f64,
    lda: usize,
    m: usize,
    x: *const f64,
    k: usize,
}

fn spin_limit() -> usize {
    4000
}

fn helper_loop(
    seq: &AtomicUsize,
    claimed: &AtomicUsize,
    done: &AtomicUsize,
    quit: &AtomicBool,
    job: &std::cell::UnsafeCell<Job>,
) {
    let mut last = 0usize;
    loop {
        let mut spins = 0usize;
        let cur = loop {
            let s = seq.load(Ordering::Acquire);
            if s != last {
                break s;
            }
            if quit.load(Ordering::Acquire) {
                return;
            }
            spins += 1;
            if spins < spin_limit() {
                std::hint::spin_loop();
            } else {
                std::thread::park();
            }
        };
        last = cur;
        if claimed
            .compare_exchange(cur - 1, cur, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            continue; // the owner took this job itself
        }
        // SAFETY: see `TeamRef`: the job is ours until we store `done`
        let j = unsafe { *job.get() };
        unsafe {
            let y = std::slice::from_raw_parts_mut(j.y, j.m);
            let x = std::slice::from_raw_parts(j.x, j.k);
            gemv_raw(y, j.a, j.lda, j.m, x);
        }
        done.store(cur, Ordering::Release);
    }
}

/// y ← A x (column vector), the rows split over two threads when worthwhile.
pub fn gemv(y: MatMut<'_, f64>, a: MatRef<'_, f64>, x: MatRef<'_, f64>, par: Par) {
    gemv_team(y, a, x, par, None)
}

fn gemv_team(
    mut y: MatMut<'_, f64>,
    a: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    par: Par,
    team: Option<&TeamRef<'_>>,
) {
    let m = a.nrows();
    if let Some(t) = team
        && m >= PAR_ROWS
        && a.row_stride() == 1
        && y.row_stride() == 1
        && a.ncols() > 0
    {
        let k = a.ncols();
        let xs: Vec<f64> = (0..k).map(|j| x[(j, 0)]).collect();
        let half = (m / 2).next_multiple_of(8).min(m);
        let lda = a.col_stride() as usize;
        let yp = y.rb_mut().as_ptr_mut();
        let ap = a.as_ptr();
        // SAFETY: the helper is idle (it published done == seq); it reads the job after
        // the Release store of seq, and we wait for it before returning
        unsafe {
            *t.job.get() = Job {
                y: yp.add(half),
                a: ap.add(half),
                lda,
                m: m - half,
                x: xs.as_ptr(),
                k,
            };
        }
        let s = t.seq.load(Ordering::Relaxed) + 1;
        t.seq.store(s, Ordering::Release);
        t.helper.unpark();
        unsafe {
            let y0 = std::slice::from_raw_parts_mut(yp, half);
            gemv_raw(y0, ap, lda, half, &xs);
        }
        if t.claimed
            .compare_exchange(s - 1, s, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            // the helper has not started: do its half here (same kernel, same rows)
            unsafe {
                let y1 = std::slice::from_raw_parts_mut(yp.add(half), m - half);
                gemv_raw(y1, ap.add(half), lda, m - half, &xs);
            }
            t.done.store(s, Ordering::Release);
            return;
        }
        let mut spins = 0usize;
        while t.done.load(Ordering::Acquire) != s {
            spins += 1;
            if spins < 256 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        return;
    }
    if team.is_none() && par.degree() > 1 && m >= PAR_ROWS {
        let half = (m / 2).next_multiple_of(8).min(m);
        let (y0, y1) = y.split_at_row_mut(half);
        let (a0, a1) = a.split_at_row(half);
        rayon::join(|| gemv_seq(y0, a0, x), || gemv_seq(y1, a1, x));
    } else {
        gemv_seq(y, a, x);
    }
}

/// y ← A x on one thread: streams A once, column by column (four at a time), y stays in L1.
fn gemv_seq(mut y: MatMut<'_, f64>, a: MatRef<'_, f64>, x: MatRef<'_, f64>) {
    let (m, k) = a.shape();
    if m == 0 {
        return;
    }
    if a.row_stride() != 1 || y.row_stride() != 1 || k == 0 {
        matmul(y, Accum::Replace, a, x, 1.0, Par::Seq);
        return;
    }
    let xs: Vec<f64> = (0..k).map(|j| x[(j, 0)]).collect();
    let lda = a.col_stride() as usize;
    // SAFETY: a is column major with m contiguous rows per column and k columns at stride
    // lda; y is m contiguous entries not aliasing a
    unsafe {
        let ys = std::slice::from_raw_parts_mut(y.rb_mut().as_ptr_mut(), m);
        gemv_raw(ys, a.as_ptr(), lda, m, &xs);
    }
}

/// y ← A x for column-major A (m rows, x.len() columns at stride lda).
unsafe fn gemv_raw(y: &mut [f64], a: *const f64, lda: usize, m: usize, x: &[f64]) {
    unsafe {
        #[cfg(target_arch = "x86_64")]
        {
            if super::small::fma_available() {
                return gemv_fma(y, a, lda, m, x);
            }
        }
        gemv_kernel::<false>(y, a, lda, m, x);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemv_fma(y: &mut [f64], a: *const f64, lda: usize, m: usize, x: &[f64]) {
    unsafe { gemv_kernel::<true>(y, a, lda, m, x) }
}

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[inline(always)]
unsafe fn gemv_kernel<const FMA: bool>(
    y: &mut [f64],
    a: *const f64,
    lda: usize,
    m: usize,
    x: &[f64],
) {
    let col = |j: usize| unsafe { std::slice::from_raw_parts(a.add(j * lda), m) };
    y.fill(0.0);
    let k = x.len();
    let mut j = 0;
    while j + 4 <= k {
        let (c0, c1, c2, c3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
        let (x0, x1, x2, x3) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        for ((((yi, &p0), &p1), &p2), &p3) in y.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *yi = madd::<FMA>(
                p3,
                x3,
                madd::<FMA>(p2, x2, madd::<FMA>(p1, x1, madd::<FMA>(p0, x0, *yi))),
            );
        }
        j += 4;
    }
    while j < k {
        let c0 = col(j);
        let x0 = x[j];
        for (yi, &p0) in y.iter_mut().zip(c0) {
            *yi = madd::<FMA>(p0, x0, *yi);
        }
        j += 1;
    }
}

/// One panel's block reflector: V (m × nb, unit lower trapezoidal, explicit zeros/ones),
/// acting on rows/columns j0+1.., and T (nb × nb upper triangular): Q_p = I − V T Vᵀ.
pub struct Panel {
    pub j0: usize,
    pub v: Mat<f64>,
    pub t: Mat<f64>,
}

/// Reduce `a` (n×n) in place to upper Hessenberg form (entries below the subdiagonal set
/// to zero); returns the block reflectors (Q = Q_0 Q_1 ⋯).
pub fn reduce(a: MatMut<'_, f64>, par: Par) -> Vec<Panel> {
    let n = a.nrows();
    if par.degree() > 1 && n >= 2 * PAR_ROWS {
        let seq = AtomicUsize::new(0);
        let claimed = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        let quit = AtomicBool::new(false);
        let job = std::cell::UnsafeCell::new(Job {
            y: std::ptr::null_mut(),
            a: std::ptr::null(),
            lda: 0,
            m: 0,
            x: std::ptr::null(),
            k: 0,
        });
        struct Shared<'s>(
            &'s AtomicUsize,
            &'s AtomicUsize,
            &'s AtomicUsize,
            &'s AtomicBool,
            &'s std::cell::UnsafeCell<Job>,
        );
        // SAFETY: see `TeamRef`
        unsafe impl Send for Shared<'_> {}
        let sh = Shared(&seq, &claimed, &done, &quit, &job);
        return std::thread::scope(|s| {
            let h = s.spawn(move || {
                let sh = sh;
                helper_loop(sh.0, sh.1, sh.2, sh.3, sh.4)
            });
            let _stop = StopOnDrop(&quit, h.thread().clone());
            let out = reduce_impl(
                a,
                par,
                Some(TeamRef {
                    seq: &seq,
                    claimed: &claimed,
                    done: &done,
                    job: &job,
                    helper: h.thread().clone(),
                }),
            );
            quit.store(true, Ordering::Release);
            h.thread().unpark();
            out
        });
    }
    reduce_impl(a, par, None)
}

fn reduce_impl(mut a: MatMut<'_, f64>, par: Par, team: Option<TeamRef<'_>>) -> Vec<Panel> {
    let n = a.nrows();
    let mut panels = Vec::new();
    if n <= 2 {
        return panels;
    }
    let nbmax = block_size(n);
    let mut j0 = 0;
    // reflectors for columns 0..n-2 (the last one has length 1, τ = 0)
    while j0 + 2 < n {
        let nb = nbmax.min(n - 2 - j0);
        let m = n - j0 - 1;
        let mut v = Mat::<f64>::zeros(m, nb);
        let mut t = Mat::<f64>::zeros(nb, nb);
        let mut y = Mat::<f64>::zeros(n, nb);
        let mut w = vec![0.0f64; nb];
        let mut tcol = Mat::<f64>::zeros(nb, 1);
        for i in 0..nb {
            let c = j0 + i;
            if i > 0 {
                // column c, rows j0+1..: right update b -= Y Vᵀ(row c), then the left update by
                // the first i reflectors: b -= V Tᵀ Vᵀ b
                let vrow: Vec<f64> = (0..i).map(|k| v[(i - 1, k)]).collect();
                {
                    let mut b = a.rb_mut().col_mut(c).subrows_mut(j0 + 1, m);
                    for (k, &vk) in vrow.iter().enumerate() {
                        if vk != 0.0 {
                            let yk = y.col(k).subrows(j0 + 1, m);
                            b.rb_mut()
                                .iter_mut()
                                .zip(yk.iter())
                                .for_each(|(x, &yy)| *x -= yy * vk);
                        }
                    }
                }
                let b = a.rb().col(c).subrows(j0 + 1, m);
                for k in 0..i {
                    // rows below k−1 only (V's column k is zero above local row k)
                    let vk = v.col(k).subrows(k, m - k);
                    let bk = b.subrows(k, m - k);
                    w[k] = vk.iter().zip(bk.iter()).map(|(p, q)| p * q).sum();
                }
                // w ← Tᵀ w (T upper triangular: (Tᵀw)_k = Σ_{l ≤ k} T[l,k] w_l), in place from the end
                for k in (0..i).rev() {
                    let mut s = 0.0;
                    for l in 0..=k {
                        s += t[(l, k)] * w[l];
                    }
                    w[k] = s;
                }
                let mut b = a.rb_mut().col_mut(c).subrows_mut(j0 + 1, m);
                for k in 0..i {
                    let wk = w[k];
                    if wk != 0.0 {
                        let vk = v.col(k).subrows(k, m - k);
                        b.rb_mut()
                            .subrows_mut(k, m - k)
                            .iter_mut()
                            .zip(vk.iter())
                            .for_each(|(x, &p)| *x -= p * wk);
                    }
                }
            }
            // reflector from a[c+1.., c] (local rows i..m)
            let len = n - c - 1;
            let mut x: Vec<f64> = a.rb().col(c).subrows(c + 1, len).iter().copied().collect();
            let tau = super::small::larfg_slice(&mut x);
            a[(c + 1, c)] = x[0];
            v[(i, i)] = 1.0;
            for r in 1..len {
                a[(c + 1 + r, c)] = x[r];
                v[(i + r, i)] = x[r];
            }
            // Y[j0+1.., i] = A[j0+1.., c+1..] v   (Level 2)
            {
                let (_, yrest) = y.as_mut().split_at_col_mut(i);
                let yi = yrest.subcols_mut(0, 1).subrows_mut(j0 + 1, m);
                gemv_team(
                    yi,
                    a.rb().submatrix(j0 + 1, c + 1, m, len),
                    v.as_ref().submatrix(i, i, len, 1),
                    par,
                    team.as_ref(),
                );
            }
            // T[0..i, i] = V[i.., 0..i]ᵀ v
            if i > 0 {
                matmul(
                    tcol.as_mut().subrows_mut(0, i),
                    Accum::Replace,
                    v.as_ref().submatrix(i, 0, len, i).transpose(),
                    v.as_ref().submatrix(i, i, len, 1),
                    1.0,
                    Par::Seq,
                );
                // Y[:, i] -= Y[:, 0..i] T[0..i, i]
                let (yl, yr) = y.as_mut().split_at_col_mut(i);
                matmul(
                    yr.subcols_mut(0, 1).subrows_mut(j0 + 1, m),
                    Accum::Add,
                    yl.rb().subrows(j0 + 1, m),
                    tcol.as_ref().subrows(0, i),
                    -1.0,
                    Par::Seq,
                );
            }
            y.col_mut(i)
                .subrows_mut(j0 + 1, m)
                .iter_mut()
                .for_each(|x| *x *= tau);
            // T[0..i, i] = −τ T[0..i, 0..i] T[0..i, i]
            for k in 0..i {
                let mut s = 0.0;
                for l in k..i {
                    s += t[(k, l)] * tcol[(l, 0)];
                }
                t[(k, i)] = -tau * s;
            }
            t[(i, i)] = tau;
        }
        // Y[0..=j0, :] = A[0..=j0, j0+1..] V T
        if j0 + 1 > 0 {
            let mut tmp = Mat::<f64>::zeros(j0 + 1, nb);
            matmul(
                tmp.as_mut(),
                Accum::Replace,
                a.rb().submatrix(0, j0 + 1, j0 + 1, m),
                v.as_ref(),
                1.0,
                par,
            );
            matmul(
                y.as_mut().subrows_mut(0, j0 + 1),
                Accum::Replace,
                tmp.as_ref(),
                t.as_ref(),
                1.0,
                par,
            );
        }
        let jt = j0 + nb; // first trailing column
        // right update of the panel columns j0+1..jt, rows 0..=j0
        if nb > 1 {
            matmul(
                a.rb_mut().submatrix_mut(0, j0 + 1, j0 + 1, nb - 1),
                Accum::Add,
                y.as_ref().subrows(0, j0 + 1),
                v.as_ref().subrows(0, nb - 1).transpose(),
                -1.0,
                par,
            );
        }
        // trailing columns: right update, all rows, A[:, jt..] -= Y V[nb-1.., :]ᵀ, then the
        // left update of rows j0+1..: B -= V Tᵀ (Vᵀ B); per column half on two threads
        trailing_update(
            a.rb_mut().submatrix_mut(0, jt, n, n - jt),
            y.as_ref(),
            v.as_ref().subrows(nb - 1, m - nb + 1),
            v.as_ref(),
            t.as_ref(),
            j0 + 1,
            par,
        );
        panels.push(Panel { j0, v, t });
        j0 += nb;
    }
    for j in 0..n {
        for i in j + 2..n {
            a[(i, j)] = 0.0;
        }
    }
    panels
}

/// Q = Q_0 Q_1 ⋯ (n×n) from the block reflectors, accumulated in reverse order; block p
/// only touches Q[j0+1.., j0+1..].
///
/// The panels are applied [`Q_GROUP`] at a time as one block reflector of their combined
/// width (LAPACK's xLARFT merge: Q_a Q_b = I − [V_a V_b] [T_a, −T_a V_aᵀ V_b T_b; 0, T_b]
/// [V_a V_b]ᵀ): the products then have that many more columns, and each pass over Q
/// does that much more work per byte it moves.
pub fn form_q(n: usize, panels: &[Panel], par: Par) -> Mat<f64> {
    let mut q = Mat::<f64>::identity(n, n);
    for group in panels.chunks(Q_GROUP).rev() {
        let (j0, v, t) = merge_panels(n, group, par);
        let m = n - j0 - 1;
        let qs = q.as_mut().submatrix_mut(j0 + 1, j0 + 1, m, m);
        block_reflector_left(v.as_ref(), t.as_ref(), qs, par);
    }
    q
}

/// Panels per block reflector in [`form_q`].
const Q_GROUP: usize = 4;

/// One block reflector (j0, V, T) for consecutive panels, Q = Q_first ⋯ Q_last: V stacks
/// the panels' V (each moved down by its own j0, zeros above), T is upper triangular.
fn merge_panels(n: usize, group: &[Panel], par: Par) -> (usize, Mat<f64>, Mat<f64>) {
    let j0 = group[0].j0;
    let m = n - j0 - 1;
    let k: usize = group.iter().map(|p| p.v.ncols()).sum();
    let mut v = Mat::<f64>::zeros(m, k);
    let mut t = Mat::<f64>::zeros(k, k);
    let mut c = 0;
    for p in group {
        let (off, nb) = (p.j0 - j0, p.v.ncols());
        v.as_mut()
            .submatrix_mut(off, c, p.v.nrows(), nb)
            .copy_from(p.v.as_ref());
        t.as_mut()
            .submatrix_mut(c, c, nb, nb)
            .copy_from(p.t.as_ref());
        if c > 0 {
            // T[0..c, c..c+nb] = −T_a (V_aᵀ V_b) T_b over the rows where V_b is non-zero
            let va = v.as_ref().submatrix(off, 0, m - off, c);
            let vb = v.as_ref().submatrix(off, c, m - off, nb);
            let mut g = Mat::<f64>::zeros(c, nb);
            matmul(g.as_mut(), Accum::Replace, va.transpose(), vb, 1.0, par);
            let mut h = Mat::<f64>::zeros(c, nb);
            matmul(
                h.as_mut(),
                Accum::Replace,
                g.as_ref(),
                p.t.as_ref(),
                1.0,
                par,
            );
            let (ta, mut tb) = t.as_mut().split_at_col_mut(c);
            matmul(
                tb.rb_mut().submatrix_mut(0, 0, c, nb),
                Accum::Replace,
                ta.rb().submatrix(0, 0, c, c),
                h.as_ref(),
                -1.0,
                par,
            );
        }
        c += nb;
    }
    (j0, v, t)
}

/// B ← (I − V T Vᵀ) B, the column halves of B on two threads (each half by three
/// sequential GEMMs: one join instead of one per product).
fn block_reflector_left(v: MatRef<'_, f64>, t: MatRef<'_, f64>, b: MatMut<'_, f64>, par: Par) {
    let nc = b.ncols();
    if par.degree() > 1 && nc >= 2 * PAR_ROWS {
        let (b0, b1) = b.split_at_col_mut(nc / 2);
        rayon::join(
            || block_reflector_left(v, t, b0, Par::Seq),
            || block_reflector_left(v, t, b1, Par::Seq),
        );
        return;
    }
    let nb = v.ncols();
    let mut b = b;
    let mut wm = Mat::<f64>::zeros(nb, nc);
    matmul(wm.as_mut(), Accum::Replace, v.transpose(), b.rb(), 1.0, par);
    let mut wt = Mat::<f64>::zeros(nb, nc);
    matmul(wt.as_mut(), Accum::Replace, t, wm.as_ref(), 1.0, par);
    matmul(b.rb_mut(), Accum::Add, v, wt.as_ref(), -1.0, par);
}

/// The trailing update of one panel on the columns of `b` (all n rows): b −= Y Vcᵀ (Vc: the
/// rows of V belonging to these columns), then b[r0.., :] ← (I − V T Vᵀ)ᵀ b[r0.., :].
fn trailing_update(
    b: MatMut<'_, f64>,
    y: MatRef<'_, f64>,
    vc: MatRef<'_, f64>,
    v: MatRef<'_, f64>,
    t: MatRef<'_, f64>,
    r0: usize,
    par: Par,
) {
    let nc = b.ncols();
    if par.degree() > 1 && nc >= 2 * PAR_ROWS {
        let h = nc / 2;
        let (b0, b1) = b.split_at_col_mut(h);
        let (v0, v1) = vc.split_at_row(h);
        rayon::join(
            || trailing_update(b0, y, v0, v, t, r0, Par::Seq),
            || trailing_update(b1, y, v1, v, t, r0, Par::Seq),
        );
        return;
    }
    let mut b = b;
    matmul(b.rb_mut(), Accum::Add, y, vc.transpose(), -1.0, par);
    let m = v.nrows();
    let nb = v.ncols();
    let mut bl = b.subrows_mut(r0, m);
    let mut wm = Mat::<f64>::zeros(nb, nc);
    matmul(
        wm.as_mut(),
        Accum::Replace,
        v.transpose(),
        bl.rb(),
        1.0,
        par,
    );
    let mut wt = Mat::<f64>::zeros(nb, nc);
    matmul(
        wt.as_mut(),
        Accum::Replace,
        t.transpose(),
        wm.as_ref(),
        1.0,
        par,
    );
    matmul(bl.rb_mut(), Accum::Add, v, wt.as_ref(), -1.0, par);
}

/// Tells the Level-2 helper thread to stop when dropped — also on unwinding, so that the
/// scope joining it cannot wait forever.
struct StopOnDrop<'a>(&'a AtomicBool, std::thread::Thread);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
        self.1.unpark();
    }
}
