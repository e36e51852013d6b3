//! Monte-Carlo stability of a structural loop under relative errors of its elements or of
//! its gain entries.
//!
//! Elements: M = M_fix + Σ_{mass t} w_t a_t a_tᵀ, likewise D and K; sample s at level ε
//! multiplies w_t by 1 + ε ξ_{s, g(t)} (g(t) the term's group; clipped at 0 for unbounded
//! draws), and the loop M q″ + D q′ + K q = B G H x is stable when
//! A = [0 I; M⁻¹(BGH − [K D])] is ([`super::stability_margin`]).
//! Gains: A_open + [0; M⁻¹B (G ∘ (1 + ε Ξ_s)) H].
//!
//! The draws ξ come from the caller; samples run in parallel, each on one thread, so the
//! flags do not depend on the number of threads.
//!
//! **Energy certificate.** When a sample's loop is a symmetric definite second-order system
//! — M q″ + D̃ q′ + K̃ q = 0 with D̃ = D − B G H_v, K̃ = K − B G H_q symmetric (to 1e-13 of
//! their largest entry) and M ≻ 0 (collocated velocity and position feedback with a
//! symmetric gain, for example) — no spectrum is needed. For an eigenpair (λ, x) with
//! xᴴMx = 1, λ² + dλ + k = 0 with d = xᴴD̃x and k = xᴴK̃x real, so Re λ = −d/2 for a complex
//! pair and Re λ ≤ −k/d for a real one, and |λ| ≤ max(√k_max, d_max): if D̃ ≻ 2t·M and
//! K̃ ≻ t·d_max·M with t = [`CERT_MARGIN`]·max(√k_max, d_max), every eigenvalue has
//! Re λ < −t ≤ −CERT_MARGIN·ρ. Three Cholesky factorisations of n × n matrices decide it
//! (against a Hessenberg reduction and QR iteration of the 2n × 2n state matrix). A sample
//! the certificate does not decide gets its spectrum, so the flags are those of the
//! spectrum: the margin 10⁻⁶ρ is far above the 10⁻¹²ρ of the stability test and above the
//! rounding of the computed eigenvalues.
//!
//! **Gain errors by the argument principle.** A gain-error sample is the nominal closed loop
//! A_cl = A_open + U G H (U = [0; M⁻¹B], n × m) plus the rank-m term U ΔG H, ΔG = ε G ∘ Ξ_s,
//! and det(sI − A_cl − U ΔG H) = det(sI − A_cl) · f(s), f(s) = det(I_m − ΔG T(s)),
//! T(s) = H (sI − A_cl)⁻¹ U (p × m). With A_cl stable, the sample's eigenvalues in the right
//! half-plane are the zeros of f there, and their number is −Δ/π, Δ the change of arg f(jω)
//! over ω ∈ [0, ∞) (f is real-symmetric and tends to 1). T is evaluated once per loop on the
//! grid that resolves A_cl's poles ([`super::gain::Response`]: one balancing, real Schur
//! form and, where it checks out, the modal form), so a sample costs one m × m
//! determinant per grid point instead of a 2n × 2n spectrum. Each step between neighbouring
//! frequencies is halved until arg f moves by at most π/4 and |f| by at most a factor 2.
//! A sample is left to its spectrum when that needs more than 30 halvings (an eigenvalue
//! within rounding of the axis), when |f| falls below 10⁻⁸ on the way, or when −Δ/π is not
//! within 1/4 of an integer; every sample gets its spectrum when A_cl is not stable by
//! 10⁻⁸ρ (its uncontrollable modes are eigenvalues of every sample).

use super::gain::Response;
use super::{finite, par_map, stability_margin};
use crate::check;
use crate::error::{Error, Result};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Par, Side, c64};

/// The energy certificate proves max Re λ < −CERT_MARGIN · ρ (module docs).
pub const CERT_MARGIN: f64 = 1e-6;

/// Largest |x_ij − x_ji| accepted as rounding, relative to the largest |x_ij|.
const SYMMETRY_TOL: f64 = 1e-13;

fn nearly_symmetric(x: MatRef<'_, f64>) -> bool {
    let n = x.nrows();
    let mut big = 0.0f64;
    let mut skew = 0.0f64;
    for j in 0..n {
        for i in 0..n {
            big = big.max(x[(i, j)].abs());
            if i > j {
                skew = skew.max((x[(i, j)] - x[(j, i)]).abs());
            }
        }
    }
    skew <= SYMMETRY_TOL * big
}

