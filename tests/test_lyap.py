"""pamix.lyap against scipy, with residual checks and bad-input checks."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import pamix
from pamix.models import chain_system, random_stable


@pytest.mark.parametrize("n", [1, 2, 5, 17, 40])
def test_random_nonnormal_matches_scipy(n: int) -> None:
    A = random_stable(n, seed=n)
    rng = np.random.default_rng(n)
    C = rng.standard_normal((n, n))
    Q = C @ C.T
    X = pamix.lyap(A, Q)
    assert pamix.lyap_residual(A, X, Q) <= 1e-12
    assert np.linalg.norm(X - X.T) <= 1e-14 * np.linalg.norm(X)
    Xs = sla.solve_continuous_lyapunov(A, -Q)
    assert np.linalg.norm(X - Xs) <= 1e-8 * np.linalg.norm(Xs)


@pytest.mark.parametrize("n", [3, 20])
def test_lightly_damped_second_order(n: int) -> None:
    A, Q = chain_system(n, zeta=0.005)
    X = pamix.lyap(A, Q)
    assert pamix.lyap_residual(A, X, Q) <= 1e-12


def test_indefinite_q_and_unstable_a_with_unique_solution() -> None:
    A = np.diag([1.0, 2.0, -4.0])  # λi + λj ≠ 0 for all pairs
    Q = np.array([[1.0, 2.0, 0.0], [2.0, -1.0, 1.0], [0.0, 1.0, 3.0]])
    X = pamix.lyap(A, Q)
    assert np.allclose(A @ X + X @ A.T + Q, 0, atol=1e-12)


def test_errors() -> None:
    with pytest.raises(pamix.InputError, match="A: must be square"):
        pamix.lyap(np.ones((2, 3)), np.eye(2))
    with pytest.raises(pamix.InputError, match="Q: expected shape"):
        pamix.lyap(-np.eye(3), np.eye(2))
    with pytest.raises(pamix.InputError, match="not finite"):
        pamix.lyap(np.array([[np.nan, 0], [0, -1.0]]), np.eye(2))
    with pytest.raises(pamix.InputError, match="Q: must be symmetric"):
        pamix.lyap(-np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]]))
    with pytest.raises(pamix.SingularProblemError):
        pamix.lyap(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.eye(2))  # λ = ±i
    with pytest.raises(ValueError):  # the classes are ValueErrors too
        pamix.lyap(np.ones(3), np.eye(3))
