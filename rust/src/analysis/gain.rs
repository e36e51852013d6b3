//! The stability interval of a gain factor: the largest (κ_lo, κ_hi) ∋ 1 on which
//! A(κ) = A_open + κ B C is asymptotically stable, by the loop transfer
//! L(jω) = C (jωI − A_open)⁻¹ B (m × m).
//!
//! A(κ) has the eigenvalue jω iff det(I − κ L(jω)) = 0, i.e. iff 1/κ is a real eigenvalue
//! of L(jω) (ω = 0: a real eigenvalue of A(κ) through the origin). After one balancing and
//! real Schur form A_open = Z T Zᵀ, each frequency costs one quasi-triangular solve with the
//! complex shift jω, O(n² m), backward stable (the "Schur solve"); on the grid the modal form
//! (O(n m²) per frequency, [`Response`]) replaces it wherever it reproduces the Schur solve at
//! check frequencies. The eigenvalue curves
//! of L(jω), ω ≥ 0, are followed on a grid that resolves every open-loop pole p = σ + jμ
//! (points at μ + c·|σ|, c up to ±8, where the curves turn fastest) on a geometric
//! background grid, each interval halved until every curve moves by
//! at most a fifth of its modulus from one point to the next (so that the eigenvalues of
//! neighbouring points are matched to the right curves); where the imaginary part of a curve changes sign
//! the crossing frequency is found to rounding level (Illinois regula falsi on Im r(ω)) and
//! gives the candidate κ = 1/Re r. Stability is constant between consecutive candidates, so
//! walking outwards from κ = 1 the first candidate beyond which A(κ) is unstable (checked by
//! its eigenvalues) is the boundary; candidates that do not change stability (touches,
//! curves swapped between grid points) cost one check each. An unstable window narrower than
//! the grid's resolution of a curve can be missed.

use super::{par_map, stability_margin};
use crate::check;
use crate::error::{Error, Result};
use faer::{Mat, MatRef, Par, c64};

/// Points per decade of the background grid.
const PER_DECADE: f64 = 40.0;
/// Offsets c of the grid points μ + c·|σ| around each open-loop pole σ + jμ.
const POLE_OFFSETS: [f64; 15] = [
    -8.0, -4.0, -2.5, -1.5, -1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 1.5, 2.5, 4.0, 8.0,
];
/// Between consecutive frequencies every eigenvalue curve of L moves by at most this fraction
/// of its modulus (else the interval is halved), so that curves are matched correctly.
const STEP_MAX: f64 = 0.2;
/// Most halvings of one grid interval.
const DEPTH_MAX: usize = 16;
/// Most regula-falsi steps per crossing.
const REFINE_MAX: usize = 100;

/// The stability interval and how it was found.
#[derive(Debug, Clone)]
pub struct GainInterval {
    /// κ_lo (0: stable on all of [1/κ_max, 1]).
    pub lo: f64,
    /// κ_hi (∞: stable on all of [1, κ_max]).
    pub hi: f64,
    /// Frequencies at which L(jω) was evaluated (grid and subdivisions, without the
    /// refinement of the crossings).
    pub frequencies: usize,
    /// Candidate factors κ in [1/κ_max, κ_max], sorted.
    pub candidates: Vec<f64>,
    /// Stability checks (eigenvalue computations of A(κ)) made.
    pub checks: usize,
    /// The grid was evaluated modally (else by the Schur solve).
    pub modal: bool,
}

/// L(jω) = C̃ (jωI − T)⁻¹ B̃ from the real Schur form Â = Z T Zᵀ of the balanced A_open
/// (B̃ = Zᵀ B̂, C̃ = Ĉ Z): a quasi-triangular solve, backward stable, O(n² m) per frequency,
/// by segments of diagonal rows with T's columns read once per batch of frequencies.
struct Transfer {
    t: Mat<f64>,
    /// The diagonal blocks of T, `(start, size)`.
    blocks: Vec<(usize, usize)>,
    b: Mat<f64>,
    c: Mat<f64>,
}

impl Transfer {
    /// The eigenvalues of L(jω); None when jωI − T is singular (ω at an undamped pole).
    /// `work`: scratch.
    fn eig(&self, w: f64, work: &mut Vec<f64>) -> Option<Vec<c64>> {
        let l = self.matrix(w, work)?;
        let ev = small_eigenvalues(&l)?;
        ev.iter().all(|z| z.is_finite()).then_some(ev)
    }

    /// C̃ (jωI − T)⁻¹ B̃ itself (p × m); None when jωI − T is singular.
    fn matrix(&self, w: f64, work: &mut Vec<f64>) -> Option<Mat<c64>> {
        self.matrices(&[w], work).pop().flatten()
    }

    /// [`Transfer::matrix`] at each frequency of `ws`, [`BATCH`] frequencies per pass over T
    /// (its columns are read once for all of their m right-hand sides). `work`: scratch.
    fn matrices(&self, ws: &[f64], work: &mut Vec<f64>) -> Vec<Option<Mat<c64>>> {
        let mut out = Vec::with_capacity(ws.len());
        for chunk in ws.chunks(BATCH) {
            self.batch(chunk, work, &mut out);
        }
        out
    }

