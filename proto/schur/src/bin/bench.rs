//! bench gen <kind> <n> <seed> <dir>   — write A (and Q) as raw column-major f64
//! bench time <A> <Q> [reps]           — time own Schur and Lyapunov (JSON on stdout)
//! bench gemm <n> [reps]               — faer GEMM GFlop/s
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use schur_proto::lyap::{lyap_with_schur, residual, LyapTimes};
use schur_proto::matgen::*;
use schur_proto::multishift::QrParams;
use schur_proto::schur::real_schur_with;
use std::io::{Read, Write};
use std::time::Instant;

fn write_mat(path: &str, m: &Mat<f64>) {
    let mut f = std::fs::File::create(path).unwrap();
    let mut buf = Vec::with_capacity(m.nrows() * m.ncols() * 8);
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            buf.extend_from_slice(&m[(i, j)].to_le_bytes());
        }
    }
    f.write_all(&buf).unwrap();
}
fn read_mat(path: &str) -> Mat<f64> {
    let mut f = std::fs::File::open(path).unwrap();
    let mut buf = Vec::new();
    f.read_to_end(&mut buf).unwrap();
    let len = buf.len() / 8;
    let n = (len as f64).sqrt().round() as usize;
    assert_eq!(n * n, len);
    Mat::from_fn(n, n, |i, j| {
        let k = (i + j * n) * 8;
        f64::from_le_bytes(buf[k..k + 8].try_into().unwrap())
    })
}

