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
    "TermColumns",
    "as_term_columns",
    "sum_terms",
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


class TermColumns:
    r"""The vectors :math:`a_t` of elementary terms as compressed sparse columns.

    A member of a truss or frame touches a few DOFs, so its terms have a few non-zeros
    each; a model of 10,000 states holds some 50,000 of them, 2 GB as a dense array and a
    few MB here. The redesign passes them to the core in this form.

    Parameters
    ----------
    indptr : (n_t + 1,) array of int
        Column t holds the entries ``indptr[t]:indptr[t + 1]`` of ``indices`` and ``data``.
    indices : (nnz,) array of int
        Row (DOF) of each entry, in ``[0, n_rows)``.
    data : (nnz,) array of float
        Value of each entry (finite).
    n_rows : int
        Number of DOFs n_q.
    """

    def __init__(self, indptr: Any, indices: Any, data: Any, n_rows: int) -> None:
        # 1-D arrays of the right type are kept as they are (no copy: a model's own arrays)
        ptr, idx, val = (
            np.asarray(x, dtype=dt)
            for x, dt in ((indptr, np.int64), (indices, np.int64), (data, np.float64))
        )
        ptr, idx, val = (x if x.ndim == 1 else x.ravel() for x in (ptr, idx, val))
        if ptr.size < 1 or ptr[0] != 0 or np.any(np.diff(ptr) < 0) or ptr[-1] != idx.size:
            raise InputError("terms: indptr must rise from 0 to the number of entries")
        if idx.size != val.size:
            raise InputError(
                f"terms: {idx.size} row indices but {val.size} values in the sparse columns"
            )
        if idx.size and (idx.min() < 0 or idx.max() >= n_rows):
            raise InputError(f"terms: a row index lies outside [0, {n_rows})")
        if not np.all(np.isfinite(val)):
            raise InputError("terms: contains non-finite entries")
        self.indptr, self.indices, self.data = ptr, idx, val
        self.n_rows = int(n_rows)

    @classmethod
    def from_dense(cls, a: Any) -> TermColumns:
        """The sparse columns of a dense ``(n_q, n_t)`` array (exact zeros dropped)."""
        A = np.asarray(a, dtype=np.float64)
        if A.ndim != 2:
            raise InputError(f"terms: expected a 2-D array, found shape {A.shape}")
        cols, rows = np.nonzero(A.T)  # ordered by column, then row
        ptr = np.zeros(A.shape[1] + 1, dtype=np.int64)
        np.cumsum(np.bincount(cols, minlength=A.shape[1]), out=ptr[1:])
        return cls(ptr, rows, A[rows, cols], A.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_q, n_t)``, as the dense array would have."""
        return (self.n_rows, int(self.indptr.size - 1))

    @property
    def nnz(self) -> int:
        """Number of stored entries."""
        return int(self.data.size)

    def column(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(rows, values) of the non-zeros of column ``t``."""
        a, b = self.indptr[t], self.indptr[t + 1]
        return self.indices[a:b], self.data[a:b]

    def toarray(self) -> np.ndarray:
        """The dense ``(n_q, n_t)`` array (n_q · n_t doubles: small models only)."""
        out = np.zeros(self.shape)
        cols = np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))
        out[self.indices, cols] = self.data
        return out

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        a = self.toarray()
        return a if dtype is None else a.astype(dtype)

    def weighted_sum(self, weights: Any, select: Any = None) -> np.ndarray:
        r""":math:`\sum_t w_t a_t a_t^T` over the selected columns, as a dense n_q × n_q array
        (cost: the sum of the squared non-zeros per column, not n_q² per term)."""
        n, nt = self.shape
        w = np.asarray(weights, dtype=np.float64).ravel()
        if w.size != nt:
            raise InputError(f"weights: expected {nt} entries, found {w.size}")
        sel = np.ones(nt, dtype=bool) if select is None else np.asarray(select, dtype=bool)
        counts = np.diff(self.indptr)
        out = np.zeros(n * n)
        for k in np.unique(counts[sel & (counts > 0)]):
            ts = np.flatnonzero(sel & (counts == k))
            pos = self.indptr[ts][:, None] + np.arange(k)  # (m, k) entry positions
            r, v = self.indices[pos], self.data[pos] * np.sqrt(np.abs(w[ts]))[:, None]
            sgn = np.sign(w[ts])[:, None, None]
            flat = (r[:, :, None] * n + r[:, None, :]).ravel()
            out += np.bincount(flat, (sgn * v[:, :, None] * v[:, None, :]).ravel(), n * n)
        return out.reshape(n, n)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TermColumns):
            return NotImplemented
        return (
            self.n_rows == other.n_rows
            and np.array_equal(self.indptr, other.indptr)
            and np.array_equal(self.indices, other.indices)
            and np.array_equal(self.data, other.data)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"TermColumns({self.shape[0]} DOFs × {self.shape[1]} terms, {self.nnz} non-zeros)"


def as_term_columns(terms: Any, n_rows: int) -> TermColumns | np.ndarray:
    """``terms`` as given to a redesign: a :class:`TermColumns`, a scipy.sparse matrix (taken
    as its CSC form, without densifying) or a dense ``(n_rows, n_t)`` array (returned as a
    float array). Raises :class:`~pamix.InputError` naming ``terms`` on a wrong shape."""
    if isinstance(terms, TermColumns):
        tc = terms
    elif hasattr(terms, "tocsc") and hasattr(terms, "shape"):
        c = terms.tocsc()
        c.sum_duplicates()
        tc = TermColumns(c.indptr, c.indices, c.data, int(c.shape[0]))
    else:
        A = np.asarray(terms, dtype=np.float64)
        if A.ndim != 2 or A.shape[0] != n_rows:
            raise InputError(f"terms: expected shape ({n_rows}, n_t), found {A.shape}")
        if not np.all(np.isfinite(A)):
            raise InputError("terms: contains non-finite entries")
        return A
    if tc.shape[0] != n_rows:
        raise InputError(f"terms: expected {n_rows} rows (DOFs), found shape {tc.shape}")
    return tc


def sum_terms(terms: TermColumns | np.ndarray, weights: Any, select: Any) -> np.ndarray:
    r""":math:`\sum_{t \in \text{select}} w_t a_t a_t^T` for dense or sparse term columns."""
    if isinstance(terms, TermColumns):
        return terms.weighted_sum(weights, select)
    sel = np.asarray(select, dtype=bool)
    A = terms[:, sel]
    return (A * np.asarray(weights, dtype=float)[sel]) @ A.T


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
    #: the vectors a_t: a dense (n_q, n_t) array or :class:`TermColumns`
    terms: np.ndarray | TermColumns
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
