//! Compile-and-run check of the faer 0.24 APIs the pamix core uses (migration cheat-sheet).
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{solve_lower_triangular_in_place, solve_upper_triangular_in_place};
use faer::prelude::*;
use faer::linalg::solvers::DenseSolveCore;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, Mat, Par, Scale, Side};

fn main() {
    let n = 6;
    let par = Par::rayon(2); // 0.20: Parallelism::Rayon(2); Par::Seq = Parallelism::None
    let a = Mat::<f64>::from_fn(n, n, |i, j| if i == j { 4.0 } else { 1.0 / (1.0 + (i + j) as f64) });
    let mut c = Mat::<f64>::zeros(n, n);
    // 0.20: matmul(c, a, b, None, 1.0, par)  → 0.24: matmul(c, Accum::Replace, a, b, 1.0, par)
    matmul(c.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, par);
    // 0.20: matmul(c, a, b, Some(1.0), -1.0, par) → Accum::Add, alpha -1
    matmul(c.as_mut(), Accum::Add, a.as_ref(), a.as_ref(), -1.0, par);
    triangular::matmul(
        c.as_mut(), BlockStructure::TriangularUpper, Accum::Replace,
        a.as_ref(), BlockStructure::Rectangular, a.as_ref().transpose(), BlockStructure::Rectangular,
        1.0, par,
    );
    let _x = &a * Scale(2.0); // 0.20: faer::scale(2.0)
    let _v = a[(1, 2)]; // 0.20: a.read(1, 2); a.write(i, j, v) → a[(i, j)] = v
    let llt = a.llt(Side::Lower).expect("spd"); // 0.20: a.cholesky(Side::Lower)
    let b = Mat::<f64>::from_fn(n, 2, |i, j| (i + j) as f64);
    let x = llt.solve(&b);
    let _l = llt.L(); // 0.20: compute_l()
    let evd = a.self_adjoint_eigen(Side::Lower).unwrap(); // 0.20: selfadjoint_eigendecomposition(Side::Lower)
    let (_u, _s) = (evd.U(), evd.S()); // 0.20: u(), s()
    let _sv = a.self_adjoint_eigenvalues(Side::Lower).unwrap(); // 0.20: selfadjoint_eigenvalues
    let _ev = a.eigenvalues().unwrap(); // 0.20: eigenvalues::<c64>() (now Result<Vec<Complex<f64>>>)
    let lu = a.partial_piv_lu();
    let _y = lu.solve(&b);
    let _inv = lu.inverse(); // DenseSolveCore
    let flu = a.full_piv_lu();
    let _z = flu.solve(&b);
    let qr = a.qr();
    let _r = qr.thin_R(); // 0.20: compute_thin_r()
    let svd = a.thin_svd().unwrap(); // 0.20: thin_svd() (infallible) → Result
    let _ = (svd.U(), svd.S(), svd.V());
    let mut rhs = b.clone();
    solve_upper_triangular_in_place(_r.as_ref().submatrix(0, 0, n, n), rhs.as_mut(), Par::Seq);
    solve_lower_triangular_in_place(_l, rhs.as_mut(), Par::Seq);
    let _nrm = a.norm_l2(); // Frobenius, same name
    // sparse Cholesky: SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &[Triplet::new(i, j, v)])
    let trips: Vec<Triplet<usize, usize, f64>> = (0..n)
        .flat_map(|i| {
            let mut v = vec![Triplet::new(i, i, 4.0)];
            if i + 1 < n {
                v.push(Triplet::new(i + 1, i, -1.0));
                v.push(Triplet::new(i, i + 1, -1.0));
            }
            v
        })
        .collect();
    let sp = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trips).unwrap();
    let spl = sp.sp_cholesky(Side::Lower).unwrap(); // same name as 0.20
    let xs = spl.solve(&b);
    println!("api check ok: |x|={:.3} |xs|={:.3}", x.norm_l2(), xs.norm_l2());
}
