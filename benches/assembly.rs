//! Criterion benches of the Hadamard assembly (paper Lemma 3): P, q and EᵀE.
//! Sizes are kept moderate so a run takes seconds; `benches/assembly_vs_numpy.py` runs the
//! 3,000-parameter, 2,000-state comparison against numpy.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use faer::Mat;

fn det(r: usize, c: usize, seed: u64) -> Mat<f64> {
    let mut x = seed;
    Mat::from_fn(r, c, |_, _| {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    })
}

fn bench(c: &mut Criterion) {
    let mut grp = c.benchmark_group("assembly");
    grp.sample_size(10);
    for &(nt, nz) in &[(300usize, 200usize), (900, 600)] {
        let nu = 6;
        let ahat = det(nu, nt, 1);
        let lam = det(nt, nz, 2);
        let w = det(nz, nz, 3);
        let y = &w * w.transpose();
        let r = Mat::<f64>::identity(nu, nu);
        let g = det(nu, nz, 4);
        grp.bench_with_input(BenchmarkId::new("power_qp", nt), &nt, |b, _| {
            b.iter(|| {
                pamix::assembly::power_qp(
                    ahat.as_ref(),
                    lam.as_ref(),
                    y.as_ref(),
                    r.as_ref(),
                    g.as_ref(),
                )
            })
        });
        // constraint Gram: terms over nq = nz/2 coordinates, B = first nu unit vectors, H = I
        let nq = nz / 2;
        let a = det(nq, nt, 5);
        let lr = det(nt, nz, 6);
        let ub = Mat::<f64>::from_fn(nq, nu, |i, j| if i == j { 1.0 } else { 0.0 });
        let vh = Mat::<f64>::identity(nz, nz);
        grp.bench_with_input(BenchmarkId::new("constraint_gram", nt), &nt, |b, _| {
            b.iter(|| {
                pamix::assembly::constraint_gram(
                    a.as_ref(),
                    lr.as_ref(),
                    ub.as_ref(),
                    Some(vh.as_ref()),
                )
            })
        });
    }
    grp.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