/// True when M q″ + D̃ q′ + K̃ q = 0 is certified stable by its energy (module docs); false
/// when the certificate does not apply or does not decide (the caller then computes the
/// spectrum). Works on the symmetric parts of D̃, K̃ after the congruence with M = LLᵀ.
pub fn energy_certified(m: MatRef<'_, f64>, d: MatRef<'_, f64>, k: MatRef<'_, f64>) -> bool {
    let n = m.nrows();
    if n == 0 || !(nearly_symmetric(m) && nearly_symmetric(d) && nearly_symmetric(k)) {
        return false;
    }
    let sym = |x: MatRef<'_, f64>| Mat::from_fn(n, n, |i, j| 0.5 * (x[(i, j)] + x[(j, i)]));
    // S_X = L⁻¹ X L⁻ᵀ (M = LLᵀ); a diagonal M is a scaling
    let diagonal = (0..n).all(|j| (0..n).all(|i| i == j || m[(i, j)] == 0.0));
    let congruent: Box<dyn Fn(Mat<f64>) -> Mat<f64>> = if diagonal {
        if !(0..n).all(|i| m[(i, i)] > 0.0 && m[(i, i)].is_finite()) {
            return false;
        }
        let s: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].sqrt()).collect();
        Box::new(move |x: Mat<f64>| Mat::from_fn(n, n, |i, j| x[(i, j)] * s[i] * s[j]))
    } else {
        let Ok(ch) = sym(m).llt(Side::Lower) else {
            return false;
        };
        let l = ch.L().to_owned();
        Box::new(move |mut x: Mat<f64>| {
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l.as_ref(),
                x.as_mut(),
                Par::Seq,
            );
            let mut y = x.transpose().to_owned();
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l.as_ref(),
                y.as_mut(),
                Par::Seq,
            );
            Mat::from_fn(n, n, |i, j| 0.5 * (y[(i, j)] + y[(j, i)]))
        })
    };
    let (sd, sk) = (congruent(sym(d)), congruent(sym(k)));
    // Gershgorin upper bounds of λ_max
    let gersh = |s: &Mat<f64>| {
        (0..n)
            .map(|i| (0..n).map(|j| s[(i, j)].abs()).sum::<f64>())
            .fold(0.0f64, f64::max)
    };
    let (d_b, k_b) = (gersh(&sd), gersh(&sk));
    if !(d_b.is_finite() && k_b.is_finite() && d_b > 0.0 && k_b > 0.0) {
        return false;
    }
    let t = CERT_MARGIN * k_b.sqrt().max(d_b);
    let slack = 64.0 * n as f64 * f64::EPSILON;
    let pd = |s: &Mat<f64>, shift: f64| {
        let x = Mat::from_fn(n, n, |i, j| s[(i, j)] - if i == j { shift } else { 0.0 });
        x.llt(Side::Lower).is_ok()
    };
    pd(&sd, 2.0 * t + slack * d_b) && pd(&sk, t * d_b + slack * k_b)
}

/// The energy certificate on band storage, for a diagonal M and D̃, K̃ within a half
/// bandwidth b common to every sample (found once from the fixed parts, the terms and B G H):
/// O(n b²) per sample instead of O(n³) — a finite-element mesh numbered along its length has
/// b ≪ n. The same test as [`energy_certified`] (symmetric parts, the congruence with M,
/// Gershgorin bounds, two shifted Cholesky factorisations).
struct Banded {
    n: usize,
    b: usize,
    /// Lower bands, column major: entry (i, j), i ≥ j, at j·(b + 1) + i − j, of the symmetric
    /// parts of D_fix − BGH_v and K_fix − BGH_q.
    d0: Vec<f64>,
    k0: Vec<f64>,
    /// The diagonal of M_fix.
    m0: Vec<f64>,
    /// Largest |x_ij − x_ji| of D_fix − BGH_v and K_fix − BGH_q (the terms are symmetric).
    skew: [f64; 2],
}

impl Banded {
    /// None when M is not diagonal or the band is not narrow (b > n/4).
    fn new(el: &Elements, bgh: MatRef<'_, f64>) -> Option<Self> {
        let n = el.n;
        let [mf, df, kf] = &el.fixed;
        let mut b = 0usize;
        for j in 0..n {
            for i in 0..n {
                if i != j && mf[(i, j)] != 0.0 {
                    return None;
                }
                if df[(i, j)] != 0.0
                    || kf[(i, j)] != 0.0
                    || bgh[(i, j)] != 0.0
                    || bgh[(i, j + n)] != 0.0
                {
                    b = b.max(i.abs_diff(j));
                }
            }
        }
        for term in &el.terms {
            if term.kind == 0 && term.idx.len() > 1 {
                return None;
            }
            if let (Some(lo), Some(hi)) = (term.idx.iter().min(), term.idx.iter().max()) {
                b = b.max(hi - lo);
            }
        }
        if n == 0 || 4 * b > n {
            return None;
        }
        let w = b + 1;
        let mut skew = [0.0f64; 2];
        let mut band = |x: &Mat<f64>, off: usize, which: usize| {
            let mut out = vec![0.0; w * n];
            for j in 0..n {
                for i in j..(j + w).min(n) {
                    let (xij, xji) = (x[(i, j)] - bgh[(i, j + off)], x[(j, i)] - bgh[(j, i + off)]);
                    out[j * w + i - j] = 0.5 * (xij + xji);
                    skew[which] = skew[which].max((xij - xji).abs());
                }
            }
            out
        };
        let d0 = band(df, n, 0);
        let k0 = band(kf, 0, 1);
        Some(Self {
            n,
            b,
            d0,
            k0,
            m0: (0..n).map(|i| mf[(i, i)]).collect(),
            skew,
        })
    }

    /// Whether the sample with term weights `w` is certified stable.
    fn certified(&self, el: &Elements, w: &[f64]) -> bool {
        let (n, wd) = (self.n, self.b + 1);
        let mut m = self.m0.clone();
        let mut d = self.d0.clone();
        let mut k = self.k0.clone();
        for (term, &wt) in el.terms.iter().zip(w) {
            match term.kind {
                0 => {
                    if let (Some(&i), Some(&v)) = (term.idx.first(), term.val.first()) {
                        m[i] += wt * v * v;
                    }
                }
                kind => {
                    let x = if kind == 1 { &mut d } else { &mut k };
                    for (a, &j) in term.idx.iter().enumerate() {
                        let s = wt * term.val[a];
                        for (bi, &i) in term.idx.iter().enumerate() {
                            if i >= j {
                                x[j * wd + i - j] += s * term.val[bi];
                            }
                        }
                    }
                }
            }
        }
        if !m.iter().all(|&v| v > 0.0 && v.is_finite()) {
            return false;
        }
        let big = |x: &[f64]| x.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        if self.skew[0] > SYMMETRY_TOL * big(&d) || self.skew[1] > SYMMETRY_TOL * big(&k) {
            return false;
        }
        // S = M^(−1/2) X M^(−1/2)
        let s: Vec<f64> = m.iter().map(|v| 1.0 / v.sqrt()).collect();
        for x in [&mut d, &mut k] {
            for j in 0..n {
                for i in j..(j + wd).min(n) {
                    x[j * wd + i - j] *= s[i] * s[j];
                }
            }
        }
        // Gershgorin bounds of λ_max: row i holds (i, i − e) and, by symmetry, (i + e, i)
        let gersh = |x: &[f64]| {
            let mut rows = vec![0.0f64; n];
            for j in 0..n {
                for i in j..(j + wd).min(n) {
                    let v = x[j * wd + i - j].abs();
                    rows[i] += v;
                    if i != j {
                        rows[j] += v;
                    }
                }
            }
            rows.into_iter().fold(0.0f64, f64::max)
        };
        let (d_b, k_b) = (gersh(&d), gersh(&k));
        if !(d_b.is_finite() && k_b.is_finite() && d_b > 0.0 && k_b > 0.0) {
            return false;
        }
        let t = CERT_MARGIN * k_b.sqrt().max(d_b);
        let slack = 64.0 * n as f64 * f64::EPSILON;
        band_pd(d, n, wd, 2.0 * t + slack * d_b) && band_pd(k, n, wd, t * d_b + slack * k_b)
    }
}

