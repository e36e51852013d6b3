//! The nondimensional frame in which every decision of the pipeline is made.
//!
//! The passive force map F = Σ_t w_t a_t l_tᵀ (n_q × 2n_q) maps positions and
//! velocities to forces: its rows carry the units of the coordinates' forces (force, moment),
//! its two column blocks force/length and force·time/length. No single Frobenius scale of F
//! is meaningful in SI units, where ω ~ 10³–10⁴ rad/s makes the velocity block ~ζ/ω of the
//! position block. pamix therefore takes every decision — the rank of the closed-loop
//! constraint, the QP's stopping tests, the self-check — in the frame
//!
//! ```text
//!   q̃ = S q,  t̃ = ω_c t,   S = diag(√M_ii),   ω_c² = ‖S A_q S⁻¹‖_F / √n_q,
//!   F̃ = S⁻¹ F T_x⁻¹ / ω_c²,  T_x = diag(S, S/ω_c)   (x̃ = T_x x),
//! ```
//!
//! where A_q = M⁻¹(B G H − [K D])_q is the position block of the ideal closed loop's
//! acceleration map (non-singular because that loop is asymptotically stable). In this frame
//! M̃ has unit diagonal and the closed loop's frequencies are O(1), so F̃'s entries are
//! dimensionless and its position and velocity blocks are comparable. The frame is exactly
//! invariant to the units of mass, of time and of each coordinate (any diagonal rescaling),
//! and to a rescaling of the whole problem.
//!
//! Design variables are scaled by σ_j = 1/‖F̃_j‖_F, the change of variable j that moves the
//! nondimensional force map by one unit (ĝ_j = g_j/σ_j). σ_j carries exactly the units of
//! g_j, so the scaled QP (P̂ = ΣPΣ/U0, q̂ = Σq/U0, bounds /σ) and the scaled constraint Gram
//! (ÊᵀÊ = Σ EᵀE Σ, unit force scale) are dimensionless and invariant to the units of each
//! element kind, of length and of time. Every solver (exact, Algorithms 1 and 2) runs on it.

#![allow(clippy::needless_range_loop)] // index loops over matrix rows read best here

use super::rows::RowOp;
use crate::assembly::Linking;
use crate::structure::Terms;
use faer::{Mat, MatRef};

/// The scales of the nondimensional frame (module docs).
#[derive(Debug, Clone)]
pub struct Scales {
    /// S_i = √M_ii (units of √mass per coordinate).
    pub coord: Vec<f64>,
    /// ω_c, the characteristic frequency of the ideal closed loop (rad per unit of time).
    pub omega: f64,
    /// σ_j = 1/‖F̃_j‖_F, one per design variable (units of that variable).
    pub var: Vec<f64>,
}

impl Scales {
    /// S and ω_c from the mass matrix and the ideal acceleration map acc (n_q × 2n_q).
    pub fn frame(m: MatRef<'_, f64>, acc: MatRef<'_, f64>) -> (Vec<f64>, f64) {
        let nq = m.nrows();
        let s: Vec<f64> = (0..nq).map(|i| m[(i, i)].max(0.0).sqrt()).collect();
        let mut f2 = 0.0;
        for j in 0..nq {
            for i in 0..nq {
                let v = s[i] * acc[(i, j)] / s[j];
                f2 += v * v;
            }
        }
        let w2 = f2.sqrt() / (nq as f64).sqrt();
        let omega = if w2.is_finite() && w2 > 0.0 {
            w2.sqrt()
        } else {
            1.0
        };
        (s, omega)
    }

    /// Factor c_j with l̃_j = l_j c_j for a row vector l over the state x (module docs):
    /// 1/(S_j ω_c²) on positions, 1/(S_j ω_c) on velocities.
    pub fn state_factor(coord: &[f64], omega: f64, j: usize) -> f64 {
        let nq = coord.len();
        if j < nq {
            1.0 / (coord[j] * omega * omega)
        } else {
            1.0 / (coord[j - nq] * omega)
        }
    }

    /// σ_j = 1/‖F̃_j‖_F over the design variables, from the non-zeros of the scaled terms
    /// ã_t = S⁻¹a_t and the rows l̃_t ([`RowOp`]): ‖F̃_j‖² = Σ_{t,s} T_tj T_sj (ã_tᵀã_s)(l̃_tᵀl̃_s).
    /// A variable that moves nothing (‖F̃_j‖ = 0) gets σ_j = max(|s_j|, 1).
    pub fn variables(
        nz: &[Vec<(usize, f64)>],
        lt: &RowOp<'_>,
        link: &Linking,
        s: &[f64],
    ) -> Vec<f64> {
        let nv = link.n_vars;
        let mut by_var: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nv];
        for &(t, v, x) in &link.entries {
            by_var[v].push((t, x));
        }
        (0..nv)
            .map(|v| {
                let list = &by_var[v];
                let mut f2 = 0.0;
                for &(t, x) in list {
                    for &(u, y) in list {
                        let da = sparse_dot(&nz[t], &nz[u]);
                        if da != 0.0 {
                            f2 += x * y * da * lt.dot(t, u);
                        }
                    }
                }
                let f = f2.max(0.0).sqrt();
                if f.is_finite() && f > 0.0 {
                    1.0 / f
                } else {
                    s[v].abs().max(1.0)
                }
            })
            .collect()
    }
}

/// Dot product of two sparse vectors given as (index, value) pairs sorted by index.
pub fn sparse_dot(x: &[(usize, f64)], y: &[(usize, f64)]) -> f64 {
    let (mut i, mut j, mut s) = (0, 0, 0.0);
    while i < x.len() && j < y.len() {
        match x[i].0.cmp(&y[j].0) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                s += x[i].1 * y[j].1;
                i += 1;
                j += 1;
            }
        }
    }
    s
}

/// ã = S⁻¹ a (n_q × n_t), dense (the dense subspace strategy of small problems).
pub fn scale_terms(terms: &Terms, coord: &[f64]) -> Mat<f64> {
    let mut a = terms.to_dense();
    for t in 0..a.ncols() {
        for i in 0..a.nrows() {
            a[(i, t)] /= coord[i];
        }
    }
    a
}

/// l̃ = l T_x⁻¹ / ω_c² for rows l over the state (n × 2n_q).
pub fn scale_state_rows(rows: MatRef<'_, f64>, coord: &[f64], omega: f64) -> Mat<f64> {
    let c: Vec<f64> = (0..rows.ncols())
        .map(|j| Scales::state_factor(coord, omega, j))
        .collect();
    Mat::from_fn(rows.nrows(), rows.ncols(), |i, j| rows[(i, j)] * c[j])
}
