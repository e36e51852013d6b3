"""Reuse of one ideal closed loop's Lyapunov solution across redesigns."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix.scaling import truss_problem


@pytest.fixture(scope="module")
def problem() -> dict:
    return truss_problem(3, 12)


def test_reuse_gives_the_same_answer(problem: dict) -> None:
    first = pamix.redesign(**problem)
    again = pamix.redesign(**problem, reuse=first)
    assert again.U == pytest.approx(first.U, rel=1e-12)
    assert np.allclose(again.delta, first.delta, rtol=1e-9, atol=1e-12 * np.abs(first.s).max())
    assert again.loop_key == first.loop_key
    # other bounds, other weight: the same loop, so X is reused; the answer is a fresh one
    lo = problem["lower"] * 1.1 if np.ndim(problem["lower"]) else problem["lower"]
    other = pamix.redesign(**{**problem, "lower": lo, "R": 2.0 * np.eye(3)}, reuse=first)
    fresh = pamix.redesign(**{**problem, "lower": lo, "R": 2.0 * np.eye(3)})
    assert other.U == pytest.approx(fresh.U, rel=1e-10)
    assert np.allclose(other.X, fresh.X, rtol=0, atol=1e-12 * np.abs(fresh.X).max())


def test_reuse_refuses_another_loop(problem: dict) -> None:
    first = pamix.redesign(**problem)
    G2 = 1.5 * np.asarray(problem["G"])
    with pytest.raises(pamix.InputError, match="different ideal closed loop"):
        pamix.redesign(**{**problem, "G": G2}, reuse=first)
    with pytest.raises(pamix.InputError, match="RedesignResult"):
        pamix.redesign(**problem, reuse=first.X)


def test_core_checks_the_reused_x(problem: dict) -> None:
    """The core does not take X on trust: a wrong X is refused by its Lyapunov residual."""
    first = pamix.redesign(**problem)
    st = problem["model"]
    args = (st.M, st.D, st.K, problem["B"], problem["H"], problem["G"])
    kw = dict(terms=st.terms, kinds=st.kinds, s=st.values, lower=problem["lower"])
    forged = pamix.redesign_terms(*args, **kw)  # a genuine result of the same loop …
    forged.X = first.X * (1 + 1e-2)  # … whose X we tamper with
    with pytest.raises(pamix.InputError, match="does not solve the Lyapunov equation"):
        pamix.redesign_terms(*args, **kw, reuse=forged)
    asym = first.X.copy()
    asym[0, 1] += 1e-3 * np.abs(asym).max()
    forged.X = asym
    with pytest.raises(pamix.InputError, match="symmetric"):
        pamix.redesign_terms(*args, **kw, reuse=forged)


def test_exact_law_with_reuse() -> None:
    """Example 4's exact section law (several re-linearisations on one closed loop, one
    Lyapunov solve) gives the same answer when X comes from the first-order run."""
    from pamix.example4 import build

    ex = build()
    kw = dict(B=ex.B, H=ex.H, G=ex.G, D=ex.D, X0=ex.X0, variables="depth", lower=0.0)
    linear = pamix.redesign(ex.model, **kw)
    exact = pamix.redesign(ex.model, **kw, law="exact")
    exact_reused = pamix.redesign(ex.model, **kw, law="exact", reuse=linear)
    assert exact.law_iterations >= 2
    assert exact_reused.U == pytest.approx(exact.U, rel=1e-10)
    assert np.allclose(exact_reused.delta, exact.delta, rtol=1e-8, atol=1e-12)
