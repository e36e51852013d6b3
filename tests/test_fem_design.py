"""Member design variables of FE models (linking matrix, exact section law) and Example 4."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
import pamix.control as pc
import pamix.fem as fem
from pamix.example4 import build, closed_loop_mismatch, redesign_frame


def _portal() -> fem.Frame2D:
    nodes = [[0, 0], [0, 50], [80, 50], [80, 0], [40, 70]]
    members = [[0, 1], [1, 4], [4, 2], [2, 3], [1, 2]]
    A = np.array([1.0, 2.0, 1.5, 1.0, 0.5])
    b = np.array([1.0, 1.3, 0.8, 1.1, 0.6])
    return fem.Frame2D(nodes, members, E=1e7, rho=2.6e-4, A=A, I=A * b**2 / 12, fixed=[0, 3])


def test_linking_is_the_derivative_of_the_section_law() -> None:
    f = _portal()
    b0 = f.design_values("depth")
    assert np.allclose(f.term_weights(b0), f.terms().weights, rtol=1e-14)
    rng = np.random.default_rng(1)
    b = b0 * (1 + 0.3 * rng.random(b0.shape))
    T = f.linking(b)
    h = 1e-6
    for m in range(b.shape[0]):
        e = np.zeros_like(b)
        e[m] = h
        fd = (f.term_weights(b + e) - f.term_weights(b - e)) / (2 * h)
        assert np.allclose(T[:, m], fd, rtol=1e-7, atol=1e-9 * np.abs(fd).max())
    t = fem.Truss(
        [[0, 0], [3, 0], [0, 4]], [[0, 1], [1, 2]], E=2.0, rho=1.0, A=[1.0, 2.0], fixed=[0, 2]
    )
    assert np.allclose(
        t.linking(variable="area") @ np.ones(2), t.terms().weights / t.A[t.terms().member]
    )
    with pytest.raises(pamix.InputError, match="depth"):
        t.linking(variable="depth")


def test_exact_section_law_equals_a_rebuilt_model() -> None:
    f = _portal()
    b0 = f.design_values("depth")
    w = f.A / b0
    b = b0 * np.array([1.5, 0.5, 1.0, 2.0, 0.1])
    g = fem.Frame2D(f.nodes, f.members, E=f.E, rho=f.rho, A=w * b, I=w * b**3 / 12, fixed=[0, 3])
    assert np.allclose(f.term_weights(b), g.terms().weights, rtol=1e-13)
    assert np.allclose(g.terms().vectors, f.terms().vectors, atol=1e-12)


@pytest.fixture(scope="module")
def ex4() -> object:
    return build()


def test_example4_ovc(ex4: object) -> None:
    o = ex4.ovc
    assert o.converged
    assert np.all(o.variances <= ex4.sigma2 * (1 + 1e-6))
    assert np.any(o.active)
    assert ex4.model.members.shape[0] == 10
    z = ex4.model.damping_ratios(ex4.D)
    assert np.isclose(z.max(), 0.01) and np.all(z > 0)


@pytest.mark.parametrize("law", ["first-order", "exact"])
def test_example4_redesign(ex4: object, law: str) -> None:
    r = redesign_frame(ex4, law)
    assert r.U < r.U0
    assert r.mismatch <= 1e-9
    assert np.all(r.b >= -1e-12)
    # only the column under node 2 can change without changing the closed loop (Lemma 1)
    assert abs(r.db[0]) > 1e-3
    assert np.all(np.abs(r.db[1:]) < 1e-6)
    # independent check: rebuild the frame with the new depths, compare closed loops
    f = ex4.model
    b = np.maximum(r.b, 0.0)
    keep = b > 1e-9
    g = fem.Frame2D(
        f.nodes,
        f.members[keep],
        E=f.E[keep],
        rho=f.rho[keep],
        A=b[keep],
        I=b[keep] ** 3 / 12,
        fixed=[6, 7, 8],
    )
    mm, Ga, U = closed_loop_mismatch(ex4, f.term_weights(b) - f.terms().weights)
    A0, B0 = pc.state_space(f.M, ex4.D, f.K, ex4.B)
    A1, B1 = pc.state_space(g.M, ex4.D, g.K, ex4.B)
    ideal, new = A0 + B0 @ ex4.G, A1 + B1 @ Ga
    rel = np.linalg.norm(new - ideal) / np.linalg.norm(ideal)
    if law == "exact":
        assert rel <= 1e-9
        assert np.isclose(U, r.U, rtol=1e-9)


def test_example4_braced_variant_changes_members_1_and_7() -> None:
    ex = build(geometry="braced")
    r = redesign_frame(ex, "exact")
    assert r.mismatch <= 1e-9 and r.U < r.U0
    changed = np.flatnonzero(np.abs(r.db) > 1e-6) + 1
    assert changed.tolist() == [1, 7]