    fn batch(&self, ws: &[f64], work: &mut Vec<f64>, out: &mut Vec<Option<Mat<c64>>>) {
        let n = self.t.nrows();
        let m = self.b.ncols();
        let p = self.c.nrows();
        let nf = ws.len();
        let cols = m * nf;
        // y = (re, im) of the n × (m·nf) right-hand sides, column (f, s) at f·m + s, each
        // part column major: re at [0, n·cols), im at [n·cols, 2n·cols)
        work.clear();
        work.resize(2 * n * cols, 0.0);
        let (yre, yim) = work.split_at_mut(n * cols);
        for f in 0..nf {
            for s in 0..m {
                yre[(f * m + s) * n..(f * m + s + 1) * n].copy_from_slice(self.b.col_as_slice(s));
            }
        }
        let mut ok = vec![true; nf];
        let zero = c64::new(0.0, 0.0);
        // segments of consecutive diagonal blocks (at most SEGMENT rows, 2×2 blocks whole),
        // from the bottom: solved block by block inside, then the rows above the segment
        // updated at once, so that y is read once per segment instead of once per column
        let blocks = &self.blocks;
        let mut hi = blocks.len();
        while hi > 0 {
            let mut lo = hi - 1;
            let mut rows = blocks[lo].1;
            while lo > 0 && rows + blocks[lo - 1].1 <= SEGMENT {
                lo -= 1;
                rows += blocks[lo].1;
            }
            let r0 = blocks[lo].0;
            for &(k, size) in blocks[lo..hi].iter().rev() {
                for (f, &w) in ws.iter().enumerate() {
                    let jw = c64::new(0.0, w);
                    if size == 1 {
                        let d = jw - self.t[(k, k)];
                        if d == zero {
                            ok[f] = false;
                            continue;
                        }
                        let inv = d.inv();
                        for s in 0..m {
                            let i = (f * m + s) * n + k;
                            let v = c64::new(yre[i], yim[i]) * inv;
                            (yre[i], yim[i]) = (v.re, v.im);
                        }
                    } else {
                        // (jωI − T_bb) [y0; y1] = [r0; r1], Gaussian elimination, row pivoting
                        let mut a00 = jw - self.t[(k, k)];
                        let mut a01 = c64::new(-self.t[(k, k + 1)], 0.0);
                        let mut a10 = c64::new(-self.t[(k + 1, k)], 0.0);
                        let mut a11 = jw - self.t[(k + 1, k + 1)];
                        let swap = a10.norm_sqr() > a00.norm_sqr();
                        if swap {
                            std::mem::swap(&mut a00, &mut a10);
                            std::mem::swap(&mut a01, &mut a11);
                        }
                        let l = if a00 == zero { zero } else { a10 / a00 };
                        let u11 = a11 - l * a01;
                        if a00 == zero || u11 == zero {
                            ok[f] = false;
                            continue;
                        }
                        for s in 0..m {
                            let i = (f * m + s) * n + k;
                            let (mut r0, mut r1) =
                                (c64::new(yre[i], yim[i]), c64::new(yre[i + 1], yim[i + 1]));
                            if swap {
                                std::mem::swap(&mut r0, &mut r1);
                            }
                            let y1 = (r1 - l * r0) / u11;
                            let y0 = (r0 - a01 * y1) / a00;
                            (yre[i], yim[i]) = (y0.re, y0.im);
                            (yre[i + 1], yim[i + 1]) = (y1.re, y1.im);
                        }
                    }
                }
                // the segment's rows above the block: y[r0..k] += T[r0..k, b] y_b
                if k > r0 {
                    for off in 0..size {
                        let tc = &self.t.col_as_slice(k + off)[r0..k];
                        for c in 0..cols {
                            let base = c * n;
                            let (vr, vi) = (yre[base + k + off], yim[base + k + off]);
                            axpy(&mut yre[base + r0..base + k], tc, vr);
                            axpy(&mut yim[base + r0..base + k], tc, vi);
                        }
                    }
                }
            }
            // the rows above the segment: y[0..r0] += T[0..r0, seg] y_seg
            if r0 > 0 {
                let seg: Vec<&[f64]> = (r0..r0 + rows)
                    .map(|j| &self.t.col_as_slice(j)[..r0])
                    .collect();
                for c in 0..cols {
                    let base = c * n;
                    let (head_re, tail_re) = yre[base..base + n].split_at_mut(r0);
                    let (head_im, tail_im) = yim[base..base + n].split_at_mut(r0);
                    update_rows(head_re, head_im, &seg, &tail_re[..rows], &tail_im[..rows]);
                }
            }
            hi = lo;
        }
        for (f, &solved) in ok.iter().enumerate() {
            let finite = solved
                && (f * m * n..(f + 1) * m * n).all(|i| yre[i].is_finite() && yim[i].is_finite());
            out.push(finite.then(|| {
                Mat::<c64>::from_fn(p, m, |r, s| {
                    let base = (f * m + s) * n;
                    let cr = self.c.row(r);
                    let (mut re, mut im) = (0.0, 0.0);
                    for i in 0..n {
                        re += cr[i] * yre[base + i];
                        im += cr[i] * yim[base + i];
                    }
                    c64::new(re, im)
                })
            }));
        }
    }
}

/// Frequencies per pass over T in [`Transfer::matrices`].
const BATCH: usize = 8;
/// Rows of T's diagonal per segment of the Schur solve.
const SEGMENT: usize = 8;

/// y_re[i] += Σ_j seg[j][i] v_re[j] and the same for the imaginary parts, i over the rows:
/// four segment columns per pass, so that y is read and written once per four columns
/// (with AVX2 and FMA where the processor has them).
fn update_rows(y_re: &mut [f64], y_im: &mut [f64], seg: &[&[f64]], v_re: &[f64], v_im: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::schur::small::fma_available() {
            // SAFETY: the processor has AVX2 and FMA (checked at run time)
            unsafe { update_rows_fma(y_re, y_im, seg, v_re, v_im) };
            return;
        }
    }
    update_rows_kernel(y_re, y_im, seg, v_re, v_im);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn update_rows_fma(
    y_re: &mut [f64],
    y_im: &mut [f64],
    seg: &[&[f64]],
    v_re: &[f64],
    v_im: &[f64],
) {
    update_rows_kernel(y_re, y_im, seg, v_re, v_im)
}

