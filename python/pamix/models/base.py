r"""What every model shares: the kinds of elementary terms, the first-order form of
:math:`M\ddot q + D\dot q + Kq = Bu`, modal quantities, and the names of member variables.

This module imports nothing else of pamix but the error classes and the argument checks:
everything above it (the other models, the analysis, the redesign) builds on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_vector
from ..errors import InputError

__all__ = [
    "STIFFNESS",
    "DAMPING",
    "MASS",
    "KIND_CODES",
    "first_order",
    "closed_loop",
    "ModalModel",
    "DesignSpace",
    "rayleigh_coefficients",
    "member_variable_names",
]

#: Kind codes of elementary terms (the core's ``Kind``).
STIFFNESS, DAMPING, MASS = 0, 1, 2
#: Names accepted for the kinds of terms.
KIND_CODES = {
    "stiffness": STIFFNESS,
    "k": STIFFNESS,
    "damping": DAMPING,
    "d": DAMPING,
    "mass": MASS,
    "m": MASS,
}


def first_order(
    M: np.ndarray, D: np.ndarray, K: np.ndarray, B: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    r"""The first-order form of :math:`M\ddot q + D\dot q + Kq = Bu` for :math:`x = (q, \dot q)`
    (paper Eq. 29): :math:`A = [0, I; -M^{-1}K, -M^{-1}D]`, :math:`B_s = [0; M^{-1}B]`.

    ``B`` defaults to the identity (:math:`B_s = [0; M^{-1}]`, a force at every coordinate).
    One linear solve with M for all three blocks; the arrays are not checked (callers
    check their arguments).
    """
    n = M.shape[0]
    Bm = np.eye(n) if B is None else B
    lower = np.linalg.solve(M, np.hstack([-K, -D, Bm]))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :] = lower[:, : 2 * n]
    Bs = np.zeros((2 * n, Bm.shape[1]))
    Bs[n:, :] = lower[:, 2 * n :]
    return A, Bs


def closed_loop(
    M: np.ndarray, D: np.ndarray, K: np.ndarray, B: np.ndarray, G: np.ndarray, H: np.ndarray
) -> np.ndarray:
    r"""The closed loop :math:`A + B_s G H` of the structure with the controller u = G H x."""
    A, Bs = first_order(M, D, K, B)
    return A + Bs @ G @ H


def rayleigh_coefficients(
    omega_i: float, omega_j: float, zeta_i: float, zeta_j: float | None = None
) -> tuple[float, float]:
    r"""Coefficients of Rayleigh damping :math:`D = \alpha M + \beta K`.

    Solves :math:`\zeta_k = \alpha/(2\omega_k) + \beta\omega_k/2` for the two modes
    :math:`k = i, j` (rad/s). With :math:`\zeta_i = \zeta_j = \zeta`:
    :math:`\alpha = 2\zeta\omega_i\omega_j/(\omega_i+\omega_j)`,
    :math:`\beta = 2\zeta/(\omega_i+\omega_j)`.
    """
    zj = zeta_i if zeta_j is None else zeta_j
    if not (omega_i > 0 and omega_j > 0) or np.isclose(omega_i, omega_j, rtol=1e-12, atol=0):
        raise InputError(f"modes: need two distinct positive frequencies, got {omega_i}, {omega_j}")
    a = np.array([[1.0 / (2 * omega_i), omega_i / 2], [1.0 / (2 * omega_j), omega_j / 2]])
    alpha, beta = np.linalg.solve(a, np.array([zeta_i, zj]))
    return float(alpha), float(beta)


def member_variable_names(model: Any, variable: str) -> list[str]:
    """Names of the member design variables: ``A1..`` (area), ``b1..`` (depth), or the
    element names of a matrix model."""
    if hasattr(model, "element_names"):
        return list(model.element_names)
    prefix = {"area": "A", "depth": "b"}[variable]
    return [f"{prefix}{i + 1}" for i in range(np.asarray(model.members).shape[0])]


@dataclass
class DesignSpace:
    r"""What a model offers a redesign (:meth:`design_space` of every model).

    The structure is :math:`M\ddot q + D\dot q + Kq = Bu`; its elementary terms
    :math:`w_t a_t a_t^T` (columns of ``terms``, kinds 0 stiffness, 1 damping, 2 mass) move
    with the design variables g through the linking matrix, :math:`\Delta w = T g`
    (``T=None``: the identity).
    """

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    terms: np.ndarray
    kinds: np.ndarray
    T: Any
    #: current values of the design variables and their names
    s: np.ndarray
    names: list[str]
    #: default lower bound of the values after redesign
    lower: float = 0.0
    #: names of the coordinates for messages (None: q1, q2, ...)
    labels: list[str] | None = None
    #: the exact section law's arrays for the core (None: the first-order law)
    law: dict[str, np.ndarray] | None = None
    #: "linear" or "exact": what the result reports
    law_name: str = "linear"
    #: the change of the total mass per unit change of each design variable (None: the
    #: model does not know its mass); the row of :func:`pamix.constraints.mass`
    mass: np.ndarray | None = None


class ModalModel:
    """Modal quantities and proportional damping of a model with matrices ``M`` and ``K``."""

    _freq: np.ndarray | None = None
    _modes: np.ndarray | None = None

    @property
    def M(self) -> np.ndarray:  # pragma: no cover - every model defines it
        raise NotImplementedError

    @property
    def K(self) -> np.ndarray:  # pragma: no cover - every model defines it
        raise NotImplementedError

    def _eig(self) -> tuple[np.ndarray, np.ndarray]:
        if self._freq is None:
            L = np.linalg.cholesky(self.M)
            Li = np.linalg.inv(L)
            w2, V = np.linalg.eigh(Li @ self.K @ Li.T)
            self._freq = np.sqrt(np.maximum(w2, 0.0))
            self._modes = Li.T @ V  # mass-normalised: Φᵀ M Φ = I
        assert self._modes is not None
        return self._freq, self._modes

    def natural_frequencies(self, hz: bool = False) -> np.ndarray:
        r"""Undamped natural frequencies, ascending: :math:`K\phi = \omega^2 M\phi`.

        Returns rad/s, or Hz with ``hz=True``.
        """
        w = self._eig()[0]
        return w / (2 * np.pi) if hz else w.copy()

    def mode_shapes(self) -> np.ndarray:
        r"""Mass-normalised mode shapes Φ (columns), :math:`\Phi^T M \Phi = I`."""
        return self._eig()[1].copy()

    def damping(
        self,
        zeta: float | Sequence[float] = 0.01,
        modes: tuple[int, int] = (0, 1),
        method: str = "rayleigh",
    ) -> np.ndarray:
        r"""Proportional damping matrix D from a target damping ratio.

        ``method="rayleigh"``: :math:`D = \alpha M + \beta K` with damping ratio ``zeta`` (or a
        pair) in the two modes ``modes`` (0-based; negative counts from the highest), see
        :func:`rayleigh_coefficients`. Between the two modes the ratio is below the target,
        outside above it; choosing ``modes=(0, -1)`` makes ``zeta`` the *maximum* ratio of all
        modes. ``method="modal"``: :math:`D = M\Phi\,\mathrm{diag}(2\zeta\omega_k)\Phi^T M`,
        ratio ``zeta`` in every mode.

        D does not depend on the member sizes (the paper's assumption in Example 4): pass it
        to the redesign as a fixed matrix.
        """
        w, phi = self._eig()
        if method == "modal":
            z = as_vector("zeta", zeta, w.shape[0])
            Mphi = self.M @ phi
            D = (Mphi * (2 * z * w)) @ Mphi.T
            return 0.5 * (D + D.T)
        if method != "rayleigh":
            raise InputError(f"method: expected 'rayleigh' or 'modal', got {method!r}")
        z = np.atleast_1d(np.asarray(zeta, dtype=float))
        if z.size not in (1, 2) or not np.all(np.isfinite(z)) or np.any(z < 0):
            raise InputError(f"zeta: expected one or two non-negative ratios, got {zeta!r}")
        n = w.shape[0]
        i, j = modes
        if not (-n <= i < n and -n <= j < n):
            raise InputError(f"modes: indices {modes} out of range for {n} modes")
        alpha, beta = rayleigh_coefficients(w[i], w[j], float(z[0]), float(z[-1]))
        return alpha * self.M + beta * self.K

    def damping_ratios(self, D: np.ndarray) -> np.ndarray:
        r"""Modal damping ratios :math:`\phi_k^T D \phi_k / (2\omega_k)` of a damping matrix."""
        w, phi = self._eig()
        return np.einsum("ik,ij,jk->k", phi, D, phi) / (2 * w)
