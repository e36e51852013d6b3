//! The problem and the solver settings: what the pipeline is asked, and its validation.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

use super::check::DEFAULT_CHECK_TOL;
use super::subspace::{DEFAULT_RANK_TOL, Strategy};
use crate::assembly::Linking;
use crate::check;
use crate::error::{Error, Result};
use crate::structure::{Controller, Kind, Plant, Terms, require_spd};
use faer::MatRef;

/// Problems with at least this many terms take the large-problem strategies under "auto"
/// (structured subspace when B selects coordinates, matrix-free products).
pub const DISPATCH_TERMS: usize = 1000;

/// Which solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Exact,
    Algorithm1,
    Algorithm2,
}

impl Method {
    /// Every method, in the order users see them.
    pub const ALL: [Method; 3] = [Method::Exact, Method::Algorithm1, Method::Algorithm2];

    pub fn parse(s: &str) -> Result<Method> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names = Method::ALL.map(Method::name);
                Error::input(format!("method: {}, got {s:?}", one_of(&names)))
            })
    }
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Algorithm1 => "algorithm1",
            Method::Algorithm2 => "algorithm2",
        }
    }
}

/// How the reduced QP's matrices are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Products {
    /// Explicit below [`DISPATCH_TERMS`] terms or for Algorithms 1 and 2, matrix-free above.
    Auto,
    /// Hadamard assembly of the full P (n_t × n_t), then Zᵀ P Z.
    Explicit,
    /// Zᵀ P Z from W(z_k), never forming P (method "exact" only).
    MatrixFree,
}

impl Products {
    /// Every strategy, by name.
    pub const ALL: [Products; 3] = [Products::Auto, Products::Explicit, Products::MatrixFree];

    pub fn name(self) -> &'static str {
        match self {
            Products::Auto => "auto",
            Products::Explicit => "explicit",
            Products::MatrixFree => "matrix_free",
        }
    }

    pub fn parse(s: &str) -> Result<Products> {
        let names = Products::ALL.map(Products::name);
        Products::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| Error::input(format!("products: {}, got {s:?}", one_of(&names))))
    }
}

/// "must be one of 'a', 'b' or 'c'" for an error message.
pub(crate) fn one_of(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    match q.split_last() {
        Some((last, rest)) if !rest.is_empty() => {
            format!("must be one of {} or {last}", rest.join(", "))
        }
        Some((last, _)) => format!("must be {last}"),
        None => "no value is allowed".into(),
    }
}

/// Solver settings; `Default` holds the documented defaults (defined once, here).
#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Rank tolerance on the eigenvalues of the scaled constraint Gram ÊᵀÊ ([`super::subspace`]).
    pub rank_tol: f64,
    /// Iteration limit (0 = the method's default).
    pub max_iter: usize,
    /// Algorithm 1: exponent α of the multiplier update.
    pub alpha: f64,
    /// Algorithm 1: stop when max_j |ĝ_j(n+1) − ĝ_j(n)| < eps·max_j |ŝ_j| (scaled variables).
    pub eps: f64,
    /// Algorithm 1 / 2: use the rules exactly as printed (no correction).
    pub printed: bool,
    /// Algorithm 2: first and largest dimensionless penalty ρ (multiplied by 10 each round).
    pub rho0: f64,
    pub rho_max: f64,
    /// Check the ideal closed loop is stable (read off the Schur form of the Lyapunov solve: free).
    pub check_stability: bool,
    /// Feasible-subspace strategy.
    pub subspace: Strategy,
    /// Reduced-QP products.
    pub products: Products,
    /// Tolerance of the self-check's closed-loop residual.
    pub check_tol: f64,
    /// Return an answer that fails its self-check (marked not converged) instead of raising.
    pub accept_failed: bool,
}

impl Options {
    /// The names of the options, as the Python API spells its keywords (stated once: the
    /// binding's signature and `pamix.OPTIONS` follow this list; tested).
    pub const NAMES: [&'static str; 12] = [
        "rank_tol",
        "max_iter",
        "alpha",
        "eps",
        "printed",
        "rho0",
        "rho_max",
        "check_stability",
        "subspace",
        "products",
        "check_tol",
        "accept_failed",
    ];

    /// Check every option; the error names the option and what it must be.
    pub fn validate(&self) -> Result<()> {
        let open_unit = |name: &str, v: f64| -> Result<()> {
            if v > 0.0 && v < 1.0 {
                Ok(())
            } else {
                Err(Error::input(format!("{name}: must lie in (0, 1), got {v}")))
            }
        };
        let positive = |name: &str, v: f64, what: &str| -> Result<()> {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::input(format!(
                    "{name}: must be a positive finite number ({what}), got {v}"
                )))
            }
        };
        open_unit("rank_tol", self.rank_tol)?;
        open_unit("check_tol", self.check_tol)?;
        open_unit("eps", self.eps)?;
        positive(
            "alpha",
            self.alpha,
            "the exponent of Algorithm 1's multiplier update",
        )?;
        positive(
            "rho0",
            self.rho0,
            "Algorithm 2's first dimensionless penalty",
        )?;
        positive(
            "rho_max",
            self.rho_max,
            "Algorithm 2's largest dimensionless penalty",
        )?;
        if self.rho_max < self.rho0 {
            return Err(Error::input(format!(
                "rho_max: must be at least rho0 ({}), got {}",
                self.rho0, self.rho_max
            )));
        }
        if self.max_iter > MAX_ITER_LIMIT {
            return Err(Error::input(format!(
                "max_iter: must be at most {MAX_ITER_LIMIT} (0 = the method's default), got {}",
                self.max_iter
            )));
        }
        if self.method != Method::Exact {
            if self.products == Products::MatrixFree {
                return Err(Error::input(format!(
                    "products: {} needs the explicit P (products='explicit' or 'auto')",
                    self.method.name()
                )));
            }
            if self.subspace == Strategy::Structured {
                return Err(Error::input(format!(
                    "subspace: {} needs the dense EᵀE (subspace='dense' or 'auto')",
                    self.method.name()
                )));
            }
        }
        Ok(())
    }
}