/// Whether the symmetric band matrix X − shift·I (lower band `x`, width `wd` = b + 1) is
/// positive definite: a Cholesky factorisation in place, right looking.
fn band_pd(mut x: Vec<f64>, n: usize, wd: usize, shift: f64) -> bool {
    for j in 0..n {
        x[j * wd] -= shift;
    }
    for j in 0..n {
        let djj = x[j * wd];
        if !(djj > 0.0 && djj.is_finite()) {
            return false;
        }
        let l = djj.sqrt();
        let len = (wd - 1).min(n - 1 - j);
        let (col, rest) = x[j * wd..].split_at_mut(wd);
        col[0] = l;
        for v in &mut col[1..=len] {
            *v /= l;
        }
        for kk in 1..=len {
            let lkj = col[kk];
            if lkj == 0.0 {
                continue;
            }
            // column j + kk, rows j + kk ..= j + len
            let ck = &mut rest[(kk - 1) * wd..(kk - 1) * wd + (len - kk + 1)];
            for (v, &lij) in ck.iter_mut().zip(&col[kk..=len]) {
                *v -= lij * lkj;
            }
        }
    }
    true
}

/// Stiffness, damping, mass (the `kinds` code 0, 1, 2).
const KINDS: usize = 3;

/// One elementary term w a aᵀ: its kind, group and the non-zeros of a.
#[derive(Debug, Clone)]
struct Term {
    kind: usize,
    group: usize,
    idx: Vec<usize>,
    val: Vec<f64>,
}

/// The element description of a structure (module docs).
#[derive(Debug, Clone)]
pub struct Elements {
    n: usize,
    groups: usize,
    terms: Vec<Term>,
    /// M_fix, D_fix, K_fix.
    fixed: [Mat<f64>; 3],
}

impl Elements {
    /// `vectors` (n × n_t): the term vectors a_t; `kinds[t]` 0 stiffness, 1 damping, 2 mass;
    /// `groups[t]`: the index of the random factor of term t; the fixed parts (n × n).
    pub fn new(
        vectors: MatRef<'_, f64>,
        kinds: &[i64],
        groups: &[i64],
        m_fix: MatRef<'_, f64>,
        d_fix: MatRef<'_, f64>,
        k_fix: MatRef<'_, f64>,
    ) -> Result<Self> {
        let n = vectors.nrows();
        let nt = vectors.ncols();
        check::finite("vectors", vectors)?;
        for (name, m) in [("M_fix", m_fix), ("D_fix", d_fix), ("K_fix", k_fix)] {
            check::shape(name, m, Some(n), Some(n))?;
            check::finite(name, m)?;
        }
        if kinds.len() != nt || groups.len() != nt {
            return Err(Error::input(format!(
                "kinds, groups: expected {nt} entries (one per term), found {} and {}",
                kinds.len(),
                groups.len()
            )));
        }
        let mut terms = Vec::with_capacity(nt);
        let mut ng = 0;
        for t in 0..nt {
            let kind = match kinds[t] {
                2 => 0,
                1 => 1,
                0 => 2,
                k => {
                    return Err(Error::input(format!(
                        "kinds[{t}]: expected 0 (stiffness), 1 (damping) or 2 (mass), got {k}"
                    )));
                }
            };
            let group = usize::try_from(groups[t])
                .map_err(|_| Error::input(format!("groups[{t}]: must be >= 0")))?;
            ng = ng.max(group + 1);
            let (idx, val): (Vec<usize>, Vec<f64>) = (0..n)
                .filter(|&i| vectors[(i, t)] != 0.0)
                .map(|i| (i, vectors[(i, t)]))
                .unzip();
            terms.push(Term {
                kind,
                group,
                idx,
                val,
            });
        }
        Ok(Self {
            n,
            groups: ng,
            terms,
            fixed: [m_fix.to_owned(), d_fix.to_owned(), k_fix.to_owned()],
        })
    }

    /// Number of random factors (groups).
    pub fn groups(&self) -> usize {
        self.groups
    }

    /// M, D, K for the term weights `w`.
    fn matrices(&self, w: &[f64]) -> [Mat<f64>; 3] {
        let mut out = self.fixed.clone();
        for (t, term) in self.terms.iter().enumerate() {
            let m = &mut out[term.kind];
            let wt = w[t];
            for (a, &j) in term.idx.iter().enumerate() {
                let s = wt * term.val[a];
                for (b, &i) in term.idx.iter().enumerate() {
                    m[(i, j)] += s * term.val[b];
                }
            }
        }
        debug_assert_eq!(KINDS, out.len());
        out
    }
}

/// A = [0 I; M⁻¹(BGH − [K D])] (LU with partial pivoting of M).
fn state_matrix(m: &Mat<f64>, d: &Mat<f64>, k: &Mat<f64>, bgh: MatRef<'_, f64>) -> Mat<f64> {
    let n = m.nrows();
    let rhs = Mat::from_fn(n, 2 * n, |i, j| {
        bgh[(i, j)] - if j < n { k[(i, j)] } else { d[(i, j - n)] }
    });
    let low = m.partial_piv_lu().solve(&rhs);
    Mat::from_fn(2 * n, 2 * n, |i, j| {
        if i < n {
            if j == i + n { 1.0 } else { 0.0 }
        } else {
            low[(i - n, j)]
        }
    })
}