#[inline(always)]
fn update_rows_kernel(
    y_re: &mut [f64],
    y_im: &mut [f64],
    seg: &[&[f64]],
    v_re: &[f64],
    v_im: &[f64],
) {
    let mut j = 0;
    while j + 4 <= seg.len() {
        let (c0, c1, c2, c3) = (seg[j], seg[j + 1], seg[j + 2], seg[j + 3]);
        let (r0, r1, r2, r3) = (v_re[j], v_re[j + 1], v_re[j + 2], v_re[j + 3]);
        let (m0, m1, m2, m3) = (v_im[j], v_im[j + 1], v_im[j + 2], v_im[j + 3]);
        let cols = c0.iter().zip(c1).zip(c2).zip(c3);
        for ((yr, yi), (((&a, &b), &c), &d)) in y_re.iter_mut().zip(y_im.iter_mut()).zip(cols) {
            *yr += a * r0 + b * r1 + c * r2 + d * r3;
            *yi += a * m0 + b * m1 + c * m2 + d * m3;
        }
        j += 4;
    }
    for (col, (&r, &m)) in seg[j..].iter().zip(v_re[j..].iter().zip(&v_im[j..])) {
        for ((yr, yi), &a) in y_re.iter_mut().zip(y_im.iter_mut()).zip(col.iter()) {
            *yr += a * r;
            *yi += a * m;
        }
    }
}

/// y ← y + a·x.
#[inline]
fn axpy(y: &mut [f64], x: &[f64], a: f64) {
    if a != 0.0 {
        for (yi, &xi) in y.iter_mut().zip(x) {
            *yi += a * xi;
        }
    }
}

/// L(jω) = Ĉ (jωI − Λ)⁻¹ B̂ from the eigen-decomposition of the balanced A_open: O(n m²)
/// per frequency against O(n² m) for the Schur solve. Built from the real Schur form,
/// its 2×2 blocks split by unitary rotations into a complex triangular U = Z_cᴴ A Z_c,
/// and U's eigenvectors X (unit upper triangular, by back substitution):
/// Ĉ = C Z_c X, B̂ = X⁻¹ Z_cᴴ B. Used for the grid only when it reproduces the
/// Schur solve at check frequencies ([`Modal::agrees`]); crossings are always refined
/// with the Schur solve.
struct Modal {
    lam: Vec<c64>,
    /// Ĉ (m × n)
    c: Mat<c64>,
    /// B̂ (n × m)
    b: Mat<c64>,
}

/// Relative difference between the modal and the Schur-solve L(jω) accepted at the check
/// frequencies.
const MODAL_TOL: f64 = 1e-9;

impl Modal {
    /// From the real Schur form `rs` of the balanced A (B̂ = `bb`, Ĉ = `cb`).
    fn new(rs: &crate::schur::RealSchur, bb: MatRef<'_, f64>, cb: MatRef<'_, f64>) -> Result<Self> {
        let n = rs.t.nrows();
        let m = bb.ncols();
        let p = cb.nrows();
        let zero = c64::new(0.0, 0.0);
        let mut u = Mat::<c64>::from_fn(n, n, |i, j| c64::new(rs.t[(i, j)], 0.0));
        let mut z = Mat::<c64>::from_fn(n, n, |i, j| c64::new(rs.z[(i, j)], 0.0));
        for &(k, size) in &rs.blocks {
            if size != 2 {
                continue;
            }
            let (a, bq, cq, d) = (u[(k, k)], u[(k, k + 1)], u[(k + 1, k)], u[(k + 1, k + 1)]);
            // eigenvector of the block for λ = (a + d)/2 + √((a − d)²/4 + bc)
            let half = (a + d) * 0.5;
            let disc = ((a - d) * 0.5 * ((a - d) * 0.5) + bq * cq).sqrt();
            let lam = half + disc;
            let v1 = [bq, lam - a];
            let v2 = [lam - d, cq];
            let nv = |v: &[c64; 2]| (v[0].norm_sqr() + v[1].norm_sqr()).sqrt();
            let v = if nv(&v1) >= nv(&v2) { v1 } else { v2 };
            let nn = nv(&v);
            if nn == 0.0 {
                continue;
            }
            let (v0, v1) = (v[0] / nn, v[1] / nn);
            // Q = [v, v⊥], v⊥ = (−conj v1, conj v0)
            let q = [[v0, -v1.conj()], [v1, v0.conj()]];
            // columns k, k+1 of U (rows 0..=k+1) and of Z: · Q
            for (mat, rows) in [(&mut u, k + 2), (&mut z, n)] {
                for i in 0..rows {
                    let (x0, x1) = (mat[(i, k)], mat[(i, k + 1)]);
                    mat[(i, k)] = x0 * q[0][0] + x1 * q[1][0];
                    mat[(i, k + 1)] = x0 * q[0][1] + x1 * q[1][1];
                }
            }
            // rows k, k+1 of U (columns k..n): Qᴴ ·
            for j in k..n {
                let (x0, x1) = (u[(k, j)], u[(k + 1, j)]);
                u[(k, j)] = q[0][0].conj() * x0 + q[1][0].conj() * x1;
                u[(k + 1, j)] = q[0][1].conj() * x0 + q[1][1].conj() * x1;
            }
            u[(k + 1, k)] = zero;
        }
        let lam: Vec<c64> = (0..n).map(|i| u[(i, i)]).collect();
        let unorm = (0..n)
            .flat_map(|j| (0..=j).map(move |i| (i, j)))
            .fold(0.0f64, |acc, (i, j)| acc.max(u[(i, j)].norm()));
        let smin = (f64::EPSILON * unorm).max(f64::MIN_POSITIVE);
        // X: unit upper triangular eigenvectors, column k solves (U − λ_k I) x = 0 with
        // x_k = 1, by columns of U (contiguous), the columns k on the core's threads
        let cols = par_map(n, |k| {
            let mut r: Vec<c64> = u.col_as_slice(k)[..k].iter().map(|&v| -v).collect();
            for j in (0..k).rev() {
                let mut den = lam[j] - lam[k];
                if den.norm() < smin {
                    den = c64::new(smin, 0.0);
                }
                let xj = r[j] / den;
                r[j] = xj;
                for (ri, &uij) in r[..j].iter_mut().zip(&u.col_as_slice(j)[..j]) {
                    *ri -= uij * xj;
                }
            }
            Ok(r)
        })?;
        let mut x = Mat::<c64>::zeros(n, n);
        for (k, col) in cols.into_iter().enumerate() {
            let xc = x.col_as_slice_mut(k);
            xc[..k].copy_from_slice(&col);
            xc[k] = c64::new(1.0, 0.0);
        }
        // Ĉ = (C Z_c) X
        let cz = Mat::<c64>::from_fn(p, n, |r, j| {
            (0..n).fold(zero, |acc, i| acc + z[(i, j)] * cb[(r, i)])
        });
        let c = Mat::<c64>::from_fn(p, n, |r, k| {
            (0..=k).fold(zero, |acc, i| acc + cz[(r, i)] * x[(i, k)])
        });
        // B̂ = X⁻¹ (Z_cᴴ B), back substitution by columns of X
        let mut b = Mat::<c64>::from_fn(n, m, |i, r| {
            (0..n).fold(zero, |acc, l| acc + z[(l, i)].conj() * bb[(l, r)])
        });
        for r in 0..m {
            let br = b.col_as_slice_mut(r);
            for j in (1..n).rev() {
                let bj = br[j];
                for (bi, &xij) in br[..j].iter_mut().zip(&x.col_as_slice(j)[..j]) {
                    *bi -= xij * bj;
                }
            }
        }
        Ok(Self { lam, c, b })
    }

