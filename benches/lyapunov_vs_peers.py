#!/usr/bin/env python
"""pamix.lyap and pamix.schur against LAPACK, scipy and SLICOT: same matrices, one run.

For each size (number of states) the script builds a lightly damped chain
(``pamix.models.chain_system``, ζ = 0.5 %) and times, in one process,

* ``pamix.lyap(A, Q)`` (Bartels–Stewart on pamix's own Schur form),
* ``pamix.schur(A)`` alone (Hessenberg + multishift QR with AED, on faer),
* ``scipy.linalg.schur(A)`` alone (LAPACK DGEES on OpenBLAS: the floor of any
  Bartels–Stewart solver built on LAPACK),
* ``scipy.linalg.solve_continuous_lyapunov(A, -Q)`` (LAPACK Schur + unblocked TRSYL),
* ``control.lyap(A, Q)`` (SLICOT SB03MD through slycot).

The three fast ones run interleaved (pamix Schur, LAPACK Schur, pamix lyap, again …) and
the best of ``--repeat`` is kept, so that a change of the machine's load hits all three; the
two slow peers run ``--repeat-slow`` times. The table gives the times, the ratios and the
relative residuals ‖AX + XAᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F); ``--plot`` draws time
against states on log–log axes.

Usage::

    python benches/lyapunov_vs_peers.py                       # 500 1000 2000 4000 states
    python benches/lyapunov_vs_peers.py --sizes 500 1000 --repeat 5
    python benches/lyapunov_vs_peers.py --peers-max 2000      # scipy/SLICOT up to 2000 only
    python benches/lyapunov_vs_peers.py --plot bench-results/lyapunov_vs_peers.png
"""

from __future__ import annotations

import argparse
import csv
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
        default=[500, 1000, 2000, 4000],
        help="numbers of states (even)",
    )
    p.add_argument("--repeat", type=int, default=3, help="interleaved runs of the fast three")
    p.add_argument("--repeat-slow", type=int, default=1, help="runs of scipy and SLICOT")
    p.add_argument(
        "--peers-max",
        type=int,
        default=10**9,
        help="run scipy and SLICOT only up to this many states (they take minutes at 4000)",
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
    p.add_argument("--plot", default="", help="PNG of time against states (log-log)")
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
        import slycot  # noqa: F401

        have_slicot = True
    except ImportError:
        have_slicot = False

    print(f"machine: {machine()}")
    print(f"model: {args.model}, threads per solver: {threads}")
    head = (
        f"{'n':>5} {'pamix lyap':>10} {'pamix schur':>11} {'LAPACK schur':>12} {'scipy lyap':>10} "
        f"{'SLICOT lyap':>11} {'lyap/LAPACK schur':>17} {'schur/LAPACK':>12} {'scipy/pamix':>11} "
        f"{'SLICOT/pamix':>12} {'res pamix':>9} {'res scipy':>9} {'res SLICOT':>10} {'load':>10}"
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
        ld0 = load()
        t_ps = t_ls = t_pm = float("inf")
        X_pm = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            pamix.schur(A)
            t_ps = min(t_ps, time.perf_counter() - t0)
            t0 = time.perf_counter()
            sla.schur(A, output="real")
            t_ls = min(t_ls, time.perf_counter() - t0)
            t0 = time.perf_counter()
            X_pm = pamix.lyap(A, Q)
            t_pm = min(t_pm, time.perf_counter() - t0)
        assert X_pm is not None
        t_sc = t_sl = float("nan")
        r_sc = r_sl = float("nan")
        if n <= args.peers_max:
            t_sc, X_sc = best_of(
                lambda A=A, Q=Q: sla.solve_continuous_lyapunov(A, -Q), args.repeat_slow
            )
            r_sc = rel_residual(A, X_sc, Q)
            if have_slicot:
                t_sl, X_sl = best_of(lambda A=A, Q=Q: control.lyap(A, Q), args.repeat_slow)
                r_sl = rel_residual(A, X_sl, Q)
        r_pm = rel_residual(A, X_pm, Q)
        ld = f"{ld0.split()[0]}->{load().split()[0]}"
        row = dict(
            n=n,
            pamix_lyap_s=t_pm,
            pamix_schur_s=t_ps,
            lapack_schur_s=t_ls,
            scipy_lyap_s=t_sc,
            slicot_lyap_s=t_sl,
            lyap_over_lapack_schur=t_pm / t_ls,
            schur_over_lapack_schur=t_ps / t_ls,
            scipy_over_pamix=t_sc / t_pm,
            slicot_over_pamix=t_sl / t_pm,
            res_pamix=r_pm,
            res_scipy=r_sc,
            res_slicot=r_sl,
            load=ld,
        )
        rows.append(row)
        print(
            f"{n:5d} {t_pm:10.3f} {t_ps:11.3f} {t_ls:12.3f} {t_sc:10.3f} {t_sl:11.3f} "
            f"{row['lyap_over_lapack_schur']:17.2f} {row['schur_over_lapack_schur']:12.2f} "
            f"{row['scipy_over_pamix']:11.1f} {row['slicot_over_pamix']:12.1f} "
            f"{r_pm:9.1e} {r_sc:9.1e} {r_sl:10.1e} {ld:>10}",
            flush=True,
        )
    out = Path(args.csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        f.write(f"# machine: {machine()}\n# model: {args.model}, threads: {threads}\n")
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}")
    if args.plot:
        plot(rows, args.plot, f"{args.model}, {threads} threads; {machine()}")
        print(f"wrote {args.plot}")
    return 0


def plot(rows: list[dict], path: str, subtitle: str) -> None:
    """Time against states, log–log, one line per solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = np.array([r["n"] for r in rows], dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for key, label, style in [
        ("pamix_lyap_s", "pamix.lyap", "o-"),
        ("pamix_schur_s", "pamix.schur alone", "s-"),
        ("lapack_schur_s", "LAPACK dgees alone (scipy.linalg.schur)", "s--"),
        ("scipy_lyap_s", "scipy solve_continuous_lyapunov", "^:"),
        ("slicot_lyap_s", "SLICOT SB03MD (control.lyap)", "v:"),
    ]:
        t = np.array([r[key] for r in rows], dtype=float)
        ok = np.isfinite(t)
        if ok.any():
            ax.loglog(ns[ok], t[ok], style, label=label)
    ax.set_xlabel("states n")
    ax.set_ylabel("seconds (best of the runs)")
    ax.set_title("Lyapunov A X + X Aᵀ + Q = 0, lightly damped chain", fontsize=10)
    ax.text(0.01, -0.16, subtitle, transform=ax.transAxes, fontsize=6)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