fn check_errors(errors: &[f64]) -> Result<()> {
    if errors.iter().all(|e| e.is_finite() && *e > 0.0 && *e < 1.0) {
        Ok(())
    } else {
        Err(Error::input(format!(
            "errors: each relative error level must lie in (0, 1), got {errors:?}"
        )))
    }
}

/// Unstable flags `[level][sample]` of the element-error samples: weights `w` (one per term),
/// draws `xi` (samples × groups), `bgh` = B G H (n × 2n), `clip`: factors clipped at 0.
///
/// Errors: shapes, non-finite input (`Input`); a perturbed matrix that is not finite (a
/// singular perturbed M, `Input` naming the sample); the eigenvalue solver's errors;
/// `Interrupted`.
pub fn element_flags(
    el: &Elements,
    w: &[f64],
    xi: MatRef<'_, f64>,
    errors: &[f64],
    bgh: MatRef<'_, f64>,
    clip: bool,
) -> Result<Vec<Vec<bool>>> {
    let n = el.n;
    if w.len() != el.terms.len() {
        return Err(Error::input(format!(
            "w: expected {} weights (one per term), found {}",
            el.terms.len(),
            w.len()
        )));
    }
    finite("w", w)?;
    check::shape("xi", xi, None, Some(el.groups))?;
    check::finite("xi", xi)?;
    check::shape("BGH", bgh, Some(n), Some(2 * n))?;
    check::finite("BGH", bgh)?;
    check_errors(errors)?;
    let s = xi.nrows();
    let banded = Banded::new(el, bgh);
    let flags = par_map(errors.len() * s, |job| {
        let (e, i) = (errors[job / s.max(1)], job % s.max(1));
        let wi: Vec<f64> = el
            .terms
            .iter()
            .enumerate()
            .map(|(t, term)| {
                let f = 1.0 + e * xi[(i, term.group)];
                w[t] * if clip { f.max(0.0) } else { f }
            })
            .collect();
        if let Some(bd) = &banded {
            if bd.certified(el, &wi) {
                return Ok(false);
            }
        }
        let [m, d, k] = el.matrices(&wi);
        if banded.is_none() {
            let dt = Mat::from_fn(n, n, |r, c| d[(r, c)] - bgh[(r, c + n)]);
            let kt = Mat::from_fn(n, n, |r, c| k[(r, c)] - bgh[(r, c)]);
            if energy_certified(m.as_ref(), dt.as_ref(), kt.as_ref()) {
                return Ok(false);
            }
        }
        let a = state_matrix(&m, &d, &k, bgh);
        if !check::fro(a.as_ref()).is_finite() {
            return Err(Error::input(format!(
                "xi: sample {i} at error level {e} gives a singular mass matrix"
            )));
        }
        Ok(stability_margin(a.as_ref(), Par::Seq)? >= 0.0)
    })?;
    Ok(flags.chunks(s.max(1)).map(|c| c.to_vec()).collect())
}

/// Largest phase step of det(I − ΔG T(jω)) between neighbouring frequencies that the
/// winding count accepts (else the step is halved).
const PHASE_STEP: f64 = std::f64::consts::FRAC_PI_4;
/// Most halvings of one grid interval for one sample.
const WINDING_DEPTH: usize = 30;
/// |det(I − ΔG T(jω))| below this (it tends to 1 as ω → ∞): an eigenvalue near the axis,
/// the sample is left to its spectrum.
const DET_FLOOR: f64 = 1e-8;
/// The nominal closed loop must have max Re λ < −NOMINAL_MARGIN · ρ for the winding count
/// (its uncontrollable modes are eigenvalues of every sample).
const NOMINAL_MARGIN: f64 = 1e-8;

/// The gain-error samples by the argument principle (module docs): T(jω) = H (jωI −
/// A_cl)⁻¹ [0; M⁻¹B] (p × m) of the nominal closed loop on the grid that resolves its poles,
/// shared by every sample and level.
struct Winding {
    resp: Response,
    /// T at `resp.omegas`.
    grid: Vec<Mat<c64>>,
}

