"""pamix.lyap against scipy, with residual checks, 2×2-block stress and bad-input checks.

Tolerances: relative residual ‖AX + XAᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F) ≤ 1e-12;
X symmetric to 1e-14 relative; agreement with scipy to 100·κ·ε relative, with
κ = 2‖A‖_F‖X‖_F/‖Q‖_F the lower bound of the condition number that both solvers face.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import pamix
from pamix.models import chain_system, random_stable

EPS = np.finfo(float).eps


def spd(n: int, seed: int) -> np.ndarray:
    C = np.random.default_rng(seed).standard_normal((n, n))
    return C @ C.T


def orthogonal(n: int, seed: int) -> np.ndarray:
    Z, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))
    return Z


def check(A: np.ndarray, Q: np.ndarray, compare: bool = True) -> np.ndarray:
    X = pamix.lyap(A, Q)
    assert X.shape == A.shape
    res = pamix.lyap_residual(A, X, Q)
    assert res <= 1e-12, res
    assert np.linalg.norm(X - X.T) <= 1e-14 * np.linalg.norm(X)
    if compare:
        Xs = sla.solve_continuous_lyapunov(A, -Q)
        kappa = 2 * np.linalg.norm(A) * np.linalg.norm(X) / np.linalg.norm(Q)
        err = np.linalg.norm(X - Xs) / np.linalg.norm(Xs)
        assert err <= max(100 * kappa * EPS, 1e-13), (err, kappa)
    return X


@pytest.mark.parametrize("n", [1, 2, 5, 17, 40, 48, 49, 97, 200, 300])
def test_random_nonnormal_matches_scipy(n: int) -> None:
    check(random_stable(n, seed=n), spd(n, n))


@pytest.mark.parametrize("m", [1, 3, 20, 60, 150])
def test_lightly_damped_second_order(m: int) -> None:
    A, Q = chain_system(m, zeta=0.005)  # 2m states, ζ = 0.5 %
    check(A, Q)


def test_residual_definition() -> None:
    A, Q = random_stable(30, seed=3), spd(30, 4)
    X = pamix.lyap(A, Q)
    R = A @ X + X @ A.T + Q
    ref = np.linalg.norm(R) / (2 * np.linalg.norm(A) * np.linalg.norm(X) + np.linalg.norm(Q))
    assert pamix.lyap_residual(A, X, Q) == pytest.approx(ref, rel=1e-6, abs=1e-18)
    # and it can fail: a wrong X has a large residual
    assert pamix.lyap_residual(A, 1.01 * X, Q) > 1e-4


@pytest.mark.parametrize("n, sigma", [(2, 1e-3), (7, 1e-2), (64, 1e-3), (131, 1e-4), (250, 1e-2)])
def test_two_by_two_block_stress(n: int, sigma: float) -> None:
    """Almost all eigenvalues complex and lightly damped, non-normal: all 2×2 Schur blocks.

    (Strong coupling across near-resonant blocks makes X astronomically large — a problem
    singular to working precision — so the non-normal part is banded and moderate.)
    """
    rng = np.random.default_rng(n)
    D = np.zeros((n, n))
    for k in range(0, n - 1, 2):
        om = 0.5 + 4.5 * rng.random()
        D[k : k + 2, k : k + 2] = [[-sigma, om], [-om, -sigma * rng.random()]]  # non-standard 2×2
    if n % 2:
        D[-1, -1] = -1.0
    U = np.triu(rng.standard_normal((n, n)) * 0.2, 2)
    D += U - np.triu(U, 5)
    Z = orthogonal(n, n + 1)
    A = Z @ D @ Z.T
    check(A, spd(n, n + 2))


def test_repeated_and_defective_eigenvalues() -> None:
    n = 60
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)  # one Jordan block at −1
    check(A, np.eye(n))
    B = np.kron(np.eye(n // 2), np.array([[-0.1, 2.0], [-2.0, -0.1]]))  # repeated pair
    Z = orthogonal(n, 5)
    check(Z @ B @ Z.T, spd(n, 6))


def test_indefinite_q_and_unstable_a_with_unique_solution() -> None:
    A = np.diag([1.0, 2.0, -4.0])  # λi + λj ≠ 0 for all pairs
    Q = np.array([[1.0, 2.0, 0.0], [2.0, -1.0, 1.0], [0.0, 1.0, 3.0]])
    X = pamix.lyap(A, Q)
    assert np.allclose(A @ X + X @ A.T + Q, 0, atol=1e-12)


def test_small_sizes_and_layouts() -> None:
    X0 = pamix.lyap(np.zeros((0, 0)), np.zeros((0, 0)))
    assert X0.shape == (0, 0)
    X1 = pamix.lyap([[-2.0]], [[3.0]])
    assert X1[0, 0] == pytest.approx(0.75, rel=1e-15)
    A = np.asfortranarray(random_stable(20, seed=1))
    Q = spd(20, 2)
    X = pamix.lyap(A, Q)
    assert np.array_equal(X, pamix.lyap(np.ascontiguousarray(A), Q))
    assert np.array_equal(pamix.lyap(A, np.zeros((20, 20))), np.zeros((20, 20)))


def test_errors() -> None:
    with pytest.raises(pamix.InputError, match="A: must be square"):
        pamix.lyap(np.ones((2, 3)), np.eye(2))
    with pytest.raises(pamix.InputError, match="Q: expected shape"):
        pamix.lyap(-np.eye(3), np.eye(2))
    with pytest.raises(pamix.InputError, match="A: .*not finite"):
        pamix.lyap(np.array([[np.nan, 0], [0, -1.0]]), np.eye(2))
    with pytest.raises(pamix.InputError, match="Q: .*not finite"):
        pamix.lyap(-np.eye(2), np.array([[np.inf, 0], [0, 1.0]]))
    with pytest.raises(pamix.InputError, match="Q: must be symmetric"):
        pamix.lyap(-np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]]))
    with pytest.raises(ValueError):  # the classes are ValueErrors too
        pamix.lyap(np.ones(3), np.eye(3))


@pytest.mark.parametrize(
    "A",
    [
        np.array([[0.0, 1.0], [-1.0, 0.0]]),  # λ = ±i
        np.array([[1.0, 0.0], [0.0, -1.0]]),  # λ = ±1
        np.zeros((1, 1)),  # λ = 0
        np.diag([-1.0, -2.0, 2.0, -3.0]),  # λ2 + λ3 = 0 among stable ones
        np.block(
            [[-np.eye(3), np.ones((3, 2))], [np.zeros((2, 3)), np.array([[0.0, 3.0], [-3.0, 0.0]])]]
        ),
    ],
    ids=["pm_i", "pm_1", "zero", "pair_in_diag", "pm_3i_in_block"],
)
def test_singular(A: np.ndarray) -> None:
    with pytest.raises(pamix.SingularProblemError, match="A: .*λi \\+ λj"):
        pamix.lyap(A, np.eye(A.shape[0]))


def test_singular_after_rounding() -> None:
    """λ = ±1, ±2i hidden by a random orthogonal similarity: singular only up to rounding."""
    D = np.zeros((6, 6))
    D[:4, :4] = np.diag([-1.0, 1.0, -2.0, 3.0])
    D[4:, 4:] = [[0.0, 2.0], [-2.0, 0.0]]
    Z = orthogonal(6, 9)
    with pytest.raises(pamix.SingularProblemError):
        pamix.lyap(Z @ D @ Z.T, spd(6, 3))


def test_one_schur_form_serves_many_right_hand_sides() -> None:
    import time

    rng = np.random.default_rng(11)
    n = 300
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    Qs = [(lambda r: r @ r.T)(rng.standard_normal((n, n))) for _ in range(3)]
    s = pamix.LyapunovSolver(A)
    assert s.n == n and np.isclose(s.max_re_eig, np.linalg.eigvals(A).real.max(), atol=1e-12)
    for Q in Qs:
        X = s.solve(Q)
        assert np.array_equal(X, pamix.lyap(A, Q))  # the same bits as a fresh solve
        assert np.array_equal(pamix.lyap(s, Q), X)
        assert pamix.lyap_residual(A, X, Q) <= 1e-12
    X, info = s.solve(Qs[0], full_output=True)
    assert info["residual"] <= 1e-12
    t0 = time.perf_counter()
    for Q in Qs:
        pamix.lyap(A, Q)
    fresh = time.perf_counter() - t0
    t0 = time.perf_counter()
    for Q in Qs:
        s.solve(Q)
    reused = time.perf_counter() - t0
    assert reused < fresh  # the Schur form is most of a solve
    with pytest.raises(pamix.InputError, match="Q"):
        s.solve(np.eye(n + 1))
    with pytest.raises(pamix.InputError, match="A"):
        pamix.LyapunovSolver(np.ones((2, 3)))
    assert "LyapunovSolver(n=300" in repr(s)
