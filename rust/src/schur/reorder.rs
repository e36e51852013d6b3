//! Reordering of a standardised real Schur form: swapping adjacent 1×1/2×2 diagonal blocks
//! (the role of LAPACK's dlaexc) by the invariant-subspace method: solve the small
//! Sylvester equation A X − X B = C, take the QR factorisation of [X; −I], check the
//! swap is backward stable, re-standardise the 2×2 blocks.

use super::small::{Raw, SAFMIN, ULP, solve_small, standardize_block};

/// Size (1 or 2) of the diagonal block starting at k.
#[inline]
pub fn block_size_at(t: Raw, k: usize) -> usize {
    if k + 1 < t.ncols && t.get(k + 1, k) != 0.0 {
        2
    } else {
        1
    }
}

/// Swap the adjacent diagonal blocks of sizes p (at j) and q (at j+p) of the standardised
/// quasi-triangular `t`, updating all of `t` and the columns of `v`. Returns false (and
/// leaves everything unchanged) if the swap would not be backward stable.
pub fn swap_blocks(t: Raw, v: Raw, j: usize, p: usize, q: usize) -> bool {
    let n = t.ncols;
    if p == 1 && q == 1 {
        // Givens rotation that swaps two 1×1 blocks (always stable)
        let (t11, t22, t12) = (t.get(j, j), t.get(j + 1, j + 1), t.get(j, j + 1));
        let g = t22 - t11;
        let r = t12.hypot(g);
        if r == 0.0 {
            return true;
        }
        let (cs, sn) = (t12 / r, g / r);
        super::small::rotate_pair(t, v, j, cs, sn);
        t.set(j, j, t22);
        t.set(j + 1, j + 1, t11);
        return true;
    }
    let w = p + q;
    let mut m = [[0.0f64; 4]; 4];
    let mut mnorm = 0.0f64;
    for r in 0..w {
        for c in 0..w {
            m[r][c] = t.get(j + r, j + c);
            mnorm = mnorm.max(m[r][c].abs());
        }
    }
    let smin = (ULP * mnorm).max(SAFMIN);
    // A X − X B = C, A = m[0..p,0..p], B = m[p..w,p..w], C = m[0..p,p..w]; unknown vec(X)
    // column-major: x[a + b*p]
    let k = p * q;
    let mut sys = [[0.0f64; 4]; 4];
    let mut rhs = [0.0f64; 4];
    for b in 0..q {
        for a in 0..p {
            let row = a + b * p;
            rhs[row] = m[a][p + b];
            for a2 in 0..p {
                sys[row][a2 + b * p] += m[a][a2];
            }
            for b2 in 0..q {
                sys[row][a + b2 * p] -= m[p + b2][p + b];
            }
        }
    }
    solve_small(k, &mut sys, &mut rhs, smin);
    // Householder QR of the w×q matrix [X; −I_q]; accumulate the explicit w×w Q.
    let mut y = [[0.0f64; 2]; 4];
    for b in 0..q {
        for a in 0..p {
            y[a][b] = rhs[a + b * p];
        }
        y[p + b][b] = -1.0;
    }
    let mut qm = [[0.0f64; 4]; 4];
    for (i, row) in qm.iter_mut().enumerate().take(w) {
        row[i] = 1.0;
    }
    for c in 0..q {
        // reflector on rows c..w of column c
        let mut x = [0.0f64; 4];
        let len = w - c;
        for i in 0..len {
            x[i] = y[c + i][c];
        }
        let tau = super::small::larfg_slice(&mut x[..len]);
        if tau != 0.0 {
            // u = [1, x[1..len]]
            let mut u = [0.0f64; 4];
            u[0] = 1.0;
            u[1..len].copy_from_slice(&x[1..len]);
            // apply to the remaining columns of y
            for cc in c..q {
                let mut s = 0.0;
                for i in 0..len {
                    s += u[i] * y[c + i][cc];
                }
                for i in 0..len {
                    y[c + i][cc] -= tau * s * u[i];
                }
            }
            // Q ← Q (I − tau u uᵀ) on columns c..w
            for row in qm.iter_mut().take(w) {
                let mut s = 0.0;
                for i in 0..len {
                    s += row[c + i] * u[i];
                }
                for i in 0..len {
                    row[c + i] -= tau * s * u[i];
                }
            }
        }
    }
    // M' = Qᵀ M Q
    let mut mq = [[0.0f64; 4]; 4];
    for r in 0..w {
        for c in 0..w {
            let mut s = 0.0;
            for l in 0..w {
                s += m[r][l] * qm[l][c];
            }
            mq[r][c] = s;
        }
    }
    let mut mp = [[0.0f64; 4]; 4];
    for r in 0..w {
        for c in 0..w {
            let mut s = 0.0;
            for l in 0..w {
                s += qm[l][r] * mq[l][c];
            }
            mp[r][c] = s;
        }
    }
    // stability test: the block below the new leading q×q block must be negligible
    let mut low = 0.0f64;
    for r in q..w {
        for c in 0..q {
            low = low.max(mp[r][c].abs());
        }
    }
    let thresh = (10.0 * ULP * mnorm).max(SAFMIN);
    if low > thresh {
        return false;
    }
    // apply Q to the whole of t and v
    let mut buf = [0.0f64; 4];
    // rows j..j+w, columns j+w..n : Qᵀ · t
    for c in j + w..n {
        for r in 0..w {
            let mut s = 0.0;
            for l in 0..w {
                s += qm[l][r] * t.get(j + l, c);
            }
            buf[r] = s;
        }
        for r in 0..w {
            t.set(j + r, c, buf[r]);
        }
    }
    // columns j..j+w, rows 0..j : t · Q; all rows of v: v · Q
    mul_cols_right(t, j, j, w, &qm);
    mul_cols_right(v, v.nrows, j, w, &qm);
    // the diagonal block itself
    for r in 0..w {
        for c in 0..w {
            let val = if r >= q && c < q { 0.0 } else { mp[r][c] };
            t.set(j + r, j + c, val);
        }
    }
    if q == 1 && w > 1 {
        // new leading 1×1
    }
    if p == 1 && q == 2 {
        // trailing 1×1 at j+2: fine
    }
    if q == 2 {
        standardize_block(t, v, j);
    }
    if p == 2 {
        standardize_block(t, v, j + q);
    }
    true
}

