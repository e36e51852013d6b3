"""An LQG redesign against a static redesign of the same plant, in the same run.

    python benches/controller_vs_static.py                  # 100 storeys: 800 states
    python benches/controller_vs_static.py --stories 50 --repeat 3 --out /tmp/ctl.json

The plant: ``generators.planar_truss(1, stories)`` in SI units (aluminium, E = 70e9 Pa,
A = 1e-4 m², massless members, 50 kg at each joint), Rayleigh damping 2 % on the first and
last modes (fixed), actuators in x and y at the two first-floor joints (4 forces), and
displacement and velocity sensors at the same four DOFs (8 measurements); the members'
areas are the design variables, bounded to [0.5, 2] × their values. 100 storeys give 400
coordinates, 800 states and 500 members.

The two redesigns share B, H, the variables and the bounds; only the controller differs:

* static: the collocated PD gain u = −k_p y_q − k_d y_v (k_p = 2·10⁵ N/m, k_d = 2·10³ N s/m);
* LQG: :func:`pamix.control.lqg` on the same sensors (Q = blkdiag(K, M), R = 10⁻⁶ I,
  W = 100·[0; M⁻¹][0; M⁻¹]ᵀ, V = diag((10⁻⁶ m)², (10⁻⁴ m/s)²)), a full-order observer:
  800 controller states, so the redesign works on a 1,600-state augmented loop.

* LQG, general solve: the same controller in other state coordinates (xc → T xc with a
  diagonal T from 10⁻² to 10²), the same loop, which is then not recognised as an observer
  (the augmented Lyapunov equation is solved by one Schur form of order 1,600 instead of
  two of order 800).

They run interleaved (static, LQG, LQG general, static, ...) ``--repeat`` times each in one
process;
the best time of each and their ratio are reported with the pipeline's phases, the machine's
load (``os.getloadavg``) before and after, and each answer's self-check. The LQG controller's
design (two Riccati equations) is timed separately and not counted in the redesign.

``--memory`` instead runs one static and one LQG redesign, each in a fresh process, and
prints its peak resident memory (sampled every 10 ms) above the resident memory before it
(the plant and the controller built), also in doubles per squared loop order (n² for the static loop, (2n)²
for the augmented one).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
import warnings

import numpy as np
import scipy.linalg as sla

import pamix
from pamix.control import lqg, state_space
from pamix.generators import planar_truss, point_actuators


def plant(stories: int) -> dict:
    geo = planar_truss(1, stories)
    t = pamix.fem.Truss(
        geo.nodes,
        geo.members,
        E=70e9,
        rho=0.0,
        A=1e-4,
        fixed=geo.fixed,
        node_masses={i: 50.0 for i in range(2, len(geo.nodes))},
    )
    D = t.damping(0.02, modes=(0, -1))
    B = point_actuators(t, [(2, 0), (2, 1), (3, 0), (3, 1)])
    Z = np.zeros_like(B.T)
    H = np.block([[B.T, Z], [Z, B.T]])
    return {"model": t, "D": D, "B": B, "H": H}


def controllers(p: dict) -> tuple[np.ndarray, object, float]:
    t, D, B, H = p["model"], p["D"], p["B"], p["H"]
    G = -np.hstack([2e5 * np.eye(4), 2e3 * np.eye(4)])
    A, Bs = state_space(t.M, D, t.K, B)
    nq = t.n_dofs
    Bw = np.vstack([np.zeros((nq, nq)), np.linalg.inv(t.M)])
    t0 = time.perf_counter()
    C = lqg(
        A,
        Bs,
        H,
        sla.block_diag(t.K, t.M),
        1e-6 * np.eye(4),
        1e2 * Bw @ Bw.T,
        np.diag([1e-12] * 4 + [1e-8] * 4),
    )
    return G, C, time.perf_counter() - t0


def solve(p: dict, **ctrl: object) -> tuple[pamix.RedesignResult, float]:
    t = p["model"]
    x0 = t.design_values("area")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
        res = pamix.redesign(
            t,
            B=p["B"],
            H=p["H"],
            D=p["D"],
            variables="area",
            lower=0.5 * x0,
            upper=2.0 * x0,
            **ctrl,
        )
    return res, time.perf_counter() - t0


def peak_child(stories: int, kind: str) -> None:
    """One redesign of ``kind`` in this (fresh) process: its peak resident memory (sampled
    every 10 ms) above the resident memory before it (plant and controller built), as JSON
    on stdout."""
    from pamix.studies.scaling import MemorySampler, current_rss_mb

    p = plant(stories)
    G, C, _ = controllers(p)
    kw = {"G": G} if kind == "static" else {"controller": C}
    gc.collect()
    base = current_rss_mb()
    with MemorySampler(0.01) as mem:
        res, sec = solve(p, **kw)
    peak = mem.peak()
    n = 2 * p["model"].n_dofs + (C.n_states if kind == "lqg" else 0)
    print(
        json.dumps(
            {
                "kind": kind,
                "loop_states": n,
                "time_s": round(sec, 2),
                "above_mib": round(peak - base),
                "n2_doubles": round((peak - base) * 2**20 / 8 / n**2, 2),
                "check": bool(res.check(raise_on_failure=False)),
            }
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stories", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--memory",
        action="store_true",
        help="instead: the peak RSS of one static and one LQG redesign, each in a fresh process",
    )
    ap.add_argument("--child", choices=("static", "lqg"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        peak_child(a.stories, a.child)
        return
    if a.memory:
        for kind in ("static", "lqg"):
            run = subprocess.run(
                [sys.executable, __file__, "--stories", str(a.stories), "--child", kind],
                capture_output=True,
                text=True,
                check=True,
            )
            print(run.stdout.strip().splitlines()[-1], flush=True)
        return
    p = plant(a.stories)
    G, C, t_lqg = controllers(p)
    load0 = os.getloadavg()
    runs: dict[str, list[float]] = {"static": [], "lqg": [], "lqg_general": []}
    last: dict[str, pamix.RedesignResult] = {}
    T = np.diag(np.logspace(-2, 2, C.n_states))
    Ti = np.diag(1.0 / np.diag(T))
    C2 = (T @ C.A @ Ti, T @ C.B, C.C @ Ti, C.D)
    kinds = (("static", {"G": G}), ("lqg", {"controller": C}), ("lqg_general", {"controller": C2}))
    for _ in range(a.repeat):
        for kind, kw in kinds:
            res, sec = solve(p, **kw)
            runs[kind].append(sec)
            last[kind] = res
    load1 = os.getloadavg()
    n = 2 * p["model"].n_dofs
    rec = {
        "states": n,
        "controller_states": C.n_states,
        "augmented_states": n + C.n_states,
        "members": int(len(p["model"].members)),
        "lqg_design_s": round(t_lqg, 3),
        "load_before": [round(x, 2) for x in load0],
        "load_after": [round(x, 2) for x in load1],
    }
    for kind in runs:
        r = last[kind]
        rec[kind] = {
            "lyapunov": r.lyapunov,
            "best_s": round(min(runs[kind]), 3),
            "all_s": [round(x, 3) for x in runs[kind]],
            "phases_s": {k: round(v, 3) for k, v in r.timings.items()},
            "feasible_dim": r.feasible_dim,
            "U0": r.U0,
            "U": r.U,
            "reduction": r.reduction,
            "check": bool(r.check(raise_on_failure=False)),
        }
    rec["ratio"] = round(rec["lqg"]["best_s"] / rec["static"]["best_s"], 2)
    rec["ratio_general"] = round(rec["lqg_general"]["best_s"] / rec["static"]["best_s"], 2)
    print(json.dumps(rec, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rec, f, indent=1)


if __name__ == "__main__":
    main()
