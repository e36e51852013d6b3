#!/usr/bin/env python3
"""Interleaved timing: own Schur/Lyapunov (Rust, faer 0.24) vs LAPACK (scipy) on the same
matrices, in one run. Usage:
    python3 bench/compare.py --sizes 500 1000 2000 --kinds structural chain --reps 3
Matrices are written as raw column-major f64 to --dir; the Rust binary times itself
(excluding process start and file reading); LAPACK is timed in this process.
"""

import argparse
import json
import os
import subprocess
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "2")
os.environ.setdefault("OMP_NUM_THREADS", "2")
os.environ.setdefault("RAYON_NUM_THREADS", "2")
import numpy as np
import scipy
import scipy.linalg as sla

HERE = os.path.dirname(os.path.abspath(__file__))
BIN = os.path.join(HERE, "..", "target", "release", "bench")


clock = time.perf_counter


def load():
    return open("/proc/loadavg").read().split()[:3]


def chain_system(n, zeta=0.005, seed=0):
    """pamix.models.chain_system (same formula): fixed–free chain, modal damping ζ."""
    rng = np.random.default_rng(seed)
    m = 1.0 + rng.random(n)
    k = 1.0 + rng.random(n)
    K = np.diag(k + np.append(k[1:], 0.0)) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    M = np.diag(m)
    mi = 1.0 / np.sqrt(m)
    w2, V = np.linalg.eigh(mi[:, None] * K * mi[None, :])
    Phi = mi[:, None] * V
    D = M @ Phi @ np.diag(2.0 * zeta * np.sqrt(w2)) @ Phi.T @ M
    D = 0.5 * (D + D.T)
    Minv = np.diag(1.0 / m)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])
    Bs = np.vstack([np.zeros((n, n)), np.diag(1.0 / m)])
    return A, Bs @ Bs.T


def files(d, kind, n):
    return f"{d}/A_{kind}_{n}.f64", f"{d}/Q_{kind}_{n}.f64"


