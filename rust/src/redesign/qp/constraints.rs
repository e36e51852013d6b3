//! Design constraints beyond the bounds of single variables: linear rows on the change,
//! lower_i ≤ a_iᵀ g ≤ upper_i (user units; equal lower and upper make an equality, e.g. two
//! members that must change together, g_a − g_b = 0).
//!
//! In the scaled variables ĝ = g/σ of the QP a row reads (a_i ∘ σ)ᵀ ĝ; it is divided by
//! ρ_i = ‖a_i ∘ σ‖ so that every row has unit norm and its bounds are in the same scaled
//! units as the bounds of single variables: the answer and the tolerances do not depend on
//! the units of the row (a mass budget in kg or t, a stiffness budget in N/m or kN/mm).

#![allow(clippy::needless_range_loop)] // index loops over matrix rows are intentional

use crate::error::{Error, Result};
use faer::Mat;

/// Linear constraints lower ≤ A g ≤ upper on the change g of the design variables.
#[derive(Debug, Clone)]
pub struct Linear {
    /// n_c × n_v, user units (row i: the coefficients of constraint i).
    pub a: Mat<f64>,
    /// −∞ / +∞ for no bound; lower = upper: an equality.
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// One name per row, for messages.
    pub names: Vec<String>,
}

impl Default for Linear {
    fn default() -> Self {
        Linear::none(0)
    }
}

impl Linear {
    /// No constraint over `nv` variables.
    pub fn none(nv: usize) -> Linear {
        Linear {
            a: Mat::zeros(0, nv),
            lower: Vec::new(),
            upper: Vec::new(),
            names: Vec::new(),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.lower.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The same rows over `extra` more variables that do not enter them (zero columns).
    pub fn extended(&self, extra: usize) -> Linear {
        let (nc, nv) = (self.a.nrows(), self.a.ncols());
        Linear {
            a: Mat::from_fn(
                nc,
                nv + extra,
                |i, j| if j < nv { self.a[(i, j)] } else { 0.0 },
            ),
            ..self.clone()
        }
    }

    /// Shapes, finite coefficients, consistent bounds; `nv` design variables.
    pub fn validate(&self, nv: usize) -> Result<()> {
        let nc = self.a.nrows();
        if self.a.ncols() != nv && nc > 0 {
            return Err(Error::input(format!(
                "constraints: expected {nv} columns (one per design variable), found {}",
                self.a.ncols()
            )));
        }
        if self.lower.len() != nc || self.upper.len() != nc || self.names.len() != nc {
            return Err(Error::input(format!(
                "constraints: {nc} rows but {} lower, {} upper bounds and {} names",
                self.lower.len(),
                self.upper.len(),
                self.names.len()
            )));
        }
        for i in 0..nc {
            let name = &self.names[i];
            for j in 0..nv {
                if !self.a[(i, j)].is_finite() {
                    return Err(Error::input(format!(
                        "constraints: {name}: coefficient {j} is not finite ({})",
                        self.a[(i, j)]
                    )));
                }
            }
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if lo.is_nan() || hi.is_nan() || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
                return Err(Error::input(format!(
                    "constraints: {name}: bounds ({lo}, {hi}) exclude every value"
                )));
            }
            if lo > hi {
                return Err(Error::input(format!(
                    "constraints: {name}: lower bound {lo} exceeds its upper bound {hi}"
                )));
            }
            let zero_row = (0..nv).all(|j| self.a[(i, j)] == 0.0);
            if zero_row && (lo > 0.0 || hi < 0.0) {
                return Err(Error::infeasible(format!(
                    "constraints: {name}: its coefficients are all zero, so it is 0, outside [{lo}, {hi}]"
                )));
            }
        }
        Ok(())
    }

    /// The rows in the scaled variables (module docs).
    pub fn scaled(&self, sigma: &[f64]) -> Scaled {
        let (nc, nv) = (self.a.nrows(), sigma.len());
        let mut a = Mat::<f64>::zeros(nc, nv);
        let mut rho = vec![0.0; nc];
        for i in 0..nc {
            let r = (0..nv)
                .map(|j| (self.a[(i, j)] * sigma[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            rho[i] = r;
            if r > 0.0 {
                for j in 0..nv {
                    a[(i, j)] = self.a[(i, j)] * sigma[j] / r;
                }
            }
        }
        let div = |v: f64, r: f64| if r > 0.0 { v / r } else { 0.0 };
        Scaled {
            lower: (0..nc).map(|i| div(self.lower[i], rho[i])).collect(),
            upper: (0..nc).map(|i| div(self.upper[i], rho[i])).collect(),
            a,
            rho,
            names: self.names.clone(),
        }
    }

    /// Largest violation of the rows by g (user units), each relative to
    /// max(|bound|, ρ_i) — a scale in the row's own units — and the row's name.
    pub fn violation(&self, g: &[f64], sigma: &[f64]) -> (f64, String) {
        let sc = self.scaled(sigma);
        let mut worst = (0.0f64, String::new());
        for i in 0..self.len() {
            let v: f64 = (0..g.len()).map(|j| self.a[(i, j)] * g[j]).sum();
            let scale = |b: f64| b.abs().max(sc.rho[i]).max(f64::MIN_POSITIVE);
            let mut e = 0.0f64;
            if self.lower[i].is_finite() {
                e = e.max((self.lower[i] - v) / scale(self.lower[i]));
            }
            if self.upper[i].is_finite() {
                e = e.max((v - self.upper[i]) / scale(self.upper[i]));
            }
            if e > worst.0 {
                worst = (e, self.names[i].clone());
            }
        }
        worst
    }
}

/// The rows in the scaled variables: â_i = (a_i ∘ σ)/ρ_i (unit norm), bounds / ρ_i.
#[derive(Debug, Clone)]
pub struct Scaled {
    pub a: Mat<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub rho: Vec<f64>,
    pub names: Vec<String>,
}

impl Scaled {
    pub fn len(&self) -> usize {
        self.lower.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// âᵀ ĝ for every row.
    pub fn values(&self, g: &[f64]) -> Vec<f64> {
        (0..self.len())
            .map(|i| (0..g.len()).map(|j| self.a[(i, j)] * g[j]).sum())
            .collect()
    }

    /// Whether row i is an equality.
    pub fn is_equality(&self, i: usize) -> bool {
        self.lower[i] == self.upper[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_makes_rows_unit_free() {
        // the same budget in kg and in t: the scaled rows agree
        let kg = Linear {
            a: Mat::from_fn(1, 2, |_, j| [2.0, 3.0][j]),
            lower: vec![f64::NEG_INFINITY],
            upper: vec![10.0],
            names: vec!["mass".into()],
        };
        let t = Linear {
            a: Mat::from_fn(1, 2, |_, j| [2e-3, 3e-3][j]),
            upper: vec![10e-3],
            ..kg.clone()
        };
        let sigma = [0.5, 4.0];
        let (a, b) = (kg.scaled(&sigma), t.scaled(&sigma));
        assert!((a.upper[0] - b.upper[0]).abs() < 1e-15);
        for j in 0..2 {
            assert!((a.a[(0, j)] - b.a[(0, j)]).abs() < 1e-15);
        }
        assert!(kg.validate(2).is_ok());
        assert!(kg.validate(3).is_err());
    }

    #[test]
    fn bad_rows_are_named() {
        let bad = Linear {
            a: Mat::from_fn(1, 2, |_, _| 0.0),
            lower: vec![1.0],
            upper: vec![2.0],
            names: vec!["budget".into()],
        };
        let e = bad.validate(2).unwrap_err();
        assert!(e.msg.contains("budget"), "{}", e.msg);
    }
}
