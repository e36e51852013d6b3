//! Finite-element trusses and plane frames: element matrices (nalgebra fixed-size types),
//! assembly over the free DOFs, validation, and the split of every member's stiffness and
//! mass into elementary rank-one terms `w · a aᵀ` for the redesign.
//!
//! Every global matrix is assembled *from* the terms, `K = Σ_t w_t a_t a_tᵀ` (stiffness terms)
//! and `M = M_n + Σ_t w_t a_t a_tᵀ` (mass terms), so the terms and the matrices cannot disagree;
//! `M_n` is the diagonal of fixed, non-designed node masses (equipment, payloads), which no
//! term carries.

pub mod frame;
pub mod truss;

use crate::error::{Error, Result};
use faer::{Mat, Side};

/// Mass matrix formulation of a truss bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MassKind {
    /// ρAL/2 at each translational DOF of both ends.
    Lumped,
    /// ρAL/6 [2 1; 1 2] ⊗ I_dim (linear shape functions).
    Consistent,
}

/// Which matrix a term belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TermKind {
    Stiffness,
    Mass,
}

/// The section property a term's weight is proportional to (E and ρ are fixed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prop {
    /// Weight ∝ A (axial stiffness EA/L, all mass terms ρAL·…).
    Area,
    /// Weight ∝ I (bending stiffness EI/L).
    Inertia,
}

/// One elementary rank-one term `weight · a aᵀ`, `a` over the free DOFs (sparse, ≤ 6 entries).
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub member: usize,
    pub kind: TermKind,
    pub prop: Prop,
    pub weight: f64,
    /// (free DOF index, value) pairs.
    pub entries: Vec<(usize, f64)>,
}

/// An assembled model over the free DOFs.
#[derive(Debug, Clone)]
pub struct Model {
    /// Spatial dimension of the node coordinates (2 or 3).
    pub dim: usize,
    /// DOFs per node (truss: dim; plane frame: 3 = x, y, θz).
    pub dofs_per_node: usize,
    /// (node, direction) of each free DOF, in the order of the rows of `m` and `k`.
    pub dofs: Vec<(usize, usize)>,
    pub m: Mat<f64>,
    pub k: Mat<f64>,
    pub terms: Vec<Term>,
    /// Member lengths.
    pub lengths: Vec<f64>,
}

/// Geometry and supports shared by every element type (checked by [`validate`]).
pub struct Mesh<'a> {
    /// Node coordinates, `nodes[i]` has `dim` entries.
    pub nodes: &'a [Vec<f64>],
    pub members: &'a [(usize, usize)],
    /// Fixed (node, direction) pairs.
    pub fixed: &'a [(usize, usize)],
}

/// Check a per-member property: finite and > 0, one value per member.
pub(crate) fn check_positive(name: &str, v: &[f64], nmem: usize) -> Result<()> {
    if v.len() != nmem {
        return Err(Error::input(format!(
            "{name}: expected one value per member ({nmem}), found {}",
            v.len()
        )));
    }
    for (i, &x) in v.iter().enumerate() {
        if !(x.is_finite() && x > 0.0) {
            return Err(Error::input(format!(
                "{name}: member {i} has {name} = {x}; it must be finite and > 0"
            )));
        }
    }
    Ok(())
}

/// Check a per-member property: finite and ≥ 0 (a massless member: density 0), one per member.
pub(crate) fn check_nonnegative(name: &str, v: &[f64], nmem: usize) -> Result<()> {
    if v.len() != nmem {
        return Err(Error::input(format!(
            "{name}: expected one value per member ({nmem}), found {}",
            v.len()
        )));
    }
    for (i, &x) in v.iter().enumerate() {
        if !(x.is_finite() && x >= 0.0) {
            return Err(Error::input(format!(
                "{name}: member {i} has {name} = {x}; it must be finite and >= 0"
            )));
        }
    }
    Ok(())
}

/// Check the mass-formulation list: one per member (or one for all).
pub(crate) fn mass_kinds(mass: &[MassKind], nmem: usize) -> Result<Vec<MassKind>> {
    match mass.len() {
        1 => Ok(vec![mass[0]; nmem]),
        n if n == nmem => Ok(mass.to_vec()),
        n => Err(Error::input(format!(
            "mass: expected one mass formulation per member ({nmem}) or one for all, found {n}"
        ))),
    }
}

