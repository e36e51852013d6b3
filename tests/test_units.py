"""Results do not depend on units or time scale (feasibility and the optimum in SI,
mm-t-s, lbf-in, seconds/milliseconds/microseconds), and no result is called optimal unless
it passes the self-check."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_redesign import random_chain

import pamix
import pamix.fem as fem
from pamix.examples import paper_example
from pamix.generators import point_actuators

# unit systems: (length per metre, mass per kg, time per second) -> factors for E, rho, A, L
LBF, INCH = 4.4482216152605, 0.0254  # N per lbf, m per inch
SLINCH = LBF / INCH  # kg per lbf·s²/in


def tower(length: float = 1.0, mass: float = 1.0, time: float = 1.0):
    """An aluminium tower (2 nodes per floor 1 m apart, 3 floors of 1 m, per floor two
    columns, a beam, two diagonals; base fixed) in units where 1 m = 1/length, 1 kg =
    1/mass, 1 s = 1/time (e.g. mm: length=1e-3; lbf-in: length=INCH, mass=SLINCH)."""
    L = 1.0 / length
    E = 70e9 * length * time**2 / mass  # Pa = kg/(m s²)
    rho = 2700.0 * length**3 / mass
    A = 1e-4 / length**2
    nodes = np.array([[x, y] for y in range(4) for x in (0.0, 1.0)]) * L
    members = []
    for f in range(3):
        a, b, c, d = 2 * f, 2 * f + 1, 2 * f + 2, 2 * f + 3
        members += [[a, c], [b, d], [c, d], [a, d], [b, c]]
    t = fem.Truss(nodes, members, E=E, rho=rho, A=A, fixed=[0, 1], mass="lumped")
    D = t.damping(0.02, modes=(0, -1))
    B = point_actuators(t, [(2, 0), (2, 1)])  # x and y at a first-floor node
    # collocated PD loop fixed in SI, converted: N/m = kg/s², N s/m = kg/s
    kp, kd = 2.0e6, 1.0e3
    G = -np.hstack([kp * time**2 / mass * B.T, kd * time / mass * B.T])
    H = np.eye(2 * t.n_dofs)
    return t, D, B, H, G


def _solve(t, D, B, H, G, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", pamix.AccuracyWarning)
        return pamix.redesign(
            t, B=B, H=H, G=G, D=D, variables="area", lower=0.5 * t.A, upper=2 * t.A, **kw
        )


UNITS = {
    "SI": (1.0, 1.0, 1.0),
    "SI, ms": (1.0, 1.0, 1e-3),
    "SI, us": (1.0, 1.0, 1e-6),
    "mm-t-s": (1e-3, 1e3, 1.0),
    "lbf-in": (INCH, SLINCH, 1.0),
}


STRATEGIES = [
    {"subspace": "dense", "products": "explicit"},
    {"subspace": "structured", "products": "matrix_free"},
]


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_si_truss_same_answer_in_every_unit_system(strategy: dict) -> None:
    """The small-problem (dense, explicit) and large-problem (structured, matrix-free)
    strategies alike."""
    ref = _solve(*tower(), **strategy)
    # Lemma 1: only the two members joining the actuated node 3 to the ground can change
    assert ref.feasible_dim == 2 and ref.movable == ["A1", "A5"]
    assert 0.0 < ref.reduction < 1.0 and ref.check()
    for name, (ln, ms, tm) in UNITS.items():
        t, D, B, H, G = tower(ln, ms, tm)
        r = _solve(t, D, B, H, G, **strategy)
        assert (r.subspace, r.products) == (strategy["subspace"], strategy["products"])
        assert r.feasible_dim == 2 and r.movable == ref.movable, name
        assert abs(r.reduction - ref.reduction) <= 1e-7, (name, r.reduction, ref.reduction)
        # the same physical change of area (areas scale as length⁻²)
        assert np.allclose(r.delta * ln**2, ref.delta, rtol=1e-7, atol=1e-12 * 1e-4), name
        assert r.check() and r.checks["passed"], name


def test_uniform_scaling_direction_is_not_feasible_in_si() -> None:
    """The near-uniform scaling of every area scales K and M but not the fixed D: it changes
    the loop's damping, which the velocity block of the constraint must see in SI units."""
    t, D, B, H, G = tower()
    r = _solve(t, D, B, H, G)
    lo, hi = r.rank_gap
    assert np.sqrt(hi / max(lo, 1e-300)) > 1e3  # a clear decision
    # forcing the rank tolerance above that direction's eigenvalue makes a wrong design, and
    # the self-check refuses it instead of calling it optimal
    assert 1e-5 < hi < 1e-2  # ~ζ²: the velocity block's share of that direction's force
    kw = {"variables": "area", "lower": 0.5 * t.A, "upper": 2 * t.A, "rank_tol": 2 * hi}
    with pytest.raises(pamix.NumericalError, match="self-check.*closed loop"):
        pamix.redesign(t, B=B, H=H, G=G, D=D, **kw)
    with pytest.warns(pamix.AccuracyWarning, match="unclear"):
        bad = pamix.redesign(t, B=B, H=H, G=G, D=D, accept_failed=True, **kw)
    assert bad.feasible_dim == 3 and bad.checks["closed_loop_residual"] > 1e-3
    assert not bad.converged and bad.status == "failed check" and not bad.checks["passed"]
    assert not bad.check(raise_on_failure=False).ok


