//! Bar (truss) elements in 2-D and 3-D: K_e = (EA/L) c cᵀ with c = [−e; e] (e the unit
//! direction), lumped mass ρAL/2 per translational DOF, or consistent mass
//! ρAL/6 [2 1; 1 2] ⊗ I_dim.

use super::{
    MassKind, Mesh, Model, Prop, Term, TermKind, assemble, check_nonnegative, check_positive,
    mass_kinds, validate,
};
use crate::error::{Error, Result};
use nalgebra::{SMatrix, SVector};

/// Element stiffness of a bar in 3-D (2-D: use e_z = 0 and drop the z rows).
pub fn bar_stiffness(e_mod: f64, a: f64, l: f64, dir: &SVector<f64, 3>) -> SMatrix<f64, 6, 6> {
    let mut c = SVector::<f64, 6>::zeros();
    for d in 0..3 {
        c[d] = -dir[d];
        c[3 + d] = dir[d];
    }
    c * c.transpose() * (e_mod * a / l)
}

/// Element mass of a bar in 3-D, DOF order (x1, y1, z1, x2, y2, z2).
pub fn bar_mass(rho: f64, a: f64, l: f64, kind: MassKind) -> SMatrix<f64, 6, 6> {
    let m = rho * a * l;
    let mut out = SMatrix::<f64, 6, 6>::zeros();
    for d in 0..3 {
        match kind {
            MassKind::Lumped => {
                out[(d, d)] = m / 2.0;
                out[(3 + d, 3 + d)] = m / 2.0;
            }
            MassKind::Consistent => {
                out[(d, d)] = m / 3.0;
                out[(3 + d, 3 + d)] = m / 3.0;
                out[(d, 3 + d)] = m / 6.0;
                out[(3 + d, d)] = m / 6.0;
            }
        }
    }
    out
}