/// Validate nodes, members and supports; returns member lengths and unit direction vectors.
///
/// Tolerance for coincident nodes and zero-length members: 1e-10 × the diameter of the
/// node cloud (scale-aware: works in inches and in metres alike).
pub(crate) fn validate(
    mesh: &Mesh<'_>,
    dim: usize,
    dofs_per_node: usize,
) -> Result<Vec<(f64, Vec<f64>)>> {
    let n = mesh.nodes.len();
    if n == 0 {
        return Err(Error::input("nodes: at least one node is needed"));
    }
    if mesh.members.is_empty() {
        return Err(Error::input("members: at least one member is needed"));
    }
    for (i, p) in mesh.nodes.iter().enumerate() {
        if p.len() != dim {
            return Err(Error::input(format!(
                "nodes: node {i} has {} coordinates, expected {dim}",
                p.len()
            )));
        }
        if let Some(x) = p.iter().find(|x| !x.is_finite()) {
            return Err(Error::input(format!(
                "nodes: node {i} has a non-finite coordinate ({x})"
            )));
        }
    }
    let mut diam: f64 = 0.0;
    for d in 0..dim {
        let lo = mesh
            .nodes
            .iter()
            .map(|p| p[d])
            .fold(f64::INFINITY, f64::min);
        let hi = mesh
            .nodes
            .iter()
            .map(|p| p[d])
            .fold(f64::NEG_INFINITY, f64::max);
        diam = diam.max(hi - lo);
    }
    let tol = 1e-10 * diam;
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    // Coincident nodes: sort by the first coordinate, compare within a window of width tol.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| mesh.nodes[a][0].total_cmp(&mesh.nodes[b][0]));
    for (pos, &i) in order.iter().enumerate() {
        for &j in &order[pos + 1..] {
            if mesh.nodes[j][0] - mesh.nodes[i][0] > tol {
                break;
            }
            if dist(&mesh.nodes[i], &mesh.nodes[j]) <= tol {
                let (a, b) = (i.min(j), i.max(j));
                return Err(Error::input(format!(
                    "nodes: nodes {a} and {b} coincide (distance <= {tol:.3e})"
                )));
            }
        }
    }
    let mut geo = Vec::with_capacity(mesh.members.len());
    for (e, &(i, j)) in mesh.members.iter().enumerate() {
        for nd in [i, j] {
            if nd >= n {
                return Err(Error::input(format!(
                    "members: member {e} names node {nd}, but there are only {n} nodes (0-based)"
                )));
            }
        }
        if i == j {
            return Err(Error::input(format!(
                "members: member {e} joins node {i} to itself (zero length)"
            )));
        }
        let l = dist(&mesh.nodes[i], &mesh.nodes[j]);
        if l <= tol {
            return Err(Error::input(format!("members: member {e} has zero length")));
        }
        let c: Vec<f64> = (0..dim)
            .map(|d| (mesh.nodes[j][d] - mesh.nodes[i][d]) / l)
            .collect();
        geo.push((l, c));
    }
    for &(nd, d) in mesh.fixed {
        if nd >= n {
            return Err(Error::input(format!(
                "fixed: node {nd} does not exist (there are {n} nodes, 0-based)"
            )));
        }
        if d >= dofs_per_node {
            return Err(Error::input(format!(
                "fixed: node {nd} direction {d} does not exist ({dofs_per_node} DOFs per node)"
            )));
        }
    }
    Ok(geo)
}

/// Direction names used in messages.
pub fn direction_name(dofs_per_node: usize, d: usize) -> &'static str {
    match (dofs_per_node, d) {
        (3, 2) => "rz",
        (_, 0) => "x",
        (_, 1) => "y",
        (_, 2) => "z",
        _ => "?",
    }
}

/// Build the model from element terms given over *global* DOFs (node·dpn + dir).
///
/// `node_mass` is empty or holds one fixed mass per global DOF (node·dpn + dir, ≥ 0: a mass
/// for a translation, a rotary inertia for a rotation); masses on fixed DOFs are dropped.
pub(crate) fn assemble(
    nnodes: usize,
    dim: usize,
    dofs_per_node: usize,
    fixed: &[(usize, usize)],
    global_terms: Vec<Term>,
    lengths: Vec<f64>,
    node_mass: &[f64],
) -> Result<Model> {
    let nglob = nnodes * dofs_per_node;
    if !node_mass.is_empty() {
        if node_mass.len() != nglob {
            return Err(Error::input(format!(
                "node_masses: expected {dofs_per_node} values for each of the {nnodes} nodes \
                 ({nglob}), found {}",
                node_mass.len()
            )));
        }
        if let Some(g) = node_mass.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(Error::input(format!(
                "node_masses: node {} direction {} has mass {}; it must be finite and >= 0",
                g / dofs_per_node,
                direction_name(dofs_per_node, g % dofs_per_node),
                node_mass[g]
            )));
        }
    }
    let mut is_fixed = vec![false; nglob];
    for &(nd, d) in fixed {
        is_fixed[nd * dofs_per_node + d] = true;
    }
    let mut map = vec![usize::MAX; nglob];
    let mut dofs = Vec::new();
    for g in 0..nglob {
        if !is_fixed[g] {
            map[g] = dofs.len();
            dofs.push((g / dofs_per_node, g % dofs_per_node));
        }
    }
    let nf = dofs.len();
    if nf == 0 {
        return Err(Error::input(
            "fixed: every DOF is fixed; nothing is left to model",
        ));
    }
    let mut m = Mat::<f64>::zeros(nf, nf);
    let mut k = Mat::<f64>::zeros(nf, nf);
    let mut terms = Vec::with_capacity(global_terms.len());
    for t in global_terms {
        // A massless member (density 0) has mass terms of weight 0: they carry nothing.
        if t.weight == 0.0 {
            continue;
        }
        let entries: Vec<(usize, f64)> = t
            .entries
            .iter()
            .filter(|&&(g, v)| map[g] != usize::MAX && v != 0.0)
            .map(|&(g, v)| (map[g], v))
            .collect();
        // A term acting on fixed DOFs only contributes nothing: drop it.
        let scale: f64 = t.entries.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
        let kept: f64 = entries.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
        if kept <= 1e-14 * scale {
            continue;
        }
        let target = match t.kind {
            TermKind::Stiffness => &mut k,
            TermKind::Mass => &mut m,
        };
        for &(i, vi) in &entries {
            for &(j, vj) in &entries {
                target[(i, j)] += t.weight * vi * vj;
            }
        }
        terms.push(Term { entries, ..t });
    }
    if !node_mass.is_empty() {
        for (i, &(nd, d)) in dofs.iter().enumerate() {
            m[(i, i)] += node_mass[nd * dofs_per_node + d];
        }
    }
    check_mechanism(&k, &dofs, dofs_per_node)?;
    check_mass(&m, &dofs, dofs_per_node)?;
    Ok(Model {
        dim,
        dofs_per_node,
        dofs,
        m,
        k,
        terms,
        lengths,
    })
}

