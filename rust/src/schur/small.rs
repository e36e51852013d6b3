//! Small dense kernels: raw column-major access, 2×2 standardisation (dlanv2 semantics),
//! short Householder reflectors (dlarfg semantics), Givens application.

pub const ULP: f64 = f64::EPSILON; // LAPACK's 'P' = eps*base; we use eps (2^-52) like faer
pub const SAFMIN: f64 = f64::MIN_POSITIVE;

/// Raw column-major view (row stride 1). All access is unchecked in release builds.
#[derive(Clone, Copy)]
pub struct Raw {
    pub ptr: *mut f64,
    pub ld: usize,
    pub nrows: usize,
    pub ncols: usize,
}

// Raw views are only shared between threads on disjoint memory (sweep pipelining).
unsafe impl Send for Raw {}
unsafe impl Sync for Raw {}

impl Raw {
    pub fn new(m: faer::MatMut<'_, f64>) -> Raw {
        let (nrows, ncols) = (m.nrows(), m.ncols());
        assert!(m.row_stride() == 1 || nrows <= 1, "row stride must be 1");
        let ld = m.col_stride().max(1) as usize;
        Raw {
            ptr: m.as_ptr_mut(),
            ld,
            nrows,
            ncols,
        }
    }
    #[inline(always)]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        debug_assert!(i < self.nrows && j < self.ncols);
        unsafe { *self.ptr.add(i + j * self.ld) }
    }
    #[inline(always)]
    pub fn set(&self, i: usize, j: usize, v: f64) {
        debug_assert!(i < self.nrows && j < self.ncols);
        unsafe { *self.ptr.add(i + j * self.ld) = v }
    }
    #[inline(always)]
    pub fn col(&self, j: usize) -> *mut f64 {
        debug_assert!(j < self.ncols);
        unsafe { self.ptr.add(j * self.ld) }
    }
}

/// Householder reflector of a short vector: returns (beta, tau, v) with
/// (I − tau·[1; v][1; v]ᵀ)·[alpha; x] = [beta; 0]. tau = 0 means identity.
#[inline]
pub fn larfg<const N: usize>(alpha: f64, x: [f64; N]) -> (f64, f64, [f64; N]) {
    let mut xn = 0.0f64;
    for &xi in x.iter() {
        xn = (xn * xn + xi * xi).sqrt();
    }
    if xn == 0.0 {
        return (alpha, 0.0, [0.0; N]);
    }
    let beta = -(alpha * alpha + xn * xn).sqrt().copysign(alpha);
    let tau = (beta - alpha) / beta;
    let sc = 1.0 / (alpha - beta);
    let mut v = x;
    for vi in v.iter_mut() {
        *vi *= sc;
    }
    (beta, tau, v)
}

/// Householder reflector of a vector slice in place: on return x[0] = beta, x[1..] = v.
pub fn larfg_slice(x: &mut [f64]) -> f64 {
    let alpha = x[0];
    let mut xn = 0.0f64;
    for &xi in x[1..].iter() {
        xn = (xn * xn + xi * xi).sqrt();
    }
    if xn == 0.0 {
        return 0.0;
    }
    let beta = -(alpha * alpha + xn * xn).sqrt().copysign(alpha);
    let tau = (beta - alpha) / beta;
    let sc = 1.0 / (alpha - beta);
    for xi in x[1..].iter_mut() {
        *xi *= sc;
    }
    x[0] = beta;
    tau
}