    fn matrix(&self, w: f64) -> Option<Mat<c64>> {
        let m = self.b.ncols();
        let p = self.c.nrows();
        let jw = c64::new(0.0, w);
        let mut d = Vec::with_capacity(self.lam.len());
        for &l in &self.lam {
            let den = jw - l;
            if den == c64::new(0.0, 0.0) {
                return None;
            }
            d.push(den.inv());
        }
        let mut out = Mat::<c64>::zeros(p, m);
        for (k, &dk) in d.iter().enumerate() {
            for s in 0..m {
                let bs = self.b[(k, s)] * dk;
                for r in 0..p {
                    out[(r, s)] += self.c[(r, k)] * bs;
                }
            }
        }
        let finite = (0..m).all(|s| (0..p).all(|r| out[(r, s)].is_finite()));
        finite.then_some(out)
    }

    /// Whether the modal L(jω) equals the Schur solve's at each frequency in `ws` to
    /// [`MODAL_TOL`] · max(‖L‖_F, `scale`) (true where the latter does not exist). `scale`
    /// is the smallest eigenvalue modulus of L that can give a candidate (1/κ_max).
    fn agrees(&self, t: &Transfer, ws: &[f64], scale: f64) -> Vec<bool> {
        let mut work = Vec::new();
        ws.iter()
            .zip(t.matrices(ws, &mut work))
            .map(|(&w, exact)| match exact {
                None => true,
                Some(exact) => match self.matrix(w) {
                    None => false,
                    Some(fast) => {
                        let diff = (&fast - &exact).norm_l2();
                        diff <= MODAL_TOL * exact.norm_l2().max(scale)
                    }
                },
            })
            .collect()
    }
}

/// C (jωI − A)⁻¹ B (p × m) of a real A, balanced and reduced once, with the grid of
/// frequencies that resolves A's poles ([`grid`]). On the grid it is evaluated modally where
/// the modal form reproduced the Schur solve at the check frequencies, else by the
/// Schur solve (within `bands`, the frequency bands of the poles where the modal form
/// failed its check, or everywhere without a modal form).
pub(crate) struct Response {
    exact: Transfer,
    modal: Option<Modal>,
    bands: Vec<(f64, f64)>,
    /// The eigenvalues (Re, Im) of A.
    pub(crate) poles: Vec<(f64, f64)>,
    /// The grid: 0, the geometric background and the points around each pole.
    pub(crate) omegas: Vec<f64>,
}

impl Response {
    /// `scale`: the smallest modulus of C (jωI − A)⁻¹ B that matters to the caller (the
    /// floor of the modal check's tolerance); `allow_modal = false`: Schur solves only.
    /// Inputs are not checked here (the callers check them).
    pub(crate) fn new(
        a: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        c: MatRef<'_, f64>,
        scale: f64,
        par: Par,
        allow_modal: bool,
    ) -> Result<Self> {
        let n = a.nrows();
        let (m, p) = (b.ncols(), c.nrows());
        // balance and reduce once: D⁻¹ A D = Q H Qᵀ, B̂ = Qᵀ D⁻¹ B, Ĉ = C D Q
        let d = crate::lyapunov::balance(a);
        let ab = Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
        let bb = Mat::from_fn(n, m, |i, j| b[(i, j)] / d[i]);
        let cb = Mat::from_fn(p, n, |i, j| c[(i, j)] * d[j]);
        let rs = crate::schur::real_schur(ab.as_ref(), par)?;
        let t = Transfer {
            b: rs.z.transpose() * &bb,
            c: &cb * &rs.z,
            blocks: rs.blocks.clone(),
            t: rs.t.clone(),
        };
        let modal = Modal::new(&rs, bb.as_ref(), cb.as_ref())?;
        drop(rs);
        let poles: Vec<(f64, f64)> = modal.lam.iter().map(|z| (z.re, z.im)).collect();
        let omegas = grid(&poles);
        // Check frequencies: every 16th grid point (all must pass, else no modal grid), and
        // each lightly damped pole's frequency ± half its width (a failure bans the modal
        // form from the pole's band μ ± 9|σ|: an ill-conditioned eigenvector there).
        let mut probes: Vec<(f64, Option<(f64, f64)>)> =
            omegas.iter().step_by(16).map(|&w| (w, None)).collect();
        for &(re, im) in &poles {
            if im > 0.0 {
                let width = re.abs().max(1e-9 * im);
                let band = Some((im - 9.0 * width, im + 9.0 * width));
                probes.extend([
                    (im - 0.5 * width, band),
                    (im, band),
                    (im + 0.5 * width, band),
                ]);
            }
        }
        probes.retain(|p| p.0.is_finite() && p.0 >= 0.0);
        let ws: Vec<f64> = probes.iter().map(|p| p.0).collect();
        let probe_ok: Vec<bool> = if allow_modal {
            par_map(ws.len().div_ceil(64), |k| {
                Ok(modal.agrees(&t, &ws[k * 64..((k + 1) * 64).min(ws.len())], scale))
            })?
            .into_iter()
            .flatten()
            .collect()
        } else {
            vec![false; ws.len()]
        };
        let mut bands: Vec<(f64, f64)> = Vec::new();
        let mut global_ok = allow_modal;
        for (p, &ok) in probes.iter().zip(&probe_ok) {
            match (ok, p.1) {
                (true, _) => {}
                (false, Some(b)) => bands.push(b),
                (false, None) => global_ok = false,
            }
        }
        bands.dedup();
        Ok(Self {
            exact: t,
            modal: global_ok.then_some(modal),
            bands,
            poles,
            omegas,
        })
    }

