//! Double-shift Francis QR for small Hessenberg blocks (the role of LAPACK's dlahqr):
//! Ahues–Tisseur deflation, exceptional shifts, standardised 2×2 blocks. Level-2 updates
//! of the whole of `t` (wantt) and of all rows of `v`.

use super::small::refl_right_cols;
use super::small::{Raw, SAFMIN, ULP, larfg, standardize_block};

const KEXSH: usize = 10;

/// Ahues–Tisseur test: is the subdiagonal entry h[k, k-1] negligible?
#[inline]
pub fn negligible(h: Raw, k: usize, ilo: usize, ihi: usize, smlnum: f64) -> bool {
    let hkk1 = h.get(k, k - 1).abs();
    if hkk1 <= smlnum {
        return true;
    }
    let mut tst = h.get(k - 1, k - 1).abs() + h.get(k, k).abs();
    if tst == 0.0 {
        if k >= ilo + 2 {
            tst += h.get(k - 1, k - 2).abs();
        }
        if k < ihi {
            tst += h.get(k + 1, k).abs();
        }
    }
    if hkk1 <= ULP * tst {
        let hk1k = h.get(k - 1, k).abs();
        let ab = hkk1.max(hk1k);
        let ba = hkk1.min(hk1k);
        let d = (h.get(k - 1, k - 1) - h.get(k, k)).abs();
        let hkk = h.get(k, k).abs();
        let aa = hkk.max(d);
        let bb = hkk.min(d);
        let s = aa + ab;
        if ba * (ab / s) <= smlnum.max(ULP * (bb * (aa / s))) {
            return true;
        }
    }
    false
}

pub fn smlnum_for(nh: usize) -> f64 {
    SAFMIN * (nh as f64 / ULP)
}

