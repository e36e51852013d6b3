#!/usr/bin/env python
"""``res.robustness()`` at the sizes of real models: wall time of the whole report and of its
parts (the gain interval, the element-error and the gain-error Monte-Carlo) on the SI space
truss of ``benches/robustness_vs_before.py`` (``generators.space_truss(cells, bays=2)``,
2 · 27 · cells states: 8 cells = 432 states, 37 cells = 1,998 states).

Each case is ``cells:samples``; the errors are ε = 1, 5, 10 % unless ``--errors`` says
otherwise. The parts are timed separately on the redesign's "before" loop (the report runs
each of them twice, before and after); ``--parts`` off times the report only.

Usage::

    python benches/robustness_scale.py --loop noncollocated --cases 8:1000
    python benches/robustness_scale.py --loop noncollocated --cases 37:20 --csv out.csv
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import pamix
from pamix.analysis import robustness as rb

sys.path.insert(0, str(Path(__file__).resolve().parent))
from robustness_vs_before import problem  # noqa: E402


def parts(res: pamix.RedesignResult, samples: int, errors: tuple[float, ...]) -> dict[str, float]:
    """Seconds of the gain interval and of the two Monte-Carlo kinds on the "before" loop,
    with the draws of ``robustness(seed=0)``."""
    el, w, _ = rb._describe(res, "term")
    p = res.plant("original")
    rng = np.random.default_rng(0)
    xi = rng.uniform(-1.0, 1.0, size=(samples, el.n_groups))
    xg = rng.uniform(-1.0, 1.0, (samples,) + p.G.shape)
    A, W = rb._state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
    n = p.M.shape[0]
    Bs = rb.first_order(p.M, p.D, p.K, p.B)[1]
    MB = Bs[n:]
    out = {}
    t = time.perf_counter()
    rb.stability_interval(A, W, "auto", B=Bs, C=p.G @ p.H)
    out["interval s"] = time.perf_counter() - t
    t = time.perf_counter()
    rb._unstable_counts(el, w, xi, errors, p.B, p.G @ p.H, "uniform")
    out["element MC s"] = time.perf_counter() - t
    t = time.perf_counter()
    rb._gain_unstable(A, MB, p.G, p.H, xg, errors)
    out["gain MC s"] = time.perf_counter() - t
    assert A.shape[0] == 2 * n
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loop", choices=["collocated", "noncollocated"], default="noncollocated")
    ap.add_argument("--cases", nargs="+", default=["8:1000"], help="cells:samples")
    ap.add_argument("--errors", type=float, nargs="+", default=[0.01, 0.05, 0.10])
    ap.add_argument("--no-parts", action="store_true", help="time the whole report only")
    ap.add_argument("--table", action="store_true", help="print each report's table")
    ap.add_argument("--csv", type=Path, help="write the rows to this CSV file")
    args = ap.parse_args()
    warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
    errors = tuple(args.errors)
    rows = []
    print(f"loop {args.loop}, errors {errors}, load {os.getloadavg()[0]:.1f}", flush=True)
    for case in args.cases:
        cells, samples = (int(v) for v in case.split(":"))
        res = pamix.redesign(**problem(cells, args.loop))
        n = 2 * res.plant("original").M.shape[0]
        row: dict[str, float | int | str] = {"states": n, "samples": samples}
        if not args.no_parts:
            row.update(parts(res, samples, errors))
        t = time.perf_counter()
        rep = res.robustness(seed=0, samples=samples, errors=errors)
        row["robustness s"] = time.perf_counter() - t
        row["margins"] = f"{rep.before.gain_margin:.6g} / {rep.after.gain_margin:.6g}"
        row["load"] = round(os.getloadavg()[0], 1)
        rows.append(row)
        print(
            "  ".join(
                f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()
            ),
            flush=True,
        )
        if args.table:
            print(rep.table(), flush=True)
    if args.csv is not None:
        with args.csv.open("w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
