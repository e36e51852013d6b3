"""The scaling study behind ``pamix scaling``: the exact redesign on generated truss towers.

Each size builds :func:`truss_problem` (a planar truss as a lumped model with point
actuators) and runs ``pamix.redesign`` on it — the one pipeline, which takes its
large-problem strategies (structured feasible subspace, matrix-free reduced QP) above
``pamix.redesign_defaults()["dispatch_terms"]`` terms. Rows record the seconds per phase of
the pipeline (``RedesignResult.timings``), the checks and the peak memory.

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
import resource
import time
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "truss_problem",
    "sweep",
    "fit_exponents",
    "peak_rss_mb",
    "PHASES",
]

PHASES = ("ideal_loop", "rows", "subspace", "reduce", "qp", "check")


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (Linux ``ru_maxrss`` is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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


def sweep(sizes: list[tuple[int, int]], progress: bool = True) -> list[dict[str, Any]]:
    """Run ``pamix.redesign`` on ``truss_problem(bays, stories)`` for each size.

    Returns one row per size: n_states, n_terms, null_dim, U0, U, seconds per phase, total,
    checks, peak RSS (MiB, of the whole process so far).
    """
    from ..progress import bar
    from ..redesign import redesign

    rows: list[dict[str, Any]] = []
    pb = bar(total=len(sizes), desc="scaling", disable=None if progress else True)
    for b, st in sizes:
        pb.set_postfix_str(f"truss {b}x{st}")
        prob = truss_problem(b, st)
        t0 = time.perf_counter()
        res = redesign(**prob)
        wall = time.perf_counter() - t0
        row: dict[str, Any] = {
            "bays": b,
            "stories": st,
            "n_states": 2 * prob["model"].n_q,
            "n_terms": res.delta.size,
            "null_dim": res.feasible_dim,
            "U0": res.U0,
            "U": res.U,
            "reduction": res.reduction,
            **{p: res.timings.get(p, 0.0) for p in PHASES},
            "total": wall,
            "closed_loop_residual": res.checks["closed_loop_residual"],
            "qp_iterations": res.iterations,
            "peak_rss_mb": peak_rss_mb(),
        }
        rows.append(row)
        pb.update(1)
        del prob, res
    pb.close()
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