/// Schur factorisation of a real 2×2 block in standardised form (dlanv2 semantics):
/// [a b; c d] = [cs −sn; sn cs] [aa bb; cc dd] [cs sn; −sn cs], where either cc = 0
/// (real eigenvalues aa, dd) or aa = dd and bb·cc < 0 (complex pair).
/// Returns (aa, bb, cc, dd, rt1r, rt1i, rt2r, rt2i, cs, sn).
#[allow(clippy::type_complexity)]
pub fn lanv2(
    mut a: f64,
    mut b: f64,
    mut c: f64,
    mut d: f64,
) -> (f64, f64, f64, f64, f64, f64, f64, f64, f64, f64) {
    let eps = ULP;
    let multpl = 4.0;
    let (mut cs, mut sn);
    if c == 0.0 {
        cs = 1.0;
        sn = 0.0;
    } else if b == 0.0 {
        // swap rows and columns
        cs = 0.0;
        sn = 1.0;
        std::mem::swap(&mut d, &mut a);
        b = -c;
        c = 0.0;
    } else if (a - d) == 0.0 && b.signum() != c.signum() {
        cs = 1.0;
        sn = 0.0;
    } else {
        let temp = a - d;
        let mut p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
        let scale = p.abs().max(bcmax);
        let mut z = (p / scale) * p + (bcmax / scale) * bcmis;
        if z >= multpl * eps {
            // real eigenvalues
            z = p + (scale.sqrt() * z.sqrt()).copysign(p);
            a = d + z;
            d -= (bcmax / z) * bcmis;
            let tau = c.hypot(z);
            cs = z / tau;
            sn = c / tau;
            b -= c;
            c = 0.0;
        } else {
            // complex or almost equal real eigenvalues: make the diagonal equal
            let mut count = 0;
            let mut sigma = b + c;
            let safmn2 = 2f64.powi(((SAFMIN / eps).log2() / 2.0) as i32);
            let safmx2 = 1.0 / safmn2;
            let mut tmp = temp;
            loop {
                count += 1;
                let sc = tmp.abs().max(sigma.abs());
                if sc >= safmx2 && count <= 20 {
                    sigma *= safmn2;
                    tmp *= safmn2;
                    continue;
                }
                if sc <= safmn2 && count <= 20 {
                    sigma *= safmx2;
                    tmp *= safmx2;
                    continue;
                }
                break;
            }
            p = 0.5 * tmp;
            let tau = sigma.hypot(tmp);
            cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            sn = -(p / (tau * cs)) * if sigma >= 0.0 { 1.0 } else { -1.0 };
            let aa = a * cs + b * sn;
            let bb = -a * sn + b * cs;
            let cc = c * cs + d * sn;
            let dd = -c * sn + d * cs;
            a = aa * cs + cc * sn;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            d = -bb * sn + dd * cs;
            let temp = 0.5 * (a + d);
            a = temp;
            d = temp;
            if c != 0.0 {
                if b != 0.0 {
                    if b.signum() == c.signum() {
                        // real eigenvalues: reduce to upper triangular
                        let sab = b.abs().sqrt();
                        let sac = c.abs().sqrt();
                        p = (sab * sac).copysign(c);
                        let tau = 1.0 / (b + c).abs().sqrt();
                        a = temp + p;
                        d = temp - p;
                        b -= c;
                        c = 0.0;
                        let cs1 = sab * tau;
                        let sn1 = sac * tau;
                        let t = cs * cs1 - sn * sn1;
                        sn = cs * sn1 + sn * cs1;
                        cs = t;
                    }
                } else {
                    b = -c;
                    c = 0.0;
                    let t = cs;
                    cs = -sn;
                    sn = t;
                }
            }
        }
    }
    let (rt1r, rt2r) = (a, d);
    let (rt1i, rt2i) = if c == 0.0 {
        (0.0, 0.0)
    } else {
        let v = b.abs().sqrt() * c.abs().sqrt();
        (v, -v)
    };
    (a, b, c, d, rt1r, rt1i, rt2r, rt2i, cs, sn)
}

/// x ← c x + s y, y ← c y − s x over `len` elements with strides.
///
/// # Safety
/// x and y must be valid for `len` elements at strides incx and incy and not overlap.
#[inline]
pub unsafe fn rot(len: usize, x: *mut f64, incx: usize, y: *mut f64, incy: usize, c: f64, s: f64) {
    unsafe {
        for i in 0..len {
            let px = x.add(i * incx);
            let py = y.add(i * incy);
            let (xv, yv) = (*px, *py);
            *px = c * xv + s * yv;
            *py = c * yv - s * xv;
        }
    }
}