impl Winding {
    /// None when the nominal closed loop is not stable with the margin, or T cannot be
    /// evaluated on the grid (every sample then gets its spectrum).
    fn new(
        a_cl: MatRef<'_, f64>,
        u: MatRef<'_, f64>,
        h: MatRef<'_, f64>,
        scale: f64,
        par: Par,
    ) -> Result<Option<Self>> {
        let resp = Response::new(a_cl, u, h, scale, par, true)?;
        let re = resp
            .poles
            .iter()
            .map(|z| z.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let rho = resp
            .poles
            .iter()
            .map(|z| z.0.hypot(z.1))
            .fold(0.0, f64::max);
        if re.is_nan() || re >= -NOMINAL_MARGIN * rho {
            return Ok(None);
        }
        let ws = &resp.omegas;
        let chunk = 64;
        let parts = par_map(ws.len().div_ceil(chunk), |k| {
            let mut work = Vec::new();
            Ok(resp
                .at_many(&ws[k * chunk..((k + 1) * chunk).min(ws.len())], &mut work)
                .into_iter()
                .collect::<Option<Vec<_>>>())
        })?;
        let grid: Option<Vec<Mat<c64>>> =
            parts
                .into_iter()
                .try_fold(Vec::with_capacity(ws.len()), |mut acc, part| {
                    acc.extend(part?);
                    Some(acc)
                });
        Ok(grid.map(|grid| Self { resp, grid }))
    }

    /// Whether A_cl + [0; M⁻¹B] ΔG H has an eigenvalue in the closed right half-plane,
    /// from the winding of det(I − ΔG T(jω)) over ω ≥ 0; None when undecided.
    fn unstable(&self, dg: &Mat<f64>, work: &mut Vec<f64>) -> Option<bool> {
        let ws = &self.resp.omegas;
        let mut prev = (ws[0], det_gap(dg, &self.grid[0])?);
        let mut phase = 0.0;
        for (&w, t) in ws.iter().zip(&self.grid).skip(1) {
            let next = (w, det_gap(dg, t)?);
            phase += self.step(prev, next, dg, 0, work)?;
            prev = next;
        }
        // beyond the grid's last point (100 times the largest pole) f → 1
        let last = prev.1;
        if (last - c64::new(1.0, 0.0)).norm() > 0.5 {
            return None;
        }
        phase -= last.arg();
        // Z − P = −(winding over the whole axis) = −2 phase / 2π, P = 0
        let z = -phase / std::f64::consts::PI;
        let zr = z.round();
        ((z - zr).abs() <= 0.25).then_some(zr >= 0.5)
    }

    /// The phase change of f from `a` to `b`, halving the step until it is small.
    fn step(
        &self,
        a: (f64, c64),
        b: (f64, c64),
        dg: &Mat<f64>,
        depth: usize,
        work: &mut Vec<f64>,
    ) -> Option<f64> {
        let r = b.1 / a.1;
        if r.arg().abs() <= PHASE_STEP && (0.5..=2.0).contains(&r.norm()) {
            return Some(r.arg());
        }
        let wm = 0.5 * (a.0 + b.0);
        if depth == WINDING_DEPTH || !(wm > a.0 && wm < b.0) {
            return None;
        }
        let mid = (wm, det_gap(dg, &self.resp.at(wm, work)?)?);
        Some(self.step(a, mid, dg, depth + 1, work)? + self.step(mid, b, dg, depth + 1, work)?)
    }
}

/// det(I − ΔG T) (m × m, by Gaussian elimination with partial pivoting); None when its
/// modulus is below [`DET_FLOOR`] or not finite.
fn det_gap(dg: &Mat<f64>, t: &Mat<c64>) -> Option<c64> {
    let (m, p) = (dg.nrows(), dg.ncols());
    let mut x = vec![c64::new(0.0, 0.0); m * m];
    for r in 0..m {
        for s in 0..m {
            let mut acc = c64::new(if r == s { 1.0 } else { 0.0 }, 0.0);
            for k in 0..p {
                acc -= t[(k, s)] * dg[(r, k)];
            }
            x[r * m + s] = acc;
        }
    }
    let mut det = c64::new(1.0, 0.0);
    for k in 0..m {
        let piv = (k..m).max_by(|&i, &j| x[i * m + k].norm().total_cmp(&x[j * m + k].norm()))?;
        if piv != k {
            for j in 0..m {
                x.swap(k * m + j, piv * m + j);
            }
            det = -det;
        }
        let d = x[k * m + k];
        if d == c64::new(0.0, 0.0) {
            return None;
        }
        det *= d;
        for i in k + 1..m {
            let l = x[i * m + k] / d;
            for j in k + 1..m {
                let v = x[k * m + j];
                x[i * m + j] -= l * v;
            }
        }
    }
    (det.is_finite() && det.norm() >= DET_FLOOR).then_some(det)
}

/// Unstable flags `[level][sample]` of the gain-error samples A_open + [0; M⁻¹B (G ∘ (1 + ε
/// Ξ_s)) H]: `a_open` (2n × 2n), `mb` = M⁻¹B (n × m), `g` (m × p), `h` (p × 2n); `xg` holds
/// the draws Ξ_s row-major, sample after sample (samples · m · p entries). Samples are
/// decided by the winding count of the nominal loop's transfer where it applies (module
/// docs), else by their spectrum.
pub fn gain_flags(
    a_open: MatRef<'_, f64>,
    mb: MatRef<'_, f64>,
    g: MatRef<'_, f64>,
    h: MatRef<'_, f64>,
    xg: &[f64],
    errors: &[f64],
) -> Result<Vec<Vec<bool>>> {
    let n2 = check::square("A_open", a_open)?;
    check::finite("A_open", a_open)?;
    if !n2.is_multiple_of(2) {
        return Err(Error::input(format!(
            "A_open: expected an even size (positions and velocities), found {n2}"
        )));
    }
    let n = n2 / 2;
    check::shape("MB", mb, Some(n), None)?;
    check::finite("MB", mb)?;
    let m = mb.ncols();
    check::shape("G", g, Some(m), None)?;
    check::finite("G", g)?;
    let p = g.ncols();
    check::shape("H", h, Some(p), Some(n2))?;
    check::finite("H", h)?;
    finite("xg", xg)?;
    check_errors(errors)?;
    let per = m * p;
    if per == 0 || !xg.len().is_multiple_of(per) {
        return Err(Error::input(format!(
            "xg: expected a multiple of m·p = {per} entries, found {}",
            xg.len()
        )));
    }
    let s = xg.len() / per;
    let winding = if s == 0 {
        None
    } else {
        let low = mb * g * h;
        let a_cl = Mat::from_fn(n2, n2, |r, c| {
            a_open[(r, c)] + if r >= n { low[(r - n, c)] } else { 0.0 }
        });
        let u = Mat::from_fn(n2, m, |r, c| if r >= n { mb[(r - n, c)] } else { 0.0 });
        // T below this size cannot move det(I − ΔG T) from 1 visibly
        let emax = errors.iter().fold(0.0f64, |a, &e| a.max(e.abs()));
        let scale = 1e-3 / (emax * check::fro(g)).max(f64::MIN_POSITIVE);
        Winding::new(
            a_cl.as_ref(),
            u.as_ref(),
            h,
            scale,
            crate::lyapunov::default_parallelism(),
        )?
    };
    let flags = par_map(errors.len() * s, |job| {
        let (e, i) = (errors[job / s], job % s);
        let x = &xg[i * per..(i + 1) * per];
        if let Some(wd) = &winding {
            let dg = Mat::from_fn(m, p, |r, c| g[(r, c)] * e * x[r * p + c]);
            if let Some(unstable) = wd.unstable(&dg, &mut Vec::new()) {
                return Ok(unstable);
            }
        }
        let gs = Mat::from_fn(m, p, |r, c| g[(r, c)] * (1.0 + e * x[r * p + c]));
        let low = mb * &gs * h;
        let a = Mat::from_fn(n2, n2, |r, c| {
            a_open[(r, c)] + if r >= n { low[(r - n, c)] } else { 0.0 }
        });
        Ok(stability_margin(a.as_ref(), Par::Seq)? >= 0.0)
    })?;
    Ok(flags.chunks(s).map(|c| c.to_vec()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    /// A 3-mass chain: springs k between masses (and to ground), dampers d, masses m.
    fn chain() -> (Mat<f64>, Vec<i64>, Vec<f64>) {
        // terms: k1 (ground–1), k2 (1–2), k3 (2–3), d1, d2, d3, m1, m2, m3
        let v = |t: usize| -> [f64; 3] {
            match t % 3 {
                0 => [1.0, 0.0, 0.0],
                1 => [1.0, -1.0, 0.0],
                _ => [0.0, 1.0, -1.0],
            }
        };
        let vectors = Mat::from_fn(3, 9, |i, t| {
            if t < 6 {
                v(t)[i]
            } else if i == t - 6 {
                1.0
            } else {
                0.0
            }
        });
        let kinds = vec![0, 0, 0, 1, 1, 1, 2, 2, 2];
        let w = vec![4.0, 3.0, 2.0, 0.02, 0.03, 0.01, 1.0, 2.0, 1.5];
        (vectors, kinds, w)
    }

    #[test]
    fn flags_do_not_depend_on_the_thread_count() {
        let (vec, kinds, w) = chain();
        let groups: Vec<i64> = (0..9).collect();
        let el = unfixed(&vec, &kinds, &groups);
        // a non-collocated velocity feedback: force at mass 1 from the velocity of mass 3
        let bgh = Mat::from_fn(3, 6, |i, j| if i == 0 && j == 5 { -0.05 } else { 0.0 });
        let mut rng = TestRng::seed_from_u64(5);
        let xi = Mat::from_fn(64, 9, |_, _| 2.0 * rng.uniform::<f64>() - 1.0);
        let errs = [0.05, 0.5, 0.9];
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| element_flags(&el, &w, xi.as_ref(), &errs, bgh.as_ref(), false))
                .unwrap()
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        // Each flag is the sign of the margin of the matrix built independently here.
        for (l, &e) in errs.iter().enumerate() {
            for s in 0..64 {
                let wi: Vec<f64> = (0..9).map(|t| w[t] * (1.0 + e * xi[(s, t)])).collect();
                let z = Mat::<f64>::zeros(3, 3);
                let mut mdk = [z.clone(), z.clone(), z];
                for t in 0..9 {
                    let slot = [2, 1, 0][kinds[t] as usize];
                    let a = vec.col(t);
                    mdk[slot] += wi[t] * (a * a.transpose());
                }
                let a = state_matrix(&mdk[0], &mdk[1], &mdk[2], bgh.as_ref());
                let ev = a.eigenvalues().unwrap();
                let re = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(one[l][s], re >= 0.0, "level {e} sample {s}: max Re λ {re}");
            }
        }
        // the case is not trivial: some samples are unstable at the largest level, and the
        // count grows with the level
        let count = |l: usize| one[l].iter().filter(|&&f| f).count();
        assert!(
            count(2) > 0 && count(0) <= count(2),
            "{:?}",
            [0, 1, 2].map(count)
        );
    }

    #[test]
    fn energy_certificate_is_sound_and_decides_symmetric_loops() {
        let mut rng = TestRng::seed_from_u64(11);
        let spd = |rng: &mut TestRng, n: usize, scale: f64, shift: f64| {
            let x = Mat::from_fn(n, n, |_, _| rng.uniform::<f64>() - 0.5);
            Mat::from_fn(n, n, |i, j| {
                scale * (0..n).map(|k| x[(i, k)] * x[(j, k)]).sum::<f64>()
                    + if i == j { shift } else { 0.0 }
            })
        };
        let mut certified = 0;
        for trial in 0..40 {
            let n = 2 + trial % 9;
            let m = spd(&mut rng, n, 1.0, 0.1);
            // every third trial: a damping with a negative eigenvalue (not certifiable)
            let d = spd(&mut rng, n, 0.05, if trial % 3 == 0 { -0.2 } else { 1e-3 });
            let k = spd(&mut rng, n, 100.0, 1.0);
            let cert = energy_certified(m.as_ref(), d.as_ref(), k.as_ref());
            let z = Mat::<f64>::zeros(n, 2 * n);
            let a = state_matrix(&m, &d, &k, z.as_ref());
            let ev = a.eigenvalues().unwrap();
            let re = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            let rho = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
            if cert {
                certified += 1;
                assert!(
                    re < -CERT_MARGIN * rho,
                    "trial {trial}: certified, max Re λ {re}"
                );
            }
            if trial % 3 == 0 {
                assert!(!cert, "trial {trial}: an indefinite damping was certified");
            }
        }
        assert!(certified >= 20, "{certified}");
        // a non-symmetric stiffness (non-collocated position feedback) is never certified
        let m = Mat::<f64>::identity(2, 2);
        let d = Mat::<f64>::identity(2, 2);
        let k = Mat::from_fn(2, 2, |i, j| [[2.0, 0.5], [0.0, 2.0]][i][j]);
        assert!(!energy_certified(m.as_ref(), d.as_ref(), k.as_ref()));
        // a collocated loop of the chain: certified samples, and the same flags as spectra
        let (vec, kinds, w) = chain();
        let groups: Vec<i64> = (0..9).collect();
        let el = unfixed(&vec, &kinds, &groups);
        // u = −0.3 q₃ − 0.05 q₃′ at mass 3 (symmetric, collocated)
        let bgh = Mat::from_fn(3, 6, |i, j| match (i, j) {
            (2, 2) => -0.3,
            (2, 5) => -0.05,
            _ => 0.0,
        });
        let xi = Mat::from_fn(32, 9, |_, _| 2.0 * rng.uniform::<f64>() - 1.0);
        let flags = element_flags(&el, &w, xi.as_ref(), &[0.1, 0.9], bgh.as_ref(), false).unwrap();
        let mut decided = 0;
        for (l, &e) in [0.1, 0.9].iter().enumerate() {
            for s in 0..32 {
                let wi: Vec<f64> = (0..9).map(|t| w[t] * (1.0 + e * xi[(s, t)])).collect();
                let [mm, dd, kk] = el.matrices(&wi);
                let dt = Mat::from_fn(3, 3, |r, c| dd[(r, c)] - bgh[(r, c + 3)]);
                let kt = Mat::from_fn(3, 3, |r, c| kk[(r, c)] - bgh[(r, c)]);
                decided += energy_certified(mm.as_ref(), dt.as_ref(), kt.as_ref()) as usize;
                let a = state_matrix(&mm, &dd, &kk, bgh.as_ref());
                let ev = a.eigenvalues().unwrap();
                let re = ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(flags[l][s], re >= 0.0, "level {e} sample {s}");
            }
        }
        assert!(decided > 32, "{decided}");
    }

    /// Elements without fixed parts.
    fn unfixed(vec: &Mat<f64>, kinds: &[i64], groups: &[i64]) -> Elements {
        let n = vec.nrows();
        let z = Mat::<f64>::zeros(n, n);
        Elements::new(
            vec.as_ref(),
            kinds,
            groups,
            z.as_ref(),
            z.as_ref(),
            z.as_ref(),
        )
        .unwrap()
    }

    /// The band certificate takes the same decisions as the dense one on a 16-mass chain
    /// (half bandwidth 1) with a collocated loop, with certified and uncertifiable samples
    /// (every other sample drives a damper negative), in two unit scales.
    #[test]
    fn band_certificate_matches_the_dense_one() {
        let q = 16;
        let mut rng = TestRng::seed_from_u64(5);
        for scale in [1.0, 1e9] {
            let mut cols: Vec<Vec<f64>> = Vec::new();
            let (mut kinds, mut w) = (Vec::new(), Vec::new());
            for i in 0..q {
                let mut v = vec![0.0; q];
                v[i] = 1.0;
                if i + 1 < q {
                    v[i + 1] = -1.0;
                }
                cols.push(v.clone());
                kinds.push(0); // spring i (to the wall for the last)
                w.push(scale * (1.0 + 0.1 * i as f64));
                cols.push(v);
                kinds.push(1); // damper i
                w.push(0.02 * scale.sqrt());
                let mut e = vec![0.0; q];
                e[i] = 1.0;
                cols.push(e);
                kinds.push(2); // mass i
                w.push(1.0 + 0.05 * i as f64);
            }
            let nt = cols.len();
            let vec = Mat::from_fn(q, nt, |i, t| cols[t][i]);
            let groups: Vec<i64> = (0..nt as i64).collect();
            let el = unfixed(&vec, &kinds, &groups);
            let bgh = Mat::from_fn(q, 2 * q, |i, j| match (i, j) {
                (i, j) if i == q - 1 && j == q - 1 => -0.3 * scale,
                (i, j) if i == q - 1 && j == 2 * q - 1 => -0.05 * scale.sqrt(),
                _ => 0.0,
            });
            let band = Banded::new(&el, bgh.as_ref()).expect("a chain is banded");
            assert_eq!(band.b, 1);
            let (mut yes, mut no) = (0, 0);
            for s in 0..60 {
                let e = [0.05, 0.5, 0.95][s % 3];
                let mut wi: Vec<f64> = w
                    .iter()
                    .map(|&x| x * (1.0 + e * (2.0 * rng.uniform::<f64>() - 1.0)))
                    .collect();
                if s % 2 == 1 {
                    wi[3 * 5 + 1] *= -0.2; // damper 5 negative
                }
                let [mm, dd, kk] = el.matrices(&wi);
                let dt = Mat::from_fn(q, q, |r, c| dd[(r, c)] - bgh[(r, c + q)]);
                let kt = Mat::from_fn(q, q, |r, c| kk[(r, c)] - bgh[(r, c)]);
                let dense = energy_certified(mm.as_ref(), dt.as_ref(), kt.as_ref());
                assert_eq!(band.certified(&el, &wi), dense, "scale {scale} sample {s}");
                if dense {
                    yes += 1;
                } else {
                    no += 1;
                }
            }
            assert!(yes > 0 && no > 0, "{yes} certified, {no} not");
        }
    }

    #[test]
    fn bad_input_is_refused_by_name() {
        let (vec, kinds, w) = chain();
        let groups: Vec<i64> = (0..9).collect();
        let el = unfixed(&vec, &kinds, &groups);
        let z = Mat::<f64>::zeros(3, 3);
        let xi = Mat::<f64>::zeros(2, 9);
        let bgh = Mat::<f64>::zeros(3, 6);
        let e = element_flags(&el, &w, xi.as_ref(), &[1.5], bgh.as_ref(), false).unwrap_err();
        assert!(e.msg.starts_with("errors:"), "{}", e.msg);
        let e = element_flags(&el, &w[..3], xi.as_ref(), &[0.1], bgh.as_ref(), false).unwrap_err();
        assert!(e.msg.starts_with("w:"), "{}", e.msg);
        let bad = Elements::new(
            vec.as_ref(),
            &[7; 9],
            &groups,
            z.as_ref(),
            z.as_ref(),
            z.as_ref(),
        );
        assert!(bad.unwrap_err().msg.starts_with("kinds[0]"));
        let a = Mat::<f64>::zeros(4, 4);
        let e = gain_flags(
            a.as_ref(),
            z.as_ref(),
            z.as_ref(),
            z.as_ref(),
            &[0.0; 5],
            &[0.1],
        )
        .unwrap_err();
        assert!(
            e.msg.starts_with("MB:") || e.msg.starts_with("H:"),
            "{}",
            e.msg
        );
    }

    #[test]
    fn gain_flags_match_a_direct_check() {
        // one mass, u = g1 q + g2 q': stable iff k − g1 > 0 and d − g2 > 0
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1.0, -0.1]][i][j]);
        let mb = Mat::from_fn(1, 1, |_, _| 1.0);
        let g = Mat::from_fn(1, 2, |_, j| [-0.5, 0.08][j]);
        let h = Mat::<f64>::identity(2, 2);
        // Ξ = (0, 1): damping −0.1 + 0.08(1 + ε) > 0 fails for ε > 0.25
        let xg = [0.0, 1.0, 0.0, -1.0];
        let f = gain_flags(
            a.as_ref(),
            mb.as_ref(),
            g.as_ref(),
            h.as_ref(),
            &xg,
            &[0.2, 0.3],
        )
        .unwrap();
        assert_eq!(f, vec![vec![false, false], vec![true, false]]);
    }

    /// A lightly damped chain of `q` masses (ω ~ `scale`) in first-order form, two actuators
    /// at the first masses, sensors (position, velocity) at the last two: (A_open, M⁻¹B, H).
    fn noncollocated(q: usize, scale: f64) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
        let n = 2 * q;
        let k = scale * scale;
        let mut a = Mat::<f64>::zeros(n, n);
        let mass = |i: usize| 1.0 + 0.3 * (i % 3) as f64;
        for i in 0..q {
            a[(i, q + i)] = 1.0;
            for (j, s) in [(i, 2.0), (i.wrapping_sub(1), -1.0), (i + 1, -1.0)] {
                if j < q {
                    a[(q + i, j)] -= s * k / mass(i);
                    a[(q + i, q + j)] -= s * 0.004 * scale / mass(i);
                }
            }
        }
        let mb = Mat::from_fn(q, 2, |i, j| if i == j { 1.0 / mass(i) } else { 0.0 });
        let h = Mat::from_fn(4, n, |r, c| {
            let node = q - 1 - r % 2;
            if (r < 2 && c == node) || (r >= 2 && c == q + node) {
                1.0
            } else {
                0.0
            }
        });
        (a, mb, h)
    }

    #[test]
    fn winding_count_gives_the_spectrum_flags() {
        let mut rng = TestRng::seed_from_u64(3);
        for (q, scale) in [(15, 1.0), (24, 3e3)] {
            let (a, mb, h) = noncollocated(q, scale);
            let n = q;
            let mut g = Mat::from_fn(2, 4, |r, c| match (r, c) {
                (0, 0) | (1, 1) => -0.08 * scale * scale,
                (0, 2) | (1, 3) => -0.05 * scale,
                _ => 0.0,
            });
            let closed = |g: &Mat<f64>| {
                let low = &mb * g * &h;
                Mat::from_fn(2 * n, 2 * n, |r, c| {
                    a[(r, c)] + if r >= n { low[(r - n, c)] } else { 0.0 }
                })
            };
            while stability_margin(closed(&g).as_ref(), Par::Seq).unwrap() >= 0.0 {
                g *= 0.5;
            }
            let u = Mat::from_fn(2 * n, 2, |r, c| if r >= n { mb[(r - n, c)] } else { 0.0 });
            let wd = Winding::new(closed(&g).as_ref(), u.as_ref(), h.as_ref(), 1e-3, Par::Seq)
                .unwrap()
                .expect("a stable nominal loop");
            let (mut decided, mut unstable, mut stable) = (0, 0, 0);
            let samples = 60;
            for e in [0.05, 0.5, 0.9, 3.0] {
                for _ in 0..samples {
                    let x = Mat::from_fn(2, 4, |_, _| 2.0 * rng.uniform::<f64>() - 1.0);
                    let dg = Mat::from_fn(2, 4, |r, c| g[(r, c)] * e * x[(r, c)]);
                    let gs = &g + &dg;
                    let want = stability_margin(closed(&gs).as_ref(), Par::Seq).unwrap() >= 0.0;
                    if let Some(got) = wd.unstable(&dg, &mut Vec::new()) {
                        decided += 1;
                        assert_eq!(got, want, "q {q} scale {scale} ε {e}: {x:?}");
                        if got {
                            unstable += 1;
                        } else {
                            stable += 1;
                        }
                    }
                }
            }
            assert!(decided >= 4 * samples * 9 / 10, "{decided}");
            assert!(unstable >= 20 && stable >= 20, "{unstable} {stable}");
            // gain_flags itself: the same flags as the spectra
            let xg: Vec<f64> = (0..8 * 20)
                .map(|_| 2.0 * rng.uniform::<f64>() - 1.0)
                .collect();
            let f = gain_flags(
                a.as_ref(),
                mb.as_ref(),
                g.as_ref(),
                h.as_ref(),
                &xg,
                &[0.5, 0.9],
            )
            .unwrap();
            for (l, e) in [0.5, 0.9].into_iter().enumerate() {
                for s in 0..20 {
                    let gs =
                        Mat::from_fn(2, 4, |r, c| g[(r, c)] * (1.0 + e * xg[s * 8 + r * 4 + c]));
                    let want = stability_margin(closed(&gs).as_ref(), Par::Seq).unwrap() >= 0.0;
                    assert_eq!(f[l][s], want, "level {e} sample {s}");
                }
            }
        }
    }
}
