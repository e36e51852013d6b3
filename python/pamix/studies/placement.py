r"""Design studies built on :func:`pamix.sweep`: actuator placement on a finite-element truss.

:func:`placement_study` takes a planar truss tower (:func:`pamix.generators.planar_truss`,
bars with lumped mass, E = ρ = A = 1, unit bays and storeys, the base fixed), 1 % Rayleigh
damping in the first and the highest mode (kept fixed by the redesign, as in the paper's
Example 4), and for **every choice of 2 actuated nodes out of N** (each actuated node gets a
force in x and one in y, so B has 4 columns):

1. designs an LQR controller with energy weighting :math:`Q = \mathrm{diag}(K, M)` and
   :math:`R = r I` (:func:`pamix.control.lqr`; full-state feedback, H = I, G = −K_lqr);
2. redesigns the member areas for minimum active power (bounds
   ``lower`` · A₀ ≤ A ≤ ``upper`` · A₀, linear law: term weights ∝ area);
3. ranks the placements by the power reduction 1 − U/U0.

Both phases run on the given executor (phase 1 with ``executor.map``, phase 2 with
:func:`pamix.sweep`, which sends the truss to each worker once). Every result is checked
(:meth:`pamix.RedesignResult.check`); a placement whose check fails is reported, not
ranked.

Why the reduction depends on the placement: with every state measured, a member's change
can be realised passively only if its force lands on actuated coordinates or on the
supports (Lemma 1), i.e. only members between two actuated nodes, or between an actuated
node and the base, can change.

Run ``python examples/placement.py`` for the serial vs Dask comparison (docs/sweeps.md).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "truss_tower",
    "placement_problems",
    "placement_study",
    "PlacementRow",
    "PlacementStudy",
    "robustness_cases",
    "robustness_summary",
]


def truss_tower(bays: int = 2, stories: int = 6) -> tuple[Any, np.ndarray]:
    """The study's truss (``pamix.fem.Truss``, unit material and geometry) and its fixed
    Rayleigh damping matrix D (1 % in the first and the highest mode)."""
    from ..models.fem import Truss
    from ..models.generators import planar_truss

    g = planar_truss(bays, stories)
    t = Truss(g.nodes, g.members, E=1.0, rho=1.0, A=1.0, fixed=g.fixed)
    return t, t.damping(0.01, modes=(0, -1))


def _actuators(model: Any, pair: Sequence[int]) -> np.ndarray:
    from ..models.generators import point_actuators

    return point_actuators(model, [(pair[0], 0), (pair[0], 1), (pair[1], 0), (pair[1], 1)])


def _lqr_gain(M: np.ndarray, D: np.ndarray, K: np.ndarray, B: np.ndarray, r: float) -> np.ndarray:
    """G = −K_lqr for x = (q, q'), Q = diag(K, M), R = r I (runs on a worker)."""
    from ..analysis import control

    A, Bs = control.state_space(M, D, K, B)
    n = M.shape[0]
    Q = np.zeros((2 * n, 2 * n))
    Q[:n, :n], Q[n:, n:] = K, M
    return -control.lqr(A, Bs, Q, r * np.eye(B.shape[1])).K


def _gain_task(args: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]) -> Any:
    try:
        return _lqr_gain(*args)
    except Exception as exc:  # one bad placement fails alone
        return exc


