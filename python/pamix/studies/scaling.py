"""The scaling study behind ``pamix scaling``: the exact redesign on generated structures.

Two families of models:

* ``"space-truss"`` (:func:`space_truss_problem`): a 3-D aluminium space truss in SI units as
  a finite-element model (areas as design variables, collocated PD actuators in x, y, z at
  three nodes near the tip) — the size and units of a real FE model, up to 10,000 states;
* ``"planar"`` (:func:`truss_problem`): a planar truss tower as a lumped model with point
  actuators at the top.

Each size runs ``pamix.redesign`` on the problem — the one pipeline, which takes its
large-problem strategies (structured feasible subspace, matrix-free reduced QP) above
``pamix.redesign_defaults()["dispatch_terms"]`` terms. Rows record the seconds per phase of
the pipeline (``RedesignResult.timings``), the resident memory at the peak of each phase
(sampled by a background thread while the core runs), the checks and the process's peak
memory.

Examples
--------
>>> import pamix
>>> from pamix.scaling import truss_problem
>>> prob = truss_problem(2, 2)
>>> res = pamix.redesign(**prob)
>>> bool(res.U < res.U0) and res.checks["passed"]
True
"""

from __future__ import annotations

import json
import os
import resource
import threading
import time
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "truss_problem",
    "space_truss_problem",
    "MemorySampler",
    "sweep",
    "fit_exponents",
    "peak_rss_mb",
    "PHASES",
]