/// Reduce the active block t[ilo..=ihi, ilo..=ihi] of the Hessenberg matrix `t` (n×n) to
/// standardised real Schur form, applying every transformation to all of `t` and to the
/// columns of `v`. Err(i) if the iteration did not converge for the block ending at i.
pub fn lahqr(t: Raw, v: Raw, ilo: usize, ihi: usize) -> Result<(), usize> {
    let n = t.ncols;
    if ilo == ihi {
        return Ok(());
    }
    // clear junk below the subdiagonal
    for j in ilo..=ihi {
        for i in j + 2..=ihi {
            t.set(i, j, 0.0);
        }
    }
    let nh = ihi - ilo + 1;
    let smlnum = smlnum_for(nh);
    let itmax = 30 * nh.max(10);
    let mut kdefl = 0usize;
    let mut i = ihi as isize;
    while i >= ilo as isize {
        let iu = i as usize;
        let mut l = ilo;
        let mut converged = false;
        for _its in 0..=itmax {
            // look for a single small subdiagonal element
            let mut k = iu;
            while k > l {
                if negligible(t, k, ilo, ihi, smlnum) {
                    break;
                }
                k -= 1;
            }
            l = k;
            if l > ilo {
                t.set(l, l - 1, 0.0);
            }
            if l + 1 >= iu {
                converged = true;
                break;
            }
            kdefl += 1;
            let (h11, h12, h21, h22);
            if kdefl.is_multiple_of(2 * KEXSH) {
                let s = t.get(iu, iu - 1).abs() + t.get(iu - 1, iu - 2).abs();
                h11 = 0.75 * s + t.get(iu, iu);
                h12 = -0.4375 * s;
                h21 = s;
                h22 = h11;
            } else if kdefl.is_multiple_of(KEXSH) {
                let s = t.get(l + 1, l).abs() + t.get(l + 2, l + 1).abs();
                h11 = 0.75 * s + t.get(l, l);
                h12 = -0.4375 * s;
                h21 = s;
                h22 = h11;
            } else {
                h11 = t.get(iu - 1, iu - 1);
                h21 = t.get(iu, iu - 1);
                h12 = t.get(iu - 1, iu);
                h22 = t.get(iu, iu);
            }
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (rt1r, rt1i, rt2r, rt2i);
            if s == 0.0 {
                rt1r = 0.0;
                rt1i = 0.0;
                rt2r = 0.0;
                rt2i = 0.0;
            } else {
                let (h11, h12, h21, h22) = (h11 / s, h12 / s, h21 / s, h22 / s);
                let tr = (h11 + h22) / 2.0;
                let det = (h11 - tr) * (h22 - tr) - h12 * h21;
                let rtdisc = det.abs().sqrt();
                if det >= 0.0 {
                    rt1r = tr * s;
                    rt2r = rt1r;
                    rt1i = rtdisc * s;
                    rt2i = -rt1i;
                } else {
                    let a = tr + rtdisc;
                    let b = tr - rtdisc;
                    let r = if (a - h22).abs() <= (b - h22).abs() {
                        a * s
                    } else {
                        b * s
                    };
                    rt1r = r;
                    rt2r = r;
                    rt1i = 0.0;
                    rt2i = 0.0;
                }
            }
            // look for two consecutive small subdiagonal elements
            let mut m = iu - 2;
            let mut vv;
            loop {
                let mut h21s = t.get(m + 1, m);
                let mut s = (t.get(m, m) - rt2r).abs() + rt2i.abs() + h21s.abs();
                h21s /= s;
                let v0 = h21s * t.get(m, m + 1) + (t.get(m, m) - rt1r) * ((t.get(m, m) - rt2r) / s)
                    - rt1i * (rt2i / s);
                let v1 = h21s * (t.get(m, m) + t.get(m + 1, m + 1) - rt1r - rt2r);
                let v2 = h21s * t.get(m + 2, m + 1);
                s = v0.abs() + v1.abs() + v2.abs();
                vv = [v0 / s, v1 / s, v2 / s];
                if m == l {
                    break;
                }
                let h00 = t.get(m, m - 1).abs() * (vv[1].abs() + vv[2].abs());
                let h01 = vv[0].abs()
                    * (t.get(m - 1, m - 1).abs() + t.get(m, m).abs() + t.get(m + 1, m + 1).abs());
                if h00 <= ULP * h01 {
                    break;
                }
                m -= 1;
            }
            // double-shift QR step
            for k in m..iu {
                let nr = 3.min(iu - k + 1);
                if k > m {
                    vv[0] = t.get(k, k - 1);
                    vv[1] = t.get(k + 1, k - 1);
                    vv[2] = if nr == 3 { t.get(k + 2, k - 1) } else { 0.0 };
                }
                let (beta, tau, v23) = if nr == 3 {
                    let (b, ta, x) = larfg(vv[0], [vv[1], vv[2]]);
                    (b, ta, x)
                } else {
                    let (b, ta, x) = larfg(vv[0], [vv[1]]);
                    (b, ta, [x[0], 0.0])
                };
                if k > m {
                    t.set(k, k - 1, beta);
                    t.set(k + 1, k - 1, 0.0);
                    if nr == 3 {
                        t.set(k + 2, k - 1, 0.0);
                    }
                } else if m > l {
                    t.set(k, k - 1, t.get(k, k - 1) * (1.0 - tau));
                }
                let (v2, v3) = (v23[0], v23[1]);
                let (t1, t2, t3) = (tau, tau * v2, tau * v3);
                if nr == 3 {
                    for j in k..n {
                        let sum = t.get(k, j) + v2 * t.get(k + 1, j) + v3 * t.get(k + 2, j);
                        t.set(k, j, t.get(k, j) - sum * t1);
                        t.set(k + 1, j, t.get(k + 1, j) - sum * t2);
                        t.set(k + 2, j, t.get(k + 2, j) - sum * t3);
                    }
                    let jmax = (k + 3).min(iu);
                    refl_right_cols(t, k, 3, 0, jmax + 1, tau, [v2, v3]);
                    refl_right_cols(v, k, 3, 0, v.nrows, tau, [v2, v3]);
                } else {
                    for j in k..n {
                        let sum = t.get(k, j) + v2 * t.get(k + 1, j);
                        t.set(k, j, t.get(k, j) - sum * t1);
                        t.set(k + 1, j, t.get(k + 1, j) - sum * t2);
                    }
                    refl_right_cols(t, k, 2, 0, iu + 1, tau, [v2, 0.0]);
                    refl_right_cols(v, k, 2, 0, v.nrows, tau, [v2, 0.0]);
                }
            }
        }
        if !converged {
            return Err(iu);
        }
        if l + 1 == iu {
            standardize_block(t, v, l);
        }
        kdefl = 0;
        i = l as isize - 1;
    }
    Ok(())
}