/// Move the diagonal block starting at `ifst` up to start at `ilst` (ilst ≤ ifst) by
/// adjacent swaps. Returns the position where the block ended (== ilst on success).
pub fn move_up(t: Raw, v: Raw, ifst: usize, ilst: usize) -> usize {
    let mut here = ifst;
    let mut nbf = block_size_at(t, ifst);
    while here > ilst {
        // block above
        let nbnext = if here >= 2 && t.get(here - 1, here - 2) != 0.0 {
            2
        } else {
            1
        };
        if here < ilst + nbnext {
            break;
        }
        let start = here - nbnext;
        if !swap_blocks(t, v, start, nbnext, nbf) {
            return here;
        }
        here = start;
        let nb_new = block_size_at(t, here);
        if nb_new != nbf {
            // a 2×2 block split into two real eigenvalues: stop moving it
            return here;
        }
        nbf = nb_new;
    }
    here
}

/// Rows 0..rows, columns j..j+w of `x` ← themselves times the w × w matrix `qm` (w ≤ 4).
fn mul_cols_right(x: Raw, rows: usize, j: usize, w: usize, qm: &[[f64; 4]; 4]) {
    let mut buf = [0.0f64; 4];
    for r in 0..rows {
        for c in 0..w {
            let mut s = 0.0;
            for l in 0..w {
                s += x.get(r, j + l) * qm[l][c];
            }
            buf[c] = s;
        }
        for c in 0..w {
            x.set(r, j + c, buf[c]);
        }
    }
}
