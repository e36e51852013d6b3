"""Small model generators used by demos, tests and benchmarks."""

from __future__ import annotations

import numpy as np

from .base import first_order

__all__ = ["chain_system", "second_order_state_space", "random_stable"]


def second_order_state_space(M: np.ndarray, D: np.ndarray, K: np.ndarray) -> np.ndarray:
    r"""State matrix :math:`A = [0, I; -M^{-1}K, -M^{-1}D]` for :math:`x = (q, \dot q)` (paper Eq. 29)."""
    return first_order(np.asarray(M, dtype=float), D, K)[0]


def chain_system(n: int, zeta: float = 0.005, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A lightly damped fixed–free chain of ``n`` masses and springs, in state space.

    Masses and springs are drawn in [1, 2) (seeded); damping is modal with ratio ``zeta``
    in every mode. Returns ``(A, Q)`` with ``Q = [0; M⁻¹][0; M⁻¹]ᵀ`` (a unit impulse at each coordinate).
    """
    rng = np.random.default_rng(seed)
    m = 1.0 + rng.random(n)
    k = 1.0 + rng.random(n)
    K = np.diag(k + np.append(k[1:], 0.0)) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    M = np.diag(m)
    # modal damping: D = M Φ diag(2 ζ ω) Φᵀ M with Φ mass-normalised
    mi = 1.0 / np.sqrt(m)
    w2, V = np.linalg.eigh(mi[:, None] * K * mi[None, :])
    Phi = mi[:, None] * V
    D = M @ Phi @ np.diag(2.0 * zeta * np.sqrt(w2)) @ Phi.T @ M
    D = 0.5 * (D + D.T)
    A = second_order_state_space(M, D, K)
    Bs = np.vstack([np.zeros((n, n)), np.diag(1.0 / m)])
    return A, Bs @ Bs.T


def random_stable(n: int, seed: int = 0, shift: float = 0.5) -> np.ndarray:
    """A random non-normal stable matrix: Gaussian, shifted so max Re λ = −``shift``."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    a = np.max(np.linalg.eigvals(A).real)
    return A - (a + shift) * np.eye(n)
