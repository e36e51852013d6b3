//! Plane beam-column elements (axial bar + Euler–Bernoulli beam, 3 DOF per node: x, y, θz)
//! with consistent or lumped mass, in local DOF order (u1, v1, θ1, u2, v2, θ2).
//!
//! Stiffness, rank 3, in the element's deformation modes:
//!   axial  δ = u2 − u1                       weight EA/L
//!   chord rotations φ1 = θ1 + (v1 − v2)/L, φ2 = θ2 + (v1 − v2)/L, with
//!   K_bend = (2EI/L) [φ1 φ2] [2 1; 1 2] [φ1 φ2]ᵀ
//!          = (6EI/L) s sᵀ + (2EI/L) d dᵀ,   s = (φ1+φ2)/√2,  d = (φ1−φ2)/√2.
//! Consistent mass, rank 6: the axial block ρAL/6 [2 1; 1 2] (split analytically) and the
//! cubic-Hermite bending block ρAL/420 [156 22L 54 −13L; …] (split by a 4×4 symmetric eigen).
//! Lumped mass: ρAL/2 on each translation of both ends and no rotary inertia (four terms).

use super::{
    MassKind, Mesh, Model, Prop, Term, TermKind, assemble, check_nonnegative, check_positive,
    mass_kinds, validate,
};
use crate::error::{Error, Result};
use nalgebra::{Matrix4, SMatrix, SVector, SymmetricEigen};

type V6 = SVector<f64, 6>;
type M6 = SMatrix<f64, 6, 6>;

/// Local element stiffness (standard closed form), for reference and tests.
pub fn local_stiffness(e: f64, a: f64, i: f64, l: f64) -> M6 {
    let (ea, ei) = (e * a / l, e * i);
    let (l2, l3) = (l * l, l * l * l);
    let mut k = M6::zeros();
    k[(0, 0)] = ea;
    k[(0, 3)] = -ea;
    k[(3, 0)] = -ea;
    k[(3, 3)] = ea;
    let b = [
        [12.0 / l3, 6.0 / l2, -12.0 / l3, 6.0 / l2],
        [6.0 / l2, 4.0 / l, -6.0 / l2, 2.0 / l],
        [-12.0 / l3, -6.0 / l2, 12.0 / l3, -6.0 / l2],
        [6.0 / l2, 2.0 / l, -6.0 / l2, 4.0 / l],
    ];
    let idx = [1, 2, 4, 5];
    for r in 0..4 {
        for c in 0..4 {
            k[(idx[r], idx[c])] = ei * b[r][c];
        }
    }
    k
}

/// Bending block of the consistent mass (v1, θ1, v2, θ2), without the factor ρAL/420.
fn bending_mass_shape(l: f64) -> Matrix4<f64> {
    let l2 = l * l;
    Matrix4::new(
        156.0,
        22.0 * l,
        54.0,
        -13.0 * l, //
        22.0 * l,
        4.0 * l2,
        13.0 * l,
        -3.0 * l2, //
        54.0,
        13.0 * l,
        156.0,
        -22.0 * l, //
        -13.0 * l,
        -3.0 * l2,
        -22.0 * l,
        4.0 * l2,
    )
}

/// Local consistent mass (standard closed form).
pub fn local_mass(rho: f64, a: f64, l: f64) -> M6 {
    let m = rho * a * l;
    let mut out = M6::zeros();
    out[(0, 0)] = m / 3.0;
    out[(3, 3)] = m / 3.0;
    out[(0, 3)] = m / 6.0;
    out[(3, 0)] = m / 6.0;
    let b = bending_mass_shape(l) * (m / 420.0);
    let idx = [1, 2, 4, 5];
    for r in 0..4 {
        for c in 0..4 {
            out[(idx[r], idx[c])] = b[(r, c)];
        }
    }
    out
}

