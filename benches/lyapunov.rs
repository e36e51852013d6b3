//! Criterion benches of `pamix::lyapunov::lyap` and of pamix's real Schur form alone
//! (`pamix::schur::real_schur`) on lightly damped chains (ζ = 0.5 %) of 100 … 2,000 states,
//! and a phase breakdown (Schur, C = UᵀQU, quasi-triangular solve, X = UYUᵀ) at 1,000
//! states. The comparison with LAPACK, scipy and SLICOT in one process is
//! `python benches/lyapunov_vs_peers.py`.
//!
//!     cargo bench -p pamix-bench --bench lyapunov                 # all sizes (2,000 states: 10 samples)
//!     cargo bench -p pamix-bench --bench lyapunov -- lyap/500     # one size
//!     cargo bench -p pamix-bench --bench lyapunov -- schur/       # the Schur form alone
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat};
use std::time::Duration;

use pamix_bench as common;

/// Fewer, longer samples for the large sizes (seconds at 1,000 and at 2,000 states).
fn sample_plan(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
    secs_1000: u64,
    secs_2000: u64,
) {
    if n >= 1000 {
        g.sample_size(10);
        g.measurement_time(Duration::from_secs(if n >= 2000 {
            secs_2000
        } else {
            secs_1000
        }));
    } else {
        g.sample_size(20);
        g.measurement_time(Duration::from_secs(5));
    }
}

fn bench_sizes(c: &mut Criterion) {
    let mut g = c.benchmark_group("lyap");
    for n in [100usize, 200, 500, 1000, 2000] {
        let (a, q) = common::chain(n / 2, 0.005, 0);
        sample_plan(&mut g, n, 20, 60);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| pamix::lyapunov::lyap(a.as_ref(), q.as_ref()).expect("lyap"))
        });
    }
    g.finish();
}

fn bench_schur(c: &mut Criterion) {
    let par = pamix::lyapunov::default_parallelism();
    let mut g = c.benchmark_group("schur");
    for n in [100usize, 500, 1000, 2000] {
        let (a, _) = common::chain(n / 2, 0.005, 0);
        sample_plan(&mut g, n, 15, 45);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| pamix::schur::real_schur(a.as_ref(), par).expect("schur"))
        });
    }
    g.finish();
}

fn bench_phases(c: &mut Criterion) {
    let n = 1000;
    let (a, q) = common::chain(n / 2, 0.005, 0);
    let par = pamix::lyapunov::default_parallelism();
    let mut g = c.benchmark_group("lyap_phases_1000");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(15));
    g.bench_function("schur", |b| {
        b.iter(|| pamix::schur::real_schur(a.as_ref(), par).expect("schur"))
    });
    let s = pamix::schur::real_schur(a.as_ref(), par).expect("schur");
    g.bench_function("gemm_nxn", |b| {
        let mut w = Mat::<f64>::zeros(n, n);
        b.iter(|| {
            matmul(
                w.as_mut(),
                Accum::Replace,
                q.as_ref(),
                s.z.as_ref(),
                1.0,
                par,
            )
        })
    });
    let mut w = Mat::<f64>::zeros(n, n);
    matmul(
        w.as_mut(),
        Accum::Replace,
        q.as_ref(),
        s.z.as_ref(),
        1.0,
        par,
    );
    let mut rhs = Mat::<f64>::zeros(n, n);
    matmul(
        rhs.as_mut(),
        Accum::Replace,
        s.z.transpose(),
        w.as_ref(),
        -1.0,
        par,
    );
    g.bench_function("triangular_solve", |b| {
        b.iter(|| {
            pamix::sylvester::lyap_quasi_triangular(s.t.as_ref(), rhs.as_ref()).expect("solve")
        })
    });
    g.finish();
}

criterion_group!(benches, bench_sizes, bench_schur, bench_phases);
criterion_main!(benches);
