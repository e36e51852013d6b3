"""pamix.fem against closed-form Euler–Bernoulli and bar solutions, hand statics, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import pamix
import pamix.fem as fem

# Cantilever roots βₙL of 1 + cos βL cosh βL = 0.
BETA_L = [1.875104068711961, 4.694091132974175, 7.854757438237613]
E, RHO = 1e7, 2.591e-4  # the paper's Example 4 material (lbf, in, s)


def cantilever(n_el: int, L: float = 100.0, A: float = 1.0, I: float = 1 / 12) -> fem.Frame2D:  # noqa: E741
    nodes = [[L * k / n_el, 0.0] for k in range(n_el + 1)]
    members = [[k, k + 1] for k in range(n_el)]
    return fem.Frame2D(nodes, members, E=E, rho=RHO, A=A, I=I, fixed=[0])


def test_cantilever_frequencies_converge_at_order_four() -> None:
    L, A, I = 100.0, 1.0, 1 / 12  # noqa: E741
    exact = np.array([b**2 for b in BETA_L]) * np.sqrt(E * I / (RHO * A * L**4))
    errs = []
    for n in (2, 4, 8, 16):
        w = cantilever(n, L, A, I).natural_frequencies()
        # slender beam: the lowest three modes are bending modes (axial ones are 150x higher)
        errs.append((w[:3] - exact) / exact)
    errs = np.array(errs)
    assert np.all(errs[1:] > 0), "consistent mass: FE frequencies converge from above"
    assert abs(errs[-1, 0]) < 3e-7 and abs(errs[-1, 2]) < 1e-4
    order = np.log2(errs[-2, :] / errs[-1, :])
    # Hermite cubic elements with consistent mass: frequency error O(h⁴)
    assert np.all((order > 3.7) & (order < 4.3)), order


def _bar_dyn(EA: float, rho_a: float, L: float, w: float) -> np.ndarray:
    k = w * np.sqrt(rho_a / EA)
    return EA * k / np.sin(k * L) * np.array([[np.cos(k * L), -1.0], [-1.0, np.cos(k * L)]])


def _beam_dyn(EI: float, rho_a: float, L: float, w: float) -> np.ndarray:
    """Exact Euler–Bernoulli dynamic stiffness, DOFs (v1, θ1, v2, θ2)."""
    b = (rho_a * w**2 / EI) ** 0.25
    x = b * L
    c, s, C, S = np.cos(x), np.sin(x), np.cosh(x), np.sinh(x)
    d = 1.0 - c * C
    F1 = EI * b**3 * (c * S + s * C) / d
    F2 = EI * b**2 * s * S / d
    F3 = EI * b**3 * (S + s) / d
    F4 = EI * b**2 * (C - c) / d
    F5 = EI * b * (C * s - c * S) / d
    F6 = EI * b * (S - s) / d
    return np.array([[F1, F2, -F3, F4], [F2, F5, -F4, F6], [-F3, -F4, F1, -F2], [F4, F6, -F2, F5]])


def _exact_dynamic_stiffness(
    nodes: np.ndarray, members: list, fixed: list, A: float, I: float, w: float
) -> np.ndarray:  # noqa: E741
    nn = len(nodes)
    Kd = np.zeros((3 * nn, 3 * nn))
    for i, j in members:
        d = nodes[j] - nodes[i]
        L = float(np.hypot(*d))
        c, s = d / L
        loc = np.zeros((6, 6))
        loc[np.ix_([0, 3], [0, 3])] = _bar_dyn(E * A, RHO * A, L, w)
        loc[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = _beam_dyn(E * I, RHO * A, L, w)
        R = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])
        T = np.kron(np.eye(2), R)
        idx = [3 * i, 3 * i + 1, 3 * i + 2, 3 * j, 3 * j + 1, 3 * j + 2]
        Kd[np.ix_(idx, idx)] += T.T @ loc @ T
    free = [k for k in range(3 * nn) if k // 3 not in fixed]
    return Kd[np.ix_(free, free)]


def test_exact_dynamic_stiffness_tends_to_fe_stiffness() -> None:
    f = cantilever(1)
    Kd = _exact_dynamic_stiffness(f.nodes, f.members.tolist(), [0], 1.0, 1 / 12, 1e-3)
    assert np.allclose(Kd, f.K, rtol=1e-6, atol=1e-6 * np.abs(f.K).max())


def portal(
    n_el: int, h: float = 120.0, span: float = 240.0
) -> tuple[fem.Frame2D, np.ndarray, list]:
    """Fixed-base portal frame, each of the 3 members cut into n_el elements."""
    corners = np.array([[0, 0], [0, h], [span, h], [span, 0.0]])
    nodes, members = [corners[0]], []
    for a, b in ((0, 1), (1, 2), (2, 3)):
        start = len(nodes) - 1
        for k in range(1, n_el + 1):
            nodes.append(corners[a] + (corners[b] - corners[a]) * k / n_el)
            members.append([start + k - 1, start + k])
    nodes = np.array(nodes)
    f = fem.Frame2D(nodes, members, E=E, rho=RHO, A=1.0, I=1 / 12, fixed=[0, len(nodes) - 1])
    return f, corners, [[0, 1], [1, 2], [2, 3]]


def test_portal_frame_against_exact_euler_bernoulli() -> None:
    fine, corners, cm = portal(16)
    w_fine = fine.natural_frequencies()[:4]

    exact = []
    for w in w_fine:
        lo, hi = w * (1 - 2e-5), w * (1 + 1e-9)
        f_lo, f_hi = _sdet(corners, cm, lo), _sdet(corners, cm, hi)
        assert f_lo * f_hi < 0, f"no root of the exact frequency equation near {w}"
        exact.append(brentq(lambda x: _sdet(corners, cm, x), lo, hi, xtol=1e-13 * w))
    exact = np.array(exact)
    errs = np.array([(portal(n)[0].natural_frequencies()[:4] - exact) / exact for n in (2, 4, 8)])
    assert np.all(errs > -1e-10)
    assert np.all(np.abs(errs[-1]) < 5e-4), errs
    order = np.log2(errs[1] / errs[2])
    assert np.all(order > 3.5), order


def _sdet(corners: np.ndarray, cm: list, w: float) -> float:
    Kd = _exact_dynamic_stiffness(corners, cm, [0, 3], 1.0, 1 / 12, w)
    sign, logdet = np.linalg.slogdet(Kd / np.abs(Kd).max())
    return float(sign * np.exp(min(logdet, 50.0)))


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_axial_bar_frequencies(mass: str) -> None:
    """Fixed–free bar: ωₙ = (2n−1)π/(2L)·√(E/ρ); consistent from above, lumped from below, O(h²)."""
    L = 50.0
    exact = (2 * np.arange(1, 3) - 1) * np.pi / (2 * L) * np.sqrt(E / RHO)
    errs = []
    for n in (8, 16, 32):
        nodes = [[L * k / n, 0.0] for k in range(n + 1)]
        t = fem.Truss(
            nodes,
            [[k, k + 1] for k in range(n)],
            E=E,
            rho=RHO,
            A=2.0,
            fixed=[0] + [(k, "y") for k in range(1, n + 1)],
            mass=mass,
        )
        errs.append((t.natural_frequencies()[:2] - exact) / exact)
    errs = np.array(errs)
    assert np.all(errs > 0) if mass == "consistent" else np.all(errs < 0)
    order = np.log2(errs[1] / errs[2])
    assert np.all((order > 1.9) & (order < 2.1)), order


def test_truss_statics_by_hand() -> None:
    # Node 1 at (4, 0) hangs on a horizontal bar to (0, 0) and a 3-4-5 bar to (0, 3).
    t = fem.Truss(
        [[0, 0], [4, 0], [0, 3]], [[0, 1], [1, 2]], E=200.0, rho=1.0, A=[1.5, 0.5], fixed=[0, 2]
    )
    P = 10.0
    u = np.linalg.solve(t.K, np.array([0.0, -P]))
    N = t.member_forces(u)
    assert np.allclose(N, [-4 * P / 3, 5 * P / 3], rtol=1e-13)  # compression, tension
    # hand displacements: bar elongations δ = N L/(EA) and compatibility
    d0 = N[0] * 4 / (200 * 1.5)
    d1 = N[1] * 5 / (200 * 0.5)
    ux = d0
    uy = (-d1 - (-0.8) * ux) / 0.6  # e₁ᵀu = −d1 with e₁ = (−0.8, 0.6) from node 1 to node 2
    assert np.allclose(u, [ux, uy], rtol=1e-13)


def test_space_truss_tripod() -> None:
    # Apex above three supports on a circle: each leg carries P/(3 cos α) in compression.
    r, h, P = 3.0, 4.0, 9.0
    base = [[r * np.cos(a), r * np.sin(a), 0.0] for a in 2 * np.pi * np.arange(3) / 3]
    t = fem.Truss(
        base + [[0, 0, h]],
        [[0, 3], [1, 3], [2, 3]],
        E=1.0,
        rho=1.0,
        A=1.0,
        fixed=[0, 1, 2],
        mass="consistent",
    )
    assert t.dofs == [(3, 0), (3, 1), (3, 2)]
    assert t.dof_labels == [(3, "x"), (3, "y"), (3, "z")]
    u = np.linalg.solve(t.K, [0.0, 0.0, -P])
    cos_a = h / 5.0
    assert np.allclose(t.member_forces(u), -P / (3 * cos_a), rtol=1e-12)
    # consistent mass of the apex: Σ ρAL/3 over the legs
    assert np.allclose(np.diag(t.M), 3 * 5.0 / 3)


def test_symmetry_definiteness_and_terms() -> None:
    f, _, _ = portal(3)
    for Mx in (f.M, f.K):
        assert np.linalg.norm(Mx - Mx.T) <= 1e-15 * np.linalg.norm(Mx)
        assert np.linalg.eigvalsh(Mx).min() > 0
    terms = f.terms()
    assert np.allclose(terms.matrix("stiffness"), f.K, rtol=0, atol=1e-12 * np.abs(f.K).max())
    assert np.allclose(terms.matrix("mass"), f.M, rtol=0, atol=1e-12 * np.abs(f.M).max())
    assert np.all(terms.weights > 0)
    # frame element: 3 stiffness terms (axial + 2 bending) and 6 mass terms per member,
    # fewer where a member end is clamped and the term's vector vanishes
    assert set(np.unique(terms.prop[terms.kind == "stiffness"])) == {"A", "I"}
    assert np.all(np.bincount(terms.member[terms.kind == "stiffness"]) == 3)


def test_rayleigh_damping() -> None:
    f = cantilever(6)
    w = f.natural_frequencies()
    D = f.damping(0.01, modes=(0, -1))
    z = f.damping_ratios(D)
    assert np.isclose(z[0], 0.01) and np.isclose(z[-1], 0.01)
    assert np.all(z <= 0.01 + 1e-12), "between the two modes the ratio is below the target"
    alpha, beta = fem.rayleigh_coefficients(w[0], w[1], 0.02)
    assert np.allclose(f.damping(0.02), alpha * f.M + beta * f.K)
    Dm = f.damping(0.005, method="modal")
    assert np.allclose(f.damping_ratios(Dm), 0.005)


def test_fixed_single_dofs_and_dof_index() -> None:
    # pinned-roller simply supported beam: ω₁ = π² √(EI/(ρA L⁴))
    L, n = 100.0, 8
    nodes = [[L * k / n, 0.0] for k in range(n + 1)]
    f = fem.Frame2D(
        nodes,
        [[k, k + 1] for k in range(n)],
        E=E,
        rho=RHO,
        A=1.0,
        I=1 / 12,
        fixed=[(0, "x"), (0, "y"), (n, "y")],
    )
    assert (0, "rz") in f.dof_labels and (0, "x") not in f.dof_labels
    assert f.dof_index(n, "x") == f.dofs.index((n, 0)) == f.dof_index(n, 0)
    w1 = np.pi**2 * np.sqrt(E / 12 / (RHO * L**4))
    assert abs(f.natural_frequencies()[0] / w1 - 1) < 3e-5


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"nodes": [[0, 0], [0, 1], [0, 1]]}, "nodes 1 and 2 coincide"),
        ({"members": [[0, 1], [1, 1]]}, "member 1 joins node 1 to itself"),
        ({"members": [[0, 1], [1, 7]]}, "member 1 names node 7"),
        ({"E": [1.0, -2.0]}, "E: member 1"),
        ({"rho": -1.0}, "rho: member 0"),
        ({"rho": 0.0}, "mass: no mass at node 1 direction x"),
        ({"A": [1.0, np.nan]}, "A: entry 1 is not finite"),
        ({"I": [1.0, 0.0]}, "I: member 1"),
        ({"fixed": [(0, "x"), (0, "y")]}, "mechanism"),
        ({"fixed": [5]}, "fixed: node 5"),
        ({"fixed": [(0, "q")]}, "unknown direction"),
    ],
)
def test_frame_bad_input(kwargs: dict, match: str) -> None:
    args = {
        "nodes": [[0, 0], [0, 1], [1, 1]],
        "members": [[0, 1], [1, 2]],
        "E": 1.0,
        "rho": 1.0,
        "A": 1.0,
        "I": 1.0,
        "fixed": [0],
    }
    args.update(kwargs)
    with pytest.raises(pamix.InputError, match=match):
        fem.Frame2D(**args)


def test_truss_mechanisms_name_a_node() -> None:
    # a square without a diagonal is a mechanism in 2-D
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    with pytest.raises(pamix.InputError, match="mechanism.*node"):
        fem.Truss(sq, [[0, 1], [1, 2], [2, 3]], E=1, rho=1, A=1, fixed=[0, (1, "y")])
    # a node no member reaches
    with pytest.raises(pamix.InputError, match="mechanism: no stiffness at node 3"):
        fem.Truss(sq, [[0, 1], [1, 2], [0, 2]], E=1, rho=1, A=1, fixed=[0, (1, "y")])
    # bracing it works, whatever the units (scale-aware test)
    for s in (1e-6, 1.0, 1e6):
        fem.Truss(
            np.array(sq) * s,
            [[0, 1], [1, 2], [2, 3], [0, 2]],
            E=1e11,
            rho=1,
            A=1e-4,
            fixed=[0, (1, "y"), 3],
        )
    with pytest.raises(pamix.InputError, match="mass"):
        fem.Truss(sq, [[0, 1]], E=1, rho=1, A=1, fixed=[0], mass="diagonal")
    with pytest.raises(pamix.InputError, match="members: expected shape"):
        fem.Truss(sq, [0, 1], E=1, rho=1, A=1, fixed=[0])


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_truss_terms_rebuild_matrices_3d(mass: str) -> None:
    nodes = [[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2], [1, 1, 1.5]]
    members = [[0, 4], [1, 4], [2, 4], [3, 4], [1, 2], [2, 3], [1, 3]]
    t = fem.Truss(
        nodes, members, E=[1, 2, 3, 4, 5, 6, 7], rho=1.5, A=0.3, fixed=[0, 1, 2, 3], mass=mass
    )
    tr = t.terms()
    assert np.allclose(tr.matrix("stiffness"), t.K, atol=1e-14)
    assert np.allclose(tr.matrix("mass"), t.M, atol=1e-14)
    # total translational mass of node 4: Σ over its 4 bars of ρAL/2 (lumped) or ρAL/3 (consistent)
    L = np.linalg.norm(np.array(nodes)[4] - np.array(nodes)[:4], axis=1)
    share = 2.0 if mass == "lumped" else 3.0
    assert np.allclose(np.diag(t.M), np.sum(1.5 * 0.3 * L) / share)


def test_lqr_structure_form_needs_damping() -> None:
    import pamix.control as pc

    f = cantilever(2)
    with pytest.raises(pamix.InputError, match="no damping D"):
        pc.lqr(f, np.eye(f.n_dofs)[:, :1], np.eye(2 * f.n_dofs))
