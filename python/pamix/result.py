r"""The result of a redesign: :class:`RedesignResult` (numbers, the independent
:meth:`~RedesignResult.check`, pictures, files, python-control), :class:`CheckReport` and
:class:`Plant`, and the records of results in files (:func:`save_result`,
:func:`load_result`)."""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from . import _core
from .analysis.controller import Controller, augmented_loop
from .errors import DegenerateSolutionError, InputError, NumericalError
from .io import results as files
from .models.base import DAMPING, MASS, STIFFNESS, TermColumns, closed_loop, sum_terms
from .models.fem import LinkingTriplets

__all__ = [
    "Status",
    "RedesignResult",
    "CheckReport",
    "Plant",
    "Inputs",
    "summary_dict",
    "result_to_dict",
    "result_from_dict",
    "save_result",
    "load_result",
]


class Status(str, enum.Enum):
    """How a redesign ended (the core's status; a ``str`` too: ``res.status == "optimal"``).

    ``OPTIMAL``: the method met its optimality test and the answer passed the core's
    self-check. ``NOT_CONVERGED``: the method stopped before its stopping rule (iteration
    limit, an undefined update of the printed rules, no stable active set). ``FAILED_CHECK``:
    converged, but the self-check failed (returned only with ``accept_failed=True``).
    ``DEGENERATE``: the answer makes M' singular (the structure is deleted).
    """

    OPTIMAL = "optimal"
    NOT_CONVERGED = "not converged"
    FAILED_CHECK = "failed check"
    DEGENERATE = "degenerate"

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)

    @classmethod
    def of(cls, value: Any) -> Status:
        """The status of the core's ``Status`` or of its name."""
        return cls(getattr(value, "value", value))


def _record(out: Any) -> dict[str, Any]:
    """The core's output (``pamix._core.RedesignOutput``) as the plain record a result file
    keeps: one entry per getter, the status by its name."""
    rec = {name: getattr(out, name) for name in type(out).FIELDS}
    rec["status"] = Status.of(rec["status"]).value
    return rec