/// M must be positive definite over the free DOFs (the redesign and the modes need M⁻¹).
///
/// The same scale-aware test as [`check_mechanism`]: a free DOF with no mass (a zero
/// diagonal, e.g. a rotation under lumped element mass, or a node whose members are all
/// massless) or a scaled pivot below [`MECHANISM_TOL`] is named.
fn check_mass(m: &Mat<f64>, dofs: &[(usize, usize)], dpn: usize) -> Result<()> {
    let n = m.nrows();
    let name = |i: usize| {
        let (nd, d) = dofs[i];
        format!("node {nd} direction {}", direction_name(dpn, d))
    };
    let mmax = (0..n).map(|i| m[(i, i)]).fold(0.0, f64::max);
    let mut s = vec![0.0; n];
    for i in 0..n {
        let d = m[(i, i)];
        if d.is_nan() || d <= 1e-14 * mmax {
            return Err(Error::input(format!(
                "mass: no mass at {} (M is singular after the supports: give the members a \
                 density, use consistent mass, or give the node a mass with node_masses)",
                name(i)
            )));
        }
        s[i] = 1.0 / d.sqrt();
    }
    let ms = Mat::from_fn(n, n, |i, j| m[(i, j)] * s[i] * s[j]);
    let bad = match ms.llt(Side::Lower) {
        Err(faer::linalg::solvers::LltError::NonPositivePivot { index }) => Some(index.min(n - 1)),
        Ok(ch) => {
            let l = ch.L();
            (0..n).find(|&i| l[(i, i)] * l[(i, i)] < MECHANISM_TOL)
        }
    };
    match bad {
        Some(i) => Err(Error::input(format!(
            "mass: M is not positive definite after the supports (at {})",
            name(i)
        ))),
        None => Ok(()),
    }
}

/// Pivot tolerance of the mechanism test (relative to the unit diagonal after Jacobi scaling).
pub const MECHANISM_TOL: f64 = 1e-11;

/// A mechanism (rigid-body or internal) makes K singular after the supports.
///
/// Scale-aware test: Cholesky of the Jacobi-scaled K̃ = D^{-1/2} K D^{-1/2} (unit diagonal,
/// so units and member sizes drop out); a zero diagonal entry or a pivot L_ii² below
/// [`MECHANISM_TOL`] is a mechanism, named by the DOF where the factorisation breaks down.
fn check_mechanism(k: &Mat<f64>, dofs: &[(usize, usize)], dpn: usize) -> Result<()> {
    let n = k.nrows();
    let name = |i: usize| {
        let (nd, d) = dofs[i];
        format!("node {nd} direction {}", direction_name(dpn, d))
    };
    let kmax = (0..n).map(|i| k[(i, i)]).fold(0.0, f64::max);
    let mut s = vec![0.0; n];
    for i in 0..n {
        let d = k[(i, i)];
        if d.is_nan() || d <= 1e-14 * kmax {
            return Err(Error::input(format!(
                "mechanism: no stiffness at {} (K is singular after the supports: add a member or a support)",
                name(i)
            )));
        }
        s[i] = 1.0 / d.sqrt();
    }
    let ks = Mat::from_fn(n, n, |i, j| k[(i, j)] * s[i] * s[j]);
    match ks.llt(Side::Lower) {
        Err(faer::linalg::solvers::LltError::NonPositivePivot { index }) => {
            let i = index.min(n - 1);
            Err(Error::input(format!(
                "mechanism: K is singular after the supports; the structure can move freely at {} \
                 (add members or supports)",
                name(i)
            )))
        }
        Ok(ch) => {
            let l = ch.L();
            for i in 0..n {
                let p = l[(i, i)] * l[(i, i)];
                if p < MECHANISM_TOL {
                    return Err(Error::input(format!(
                        "mechanism: K is singular after the supports (scaled pivot {p:.2e} < {MECHANISM_TOL:.0e} at {}); \
                         add members or supports",
                        name(i)
                    )));
                }
            }
            Ok(())
        }
    }
}
