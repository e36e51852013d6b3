#!/usr/bin/env python
"""pamix.lyap against scipy and SLICOT (python-control), same matrices, one run.

For each size (number of states) the script builds a lightly damped chain
(``pamix.models.chain_system``, ζ = 0.5 %) and times

* ``pamix.lyap(A, Q)``,
* ``scipy.linalg.solve_continuous_lyapunov(A, -Q)`` (LAPACK Schur + unblocked TRSYL),
* ``control.lyap(A, Q)`` (SLICOT SB03MD through slycot),
* ``scipy.linalg.schur(A)`` alone (LAPACK DGEES: the floor of any Bartels–Stewart solver),

and prints a table with the times, the ratios and the relative residuals
‖AX + XAᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F) of all three answers. Times are the best of
``--repeat`` runs (the peers at the two largest sizes run once unless ``--repeat-slow``).

Usage::

    python benches/lyapunov_vs_peers.py                      # 100 500 1000 2000 states
    python benches/lyapunov_vs_peers.py --sizes 100 500 --repeat 5
    python benches/lyapunov_vs_peers.py --skip-slow          # peers only up to 1000 states
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import scipy
import scipy.linalg as sla

import pamix
from pamix.models import chain_system, random_stable


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    blas = "unknown BLAS"
    try:
        cfg = np.show_config(mode="dicts")  # numpy >= 1.26
        b = cfg["Build Dependencies"]["blas"]
        blas = f"{b.get('name', '?')} {b.get('version', '')}".strip()
    except Exception:  # noqa: BLE001 - informational only
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, numpy {np.__version__} ({blas}), scipy {scipy.__version__}"
    )


def load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def best_of(f: Callable[[], np.ndarray], repeat: int) -> tuple[float, np.ndarray]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    assert out is not None
    return best, out


def rel_residual(A: np.ndarray, X: np.ndarray, Q: np.ndarray) -> float:
    R = A @ X + X @ A.T + Q
    return float(
        np.linalg.norm(R) / (2 * np.linalg.norm(A) * np.linalg.norm(X) + np.linalg.norm(Q))
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[100, 500, 1000, 2000],
        help="numbers of states (even)",
    )
    p.add_argument("--repeat", type=int, default=3, help="runs per solver and size (best is kept)")
    p.add_argument("--repeat-slow", type=int, default=1, help="runs of the peers at sizes >= 1000")
    p.add_argument(
        "--skip-slow", action="store_true", help="skip scipy and SLICOT above 1000 states"
    )
    p.add_argument(
        "--model",
        choices=["chain", "random"],
        default="chain",
        help="lightly damped chain or random_stable",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=0,
        help="threads for every solver (sets OPENBLAS_NUM_THREADS, OMP_NUM_THREADS and "
        "RAYON_NUM_THREADS before numpy loads; 0 = library defaults, i.e. all cores)",
    )
    p.add_argument("--csv", default="bench-results/lyapunov_vs_peers.csv", help="CSV output path")
    args = p.parse_args(argv)
    if args.threads > 0 and os.environ.get("RAYON_NUM_THREADS") != str(args.threads):
        # thread counts are read when the libraries load: set them and start again
        for var in (
            "OPENBLAS_NUM_THREADS",
            "OMP_NUM_THREADS",
            "MKL_NUM_THREADS",
            "RAYON_NUM_THREADS",
        ):
            os.environ[var] = str(args.threads)
        os.execv(sys.executable, [sys.executable, *sys.argv])
    threads = args.threads if args.threads > 0 else os.cpu_count()

    try:
        import control  # python-control; SLICOT SB03MD via slycot

        have_slicot = True
    except ImportError:
        have_slicot = False

    print(f"machine: {machine()}")
    print(
        f"date: {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, model: {args.model}, "
        f"threads per solver: {threads}"
    )
    head = (
        f"{'n':>5} {'pamix s':>9} {'scipy s':>9} {'SLICOT s':>9} {'schur s':>9} "
        f"{'scipy/pm':>8} {'SLICOT/pm':>9} {'pm/schur':>8} {'res pamix':>9} {'res scipy':>9} {'res SLICOT':>10} {'load':>14}"
    )
    print(head)
    rows = []
    for n in args.sizes:
        if args.model == "chain":
            A, Q = chain_system(n // 2, zeta=0.005)
        else:
            A = random_stable(n, seed=n)
            C = np.random.default_rng(n).standard_normal((n, n))
            Q = C @ C.T
        slow = n >= 1000
        if args.skip_slow and n > 1000:
            rp = None
        else:
            rp = args.repeat_slow if slow else args.repeat
        ld0 = load()
        t_pm, X_pm = best_of(lambda A=A, Q=Q: pamix.lyap(A, Q), args.repeat)
        t_sc = t_sl = t_schur = float("nan")
        r_sc = r_sl = float("nan")
        if rp is not None:
            t_schur, _ = best_of(lambda A=A: sla.schur(A, output="real")[0], rp)
            t_sc, X_sc = best_of(lambda A=A, Q=Q: sla.solve_continuous_lyapunov(A, -Q), rp)
            r_sc = rel_residual(A, X_sc, Q)
            if have_slicot:
                t_sl, X_sl = best_of(lambda A=A, Q=Q: control.lyap(A, Q), rp)
                r_sl = rel_residual(A, X_sl, Q)
        r_pm = rel_residual(A, X_pm, Q)
        ld = f"{ld0}->{load().split()[0]}"
        row = dict(
            n=n,
            pamix_s=t_pm,
            scipy_s=t_sc,
            slicot_s=t_sl,
            schur_s=t_schur,
            scipy_over_pamix=t_sc / t_pm,
            slicot_over_pamix=t_sl / t_pm,
            pamix_over_schur=t_pm / t_schur,
            res_pamix=r_pm,
            res_scipy=r_sc,
            res_slicot=r_sl,
            load=ld,
        )
        rows.append(row)
        print(
            f"{n:5d} {t_pm:9.3f} {t_sc:9.3f} {t_sl:9.3f} {t_schur:9.3f} "
            f"{row['scipy_over_pamix']:8.1f} {row['slicot_over_pamix']:9.1f} {row['pamix_over_schur']:8.2f} "
            f"{r_pm:9.1e} {r_sc:9.1e} {r_sl:10.1e} {ld:>14}",
            flush=True,
        )
    out = Path(args.csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        f.write(
            f"# machine: {machine()}\n# date: {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, model: {args.model}, threads: {threads}\n"
        )
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
