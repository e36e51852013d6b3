//! Eigenvalues without vectors of a lightly damped chain's state matrix (n states), one
//! thread: the core's Hessenberg + multishift QR against faer's eigenvalue solver:
//!   cargo run --release -p pamix-bench --example spectra -- 432 [repetitions]
use faer::{Mat, Par};
use pamix_bench as common;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(432);
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let (a, _) = common::chain(n / 2, 0.02, 0);
    let time = |f: &dyn Fn() -> f64| {
        let t0 = Instant::now();
        let mut v = 0.0;
        for _ in 0..reps {
            v = f();
        }
        (t0.elapsed().as_secs_f64() / reps as f64, v)
    };
    let (t_own, s_own) = time(&|| pamix::analysis::stability_margin(a.as_ref(), Par::Seq).unwrap());
    let (t_hess, _) = time(&|| {
        let (h, _) = pamix::schur::hessenberg(a.as_ref(), Par::Seq);
        h[(0, 0)]
    });
    faer::set_global_parallelism(Par::Seq);
    let (t_faer, s_faer) = time(&|| {
        let ev = Mat::eigenvalues(&a).unwrap();
        ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
    });
    println!(
        "n={n}: own {t_own:.4} s (Hessenberg+Q {t_hess:.4} s), faer {t_faer:.4} s; margins {s_own:.3e} {s_faer:.3e}"
    );
}