/// Largest accepted `max_iter` (a larger limit is a mistake, not a wish).
pub const MAX_ITER_LIMIT: usize = 100_000_000;

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Exact,
            rank_tol: DEFAULT_RANK_TOL,
            max_iter: 0,
            alpha: 1.0,
            eps: 1e-10,
            printed: false,
            rho0: 1e2,
            rho_max: 1e14,
            check_stability: true,
            subspace: Strategy::Auto,
            products: Products::Auto,
            check_tol: DEFAULT_CHECK_TOL,
            accept_failed: false,
        }
    }
}

/// The problem over elementary terms (see module docs).
pub struct Problem<'a> {
    pub m: MatRef<'a, f64>,
    pub d: MatRef<'a, f64>,
    pub k: MatRef<'a, f64>,
    pub b: MatRef<'a, f64>,
    /// The sensors, n_z × n_x; None: the full state (H = I, never formed).
    pub h: Option<MatRef<'a, f64>>,
    pub g: MatRef<'a, f64>,
    /// n_q × n_t, sparse: column t is a_t.
    pub terms: &'a Terms,
    pub kinds: Vec<Kind>,
    pub link: Linking,
    /// Current values of the design variables (n_v).
    pub s: Vec<f64>,
    /// Bounds on s + g (−∞ / +∞ for none).
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub r: Option<MatRef<'a, f64>>,
    pub x0: Option<MatRef<'a, f64>>,
    /// Names of the design variables for messages (default "g[i]").
    pub names: Option<Vec<String>>,
    /// A dynamic controller (Ac, Bc, Cc) with Dc = `g`; None: the static gain u = G H x.
    /// The loop's state is then ξ = (q, q', xc), and X, Y, Ga are over ξ (module docs of
    /// [`super`]).
    pub controller: Option<Controller<'a>>,
}

fn check_vec(name: &str, v: &[f64], n: usize, allow_inf: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::input(format!(
            "{name}: expected length {n}, found {}",
            v.len()
        )));
    }
    for (i, &x) in v.iter().enumerate() {
        if x.is_nan() || (!allow_inf && !x.is_finite()) {
            return Err(Error::input(format!(
                "{name}: entry {i} is not finite ({x})"
            )));
        }
    }
    Ok(())
}

/// Validate the problem and return the plant and names.
pub(super) fn validate(p: &Problem<'_>, o: &Options) -> Result<(Plant, Vec<String>)> {
    let plant = Plant::new(p.m, p.d, p.k, p.b, p.h, p.g, p.controller)?;
    let nq = plant.nq;
    if p.terms.nrows() != nq {
        return Err(Error::input(format!(
            "terms: expected {nq} rows (one per coordinate), found {}",
            p.terms.nrows()
        )));
    }
    if let Some((i, t, v)) = p.terms.first_non_finite() {
        return Err(Error::input(format!(
            "terms: entry ({i}, {t}) is not finite ({v})"
        )));
    }
    let nt = p.terms.ncols();
    if p.kinds.len() != nt {
        return Err(Error::input(format!(
            "kinds: expected {nt} kinds (one per column of terms), found {}",
            p.kinds.len()
        )));
    }
    if p.link.n_terms != nt {
        return Err(Error::input(format!(
            "T: expected {nt} rows (one per term), found {}",
            p.link.n_terms
        )));
    }
    let nv = p.link.n_vars;
    for &(t, v, x) in &p.link.entries {
        if t >= nt || v >= nv || !x.is_finite() {
            return Err(Error::input(format!(
                "T: entry ({t}, {v}) = {x} is out of range or not finite"
            )));
        }
    }
    check_vec("s", &p.s, nv, false)?;
    check_vec("lower", &p.lower, nv, true)?;
    check_vec("upper", &p.upper, nv, true)?;
    let names: Vec<String> = match &p.names {
        Some(n) if n.len() == nv => n.clone(),
        Some(n) => {
            return Err(Error::input(format!(
                "names: expected {nv} names, found {}",
                n.len()
            )));
        }
        None => (0..nv).map(|i| format!("g[{i}]")).collect(),
    };
    for j in 0..nv {
        if p.lower[j] > p.upper[j] {
            return Err(Error::input(format!(
                "lower: lower bound of {} ({}) exceeds its upper bound ({})",
                names[j], p.lower[j], p.upper[j]
            )));
        }
        if p.lower[j] == f64::INFINITY || p.upper[j] == f64::NEG_INFINITY {
            return Err(Error::input(format!(
                "lower/upper: bounds of {} exclude every value",
                names[j]
            )));
        }
    }
    let nu = p.b.ncols();
    if let Some(r) = p.r {
        check::shape("R", r, Some(nu), Some(nu))?;
        require_spd("R", r)?;
    }
    if let Some(x0) = p.x0 {
        // over x (the controller starts at rest) or over the whole loop state ξ
        let n = if x0.nrows() == plant.n_state() {
            plant.n_state()
        } else {
            2 * nq
        };
        check::shape("X0", x0, Some(n), Some(n))?;
        check::finite("X0", x0)?;
        check::symmetric("X0", x0)?;
    }
    o.validate()?;
    Ok((plant, names))
}
