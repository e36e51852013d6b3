#!/usr/bin/env python
"""pamix.control.lqr against scipy.linalg.solve_continuous_are, same matrices, one run.

For each size (number of states) the script builds a damped chain
(``pamix.models.chain_system``, ζ = 2 %) with ``--inputs`` force inputs spread along it,
Q = I and R = I, and times

* ``pamix.control.lqr(A, B, Q, R)`` (Hamiltonian sign function, then Newton–Kleinman),
* with ``--newton`` also ``lqr(..., method="newton")`` (Newton–Kleinman from K₀ = 0),
* ``scipy.linalg.solve_continuous_are(A, B, Q, R)`` (ordered QZ of the 2n × 2n pencil),
  or with ``--peer lyap`` one ``pamix.lyap(Aᵀ, Q)`` of the same size (the ratio is then
  lyap / lqr),

(or, with ``--model truss``, a finite-element truss tower: ‖A‖ ~ 1e8, Q = diag(K, M)),
and prints the times (steps: sign-function + Newton), the ratio scipy/pamix, the relative gain difference ‖K_pamix − K_scipy‖_F /
‖K_scipy‖_F and both relative CARE residuals. With ``--repeat k`` pamix and the peer run
k times each, alternately, and the best of each is kept (on a shared machine the speed
drifts between the two measurements of one pass). Results go to a CSV.

Usage::

    python benches/lqr_vs_scipy.py                     # 200 400 800 states
    python benches/lqr_vs_scipy.py --sizes 200 --inputs 2
    python benches/lqr_vs_scipy.py --sizes 2000 --peer lyap --repeat 3
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

import pamix
import pamix.control as pc
from pamix.models import chain_system

HERE = Path(__file__).resolve().parent


def care_residual(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray
) -> float:
    """‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / (2‖A‖_F‖P‖_F + ‖PBR⁻¹BᵀP‖_F + ‖Q‖_F)."""
    quad = P @ B @ np.linalg.solve(R, B.T @ P)
    res = A.T @ P + P @ A - quad + Q
    den = 2 * np.linalg.norm(A) * np.linalg.norm(P) + np.linalg.norm(quad) + np.linalg.norm(Q)
    return float(np.linalg.norm(res) / den)


def problem(states: int, inputs: int, zeta: float) -> tuple[np.ndarray, ...]:
    """(A, B, Q, R): chain of states/2 masses, force inputs at evenly spaced masses, Q = R = I."""
    m = states // 2
    A, Xw = chain_system(m, zeta=zeta, seed=states)
    inv_mass = np.sqrt(np.diag(Xw)[m:])  # Xw = [0; M⁻¹][0; M⁻¹]ᵀ
    B = np.zeros((states, inputs))
    for j, i in enumerate(np.linspace(0, m - 1, inputs).round().astype(int)):
        B[m + i, j] = inv_mass[i]  # a force on mass i
    return A, B, np.eye(states), np.eye(inputs)


def truss_problem(states: int, inputs: int, zeta: float) -> tuple[np.ndarray, ...]:
    """(A, B, Q, R): a 3-bay planar truss tower (aluminium bars, 1 cm², 1 m panels) with about
    ``states`` states, modal damping ``zeta``, point forces at the top nodes (x then y), an
    energy weight Q = diag(K, M) and R = 1e-6·I (N⁻²: forces of order 1 kN)."""
    import pamix.fem as fem
    from pamix.generators import planar_truss, point_actuators

    stories = max(1, round(states / 16))  # 4 nodes a storey, 2 DOFs each, 2 states a DOF
    g = planar_truss(3, stories)
    t = fem.Truss(g.nodes, g.members, fixed=g.fixed, E=7e10, rho=2700.0, A=1e-4)
    D = t.damping(zeta, method="modal")
    top = np.flatnonzero(g.nodes[:, 1] == g.nodes[:, 1].max())
    places = [(int(nd), 0) for nd in top] + [(int(nd), 1) for nd in top]
    A, B = pc.state_space(t.M, D, t.K, point_actuators(t, places[:inputs]))
    Q = np.diag(np.concatenate([np.diag(t.K), np.diag(t.M)]))
    return A, B, Q, 1e-6 * np.eye(B.shape[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 400, 800])
    ap.add_argument("--inputs", type=int, default=4)
    ap.add_argument("--zeta", type=float, default=0.02)
    ap.add_argument("--newton", action="store_true", help="also time method='newton'")
    ap.add_argument(
        "--model",
        choices=["chain", "truss"],
        default="chain",
        help="damped chain (default) or a finite-element truss tower",
    )
    ap.add_argument(
        "--peer",
        choices=["scipy", "lyap"],
        default="scipy",
        help="scipy's CARE (default), or one pamix.lyap(A, Q) of the same size",
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="time pamix and the peer this many times, alternately, and keep the best of each",
    )
    ap.add_argument(
        "--csv",
        type=Path,
        default=HERE.parent / "bench-results" / "lqr_vs_scipy.csv",
        help="CSV output (default bench-results/, untracked; benches/results/ holds the "
        "measurements the docs quote)",
    )
    args = ap.parse_args()
    rows = []
    print(
        f"{'states':>6} {'pamix s':>8} {'steps':>7} {'newton s':>8} {'steps':>5} "
        f"{args.peer + ' s':>8} {'ratio':>6} {'ΔK rel':>8} {'res pamix':>9} {'res peer':>9} "
        "stability"
    )
    for n in args.sizes:
        make = truss_problem if args.model == "truss" else problem
        A, B, Q, R = make(n, args.inputs, args.zeta)
        n = A.shape[0]
        tp = ts = float("inf")
        tn, nn = float("nan"), 0
        for rep in range(max(1, args.repeat)):
            t = time.perf_counter()
            r = pc.lqr(A, B, Q, R)
            tp = min(tp, time.perf_counter() - t)
            if args.newton and rep == 0:
                t = time.perf_counter()
                try:
                    rn = pc.lqr(A, B, Q, R, method="newton")
                    tn, nn = time.perf_counter() - t, rn.iterations
                except pamix.PamixError as e:  # Newton–Kleinman from 0 can fail (cheap control)
                    print(f"   method='newton' failed: {e}", flush=True)
            if args.peer == "lyap":
                t = time.perf_counter()
                pamix.lyap(A.T, Q)
                ts = min(ts, time.perf_counter() - t)
                P, dk = r.P, float("nan")
            else:
                t = time.perf_counter()
                P = sla.solve_continuous_are(A, B, Q, R)
                ts = min(ts, time.perf_counter() - t)
                K = np.linalg.solve(R, B.T @ P)
                dk = float(np.linalg.norm(r.K - K) / np.linalg.norm(K))
        row = dict(
            model=args.model,
            states=n,
            inputs=args.inputs,
            zeta=args.zeta,
            pamix_s=tp,
            sign_steps=r.sign_iterations,
            newton_steps=r.iterations,
            stability=r.stability,
            newton_only_s=tn,
            newton_only_steps=nn,
            peer=args.peer,
            peer_s=ts,
            repeat=max(1, args.repeat),
            ratio=ts / tp,
            gain_rel_diff=dk,
            residual_pamix=care_residual(A, B, Q, R, r.P),
            residual_peer=care_residual(A, B, Q, R, P) if args.peer == "scipy" else float("nan"),
        )
        rows.append(row)
        steps = f"{r.sign_iterations}+{r.iterations}"
        print(
            f"{n:>6} {tp:>8.2f} {steps:>7} {tn:>8.2f} {nn:>5} {ts:>8.2f} {ts / tp:>6.1f} "
            f"{dk:>8.1e} {row['residual_pamix']:>9.1e} {row['residual_peer']:>9.1e} "
            f"{r.stability}",
            flush=True,
        )
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    with args.csv.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
