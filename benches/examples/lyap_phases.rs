//! Phase timings of `pamix::lyapunov::lyap_with`:  cargo run --release -p pamix-bench --example lyap_phases -- 2000 [chain|random] [reps]
use pamix_bench as common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let model = args.get(2).map_or("chain", |s| s.as_str());
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let (a, q) = if model == "random" {
        common::random_stable(n, 1)
    } else {
        common::chain(n / 2, 0.005, 0)
    };
    let opts = pamix::lyapunov::LyapOptions::default();
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let (x, info) = pamix::lyapunov::lyap_with(a.as_ref(), q.as_ref(), &opts).expect("lyap");
        let total = t0.elapsed().as_secs_f64();
        let asym = (&x - x.transpose()).norm_l2() / x.norm_l2();
        println!(
            "n={n} {model}: total {total:.3} s | schur {:.3} transform {:.3} solve {:.3} back {:.3} residual-check {:.3} | residual {:.2e} asym {asym:.1e} cond>= {:.1e}",
            info.t_schur, info.t_transform, info.t_solve, info.t_back, info.t_residual, info.residual, info.cond_lower
        );
    }
}
