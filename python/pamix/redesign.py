r"""Structure redesign for minimum active control power (Lu & Skelton, Sections II–IV).

Given a structure :math:`M\ddot q + D\dot q + Kq = Bu` with the controller
:math:`u = G H x`, :math:`x = (q, \dot q)` that gives the *ideal* closed loop, find changes of
the structure's elements that keep that closed loop exactly, with a new active gain
:math:`G_a`, and need the least active power

.. math::  U = \operatorname{trace}(G_a H X H^T G_a^T R)            \quad\text{(paper Eq. 31)}

where :math:`(A+B_sGH)X + X(A+B_sGH)^T + X_0 = 0` (Eq. 30) is the ideal loop's state
correlation. The changes must be realisable passively (Lemma 1, Eq. 23); then
:math:`G_a = G + B^+ F H^+` (Eq. 24).

Two entry points:

* :func:`redesign` for a :class:`LumpedStructure` (springs, dampers, masses and their
  connectivity matrices Bk, Bd, Bm — the paper's setting), and
* :func:`redesign_terms`, the generic low-level entry used by finite-element models: the
  structure changes through *elementary rank-one terms* :math:`a_t` (columns of ``terms``)
  of a kind (0 stiffness, 1 damping, 2 mass) moved by design variables :math:`g` through a
  linking matrix :math:`T`: :math:`\Delta K = \sum_{t\in K} (Tg)_t\, a_t a_t^T`, likewise
  :math:`\Delta D`, :math:`\Delta M`; bounds ``lower <= s + g <= upper`` on the design
  variables (``s`` their current values). For a lumped structure ``T = I`` and the terms are
  the columns of Bk, Bd, Bm.

Methods: ``"exact"`` (default; feasible subspace + active-set QP with a KKT certificate),
``"algorithm1"`` and ``"algorithm2"`` (the paper's two algorithms; see the README for the
corrections of the OCR'd rules and the option ``printed=True`` that restores them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from . import _core
from ._validate import as_matrix, as_vector
from .errors import DegenerateSolutionError, InputError, NumericalError

__all__ = [
    "STIFFNESS",
    "DAMPING",
    "MASS",
    "LumpedStructure",
    "RedesignResult",
    "CheckReport",
    "Plant",
    "redesign",
    "redesign_terms",
    "redesign_defaults",
]

STIFFNESS, DAMPING, MASS = 0, 1, 2
_KIND_CODES = {
    "stiffness": STIFFNESS,
    "k": STIFFNESS,
    "damping": DAMPING,
    "d": DAMPING,
    "mass": MASS,
    "m": MASS,
}
_METHODS = ("exact", "algorithm1", "algorithm2")
_OPTIONS = (
    "rank_tol",
    "max_iter",
    "alpha",
    "eps",
    "printed",
    "rho0",
    "rho_max",
    "check_stability",
)


def redesign_defaults() -> dict[str, Any]:
    """The default solver options (defined once, in the Rust core).

    >>> import pamix
    >>> pamix.redesign_defaults()["method"]
    'exact'
    """
    return dict(_core.redesign_defaults())


# --------------------------------------------------------------------------------------
# Lumped structures
# --------------------------------------------------------------------------------------


class LumpedStructure:
    r"""Springs, dampers and masses with their connectivity (paper Eqs. 10–15).

    :math:`K = B_k \operatorname{diag}(k) B_k^T`, :math:`D = B_d \operatorname{diag}(d) B_d^T`,
    :math:`M = B_m \operatorname{diag}(m) B_m^T`.

    Parameters
    ----------
    Bk, Bd, Bm : (n_q, n_k), (n_q, n_d), (n_q, n_m) array_like
        Connectivity matrices: column i says which coordinates element i joins.
    k, d, m : array_like
        Element values (spring stiffnesses, damper coefficients, masses), all >= 0;
        M must be positive definite.

    Examples
    --------
    >>> import numpy as np, pamix
    >>> s = pamix.LumpedStructure(Bk=[[1.0, -1.0], [0.0, 1.0]], k=[2.0, 1.0],
    ...                           Bd=[[1.0], [0.0]], d=[0.1], Bm=np.eye(2), m=[1.0, 2.0])
    >>> s.K
    array([[ 3., -1.],
           [-1.,  1.]])
    """

    def __init__(self, Bk: object, k: object, Bd: object, d: object, Bm: object, m: object) -> None:
        bk = as_matrix("Bk", Bk)
        nq = bk.shape[0]
        bd = as_matrix("Bd", Bd)
        bm = as_matrix("Bm", Bm)
        for name, b in (("Bd", bd), ("Bm", bm)):
            if b.shape[0] != nq:
                raise InputError(
                    f"{name}: expected {nq} rows (the coordinates of Bk), found {b.shape[0]}"
                )
        if nq == 0:
            raise InputError("Bk: the structure has no coordinates")
        kv = as_vector("k", k, bk.shape[1])
        dv = as_vector("d", d, bd.shape[1])
        mv = as_vector("m", m, bm.shape[1])
        for name, v in (("k", kv), ("d", dv), ("m", mv)):
            neg = np.flatnonzero(v < 0)
            if neg.size:
                i = int(neg[0])
                raise InputError(f"{name}: element values must be >= 0, but {name}{i + 1} = {v[i]}")
        self._Bk, self._Bd, self._Bm = bk, bd, bm
        self._k, self._d, self._m = kv, dv, mv
        M = self.M
        try:
            np.linalg.cholesky(M)
            ok = np.linalg.eigvalsh(M).min() > 1e-13 * max(np.abs(M).max(), 1e-300)
        except np.linalg.LinAlgError:
            ok = False
        if not ok:
            raise InputError(
                "m: the masses give a mass matrix M = Bm diag(m) Bmᵀ that is not positive "
                "definite (every coordinate needs mass)"
            )

    # connectivity and values -------------------------------------------------------
    @property
    def Bk(self) -> np.ndarray:
        return self._Bk.copy()

    @property
    def Bd(self) -> np.ndarray:
        return self._Bd.copy()

    @property
    def Bm(self) -> np.ndarray:
        return self._Bm.copy()

    @property
    def k(self) -> np.ndarray:
        return self._k.copy()

    @property
    def d(self) -> np.ndarray:
        return self._d.copy()

    @property
    def m(self) -> np.ndarray:
        return self._m.copy()

    @property
    def n_q(self) -> int:
        """Number of coordinates."""
        return int(self._Bk.shape[0])

    @property
    def sizes(self) -> tuple[int, int, int]:
        """(n_k, n_d, n_m): numbers of springs, dampers, masses."""
        return (self._Bk.shape[1], self._Bd.shape[1], self._Bm.shape[1])

    # assembled matrices -------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix Bk diag(k) Bkᵀ."""
        return (self._Bk * self._k) @ self._Bk.T

    @property
    def D(self) -> np.ndarray:
        """Damping matrix Bd diag(d) Bdᵀ."""
        return (self._Bd * self._d) @ self._Bd.T

    @property
    def M(self) -> np.ndarray:
        """Mass matrix Bm diag(m) Bmᵀ."""
        return (self._Bm * self._m) @ self._Bm.T

    # the generic description --------------------------------------------------------
    @property
    def values(self) -> np.ndarray:
        """All element values ordered (k, d, m)."""
        return np.concatenate([self._k, self._d, self._m])

    @property
    def terms(self) -> np.ndarray:
        """Elementary terms [Bk Bd Bm] (n_q × (n_k+n_d+n_m))."""
        return np.hstack([self._Bk, self._Bd, self._Bm])

    @property
    def kinds(self) -> np.ndarray:
        """Kind of each term: 0 stiffness, 1 damping, 2 mass."""
        nk, nd, nm = self.sizes
        return np.concatenate(
            [np.full(nk, STIFFNESS), np.full(nd, DAMPING), np.full(nm, MASS)]
        ).astype(np.int64)

    @property
    def names(self) -> list[str]:
        """Element names k1.., d1.., m1.. in the order of :attr:`values`."""
        nk, nd, nm = self.sizes
        return (
            [f"k{i + 1}" for i in range(nk)]
            + [f"d{i + 1}" for i in range(nd)]
            + [f"m{i + 1}" for i in range(nm)]
        )

    def with_changes(self, delta: object) -> LumpedStructure:
        """A new structure with element values ``values + delta`` (ordered k, d, m).

        Tiny negative values from rounding (``>= -1e-12`` times the largest value) are
        clipped to zero; larger ones raise :class:`InputError`.
        """
        n = sum(self.sizes)
        dv = as_vector("delta", delta, n)
        v = self.values + dv
        tiny = 1e-12 * max(1.0, float(np.abs(self.values).max()))
        v = np.where((v < 0) & (v >= -tiny), 0.0, v)
        nk, nd, _ = self.sizes
        return LumpedStructure(self._Bk, v[:nk], self._Bd, v[nk : nk + nd], self._Bm, v[nk + nd :])

    def __repr__(self) -> str:
        nk, nd, nm = self.sizes
        return (
            f"LumpedStructure(n_q={self.n_q}, springs={nk}, dampers={nd}, masses={nm}, "
            f"k={_fmt(self._k)}, d={_fmt(self._d)}, m={_fmt(self._m)})"
        )


