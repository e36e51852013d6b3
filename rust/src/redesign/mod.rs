//! Structure redesign for minimum active control power (paper Sections II–IV): the one
//! pipeline, for every model (lumped, truss, frame) and every size.
//!
//! Given M, D, K, the controller u = G H x and elementary terms (a_t, kind) moved by design
//! variables g through w = T g, find the change that keeps the closed loop exactly and
//! minimises U = trace(R Ga H X Hᵀ Gaᵀ) subject to lower ≤ s + g ≤ upper (paper Eqs. 31–34).
//!
//! Phases, in data-flow order, one file each (each timed in [`Outcome::timings`]; none goes
//! back); this file is the driver ([`redesign_with`]) and the memory estimate:
//! 0. `problem.rs` — [`Problem`], [`Options`], their validation.
//! 1. `ideal_loop.rs` — [`ideal_loop`]: the ideal closed loop, X (Lyapunov, Eq. 30; its
//!    Schur form also proves the loop stable), Y = H X Hᵀ, U0.
//! 2. `rows.rs` — [`rows`]: the rows l_tᵀ of L, Â = B⁺[a_t], Λ = L H⁺, and the
//!    nondimensional frame (`units.rs`, [`units`]: coordinate and time scales, variable
//!    scales σ).
//! 3. `subspace.rs` — [`feasible_subspace`]: an orthonormal basis Z of {ĝ : Ê ĝ = 0} (the
//!    dense Hadamard Gram or the structured sparse one, chosen from the problem or forced).
//! 4. `reduce.rs` — [`reduce`]: Zᵀ P̂ Z and Zᵀ q̂ — from the explicit Hadamard-assembled P
//!    (small problems, and always for Algorithms 1 and 2, which need the full P and EᵀE) or
//!    matrix-free from W(v) = Â diag(T v) Λ (large problems): (ZᵀPZ)_{lk} = ⟨W(z_l), R W(z_k) Y⟩;
//!    the scaled [`Reduced`] problem.
//! 5. `qp/` — [`qp::solve`]: the exact active-set method (`qp/exact.rs`) or the paper's
//!    Algorithms 1 and 2 (`qp/algorithm1.rs`, `qp/algorithm2.rs`), on the same scaled
//!    reduced problem, with one KKT certificate ([`certificate`], `qp/mod.rs`).
//! 6. `check.rs` — [`self_check`]: U recomputed from Ga, the closed loop of the rebuilt
//!    M', D', K' with Ga (in the nondimensional frame, position and velocity blocks each
//!    against its own scale), the bounds, M' ≻ 0. A converged answer that fails raises
//!    `NumericalError` (or, with [`Options::accept_failed`], is returned marked not converged).
//!
//! `law.rs` wraps the whole pipeline for the exact section law of member variables.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)] // NaN-aware `!(x > t)` tests and index loops over matrix rows are intentional

pub mod check;
pub mod ideal_loop;
pub mod law;
pub mod problem;
pub mod qp;
pub mod reduce;
pub mod rows;
pub mod subspace;
pub mod units;

use crate::assembly::mm;
use crate::error::{Error, Result};
use faer::{Mat, MatRef};
use ideal_loop::fro_dot;
use rows::w_of_all;
use std::time::Instant;

pub use check::{Checks, DEFAULT_CHECK_TOL, self_check};
pub use ideal_loop::{Ideal, ideal_loop, ideal_loop_with};
pub use problem::{DISPATCH_TERMS, Method, Options, Problem, Products};
pub use qp::{Kkt, Linear, Solve, algorithm1, algorithm2, certificate, exact};
pub use reduce::{Bound, Full, Products4, Reduced, ZERO_ROW_TOL, reduce};
pub use rows::{Rows, rows};
pub use subspace::{DEFAULT_RANK_TOL, Strategy, feasible_subspace};
pub use units::Scales;

/// How a redesign ended: every outcome the pipeline returns has exactly one
/// (infeasible bounds, bad input and unconverged exact solves raise instead).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The method met its optimality test and the answer passed the self-check.
    Optimal,
    /// The method stopped before meeting its stopping rule (iteration limit, an undefined
    /// update of the printed rules, no stable active set up to ρ_max).
    NotConverged,
    /// The method converged but the answer failed its self-check (returned only with
    /// [`Options::accept_failed`]).
    FailedCheck,
    /// The answer makes M' singular or indefinite (the structure is deleted).
    Degenerate,
}

