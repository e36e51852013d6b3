"""The exact redesign at scale, and the scaling study behind ``pamix scaling``.

:func:`redesign_large` solves the same problem as ``pamix.redesign(..., method="exact")``
(the global optimum of the convex QP of paper Eqs. 42–43 under the Lemma 1 constraint,
DESIGN.md §1), but in O(n²) memory and without any n_p × n_p matrix on its fast path:

1. ``lyapunov``  X from the ideal closed loop (A + B_s G H) X + X (…)ᵀ + X0 = 0 (Eq. 30).
2. ``assembly``  the rows l_t of L (n_t × 2n_q), Â = B⁺[a_t], Z = H X Hᵀ.
3. ``null_space`` the feasible subspace N: when B selects coordinates (point actuators),
   (I − BB⁺)F = 0 splits by coordinate into small blocks, EᵀE is sparse, and N comes from a
   sparse Cholesky of EᵀE + τI with inverse subspace iteration; otherwise a dense
   eigendecomposition. Rank rule: eigenvalues of EᵀE ≤ ``rank_rtol`` · λ_max are zero.
4. ``reduction`` Nᵀ P N and Nᵀ q matrix-free: with W(v) = Â diag(v) L H⁺,
   (NᵀPN)_{lk} = ⟨W(N_l), R W(N_k) Z⟩ and (Nᵀq)_k = ⟨W(N_k), R G Z⟩.
5. ``qp``        min yᵀ(NᵀPN)y + 2(Nᵀq)ᵀy subject to lower ≤ s + N y ≤ upper, by an exact
   primal active-set method with a KKT certificate.
6. ``checks``    U recomputed as trace(R Ga Z Gaᵀ), the Lemma 1 residual, the closed loop of
   the rebuilt M', D', K' with Ga = G + B⁺FH⁺ (Eq. 24), bounds, M' ≻ 0.

Examples
--------
>>> import numpy as np
>>> from pamix.generators import planar_truss, truss_as_lumped
>>> from pamix.scaling import truss_problem, redesign_large
>>> prob = truss_problem(2, 2)
>>> res = redesign_large(**prob)
>>> bool(res.U < res.U0) and res.checks["closed_loop_residual"] < 1e-9
True
"""

from __future__ import annotations

import json
import resource
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from .errors import DegenerateSolutionError, InputError

__all__ = [
    "ScaleResult",
    "redesign_large",
    "redesign_exact",
    "DISPATCH_TERMS",
    "truss_problem",
    "sweep",
    "fit_exponents",
    "peak_rss_mb",
]