def _fmt(v: np.ndarray, n: int = 6) -> str:
    v = np.asarray(v)
    s = ", ".join(f"{x:.4g}" for x in v[:n])
    return f"[{s}{', ...' if v.size > n else ''}]"


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


@dataclass
class CheckReport:
    """Outcome of :meth:`RedesignResult.check`: one line per check; truthy when all pass."""

    items: list[tuple[str, bool, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(passed for _, passed, _ in self.items)

    @property
    def failures(self) -> list[str]:
        return [f"{name}: {detail}" for name, passed, detail in self.items if not passed]

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        return "\n".join(
            f"  [{'ok' if p else 'FAIL'}] {name}: {detail}" for name, p, detail in self.items
        )


class Plant(NamedTuple):
    """A structure with its controller: M q'' + D q' + K q = B u, u = G H x, x = (q, q')."""

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    B: np.ndarray
    H: np.ndarray
    G: np.ndarray


@dataclass
class _Inputs:
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    B: np.ndarray
    H: np.ndarray
    G: np.ndarray
    terms: np.ndarray
    kinds: np.ndarray
    T: np.ndarray | None
    s: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: list[str]


class RedesignResult:
    """The optimal passive/active split.

    Attributes
    ----------
    U0, U : float
        Active power before and after redesign (paper Eq. 31); ``U`` is evaluated
        directly as trace(R Ga H X Hᵀ Gaᵀ).
    reduction : float
        1 − U/U0.
    delta : ndarray
        Changes of the design variables (for a lumped structure: (Δk, Δd, Δm) ordered as the
        columns of Bk, Bd, Bm). ``dk``, ``dd``, ``dm`` are its parts (lumped only).
    Ga : ndarray
        The new active gain G + B⁺ F H⁺ (paper Eq. 24).
    structure : LumpedStructure or None
        The redesigned structure (lumped only).
    method, iterations, converged, message
        Which solver, how many iterations, whether it met its stopping rule.
    kkt : dict
        KKT certificate: ``stationarity``, ``bound_violation``, ``equality``,
        ``complementarity`` (relative), ``min_multiplier`` and the multipliers
        ``lambda_lower``/``lambda_upper``.
    null_dim : int
        Dimension of the feasible subspace (changes that keep the closed loop).
    closed_loop_residual : float
        ‖A'cl − Acl‖_F/‖Acl‖_F of the redesigned loop (computed in Rust; :meth:`check`
        recomputes it independently in numpy).
    degenerate : bool
        M' is not positive definite (the structure is deleted: DESIGN.md §3).
    """

    def __init__(self, raw: dict[str, Any], inputs: _Inputs, structure: Any = None) -> None:
        self._raw = raw
        self._in = inputs
        self.method: str = raw["method"]
        self.U0: float = float(raw["U0"])
        self.U: float = float(raw["U"])
        self.U_qp: float = float(raw["U_qp"])
        self.delta: np.ndarray = np.asarray(raw["g"])
        self.w: np.ndarray = np.asarray(raw["w"])
        self.Ga: np.ndarray = np.asarray(raw["Ga"])
        self.iterations: int = int(raw["iterations"])
        self.converged: bool = bool(raw["converged"])
        self.message: str = str(raw["message"])
        self.history: np.ndarray = np.asarray(raw["history"])
        self.null_dim: int = int(raw["null_dim"])
        self.kkt: dict[str, Any] = dict(raw["kkt"])
        self.closed_loop_residual: float = float(raw["closed_loop_residual"])
        self.mass_min_eig: float = float(raw["mass_min_eig"])
        self.degenerate: bool = bool(raw["degenerate"])
        self.degenerate_reason: str = str(raw["degenerate_reason"])
        self.X: np.ndarray = np.asarray(raw["X"])
        self.P: np.ndarray = np.asarray(raw["P"])
        self.q: np.ndarray = np.asarray(raw["q"])
        self.EtE: np.ndarray = np.asarray(raw["EtE"])
        self.rank_gap: tuple[float, float] = (
            float(raw["largest_null"]),
            float(raw["smallest_kept"]),
        )
        self.names: list[str] = list(inputs.names)
        self.s: np.ndarray = inputs.s
        self.lower: np.ndarray = inputs.lower
        self.upper: np.ndarray = inputs.upper
        self._original = structure
        self.structure: LumpedStructure | None = None
        if isinstance(structure, LumpedStructure) and not self.degenerate:
            self.structure = structure.with_changes(self.delta)

    @property
    def reduction(self) -> float:
        """Relative power reduction 1 − U/U0."""
        return 1.0 - self.U / self.U0 if self.U0 != 0 else 0.0

    @property
    def values(self) -> np.ndarray:
        """Design-variable values after redesign, s + delta."""
        return self.s + self.delta

    def _part(self, i: int) -> np.ndarray:
        if not isinstance(self._original, LumpedStructure):
            raise AttributeError("dk/dd/dm exist for LumpedStructure redesigns only")
        nk, nd, nm = self._original.sizes
        cuts = [0, nk, nk + nd, nk + nd + nm]
        return self.delta[cuts[i] : cuts[i + 1]]

    @property
    def dk(self) -> np.ndarray:
        """Spring changes Δk (columns of Bk)."""
        return self._part(0)

    @property
    def dd(self) -> np.ndarray:
        """Damper changes Δd (columns of Bd)."""
        return self._part(1)

    @property
    def dm(self) -> np.ndarray:
        """Mass changes Δm (columns of Bm)."""
        return self._part(2)

    @property
    def status(self) -> str:
        if self.degenerate:
            return "degenerate"
        return "optimal" if self.converged else "not converged"

    def _redesigned_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M', D', K' rebuilt from the redesigned element values (lumped) or terms."""
        inp = self._in
        if isinstance(self._original, LumpedStructure):
            o = self._original
            nk, nd, _ = o.sizes
            v = self.values
            Bk, Bd, Bm = o.Bk, o.Bd, o.Bm
            return (
                (Bm * v[nk + nd :]) @ Bm.T,
                (Bd * v[nk : nk + nd]) @ Bd.T,
                (Bk * v[:nk]) @ Bk.T,
            )
        w = self.w
        A = inp.terms
        out = []
        for kind, base in ((MASS, inp.M), (DAMPING, inp.D), (STIFFNESS, inp.K)):
            sel = inp.kinds == kind
            out.append(base + (A[:, sel] * w[sel]) @ A[:, sel].T)
        return out[0], out[1], out[2]

    def plant(self, which: str = "redesigned") -> Plant:
        """The structure and controller before or after redesign, as a :class:`Plant`.

        ``which="original"`` gives (M, D, K, B, H, G): the given structure with the ideal
        controller; ``"redesigned"`` gives (M', D', K', B, H, Ga). Both have the same
        closed loop (that is what the redesign keeps).
        """
        inp = self._in
        if which == "original":
            return Plant(inp.M, inp.D, inp.K, inp.B, inp.H, inp.G)
        if which == "redesigned":
            M2, D2, K2 = self._redesigned_matrices()
            return Plant(M2, D2, K2, inp.B, inp.H, self.Ga)
        raise InputError(f"which: must be 'original' or 'redesigned', got {which!r}")

    def check(self, tol: float = 1e-9, raise_on_failure: bool = True) -> CheckReport:
        r"""Verify the answer independently (numpy), and raise if it is wrong.

        1. the redesigned closed loop with Ga equals the ideal one:
           ‖A'cl − Acl‖_F / ‖Acl‖_F ≤ ``tol`` with
           A'cl = [0 I; −M'⁻¹K' −M'⁻¹D'] + [0; M'⁻¹B] Ga H;
        2. the bounds hold (to ``1e-7`` relative: Algorithm 1 meets bounds only to its
           stopping tolerance);
        3. M' is positive definite (else :class:`DegenerateSolutionError`).

        Returns a :class:`CheckReport` (truthy when all pass). Raises
        :class:`DegenerateSolutionError` if M' is singular, :class:`NumericalError` if
        another check fails (``raise_on_failure=False`` only returns the report).
        """
        inp = self._in
        rep = CheckReport()
        M2, D2, K2 = self._redesigned_matrices()
        ev = np.linalg.eigvalsh(0.5 * (M2 + M2.T))
        mref = np.linalg.eigvalsh(inp.M).max()
        pd = bool(ev.min() > 1e-10 * mref)
        rep.items.append(
            (
                "M' positive definite",
                pd,
                f"smallest eigenvalue of M' = {ev.min():.4e} (largest of M {mref:.4e})",
            )
        )
        if pd:
            A0 = _closed_loop(inp.M, inp.D, inp.K, inp.B, inp.G, inp.H)
            A1 = _closed_loop(M2, D2, K2, inp.B, self.Ga, inp.H)
            res = float(np.linalg.norm(A1 - A0) / np.linalg.norm(A0))
            rep.items.append(
                (
                    "closed loop unchanged",
                    res <= tol,
                    f"‖A'cl − Acl‖/‖Acl‖ = {res:.2e} (tolerance {tol:.0e})",
                )
            )
        else:
            rep.items.append(("closed loop unchanged", False, "M' is singular: undefined"))
        v = self.values
        btol = 1e-7
        fl, fu = np.isfinite(inp.lower), np.isfinite(inp.upper)
        lo = np.full(v.size, -np.inf)
        hi = np.full(v.size, -np.inf)
        lo[fl] = (inp.lower[fl] - v[fl]) / np.maximum(1, np.abs(inp.lower[fl]))
        hi[fu] = (v[fu] - inp.upper[fu]) / np.maximum(1, np.abs(inp.upper[fu]))
        worst = float(max(lo.max(initial=-np.inf), hi.max(initial=-np.inf), 0.0))
        which = ""
        if worst > btol:
            j = int(np.argmax(np.maximum(lo, hi)))
            which = f" at {inp.names[j]}"
        rep.items.append(
            (
                "bounds hold",
                worst <= btol,
                f"largest relative violation {worst:.2e}{which} (tolerance {btol:.0e})",
            )
        )
        rep.items.append(("converged", self.converged, self.message))
        if raise_on_failure and not rep.ok:
            if not pd:
                raise DegenerateSolutionError(
                    "check: the redesigned mass matrix M' is not positive definite — the "
                    "answer deletes the structure (uniform-scaling direction g = −s, "
                    "DESIGN.md §3); bound a mass away from zero.\n" + str(rep)
                )
            raise NumericalError("check: the redesign failed its checks:\n" + str(rep))
        return rep

    def summary(self) -> str:
        """A few lines: method, status, powers, iterations, residuals, the changes."""
        k = self.kkt
        lines = [
            f"redesign ({self.method}): {self.status}, {self.iterations} iterations — {self.message}",
            f"  U0 = {self.U0:.6g}   U = {self.U:.6g}   reduction = {100 * self.reduction:.2f} %",
            f"  feasible subspace dim {self.null_dim}; closed-loop residual "
            f"{self.closed_loop_residual:.2e}",
            f"  KKT: stationarity {k['stationarity']:.1e}, bounds {k['bound_violation']:.1e}, "
            f"equality {k['equality']:.1e}, complementarity {k['complementarity']:.1e}, "
            f"min multiplier {k['min_multiplier']:.2e}",
        ]
        if isinstance(self._original, LumpedStructure):
            lines += [
                f"  dk = {np.array2string(self.dk, precision=4, suppress_small=True)}",
                f"  dd = {np.array2string(self.dd, precision=4, suppress_small=True)}",
                f"  dm = {np.array2string(self.dm, precision=4, suppress_small=True)}",
            ]
        else:
            lines.append(f"  delta = {_fmt(self.delta, 8)}")
        if self.degenerate:
            lines.append("  DEGENERATE: " + self.degenerate_reason)
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"<RedesignResult {self.method} {self.status}: U0={self.U0:.4g} U={self.U:.4g} "
            f"reduction={100 * self.reduction:.1f}% iterations={self.iterations} "
            f"n_vars={self.delta.size} null_dim={self.null_dim} "
            f"closed_loop_residual={self.closed_loop_residual:.1e}>"
        )

    # --- sweeps and robustness (issue 14) ---
    def robustness(
        self, seed: int = 0, samples: int = 1000, errors: Any = (0.01, 0.05, 0.10), **options: Any
    ) -> Any:
        """Gain margin, Monte-Carlo element/gain errors, H2/H∞, before vs after the redesign:
        see :func:`pamix.robustness.robustness` (returns a ``RobustnessReport``)."""
        from .robustness import robustness

        return robustness(self, seed=seed, samples=samples, errors=errors, **options)


def _closed_loop(M, D, K, B, G, H) -> np.ndarray:  # noqa: ANN001
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])
    Bs = np.vstack([np.zeros((n, B.shape[1])), Minv @ B])
    return A + Bs @ G @ H