/// Standardise the 2×2 diagonal block of `t` at (k, k) in place, applying the rotation to
/// the rest of `t` (columns k+2.., rows ..k) and to the columns k, k+1 of `v`.
/// Returns the two eigenvalues (re1, im1, re2, im2).
pub fn standardize_block(t: Raw, v: Raw, k: usize) -> (f64, f64, f64, f64) {
    let (a, b, c, d, r1, i1, r2, i2, cs, sn) = lanv2(
        t.get(k, k),
        t.get(k, k + 1),
        t.get(k + 1, k),
        t.get(k + 1, k + 1),
    );
    t.set(k, k, a);
    t.set(k, k + 1, b);
    t.set(k + 1, k, c);
    t.set(k + 1, k + 1, d);
    rotate_pair(t, v, k, cs, sn);
    (r1, i1, r2, i2)
}

/// The similarity by the rotation (cs, sn) in the plane (k, k+1), outside the 2×2 diagonal
/// block itself: rows k, k+1 of `t` right of it, columns k, k+1 of `t` above it, and
/// columns k, k+1 of `v`.
pub fn rotate_pair(t: Raw, v: Raw, k: usize, cs: f64, sn: f64) {
    let n = t.ncols;
    // SAFETY: k + 1 < n; every pointer stays inside t's or v's columns k..n
    unsafe {
        if k + 2 < n {
            rot(
                n - k - 2,
                t.ptr.add(k + (k + 2) * t.ld),
                t.ld,
                t.ptr.add(k + 1 + (k + 2) * t.ld),
                t.ld,
                cs,
                sn,
            );
        }
        rot(k, t.col(k), 1, t.col(k + 1), 1, cs, sn);
        rot(v.nrows, v.col(k), 1, v.col(k + 1), 1, cs, sn);
    }
}

/// Eigenvalues of the diagonal blocks of a quasi-triangular (standardised) matrix.
pub fn quasi_eigs(t: Raw, lo: usize, hi: usize, re: &mut Vec<f64>, im: &mut Vec<f64>) {
    let mut k = lo;
    while k < hi {
        if k + 1 < hi && t.get(k + 1, k) != 0.0 {
            let (a, b, c, d) = (
                t.get(k, k),
                t.get(k, k + 1),
                t.get(k + 1, k),
                t.get(k + 1, k + 1),
            );
            let (_, _, _, _, r1, i1, r2, i2, _, _) = lanv2(a, b, c, d);
            re.push(r1);
            im.push(i1);
            re.push(r2);
            im.push(i2);
            k += 2;
        } else {
            re.push(t.get(k, k));
            im.push(0.0);
            k += 1;
        }
    }
}

/// Apply I − u (t1, t2[, t3]) ᵀ-style reflector from the right to rows r0..r1 of the two or
/// three adjacent columns c.. of `m`: with s = x + v0·y (+ v1·z):  x −= s·t1, y −= s·t2
/// (, z −= s·t3), where (t1, t2, t3) = τ(1, v0, v1). Vectorised (AVX2/FMA when the CPU has
/// it, chosen at run time; the same choice on every call, so results are reproducible).
#[inline]
pub fn refl_right_cols(m: Raw, c: usize, len: usize, r0: usize, r1: usize, tau: f64, v: [f64; 2]) {
    if r1 <= r0 {
        return;
    }
    let n = r1 - r0;
    // SAFETY: the columns c..c+len are distinct (offsets ≥ ld ≥ nrows ≥ r1 apart), so the
    // slices do not overlap
    unsafe {
        let x = std::slice::from_raw_parts_mut(m.col(c).add(r0), n);
        let y = std::slice::from_raw_parts_mut(m.col(c + 1).add(r0), n);
        #[cfg(target_arch = "x86_64")]
        if fma_available() {
            if len == 3 {
                let z = std::slice::from_raw_parts_mut(m.col(c + 2).add(r0), n);
                return refl3_fma(x, y, z, tau, v);
            }
            return refl2_fma(x, y, tau, v[0]);
        }
        if len == 3 {
            let z = std::slice::from_raw_parts_mut(m.col(c + 2).add(r0), n);
            refl3::<false>(x, y, z, tau, v);
        } else {
            refl2::<false>(x, y, tau, v[0]);
        }
    }
}

