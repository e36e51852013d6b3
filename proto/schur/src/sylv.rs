//! Recursive blocked quasi-triangular Sylvester / Lyapunov kernels (pamix's design, on
//! faer 0.24): the larger dimension is halved (never inside a 2×2 block), off-diagonal work
//! is matrix products; blocks of at most BASE are solved by the unblocked Bartels–Stewart
//! sweep with 1×1/2×2/4×4 dense solves.

use faer::prelude::*;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Mat, MatMut, MatRef, Par};

pub const BASE: usize = 48;

#[derive(Clone, Copy)]
pub struct Ctx {
    pub smin: f64,
    pub par: Par,
}

#[derive(Debug)]
pub struct Singular(pub f64);

fn split_point(t: MatRef<'_, f64>) -> usize {
    let n = t.nrows();
    let mut k = n / 2;
    if k > 0 && k < n && t[(k, k - 1)] != 0.0 {
        k += 1;
    }
    k
}

pub fn quasi_blocks(t: MatRef<'_, f64>) -> Vec<(usize, usize)> {
    let n = t.nrows();
    let mut b = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        if k + 1 < n && t[(k + 1, k)] != 0.0 {
            b.push((k, 2));
            k += 2;
        } else {
            b.push((k, 1));
            k += 1;
        }
    }
    b
}

/// k×k (k ≤ 4) Gaussian elimination with complete pivoting; Err if a pivot ≤ smin.
fn solve_small(k: usize, m: &mut [f64; 16], r: &mut [f64; 4], smin: f64) -> Result<(), Singular> {
    let mut colp = [0usize, 1, 2, 3];
    for s in 0..k {
        let (mut pi, mut pj, mut best) = (s, s, -1.0f64);
        for i in s..k {
            for j in s..k {
                let v = m[i * 4 + j].abs();
                if v > best {
                    best = v;
                    pi = i;
                    pj = j;
                }
            }
        }
        if best <= smin || !best.is_finite() {
            return Err(Singular(best));
        }
        if pi != s {
            for j in 0..k {
                m.swap(s * 4 + j, pi * 4 + j);
            }
            r.swap(s, pi);
        }
        if pj != s {
            for i in 0..k {
                m.swap(i * 4 + s, i * 4 + pj);
            }
            colp.swap(s, pj);
        }
        let p = m[s * 4 + s];
        for i in s + 1..k {
            let f = m[i * 4 + s] / p;
            if f != 0.0 {
                for j in s + 1..k {
                    m[i * 4 + j] -= f * m[s * 4 + j];
                }
                r[i] -= f * r[s];
            }
        }
    }
    let mut x = [0.0f64; 4];
    for s in (0..k).rev() {
        let mut v = r[s];
        for j in s + 1..k {
            v -= m[s * 4 + j] * x[j];
        }
        x[s] = v / m[s * 4 + s];
    }
    for s in 0..k {
        r[colp[s]] = x[s];
    }
    Ok(())
}

fn to_local(a: MatRef<'_, f64>) -> Vec<f64> {
    let (m, n) = (a.nrows(), a.ncols());
    let mut v = Vec::with_capacity(m * n);
    for j in 0..n {
        for i in 0..m {
            v.push(a[(i, j)]);
        }
    }
    v
}

/// Unblocked solve of a y + y bᵀ = y (in place), column-major buffers.
#[allow(clippy::too_many_arguments)]
fn base_sylv(
    a: &[f64],
    m: usize,
    ablk: &[(usize, usize)],
    b: &[f64],
    p: usize,
    bblk: &[(usize, usize)],
    y: &mut [f64],
    smin: f64,
) -> Result<(), Singular> {
    for &(l0, ls) in bblk.iter().rev() {
        for &(i0, is) in ablk.iter().rev() {
            let k = is * ls;
            let mut sys = [0.0f64; 16];
            let mut rhs = [0.0f64; 4];
            for c in 0..ls {
                for r in 0..is {
                    let row = r + c * is;
                    rhs[row] = y[(i0 + r) + (l0 + c) * m];
                    for r2 in 0..is {
                        sys[row * 4 + r2 + c * is] += a[(i0 + r) + (i0 + r2) * m];
                    }
                    for c2 in 0..ls {
                        sys[row * 4 + r + c2 * is] += b[(l0 + c) + (l0 + c2) * p];
                    }
                }
            }
            solve_small(k, &mut sys, &mut rhs, smin)?;
            for c in 0..ls {
                let col = (l0 + c) * m;
                for r in 0..is {
                    y[i0 + r + col] = rhs[r + c * is];
                }
                for r2 in 0..is {
                    let v = rhs[r2 + c * is];
                    if v != 0.0 {
                        let acol = (i0 + r2) * m;
                        for i in 0..i0 {
                            y[i + col] -= a[i + acol] * v;
                        }
                    }
                }
            }
        }
        for c in 0..ls {
            let src = (l0 + c) * m;
            for j in 0..l0 {
                let f = b[j + (l0 + c) * p];
                if f != 0.0 {
                    for i in 0..m {
                        let v = y[i + src];
                        y[i + j * m] -= f * v;
                    }
                }
            }
        }
    }
    Ok(())
}