def _legacy_status(raw: Mapping[str, Any]) -> Status:
    """The status of a record written before results carried one (failed checks, which
    those files did not mark, read as not converged)."""
    if raw.get("degenerate"):
        return Status.DEGENERATE
    return Status.OPTIMAL if raw.get("converged") else Status.NOT_CONVERGED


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
class Inputs:
    """The checked problem data of a redesign, as the core solved it."""

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    B: np.ndarray
    H: np.ndarray | None
    G: np.ndarray
    terms: np.ndarray | TermColumns
    kinds: np.ndarray
    #: the linking matrix: an array, a sparse matrix (``tocoo()``, ``toarray()``) or None
    T: Any
    s: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: list[str]
    #: the ideal dynamic controller (Ac, Bc, Cc, Dc = G), None for a static gain
    controller: Controller | None = None
    #: the power weight R (None: the identity)
    R: np.ndarray | None = None
    #: the design constraints lower <= A @ delta <= upper ({"A", "lower", "upper",
    #: "names"}; None: none)
    constraints: dict[str, Any] | None = None

    def sensors(self) -> np.ndarray:
        """H; the identity when the sensors measure the full state (``H`` None)."""
        return np.eye(2 * self.M.shape[0]) if self.H is None else self.H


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
        ``lambda_lower``/``lambda_upper``; with design constraints also
        ``lambda_constraint_lower``/``lambda_constraint_upper`` (one per row, ½U per unit of
        the row's value) and ``constraint_violation`` (docs/constraints.md).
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
        M' is not positive definite (the structure is deleted: the uniform-scaling
        direction g = −s takes M, D and K to zero together).
    """

    def __init__(
        self, raw: Any, inputs: Inputs, structure: Any = None, loop_key: str | None = None
    ) -> None:
        # the core's RedesignOutput (getters), or the record of a result file
        raw = dict(raw) if isinstance(raw, Mapping) else _record(raw)
        if loop_key is not None:
            raw["loop_key"] = loop_key
        self._raw = raw
        self._in = inputs
        self.method: str = raw["method"]
        #: how the redesign ended (:class:`pamix.Status`)
        self.status: Status = Status.of(raw["status"]) if "status" in raw else _legacy_status(raw)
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
        #: the redesigned structure, when the model builds one (lumped structures); None for
        #: a degenerate answer or an iterate outside the physical range
        self.structure: Any = None
        redesigned = getattr(structure, "redesigned", None)
        if callable(redesigned) and not self.degenerate:
            self.structure = redesigned(self.delta)

    @property
    def inputs(self) -> Inputs:
        """The checked problem data the core solved (M, D, K, B, H, G, terms, kinds, T, s,
        bounds, names)."""
        return self._in

    @property
    def reduction(self) -> float:
        """Relative power reduction 1 − U/U0."""
        return 1.0 - self.U / self.U0 if self.U0 != 0 else 0.0

    @property
    def values(self) -> np.ndarray:
        """Design-variable values after redesign, s + delta."""
        return self.s + self.delta

    @property
    def controller(self) -> Controller:
        """The new controller of the measurements y = H x: the same Ac, Bc as the ideal
        one with the new Cc' (:attr:`Cc`) and Dc' = :attr:`Ga`; a static redesign gives the
        controller without states, D = Ga (docs/controllers.md)."""
        c = self._in.controller
        if c is None or c.n_states == 0:
            nu, nz = self.Ga.shape
            return Controller(np.zeros((0, 0)), np.zeros((0, nz)), np.zeros((nu, 0)), self.Ga)
        return Controller(c.A, c.B, self.Cc, self.Ga)

    @property
    def ideal_controller(self) -> Controller:
        """The controller of the ideal loop (Ac, Bc, Cc, Dc; the static G without states)."""
        c = self._in.controller
        if c is not None:
            return c
        nu, nz = self._in.G.shape
        return Controller(np.zeros((0, 0)), np.zeros((0, nz)), np.zeros((nu, 0)), self._in.G)

    @property
    def Cc(self) -> np.ndarray:
        """The new controller's output matrix Cc' (n_u × n_c; n_u × 0 for a static gain)."""
        cc = self._raw.get("Cc")
        if cc is None:
            return np.zeros((self.Ga.shape[0], 0))
        return np.asarray(cc)

    @property
    def lyapunov(self) -> str:
        """How the ideal loop's Gramian X was found: "general", "observer form" (a dynamic
        controller in observer form, e.g. LQG: from two Schur forms of order n_x) or
        "reused" (``reuse=``, checked against the equation)."""
        return str(self._raw.get("lyapunov", "general"))

    @property
    def lyap_condition(self) -> float | None:
        """The ideal loop's Lyapunov condition estimate 2ρ / min |λi + λj| in the balanced
        frame (as :func:`pamix.lyap`'s ``full_output``); None when X was not found by the
        general solve (observer form, ``reuse=``, or an older result file)."""
        c = self._raw.get("lyap_condition")
        return None if c is None else float(c)

    @property
    def lyap_digits(self) -> float | None:
        """The significant digits :attr:`lyap_condition` leaves in X, −log₁₀(ε · condition)
        (redesign warns :class:`pamix.AccuracyWarning` below 6); None as for
        :attr:`lyap_condition`."""
        d = self._raw.get("lyap_digits")
        return None if d is None else float(d)

    def effort(self) -> dict[str, float]:
        """The active power split by where u comes from, ideal and redesigned:
        ``U0``/``U`` (total), ``*_measurements`` = trace(R Dc Y_yy Dcᵀ) (the direct feedback
        of y) and ``*_states`` = trace(R Cc X_cc Ccᵀ) (the controller states' effort); the
        rest is their cross term. For a static gain the states' parts are 0."""
        inp = self._in
        nx = 2 * inp.M.shape[0]
        X = self.X
        H = inp.sensors()
        R = self._R()
        Yyy = H @ X[:nx, :nx] @ H.T
        Xcc = X[nx:, nx:]
        out: dict[str, float] = {}
        for tag, c in (("U0", self.ideal_controller), ("U", self.controller)):
            out[tag] = self.U0 if tag == "U0" else self.U
            out[f"{tag}_measurements"] = float(np.trace(R @ c.D @ Yyy @ c.D.T))
            out[f"{tag}_states"] = float(np.trace(R @ c.C @ Xcc @ c.C.T)) if c.n_states else 0.0
        return out

    def _R(self) -> np.ndarray:
        """The power weight R the core used (the identity unless given)."""
        R = self._in.R
        nu = self._in.B.shape[1]
        return np.eye(nu) if R is None else np.asarray(R)

    def _parts(self) -> dict[str, np.ndarray] | None:
        """The change split as the model splits it (``change_parts``), or None."""
        split = getattr(self._original, "change_parts", None)
        return split(self.delta) if callable(split) else None

    def _part(self, key: str) -> np.ndarray:
        parts = self._parts()
        if parts is None or key not in parts:
            raise AttributeError("dk/dd/dm exist for LumpedStructure redesigns only")
        return parts[key]

    @property
    def dk(self) -> np.ndarray:
        """Spring changes Δk (columns of Bk)."""
        return self._part("dk")

    @property
    def dd(self) -> np.ndarray:
        """Damper changes Δd (columns of Bd)."""
        return self._part("dd")

    @property
    def dm(self) -> np.ndarray:
        """Mass changes Δm (columns of Bm)."""
        return self._part("dm")

    @property
    def null_dim(self) -> int:
        """Dimension of the feasible subspace (same as :attr:`feasible_dim`)."""
        return self.feasible_dim

    def _redesigned_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M', D', K' rebuilt by the model from the redesigned values (``matrices_after``,
        lumped structures), else from the terms."""
        inp = self._in
        after = getattr(self._original, "matrices_after", None)
        if callable(after):
            M2, D2, K2 = after(self.values)
            return M2, D2, K2
        w = self.w
        out = []
        for kind, base in ((MASS, inp.M), (DAMPING, inp.D), (STIFFNESS, inp.K)):
            out.append(base + sum_terms(inp.terms, w, inp.kinds == kind))
        return out[0], out[1], out[2]

    def plant(self, which: str = "redesigned") -> Plant:
        """The structure and controller before or after redesign, as a :class:`Plant`.

        ``which="original"`` gives (M, D, K, B, H, G): the given structure with the ideal
        controller; ``"redesigned"`` gives (M', D', K', B, H, Ga). Both have the same
        closed loop (that is what the redesign keeps).
        """
        inp = self._in
        if which == "original":
            return Plant(inp.M, inp.D, inp.K, inp.B, inp.sensors(), inp.G)
        if which == "redesigned":
            M2, D2, K2 = self._redesigned_matrices()
            return Plant(M2, D2, K2, inp.B, inp.sensors(), self.Ga)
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
           stopping tolerance), and so do the design constraints (each row relative to
           max(|bound|, ‖a_i ∘ σ‖), a scale in the row's own units), their multipliers
           complementary to the slacks and non-negative (|λ·slack| / U0 ≤ ``1e-7``);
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
        if pd and self.ideal_controller.n_states:
            rep.items.append(self._check_augmented(M2, D2, K2, tol))
        elif pd:
            nq = inp.M.shape[0]
            A0 = closed_loop(inp.M, inp.D, inp.K, inp.B, inp.G, inp.sensors())[nq:]
            A1 = closed_loop(M2, D2, K2, inp.B, self.Ga, inp.sensors())[nq:]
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
        btol = 1e-7
        slack_lo, slack_hi = self.bound_slacks()
        vlo, vhi = -slack_lo, -slack_hi
        worst = float(max(vlo.max(initial=-np.inf), vhi.max(initial=-np.inf), 0.0)) + 0.0
        which = ""
        if worst > btol:
            j = int(np.argmax(np.maximum(vlo, vhi)))
            which = f" at {inp.names[j]}"
        rep.items.append(
            (
                "bounds hold",
                worst <= btol,
                f"largest relative violation {worst:.2e}{which} (tolerance {btol:.0e})",
            )
        )
        con = inp.constraints
        if con is not None:
            cviol, cname = _constraint_violation(con, self.delta, self.scales["var"])
            rep.items.append(
                (
                    "constraints hold",
                    bool(cviol <= btol),
                    f"largest relative violation {cviol:.2e}"
                    + (f" at {cname}" if cviol > btol else "")
                    + f" (tolerance {btol:.0e}; relative to max(|bound|, ‖a_i∘σ‖))",
                )
            )
            ctol = 1e-7
            comp, sign, cname = _constraint_complementarity(
                con, self.delta, self.scales["var"], self.kkt, self.U0
            )
            rep.items.append(
                (
                    "constraint multipliers complementary",
                    bool(comp <= ctol and sign <= ctol),
                    f"largest |λ·slack|/U0 {comp:.2e}, largest max(−λ, 0)·max(|bound|, ‖a_i∘σ‖)/U0 "
                    f"{sign:.2e}"
                    + (f" at {cname}" if max(comp, sign) > ctol else "")
                    + f" (tolerance {ctol:.0e})",
                )
            )
        rep.items.append(("converged", self.converged, self.message))
        if raise_on_failure and not rep.ok:
            if not pd:
                raise DegenerateSolutionError(
                    "check: the redesigned mass matrix M' is not positive definite — the "
                    "answer deletes the structure (the uniform-scaling direction g = −s); "
                    "bound a mass away from zero.\n" + str(rep)
                )
            raise NumericalError("check: the redesign failed its checks:\n" + str(rep))
        return rep

    def _check_augmented(
        self, M2: np.ndarray, D2: np.ndarray, K2: np.ndarray, tol: float
    ) -> tuple[str, bool, str]:
        """The augmented loop over (q, q', x_c) rebuilt in numpy for the ideal structure and
        controller and for the redesigned ones, compared block by block in the frame
        (positions, velocities, controller states; the controller's own rows too)."""
        inp = self._in
        nq = inp.M.shape[0]
        H = inp.sensors()
        A0 = augmented_loop(inp.M, inp.D, inp.K, inp.B, H, self.ideal_controller)
        A1 = augmented_loop(M2, D2, K2, inp.B, H, self.controller)
        S = np.sqrt(np.diag(inp.M))
        w = float(self.scales["omega"])
        tau = np.asarray(self._raw.get("ctrl_scale"), dtype=float)
        # ξ̃ = T ξ, T = diag(S, S/ω, τ); rows of the scaled loop T A T⁻¹/ω
        t = np.concatenate([S, S / w, tau])
        d0 = t[:, None] * A0 / t[None, :] / w
        d1 = t[:, None] * A1 / t[None, :] / w
        nx = 2 * nq
        parts = {
            "position": (slice(nq, nx), slice(0, nq)),
            "velocity": (slice(nq, nx), slice(nq, nx)),
            "controller states": (slice(nq, nx), slice(nx, None)),
            "controller rows": (slice(nx, None), slice(None)),
        }
        blocks = {}
        for name, (r, c) in parts.items():
            n0 = np.linalg.norm(d0[r, c])
            diff = np.linalg.norm(d1[r, c] - d0[r, c])
            blocks[name] = float(diff / n0) if n0 > 0 else float(diff)
        res = max(blocks.values())
        detail = ", ".join(f"{k} block {v:.2e}" for k, v in blocks.items())
        return (
            "augmented closed loop unchanged",
            res <= tol,
            f"{detail} (relative, nondimensional; tolerance {tol:.0e})",
        )

    def bound_slacks(self) -> tuple[np.ndarray, np.ndarray]:
        """Slacks of the lower and upper bounds, (s + Δ − lower, upper − s − Δ), each relative
        to a scale in the variable's own units, as in the core's self-check: max(|bound|,
        |s_j|), or the variable's scale σ_j when both are 0 (so the numbers do not depend
        on the units). +inf where there is no bound; negative where a bound is violated."""
        inp = self._in
        v = self.values
        sigma = np.asarray(self.scales["var"], dtype=float)
        sv = np.abs(inp.s)
        fl, fu = np.isfinite(inp.lower), np.isfinite(inp.upper)
        sl = np.full(v.size, np.inf)
        su = np.full(v.size, np.inf)
        sl[fl] = (v[fl] - inp.lower[fl]) / _bound_scale(inp.lower[fl], sv[fl], sigma[fl])
        su[fu] = (inp.upper[fu] - v[fu]) / _bound_scale(inp.upper[fu], sv[fu], sigma[fu])
        return sl, su

    def summary(self) -> str:
        """A few lines: method, status, powers, the feasible subspace, checks, the changes."""
        k = self.kkt
        c = self.checks
        lo, hi = self.rank_gap
        lines = [
            f"redesign ({self.method}): {self.status}, {self.iterations} iterations — {self.message}",
            f"  U0 = {self.U0:.6g}   U = {self.U:.6g}   reduction = {100 * self.reduction:.2f} %",
            "  ideal loop: X "
            + {
                "general": "by the balanced Bartels–Stewart solve",
                "observer form": "by the observer form (two Schur forms of order n_x)",
                "reused": "reused (checked against the equation)",
            }.get(self.lyapunov, f"by the {self.lyapunov} solve")
            + (
                ""
                if self.lyap_digits is None
                else f", condition estimate {self.lyap_condition:.2e} "
                f"(about {self.lyap_digits:.1f} digits)"
            ),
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
        parts = self._parts()
        if parts is not None:
            lines += [
                f"  {k} = {np.array2string(v, precision=4, suppress_small=True)}"
                for k, v in parts.items()
            ]
        else:
            moved = [f"{n} {d:+.4g}" for n, d in zip(self.names, self.delta) if n in self.movable]
            lines.append("  changes: " + (", ".join(moved[:12]) or "none"))
        con = self._in.constraints
        if con is not None:
            lam = np.asarray(k.get("lambda_constraint_lower", [])) - np.asarray(
                k.get("lambda_constraint_upper", [])
            )
            vals = np.asarray(con["A"], dtype=float).reshape(-1, self.delta.size) @ self.delta
            shown = [
                f"{n} {v:.4g} in [{lo:.4g}, {hi:.4g}] (multiplier {m:.3g})"
                for n, v, lo, hi, m in zip(con["names"], vals, con["lower"], con["upper"], lam)
            ]
            lines.append(
                f"  constraints ({len(shown)}; violation "
                f"{float(k.get('constraint_violation', 0.0)):.1e}): "
                + "; ".join(shown[:6])
                + (f"; ... ({len(shown)} in all)" if len(shown) > 6 else "")
            )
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

    # --- files, python-control, pictures ---
    def save(self, path: Any, model: Any = None) -> None:
        """Write the result to JSON (:func:`pamix.save_result`; read back with :func:`pamix.load_result`)."""
        save_result(self, path, model)

    def to_dict(self) -> dict[str, Any]:
        """The main numbers as JSON-ready values (:func:`summary_dict`)."""
        return summary_dict(self)

    def statespace(self, which: str = "redesigned", inputs: str = "impulse") -> Any:
        """The redesigned (or ``"ideal"``) closed loop as a ``control.StateSpace`` (:func:`pamix.analysis.statespace.statespace`)."""
        from .analysis.statespace import statespace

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

    # --- robustness ---
    def robustness(
        self, seed: int = 0, samples: int = 1000, errors: Any = (0.01, 0.05, 0.10), **options: Any
    ) -> Any:
        """Gain margin, Monte-Carlo element/gain errors, H2/H∞, before vs after the redesign:
        see :func:`pamix.analysis.robustness.robustness` (returns a ``RobustnessReport``)."""
        from .analysis.robustness import robustness

        return robustness(self, seed=seed, samples=samples, errors=errors, **options)


def _constraint_violation(con: dict[str, Any], delta: np.ndarray, sigma: Any) -> tuple[float, str]:
    """Largest violation of lower <= A delta <= upper, each row relative to
    max(|bound|, ‖a_i ∘ σ‖): a scale in the row's own units (σ the variables' scales)."""
    A = np.asarray(con["A"], dtype=float).reshape(-1, delta.size)
    v = A @ delta
    rho = np.linalg.norm(A * np.asarray(sigma, dtype=float)[None, :], axis=1)
    worst, name = 0.0, ""
    for i in range(A.shape[0]):
        lo, hi = float(con["lower"][i]), float(con["upper"][i])
        e = 0.0
        if np.isfinite(lo):
            e = max(e, (lo - v[i]) / max(abs(lo), rho[i], np.finfo(float).tiny))
        if np.isfinite(hi):
            e = max(e, (v[i] - hi) / max(abs(hi), rho[i], np.finfo(float).tiny))
        if e > worst:
            worst, name = e, str(con["names"][i])
    return worst, name


def _constraint_complementarity(
    con: dict[str, Any], delta: np.ndarray, sigma: Any, kkt: dict[str, Any], u0: float
) -> tuple[float, float, str]:
    """Complementary slackness of the constraint rows' multipliers: the largest
    |λ_i · slack_i| / U0 over the inequality sides (λ in ½U per unit of the row, the slack in
    the row's units: unit-free), the largest negative multiplier times the row's scale
    max(|bound|, ‖a_i ∘ σ‖) over U0 — both 0 for an exact optimum — and the worst row's name.
    Equalities (lower = upper) have free multipliers and no slack."""
    A = np.asarray(con["A"], dtype=float).reshape(-1, delta.size)
    v = A @ delta
    rho = np.linalg.norm(A * np.asarray(sigma, dtype=float)[None, :], axis=1)
    nc = A.shape[0]
    lam_lo = np.asarray(kkt.get("lambda_constraint_lower", np.zeros(nc)), dtype=float)
    lam_hi = np.asarray(kkt.get("lambda_constraint_upper", np.zeros(nc)), dtype=float)
    if lam_lo.shape != (nc,) or lam_hi.shape != (nc,):
        return np.inf, np.inf, "(the multipliers do not match the rows)"
    scale = u0 if np.isfinite(u0) and u0 > 0 else 1.0
    comp, neg, name = 0.0, 0.0, ""
    for i in range(nc):
        lo, hi = float(con["lower"][i]), float(con["upper"][i])
        if lo == hi:
            continue
        for bound, lam, slack in ((lo, lam_lo[i], v[i] - lo), (hi, lam_hi[i], hi - v[i])):
            if not np.isfinite(bound):
                continue
            c = abs(lam * slack) / scale
            n = max(-lam, 0.0) * max(abs(bound), rho[i]) / scale
            if max(c, n) > max(comp, neg):
                name = str(con["names"][i])
            comp, neg = max(comp, c), max(neg, n)
    return comp, neg, name


def _bound_scale(bound: np.ndarray, s: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """max(|bound|, |s|), or σ where both are 0 (the core's scale of a bound violation)."""
    x = np.maximum(np.abs(bound), s)
    return np.where(x > 0, x, sigma)


def _names(v: list[str], n: int = 10) -> str:
    if not v:
        return "none"
    return ", ".join(v[:n]) + (f", ... ({len(v)} in all)" if len(v) > n else "")


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------


def summary_dict(res: Any, check: bool = True) -> dict[str, Any]:
    """The main numbers of a result as plain JSON-ready values.

    Keys: ``method``, ``status``, ``converged``, ``iterations``, ``message``, ``U0``,
    ``U``, ``reduction``, ``delta`` and ``values`` (dicts by variable name),
    ``closed_loop_residual``, ``null_dim`` (feasible-subspace dimension), ``kkt`` (the
    scalar residuals) and, with ``check=True``, ``check`` (``ok`` and the failures).
    """
    names = list(res.names)
    out: dict[str, Any] = {
        "method": res.method,
        "status": str(res.status),
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "message": str(res.message),
        "U0": float(res.U0),
        "U": float(res.U),
        "reduction": float(res.reduction),
        "delta": {n: float(x) for n, x in zip(names, res.delta)},
        "values": {n: float(x) for n, x in zip(names, res.values)},
        "movable": list(getattr(res, "movable", [])),
        "closed_loop_residual": float(res.closed_loop_residual),
        "null_dim": int(res.null_dim),
        "kkt": {
            k: float(v) for k, v in res.kkt.items() if np.ndim(v) == 0 and not isinstance(v, str)
        },
    }
    if check:
        try:
            rep = res.check(raise_on_failure=False)
            out["check"] = {"ok": bool(rep.ok), "failures": list(rep.failures)}
        except Exception as exc:  # a degenerate result raises even without raise_on_failure
            out["check"] = {"ok": False, "failures": [str(exc)]}
    return files.encode(out)


#: Attributes that :func:`pamix.redesign` sets on a result after building it.
_EXTRA = ("law", "law_iterations")


def result_to_dict(res: Any, model: Any = None) -> dict[str, Any]:
    """Everything needed to rebuild ``res``, as JSON-ready values (see the module doc).

    ``model`` is the structure to store when the result does not carry it (FE models);
    by default the one the result was computed for.
    """
    if not isinstance(res, RedesignResult):
        raise InputError(f"res: expected a pamix.RedesignResult, got {type(res).__name__}")
    inputs = {f.name: getattr(res._in, f.name) for f in dataclasses.fields(res._in)}
    if isinstance(inputs.get("controller"), Controller):  # stored as its four matrices
        c = inputs["controller"]
        inputs["controller"] = {"A": c.A, "B": c.B, "C": c.C, "D": c.D}
    if isinstance(inputs["T"], LinkingTriplets):  # sparse: stored as its triplets
        t = inputs["T"]
        inputs["T"] = {"row": t.row, "col": t.col, "data": t.data, "shape": tuple(t.shape)}
    structure = model if model is not None else res._original
    return {
        "format": files.FORMAT,
        "pamix_version": _core.__version__,
        "summary": summary_dict(res),
        "raw": files.encode(dict(res._raw)),
        "inputs": files.encode(inputs),
        "structure": files.structure_record(structure),
        "extra": files.encode({k: getattr(res, k) for k in _EXTRA if hasattr(res, k)}),
    }


def result_from_dict(d: dict[str, Any], name: str = "<dict>") -> Any:
    """Rebuild a :class:`pamix.RedesignResult` from :func:`result_to_dict`'s output."""
    if not isinstance(d, dict) or d.get("format") != files.FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise InputError(
            f"{name}: not a pamix result file (format {got!r}, expected {files.FORMAT!r})"
        )
    try:
        raw = files.decode(d["raw"])
        inp = files.decode(d["inputs"])
        known = {f.name for f in dataclasses.fields(Inputs)}
        required = {f.name for f in dataclasses.fields(Inputs) if f.default is dataclasses.MISSING}
        missing = sorted(required - set(inp))
        if missing:
            raise InputError(f"{name}: inputs lack {', '.join(missing)}")
        if isinstance(inp["T"], dict):
            inp["T"] = LinkingTriplets(**inp["T"])
        if isinstance(inp.get("controller"), dict):
            c = inp["controller"]
            inp["controller"] = Controller(c["A"], c["B"], c["C"], c["D"])
        inputs = Inputs(**{k: inp[k] for k in known if k in inp})
        structure = files.structure_from_record(d.get("structure"))
        res = RedesignResult(raw, inputs, structure)
        for k, v in files.decode(d.get("extra", {})).items():
            if k in _EXTRA:
                setattr(res, k, v)
        return res
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{name}: damaged result file ({type(exc).__name__}: {exc})") from None


def save_result(res: Any, path: str | Path, model: Any = None) -> None:
    """Write ``res`` (a :class:`pamix.RedesignResult`) to the JSON file ``path``.

    ``model``: the structure to store with it when the result does not carry it (FE models
    of :func:`pamix.redesign`), so that :func:`pamix.plots.plot_structure` works on the
    loaded result.
    """
    files.write(path, result_to_dict(res, model))


def load_result(path: str | Path) -> Any:
    """Read a result written by :func:`save_result`; returns a :class:`pamix.RedesignResult`
    equal to the saved one in every array and number."""
    return result_from_dict(files.read(path), str(Path(path)))
