//! Deterministic test matrices: random stable, and a lightly damped mass–spring chain
//! (2 % modal damping) closed with a stabilising collocated velocity/position feedback.

use faer::{Mat, Side};

pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E3779B97F4A7C15) ^ 0xD1B54A32D192ED03)
    }
    pub fn next_u64(&mut self) -> u64 {
        // splitmix64
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// randn(n, n)/√n − 1.5 I (eigenvalues in a disc of radius ≈ 1 around −1.5).
pub fn random_stable(n: usize, seed: u64) -> Mat<f64> {
    let mut r = Rng::new(seed);
    let s = 1.0 / (n as f64).sqrt();
    Mat::from_fn(n, n, |i, j| r.normal() * s - if i == j { 1.5 } else { 0.0 })
}

pub fn random_matrix(n: usize, seed: u64) -> Mat<f64> {
    let mut r = Rng::new(seed);
    Mat::from_fn(n, n, |_, _| r.uniform() - 0.5)
}

/// Symmetric positive semidefinite Q = G Gᵀ / n, G n×n random.
pub fn random_spd(n: usize, seed: u64) -> Mat<f64> {
    let mut r = Rng::new(seed);
    let g = Mat::from_fn(n, n, |_, _| r.normal());
    let mut q = &g * g.transpose() * faer::Scale(1.0 / n as f64);
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (q[(i, j)] + q[(j, i)]);
            q[(i, j)] = v;
            q[(j, i)] = v;
        }
    }
    q
}

/// Chain of N = n/2 masses and springs (fixed at one end), 2 % modal damping, closed with
/// collocated feedback at a few masses: u = −g_v q̇_i − g_p q_i. State x = [q; q̇].
pub fn structural(n: usize, seed: u64) -> Mat<f64> {
    assert!(n % 2 == 0);
    let nq = n / 2;
    let mut r = Rng::new(seed);
    let m: Vec<f64> = (0..nq).map(|_| 0.5 + r.uniform()).collect();
    let ks: Vec<f64> = (0..nq).map(|_| 100.0 * (0.5 + r.uniform())).collect();
    // K tridiagonal: spring i between mass i-1 and i (spring 0 to the wall)
    let mut k = Mat::<f64>::zeros(nq, nq);
    for i in 0..nq {
        k[(i, i)] += ks[i];
        if i + 1 < nq {
            k[(i, i)] += ks[i + 1];
            k[(i, i + 1)] -= ks[i + 1];
            k[(i + 1, i)] -= ks[i + 1];
        }
    }
    // mass-normalised stiffness, modal damping 2 %
    let mh: Vec<f64> = m.iter().map(|x| x.sqrt()).collect();
    let kt = Mat::from_fn(nq, nq, |i, j| k[(i, j)] / (mh[i] * mh[j]));
    let evd = kt.self_adjoint_eigen(Side::Lower).expect("evd");
    let phi = evd.U();
    let w2 = evd.S();
    let zeta = 0.02;
    let dm = Mat::from_fn(nq, nq, |i, j| {
        if i == j { 2.0 * zeta * w2[i].max(0.0).sqrt() } else { 0.0 }
    });
    let dt = phi * &dm * phi.transpose();
    // A = [0 I; -M^-1 K, -M^-1 D] with K = Mh Kt Mh, D = Mh Dt Mh → M^-1 K = Mh^-1 Kt Mh
    let mut a = Mat::<f64>::zeros(n, n);
    for i in 0..nq {
        a[(i, nq + i)] = 1.0;
    }
    for i in 0..nq {
        for j in 0..nq {
            a[(nq + i, j)] = -kt[(i, j)] * mh[j] / mh[i];
            a[(nq + i, nq + j)] = -dt[(i, j)] * mh[j] / mh[i];
        }
    }
    // feedback at ~6 locations (non-collocated position term makes A non-normal)
    let nact = 6.min(nq);
    for a_i in 0..nact {
        let loc = (a_i * nq) / nact + nq / (2 * nact);
        let sens = (loc + 1).min(nq - 1);
        let gv = 2.0 * (0.5 + r.uniform());
        let gp = 5.0 * (0.5 + r.uniform());
        a[(nq + loc, nq + loc)] -= gv / m[loc];
        a[(nq + loc, sens)] -= gp / m[loc];
    }
    a
}
