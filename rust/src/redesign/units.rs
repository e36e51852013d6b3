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
//! A dynamic controller's states xc (units of their own, any realisation) are scaled by
//! x̃c_j = τ_j xc_j with τ_j chosen so that, in the scaled loop T Acl T⁻¹/ω_c
//! (T = diag(S, S/ω_c, τ)), the column of state j in the acceleration rows and its row of
//! the controller's input Bc H have the same norm: τ_j² = α_j/β_j with
//! α_j = ‖S acc_{:,j}‖/ω_c², β_j = ‖(Bc H)_{j,:} T_x⁻¹‖/ω_c (a state that only drives or is
//! only driven gets the unit norm on that side; neither: τ_j = 1). τ_j carries the inverse
//! units of xc_j, so the frame is invariant to any diagonal change of the controller's
//! realisation, and the columns of the controller states in the constraint weigh what the
//! state passes from the sensors to the actuators.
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
    /// τ_j of the controller states, x̃c_j = τ_j xc_j (empty for a static gain).
    pub ctrl: Vec<f64>,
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

    /// τ of the controller states from the loop's acceleration rows `acc` (n_q × n_ξ) and
    /// controller rows `ctrl` = [Bc H, Ac] (n_c × n_ξ) (module docs).
    pub fn controller(
        coord: &[f64],
        omega: f64,
        acc: MatRef<'_, f64>,
        ctrl: MatRef<'_, f64>,
    ) -> Vec<f64> {
        let nq = coord.len();
        let nx = 2 * nq;
        (0..ctrl.nrows())
            .map(|j| {
                let mut a2 = 0.0;
                for i in 0..nq {
                    a2 += (coord[i] * acc[(i, nx + j)]).powi(2);
                }
                let mut b2 = 0.0;
                for k in 0..nx {
                    // T_x⁻¹: 1/S on positions, ω/S on velocities
                    let t = if k < nq {
                        1.0 / coord[k]
                    } else {
                        omega / coord[k - nq]
                    };
                    b2 += (ctrl[(j, k)] * t).powi(2);
                }
                let alpha = a2.sqrt() / (omega * omega);
                let beta = b2.sqrt() / omega;
                let ok = |v: f64| v.is_finite() && v > 0.0;
                match (ok(alpha), ok(beta)) {
                    (true, true) => (alpha / beta).sqrt(),
                    (true, false) => alpha,
                    (false, true) => 1.0 / beta,
                    (false, false) => 1.0,
                }
            })
            .collect()
    }

    /// Factor c_j with l̃_j = l_j c_j for a row vector l over the loop's state ξ (module
    /// docs): 1/(S_j ω_c²) on positions, 1/(S_j ω_c) on velocities, 1/(τ_j ω_c²) on the
    /// controller states (`ctrl` = τ).
    pub fn state_factor(coord: &[f64], omega: f64, ctrl: &[f64], j: usize) -> f64 {
        let nq = coord.len();
        if j < nq {
            1.0 / (coord[j] * omega * omega)
        } else if j < 2 * nq {
            1.0 / (coord[j - nq] * omega)
        } else {
            1.0 / (ctrl[j - 2 * nq] * omega * omega)
        }
    }

    /// [`Scales::state_factor`] of this frame.
    pub fn factor(&self, j: usize) -> f64 {
        Self::state_factor(&self.coord, self.omega, &self.ctrl, j)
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

/// l̃ = l T_x⁻¹ / ω_c² for rows l over the state x or ξ (n × (2n_q + n_c)).
pub fn scale_state_rows(rows: MatRef<'_, f64>, sc: &Scales) -> Mat<f64> {
    let c: Vec<f64> = (0..rows.ncols()).map(|j| sc.factor(j)).collect();
    Mat::from_fn(rows.nrows(), rows.ncols(), |i, j| rows[(i, j)] * c[j])
}