fn cpu_ns() -> f64 {
    // on-CPU time of this thread (ns): robust against other processes' load for 1-thread runs
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|x| x.parse::<f64>().ok()))
        .unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let nthreads: usize = std::env::var("BENCH_THREADS").ok().and_then(|s| s.parse().ok()).unwrap_or(2);
    let par = if nthreads > 1 { Par::rayon(nthreads) } else { Par::Seq };
    let params = QrParams {
        ns_override: std::env::var("NS").ok().and_then(|s| s.parse().ok()).unwrap_or(0),
        nw_override: std::env::var("NW").ok().and_then(|s| s.parse().ok()).unwrap_or(0),
    };
    match args[1].as_str() {
        "gen" => {
            let kind = &args[2];
            let n: usize = args[3].parse().unwrap();
            let seed: u64 = args[4].parse().unwrap();
            let dir = &args[5];
            let a = match kind.as_str() {
                "structural" => structural(n, seed),
                "random" => random_stable(n, seed),
                _ => panic!("kind"),
            };
            let q = random_spd(n, seed + 1000);
            write_mat(&format!("{dir}/A_{kind}_{n}.f64"), &a);
            write_mat(&format!("{dir}/Q_{kind}_{n}.f64"), &q);
        }
        "time" => {
            let a = read_mat(&args[2]);
            let q = read_mat(&args[3]);
            let reps: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(1);
            let lyap_too = std::env::var("NO_LYAP").is_err();
            for _ in 0..reps {
                let c0 = cpu_ns();
                let t0 = Instant::now();
                let (s, st) = real_schur_with(a.as_ref(), par, params).expect("schur");
                let t_schur = t0.elapsed().as_secs_f64();
                let cpu = (cpu_ns() - c0) * 1e-9;
                let mut lt = LyapTimes::default();
                let mut res = f64::NAN;
                let mut t_lyap = f64::NAN;
                if std::env::var("CHECK").is_ok() {
                    let n = a.nrows();
                    let mut zt = Mat::<f64>::zeros(n, n);
                    matmul(zt.as_mut(), Accum::Replace, s.z.as_ref(), s.t.as_ref(), 1.0, par);
                    let mut rec = a.clone();
                    matmul(rec.as_mut(), Accum::Add, zt.as_ref(), s.z.as_ref().transpose(), -1.0, par);
                    let mut ztz = Mat::<f64>::identity(n, n);
                    matmul(ztz.as_mut(), Accum::Add, s.z.as_ref().transpose(), s.z.as_ref(), -1.0, par);
                    let mut bad = 0usize;
                    let mut k = 0;
                    while k < n {
                        for i in k + 2..n {
                            if s.t[(i, k)] != 0.0 { bad += 1; }
                        }
                        if k + 1 < n && s.t[(k + 1, k)] != 0.0 {
                            if k + 2 < n && s.t[(k + 2, k + 1)] != 0.0 { bad += 1; }
                            if s.t[(k, k)] != s.t[(k + 1, k + 1)] || s.t[(k, k + 1)] * s.t[(k + 1, k)] >= 0.0 { bad += 1; }
                            k += 2;
                        } else {
                            k += 1;
                        }
                    }
                    eprintln!("check n={n}: |A-ZTZ'|/|A| = {:.2e}, |Z'Z-I| = {:.2e}, non-standard blocks/entries: {bad}", rec.norm_l2() / a.norm_l2(), ztz.norm_l2());
                }
                let mut lyap_cpu = f64::NAN;
                if lyap_too {
                    let t1 = Instant::now();
                    let x = lyap_with_schur(&s, a.norm_l2(), q.as_ref(), par, &mut lt).expect("lyap");
                    t_lyap = t_schur + t1.elapsed().as_secs_f64();
                    lyap_cpu = (cpu_ns() - c0) * 1e-9;
                    res = residual(a.as_ref(), x.as_ref(), q.as_ref(), par);
                }
                println!(
                    "{{\"n\": {}, \"cpu\": {:.4}, \"lyap_cpu\": {:.4}, \"schur\": {:.4}, \"lyap\": {:.4}, \"hess\": {:.4}, \"qr\": {:.4}, \"sweep_local\": {:.4}, \"sweep_gemm\": {:.4}, \"aed_local\": {:.4}, \"aed_gemm\": {:.4}, \"small\": {:.4}, \"sweeps\": {}, \"aeds\": {}, \"top_sweeps\": {}, \"top_shifts\": {}, \"top_aeds\": {}, \"top_aed_defl\": {}, \"form_z\": {:.4}, \"transform\": {:.4}, \"solve\": {:.4}, \"back\": {:.4}, \"residual\": {:.3e}}}",
                    a.nrows(), cpu, lyap_cpu, t_schur, t_lyap, st.hessenberg, st.qr, st.sweep_local, st.sweep_gemm, st.aed_local, st.aed_gemm, st.small, st.sweeps, st.aeds, st.top_sweeps, st.top_shifts, st.top_aeds, st.top_aed_defl, st.form_z_s, lt.transform, lt.solve, lt.back, res
                );
            }
        }
        "gemm" => {
            let n: usize = args[2].parse().unwrap();
            let reps: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
            let a = random_matrix(n, 1);
            let b = random_matrix(n, 2);
            let mut c = Mat::<f64>::zeros(n, n);
            let mut best = f64::INFINITY;
            for _ in 0..reps {
                let t0 = Instant::now();
                matmul(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref(), 1.0, par);
                best = best.min(t0.elapsed().as_secs_f64());
            }
            println!("{{\"n\": {n}, \"gemm_s\": {best:.4}, \"gflops\": {:.1}}}", 2.0 * (n as f64).powi(3) / best / 1e9);
        }
        "parts" => {
            // hessenberg alone, and the GEMM shapes of the sweep window updates
            let n: usize = args[2].parse().unwrap();
            let w: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(200);
            let a = read_mat(&format!("/tmp/sp/A_structural_{n}.f64"));
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let t0 = schur_proto::multishift::now();
                let _ = schur_proto::schur::hessenberg(a.as_ref(), par);
                best = best.min(schur_proto::multishift::now() - t0);
            }
            println!("{{\"n\": {n}, \"hessenberg+Q\": {best:.4}}}");
            let u = random_matrix(w, 3);
            let x = random_matrix(n, 4);
            let xs = x.as_ref().submatrix(0, 0, w, n);
            let mut c = Mat::<f64>::zeros(w, n);
            let mut best1 = f64::INFINITY;
            for _ in 0..5 {
                let t0 = Instant::now();
                matmul(c.as_mut(), Accum::Replace, u.as_ref().transpose(), xs, 1.0, par);
                best1 = best1.min(t0.elapsed().as_secs_f64());
            }
            let xs2 = x.as_ref().submatrix(0, 0, n, w);
            let mut c2 = Mat::<f64>::zeros(n, w);
            let mut best2 = f64::INFINITY;
            for _ in 0..5 {
                let t0 = Instant::now();
                matmul(c2.as_mut(), Accum::Replace, xs2, u.as_ref(), 1.0, par);
                best2 = best2.min(t0.elapsed().as_secs_f64());
            }
            let f = 2.0 * (w * w * n) as f64 / 1e9;
            println!("{{\"UtX_gflops\": {:.1}, \"XU_gflops\": {:.1}}}", f / best1, f / best2);
        }
        _ => panic!("usage"),
    }
}