def _time_scaled_example(n: int, tau: float):
    """Paper example n with time rescaled: k·τ², d·τ, G's position columns ·τ², velocity ·τ."""
    ex = paper_example(n)
    st = ex.structure
    s2 = pamix.LumpedStructure(st.Bk, st.k * tau**2, st.Bd, st.d * tau, st.Bm, st.m)
    nq = st.n_q
    G = ex.G.copy()
    G[:, :nq] *= tau**2
    G[:, nq:] *= tau
    nk, nd, _ = st.sizes
    lower = ex.lower.copy()
    lower[:nk] *= tau**2
    lower[nk : nk + nd] *= tau
    return s2, ex.B, ex.H, G, lower


@pytest.mark.parametrize("tau", [1e-3, 1.0, 1e3])
@pytest.mark.parametrize("method", ["exact", "algorithm1", "algorithm2"])
def test_example1_rescaled_in_time(tau: float, method: str) -> None:
    st, B, H, G, lower = _time_scaled_example(1, tau)
    r = pamix.redesign(st, B=B, H=H, G=G, lower=lower, method=method)
    assert r.converged and r.check()
    assert abs(100 * r.reduction - 99.7124) < 5e-4, r.reduction
    ref = paper_example(1).run()
    assert abs(r.reduction - ref.reduction) <= 1e-8
    assert np.allclose(r.dk / tau**2, ref.dk, atol=1e-6) and np.allclose(r.dm, ref.dm, atol=1e-6)


def _rescaled(st, B, H, G, lower, upper, tau, mu, alpha):
    """The same physical problem with time ×τ⁻¹ (values k·τ², d·τ), mass/force ×μ and the
    coordinates q = diag(α) q' (terms, B, H transform; element values do not)."""
    A = np.diag(alpha)
    s2 = pamix.LumpedStructure(
        A @ st.Bk, mu * tau**2 * st.k, A @ st.Bd, mu * tau * st.d, A @ st.Bm, mu * st.m
    )
    nq = st.n_q
    G2 = mu * G.copy()
    G2[:, :nq] *= tau**2
    G2[:, nq:] *= tau
    H2 = H @ np.kron(np.eye(2), A)
    nk, nd, _ = st.sizes
    f = np.concatenate([np.full(nk, mu * tau**2), np.full(nd, mu * tau), np.full(st.sizes[2], mu)])
    # the same disturbance: X0' = T X0 Tᵀ with x' = T x, T = diag(A⁻¹, τ A⁻¹) (t' = t/τ)
    Ai = np.diag(1.0 / alpha)
    Tx = np.block([[Ai, np.zeros_like(Ai)], [np.zeros_like(Ai), tau * Ai]])
    return s2, A @ B, H2, G2, lower * f, upper * f, f, Tx


@pytest.mark.parametrize("seed", range(6))
def test_random_problems_invariant_to_time_mass_and_coordinate_units(seed: int) -> None:
    """Property: random chains and random unit changes give the same feasible dimension,
    the same movable elements, the same reduction, and changes that scale like the units.
    (The disturbance X0 is given and transformed with the states: the default X0, a unit
    impulse at every coordinate, weights the coordinates by their units by definition.)"""
    st, B, H, G = random_chain(5, seed)
    lower, upper = 0.6 * st.values, 1.5 * st.values
    X0 = pamix.control.impulse_covariance_input(st.M)
    base = pamix.redesign(st, B=B, H=H, G=G, lower=lower, upper=upper, X0=X0)
    rng = np.random.default_rng(100 + seed)
    for _ in range(3):
        tau = 10.0 ** rng.uniform(-4, 4)
        mu = 10.0 ** rng.uniform(-3, 3)
        alpha = 10.0 ** rng.uniform(-3, 3, st.n_q)
        s2, B2, H2, G2, lo2, up2, f, Tx = _rescaled(st, B, H, G, lower, upper, tau, mu, alpha)
        r = pamix.redesign(s2, B=B2, H=H2, G=G2, lower=lo2, upper=up2, X0=Tx @ X0 @ Tx.T)
        msg = f"tau={tau:.2e} mu={mu:.2e}"
        assert r.feasible_dim == base.feasible_dim, msg
        assert r.movable == base.movable, msg
        assert abs(r.reduction - base.reduction) <= 1e-8, msg
        assert np.allclose(r.delta / f, base.delta, rtol=1e-6, atol=1e-9 * np.abs(st.values).max())
        assert r.check(), msg


def test_no_feasible_change_warns_and_says_why() -> None:
    """A truss tower with two horizontal actuators at the top: no member can change."""
    from pamix.generators import planar_truss

    geo = planar_truss(1, 6)
    t = fem.Truss(geo.nodes, geo.members, E=70e9, rho=2700.0, A=1e-4, fixed=geo.fixed)
    top = [n for n in range(geo.nodes.shape[0]) if geo.nodes[n, 1] == geo.nodes[:, 1].max()]
    B = point_actuators(t, [(top[0], 0), (top[1], 0)])
    G = -np.hstack([2e6 * B.T, 2e3 * B.T])
    D = t.damping(0.02, modes=(0, -1))
    with pytest.warns(pamix.NoFeasibleChangeWarning, match="no actuator reaches") as rec:
        r = pamix.redesign(t, B=B, H=np.eye(2 * t.n_dofs), G=G, D=D, lower=0.5 * t.A)
    assert r.feasible_dim == 0 and r.movable == [] and r.reduction == 0.0
    assert "at node" in str(rec[0].message)