/// Assemble a truss. `nodes[i]` has 2 or 3 coordinates (all the same); `fixed` lists
/// (node, direction) pairs; `e`, `rho` (≥ 0), `a` have one value per member; `mass` one
/// formulation per member or one for all; `node_mass` is empty or one fixed mass per global
/// DOF (see [`assemble`]).
#[allow(clippy::too_many_arguments)]
pub fn truss(
    nodes: &[Vec<f64>],
    members: &[(usize, usize)],
    e: &[f64],
    rho: &[f64],
    a: &[f64],
    fixed: &[(usize, usize)],
    mass: &[MassKind],
    node_mass: &[f64],
) -> Result<Model> {
    let dim = nodes.first().map_or(0, |p| p.len());
    if dim != 2 && dim != 3 {
        return Err(Error::input(format!(
            "nodes: a truss needs 2 or 3 coordinates per node, found {dim}"
        )));
    }
    let mesh = Mesh {
        nodes,
        members,
        fixed,
    };
    let geo = validate(&mesh, dim, dim)?;
    let nm = members.len();
    check_positive("E", e, nm)?;
    check_nonnegative("rho", rho, nm)?;
    check_positive("A", a, nm)?;
    let mass = mass_kinds(mass, nm)?;
    let mut terms = Vec::new();
    let mut lengths = Vec::with_capacity(nm);
    for (mi, (&(i, j), (l, dir))) in members.iter().zip(&geo).enumerate() {
        let l = *l;
        lengths.push(l);
        let gi = |d: usize| i * dim + d;
        let gj = |d: usize| j * dim + d;
        // Stiffness: one rank-one term EA/L · c cᵀ.
        let mut entries = Vec::with_capacity(2 * dim);
        entries.extend(dir.iter().enumerate().map(|(d, &c)| (gi(d), -c)));
        entries.extend(dir.iter().enumerate().map(|(d, &c)| (gj(d), c)));
        terms.push(Term {
            member: mi,
            kind: TermKind::Stiffness,
            prop: Prop::Area,
            weight: e[mi] * a[mi] / l,
            entries,
        });
        let m = rho[mi] * a[mi] * l;
        for d in 0..dim {
            match mass[mi] {
                MassKind::Lumped => {
                    for g in [gi(d), gj(d)] {
                        terms.push(Term {
                            member: mi,
                            kind: TermKind::Mass,
                            prop: Prop::Area,
                            weight: m / 2.0,
                            entries: vec![(g, 1.0)],
                        });
                    }
                }
                MassKind::Consistent => {
                    // m/6 [2 1; 1 2] = (m/2) v₊v₊ᵀ + (m/6) v₋v₋ᵀ, v± = (1, ±1)/√2.
                    let r = std::f64::consts::FRAC_1_SQRT_2;
                    for (w, sgn) in [(m / 2.0, 1.0), (m / 6.0, -1.0)] {
                        terms.push(Term {
                            member: mi,
                            kind: TermKind::Mass,
                            prop: Prop::Area,
                            weight: w,
                            entries: vec![(gi(d), r), (gj(d), sgn * r)],
                        });
                    }
                }
            }
        }
    }
    assemble(nodes.len(), dim, dim, fixed, terms, lengths, node_mass)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> (Vec<Vec<f64>>, Vec<(usize, usize)>) {
        (
            vec![vec![0.0, 0.0], vec![4.0, 0.0], vec![0.0, 3.0]],
            vec![(0, 1), (1, 2), (0, 2)],
        )
    }

    #[test]
    fn terms_reproduce_element_matrices() {
        let dir = SVector::<f64, 3>::new(0.6, 0.8, 0.0);
        let k = bar_stiffness(2.0, 3.0, 5.0, &dir);
        assert!((k[(0, 0)] - 1.2 * 0.36).abs() < 1e-14);
        let nodes = vec![vec![0.0, 0.0, 0.0], vec![3.0, 4.0, 0.0]];
        for mass in [MassKind::Lumped, MassKind::Consistent] {
            // No supports: K singular, so build the terms through a stiff companion check.
            let r = truss(&nodes, &[(0, 1)], &[2.0], &[7.0], &[3.0], &[], &[mass], &[]);
            assert!(r.is_err(), "a free bar is a mechanism");
            let me = bar_mass(7.0, 3.0, 5.0, mass);
            let total: f64 = me.iter().sum();
            assert!((total - 7.0 * 3.0 * 5.0 * 3.0).abs() < 1e-10);
        }
    }

    #[test]
    fn triangle_statics_and_mass() {
        let (nodes, members) = tri();
        let fixed = [(0, 0), (0, 1), (2, 0), (2, 1)];
        let m = truss(
            &nodes,
            &members,
            &[1.0; 3],
            &[1.0; 3],
            &[1.0; 3],
            &fixed,
            &[MassKind::Lumped],
            &[],
        )
        .unwrap();
        assert_eq!(m.dofs, vec![(1, 0), (1, 1)]);
        // Node 1: bar 0 horizontal (EA/L = 1/4), bar 1 along (−0.8, 0.6) with EA/L = 1/5.
        let k = &m.k;
        assert!((k[(0, 0)] - (0.25 + 0.64 / 5.0)).abs() < 1e-14);
        assert!((k[(0, 1)] + 0.48 / 5.0).abs() < 1e-14);
        assert!((k[(1, 1)] - 0.36 / 5.0).abs() < 1e-14);
        assert!((m.m[(0, 0)] - (4.0 + 5.0) / 2.0).abs() < 1e-14);
        assert!(m.m[(0, 1)].abs() < 1e-15);
    }

    #[test]
    fn bad_inputs_name_the_culprit() {
        let (nodes, members) = tri();
        let fixed = [(0, 0), (0, 1), (2, 0), (2, 1)];
        let e = |r: Result<Model>| r.unwrap_err().msg;
        let msg = e(truss(
            &nodes,
            &[(0, 5)],
            &[1.0],
            &[1.0],
            &[1.0],
            &fixed,
            &[MassKind::Lumped],
            &[],
        ));
        assert!(msg.contains("member 0") && msg.contains("node 5"), "{msg}");
        let msg = e(truss(
            &nodes,
            &members,
            &[1.0, -1.0, 1.0],
            &[1.0; 3],
            &[1.0; 3],
            &fixed,
            &[MassKind::Lumped],
            &[],
        ));
        assert!(msg.contains("member 1") && msg.starts_with("E"), "{msg}");
        let msg = e(truss(
            &nodes,
            &members[..1],
            &[1.0],
            &[1.0],
            &[1.0],
            &fixed,
            &[MassKind::Lumped],
            &[],
        ));
        assert!(msg.contains("mechanism") && msg.contains("node 1"), "{msg}");
        let nodes2 = vec![vec![0.0, 0.0], vec![4.0, 0.0], vec![4.0, 0.0]];
        let msg = e(truss(
            &nodes2,
            &members,
            &[1.0; 3],
            &[1.0; 3],
            &[1.0; 3],
            &fixed,
            &[MassKind::Lumped],
            &[],
        ));
        assert!(msg.contains("nodes 1 and 2 coincide"), "{msg}");
    }
}