def placement_problems(
    model: Any,
    D: np.ndarray,
    nodes: Sequence[int] | None = None,
    r: float = 1.0,
    lower: float = 0.2,
    upper: float = 5.0,
    executor: Executor | None = None,
) -> tuple[list[dict[str, Any]], list[tuple[int, int]], list[BaseException]]:
    """The sweep problems of the placement study: one per pair of actuated ``nodes``.

    Returns ``(problems, pairs, failures)``; a placement whose controller design fails is
    left out of ``problems`` and its exception listed in ``failures`` (same order as the
    pairs that were dropped).
    """
    free = sorted({n for n, _ in model.dofs})
    cand = free if nodes is None else [int(v) for v in nodes]
    bad = [v for v in cand if v not in free]
    if bad:
        raise InputError(f"nodes: {bad} are not free nodes of the model (free: {free})")
    if len(cand) < 2:
        raise InputError(f"nodes: need at least 2 candidate nodes, got {cand}")
    if not (r > 0):
        raise InputError(f"r: must be positive, got {r!r}")
    pairs = list(itertools.combinations(cand, 2))
    Bs = [_actuators(model, p) for p in pairs]
    M, K = model.M, model.K
    args = [(M, D, K, B, float(r)) for B in Bs]
    gains = list(executor.map(_gain_task, args)) if executor is not None else map(_gain_task, args)
    H = np.eye(2 * M.shape[0])  # one object for all problems: sent to each worker once
    x0 = model.design_values("area")
    problems, kept, failures = [], [], []
    for pair, B, G in zip(pairs, Bs, gains):
        if isinstance(G, BaseException):
            failures.append(G)
            continue
        problems.append(
            {
                "model": model,
                "variables": "area",
                "D": D,
                "B": B,
                "H": H,
                "G": G,
                "lower": lower * x0,
                "upper": upper * x0,
            }
        )
        kept.append(pair)
    return problems, kept, failures


@dataclass
class PlacementRow:
    """One placement: actuated nodes (0-based), the powers, the changed members (1-based)."""

    nodes: tuple[int, int]
    U0: float
    U: float
    reduction: float
    changed: list[int]
    ok: bool
    error: str = ""


@dataclass
class PlacementStudy:
    """Outcome of :func:`placement_study`: rows ranked by power reduction (best first)."""

    rows: list[PlacementRow]
    results: list[Any]
    pairs: list[tuple[int, int]]
    model: Any
    D: np.ndarray
    seconds_controllers: float
    seconds_redesign: float
    executor: str
    failures: list[str] = field(default_factory=list)

    @property
    def seconds(self) -> float:
        return self.seconds_controllers + self.seconds_redesign

    def best(self) -> Any:
        """The RedesignResult of the best-ranked placement."""
        i = self.pairs.index(self.rows[0].nodes)
        return self.results[i]

    def table(self, top: int = 10) -> str:
        """The ranking as text (``top`` best rows and the worst one)."""
        lines = [
            f"actuator placement on {self.model}: {len(self.pairs)} placements, "
            f"executor {self.executor}; controllers {self.seconds_controllers:.2f} s, "
            f"redesigns {self.seconds_redesign:.2f} s",
            f"{'rank':>4} {'nodes (1-based)':>16} {'U0':>10} {'U':>10} {'reduction':>10}  "
            "changed members",
        ]
        show = self.rows[:top] + (self.rows[-1:] if len(self.rows) > top else [])
        for row in show:
            k = self.rows.index(row) + 1
            nodes = f"{row.nodes[0] + 1}, {row.nodes[1] + 1}"
            ch = ", ".join(map(str, row.changed)) or "none"
            flag = "" if row.ok else f"  CHECK FAILED {row.error}"
            lines.append(
                f"{k:>4} {nodes:>16} {row.U0:>10.4g} {row.U:>10.4g} "
                f"{100 * row.reduction:>9.2f}%  {ch}{flag}"
            )
        if self.failures:
            lines.append(f"failed placements: {len(self.failures)}: " + "; ".join(self.failures))
        return "\n".join(lines)


