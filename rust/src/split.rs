//! Large matrix products split over two rayon tasks, each product on one thread.
//!
//! faer splits one product over threads itself; for the large products of the Lyapunov
//! solve, two halves of the destination computed by two single-threaded products ran
//! faster on a 2-core AMD EPYC (about 7 % in f64 and 10 % in f32 at 6,000 × 6,000), and
//! inside the task-parallel triangular solves (`sylvester.rs`) a thread whose half is done
//! takes other tasks. The split is fixed (not timed), so results do not depend on
//! scheduling.

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::reborrow::ReborrowMut;
use faer::traits::ComplexField;
use faer::{Accum, MatMut, MatRef, Par};

/// Multiply–adds of a product below which it is not split (nor run on several threads).
pub(crate) const SPLIT_MIN_WORK: usize = 1 << 21;

/// `dst ← beta·dst + alpha · a b`: the columns of `dst` in two halves on two tasks when `par`
/// has more than one thread and the product has at least [`SPLIT_MIN_WORK`] multiply–adds;
/// otherwise one product (on one thread below that work).
pub(crate) fn matmul_halves<T: ComplexField + Copy>(
    dst: MatMut<'_, T>,
    beta: Accum,
    a: MatRef<'_, T>,
    b: MatRef<'_, T>,
    alpha: T,
    par: Par,
) {
    let work = dst.nrows() * dst.ncols() * a.ncols();
    if work < SPLIT_MIN_WORK {
        matmul(dst, beta, a, b, alpha, Par::Seq);
    } else if par.degree() > 1 && dst.ncols() >= 2 {
        let h = dst.ncols() / 2;
        let (d0, d1) = dst.split_at_col_mut(h);
        let (b0, b1) = b.split_at_col(h);
        rayon::join(
            || matmul(d0, beta, a, b0, alpha, Par::Seq),
            || matmul(d1, beta, a, b1, alpha, Par::Seq),
        );
    } else {
        matmul(dst, beta, a, b, alpha, par);
    }
}

/// The upper triangle (diagonal included) of `dst ← beta·dst + alpha · a b` for square
/// `dst`. On two tasks the columns split at k/√2, where both parts have the same work: the
/// triangle dst[0..c, 0..c] on one, the remaining columns (a rectangle above a triangle) on
/// the other.
pub(crate) fn upper_product<T: ComplexField + Copy>(
    dst: MatMut<'_, T>,
    beta: Accum,
    a: MatRef<'_, T>,
    b: MatRef<'_, T>,
    alpha: T,
    par: Par,
) {
    let k = dst.nrows();
    let work = k * k * a.ncols() / 2;
    if par.degree() < 2 || work < 2 * SPLIT_MIN_WORK || k < 2 {
        let par = if work < SPLIT_MIN_WORK { Par::Seq } else { par };
        upper_triangle(dst, beta, a, b, alpha, par);
        return;
    }
    let c = (((k as f64) * std::f64::consts::FRAC_1_SQRT_2).round() as usize).clamp(1, k - 1);
    let (d00, mut d01, _, d11) = dst.split_at_mut(c, c);
    let (a0, a1) = a.split_at_row(c);
    let (b0, b1) = b.split_at_col(c);
    rayon::join(
        || upper_triangle(d00, beta, a0, b0, alpha, Par::Seq),
        || {
            matmul(d01.rb_mut(), beta, a0, b1, alpha, Par::Seq);
            upper_triangle(d11, beta, a1, b1, alpha, Par::Seq);
        },
    );
}

fn upper_triangle<T: ComplexField + Copy>(
    dst: MatMut<'_, T>,
    beta: Accum,
    a: MatRef<'_, T>,
    b: MatRef<'_, T>,
    alpha: T,
    par: Par,
) {
    triangular::matmul(
        dst,
        BlockStructure::TriangularUpper,
        beta,
        a,
        BlockStructure::Rectangular,
        b,
        BlockStructure::Rectangular,
        alpha,
        par,
    );
}
