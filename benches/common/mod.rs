//! pamix-bench: test matrices shared by the criterion benches and the phase-timing examples
//! (`cargo bench -p pamix-bench`, `cargo run --release -p pamix-bench --example …`).
#![allow(dead_code)]

use faer::Mat;
use rand::{Rng, SeedableRng};

/// Lightly damped fixed–free chain of `m` masses (2m states), masses and springs in [1, 2)
/// (seeded), modal damping ratio `zeta` in every mode — the Rust twin of
/// `pamix.models.chain_system`. Returns (A, Q) with Q = B Bᵀ, B = [0; M⁻¹].
pub fn chain(m: usize, zeta: f64, seed: u64) -> (Mat<f64>, Mat<f64>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mass: Vec<f64> = (0..m).map(|_| 1.0 + rng.gen::<f64>()).collect();
    let k: Vec<f64> = (0..m).map(|_| 1.0 + rng.gen::<f64>()).collect();
    let mut kk = Mat::<f64>::zeros(m, m);
    for i in 0..m {
        let right = if i + 1 < m { k[i + 1] } else { 0.0 };
        kk[(i, i)] = k[i] + right;
        if i + 1 < m {
            kk[(i, i + 1)] = -k[i + 1];
            kk[(i + 1, i)] = -k[i + 1];
        }
    }
    // modal damping D = M Φ diag(2ζω) Φᵀ M, Φ mass-normalised
    let mi: Vec<f64> = mass.iter().map(|v| 1.0 / v.sqrt()).collect();
    let ks = Mat::<f64>::from_fn(m, m, |i, j| mi[i] * kk[(i, j)] * mi[j]);
    let (w2, v) = pamix::structure::sym_eigen(ks.as_ref(), "K").expect("eigenvalues of K");
    let phi = Mat::<f64>::from_fn(m, m, |i, j| mi[i] * v[(i, j)]);
    let g = Mat::<f64>::from_fn(m, m, |i, j| {
        phi[(i, j)] * 2.0 * zeta * w2[j].max(0.0).sqrt()
    });
    let mphi = Mat::<f64>::from_fn(m, m, |i, j| mass[i] * phi[(i, j)]);
    let d = &g * mphi.transpose();
    let d = Mat::<f64>::from_fn(m, m, |i, j| mass[i] * d[(i, j)]);
    let n = 2 * m;
    let mut a = Mat::<f64>::zeros(n, n);
    for (i, mi) in mass.iter().enumerate() {
        a[(i, m + i)] = 1.0;
        for j in 0..m {
            a[(m + i, j)] = -kk[(i, j)] / mi;
            a[(m + i, m + j)] = -0.5 * (d[(i, j)] + d[(j, i)]) / mi;
        }
    }
    let mut q = Mat::<f64>::zeros(n, n);
    for (i, mi) in mass.iter().enumerate() {
        q[(m + i, m + i)] = 1.0 / (mi * mi);
    }
    (a, q)
}

/// Random non-normal stable matrix (uniform entries scaled by 1/√n, shifted by −2.5) and
/// an SPD right-hand side.
pub fn random_stable(n: usize, seed: u64) -> (Mat<f64>, Mat<f64>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let s = 3.4 / (n as f64).sqrt();
    let mut a = Mat::from_fn(n, n, |_, _| (rng.gen::<f64>() - 0.5) * s);
    for i in 0..n {
        a[(i, i)] -= 2.5;
    }
    let c = Mat::from_fn(n, n, |_, _| rng.gen::<f64>() - 0.5);
    let q = &c * c.transpose();
    (a, q)
}