/// Local rank-one terms (weight, local vector, kind, prop) of one element.
pub fn local_terms(
    e: f64,
    rho: f64,
    a: f64,
    i: f64,
    l: f64,
    mass: MassKind,
) -> Vec<(f64, V6, TermKind, Prop)> {
    let mut out = Vec::with_capacity(9);
    let r = std::f64::consts::FRAC_1_SQRT_2;
    out.push((
        e * a / l,
        V6::from_column_slice(&[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        TermKind::Stiffness,
        Prop::Area,
    ));
    let phi1 = V6::from_column_slice(&[0.0, 1.0 / l, 1.0, 0.0, -1.0 / l, 0.0]);
    let phi2 = V6::from_column_slice(&[0.0, 1.0 / l, 0.0, 0.0, -1.0 / l, 1.0]);
    out.push((
        6.0 * e * i / l,
        (phi1 + phi2) * r,
        TermKind::Stiffness,
        Prop::Inertia,
    ));
    out.push((
        2.0 * e * i / l,
        (phi1 - phi2) * r,
        TermKind::Stiffness,
        Prop::Inertia,
    ));
    let m = rho * a * l;
    if mass == MassKind::Lumped {
        for g in [0, 1, 3, 4] {
            let mut v = V6::zeros();
            v[g] = 1.0;
            out.push((m / 2.0, v, TermKind::Mass, Prop::Area));
        }
        return out;
    }
    for (w, sgn) in [(m / 2.0, 1.0), (m / 6.0, -1.0)] {
        out.push((
            w,
            V6::from_column_slice(&[r, 0.0, 0.0, sgn * r, 0.0, 0.0]),
            TermKind::Mass,
            Prop::Area,
        ));
    }
    let eig = SymmetricEigen::new(bending_mass_shape(l));
    let idx = [1, 2, 4, 5];
    for k in 0..4 {
        let mut v = V6::zeros();
        for (r4, &g) in idx.iter().enumerate() {
            v[g] = eig.eigenvectors[(r4, k)];
        }
        out.push((
            m / 420.0 * eig.eigenvalues[k],
            v,
            TermKind::Mass,
            Prop::Area,
        ));
    }
    out
}

/// Assemble a plane frame. `nodes[i] = [x, y]`; `fixed` lists (node, direction) pairs with
/// direction 0 = x, 1 = y, 2 = θz; `e`, `rho` (≥ 0), `a`, `i` have one value per member;
/// `mass` one formulation per member or one for all; `node_mass` is empty or one fixed mass
/// (rotary inertia for θz) per global DOF (see [`assemble`]).
#[allow(clippy::too_many_arguments)]
pub fn frame2d(
    nodes: &[Vec<f64>],
    members: &[(usize, usize)],
    e: &[f64],
    rho: &[f64],
    a: &[f64],
    inertia: &[f64],
    fixed: &[(usize, usize)],
    mass: &[MassKind],
    node_mass: &[f64],
) -> Result<Model> {
    if let Some((k, p)) = nodes.iter().enumerate().find(|(_, p)| p.len() != 2) {
        return Err(Error::input(format!(
            "nodes: a plane frame needs 2 coordinates per node, node {k} has {}",
            p.len()
        )));
    }
    let mesh = Mesh {
        nodes,
        members,
        fixed,
    };
    let geo = validate(&mesh, 2, 3)?;
    let nm = members.len();
    check_positive("E", e, nm)?;
    check_nonnegative("rho", rho, nm)?;
    check_positive("A", a, nm)?;
    check_positive("I", inertia, nm)?;
    let mass = mass_kinds(mass, nm)?;
    let mut terms = Vec::with_capacity(9 * nm);
    let mut lengths = Vec::with_capacity(nm);
    for (mi, (&(ni, nj), (l, dir))) in members.iter().zip(&geo).enumerate() {
        lengths.push(*l);
        let (c, s) = (dir[0], dir[1]);
        for (w, d, kind, prop) in local_terms(e[mi], rho[mi], a[mi], inertia[mi], *l, mass[mi]) {
            // Global vector a = Tᵀ d, T = blockdiag(R, R), R = [c s 0; −s c 0; 0 0 1].
            let mut entries = Vec::with_capacity(6);
            for (blk, node) in [(0usize, ni), (3usize, nj)] {
                let (du, dv, dt) = (d[blk], d[blk + 1], d[blk + 2]);
                entries.push((node * 3, c * du - s * dv));
                entries.push((node * 3 + 1, s * du + c * dv));
                entries.push((node * 3 + 2, dt));
            }
            terms.push(Term {
                member: mi,
                kind,
                prop,
                weight: w,
                entries,
            });
        }
    }
    assemble(nodes.len(), 2, 3, fixed, terms, lengths, node_mass)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sum_terms(e: f64, rho: f64, a: f64, i: f64, l: f64, kind: TermKind) -> M6 {
        local_terms(e, rho, a, i, l, MassKind::Consistent)
            .into_iter()
            .filter(|t| t.2 == kind)
            .fold(M6::zeros(), |acc, (w, v, _, _)| acc + v * v.transpose() * w)
    }

    #[test]
    fn terms_reproduce_local_matrices() {
        let (e, rho, a, i, l) = (2.1e7, 3.0e-4, 1.7, 0.4, 37.0);
        let k = local_stiffness(e, a, i, l);
        let m = local_mass(rho, a, l);
        let dk = (sum_terms(e, rho, a, i, l, TermKind::Stiffness) - k).norm() / k.norm();
        let dm = (sum_terms(e, rho, a, i, l, TermKind::Mass) - m).norm() / m.norm();
        assert!(dk < 1e-14, "{dk}");
        assert!(dm < 1e-14, "{dm}");
        for (w, _, _, _) in local_terms(e, rho, a, i, l, MassKind::Consistent) {
            assert!(w > 0.0);
        }
    }

    #[test]
    fn rotated_member_matches_rotation_of_local() {
        // One member from (0,0) to (3,4), node 0 fixed: K over node 1 = (Tᵀ K_loc T)[3..6, 3..6].
        let nodes = vec![vec![0.0, 0.0], vec![3.0, 4.0]];
        let fixed = [(0, 0), (0, 1), (0, 2)];
        let cm = [MassKind::Consistent];
        let m = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[2.0],
            &[1.5],
            &[0.3],
            &fixed,
            &cm,
            &[],
        )
        .unwrap();
        let (c, s) = (0.6, 0.8);
        let mut t = M6::zeros();
        for b in [0, 3] {
            t[(b, b)] = c;
            t[(b, b + 1)] = s;
            t[(b + 1, b)] = -s;
            t[(b + 1, b + 1)] = c;
            t[(b + 2, b + 2)] = 1.0;
        }
        let kg = t.transpose() * local_stiffness(10.0, 1.5, 0.3, 5.0) * t;
        let mg = t.transpose() * local_mass(2.0, 1.5, 5.0) * t;
        for r in 0..3 {
            for q in 0..3 {
                assert!((m.k[(r, q)] - kg[(3 + r, 3 + q)]).abs() < 1e-12 * kg.norm());
                assert!((m.m[(r, q)] - mg[(3 + r, 3 + q)]).abs() < 1e-12 * mg.norm());
            }
        }
        assert_eq!(m.dofs, vec![(1, 0), (1, 1), (1, 2)]);
    }

    #[test]
    fn cantilever_tip_deflection() {
        // PL³/(3EI) under a tip load, exact for cubic elements.
        let n = 4;
        let l = 10.0;
        let nodes: Vec<Vec<f64>> = (0..=n)
            .map(|k| vec![l * k as f64 / n as f64, 0.0])
            .collect();
        let members: Vec<(usize, usize)> = (0..n).map(|k| (k, k + 1)).collect();
        let fixed = [(0, 0), (0, 1), (0, 2)];
        let m = frame2d(
            &nodes,
            &members,
            &[2.0; 4],
            &[1.0; 4],
            &[3.0; 4],
            &[0.5; 4],
            &fixed,
            &[MassKind::Consistent],
            &[],
        )
        .unwrap();
        let nf = m.dofs.len();
        let tip = m.dofs.iter().position(|&d| d == (n, 1)).unwrap();
        let f = faer::Mat::from_fn(nf, 1, |r, _| if r == tip { 1.0 } else { 0.0 });
        use faer::prelude::*;
        let u: faer::Mat<f64> = m.k.partial_piv_lu().solve(&f);
        let exact = l * l * l / (3.0 * 2.0 * 0.5);
        assert!((u[(tip, 0)] - exact).abs() < 1e-10 * exact);
    }

    #[test]
    fn frame_errors() {
        let nodes = vec![vec![0.0, 0.0], vec![0.0, 1.0]];
        let fixed = [(0, 0), (0, 1), (0, 2)];
        let cm = [MassKind::Consistent];
        let msg = frame2d(
            &nodes,
            &[(0, 1)],
            &[1.0],
            &[1.0],
            &[1.0],
            &[0.0],
            &fixed,
            &cm,
            &[],
        )
        .unwrap_err()
        .msg;
        assert!(msg.starts_with("I:") && msg.contains("member 0"), "{msg}");
        let msg = frame2d(
            &nodes,
            &[(0, 1)],
            &[1.0],
            &[1.0],
            &[1.0],
            &[1.0],
            &[(0, 0), (0, 1)],
            &cm,
            &[],
        )
        .unwrap_err()
        .msg;
        assert!(msg.contains("mechanism"), "{msg}");
    }

    #[test]
    fn lumped_mass_and_node_masses() {
        // One inclined member (3, 4), node 0 clamped: lumped ρAL/2 on x and y of node 1 (any
        // orientation), no rotary inertia; a node mass adds to the diagonal, not to a term.
        let nodes = vec![vec![0.0, 0.0], vec![3.0, 4.0]];
        let fixed = [(0, 0), (0, 1), (0, 2)];
        let lm = [MassKind::Lumped];
        let bare = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[2.0],
            &[1.5],
            &[0.3],
            &fixed,
            &lm,
            &[],
        );
        let msg = bare.unwrap_err().msg;
        assert!(
            msg.starts_with("mass: no mass at node 1 direction rz"),
            "{msg}"
        );
        let nm = [9.0, 9.0, 9.0, 0.5, 0.25, 0.125];
        let m = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[2.0],
            &[1.5],
            &[0.3],
            &fixed,
            &lm,
            &nm,
        )
        .unwrap();
        let half = 2.0 * 1.5 * 5.0 / 2.0;
        let want = [half + 0.5, half + 0.25, 0.125];
        for (r, &wr) in want.iter().enumerate() {
            for q in 0..3 {
                let w = if r == q { wr } else { 0.0 };
                assert!(
                    (m.m[(r, q)] - w).abs() < 1e-13,
                    "M[{r},{q}] = {}",
                    m.m[(r, q)]
                );
            }
        }
        let mass_terms: f64 = m
            .terms
            .iter()
            .filter(|t| t.kind == TermKind::Mass)
            .map(|t| t.weight)
            .sum();
        assert!((mass_terms - 2.0 * half).abs() < 1e-13);
        // massless member: its mass terms are dropped; node masses carry the inertia
        let m0 = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[0.0],
            &[1.5],
            &[0.3],
            &fixed,
            &lm,
            &nm,
        )
        .unwrap();
        assert!(m0.terms.iter().all(|t| t.kind == TermKind::Stiffness));
        let bad = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[2.0],
            &[1.5],
            &[0.3],
            &fixed,
            &lm,
            &[1.0],
        );
        assert!(
            bad.unwrap_err()
                .msg
                .starts_with("node_masses: expected 3 values")
        );
        let mut neg = nm;
        neg[4] = -1.0;
        let bad = frame2d(
            &nodes,
            &[(0, 1)],
            &[10.0],
            &[2.0],
            &[1.5],
            &[0.3],
            &fixed,
            &lm,
            &neg,
        );
        let msg = bad.unwrap_err().msg;
        assert!(msg.contains("node 1 direction y"), "{msg}");
    }
}
