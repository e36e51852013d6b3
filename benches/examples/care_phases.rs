//! Phase timings of pamix's CARE solver on a damped chain (ζ = 2 %, 4 inputs, Q = I, R = I):
//!   cargo run --release -p pamix-bench --example care_phases -- 800
use faer::Mat;
use pamix_bench as common;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let (a, q0) = common::chain(n / 2, 0.02, 0);
    let m = n / 2;
    let inputs = 4;
    let b = Mat::<f64>::from_fn(n, inputs, |i, j| {
        let at = m + j * (m - 1) / (inputs - 1);
        if i == at {
            q0[(i, i)].sqrt()
        } else {
            0.0
        }
    });
    let q = Mat::<f64>::identity(n, n);
    let r = Mat::<f64>::identity(inputs, inputs);
    let g = &b * b.transpose();
    let t0 = Instant::now();
    let (p0, its) = pamix::riccati::care_sign(a.as_ref(), g.as_ref(), q.as_ref()).expect("sign");
    let t_sign = t0.elapsed().as_secs_f64();
    let res0 =
        pamix::riccati::care_residual(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), p0.as_ref())
            .expect("residual");
    let t0 = Instant::now();
    let s = pamix::riccati::care(
        a.as_ref(),
        b.as_ref(),
        q.as_ref(),
        r.as_ref(),
        None,
        1e-13,
        60,
    )
    .expect("care");
    let t_all = t0.elapsed().as_secs_f64();
    println!(
        "n={n}: sign function {t_sign:.3} s ({its} steps, residual {res0:.1e}) | care total {t_all:.3} s \
         ({} sign + {} Newton steps, residual {:.1e})",
        s.sign_iterations, s.iterations, s.residual
    );
}