impl Status {
    /// Every status, in declaration order.
    pub const ALL: [Status; 4] = [
        Status::Optimal,
        Status::NotConverged,
        Status::FailedCheck,
        Status::Degenerate,
    ];
    /// The name shown to users ("optimal", "not converged", "failed check", "degenerate").
    pub fn name(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::NotConverged => "not converged",
            Status::FailedCheck => "failed check",
            Status::Degenerate => "degenerate",
        }
    }
}

/// The redesign outcome (user units unless stated).
#[derive(Debug, Clone)]
pub struct Outcome {
    pub method: Method,
    /// How the redesign ended.
    pub status: Status,
    /// Change of the design variables (n_v).
    pub g: Vec<f64>,
    /// Change of the terms, w = T g (n_t).
    pub w: Vec<f64>,
    pub u0: f64,
    /// trace(R Ga Y Gaᵀ) evaluated directly.
    pub u: f64,
    /// The QP's value U0 + 2qᵀg + gᵀPg (agrees with `u` up to rounding).
    pub u_qp: f64,
    /// The new gain on the measurements: Ga (static), Dc' (with a controller).
    pub ga: Mat<f64>,
    /// With a controller: its new output matrix Cc' (n_u × n_c); Ac and Bc are unchanged.
    pub cc: Option<Mat<f64>>,
    pub iterations: usize,
    pub converged: bool,
    pub message: String,
    /// U after each iteration.
    pub history: Vec<f64>,
    /// Basis of the feasible subspace in the user's variables (columns σ∘z_k, not orthonormal).
    pub basis: Mat<f64>,
    /// Whether each design variable can change at all (its row of Z is not zero).
    pub movable: Vec<bool>,
    pub subspace: subspace::Info,
    /// "explicit" or "matrix_free".
    pub products: &'static str,
    /// How the ideal loop's X was found ([`Ideal::lyapunov`]).
    pub lyapunov: &'static str,
    /// The ideal loop's Lyapunov condition estimate ([`Ideal::lyap_condition`]).
    pub lyap_condition: Option<f64>,
    pub kkt: Kkt,
    pub checks: Checks,
    /// M' not positive definite (the structure is deleted or a mass vanishes).
    pub degenerate: bool,
    pub degenerate_reason: String,
    pub x: Mat<f64>,
    /// P, q over the design variables (explicit products only).
    pub p: Option<Mat<f64>>,
    pub q: Option<Vec<f64>>,
    /// EᵀE of the nondimensional constraint over the design variables (dense subspace only).
    pub ete: Option<Mat<f64>>,
    pub scales: Scales,
    /// (phase, seconds) in execution order.
    pub timings: Vec<(&'static str, f64)>,
}

/// Estimated peak working memory of [`redesign`] in bytes, n_x = 2n_q states: M⁻¹ and the
/// acceleration map (¾ n_x²), the Lyapunov solve at its peak (the balanced loop, its Schur
/// form and vectors, X0, X and one n_x × n_x workspace: 6 n_x²), the outcome's X; the rows
/// of L are an operator over the sparse terms (the Gram of the acceleration rows, ¼ n_x²)
/// and the handover of X to the caller (one more n_x²): 8 n_x², estimated as 9 n_x² so that
/// it covers the measured peaks with the allocator's slack (7.6–8.2 n_x² on the FE space
/// truss from 2,000 to 10,000 states).
/// The dense subspace or the explicit products add the dense scaled terms and rows
/// (n_q n_t + 2 n_t n_x) and ≈ 4 n_t² + 3 n_v².
pub fn working_memory(p: &Problem<'_>, o: &Options) -> f64 {
    let nq = p.m.nrows() as f64;
    let nc = p.controller.map_or(0, |c| c.a.nrows()) as f64;
    let nx = 2.0 * nq + nc;
    let nt = p.terms.ncols() as f64;
    let nv = p.link.n_vars as f64;
    let big = p.terms.ncols() >= DISPATCH_TERMS && o.method == Method::Exact;
    let explicit = match o.products {
        Products::Explicit => true,
        Products::MatrixFree => false,
        Products::Auto => !big,
    };
    let dense = match o.subspace {
        Strategy::Dense => true,
        Strategy::Structured => false,
        Strategy::Auto => !big || subspace::coordinate_selection(p.b).is_none(),
    };
    let mut doubles = 9.0 * nx * nx + p.terms.bytes() / 8.0;
    if explicit || dense {
        doubles += nq * nt + 2.0 * nt * nx + 4.0 * nt * nt + 3.0 * nv * nv;
    }
    8.0 * doubles
}

/// Redesign: the whole pipeline of the module docs.
pub fn redesign(p: &Problem<'_>, o: &Options) -> Result<Outcome> {
    redesign_with(p, o, None)
}

/// [`redesign`] with the X of an earlier solve of the same closed loop ([`ideal_loop_with`]).
pub fn redesign_with(
    p: &Problem<'_>,
    o: &Options,
    known_x: Option<MatRef<'_, f64>>,
) -> Result<Outcome> {
    redesign_constrained(p, o, known_x, &qp::Linear::none(p.link.n_vars))
}

/// [`redesign_with`] under design constraints lower ≤ A g ≤ upper on the change
/// ([`qp::Linear`]; method "exact" only), their multipliers in the KKT certificate.
pub fn redesign_constrained(
    p: &Problem<'_>,
    o: &Options,
    known_x: Option<MatRef<'_, f64>>,
    cons: &qp::Linear,
) -> Result<Outcome> {
    cons.validate(p.link.n_vars)?;
    qp::refuse_constraints(o.method, cons.len())?;
    let mut timings: Vec<(&'static str, f64)> = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &'static str, timings: &mut Vec<(&'static str, f64)>| {
        timings.push((name, clock.elapsed().as_secs_f64()));
        clock = Instant::now();
        crate::guard::check()
    };
    crate::guard::require("redesign", working_memory(p, o))?;
    let ideal = ideal_loop_with(p, o, known_x)?;
    lap("ideal_loop", &mut timings)?;
    let rows = rows(p, &ideal);
    lap("rows", &mut timings)?;
    let mut sub = feasible_subspace(p, &rows, &ideal, o)?;
    lap("subspace", &mut timings)?;
    let prod = reduce(p, &ideal, &rows, &mut sub, o)?;
    lap("reduce", &mut timings)?;
    let sg = rows.scales.var.clone();
    let nv = sg.len();
    let scaled = |v: &[f64]| -> Vec<f64> { (0..nv).map(|j| v[j] / sg[j]).collect() };
    let red = Reduced {
        z: sub.z.as_ref(),
        h: prod.h.clone(),
        c: prod.c.clone(),
        full: prod.full.as_ref(),
        s: scaled(&p.s),
        lower: scaled(&p.lower),
        upper: scaled(&p.upper),
        names: &ideal.names,
        sigma: &sg,
        u0: ideal.u0 / prod.u_ref,
    };
    let scaled_cons = cons.scaled(&sg);
    let sol = qp::solve(&red, o, &scaled_cons)?;
    let mut kkt = certificate(&red, &sol, &scaled_cons);
    let u_qp = prod.u_ref * red.u_of(&sol.g);
    lap("qp", &mut timings)?;
    // back to user units: g = σ ĝ, λ = λ̂ U_ref / σ
    // variables the constraint pins (zero rows of Z) get exactly 0, not rounding noise
    let z = sub.z.as_ref();
    let movable: Vec<bool> = (0..nv).map(|j| z.row(j).norm_l2() > ZERO_ROW_TOL).collect();
    let g: Vec<f64> = (0..nv)
        .map(|j| if movable[j] { sg[j] * sol.g[j] } else { 0.0 })
        .collect();
    for j in 0..nv {
        kkt.lambda_lower[j] *= prod.u_ref / sg[j];
        kkt.lambda_upper[j] *= prod.u_ref / sg[j];
    }
    for (i, &rho) in scaled_cons.rho.iter().enumerate() {
        let f = if rho > 0.0 { prod.u_ref / rho } else { 0.0 };
        kkt.lambda_constraint_lower[i] *= f;
        kkt.lambda_constraint_upper[i] *= f;
    }
    let w = p.link.apply(&g);
    // Ga = G + Â diag(w) Λ   (paper Eq. 24); with a controller over ξ: [Dc' Cc']
    let ga = ideal.gain(p).to_owned() + &w_of_all(p, &rows, &ideal, std::slice::from_ref(&g))[0];
    let rga = mm(ideal.r.as_ref(), ga.as_ref());
    let u = fro_dot(mm(rga.as_ref(), ideal.y()).as_ref(), ga.as_ref());
    let mut checks = self_check(p, &ideal, &rows, &g, &w, ga.as_ref(), u, u_qp, o.check_tol);
    // the design constraints, in user units (the same relative scale as the certificate's)
    let (cviol, cname) = cons.violation(&g, &sg);
    if cviol > 1e-7 {
        checks.failures.push(format!(
            "constraints: {cname} violated by {cviol:.3e} relative (> 1e-7)"
        ));
        checks.passed = false;
    }
    let (ga, cc) = if ideal.plant.nc > 0 {
        let nz = p.g.ncols();
        let nc = ideal.plant.nc;
        (
            ga.as_ref().subcols(0, nz).to_owned(),
            Some(ga.as_ref().subcols(nz, nc).to_owned()),
        )
    } else {
        (ga, None)
    };
    if kkt.equality.is_nan() {
        kkt.equality = checks.closed_loop_residual;
    }
    lap("check", &mut timings)?;
    let degenerate = !(checks.mass_min_pivot > 1e-10);
    let reason = if degenerate {
        format!(
            "the redesigned mass matrix M' is singular or indefinite (smallest Cholesky pivot {:.3e} of S⁻¹M'S⁻¹, unit for M): the structure is deleted or a mass vanishes (the uniform-scaling direction g = -s). Bound at least one mass away from zero.",
            checks.mass_min_pivot
        )
    } else {
        String::new()
    };
    let mut converged = sol.converged;
    let mut message = sol.message.clone();
    let mut status = if degenerate {
        Status::Degenerate
    } else if sol.converged {
        Status::Optimal
    } else {
        Status::NotConverged
    };
    if sol.converged && !degenerate && !checks.passed {
        let what = checks.failures.join("; ");
        if !o.accept_failed {
            return Err(Error::numerical(format!(
                "redesign ({}): the answer failed its self-check: {what} (feasible subspace of dimension {}, rank gap {:.2e}; accept_failed=True returns it marked failed)",
                o.method.name(),
                sub.info.dim,
                sub.info.gap()
            )));
        }
        converged = false;
        status = Status::FailedCheck;
        message = format!("FAILED self-check: {what} (solver: {message})");
    }
    let basis = Mat::from_fn(nv, z.ncols(), |i, k| sg[i] * z[(i, k)]);
    let ete_user = prod
        .full
        .as_ref()
        .and_then(|f| f.ete.as_ref())
        .map(|e| Mat::<f64>::from_fn(nv, nv, |i, j| e[(i, j)] / (sg[i] * sg[j])));
    let (p_user, q_user) = match prod.p_user {
        Some((pp, qq)) => (Some(pp), Some(qq)),
        None => (None, None),
    };
    Ok(Outcome {
        method: o.method,
        status,
        g,
        w,
        u0: ideal.u0,
        u,
        u_qp,
        ga,
        cc,
        iterations: sol.iterations,
        converged,
        message,
        history: sol.history.iter().map(|x| x * prod.u_ref).collect(),
        basis,
        movable,
        subspace: sub.info.clone(),
        products: prod.name,
        lyapunov: ideal.lyapunov,
        lyap_condition: ideal.lyap_condition,
        kkt,
        checks,
        degenerate,
        degenerate_reason: reason,
        x: ideal.x,
        p: p_user,
        q: q_user,
        ete: ete_user,
        scales: rows.scales,
        timings,
    })
}

/// Keep `assembly` reachable for the doc links.
pub use crate::assembly::PowerQp;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::Linking;
    use crate::structure::{Kind, Terms, term_sum};

    /// The paper's Examples 1 and 2 (Sec. V), lumped: terms = columns of Bk, Bd, Bm.
    fn example(lower_m: [f64; 3], method: Method) -> Outcome {
        example_scaled(lower_m, method, 1.0)
    }

    /// The example with time rescaled by τ: k·τ², d·τ, G's position columns ·τ², velocity ·τ.
    fn example_scaled(lower_m: [f64; 3], method: Method, tau: f64) -> Outcome {
        let bk = [
            [1.0, 0.0, 0.0, 1.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, -1.0, 0.0, -1.0],
            [0.0, 0.0, 1.0, 0.0, 1.0, 1.0],
        ];
        let k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0].map(|v| v * tau * tau);
        let d = [0.42, 0.22, 1.04, 0.01, 0.03, 0.01].map(|v| v * tau);
        let m = [4.0, 2.0, 10.0];
        let terms_d = Mat::<f64>::from_fn(3, 15, |i, t| {
            if t < 6 {
                bk[i][t]
            } else if t < 12 {
                bk[i][t - 6]
            } else if i == t - 12 {
                1.0
            } else {
                0.0
            }
        });
        let kinds: Vec<Kind> = (0..15)
            .map(|t| {
                if t < 6 {
                    Kind::Stiffness
                } else if t < 12 {
                    Kind::Damping
                } else {
                    Kind::Mass
                }
            })
            .collect();
        let s: Vec<f64> = k.iter().chain(d.iter()).chain(m.iter()).cloned().collect();
        let terms = Terms::from_dense(terms_d.as_ref());
        let mm_ = term_sum(&terms, &kinds, &s, Kind::Mass);
        let dd = term_sum(&terms, &kinds, &s, Kind::Damping);
        let kk = term_sum(&terms, &kinds, &s, Kind::Stiffness);
        let b = Mat::<f64>::from_fn(3, 2, |i, j| if i == j + 1 { 1.0 } else { 0.0 });
        let h = Mat::<f64>::identity(6, 6);
        let gv = [
            [0.0766, -0.1368, -0.1888, -0.0813, -1.0269, -0.1964],
            [0.0845, 0.0062, -0.1701, -0.0454, -0.0393, -1.2739],
        ];
        let g = Mat::<f64>::from_fn(2, 6, |i, j| gv[i][j] * if j < 3 { tau * tau } else { tau });
        let mut lower = vec![0.0; 15];
        lower[12..].copy_from_slice(&lower_m);
        let p = Problem {
            m: mm_.as_ref(),
            d: dd.as_ref(),
            k: kk.as_ref(),
            b: b.as_ref(),
            h: Some(h.as_ref()),
            g: g.as_ref(),
            terms: &terms,
            kinds,
            link: Linking::identity(15),
            s,
            lower,
            upper: vec![f64::INFINITY; 15],
            r: None,
            x0: None,
            names: None,
            controller: None,
        };
        let o = Options {
            method,
            ..Options::default()
        };
        redesign(&p, &o).unwrap()
    }