    /// Whether the grid is evaluated modally (outside the banned bands).
    pub(crate) fn is_modal(&self) -> bool {
        self.modal.is_some()
    }

    /// C (jωI − A)⁻¹ B: modal where it passed its check, else the Schur solve; None where
    /// jωI − A is singular. `work`: scratch of the Schur solve.
    pub(crate) fn at(&self, w: f64, work: &mut Vec<f64>) -> Option<Mat<c64>> {
        match &self.modal {
            Some(md) if !self.banned(w) => md.matrix(w),
            _ => self.exact.matrix(w, work),
        }
    }

    /// [`Response::at`] at each frequency of `ws` (the Schur solves batched).
    pub(crate) fn at_many(&self, ws: &[f64], work: &mut Vec<f64>) -> Vec<Option<Mat<c64>>> {
        let Some(md) = &self.modal else {
            return self.exact.matrices(ws, work);
        };
        let hard: Vec<f64> = ws.iter().copied().filter(|&w| self.banned(w)).collect();
        let mut exact = self.exact.matrices(&hard, work).into_iter();
        ws.iter()
            .map(|&w| {
                if self.banned(w) {
                    exact.next().flatten()
                } else {
                    md.matrix(w)
                }
            })
            .collect()
    }

    fn banned(&self, w: f64) -> bool {
        self.bands.iter().any(|&(lo, hi)| w >= lo && w <= hi)
    }

    /// The eigenvalues of [`Response::at`] (square transfers).
    fn eig(&self, w: f64, work: &mut Vec<f64>) -> Option<Vec<c64>> {
        let l = self.at(w, work)?;
        let ev = small_eigenvalues(&l)?;
        ev.iter().all(|z| z.is_finite()).then_some(ev)
    }
}

/// Eigenvalues of a small complex matrix (closed forms for m ≤ 2).
fn small_eigenvalues(l: &Mat<c64>) -> Option<Vec<c64>> {
    match l.nrows() {
        0 => Some(Vec::new()),
        1 => Some(vec![l[(0, 0)]]),
        2 => {
            let (a, b, c, d) = (l[(0, 0)], l[(0, 1)], l[(1, 0)], l[(1, 1)]);
            let half = (a + d) * 0.5;
            let disc = ((a - d) * 0.5 * ((a - d) * 0.5) + b * c).sqrt();
            let r1 = if (half + disc).norm() >= (half - disc).norm() {
                half + disc
            } else {
                half - disc
            };
            // the smaller root from the determinant (no cancellation)
            let det = a * d - b * c;
            let r2 = if r1.norm() > 0.0 {
                det / r1
            } else {
                half - disc
            };
            Some(vec![r1, r2])
        }
        _ => l.eigenvalues().ok(),
    }
}

