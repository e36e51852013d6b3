//! Real Schur factorisation  A = Z T Zᵀ  (T upper quasi-triangular, Z orthogonal).
//!
//! Built on faer 0.20's public kernels: blocked Householder Hessenberg reduction
//! (`linalg::evd::hessenberg`) and the small-bulge multishift QR with aggressive early
//! deflation (`linalg::evd::hessenberg_real_evd::multishift_qr`).

use crate::error::{Error, Result};
use faer::dyn_stack::{GlobalPodBuffer, PodStack, StackReq};
use faer::linalg::evd::hessenberg::{make_hessenberg_in_place, make_hessenberg_in_place_req};
use faer::linalg::evd::hessenberg_cplx_evd::multishift_qr_req;
use faer::linalg::evd::hessenberg_real_evd::multishift_qr;
use faer::linalg::evd::EvdParams;
use faer::linalg::householder::{
    apply_block_householder_sequence_on_the_right_in_place_req,
    apply_block_householder_sequence_on_the_right_in_place_with_conj,
};
use faer::linalg::qr::no_pivoting::compute::recommended_blocksize;
use faer::linalg::temp_mat_req;
use faer::{Col, Conj, Mat, MatRef, Parallelism};

/// A real Schur factorisation `A = Z T Zᵀ`.
///
/// `t` is upper quasi-triangular: exactly zero below the first subdiagonal, and its
/// subdiagonal is non-zero only at the first row of a 2×2 diagonal block; two 2×2
/// blocks never overlap (checked). `blocks` lists the diagonal blocks as `(start, size)`.
#[derive(Debug, Clone)]
pub struct RealSchur {
    pub t: Mat<f64>,
    pub z: Mat<f64>,
    pub blocks: Vec<(usize, usize)>,
}

/// Largest real part of the eigenvalues of `a` (faer's eigenvalue solver; no Schur vectors).
pub fn spectral_abscissa(a: MatRef<'_, f64>) -> f64 {
    a.eigenvalues::<faer::complex_native::c64>()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

impl RealSchur {
    /// Largest real part of the eigenvalues (the spectral abscissa), from the diagonal blocks.
    pub fn max_re_eig(&self) -> f64 {
        let t = &self.t;
        self.blocks
            .iter()
            .map(|&(k, size)| {
                if size == 1 {
                    t[(k, k)]
                } else {
                    let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
                    let disc = 0.25 * (a - d) * (a - d) + b * c;
                    0.5 * (a + d) + if disc > 0.0 { disc.sqrt() } else { 0.0 }
                }
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Diagonal blocks `(start, size)` (size 1 or 2) of an upper quasi-triangular matrix,
/// read from its subdiagonal. Errors if two non-zero subdiagonal entries are adjacent
/// (a 3×3 unreduced block: the QR iteration did not finish).
pub fn quasi_blocks(t: MatRef<'_, f64>) -> Result<Vec<(usize, usize)>> {
    let n = t.nrows();
    let mut blocks = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        if k + 1 < n && t.read(k + 1, k) != 0.0 {
            if k + 2 < n && t.read(k + 2, k + 1) != 0.0 {
                return Err(Error::numerical(format!(
                    "A: real Schur form has an unreduced block at rows {k}..{} (QR iteration incomplete)",
                    k + 2
                )));
            }
            blocks.push((k, 2));
            k += 2;
        } else {
            blocks.push((k, 1));
            k += 1;
        }
    }
    Ok(blocks)
}

/// Compute the real Schur factorisation of a finite square matrix.
///
/// Errors: `Convergence` if the QR iteration fails to converge (faer's iteration limit).
pub fn real_schur(a: MatRef<'_, f64>, par: Parallelism) -> Result<RealSchur> {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    if n <= 1 {
        return Ok(RealSchur {
            t: a.to_owned(),
            z: Mat::identity(n, n),
            blocks: (0..n).map(|k| (k, 1)).collect(),
        });
    }
    let params = EvdParams::default();
    let bs = recommended_blocksize::<f64>(n - 1, n - 1);
    let req = || -> std::result::Result<StackReq, faer::dyn_stack::SizeOverflow> {
        StackReq::try_any_of([
            StackReq::try_all_of([
                temp_mat_req::<f64>(bs, n - 1)?,
                StackReq::try_any_of([
                    make_hessenberg_in_place_req::<f64>(n, bs, par)?,
                    apply_block_householder_sequence_on_the_right_in_place_req::<f64>(
                        n - 1,
                        bs,
                        n,
                    )?,
                ])?,
            ])?,
            multishift_qr_req::<f64>(n, n, true, true, par, params)?,
        ])
    };
    let req = req().map_err(|_| Error::numerical("A: workspace size overflow in Schur"))?;
    let mut buf = GlobalPodBuffer::new(req);
    let stack = PodStack::new(&mut buf);

    let mut h = a.to_owned();
    let mut z = Mat::<f64>::identity(n, n);
    {
        let mut hh = Mat::<f64>::zeros(bs, n - 1);
        make_hessenberg_in_place(h.as_mut(), hh.as_mut().transpose_mut(), par, stack);
        apply_block_householder_sequence_on_the_right_in_place_with_conj(
            h.as_ref().submatrix(1, 0, n - 1, n - 1),
            hh.as_ref(),
            Conj::No,
            z.as_mut().submatrix_mut(1, 1, n - 1, n - 1),
            par,
            stack,
        );
    }
    for j in 0..n {
        for i in j + 2..n {
            h.write(i, j, 0.0);
        }
    }
    let mut w_re = Col::<f64>::zeros(n);
    let mut w_im = Col::<f64>::zeros(n);
    let (info, _, _) = multishift_qr(
        true,
        h.as_mut(),
        Some(z.as_mut()),
        w_re.as_mut(),
        w_im.as_mut(),
        0,
        n,
        f64::EPSILON,
        f64::MIN_POSITIVE,
        par,
        stack,
        params,
    );
    if info != 0 {
        return Err(Error::convergence(format!(
            "A: the QR iteration for the real Schur form did not converge (info = {info})"
        )));
    }
    // multishift_qr uses the part below the subdiagonal as workspace: clear it.
    for j in 0..n {
        for i in j + 2..n {
            h.write(i, j, 0.0);
        }
    }
    let blocks = quasi_blocks(h.as_ref())?;
    Ok(RealSchur { t: h, z, blocks })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    fn rand_mat(n: usize, seed: u64) -> Mat<f64> {
        let mut rng = TestRng::seed_from_u64(seed);
        Mat::from_fn(n, n, |_, _| rng.gen::<f64>() - 0.5)
    }

    #[test]
    fn schur_reconstructs() {
        for (n, seed) in [(2, 1), (3, 2), (10, 3), (40, 4), (150, 5), (300, 6)] {
            let a = rand_mat(n, seed);
            let s = real_schur(a.as_ref(), Parallelism::None).unwrap();
            let rec = &s.z * &s.t * s.z.transpose();
            let err = (&rec - &a).norm_l2() / a.norm_l2();
            assert!(err < 1e-14 * n as f64, "n={n} err={err}");
            let orth = (s.z.transpose() * &s.z - Mat::<f64>::identity(n, n)).norm_l2();
            assert!(orth < 1e-14 * n as f64, "n={n} orth={orth}");
            let covered: usize = s.blocks.iter().map(|b| b.1).sum();
            assert_eq!(covered, n);
        }
    }
}