def make(d, kind, n):
    fa, fq = files(d, kind, n)
    if not os.path.exists(fa):
        if kind == "chain":
            A, Q = chain_system(n // 2)
            np.asfortranarray(A).T.tofile(fa)  # column-major
            np.asfortranarray(Q).T.tofile(fq)
        else:
            subprocess.run([BIN, "gen", kind, str(n), "1", d], check=True)
    A = np.fromfile(fa).reshape(n, n, order="F")
    Q = np.fromfile(fq).reshape(n, n, order="F")
    return A, Q


def rust_time(fa, fq, lyap=True):
    env = dict(os.environ)
    if not lyap:
        env["NO_LYAP"] = "1"
    out = subprocess.run(
        [BIN, "time", fa, fq, "1"], check=True, capture_output=True, text=True, env=env
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def resid(A, X, Q):
    R = A @ X + X @ A.T + Q
    return np.linalg.norm(R) / (2 * np.linalg.norm(A) * np.linalg.norm(X) + np.linalg.norm(Q))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000])
    ap.add_argument("--kinds", nargs="+", default=["structural", "chain"])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--scipy-lyap-max", type=int, default=2000)
    ap.add_argument("--dir", default="/tmp/sp")
    ap.add_argument("--gemm", action="store_true")
    ap.add_argument(
        "--cpu",
        action="store_true",
        help="single-thread CPU-time comparison (robust to machine load): run with OPENBLAS_NUM_THREADS=1 BENCH_THREADS=1",
    )
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    global clock
    clock = time.process_time if a.cpu else time.perf_counter
    if a.cpu:
        assert (
            os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ.get("BENCH_THREADS") == "1"
        ), "set OPENBLAS_NUM_THREADS=1 BENCH_THREADS=1"
        os.environ["CPU_TIMERS"] = "1"
        print(
            "mode: single thread, CPU time (process_time for LAPACK/scipy, thread CPU time for Rust)"
        )
    print(
        f"numpy {np.__version__}, scipy {scipy.__version__}, threads: OpenBLAS {os.environ['OPENBLAS_NUM_THREADS']}, rayon {os.environ['RAYON_NUM_THREADS']}"
    )
    if a.gemm:
        n = 2000
        rng = np.random.default_rng(0)
        x, y = rng.random((n, n)), rng.random((n, n))
        bn, bf = 1e9, 1e9
        for _ in range(3):
            t = time.perf_counter()
            x @ y
            bn = min(bn, time.perf_counter() - t)
            r = json.loads(
                subprocess.run(
                    [BIN, "gemm", str(n), "1"], check=True, capture_output=True, text=True
                ).stdout
            )
            bf = min(bf, r["gemm_s"])
        print(
            f"GEMM n=2000 best of 3 interleaved: numpy/OpenBLAS {2 * n**3 / bn / 1e9:.1f} GFlop/s, faer 0.24 {2 * n**3 / bf / 1e9:.1f} GFlop/s  (load {load()})"
        )
    rows = []
    for kind in a.kinds:
        for n in a.sizes:
            A, Q = make(a.dir, kind, n)
            fa, fq = files(a.dir, kind, n)
            l0 = load()
            best_l, best_r, best_rl = 1e9, None, None
            for _rep in range(a.reps):
                r = rust_time(fa, fq)
                if a.cpu:
                    r["schur"], r["lyap"] = r["cpu"], r["lyap_cpu"]
                if best_r is None or r["schur"] < best_r["schur"]:
                    best_r = r
                if best_rl is None or r["lyap"] < best_rl["lyap"]:
                    best_rl = r
                t = clock()
                T, Z = sla.schur(A)
                tl = clock() - t
                best_l = min(best_l, tl)
            sc = None
            if n <= a.scipy_lyap_max:
                t = clock()
                X = sla.solve_continuous_lyapunov(A, -Q)
                sc = clock() - t
                sres = resid(A, X, Q)
            rows.append(
                dict(
                    kind=kind,
                    n=n,
                    lapack=best_l,
                    mine=best_r,
                    mine_l=best_rl,
                    scipy=sc,
                    sres=sres if sc else None,
                    load=(l0, load()),
                )
            )
            r, rl = best_r, best_rl
            print(
                f"{kind:10s} n={n:5d}  LAPACK schur {best_l:7.3f}  own schur {r['schur']:7.3f} (x{r['schur'] / best_l:4.2f})"
                f"  own lyap {rl['lyap']:7.3f} (x{rl['lyap'] / best_l:4.2f} of LAPACK schur)"
                + (f"  scipy lyap {sc:7.2f} ({sc / rl['lyap']:5.1f}x slower)" if sc else "")
                + f"  res {rl['residual']:.1e}  load {l0}->{load()}",
                flush=True,
            )
            print(
                f"           phases (best schur run): hess {r['hess']:.3f} (form Z {r['form_z']:.3f})  qr {r['qr']:.3f} ="
                f" sweep local {r['sweep_local']:.3f} + sweep gemm {r['sweep_gemm']:.3f} + aed local {r['aed_local']:.3f}"
                f" + aed gemm {r['aed_gemm']:.3f} + small {r['small']:.3f};  top sweeps {r['top_sweeps']} shifts {r['top_shifts']}"
                f" aeds {r['top_aeds']} aed-deflated {r['top_aed_defl']};  lyap: C {rl['transform']:.3f} solve {rl['solve']:.3f} X {rl['back']:.3f}",
                flush=True,
            )
    print()
    print(
        "| kind | n | LAPACK Schur (s) | own Schur (s) | own/LAPACK Schur | own Lyapunov (s) | own Lyap / LAPACK Schur | scipy Lyap (s) | scipy / own Lyap | residual own (scipy) | load before→after |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for w in rows:
        r, rl = w["mine"], w["mine_l"]
        sc = f"{w['scipy']:.2f}" if w["scipy"] else "–"
        ratio = f"{w['scipy'] / rl['lyap']:.1f}" if w["scipy"] else "–"
        sres = f" ({w['sres']:.0e})" if w["sres"] else ""
        print(
            f"| {w['kind']} | {w['n']} | {w['lapack']:.3f} | {r['schur']:.3f} | {r['schur'] / w['lapack']:.2f} | {rl['lyap']:.3f} | {rl['lyap'] / w['lapack']:.2f} | {sc} | {ratio} | {rl['residual']:.0e}{sres} | {' '.join(w['load'][0])} → {' '.join(w['load'][1])} |"
        )


if __name__ == "__main__":
    main()