/// Greedy matching: `next` reordered so that next[i] is the nearest unused value to prev[i].
fn matched(prev: &[c64], next: &[c64]) -> Vec<c64> {
    let mut used = vec![false; next.len()];
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(prev.len() * next.len());
    for (i, p) in prev.iter().enumerate() {
        for (j, q) in next.iter().enumerate() {
            pairs.push(((p - q).norm(), i, j));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out = vec![c64::new(f64::NAN, f64::NAN); prev.len()];
    let mut done = vec![false; prev.len()];
    for (_, i, j) in pairs {
        if !done[i] && !used[j] {
            out[i] = next[j];
            done[i] = true;
            used[j] = true;
        }
    }
    out
}

fn nearest(values: &[c64], to: c64) -> c64 {
    values
        .iter()
        .copied()
        .min_by(|x, y| (x - to).norm().total_cmp(&(y - to).norm()))
        .unwrap_or(c64::new(f64::NAN, f64::NAN))
}

/// The grid: 0, the geometric background over the poles' range, and points around every
/// lightly damped pole.
fn grid(poles: &[(f64, f64)]) -> Vec<f64> {
    let mags: Vec<f64> = poles
        .iter()
        .map(|p| p.0.hypot(p.1))
        .filter(|&r| r > 0.0)
        .collect();
    let lo = mags.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = mags.iter().copied().fold(0.0, f64::max);
    let mut w = vec![0.0];
    if lo.is_finite() && hi > 0.0 {
        let (a, b) = ((1e-3 * lo).log10(), (1e2 * hi).log10());
        let steps = ((b - a) * PER_DECADE).ceil() as usize;
        w.extend((0..=steps).map(|k| 10f64.powf(a + (b - a) * k as f64 / steps as f64)));
    }
    for &(re, im) in poles {
        if im > 0.0 {
            let width = re.abs().max(1e-9 * im);
            w.extend(
                POLE_OFFSETS
                    .iter()
                    .map(|c| im + c * width)
                    .filter(|&x| x > 0.0 && (re != 0.0 || (x - im).abs() > 1e-14 * im)),
            );
        }
    }
    w.retain(|x| x.is_finite() && *x >= 0.0);
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-15 * b.abs());
    w
}

/// Points strictly between `a` and `b` (in order) at which every eigenvalue curve moves by at
/// most [`STEP_MAX`] of its size from one point to the next (curves below `floor` in modulus
/// are not followed), by bisection of the interval, at most [`DEPTH_MAX`] times.
fn subdivide(
    t: &Response,
    a: &(f64, Vec<c64>),
    b: &(f64, Vec<c64>),
    floor: f64,
    depth: usize,
    work: &mut Vec<f64>,
    out: &mut Vec<(f64, Vec<c64>)>,
) {
    let rb = matched(&a.1, &b.1);
    let smooth = a.1.iter().zip(&rb).all(|(x, y)| {
        let size = x.norm().max(y.norm());
        size < floor || (x - y).norm() <= STEP_MAX * size
    });
    if smooth || depth == DEPTH_MAX {
        return;
    }
    let wm = 0.5 * (a.0 + b.0);
    if !(wm > a.0 && wm < b.0) {
        return;
    }
    let Some(em) = t.eig(wm, work) else { return };
    let mid = (wm, em);
    subdivide(t, a, &mid, floor, depth + 1, work, out);
    out.push(mid.clone());
    subdivide(t, &mid, b, floor, depth + 1, work, out);
}

/// The crossing of the curve `i` (values ra at wa, rb at wb, Im of opposite signs): the
/// frequency where its imaginary part vanishes, to rounding level, and Re r there.
fn refine(t: &Transfer, mut wa: f64, mut ra: c64, mut wb: f64, mut rb: c64) -> Option<f64> {
    let mut work = Vec::new();
    let mut side = 0i32;
    for _ in 0..REFINE_MAX {
        if (wb - wa).abs() <= 4.0 * f64::EPSILON * wb.abs().max(wa.abs()) {
            break;
        }
        let (fa, fb) = (ra.im, rb.im);
        let mut wm = if fa != fb {
            wa - fa * (wb - wa) / (fb - fa)
        } else {
            0.5 * (wa + wb)
        };
        if !(wm > wa.min(wb) && wm < wa.max(wb)) {
            wm = 0.5 * (wa + wb);
        }
        let guess = ra + (rb - ra) * ((wm - wa) / (wb - wa));
        let Some(ev) = t.eig(wm, &mut work) else {
            wm = 0.5 * (wa + wb);
            let ev = t.eig(wm, &mut work)?;
            let rm = nearest(&ev, guess);
            if (rm.im > 0.0) == (ra.im > 0.0) {
                (wa, ra) = (wm, rm);
            } else {
                (wb, rb) = (wm, rm);
            }
            continue;
        };
        let rm = nearest(&ev, guess);
        if rm.im == 0.0 {
            return Some(rm.re);
        }
        // Illinois: halve the retained end's value when the same end is kept twice
        if (rm.im > 0.0) == (ra.im > 0.0) {
            (wa, ra) = (wm, rm);
            if side == -1 {
                rb.im *= 0.5;
            }
            side = -1;
        } else {
            (wb, rb) = (wm, rm);
            if side == 1 {
                ra.im *= 0.5;
            }
            side = 1;
        }
    }
    let r = if ra.im.abs() <= rb.im.abs() { ra } else { rb };
    Some(r.re)
}

/// The stability interval of A_open + κ B C on [1/κ_max, κ_max] (module docs).
///
/// Errors: shapes/finiteness, κ_max ≤ 1 (`Input`); the nominal A_open + B C not stable
/// (`Input`); the eigenvalue solver's errors; `Interrupted`.
pub fn stability_interval(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    kappa_max: f64,
    par: Par,
) -> Result<GainInterval> {
    interval(a, b, c, kappa_max, par, true)
}

/// [`stability_interval`]; `allow_modal = false` evaluates the grid by the Schur solve.
fn interval(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    kappa_max: f64,
    par: Par,
    allow_modal: bool,
) -> Result<GainInterval> {
    let n = check::square("A_open", a)?;
    check::finite("A_open", a)?;
    check::shape("B", b, Some(n), None)?;
    check::finite("B", b)?;
    let m = b.ncols();
    check::shape("C", c, Some(m), Some(n))?;
    check::finite("C", c)?;
    if !(kappa_max > 1.0 && kappa_max.is_finite()) {
        return Err(Error::input(format!(
            "kappa_max: must be a finite number > 1, got {kappa_max}"
        )));
    }
    let at = |k: f64| a + (b * c) * k;
    let mut checks = 1;
    if stability_margin(at(1.0).as_ref(), par)? >= 0.0 {
        return Err(Error::input(
            "W: the nominal loop A_open + W is not asymptotically stable",
        ));
    }
    let resp = Response::new(a, b, c, 1.0 / kappa_max, par, allow_modal)?;
    let used_modal = resp.is_modal();
    let omegas = &resp.omegas;
    let t = &resp;
    let chunk = 64;
    let chunks = omegas.len().div_ceil(chunk);
    let evs: Vec<Option<Vec<c64>>> = par_map(chunks, |k| {
        let mut work = Vec::new();
        let ws = &omegas[k * chunk..((k + 1) * chunk).min(omegas.len())];
        Ok(t.at_many(ws, &mut work)
            .into_iter()
            .map(|l| {
                let ev = small_eigenvalues(&l?)?;
                ev.iter().all(|z| z.is_finite()).then_some(ev)
            })
            .collect::<Vec<_>>())
    })?
    .into_iter()
    .flatten()
    .collect();
    let kmin = 1.0 / kappa_max;
    let mut cands: Vec<f64> = Vec::new();
    let mut push = |re: f64| {
        if re > 0.0 {
            let k = 1.0 / re;
            if (kmin..=kappa_max).contains(&k) {
                cands.push(k);
            }
        }
    };
    // ω = 0: real eigenvalues of the real matrix L(0)
    if let Some(ev0) = &evs[0] {
        for z in ev0 {
            if z.im.abs() <= 1e-12 * z.norm() {
                push(z.re);
            }
        }
    }
    // the curves between grid points: subdivide until every matched step is small
    let points: Vec<(f64, Vec<c64>)> = omegas
        .iter()
        .zip(evs)
        .filter_map(|(&w, ev)| ev.map(|e| (w, e)))
        .collect();
    let floor = 0.01 * kmin;
    let inner = par_map(points.len().saturating_sub(1), |k| {
        let mut work = Vec::new();
        let mut out = Vec::new();
        subdivide(t, &points[k], &points[k + 1], floor, 0, &mut work, &mut out);
        Ok(out)
    })?;
    let mut curve: Vec<(f64, Vec<c64>)> = Vec::with_capacity(points.len());
    for (k, p) in points.iter().enumerate() {
        curve.push(p.clone());
        if let Some(more) = inner.get(k) {
            curve.extend(more.iter().cloned());
        }
    }
    let frequencies = curve.len();
    // sign changes of Im r along the curves, refined
    let mut brackets: Vec<(f64, c64, f64, c64)> = Vec::new();
    let mut prev: Option<(f64, Vec<c64>)> = None;
    for (w, ev) in &curve {
        if let Some((wp, rp)) = &prev {
            let rn = matched(rp, ev);
            for (x, y) in rp.iter().zip(&rn) {
                // a crossing far outside [1/κ_max, κ_max] (|r| < 0.01/κ_max or > 100 κ_max
                // at both ends) cannot give a candidate
                let (lo_r, hi_r) = (x.norm().min(y.norm()), x.norm().max(y.norm()));
                let inside = hi_r >= floor && lo_r <= 100.0 * kappa_max;
                if inside
                    && (x.re > 0.0 || y.re > 0.0)
                    && x.im != 0.0
                    && (x.im > 0.0) != (y.im > 0.0)
                {
                    brackets.push((*wp, *x, *w, *y));
                }
            }
            prev = Some((*w, rn));
        } else {
            prev = Some((*w, ev.clone()));
        }
    }
    let refined = par_map(brackets.len(), |i| {
        let (wa, ra, wb, rb) = brackets[i];
        Ok(refine(&resp.exact, wa, ra, wb, rb))
    })?;
    for re in refined.into_iter().flatten() {
        push(re);
    }
    cands.sort_by(f64::total_cmp);
    cands.dedup_by(|x, y| (*x - *y).abs() <= 1e-13 * y.abs());
    // walk outwards from 1: the first candidate beyond which A(κ) is unstable
    let mut walk =
        |side: &[f64], beyond: &dyn Fn(f64, Option<f64>) -> f64| -> Result<Option<f64>> {
            for (j, &cj) in side.iter().enumerate() {
                let probe = beyond(cj, side.get(j + 1).copied());
                checks += 1;
                if stability_margin(at(probe).as_ref(), par)? >= 0.0 {
                    return Ok(Some(cj));
                }
            }
            Ok(None)
        };
    let up: Vec<f64> = cands.iter().copied().filter(|&k| k > 1.0).collect();
    let hi = walk(&up, &|cj, next| match next {
        Some(x) => 0.5 * (cj + x),
        None => 2.0 * cj,
    })?
    .unwrap_or(f64::INFINITY);
    let down: Vec<f64> = cands.iter().rev().copied().filter(|&k| k < 1.0).collect();
    let lo = walk(&down, &|cj, next| match next {
        Some(x) => 0.5 * (cj + x),
        None => 0.5 * cj,
    })?
    .unwrap_or(0.0);
    Ok(GainInterval {
        lo,
        hi,
        frequencies,
        candidates: cands,
        checks,
        modal: used_modal,
    })
}

/// [`stability_interval`] of A_open + κ W: W is factored as B C by its thin SVD (the
/// singular values above 1e-13 · the largest kept).
pub fn stability_interval_w(
    a: MatRef<'_, f64>,
    w: MatRef<'_, f64>,
    kappa_max: f64,
    par: Par,
) -> Result<GainInterval> {
    let n = check::square("A_open", a)?;
    check::shape("W", w, Some(n), Some(n))?;
    check::finite("W", w)?;
    let svd = w
        .thin_svd()
        .map_err(|_| Error::numerical("W: the singular value decomposition did not converge"))?;
    let s = svd.S().column_vector();
    let s0 = if n > 0 { s[0] } else { 0.0 };
    let r = (0..n).filter(|&i| s[i] > 1e-13 * s0).count();
    let (u, v) = (svd.U(), svd.V());
    let b = Mat::from_fn(n, r, |i, j| u[(i, j)] * s[j]);
    let c = Mat::from_fn(r, n, |i, j| v[(j, i)]);
    stability_interval(a, b.as_ref(), c.as_ref(), kappa_max, par)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_re(a: &Mat<f64>) -> f64 {
        let ev = a.eigenvalues().unwrap();
        ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn one_mass_in_closed_form() {
        // stiffness 1 − 0.5κ > 0 ⇔ κ < 2 (a real eigenvalue through 0);
        // damping −0.2 + κ > 0 ⇔ κ > 0.2 (a pair through ±j√0.9)
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1.0, 0.2]][i][j]);
        let b = Mat::from_fn(2, 1, |i, _| i as f64);
        let c = Mat::from_fn(1, 2, |_, j| [0.5, -1.0][j]);
        let g = stability_interval(a.as_ref(), b.as_ref(), c.as_ref(), 1e4, Par::Seq).unwrap();
        assert!(
            (g.lo - 0.2).abs() <= 1e-12 && (g.hi - 2.0).abs() <= 1e-12,
            "{g:?}"
        );
        // the same through W = B C
        let w = &b * &c;
        let g2 = stability_interval_w(a.as_ref(), w.as_ref(), 1e4, Par::Seq).unwrap();
        assert!((g2.lo - g.lo).abs() <= 1e-12 && (g2.hi - g.hi).abs() <= 1e-12);
        // a stabilising loop on a damped mass: no crossing in [1e-4, 1e4]
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-0.5, -0.05]][i][j]);
        let c = Mat::from_fn(1, 2, |_, j| [-0.5, -0.25][j]);
        let g = stability_interval(a.as_ref(), b.as_ref(), c.as_ref(), 1e4, Par::Seq).unwrap();
        assert!(g.lo == 0.0 && g.hi == f64::INFINITY, "{g:?}");
        // an unstable nominal loop is refused
        let c = Mat::from_fn(1, 2, |_, j| [0.0, 1.0][j]);
        let e = stability_interval(a.as_ref(), b.as_ref(), c.as_ref(), 1e4, Par::Seq).unwrap_err();
        assert!(e.msg.contains("not asymptotically stable"), "{}", e.msg);
    }

    /// A chain of `q` masses (lightly damped, in units where ω ~ `scale`), two actuators at
    /// the first masses driven by position and velocity of the last ones (not collocated).
    fn chain(q: usize, scale: f64) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
        let n = 2 * q;
        let k = scale * scale;
        let mut a = Mat::<f64>::zeros(n, n);
        for i in 0..q {
            a[(i, q + i)] = 1.0;
            let mass = 1.0 + 0.3 * (i % 3) as f64;
            for (j, s) in [(i, 2.0), (i.wrapping_sub(1), -1.0), (i + 1, -1.0)] {
                if j < q {
                    a[(q + i, j)] -= s * k / mass;
                    a[(q + i, q + j)] -= s * 0.004 * scale / mass;
                }
            }
        }
        let b = Mat::from_fn(n, 2, |i, j| if i == q + j { 1.0 } else { 0.0 });
        let c = Mat::from_fn(2, n, |i, j| {
            if j == q - 1 - i {
                -0.08 * k
            } else if j == n - 1 - i {
                -0.05 * scale
            } else {
                0.0
            }
        });
        (a, b, c)
    }

    /// Independent reference: a scan of ratio 1.001 on faer's eigenvalues, then bisection.
    fn by_bisection(a: &Mat<f64>, w: &Mat<f64>, up: bool) -> f64 {
        let stable = |k: f64| max_re(&(a + w * k)) < 0.0;
        let (mut good, mut bad) = (1.0, f64::NAN);
        let mut k = 1.0f64;
        while (1e-4..=1e4).contains(&k) {
            let nk = if up { k * 1.001 } else { k / 1.001 };
            if !stable(nk) {
                bad = nk;
                break;
            }
            good = nk;
            k = nk;
        }
        if bad.is_nan() {
            return if up { f64::INFINITY } else { 0.0 };
        }
        for _ in 0..80 {
            let mid = (good * bad).sqrt();
            if stable(mid) { good = mid } else { bad = mid }
        }
        bad
    }

    #[test]
    fn agrees_with_bisection_on_the_spectral_abscissa() {
        for (q, scale) in [(12, 1.0), (25, 3e3)] {
            let (a, b, mut c) = chain(q, scale);
            // halve the gain until the nominal loop is stable
            while max_re(&(&a + &b * &c)) >= 0.0 {
                c *= 0.5;
            }
            let w = &b * &c;
            let g =
                stability_interval(a.as_ref(), b.as_ref(), c.as_ref(), 1e4, Par::rayon(2)).unwrap();
            let (lo, hi) = (by_bisection(&a, &w, false), by_bisection(&a, &w, true));
            // the modal grid is used and gives the Schur-solve grid's interval
            let h = interval(a.as_ref(), b.as_ref(), c.as_ref(), 1e4, Par::Seq, false).unwrap();
            assert!(g.modal && !h.modal);
            for (x, y) in [(g.lo, h.lo), (g.hi, h.hi)] {
                assert!(x == y || (x - y).abs() <= 1e-12 * y.abs(), "{g:?} {h:?}");
            }
            assert!(
                hi.is_finite(),
                "the test loop must have a finite upper bound"
            );
            for (got, want) in [(g.lo, lo), (g.hi, hi)] {
                let ok = if want.is_finite() && want > 0.0 {
                    (got - want).abs() <= 1e-6 * want
                } else {
                    got == want
                };
                assert!(ok, "q={q} scale={scale}: {got} vs {want} ({g:?})");
            }
        }
    }

    /// The Schur solve and the modal form against a dense complex solve of (jωI − A) X = B,
    /// on a lightly damped chain (2×2 blocks) in two time scales, one batch holding several
    /// frequencies; ω at an undamped pole gives None.
    #[test]
    fn schur_solve_matches_a_dense_solve() {
        use faer::linalg::solvers::Solve;
        for scale in [1.0, 3e3] {
            let (a, b, c) = chain(7, scale);
            let n = a.nrows();
            let resp =
                Response::new(a.as_ref(), b.as_ref(), c.as_ref(), 1e-4, Par::Seq, true).unwrap();
            let ws: Vec<f64> = [0.0, 0.05, 0.3, 0.9, 1.37, 2.2, 3.9, 7.0, 11.0, 40.0]
                .iter()
                .map(|w| w * scale)
                .collect();
            let mut work = Vec::new();
            let batched = resp.exact.matrices(&ws, &mut work);
            for (&w, l) in ws.iter().zip(&batched) {
                let shifted = Mat::<c64>::from_fn(n, n, |i, j| {
                    c64::new(-a[(i, j)], if i == j { w } else { 0.0 })
                });
                let bc = Mat::<c64>::from_fn(n, 2, |i, j| c64::new(b[(i, j)], 0.0));
                let cc = Mat::<c64>::from_fn(2, n, |i, j| c64::new(c[(i, j)], 0.0));
                let x = shifted.partial_piv_lu().solve(&bc);
                let reference = &cc * &x;
                let l = l.as_ref().expect("a damped chain has no pole on the axis");
                // relative to ‖C‖‖X‖, the scale of a backward-stable solve's error
                let size = cc.norm_l2() * x.norm_l2();
                assert!(
                    (l - &reference).norm_l2() <= 1e-12 * size,
                    "Schur solve at ω = {w}"
                );
                let single = resp.exact.matrix(w, &mut work).unwrap();
                assert!((&single - l).norm_l2() <= 1e-15 * size);
                let modal = resp.at(w, &mut work).unwrap();
                assert!((&modal - &reference).norm_l2() <= 1e-9 * size);
            }
        }
        // undamped: the pole of one mass on a spring at ω = 2 (T has the block [0 1; −4 0])
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-4.0, 0.0]][i][j]);
        let b = Mat::from_fn(2, 1, |i, _| i as f64);
        let c = Mat::from_fn(1, 2, |_, j| if j == 0 { 1.0 } else { 0.0 });
        let resp =
            Response::new(a.as_ref(), b.as_ref(), c.as_ref(), 1e-4, Par::Seq, false).unwrap();
        let mut work = Vec::new();
        let l = resp.exact.matrices(&[1.0, 2.0], &mut work);
        assert!((l[0].as_ref().unwrap()[(0, 0)] - c64::new(1.0 / 3.0, 0.0)).norm() < 1e-14);
        assert!(l[1].is_none(), "ω = 2 is a pole");
    }
}