PHASES = ("ideal_loop", "rows", "subspace", "reduce", "qp", "check")


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (Linux ``ru_maxrss`` is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mb() -> float:
    """Resident set size of this process now, in MiB (``/proc/self/statm``; NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
    except (OSError, ValueError, IndexError):
        return float("nan")
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


class MemorySampler:
    """Samples this process's resident memory every ``interval`` seconds in a thread.

    Use as a context manager around a call that releases the GIL (pamix's core does);
    :meth:`peaks` then splits the samples into consecutive windows (the pipeline's phases,
    from their durations) and returns the largest resident size seen in each, in MiB.
    A phase shorter than the interval may see no sample of its own; it then reports the
    sample nearest its end.
    """

    def __init__(self, interval: float = 0.02) -> None:
        if not interval > 0:
            raise InputError(f"interval: must be > 0 seconds, got {interval!r}")
        self.interval = float(interval)
        self.samples: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = 0.0

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self.samples.append((time.perf_counter(), current_rss_mb()))

    def __enter__(self) -> MemorySampler:
        self.t0 = time.perf_counter()
        self.samples.append((self.t0, current_rss_mb()))
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.samples.append((time.perf_counter(), current_rss_mb()))

    def peak(self) -> float:
        """Largest resident size sampled, in MiB."""
        return max((m for _, m in self.samples), default=float("nan"))

    def peaks(
        self, durations: list[tuple[str, float]], end: float | None = None
    ) -> dict[str, float]:
        """Peak MiB per window; the windows are ``durations`` laid back to back so that the
        last one ends at ``end`` (default: the last sample), i.e. the time before the first
        (input checks in Python) belongs to none of them."""
        if not self.samples:
            return {name: float("nan") for name, _ in durations}
        t_end = self.samples[-1][0] if end is None else end
        t = t_end - sum(d for _, d in durations)
        out: dict[str, float] = {}
        for name, d in durations:
            inside = [m for (ts, m) in self.samples if t <= ts <= t + d]
            if not inside:
                near = min(self.samples, key=lambda s: abs(s[0] - (t + d)))
                inside = [near[1]]
            out[name] = max(inside)
            t += d
        return out


def gemm_seconds(n: int, seed: int = 0) -> float:
    """Seconds of one numpy ``n × n`` by ``n × n`` matrix product (random normal entries)."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    b = rng.standard_normal((n, n))
    t = time.perf_counter()
    c = a @ b
    el = time.perf_counter() - t
    del a, b, c
    return el


def space_truss_problem(cells: int, bays: int = 2) -> dict[str, Any]:
    """A 3-D space truss in SI units as a finite-element redesign problem.

    ``generators.space_truss(cells, bays)`` (``3 (bays+1)² cells`` DOFs; ``cells`` = 19, 37,
    74, 111, 185 give about 1,000, 2,000, 4,000, 6,000 and 10,000 states with two bays),
    aluminium (E = 70e9 Pa, ρ = 2700 kg/m³, A = 1e-4 m², lumped mass), Rayleigh damping 2 % on
    the first and last modes (fixed), collocated PD point actuators in x, y and z at the three
    nodes nearest the tip, u = −k_p Bᵀq − k_d Bᵀq' with k_p = 0.02 E A / L and
    k_d = 0.6 √(k_p · 2.5 ρ A L), L = 1 m; full-state sensing; every member's area is a
    design variable bounded to [0.5, 2] × its value. Returns the keyword arguments of
    ``pamix.redesign`` (the model under ``"model"``).
    """
    from ..models.fem import Truss
    from ..models.generators import point_actuators, space_truss

    geo = space_truss(cells, bays=bays)
    E, rho, area, length = 70e9, 2700.0, 1e-4, 1.0
    truss = Truss(geo.nodes, geo.members, E=E, rho=rho, A=area, fixed=geo.fixed, mass="lumped")
    D = truss.damping(0.02, modes=(0, -1))
    tip = len(geo.nodes) - 1
    B = point_actuators(truss, [(nd, d) for nd in (tip, tip - 1, tip - 2) for d in (0, 1, 2)])
    kp = 0.02 * E * area / length
    kd = 0.6 * np.sqrt(kp * 2.5 * rho * area * length)
    G = -np.hstack([kp * B.T, kd * B.T])
    x0 = truss.design_values("area")
    return {
        "model": truss,
        "B": B,
        "H": "full state",
        "G": G,
        "D": D,
        "variables": "area",
        "lower": 0.5 * x0,
        "upper": 2.0 * x0,
    }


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
    masses bound the trivial uniform-scaling direction g = −s, so the optimum is not
    just that corner). Returns the keyword arguments of ``pamix.redesign`` (the model under
    ``"model"``).
    """
    from ..models.generators import planar_truss, truss_as_lumped
    from ..models.lumped import LumpedStructure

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
    model = LumpedStructure(
        parts["Bk"], parts["k"], parts["Bd"], parts["d"], parts["Bm"], parts["m"]
    )
    return {"model": model, "B": B, "H": H, "G": G, "lower": lower}


def fit_exponents(sizes: list[float], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(size) (the growth exponent)."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.log(np.maximum(np.asarray(times, dtype=float), 1e-9))
    if x.size < 2:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


MODELS = ("planar", "space-truss")


def sweep(
    sizes: list[Any],
    progress: bool = True,
    model: str = "planar",
    interval: float = 0.02,
    gemm: bool = False,
) -> list[dict[str, Any]]:
    """Run ``pamix.redesign`` on one generated problem per size.

    Parameters
    ----------
    sizes : list
        ``model="planar"``: ``(bays, stories)`` pairs of :func:`truss_problem`;
        ``model="space-truss"``: cell counts of :func:`space_truss_problem`.
    progress : bool
        A progress bar on a terminal.
    model : {"planar", "space-truss"}
        The family of problems.
    interval : float
        Seconds between two samples of the resident memory (:class:`MemorySampler`).
    gemm : bool
        Also time one numpy n × n matrix product per size, after the redesign (``gemm_s``,
        and the redesign's time as a multiple of it, ``total_per_gemm``): a yardstick of
        the same machine in the same run.

    Returns
    -------
    list of dict
        One row per size: the size, n_states, n_terms, null_dim, U0, U, seconds per phase,
        the total, the resident MiB at the peak of each phase (``<phase>_mib``) and before
        the redesign (``before_mib``, the model already built), the closed-loop residual,
        the QP iterations and the process's peak RSS so far.
    """
    from ..progress import bar
    from ..redesign import redesign

    if model not in MODELS:
        raise InputError(f"model: expected one of {', '.join(MODELS)}, got {model!r}")
    rows: list[dict[str, Any]] = []
    pb = bar(total=len(sizes), desc="scaling", disable=None if progress else True)
    for size in sizes:
        if model == "planar":
            b, st = size
            pb.set_postfix_str(f"truss {b}x{st}")
            prob = truss_problem(b, st)
            head: dict[str, Any] = {"bays": b, "stories": st}
        else:
            pb.set_postfix_str(f"space truss {size} cells")
            prob = space_truss_problem(int(size))
            head = {"cells": int(size)}
        n_states = 2 * int(np.shape(prob["B"])[0])
        before = current_rss_mb()
        t0 = time.perf_counter()
        with MemorySampler(interval) as mem:
            res = redesign(**prob)
        wall = time.perf_counter() - t0
        peaks = mem.peaks([(p, res.timings.get(p, 0.0)) for p in PHASES])
        row: dict[str, Any] = {
            **head,
            "n_states": n_states,
            "n_terms": res.delta.size,
            "null_dim": res.feasible_dim,
            "U0": res.U0,
            "U": res.U,
            "reduction": res.reduction,
            **{p: res.timings.get(p, 0.0) for p in PHASES},
            "total": wall,
            "before_mib": before,
            **{f"{p}_mib": peaks[p] for p in PHASES},
            "closed_loop_residual": res.checks["closed_loop_residual"],
            "qp_iterations": res.iterations,
            "peak_rss_mb": peak_rss_mb(),
        }
        del prob, res
        if gemm:
            row["gemm_s"] = gemm_seconds(n_states)
            row["total_per_gemm"] = wall / row["gemm_s"]
        rows.append(row)
        pb.update(1)
    pb.close()
    return rows


def write_outputs(
    rows: list[dict[str, Any]],
    stem: str,
    plot: bool = True,
    title: str = "pamix exact redesign at scale",
) -> dict[str, str]:
    """Write ``stem.csv``, ``stem.json`` (rows + fitted exponents) and ``stem.png`` (log–log).

    The PNG has two panels: seconds per phase (with the fitted exponents) and the resident
    memory at each phase's peak, against the states, on log–log axes.
    """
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
    above = [
        max(r.get(f"{p}_mib", float("nan")) for p in PHASES) - r.get("before_mib", float("nan"))
        for r in rows
    ]
    mem_expo = fit_exponents([n[i] for i in big], [above[i] for i in big])
    with open(files["json"], "w") as fh:
        json.dump(
            {
                "rows": rows,
                "exponents_vs_states": expo,
                "memory_above_before_mib": above,
                "memory_exponent_vs_states": mem_expo,
                "fit_states": [n[i] for i in big],
            },
            fh,
            indent=1,
        )
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax, axm) = plt.subplots(1, 2, figsize=(12, 4.6))
        for p in (*PHASES, "total"):
            ax.loglog(n, [max(r[p], 1e-6) for r in rows], "o-", label=f"{p} (~n^{expo[p]:.2f})")
        ax.set_xlabel(f"states n  (exponents fitted on n ≥ {n[big[0]]})")
        ax.set_ylabel("seconds")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        if "before_mib" in rows[0]:
            for p in PHASES:
                axm.loglog(
                    n,
                    [max(r[f"{p}_mib"] - r["before_mib"], 1e-3) for r in rows],
                    "o-",
                    label=p,
                )
            nn = np.asarray(n, dtype=float)
            axm.loglog(nn, 10 * 8 * nn**2 / 2**20, "k--", lw=1, label="10 n² doubles")
            axm.set_ylabel("resident MiB above the model, at the phase's peak")
            axm.set_xlabel(f"states n  (peak ~n^{mem_expo:.2f})")
            axm.grid(True, which="both", alpha=0.3)
            axm.legend(fontsize=8)
        else:
            axm.set_visible(False)
        fig.tight_layout()
        files["png"] = f"{stem}.png"
        fig.savefig(files["png"], dpi=110)
        plt.close(fig)
    return files