/// Whether the CPU has AVX2 and FMA (detected once; the kernels dispatch on it).
#[cfg(target_arch = "x86_64")]
pub fn fma_available() -> bool {
    static F: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *F.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn refl3_fma(x: &mut [f64], y: &mut [f64], z: &mut [f64], tau: f64, v: [f64; 2]) {
    refl3::<true>(x, y, z, tau, v)
}
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn refl2_fma(x: &mut [f64], y: &mut [f64], tau: f64, v0: f64) {
    refl2::<true>(x, y, tau, v0)
}

#[inline(always)]
fn fmadd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[inline(always)]
fn refl3<const FMA: bool>(x: &mut [f64], y: &mut [f64], z: &mut [f64], tau: f64, v: [f64; 2]) {
    let (t1, t2, t3) = (tau, tau * v[0], tau * v[1]);
    for ((a, b), c) in x.iter_mut().zip(y.iter_mut()).zip(z.iter_mut()) {
        let s = fmadd::<FMA>(v[1], *c, fmadd::<FMA>(v[0], *b, *a));
        *a = fmadd::<FMA>(-s, t1, *a);
        *b = fmadd::<FMA>(-s, t2, *b);
        *c = fmadd::<FMA>(-s, t3, *c);
    }
}
#[inline(always)]
fn refl2<const FMA: bool>(x: &mut [f64], y: &mut [f64], tau: f64, v0: f64) {
    let (t1, t2) = (tau, tau * v0);
    for (a, b) in x.iter_mut().zip(y.iter_mut()) {
        let s = fmadd::<FMA>(v0, *b, *a);
        *a = fmadd::<FMA>(-s, t1, *a);
        *b = fmadd::<FMA>(-s, t2, *b);
    }
}

/// Solve the k×k system (k ≤ 4) by Gaussian elimination with complete pivoting, tiny pivots
/// replaced by `smin` (perturbed solve, as dlasy2 does): never fails; a caller that needs
/// a unique answer decides that before (the Lyapunov solver from the spectrum) and checks
/// the result after (its residual).
pub fn solve_small(k: usize, m: &mut [[f64; 4]; 4], r: &mut [f64; 4], smin: f64) {
    let mut colp = [0usize, 1, 2, 3];
    for s in 0..k {
        let (mut pi, mut pj, mut best) = (s, s, -1.0);
        for i in s..k {
            for j in s..k {
                if m[i][j].abs() > best {
                    best = m[i][j].abs();
                    pi = i;
                    pj = j;
                }
            }
        }
        m.swap(s, pi);
        r.swap(s, pi);
        if pj != s {
            for row in m.iter_mut() {
                row.swap(s, pj);
            }
            colp.swap(s, pj);
        }
        if m[s][s].abs() < smin {
            m[s][s] = smin;
        }
        for i in s + 1..k {
            let f = m[i][s] / m[s][s];
            for j in s + 1..k {
                m[i][j] -= f * m[s][j];
            }
            r[i] -= f * r[s];
        }
    }
    let mut x = [0.0f64; 4];
    for s in (0..k).rev() {
        let mut v = r[s];
        for j in s + 1..k {
            v -= m[s][j] * x[j];
        }
        x[s] = v / m[s][s];
    }
    for s in 0..k {
        r[colp[s]] = x[s];
    }
}
