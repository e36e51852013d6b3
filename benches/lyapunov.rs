//! Criterion benches of the Lyapunov solver (placeholder sizes until Bartels–Stewart lands).
use criterion::{criterion_group, criterion_main, Criterion};
use faer::Mat;

fn bench(c: &mut Criterion) {
    let n = 20;
    let a = Mat::<f64>::from_fn(n, n, |i, j| {
        if i == j {
            -2.0
        } else {
            1.0 / (1.0 + (i + 2 * j) as f64)
        }
    });
    let q = Mat::<f64>::identity(n, n);
    c.bench_function("lyap_kron_20", |b| {
        b.iter(|| pamix::lyapunov::lyap(a.as_ref(), q.as_ref()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