# --------------------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------------------


def _bounds(name: str, v: object, n: int, default: float, names: list[str]) -> np.ndarray:
    if v is None:
        return np.full(n, default)
    if isinstance(v, dict):
        out = np.full(n, default)
        for key, val in v.items():
            if key not in names:
                raise InputError(f"{name}: unknown element {key!r} (known: {', '.join(names)})")
            out[names.index(key)] = float(val)
        return out
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be converted to a float array ({exc})") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.ndim != 1 or arr.shape[0] != n:
        raise InputError(f"{name}: expected length {n}, found shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise InputError(f"{name}: entry {int(np.flatnonzero(np.isnan(arr))[0])} is NaN")
    return arr


def _linking(T: object, nt: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, Any]:
    if T is None:
        e = np.zeros(0, dtype=np.int64)
        return e, e, np.zeros(0), nt, True, None
    if hasattr(T, "tocoo"):
        coo = T.tocoo()  # scipy.sparse
        shape = coo.shape
        rows, cols, vals = coo.row, coo.col, np.asarray(coo.data, dtype=np.float64)
        dense = None
    else:
        dense = as_matrix("T", T)
        shape = dense.shape
        rows, cols = np.nonzero(dense)
        vals = dense[rows, cols]
    if shape[0] != nt:
        raise InputError(f"T: expected {nt} rows (one per term), found {shape[0]}")
    if not np.all(np.isfinite(vals)):
        raise InputError("T: contains non-finite entries")
    return (
        np.asarray(rows, dtype=np.int64),
        np.asarray(cols, dtype=np.int64),
        np.asarray(vals, dtype=np.float64),
        int(shape[1]),
        False,
        dense,
    )


def redesign_terms(
    M: object,
    D: object,
    K: object,
    B: object,
    H: object,
    G: object,
    *,
    terms: object,
    kinds: object,
    s: object,
    T: object = None,
    lower: object = None,
    upper: object = None,
    R: object = None,
    X0: object = None,
    method: str = "exact",
    names: list[str] | None = None,
    allow_degenerate: bool = False,
    _structure: Any = None,
    **options: Any,
) -> RedesignResult:
    r"""Minimum-active-power redesign over elementary rank-one terms (the generic entry).

    The structure :math:`M\ddot q + D\dot q + Kq = Bu`, :math:`u = GHx` changes by

    .. math:: \Delta K = \sum_{t:\,\kappa_t = 0} w_t a_t a_t^T,\quad
              \Delta D = \sum_{t:\,\kappa_t = 1} w_t a_t a_t^T,\quad
              \Delta M = \sum_{t:\,\kappa_t = 2} w_t a_t a_t^T,\qquad w = T g

    (paper Eqs. 10–15 with T = I). Over the design variables g the QP is
    :math:`U(g) = U_0 + 2 q^T g + g^T P g` with :math:`P = T^T P_t T`, :math:`q = T^T q_t`,
    the closed-loop constraint :math:`E g = 0` with Gram :math:`T^T (E^TE)_t T` (Lemma 1,
    Eq. 23; Lemma 3, Eqs. 42–43), and bounds ``lower <= s + g <= upper``.

    Parameters
    ----------
    M, D, K : (n_q, n_q) array_like
        Current mass (SPD), damping and stiffness (symmetric) matrices.
    B : (n_q, n_u) array_like
        Actuator influence, full column rank.
    H : (n_z, 2 n_q) array_like
        Measurements of x = (q, q'), full row rank.
    G : (n_u, n_z) array_like
        The controller of the ideal closed loop (must be asymptotically stable).
    terms : (n_q, n_t) array_like
        Column t is the vector a_t of term t.
    kinds : (n_t,) array_like of int or str
        0/"stiffness"/"k", 1/"damping"/"d", 2/"mass"/"m".
    s : (n_v,) array_like
        Current values of the design variables.
    T : (n_t, n_v) array_like or scipy.sparse matrix, optional
        Linking matrix (default identity, n_v = n_t).
    lower, upper : scalar, (n_v,) array_like or dict name -> value, optional
        Bounds on s + g (default: no bounds; ±inf entries mean none).
    R : (n_u, n_u) array_like, optional
        Positive definite weight (default I).
    X0 : (2 n_q, 2 n_q) array_like, optional
        Initial-condition correlation in Eq. 30 (default [0; M⁻¹][0; M⁻¹]ᵀ, DESIGN.md §2).
    method : {"exact", "algorithm1", "algorithm2"}
    names : list of str, optional
        Names of the design variables for messages (default g[i]).
    allow_degenerate : bool
        Return a degenerate answer (M' singular) instead of raising.
    **options
        ``rank_tol`` (feasible-subspace rank tolerance, default 1e-10 relative on the
        unit-diagonal-scaled EᵀE), ``max_iter``, ``alpha`` and ``eps`` (Algorithm 1),
        ``rho0``, ``rho_max`` (Algorithm 2), ``printed`` (the algorithms' rules exactly as
        printed), ``check_stability``. Defaults: :func:`redesign_defaults`.

    Returns
    -------
    RedesignResult

    Raises
    ------
    InputError
        Bad shapes or values (the message names the argument), unstable ideal loop.
    InfeasibleError
        The bounds cannot all be met by a change that keeps the closed loop (names them).
    DegenerateSolutionError
        The optimum makes M' singular (unless ``allow_degenerate``).

    Examples
    --------
    >>> import numpy as np, pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> st = ex.structure
    >>> res = pamix.redesign_terms(st.M, st.D, st.K, ex.B, ex.H, ex.G, terms=st.terms,
    ...                            kinds=st.kinds, s=st.values, lower=ex.lower)
    >>> round(res.U0, 4), round(res.U, 6)
    (0.2792, 0.000803)
    """
    unknown = sorted(set(options) - set(_OPTIONS))
    if unknown:
        raise InputError(
            f"options: unknown keyword(s) {', '.join(unknown)}; known: {', '.join(_OPTIONS)}"
        )
    if method not in _METHODS:
        raise InputError(f"method: must be one of {', '.join(map(repr, _METHODS))}, got {method!r}")
    Mm = as_matrix("M", M)
    nq = Mm.shape[0]
    if Mm.shape != (nq, nq):
        raise InputError(f"M: must be square, found shape {Mm.shape}")
    Dm = as_matrix("D", D, (nq, nq))
    Km = as_matrix("K", K, (nq, nq))
    Bm_ = as_matrix("B", B, (nq, None))
    Hm = as_matrix("H", H, (None, 2 * nq))
    Gm = as_matrix("G", G, (Bm_.shape[1], Hm.shape[0]))
    A = as_matrix("terms", terms, (nq, None))
    nt = A.shape[1]
    kv = np.asarray(kinds)
    if kv.ndim != 1 or kv.shape[0] != nt:
        raise InputError(
            f"kinds: expected {nt} entries (one per column of terms), found shape {kv.shape}"
        )
    if kv.dtype.kind in "US":
        try:
            kv = np.array([_KIND_CODES[str(x).lower()] for x in kv], dtype=np.int64)
        except KeyError as exc:
            raise InputError(f"kinds: unknown kind {exc}") from None
    else:
        kv = kv.astype(np.int64)
    rows, cols, vals, nv, ident, Tdense = _linking(T, nt)
    sv = as_vector("s", s, nv)
    nm = list(names) if names is not None else [f"g[{i}]" for i in range(nv)]
    if len(nm) != nv:
        raise InputError(f"names: expected {nv} names, found {len(nm)}")
    lo = _bounds("lower", lower, nv, -np.inf, nm)
    hi = _bounds("upper", upper, nv, np.inf, nm)
    Rm = None if R is None else as_matrix("R", R, (Bm_.shape[1], Bm_.shape[1]))
    X0m = None if X0 is None else as_matrix("X0", X0, (2 * nq, 2 * nq))
    raw = _core.redesign_terms(
        Mm,
        Dm,
        Km,
        Bm_,
        Hm,
        Gm,
        A,
        kv,
        rows,
        cols,
        vals,
        nv,
        ident,
        sv,
        lo,
        hi,
        r=Rm,
        x0=X0m,
        names=nm,
        method=method,
        **options,
    )
    inputs = _Inputs(Mm, Dm, Km, Bm_, Hm, Gm, A, kv, Tdense, sv, lo, hi, nm)
    res = RedesignResult(raw, inputs, _structure)
    if res.degenerate and not allow_degenerate:
        err = DegenerateSolutionError(
            f"redesign: the optimum is degenerate — {res.degenerate_reason} "
            f"(U = {res.U:.3e}; pass allow_degenerate=True to get the result anyway)"
        )
        err.result = res  # type: ignore[attr-defined]
        raise err
    return res


def _large_path_applies(
    structure: LumpedStructure, method: str, lo: np.ndarray, upper: object, options: dict
) -> bool:
    """Whether ``solver="auto"`` takes the O(n²)-memory exact path of :mod:`pamix.scaling`.

    It does for method "exact" with default options, at least
    ``pamix.scaling.DISPATCH_TERMS`` elements, array or scalar bounds, and current values
    that satisfy them (that path's active-set QP starts at the current design).
    """
    from .scaling import DISPATCH_TERMS

    v = structure.values
    if method != "exact" or options or v.size < DISPATCH_TERMS or isinstance(upper, dict):
        return False
    if np.any(v < lo):
        return False
    if upper is not None:
        up = np.broadcast_to(np.asarray(upper, dtype=float), v.shape)
        if np.any(v > up):
            return False
    return True


def redesign(
    structure: LumpedStructure,
    B: object,
    H: object,
    G: object,
    lower: object = None,
    upper: object = None,
    R: object = None,
    X0: object = None,
    method: str = "exact",
    *,
    allow_degenerate: bool = False,
    solver: str = "auto",
    **options: Any,
) -> RedesignResult:
    r"""Redesign a lumped structure for minimum active control power (paper Secs. II–IV).

    minimise :math:`U = \operatorname{trace}(G_a H X H^T G_a^T R)` over the element changes
    :math:`g = (\Delta k, \Delta d, \Delta m)` subject to the closed loop staying the same
    (Lemma 1, Eq. 23) and ``lower <= values + g <= upper`` (Eq. 25). A thin wrapper of
    :func:`redesign_terms` with terms = columns of Bk, Bd, Bm and T = I.

    Parameters
    ----------
    structure : LumpedStructure
    B, H, G : array_like
        Actuators (n_q × n_u), sensors (n_z × 2n_q), the ideal controller (n_u × n_z).
    lower : scalar, (n,) array_like or dict, optional
        Lower bounds on the element values after redesign, ordered (k, d, m); a dict such
        as ``{"m3": 5}`` sets single elements. Default 0: no element may become negative.
    upper : optional
        Upper bounds likewise (default none).
    R, X0 : optional
        Power weight (default I) and initial-condition correlation (default
        [0; M⁻¹][0; M⁻¹]ᵀ, the convention that reproduces the paper).
    method : {"exact", "algorithm1", "algorithm2"}
    allow_degenerate : bool
        Return instead of raising when the optimum deletes the structure (M' singular).
    solver : {"auto", "dense", "large"}
        How "exact" is computed. "dense": Hadamard assembly of the full P and EᵀE and a
        dense null space (returns a :class:`RedesignResult`). "large": the O(n²)-memory path
        of :func:`pamix.redesign_large` (structured sparse null space, matrix-free reduced
        QP; returns a :class:`pamix.scaling.ScaleResult` with the same fields, ``check()``
        and per-phase ``timings``). "auto" (default) takes "large" for method "exact" with
        default options, at least ``pamix.scaling.DISPATCH_TERMS`` (1,000) elements and
        current values inside the bounds; both give the same optimum (tests: ≤ 1e-9 in U).
    **options
        Solver options, see :func:`redesign_terms`.

    Examples
    --------
    >>> import pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> res = pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower)
    >>> print(f"{res.U0:.4f} {res.U:.4e} {100 * res.reduction:.1f}%")
    0.2792 8.0291e-04 99.7%
    >>> bool(res.check())
    True
    """
    if not isinstance(structure, LumpedStructure):
        raise InputError(
            f"structure: expected a pamix.LumpedStructure, got {type(structure).__name__}"
        )
    names = structure.names
    n = len(names)
    lo = _bounds("lower", lower, n, 0.0, names) if not isinstance(lower, dict) else None
    if isinstance(lower, dict):
        lo = np.zeros(n)
        for key, val in lower.items():
            if key not in names:
                raise InputError(f"lower: unknown element {key!r} (known: {', '.join(names)})")
            lo[names.index(key)] = float(val)
    if solver not in ("auto", "dense", "large"):
        raise InputError(f"solver: must be 'auto', 'dense' or 'large', got {solver!r}")
    if solver == "large" or (
        solver == "auto" and _large_path_applies(structure, method, lo, upper, options)
    ):
        if method != "exact" or options:
            raise InputError(
                "solver: 'large' solves method='exact' with default options only "
                f"(got method={method!r}, options {sorted(options)})"
            )
        from .scaling import redesign_large

        return redesign_large(  # type: ignore[return-value]
            structure,
            B=B,
            H=H,
            G=G,
            lower=lo,
            upper=upper,
            R=R,
            X0=X0,
            allow_degenerate=allow_degenerate,
        )
    return redesign_terms(
        structure.M,
        structure.D,
        structure.K,
        B,
        H,
        G,
        terms=structure.terms,
        kinds=structure.kinds,
        s=structure.values,
        lower=lo,
        upper=upper,
        R=R,
        X0=X0,
        method=method,
        names=names,
        allow_degenerate=allow_degenerate,
        _structure=structure,
        **options,
    )
