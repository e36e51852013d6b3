//! Phase 2, the rows of L: l_tᵀ of every term, Â = B⁺[a_t], Λ = L H⁺, and the
//! nondimensional frame of the design variables ([`super::units`]).

use super::ideal_loop::Ideal;
use super::problem::Problem;
use super::units::{self, Scales};
use crate::assembly::mm;
use faer::{Mat, MatRef};

/// Phase 2: rows of L and the nondimensional frame.
pub struct Rows {
    /// l_tᵀ (n_t × n_x), user units.
    pub lr: Mat<f64>,
    /// Â = B⁺[a_t] (n_u × n_t).
    pub ahat: Mat<f64>,
    /// Λ = L H⁺ (n_t × n_z); None when H = I (then Λ = L).
    lam: Option<Mat<f64>>,
    /// Non-zeros of each ã_t.
    pub nz_terms: Vec<Vec<(usize, f64)>>,
    /// ã = S⁻¹a (n_q × n_t) and l̃ = l T_x⁻¹/ω_c² (n_t × n_x).
    pub at: Mat<f64>,
    pub lt: Mat<f64>,
    pub scales: Scales,
}

impl Rows {
    pub fn lam(&self) -> MatRef<'_, f64> {
        self.lam.as_ref().unwrap_or(&self.lr).as_ref()
    }
}

/// Phase 2: l_t, Â, Λ and the scales (coordinates, time, design variables).
pub fn rows(p: &Problem<'_>, ideal: &Ideal) -> Rows {
    let plant = &ideal.plant;
    let lr = plant.term_rows(p.terms, &p.kinds);
    let ahat = mm(ideal.bp.as_ref(), p.terms);
    let lam = ideal.hp.as_ref().map(|hp| mm(lr.as_ref(), hp.as_ref()));
    let (coord, omega) = (ideal.coord.clone(), ideal.omega);
    let at = units::scale_terms(p.terms, &coord);
    let lt = units::scale_state_rows(lr.as_ref(), &coord, omega);
    let nz_terms: Vec<Vec<(usize, f64)>> = (0..at.ncols())
        .map(|t| {
            (0..at.nrows())
                .filter_map(|i| {
                    let v = at[(i, t)];
                    (v != 0.0).then_some((i, v))
                })
                .collect()
        })
        .collect();
    let var = Scales::variables(&nz_terms, lt.as_ref(), &p.link, &p.s);
    Rows {
        lr,
        ahat,
        lam,
        nz_terms,
        at,
        lt,
        scales: Scales { coord, omega, var },
    }
}

/// W(v) = Â diag(T v) Λ (n_u × n_z) for a change v of the design variables (user units).
/// W_k = Â diag(T v_k) Λ for every direction v_k (the rows of one stacked product).
///
/// One GEMM for all directions, with only the terms some direction moves: Λ (n_t × n_z)
/// is read once, not once per direction (a GEMM with 3 rows per direction would repack it
/// every time).
pub(super) fn w_of_all(p: &Problem<'_>, rows: &Rows, vs: &[Vec<f64>]) -> Vec<Mat<f64>> {
    let nu = rows.ahat.nrows();
    let ws: Vec<Vec<f64>> = vs.iter().map(|v| p.link.apply(v)).collect();
    let nt = ws.first().map_or(0, |w| w.len());
    let moved: Vec<usize> = (0..nt)
        .filter(|&t| ws.iter().any(|w| w[t] != 0.0))
        .collect();
    let lam = rows.lam();
    let aw = Mat::<f64>::from_fn(nu * ws.len(), moved.len(), |r, k| {
        let (dir, i) = (r / nu, r % nu);
        rows.ahat[(i, moved[k])] * ws[dir][moved[k]]
    });
    let lam_moved = Mat::<f64>::from_fn(moved.len(), lam.ncols(), |k, j| lam[(moved[k], j)]);
    let all = mm(aw.as_ref(), lam_moved.as_ref());
    (0..ws.len())
        .map(|dir| all.as_ref().subrows(dir * nu, nu).to_owned())
        .collect()
}