fn base_sylv_view(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    mut y: MatMut<'_, f64>,
    ctx: &Ctx,
) -> Result<(), Singular> {
    let (m, p) = (a.nrows(), b.nrows());
    let al = to_local(a);
    let bl = to_local(b);
    let mut yl = to_local(y.rb());
    let ab = quasi_blocks(a);
    let bb = quasi_blocks(b);
    base_sylv(&al, m, &ab, &bl, p, &bb, &mut yl, ctx.smin)?;
    for j in 0..p {
        for i in 0..m {
            y[(i, j)] = yl[i + j * m];
        }
    }
    Ok(())
}

/// Solve S Y + Y Tᵀ = R in place of R.
pub fn trsyl(s: MatRef<'_, f64>, t: MatRef<'_, f64>, mut y: MatMut<'_, f64>, ctx: &Ctx) -> Result<(), Singular> {
    let (m, p) = (s.nrows(), t.nrows());
    if m == 0 || p == 0 {
        return Ok(());
    }
    if m <= BASE && p <= BASE {
        return base_sylv_view(s, t, y, ctx);
    }
    if m >= p {
        let k = split_point(s);
        let (s11, s12, _, s22) = s.split_at(k, k);
        let (mut y1, mut y2) = y.rb_mut().split_at_row_mut(k);
        trsyl(s22, t, y2.rb_mut(), ctx)?;
        matmul(y1.rb_mut(), Accum::Add, s12, y2.rb(), -1.0, ctx.par);
        trsyl(s11, t, y1, ctx)
    } else {
        let k = split_point(t);
        let (t11, t12, _, t22) = t.split_at(k, k);
        let (mut y1, mut y2) = y.rb_mut().split_at_col_mut(k);
        trsyl(s, t22, y2.rb_mut(), ctx)?;
        matmul(y1.rb_mut(), Accum::Add, y2.rb(), t12.transpose(), -1.0, ctx.par);
        trsyl(s, t11, y1, ctx)
    }
}

/// Copy the strict upper triangle onto the lower triangle.
pub fn mirror_upper(mut y: MatMut<'_, f64>) {
    let n = y.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = y[(j, i)];
            y[(i, j)] = v;
        }
    }
}

/// Solve T Y + Y Tᵀ = R in place, R symmetric (upper triangle read); Y returned full.
pub fn trlyap(t: MatRef<'_, f64>, mut y: MatMut<'_, f64>, ctx: &Ctx) -> Result<(), Singular> {
    let n = t.nrows();
    if n == 0 {
        return Ok(());
    }
    if n <= BASE {
        mirror_upper(y.rb_mut());
        let tl = to_local(t);
        let mut yl = to_local(y.rb());
        let tb = quasi_blocks(t);
        base_sylv(&tl, n, &tb, &tl, n, &tb, &mut yl, ctx.smin)?;
        for j in 0..n {
            for i in 0..=j {
                let v = 0.5 * (yl[i + j * n] + yl[j + i * n]);
                y[(i, j)] = v;
                y[(j, i)] = v;
            }
        }
        return Ok(());
    }
    let k = split_point(t);
    let (t11, t12, _, t22) = t.split_at(k, k);
    let (mut y11, mut y12, mut y21, mut y22) = y.rb_mut().split_at_mut(k, k);
    trlyap(t22, y22.rb_mut(), ctx)?;
    matmul(y12.rb_mut(), Accum::Add, t12, y22.rb(), -1.0, ctx.par);
    trsyl(t11, t22, y12.rb_mut(), ctx)?;
    triangular::matmul(
        y11.rb_mut(),
        BlockStructure::TriangularUpper,
        Accum::Add,
        t12,
        BlockStructure::Rectangular,
        y12.rb().transpose(),
        BlockStructure::Rectangular,
        -1.0,
        ctx.par,
    );
    triangular::matmul(
        y11.rb_mut(),
        BlockStructure::TriangularUpper,
        Accum::Add,
        y12.rb(),
        BlockStructure::Rectangular,
        t12.transpose(),
        BlockStructure::Rectangular,
        -1.0,
        ctx.par,
    );
    trlyap(t11, y11, ctx)?;
    y21.copy_from(y12.rb().transpose());
    Ok(())
}

pub fn lyap_quasi_triangular(t: MatRef<'_, f64>, r: MatRef<'_, f64>, par: Par) -> Result<Mat<f64>, Singular> {
    let ctx = Ctx { smin: 10.0 * f64::EPSILON * t.norm_l2(), par };
    let mut y = r.to_owned();
    trlyap(t, y.as_mut(), &ctx)?;
    Ok(y)
}