    #[test]
    fn example1_and_2_all_methods() {
        let want1 = [
            -0.9701, -0.8903, -1.9518, -0.4850, -1.4551, -0.5213, -0.2037, 0.4102, 0.1038, -0.0049,
            -0.0146, -0.0100, -1.9401, -0.9848, -5.000,
        ];
        let want2 = [
            0.0599, 0.2194, 0.0965, 0.0299, 0.0898, -0.0426, 0.0126, 1.0405, 1.2476, 0.0003,
            0.0009, -0.0100, 0.1197, 0.0304, 0.0,
        ];
        for method in [Method::Exact, Method::Algorithm1, Method::Algorithm2] {
            let e1 = example([0.0, 0.0, 5.0], method);
            assert!((e1.u0 - 0.2792).abs() < 5e-5, "U0 {}", e1.u0);
            assert!((e1.u - 8.03e-4).abs() < 5e-7, "{method:?} U {}", e1.u);
            for (i, w) in want1.iter().enumerate() {
                assert!(
                    (e1.g[i] - w).abs() <= 2e-4,
                    "{method:?} ex1 g[{i}] {} vs {w}",
                    e1.g[i]
                );
            }
            assert!(
                e1.checks.closed_loop_residual < 1e-9,
                "{}",
                e1.checks.closed_loop_residual
            );
            assert!(e1.converged, "{}", e1.message);
            let e2 = example([4.0, 2.0, 10.0], method);
            assert!((e2.u - 0.0032).abs() < 5e-5, "U {}", e2.u);
            for (i, w) in want2.iter().enumerate() {
                assert!(
                    (e2.g[i] - w).abs() <= 2e-4,
                    "{method:?} ex2 g[{i}] {} vs {w}",
                    e2.g[i]
                );
            }
            if method == Method::Exact {
                assert!(e1.kkt.stationarity < 1e-10 && e1.kkt.min_multiplier >= 0.0);
                assert!((e1.u - e1.u_qp).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn example1_is_invariant_to_the_unit_of_time() {
        let base = example([0.0, 0.0, 5.0], Method::Exact);
        let red = 1.0 - base.u / base.u0;
        for tau in [1e-3, 1e3] {
            for method in [Method::Exact, Method::Algorithm1, Method::Algorithm2] {
                let e = example_scaled([0.0, 0.0, 5.0], method, tau);
                let r = 1.0 - e.u / e.u0;
                assert!((r - red).abs() < 1e-8, "{method:?} tau {tau}: {r} vs {red}");
                assert_eq!(e.subspace.dim, base.subspace.dim);
                assert!(e.converged && e.checks.passed, "{}", e.message);
                // Δk scales like k (τ²), Δm not at all
                assert!((e.g[0] / (tau * tau) - base.g[0]).abs() < 1e-6);
                assert!((e.g[14] - base.g[14]).abs() < 1e-6);
            }
        }
    }
}