def placement_study(
    bays: int = 2,
    stories: int = 6,
    nodes: Sequence[int] | None = None,
    executor: Executor | None = None,
    progress: bool = False,
    r: float = 1.0,
    lower: float = 0.2,
    upper: float = 5.0,
    chunksize: int = 1,
) -> PlacementStudy:
    """Rank every pair of actuated nodes of a truss tower by the power the redesign saves.

    Parameters
    ----------
    bays, stories : int
        The tower (:func:`truss_tower`).
    nodes : sequence of int, optional
        Candidate nodes (0-based; default every free node).
    executor : concurrent.futures.Executor, optional
        Where controllers and redesigns run (default: serially here).
    progress : bool
        tqdm bar for the redesign sweep.
    r : float
        LQR control weight R = r I.
    lower, upper : float
        Area bounds as multiples of the current areas.
    chunksize : int
        Redesigns per task (:func:`pamix.sweep`).

    Returns
    -------
    PlacementStudy
    """
    from .sweeps import sweep

    model, D = truss_tower(bays, stories)
    t0 = time.perf_counter()
    problems, pairs, fails = placement_problems(model, D, nodes, r, lower, upper, executor)
    t1 = time.perf_counter()
    results = sweep(problems, executor=executor, progress=progress, chunksize=chunksize)
    t2 = time.perf_counter()
    rows = []
    failures = [f"{type(e).__name__}: {e}" for e in fails]
    for pair, res in zip(pairs, results):
        if isinstance(res, BaseException):
            failures.append(f"nodes {pair[0] + 1},{pair[1] + 1}: {type(res).__name__}: {res}")
            continue
        rep = res.check(raise_on_failure=False)
        changed = (np.flatnonzero(np.abs(res.delta) > 1e-9 * np.abs(res.s).max()) + 1).tolist()
        rows.append(
            PlacementRow(
                pair, res.U0, res.U, res.reduction, changed, rep.ok, "; ".join(rep.failures)
            )
        )
    rows.sort(key=lambda row: (not row.ok, -row.reduction, row.nodes))
    name = "serial" if executor is None else type(executor).__name__
    return PlacementStudy(rows, results, pairs, model, D, t1 - t0, t2 - t1, name, failures)


# --------------------------------------------------------------------------------------
# Robustness of the paper's examples and of the placement study (docs/robustness.md)
# --------------------------------------------------------------------------------------


def robustness_cases(bays: int = 2, stories: int = 6) -> list[tuple[str, Any]]:
    """``(name, RedesignResult)`` for the paper's Examples 1–3, Example 4 (both geometries
    of :mod:`pamix.example4`, member depths, the paper's first-order law) and the best
    placement of :func:`placement_study` on a ``bays`` × ``stories`` truss tower."""
    from ..example4 import build
    from ..examples import paper_example
    from .sweeps import solve_problem

    cases: list[tuple[str, Any]] = []
    for n in (1, 2, 3):
        cases.append((f"Example {n}", paper_example(n).run()))
    for geometry in ("frame", "braced"):
        ex = build(geometry=geometry)
        cases.append((f"Example 4 ({geometry})", solve_problem(ex.problem())))
    st = placement_study(bays, stories)
    row = st.rows[0]
    name = f"truss {bays}x{stories}, actuators at nodes {row.nodes[0] + 1},{row.nodes[1] + 1}"
    cases.append((name, st.best()))
    return cases


def robustness_summary(reports: Sequence[tuple[str, Any, Any]]) -> str:
    """One line per case from ``(name, result, report)``: power, gain margins, unstable
    fractions before → after (element errors, then gain-entry errors), and the H2
    consistency check."""
    if not reports:
        return ""
    errs = reports[0][2].errors
    head = (
        f"{'case':<34} {'U0':>9} {'U':>9} {'saved':>7} {'GM before':>10} {'GM after':>9}"
        + "".join(f" {'unst. ' + format(100 * e, 'g') + '%':>13}" for e in errs)
        + "".join(f" {'gain-err ' + format(100 * e, 'g') + '%':>13}" for e in errs)
        + f" {'H2 rel.diff':>11}"
    )
    lines = [head]

    def gm(x: Any) -> str:
        g = x.gain_margin
        return "inf" if g == float("inf") else f"{g:.3g}"

    for name, res, rep in reports:
        b, a = rep.before, rep.after
        cells = "".join(
            f" {100 * b.unstable_fraction[e]:>5.1f}→{100 * a.unstable_fraction[e]:<5.1f}%"
            for e in errs
        ) + "".join(
            f" {100 * b.gain_unstable_fraction[e]:>5.1f}→{100 * a.gain_unstable_fraction[e]:<5.1f}%"
            for e in errs
        )
        dh = abs(a.h2 - b.h2) / b.h2
        lines.append(
            f"{name:<34} {res.U0:>9.4g} {res.U:>9.4g} {100 * res.reduction:>6.2f}% "
            f"{gm(b):>10} {gm(a):>9}{cells} {dh:>11.1e}"
        )
    return "\n".join(lines)
