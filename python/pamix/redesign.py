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

import hashlib
import warnings
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from . import _core
from ._validate import as_matrix, as_vector
from .errors import (
    AccuracyWarning,
    DegenerateSolutionError,
    InputError,
    NoFeasibleChangeWarning,
    NumericalError,
)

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
    "subspace",
    "products",
    "check_tol",
    "accept_failed",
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
        floor = 1e-13 * max(np.abs(M).max(), 1e-300)
        diag = np.diag(M)
        if np.count_nonzero(M) == np.count_nonzero(diag):
            # point masses on their own coordinates: M is diagonal, its diagonal is its spectrum
            ok = bool(diag.min() > floor)
        else:
            try:
                ok = bool(np.linalg.eigvalsh(M).min() > floor)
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

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from .html import model_html

        return model_html(self)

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
    variables : list of str
        Names of the design variables (the order of ``delta``); ``names`` is the same list.
    movable : list of str
        The design variables that can change at all without changing the closed loop.
    feasible_dim : int
        Dimension of the feasible subspace (changes that keep the closed loop, Lemma 1);
        ``null_dim`` is the same number.
    rank_gap : (float, float)
        Largest eigenvalue of the scaled constraint Gram ÊᵀÊ taken as zero and smallest kept
        (dimensionless; the threshold is ``rank_tol``). Their ratio says how clear the
        decision was: :class:`pamix.AccuracyWarning` when √ratio < 1e3.
    timings : dict
        Seconds per phase of the pipeline (ideal_loop, rows, subspace, reduce, qp, check).
    checks : dict
        The self-check the core ran before calling the answer a success: closed-loop
        residual (nondimensional, worst of the position and velocity blocks), power
        mismatch, bound violation, ``passed`` and ``failures``.
    subspace, products : str
        The strategies used ("dense"/"structured", "explicit"/"matrix_free").
    scales : dict
        The nondimensional frame: coordinate scales ``coord`` (√M_ii), ``omega`` (rad per
        unit time) and variable scales ``var`` (README, "Units").
    closed_loop_residual : float
        The self-check's closed-loop residual (computed in Rust; :meth:`check` recomputes
        it independently in numpy).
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
        self.feasible_dim: int = int(raw["null_dim"])
        self.kkt: dict[str, Any] = dict(raw["kkt"])
        self.checks: dict[str, Any] = dict(raw["checks"])
        self.closed_loop_residual: float = float(raw["closed_loop_residual"])
        self.mass_min_eig: float = float(raw["mass_min_eig"])
        self.degenerate: bool = bool(raw["degenerate"])
        self.degenerate_reason: str = str(raw["degenerate_reason"])
        self.X: np.ndarray = np.asarray(raw["X"])
        self.P: np.ndarray | None = None if raw["P"] is None else np.asarray(raw["P"])
        self.q: np.ndarray | None = None if raw["q"] is None else np.asarray(raw["q"])
        self.EtE: np.ndarray | None = None if raw["EtE"] is None else np.asarray(raw["EtE"])
        self.basis: np.ndarray = np.asarray(raw["basis"])
        self.rank_gap: tuple[float, float] = (
            float(raw["largest_null"]),
            float(raw["smallest_kept"]),
        )
        self.rank_tol: float = float(raw["rank_tol"])
        self.subspace: str = str(raw["subspace"])
        self.products: str = str(raw["products"])
        self.scales: dict[str, Any] = dict(raw["scales"])
        self.timings: dict[str, float] = {k: float(v) for k, v in dict(raw["timings"]).items()}
        #: fingerprint of the ideal closed loop (M, D, K, B, G, H, X0) for ``reuse=``
        self.loop_key: str = str(raw.get("loop_key", ""))
        #: "linear" (first-order section law) or "exact"; QP solves of the exact law
        self.law: str = "linear"
        self.law_iterations: int = max(1, int(raw.get("law_iterations", 0)))
        self.names: list[str] = list(inputs.names)
        self.variables: list[str] = self.names
        self.movable: list[str] = [n for n, m in zip(self.names, raw["movable"]) if m]
        self.s: np.ndarray = inputs.s
        self.lower: np.ndarray = inputs.lower
        self.upper: np.ndarray = inputs.upper
        self._original = structure
        self.structure: LumpedStructure | None = None
        if (
            isinstance(structure, LumpedStructure)
            and not self.degenerate
            and np.all(structure.values + self.delta >= -1e-12 * np.abs(structure.values).max())
        ):
            # (a non-converged iterate of Algorithm 1 or 2 may leave the bounds: no structure)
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
    def null_dim(self) -> int:
        """Dimension of the feasible subspace (same as :attr:`feasible_dim`)."""
        return self.feasible_dim

    @property
    def status(self) -> str:
        if self.degenerate:
            return "degenerate"
        if self.converged:
            return "optimal"  # the core only says so when the self-check passed
        if self.message.startswith("FAILED self-check"):
            return "failed check"
        return "not converged"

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

    def check(self, tol: float = 1e-8, raise_on_failure: bool = True) -> CheckReport:
        r"""Verify the answer independently (numpy), and raise if it is wrong.

        1. the redesigned closed loop with Ga equals the ideal one, compared in the
           nondimensional frame of the README ("Units": coordinates scaled by √M_ii, time
           by the loop's frequency ω_c) block by block: for the position and the velocity
           columns of the acceleration rows of A'cl = [0 I; −M'⁻¹K' −M'⁻¹D'] + [0; M'⁻¹B] Ga H,
           ‖ΔA_blk‖_F / ‖A_blk‖_F ≤ ``tol`` — so a change of the loop's damping cannot hide
           behind its much larger stiffness block in SI units;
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
        S = np.sqrt(np.diag(inp.M))
        Mt = (0.5 * (M2 + M2.T)) / np.outer(S, S)
        ev = np.linalg.eigvalsh(Mt)
        pd = bool(ev.min() > 1e-10)
        rep.items.append(
            (
                "M' positive definite",
                pd,
                f"smallest eigenvalue of S⁻¹M'S⁻¹ = {ev.min():.4e} (S = √diag M)",
            )
        )
        if pd:
            nq = inp.M.shape[0]
            A0 = _closed_loop(inp.M, inp.D, inp.K, inp.B, inp.G, inp.H)[nq:]
            A1 = _closed_loop(M2, D2, K2, inp.B, self.Ga, inp.H)[nq:]
            w = float(self.scales["omega"])
            # acceleration rows in the frame q̃ = S q, t̃ = ω t: S A S⁻¹/ω², S A S⁻¹/ω
            cs = np.concatenate([1.0 / (S * w * w), 1.0 / (S * w)])
            blocks = []
            for sl in (slice(0, nq), slice(nq, 2 * nq)):
                d0 = (S[:, None] * A0[:, sl]) * cs[sl]
                d1 = (S[:, None] * A1[:, sl]) * cs[sl]
                n0 = np.linalg.norm(d0)
                blocks.append(float(np.linalg.norm(d1 - d0) / n0) if n0 > 0 else 0.0)
            res = max(blocks)
            rep.items.append(
                (
                    "closed loop unchanged",
                    res <= tol,
                    f"position block {blocks[0]:.2e}, velocity block {blocks[1]:.2e} "
                    f"(relative, nondimensional; tolerance {tol:.0e})",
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
        """A few lines: method, status, powers, the feasible subspace, checks, the changes."""
        k = self.kkt
        c = self.checks
        lo, hi = self.rank_gap
        lines = [
            f"redesign ({self.method}): {self.status}, {self.iterations} iterations — {self.message}",
            f"  U0 = {self.U0:.6g}   U = {self.U:.6g}   reduction = {100 * self.reduction:.2f} %",
            f"  feasible subspace: dimension {self.feasible_dim} ({self.subspace}); "
            f"rank decision: largest zero {lo:.1e}, smallest kept {hi:.1e} "
            f"(tolerance {self.rank_tol:.0e}); movable: {_names(self.movable)}",
            f"  self-check: closed loop {c['closed_loop_residual']:.1e}, power "
            f"{c['power_mismatch']:.1e}, bounds {c['bound_violation']:.1e} -> "
            f"{'passed' if c['passed'] else 'FAILED: ' + '; '.join(c['failures'])}",
            f"  KKT: stationarity {k['stationarity']:.1e}, bounds {k['bound_violation']:.1e}, "
            f"equality {k['equality']:.1e}, complementarity {k['complementarity']:.1e}, "
            f"min multiplier {k['min_multiplier']:.2e}",
            "  time: " + ", ".join(f"{p} {t:.3f} s" for p, t in self.timings.items()),
        ]
        if isinstance(self._original, LumpedStructure):
            lines += [
                f"  dk = {np.array2string(self.dk, precision=4, suppress_small=True)}",
                f"  dd = {np.array2string(self.dd, precision=4, suppress_small=True)}",
                f"  dm = {np.array2string(self.dm, precision=4, suppress_small=True)}",
            ]
        else:
            moved = [f"{n} {d:+.4g}" for n, d in zip(self.names, self.delta) if n in self.movable]
            lines.append("  changes: " + (", ".join(moved[:12]) or "none"))
        if self.degenerate:
            lines.append("  DEGENERATE: " + self.degenerate_reason)
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from .html import result_html

        return result_html(self)

    def __repr__(self) -> str:
        return (
            f"<RedesignResult {self.method} {self.status}: U0={self.U0:.4g} U={self.U:.4g} "
            f"reduction={100 * self.reduction:.1f}% iterations={self.iterations} "
            f"n_vars={self.delta.size} feasible_dim={self.feasible_dim} "
            f"closed_loop_residual={self.closed_loop_residual:.1e}>"
        )

    # --- ecosystem (issue 13) ---
    def save(self, path: Any, model: Any = None) -> None:
        """Write the result to JSON (:func:`pamix.save_result`; read back with :func:`pamix.load_result`)."""
        from .results_io import save_result

        save_result(self, path, model)

    def to_dict(self) -> dict[str, Any]:
        """The main numbers as JSON-ready values (:func:`pamix.results_io.summary_dict`)."""
        from .results_io import summary_dict

        return summary_dict(self)

    def statespace(self, which: str = "redesigned", inputs: str = "impulse") -> Any:
        """The redesigned (or ``"ideal"``) closed loop as a ``control.StateSpace`` (:func:`pamix.interop.statespace`)."""
        from .interop import statespace

        return statespace(self, which, inputs)

    def plot_changes(self, ax: Any = None, **kw: Any) -> Any:
        """Bars of the changes against the bounds (:func:`pamix.plots.plot_changes`)."""
        from .plots import plot_changes

        return plot_changes(self, ax=ax, **kw)

    def plot_response(self, **kw: Any) -> Any:
        """Ideal vs redesigned impulse responses and effort (:func:`pamix.plots.plot_response`)."""
        from .plots import plot_response

        return plot_response(self, **kw)

    def plot_structure(self, model: Any = None, ax: Any = None) -> Any:
        """The structure coloured by the changes (:func:`pamix.plots.plot_structure`)."""
        from .plots import plot_structure

        return plot_structure(self, model=model, ax=ax)

    def plot(self, path: Any = None, **kw: Any) -> Any:
        """All three pictures in one figure, saved to ``path`` (:func:`pamix.plots.plot_overview`)."""
        from .plots import plot_overview

        return plot_overview(self, path, **kw)

    # --- sweeps and robustness (issue 14) ---
    def robustness(
        self, seed: int = 0, samples: int = 1000, errors: Any = (0.01, 0.05, 0.10), **options: Any
    ) -> Any:
        """Gain margin, Monte-Carlo element/gain errors, H2/H∞, before vs after the redesign:
        see :func:`pamix.robustness.robustness` (returns a ``RobustnessReport``)."""
        from .robustness import robustness

        return robustness(self, seed=seed, samples=samples, errors=errors, **options)


def _names(v: list[str], n: int = 10) -> str:
    if not v:
        return "none"
    return ", ".join(v[:n]) + (f", ... ({len(v)} in all)" if len(v) > n else "")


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
        dense = T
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


def _loop_key(*arrays: np.ndarray | None) -> str:
    """Fingerprint of the arrays that define the ideal closed loop (shapes and bits)."""
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        if a is None:
            h.update(b"default")
            continue
        c = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(c.shape).encode())
        h.update(c.tobytes())
    return h.hexdigest()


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
    _labels: list[str] | None = None,
    _law: dict[str, np.ndarray] | None = None,
    reuse: RedesignResult | None = None,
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
    reuse : RedesignResult, optional
        An earlier result of the same ideal closed loop (the same M, D, K, B, G, H and X0,
        compared bit for bit; R, the bounds, the variables and the method may differ): its
        X is reused instead of solving the Lyapunov equation again, after checking that it
        solves this loop's equation (relative residual ≤ 1e-10). At 2,000 states this
        skips ~4/5 of the time. :class:`InputError` if the loop differs.
    **options
        ``rank_tol`` (feasible-subspace rank tolerance on the eigenvalues of the
        nondimensional, variable-scaled constraint Gram ÊᵀÊ, default 1e-10: README
        "Units"), ``max_iter``, ``alpha`` and ``eps`` (Algorithm 1),
        ``rho0``, ``rho_max`` (Algorithm 2), ``printed`` (the algorithms' rules exactly as
        printed), ``check_stability``; ``subspace`` ("auto", "dense", "structured") and
        ``products`` ("auto", "explicit", "matrix_free") choose the strategies of the
        feasible-subspace and reduced-QP phases (auto: dense and explicit below
        ``redesign_defaults()["dispatch_terms"]`` terms or for Algorithms 1 and 2, else
        structured when B selects coordinates, and matrix-free); ``check_tol`` (default
        1e-8) is the self-check's closed-loop tolerance; ``accept_failed=True`` returns an
        answer that fails the self-check marked ``converged=False`` instead of raising
        :class:`NumericalError`. Defaults: :func:`redesign_defaults`.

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
    key = _loop_key(Mm, Dm, Km, Bm_, Hm, Gm, X0m)
    x_ideal = None
    if reuse is not None:
        if not isinstance(reuse, RedesignResult):
            raise InputError(f"reuse: expected a pamix.RedesignResult, got {type(reuse).__name__}")
        if reuse.loop_key != key:
            raise InputError(
                "reuse: the earlier result is of a different ideal closed loop "
                "(M, D, K, B, G, H or X0 differ); only R, the bounds, the variables and "
                "the method may change"
            )
        x_ideal = reuse.X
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
        **(_law or {}),
        x_ideal=x_ideal,
        **options,
    )
    raw["loop_key"] = key
    inputs = _Inputs(Mm, Dm, Km, Bm_, Hm, Gm, A, kv, Tdense, sv, lo, hi, nm)
    res = RedesignResult(raw, inputs, _structure)
    _warn_quality(res, _labels)
    if res.degenerate and res.converged and not allow_degenerate:
        err = DegenerateSolutionError(
            f"redesign: the optimum is degenerate — {res.degenerate_reason} "
            f"(U = {res.U:.3e}; pass allow_degenerate=True to get the result anyway)"
        )
        err.result = res  # type: ignore[attr-defined]
        raise err
    return res


def _explain_no_change(inp: _Inputs, labels: list[str] | None) -> str:
    """Why no design variable can change (for :class:`NoFeasibleChangeWarning`)."""
    nq = inp.terms.shape[0]
    lab = labels or [f"coordinate q{i + 1}" for i in range(nq)]
    reached = np.abs(inp.B).sum(axis=1) > 0
    if inp.T is None:
        T = np.eye(inp.terms.shape[1])
    else:
        T = inp.T.toarray() if hasattr(inp.T, "toarray") else np.asarray(inp.T)
    kind_name = {STIFFNESS: "stiffness", DAMPING: "damping", MASS: "mass"}
    why = []
    for j, name in enumerate(inp.names[:6]):
        terms = np.flatnonzero(T[:, j])
        bad: dict[int, set[str]] = {}
        for t in terms:
            for i in np.flatnonzero(inp.terms[:, t]):
                if not reached[i]:
                    bad.setdefault(int(i), set()).add(kind_name[int(inp.kinds[t])])
        if bad:
            i0 = sorted(bad)[0]
            more = f" (and {len(bad) - 1} more coordinates)" if len(bad) > 1 else ""
            why.append(
                f"{name} changes {'/'.join(sorted(bad[i0]))} at {lab[i0]}{more}, which no "
                "actuator reaches"
            )
        else:
            why.append(
                f"{name} acts only on actuated coordinates, but its force depends on states "
                "the sensors H do not measure"
            )
    if len(inp.names) > 6:
        why.append(f"... ({len(inp.names)} variables in all)")
    return (
        "redesign: no design variable can change without changing the closed loop (Lemma 1: "
        "a passive change must produce forces only where actuators act, from measured "
        "states); the result is the original structure. " + "; ".join(why)
    )


def _warn_quality(res: RedesignResult, labels: list[str] | None) -> None:
    lo, hi = res.rank_gap
    if res.feasible_dim > 0 and np.isfinite(hi):
        gap = float(np.sqrt(hi / max(lo, np.finfo(float).eps ** 2)))
        if gap < 1e3:
            warnings.warn(
                f"redesign: the feasible-subspace decision is unclear: the largest eigenvalue "
                f"taken as zero ({lo:.2e}) and the smallest kept ({hi:.2e}) of the scaled "
                f"constraint Gram are only {gap:.1e} apart in singular values (rank_tol "
                f"{res.rank_tol:.0e}); check the result or change rank_tol",
                AccuracyWarning,
                stacklevel=3,
            )
    if res.feasible_dim == 0 or not res.movable:
        warnings.warn(_explain_no_change(res._in, labels), NoFeasibleChangeWarning, stacklevel=3)


def _dof_labels(model: Any) -> list[str]:
    return [f"{d} at node {model.node_label(n)}" for n, d in model.dof_labels]


def _fe_variables(
    model: Any, variables: str | None, members: Any
) -> tuple[str, np.ndarray, list[str]]:
    """(variable, member indices, names) of the FE design variables."""
    from .fem import Frame2D

    var = (
        variables if variables is not None else ("depth" if isinstance(model, Frame2D) else "area")
    )
    if var not in ("area", "depth"):
        raise InputError(f"variables: expected 'area' or 'depth', got {var!r}")
    if var == "depth" and not isinstance(model, Frame2D):
        raise InputError("variables: 'depth' needs a Frame2D (a truss member has no I)")
    sym = {"area": "A", "depth": "b"}[var]
    nm = model.members.shape[0]
    all_names = [f"{sym}{m + 1}" for m in range(nm)]
    if members is None:
        idx = np.arange(nm)
    else:
        idx_list = []
        for mem in np.atleast_1d(np.asarray(members, dtype=object)):
            if isinstance(mem, str):
                if mem not in all_names:
                    raise InputError(
                        f"members: unknown member {mem!r} (names are {all_names[0]}..{all_names[-1]})"
                    )
                idx_list.append(all_names.index(mem))
            else:
                try:
                    k = int(mem)
                except (TypeError, ValueError):
                    raise InputError(f"members: {mem!r} is not a member index or name") from None
                if not 0 <= k < nm or k != mem:
                    raise InputError(f"members: index {mem!r} out of range 0..{nm - 1}")
                idx_list.append(k)
        idx = np.unique(np.asarray(idx_list, dtype=np.int64))
        if idx.size == 0:
            raise InputError("members: no member given")
    return var, idx, [all_names[m] for m in idx]


def redesign(
    model: Any,
    B: object = None,
    H: object = None,
    G: object = None,
    lower: object = None,
    upper: object = None,
    R: object = None,
    X0: object = None,
    method: str = "exact",
    D: object = None,
    variables: str | None = None,
    members: Any = None,
    law: str = "linear",
    *,
    allow_degenerate: bool = False,
    **options: Any,
) -> RedesignResult:
    r"""Redesign a structure for minimum active control power (paper Secs. II–IV).

    minimise :math:`U = \operatorname{trace}(G_a H X H^T G_a^T R)` over the changes g of the
    design variables subject to the closed loop staying the same (Lemma 1, Eq. 23) and
    ``lower <= s + g <= upper`` (Eq. 25). One entry for every model; all run the same
    pipeline (:func:`redesign_terms`, README "Architecture").

    Parameters
    ----------
    model : LumpedStructure, pamix.fem.Truss or pamix.fem.Frame2D
        Lumped: the design variables are every spring, damper and mass (k, d, m order).
        FE: one variable per member (``variables``), its stiffness and mass terms moved
        together through the linking matrix (DESIGN.md §4); the damping ``D`` stays fixed.
    B, H, G : array_like
        Actuators (n_q × n_u), sensors (n_z × 2n_q), the ideal controller (n_u × n_z).
    lower, upper : scalar, array over the variables, or dict name -> value, optional
        Bounds on the values after redesign. Default lower 0 (nothing may become negative),
        no upper bound. Names: k1.., d1.., m1.. (lumped), A1.. (areas) or b1.. (depths),
        members numbered from 1 as in :meth:`pamix.fem.Truss.plot`.
    R, X0 : optional
        Power weight (default I) and initial-condition correlation (default
        [0; M⁻¹][0; M⁻¹]ᵀ, the convention that reproduces the paper).
    method : {"exact", "algorithm1", "algorithm2"}
    D : (n_q, n_q) array_like, optional
        FE models: the damping matrix, kept fixed (default 0). Not for lumped structures.
    variables : {"area", "depth"}, optional
        FE models: the design variable (trusses "area"; frames "depth" (default) of a
        rectangular section of fixed width, or "area").
    members : sequence of int or str, optional
        FE models: the members that may change (0-based indices or names such as "A3");
        default all.
    law : {"linear", "exact"}
        FE models: "linear" is the paper's first-order section law; "exact" re-linearises
        until the exact law (A = w b, I = w b³/12 for depths) keeps the closed loop.
    allow_degenerate : bool
        Return instead of raising when the optimum deletes the structure (M' singular).
    **options
        Solver options, see :func:`redesign_terms` (e.g. ``subspace``, ``products``,
        ``rank_tol``, ``check_tol``, ``accept_failed``), and ``reuse=earlier_result``: a
        second redesign of the same ideal closed loop (other bounds, R, variables or
        method) reuses its Lyapunov solution instead of solving again (checked).

    Returns
    -------
    RedesignResult
        Warns :class:`pamix.NoFeasibleChangeWarning` (saying why) when nothing can change
        and :class:`pamix.AccuracyWarning` when the feasible-subspace decision was unclear.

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
    from .fem import _Model
    from .interop import MatrixModel, redesign_matrix

    if not isinstance(model, (LumpedStructure, _Model, MatrixModel)):
        raise InputError(
            "model: expected a pamix.LumpedStructure, pamix.fem.Truss, pamix.fem.Frame2D or "
            f"pamix.MatrixModel, got {type(model).__name__} (model files: pamix.modelfile.load)"
        )
    for name, v in (("B", B), ("H", H), ("G", G)):
        if v is None:
            raise InputError(f"{name}: required (actuators B, sensors H, the ideal gain G)")
    if law not in ("linear", "exact"):
        raise InputError(f"law: expected 'linear' or 'exact', got {law!r}")
    if isinstance(model, LumpedStructure):
        for name, v in (("D", D), ("variables", variables), ("members", members)):
            if v is not None:
                raise InputError(
                    f"{name}: only for finite-element models (a LumpedStructure's design "
                    "variables are its springs, dampers and masses)"
                )
        if law != "linear":
            raise InputError("law: 'exact' is for finite-element section laws")
        names = model.names
        lo = _bounds("lower", lower, len(names), 0.0, names)
        res = redesign_terms(
            model.M,
            model.D,
            model.K,
            B,
            H,
            G,
            terms=model.terms,
            kinds=model.kinds,
            s=model.values,
            lower=lo,
            upper=upper,
            R=R,
            X0=X0,
            method=method,
            names=names,
            allow_degenerate=allow_degenerate,
            _structure=model,
            **options,
        )
        return res
    if isinstance(model, MatrixModel):
        return redesign_matrix(
            model,
            B,
            H,
            G,
            lower,
            upper,
            R,
            X0,
            method,
            D,
            variables,
            members,
            law,
            allow_degenerate=allow_degenerate,
            **options,
        )
    var, idx, names = _fe_variables(model, variables, members)
    nq = model.n_dofs
    Dm = np.zeros((nq, nq)) if D is None else as_matrix("D", D, (nq, nq))
    tr = model.terms()
    kinds = np.where(tr.kind == "mass", MASS, STIFFNESS).astype(np.int64)
    x0 = model.design_values(var)
    s = x0[idx]
    lo = _bounds("lower", lower, idx.size, 0.0, names)
    hi = _bounds("upper", upper, idx.size, np.inf, names)
    labels = _dof_labels(model)

    def solve(
        T: np.ndarray,
        s_: np.ndarray,
        lo_: np.ndarray,
        hi_: np.ndarray,
        names_: list[str],
        law_arrays: dict[str, np.ndarray] | None = None,
    ) -> RedesignResult:
        return redesign_terms(
            model.M,
            Dm,
            model.K,
            B,
            H,
            G,
            terms=tr.vectors,
            kinds=kinds,
            s=s_,
            T=T,
            lower=lo_,
            upper=hi_,
            R=R,
            X0=X0,
            method=method,
            names=names_,
            allow_degenerate=allow_degenerate,
            _structure=model,
            _labels=labels,
            _law=law_arrays,
            **options,
        )

    if law == "linear":
        res = solve(model.linking(variable=var)[:, idx], s, lo, hi, names)
        res.law = "linear"
        return res
    # the exact section law w_t(x) = w0_t (x_m/x0_m)^p_t, re-linearised in the core
    # (rust/src/redesign/law.rs): one call; the loop and its stopping test live there
    x0_all, power = model._law(var)
    arrays = {
        "law_member": np.asarray(tr.member, dtype=np.int64),
        "law_power": np.asarray(power, dtype=np.float64),
        "law_w0": np.asarray(tr.weights, dtype=np.float64),
        "law_x0": np.asarray(x0_all, dtype=np.float64),
        "law_vars": np.asarray(idx, dtype=np.int64),
    }
    res = solve(model.linking(variable=var)[:, idx], s, lo, hi, names, arrays)
    res.law = "exact"
    return res
