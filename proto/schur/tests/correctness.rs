use faer::prelude::*;
use faer::{Mat, MatRef, Par};
use schur_proto::lyap::{lyap, residual};
use schur_proto::matgen::*;
use schur_proto::schur::real_schur;
use schur_proto::small::{lanv2, quasi_eigs, Raw};

fn check_schur(a: MatRef<'_, f64>, label: &str) -> (f64, f64, f64) {
    let n = a.nrows();
    let par = Par::rayon(2);
    let (s, _) = real_schur(a, par).expect("converged");
    let (t, z) = (&s.t, &s.z);
    let rec = z * t * z.transpose();
    let err = (&rec - a).norm_l2() / a.norm_l2();
    let orth = (z.transpose() * z - Mat::<f64>::identity(n, n)).norm_l2();
    // quasi-triangular with standardised blocks
    let mut k = 0;
    while k < n {
        for i in k + 2..n {
            assert_eq!(t[(i, k)], 0.0, "{label}: below subdiagonal at ({i},{k})");
        }
        if k + 1 < n && t[(k + 1, k)] != 0.0 {
            assert!(k + 2 >= n || t[(k + 2, k + 1)] == 0.0, "{label}: 3×3 block at {k}");
            assert_eq!(t[(k, k)], t[(k + 1, k + 1)], "{label}: 2×2 block at {k} not standardised (diag)");
            assert!(t[(k, k + 1)] * t[(k + 1, k)] < 0.0, "{label}: 2×2 block at {k} has real eigenvalues");
            k += 2;
        } else {
            k += 1;
        }
    }
    // eigenvalues against faer's
    let mut tt = t.clone();
    let (mut re, mut im) = (Vec::new(), Vec::new());
    quasi_eigs(Raw::new(tt.as_mut()), 0, n, &mut re, &mut im);
    let ev = a.eigenvalues().expect("faer eigenvalues");
    let mut used = vec![false; n];
    let mut emax = 0.0f64;
    for i in 0..n {
        let mut best = (f64::INFINITY, 0);
        for (j, e) in ev.iter().enumerate() {
            if !used[j] {
                let d = (e.re - re[i]).hypot(e.im - im[i]);
                if d < best.0 {
                    best = (d, j);
                }
            }
        }
        used[best.1] = true;
        emax = emax.max(best.0);
    }
    let erel = emax / a.norm_l2();
    println!("{label}: n={n} ‖A−ZTZᵀ‖/‖A‖={err:.2e} ‖ZᵀZ−I‖={orth:.2e} max|λ−λ_faer|/‖A‖={erel:.2e}");
    assert!(err <= 1e-14 * n as f64, "{label}: reconstruction {err}");
    assert!(orth <= 1e-14 * n as f64, "{label}: orthogonality {orth}");
    assert!(erel <= 1e-10, "{label}: eigenvalues {erel}");
    (err, orth, erel)
}

#[test]
fn lanv2_standardises() {
    let mut r = Rng::new(3);
    for _ in 0..10000 {
        let (a, b, c, d) = (r.normal(), r.normal(), r.normal(), r.normal());
        let (aa, bb, cc, dd, _, _, _, _, cs, sn) = lanv2(a, b, c, d);
        let q = [[cs, -sn], [sn, cs]];
        let m = [[aa, bb], [cc, dd]];
        // Q M Qᵀ == [a b; c d]
        let mut rec = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..2 {
                    for l in 0..2 {
                        rec[i][j] += q[i][k] * m[k][l] * q[j][l];
                    }
                }
            }
        }
        let e = (rec[0][0] - a).abs() + (rec[0][1] - b).abs() + (rec[1][0] - c).abs() + (rec[1][1] - d).abs();
        assert!(e < 1e-14 * (1.0 + a.abs() + b.abs() + c.abs() + d.abs()), "lanv2 rec {e}");
        assert!(cc == 0.0 || (aa == dd && bb * cc < 0.0));
    }
}

#[test]
fn schur_random() {
    for (n, seed) in [(1, 1), (2, 2), (3, 3), (5, 4), (10, 5), (40, 6), (74, 7), (75, 8), (76, 9), (100, 10), (150, 11), (300, 12), (600, 13)] {
        check_schur(random_matrix(n, seed).as_ref(), "random");
    }
}

#[test]
fn schur_structural() {
    for (n, seed) in [(20, 1), (100, 2), (200, 3), (400, 4), (800, 5)] {
        check_schur(structural(n, seed).as_ref(), "structural");
    }
}

#[test]
fn schur_special() {
    // already triangular, identity, zero, Jordan-like, companion-ish
    let n = 120;
    let mut u = random_matrix(n, 1);
    for j in 0..n {
        for i in j + 1..n {
            u[(i, j)] = 0.0;
        }
    }
    check_schur(u.as_ref(), "triangular");
    check_schur(Mat::<f64>::identity(n, n).as_ref(), "identity");
    let mut jd = Mat::<f64>::zeros(n, n);
    for i in 0..n - 1 {
        jd[(i, i + 1)] = 1.0;
        jd[(i + 1, i)] = 1.0; // symmetric tridiagonal: well-conditioned eigenvalues
    }
    check_schur(jd.as_ref(), "tridiagonal");
    // rotation blocks (many complex pairs of equal modulus)
    let mut rb = Mat::<f64>::zeros(n, n);
    for k in (0..n).step_by(2) {
        rb[(k, k + 1)] = 1.0;
        rb[(k + 1, k)] = -1.0;
    }
    let q = real_schur(random_matrix(n, 9).as_ref(), Par::Seq).unwrap().0.z;
    let a = &q * &rb * q.transpose();
    check_schur(a.as_ref(), "rotations");
}

#[test]
fn schur_deterministic() {
    let a = structural(400, 7);
    let s1 = real_schur(a.as_ref(), Par::rayon(2)).unwrap().0;
    let s2 = real_schur(a.as_ref(), Par::rayon(2)).unwrap().0;
    assert!(s1.t == s2.t && s1.z == s2.z, "run-to-run results differ");
}

#[test]
fn lyapunov_residuals() {
    let par = Par::rayon(2);
    for (n, seed) in [(10, 1), (60, 2), (200, 3), (500, 4)] {
        let a = random_stable(n, seed);
        let q = random_spd(n, seed + 100);
        let (x, _) = lyap(a.as_ref(), q.as_ref(), par).unwrap();
        let r = residual(a.as_ref(), x.as_ref(), q.as_ref(), par);
        println!("lyap random stable n={n}: rel residual {r:.2e}");
        assert!(r <= 1e-12);
    }
    for (n, seed) in [(20, 1), (100, 2), (400, 3), (800, 4)] {
        let a = structural(n, seed);
        let q = random_spd(n, seed + 100);
        let (x, _) = lyap(a.as_ref(), q.as_ref(), par).unwrap();
        let r = residual(a.as_ref(), x.as_ref(), q.as_ref(), par);
        println!("lyap structural n={n}: rel residual {r:.2e}");
        assert!(r <= 1e-12);
    }
}