PHASES = ("lyapunov", "assembly", "null_space", "reduction", "qp", "checks")


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (Linux ``ru_maxrss`` is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@dataclass
class ScaleResult:
    """Outcome of :func:`redesign_large` (values over the elementary terms, ordered k, d, m).

    Attributes
    ----------
    delta : ndarray
        All changes g (Δk, Δd, Δm).
    U0, U : float
        Active power before and after (U from the reduced QP; ``U_direct`` = trace(R Ga Z Gaᵀ)).
    reduction : float
        1 − U/U0.
    Ga : ndarray
        The new active gain (paper Eq. 24).
    N : ndarray
        Orthonormal basis of the feasible subspace.
    null, qp, checks, timings : dict
        Null-space report (method, dim, λ_max, threshold, gap), QP certificate (iterations,
        stationarity, feasibility, complementarity, multipliers), self-checks and seconds per phase.
    """

    delta: np.ndarray
    U0: float
    U: float
    U_direct: float
    Ga: np.ndarray
    N: np.ndarray
    null: dict[str, Any]
    qp: dict[str, Any]
    checks: dict[str, Any]
    timings: dict[str, float]
    n_terms: int = 0
    n_states: int = 0
    method: str = "exact-scale"
    counts: tuple[int, int, int] = (0, 0, 0)
    parts: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def dk(self) -> np.ndarray:
        """Changes of the springs (columns of Bk)."""
        return self.delta[: self.counts[0]]

    @property
    def dd(self) -> np.ndarray:
        """Changes of the dampers (columns of Bd)."""
        return self.delta[self.counts[0] : self.counts[0] + self.counts[1]]

    @property
    def dm(self) -> np.ndarray:
        """Changes of the masses (columns of Bm)."""
        return self.delta[self.counts[0] + self.counts[1] :]

    @property
    def iterations(self) -> int:
        """Active-set iterations of the reduced QP."""
        return int(self.qp["iterations"])

    @property
    def structure(self) -> Any:
        """The redesigned ``pamix.LumpedStructure`` (values s + g)."""
        from . import LumpedStructure

        p = self.parts
        return LumpedStructure(
            Bk=p["Bk"],
            k=p["k"] + self.dk,
            Bd=p["Bd"],
            d=p["d"] + self.dd,
            Bm=p["Bm"],
            m=p["m"] + self.dm,
        )

    @property
    def reduction(self) -> float:
        return 1.0 - self.U / self.U0 if self.U0 > 0 else 0.0

    @property
    def converged(self) -> bool:
        return True

    def check(self, tol: float = 1e-9, raise_on_failure: bool = True) -> Any:
        """The self-checks the core ran on this answer, as a :class:`pamix.CheckReport`.

        The core rebuilt M', D', K' from the redesigned element values and compared the
        redesigned closed loop (with Ga) with the ideal one (relative residual ≤ ``tol``),
        measured the bound violation (≤ ``tol`` absolute) and tested M' ≻ 0 (Cholesky).
        Raises :class:`pamix.DegenerateSolutionError` if M' is not positive definite and
        :class:`pamix.NumericalError` if another check fails, unless
        ``raise_on_failure=False``.
        """
        from .errors import DegenerateSolutionError, NumericalError
        from .redesign import CheckReport

        c = self.checks
        rep = CheckReport()
        rep.items.append(("M' positive definite", bool(c["mass_pd"]), "Cholesky of M'"))
        cl = float(c["closed_loop_residual"])
        rep.items.append(
            ("closed loop unchanged", cl <= tol, f"relative residual {cl:.2e} (tol {tol:.0e})")
        )
        bv = float(c["bound_violation"])
        rep.items.append(("bounds", bv <= tol, f"largest violation {bv:.2e}"))
        if raise_on_failure and not rep.ok:
            cls = DegenerateSolutionError if not c["mass_pd"] else NumericalError
            raise cls("redesign check failed:\n" + str(rep))
        return rep

    @property
    def status(self) -> str:
        c = self.checks
        ok = c["closed_loop_residual"] <= 1e-9 and c["bound_violation"] <= 1e-9 and c["mass_pd"]
        return "optimal" if ok else "check-failed"

    def __repr__(self) -> str:
        t = sum(self.timings.values())
        return (
            f"ScaleResult({self.status}: U0={self.U0:.6g}, U={self.U:.6g} "
            f"({100 * self.reduction:.2f} % less), {self.n_terms} terms, {self.n_states} states, "
            f"null dim {self.null['dim']} ({self.null['method']}), QP {self.qp['iterations']} it, "
            f"{t:.2f} s)"
        )

    def summary(self) -> str:
        """Several lines: powers, null space, QP certificate, checks, phase times."""
        n, q, c = self.null, self.qp, self.checks
        lines = [
            repr(self),
            f"  null space: {n['method']}, dim {n['dim']}, λmax {n['lambda_max']:.3e}, "
            f"τ {n['threshold']:.3e}, largest zero {n['largest_null']:.2e}, "
            f"smallest kept {n['smallest_kept']:.2e}, residual {n['residual']:.1e}",
            f"  QP: {q['iterations']} it, {q['active']} active bounds, stationarity "
            f"{q['stationarity']:.1e}, infeasibility {q['primal_infeasibility']:.1e}, "
            f"complementarity {q['complementarity']:.1e}, min μ {q['min_multiplier']:.2e}",
            f"  checks: closed loop {c['closed_loop_residual']:.1e}, Lemma 1 "
            f"{c['constraint_residual']:.1e}, U mismatch {c['power_mismatch']:.1e}, bounds "
            f"{c['bound_violation']:.1e}, M' ≻ 0: {c['mass_pd']}",
            "  time: " + ", ".join(f"{k} {v:.3f} s" for k, v in self.timings.items()),
        ]
        return "\n".join(lines)


def _terms(
    structure: Any | None, kw: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    src = (
        kw
        if structure is None
        else {k: getattr(structure, k) for k in ("Bk", "k", "Bd", "d", "Bm", "m")}
    )
    missing = [k for k in ("Bk", "k", "Bd", "d", "Bm", "m") if src.get(k) is None]
    if missing:
        raise InputError(f"{missing[0]}: required (give a structure or Bk, k, Bd, d, Bm, m)")
    mats = [np.atleast_2d(np.asarray(src[k], dtype=float)) for k in ("Bk", "Bd", "Bm")]
    vals = [np.atleast_1d(np.asarray(src[k], dtype=float)).ravel() for k in ("k", "d", "m")]
    nq = mats[0].shape[0]
    for name, a, v in zip(("Bk", "Bd", "Bm"), mats, vals):
        if a.shape[0] != nq:
            raise InputError(f"{name}: expected {nq} rows, found {a.shape[0]}")
        if a.shape[1] != v.size:
            raise InputError(f"{name}: {a.shape[1]} columns but {v.size} values")
    for name, v in zip(("k", "d", "m"), vals):
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name}: contains non-finite values")
        if np.any(v < 0):
            j = int(np.flatnonzero(v < 0)[0])
            raise InputError(f"{name}: element value {j} is negative ({v[j]})")
    terms = np.hstack(mats)
    kinds = np.concatenate([np.full(a.shape[1], i, dtype=np.int64) for i, a in enumerate(mats)])
    parts = dict(zip(("Bk", "Bd", "Bm", "k", "d", "m"), (*mats, *vals)))
    return terms, kinds, np.concatenate(vals), parts


def _bound(name: str, v: Any, n: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = a.ravel()
    if a.size != n:
        raise InputError(f"{name}: expected {n} values (or a scalar), found {a.size}")
    return a


def redesign_large(
    structure: Any | None = None,
    *,
    B: np.ndarray,
    H: np.ndarray,
    G: np.ndarray,
    lower: Any = 0.0,
    upper: Any | None = None,
    R: np.ndarray | None = None,
    X0: np.ndarray | None = None,
    rank_rtol: float = 1e-10,
    nullspace: str = "auto",
    allow_degenerate: bool = False,
    **parts: Any,
) -> ScaleResult:
    """Exact minimum-power redesign in O(n²) memory (module docstring for the phases).

    Minimises U(g) = trace(R Ga H X Hᵀ Gaᵀ) = U0 + gᵀPg + 2qᵀg (paper Eqs. 41–43) over the
    changes g of every spring, damper and mass subject to the Lemma 1 constraint
    (I − BB⁺)F = 0, BB⁺F(I − H⁺H) = 0 (Eq. 23) and ``lower ≤ s + g ≤ upper``.

    Parameters
    ----------
    structure : object with Bk, k, Bd, d, Bm, m, optional
        E.g. a ``pamix.LumpedStructure``; otherwise pass ``Bk=…, k=…, Bd=…, d=…, Bm=…, m=…``.
    B, H, G : ndarray
        Actuators (n_q × n_u), measurements (n_z × 2n_q), ideal gain (n_u × n_z).
    lower, upper : scalar or array over the terms (k, d, m order)
        Bounds on the element values after redesign; the current values must satisfy them.
    R, X0 : ndarray, optional
        Control weight (identity) and disturbance intensity ([0; M⁻¹][0; M⁻¹]ᵀ, DESIGN.md §2).
    rank_rtol : float
        Rank rule of the null space: eigenvalues of EᵀE ≤ rank_rtol · λ_max count as zero.
    nullspace : {"auto", "structured", "dense"}
        "structured" needs point actuators (B selects coordinates); "auto" picks it when it can.
    allow_degenerate : bool
        Return (instead of raising :class:`DegenerateSolutionError`) when M' is not positive definite.
    """
    terms, kinds, s, pp = _terms(structure, parts)
    n = s.size
    lo = _bound("lower", lower, n)
    up = None if upper is None else _bound("upper", upper, n)
    out = _core.scale_redesign(
        np.ascontiguousarray(terms),
        kinds,
        s,
        lo,
        np.asarray(B, dtype=float),
        np.asarray(H, dtype=float),
        np.asarray(G, dtype=float),
        upper=up,
        r=None if R is None else np.asarray(R, dtype=float),
        x0=None if X0 is None else np.asarray(X0, dtype=float),
        rank_rtol=float(rank_rtol),
        nullspace=str(nullspace),
    )
    res = ScaleResult(
        delta=out["g"],
        U0=out["U0"],
        U=out["U"],
        U_direct=out["U_direct"],
        Ga=out["Ga"],
        N=out["N"],
        null=out["null"],
        qp=out["qp"],
        checks=out["checks"],
        timings=out["timings"],
        n_terms=n,
        n_states=2 * terms.shape[0],
        counts=(pp["Bk"].shape[1], pp["Bd"].shape[1], pp["Bm"].shape[1]),
        parts=pp,
    )
    if not res.checks["mass_pd"] and not allow_degenerate:
        raise DegenerateSolutionError(
            "lower: the optimum makes the redesigned mass matrix M' singular or indefinite "
            "(DESIGN.md §3, the uniform-scaling direction); raise the lower bounds on the masses"
        )
    return res


#: Above this many terms :func:`redesign_exact` takes the scale path (below it the dense
#: exact method of ``pamix.redesign`` is fast enough: ~0.1 s at 1,000 terms).
DISPATCH_TERMS = 1000


def redesign_exact(
    structure: Any,
    B: np.ndarray,
    H: np.ndarray,
    G: np.ndarray,
    lower: Any = None,
    upper: Any = None,
    R: np.ndarray | None = None,
    X0: np.ndarray | None = None,
    *,
    threshold: int = DISPATCH_TERMS,
    **options: Any,
) -> Any:
    """The exact optimum by the path that suits the size (the dispatch hook for the lead).

    ``pamix.redesign(structure, B, H, G, lower, upper, R, X0, method="exact")`` when the
    structure has fewer than ``threshold`` terms, :func:`redesign_large` otherwise (same
    optimum: the tests compare both to ≤ 1e-9 relative in U). ``lower=None`` means 0.
    """
    from . import redesign

    n = sum(np.atleast_1d(np.asarray(getattr(structure, k))).size for k in ("k", "d", "m"))
    if n < threshold:
        return redesign(structure, B, H, G, lower, upper, R, X0, method="exact", **options)
    return redesign_large(
        structure,
        B=B,
        H=H,
        G=G,
        lower=0.0 if lower is None else lower,
        upper=upper,
        R=R,
        X0=X0,
        **options,
    )


def truss_problem(
    bays: int,
    stories: int,
    n_act: int = 3,
    gain: float = 0.5,
    lower_frac: float = 0.5,
    mass_frac: float = 0.9,
    zeta: float = 0.005,
) -> dict[str, Any]:
    """A generated scaling problem: a planar truss tower as a lumped model with point actuators.

    ``planar_truss(bays, stories)`` as :func:`pamix.generators.truss_as_lumped` (one spring
    and one damper per bar, one mass per DOF: 2·n_bars + n_dofs terms); ``n_act`` horizontal
    point actuators at the top nodes (left to right, then vertical); full-state measurement
    H = I and the ideal loop u = −gain·(q_act + q'_act) (collocated, hence stable); bounds
    ``lower = lower_frac · s`` on springs and dampers and ``mass_frac · m`` on masses (the
    masses bound the trivial uniform-scaling direction, DESIGN.md §3, so the optimum is not
    just that corner). Returns the keyword arguments of :func:`redesign_large`.
    """
    from .generators import planar_truss, truss_as_lumped

    geo = planar_truss(bays, stories)
    parts = truss_as_lumped(geo, zeta_member=zeta)
    nq = parts["Bk"].shape[0]
    top = [nd for nd in range(geo.nodes.shape[0]) if geo.nodes[nd, 1] == geo.nodes[:, 1].max()]
    places = [(nd, 0) for nd in top] + [(nd, 1) for nd in top]
    if n_act > len(places):
        raise InputError(f"n_act: at most {len(places)} actuators on the top row")
    # free-DOF index of (node, dir): nodes in order, fixed ones skipped, 2 per node
    fixed = set(geo.fixed)
    free = [nd for nd in range(geo.nodes.shape[0]) if nd not in fixed]
    col = {nd: i for i, nd in enumerate(free)}
    B = np.zeros((nq, n_act))
    for j, (nd, dr) in enumerate(places[:n_act]):
        B[2 * col[nd] + dr, j] = 1.0
    H = np.eye(2 * nq)
    G = -gain * np.hstack([B.T, B.T])
    lower = np.concatenate(
        [lower_frac * parts["k"], lower_frac * parts["d"], mass_frac * parts["m"]]
    )
    return {**parts, "B": B, "H": H, "G": G, "lower": lower}


def fit_exponents(sizes: list[float], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(size) (the growth exponent)."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.log(np.maximum(np.asarray(times, dtype=float), 1e-9))
    if x.size < 2:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def _progress(i: int, n: int, label: str, width: int = 30) -> None:
    done = int(width * i / max(n, 1))
    sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<40}")
    sys.stderr.flush()
    if i == n:
        sys.stderr.write("\n")


def sweep(sizes: list[tuple[int, int]], progress: bool = True) -> list[dict[str, Any]]:
    """Run :func:`redesign_large` on ``truss_problem(bays, stories)`` for each size.

    Returns one row per size: n_states, n_terms, null_dim, U0, U, seconds per phase, total,
    checks, peak RSS (MiB, of the whole process so far).
    """
    rows: list[dict[str, Any]] = []
    for i, (b, st) in enumerate(sizes):
        if progress:
            _progress(i, len(sizes), f"truss {b}x{st}")
        prob = truss_problem(b, st)
        t0 = time.perf_counter()
        res = redesign_large(**prob)
        wall = time.perf_counter() - t0
        row: dict[str, Any] = {
            "bays": b,
            "stories": st,
            "n_states": res.n_states,
            "n_terms": res.n_terms,
            "null_dim": res.null["dim"],
            "U0": res.U0,
            "U": res.U,
            "reduction": res.reduction,
            **{p: res.timings.get(p, 0.0) for p in PHASES},
            "total": wall,
            "closed_loop_residual": res.checks["closed_loop_residual"],
            "qp_iterations": res.qp["iterations"],
            "peak_rss_mb": peak_rss_mb(),
        }
        rows.append(row)
        del prob, res
    if progress:
        _progress(len(sizes), len(sizes), "done")
    return rows


def write_outputs(rows: list[dict[str, Any]], stem: str, plot: bool = True) -> dict[str, str]:
    """Write ``stem.csv``, ``stem.json`` (rows + fitted exponents) and ``stem.png`` (log–log)."""
    import csv

    files = {"csv": f"{stem}.csv", "json": f"{stem}.json"}
    keys = list(rows[0].keys())
    with open(files["csv"], "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    n = [r["n_states"] for r in rows]
    # Exponents from the upper sizes only (n ≥ n_max / 8, at least 3 points): small sizes
    # measure fixed overheads, not growth.
    big = [i for i, v in enumerate(n) if v >= max(n) / 8] or list(range(len(n)))
    if len(big) < 3:
        big = list(range(max(0, len(n) - 3), len(n)))
    expo = {
        p: fit_exponents([n[i] for i in big], [rows[i][p] for i in big]) for p in (*PHASES, "total")
    }
    with open(files["json"], "w") as fh:
        json.dump(
            {"rows": rows, "exponents_vs_states": expo, "fit_states": [n[i] for i in big]},
            fh,
            indent=1,
        )
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.5))
        for p in (*PHASES, "total"):
            ax.loglog(n, [max(r[p], 1e-6) for r in rows], "o-", label=f"{p} (~n^{expo[p]:.2f})")
        ax.set_xlabel(f"states n = 2 n_q  (exponents fitted on n ≥ {n[big[0]]})")
        ax.set_ylabel("seconds")
        ax.set_title("pamix exact redesign at scale (planar truss towers, 3 point actuators)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        files["png"] = f"{stem}.png"
        fig.savefig(files["png"], dpi=110)
        plt.close(fig)
    return files
