"""pamix's redesign pipeline against the numpy + scipy + Clarabel pipeline, side by side.

Each side runs in a fresh subprocess on the same generated problem (so the peak RSS is its
own): ``pamix.redesign`` (the one pipeline, default strategies) and ``tests/reference.py:
reference_redesign`` (X by scipy's solve_continuous_lyapunov in the balanced frame, numpy
Hadamard assembly, numpy.linalg.eigh of the nondimensional ÊᵀÊ, Clarabel on the subspace).
Models:

* ``lumped``: ``pamix.scaling.truss_problem(bays, stories)`` (a planar truss as springs,
  dampers and masses, 3 point actuators at the top), sizes ``BAYSxSTORIES``;
* ``truss`` / ``frame``: ``pamix.generators.fe_tower_problem(stories, kind)`` — SI-unit FE
  towers (aluminium, Rayleigh 2 %), x/y (and torquer) actuators at 3 nodes, member areas
  (truss) or depths (frame) as design variables bounded to [0.5, 2] × their values;
  sizes are storey counts.

It checks U (1e-6 relative), the changes, the feasible dimension and the movable set, and
prints and writes (CSV) the times and the ratio.

Usage::

    python benches/redesign_vs_reference.py --model truss --sizes 100
    python benches/redesign_vs_reference.py --model lumped --sizes 4x8,10x45
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

TESTS = str(Path(__file__).resolve().parents[1] / "tests")

CHILD = r"""
import json, sys, time, resource
import numpy as np
sys.path.insert(0, sys.argv[4])
import pamix
from pamix.generators import fe_tower_problem
from pamix.scaling import truss_problem
from reference import reference_redesign
model, size, side = sys.argv[1], sys.argv[2], sys.argv[3]
if model == "lumped":
    b, st = (int(v) for v in size.split("x"))
    prob = truss_problem(b, st)
else:
    prob = fe_tower_problem(int(size), model)
m = prob["model"]
out = {}
t0 = time.perf_counter()
if side == "pamix":
    r = pamix.redesign(**prob)
    out.update(U=r.U, U0=r.U0, dim=r.feasible_dim, timings=r.timings, g=r.delta.tolist(),
               movable=r.movable, names=r.variables, subspace=r.subspace, products=r.products,
               closed_loop=r.checks["closed_loop_residual"])
else:
    if model == "lumped":
        args = (m.M, m.D, m.K, prob["B"], prob["H"], prob["G"], m.terms, m.kinds, m.values,
                prob["lower"])
        kw = {}
    else:
        tr = m.terms()
        var = prob["variables"]
        args = (m.M, prob["D"], m.K, prob["B"], prob["H"], prob["G"], tr.vectors,
                np.where(tr.kind == "mass", 2, 0), m.design_values(var), prob["lower"])
        kw = {"upper": prob["upper"], "T": m.linking(variable=var)}
    r = reference_redesign(*args, **kw)
    out.update(U=r.U, U0=r.U0, dim=r.null_dim, timings=r.timings, g=r.g.tolist())
out["total"] = time.perf_counter() - t0
out["n_states"] = 2 * m.M.shape[0]
out["n_vars"] = len(out["g"])
out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(out))
"""


def run(model: str, size: str, side: str) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", CHILD, model, size, side, TESTS],
        capture_output=True,
        text=True,
        check=False,
    )
    if p.returncode != 0:
        raise RuntimeError(f"{side} {model} {size} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", choices=("lumped", "truss", "frame"), default="truss")
    ap.add_argument("--sizes", default="100")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args()
    sizes = args.sizes.split(",")
    print(f"# {args.model}; {os.cpu_count()} cpus; pamix.redesign vs numpy/scipy/Clarabel")
    print(
        f"{'states':>6} {'vars':>5} {'d':>3} | {'pamix s':>8} {'ref s':>8} {'ratio':>6} | "
        f"{'rel dU':>8} {'max dg':>8} {'movable':>7} | {'RSS p':>6} {'RSS r':>6}"
    )
    rows, ok = [], True
    for size in sizes:
        p = run(args.model, size, "pamix")
        r = run(args.model, size, "reference")
        du = abs(p["U"] - r["U"]) / abs(r["U0"])
        g_p, g_r = np.array(p["g"]), np.array(r["g"])
        dg = float(np.abs(g_p - g_r).max() / max(np.abs(g_r).max(), 1e-300))
        big = np.abs(g_r) > 1e-9 * np.abs(g_r).max()
        mov = set(p["movable"]) >= {n for n, b in zip(p["names"], big) if b}
        same = du <= 1e-6 and dg <= 1e-5 and p["dim"] == r["dim"] and mov
        ok &= same
        row = {
            "model": args.model,
            "size": size,
            "n_states": p["n_states"],
            "n_vars": p["n_vars"],
            "feasible_dim": p["dim"],
            "ref_dim": r["dim"],
            "pamix_s": p["total"],
            "ref_s": r["total"],
            "ratio": r["total"] / p["total"],
            "rel_dU": du,
            "max_rel_dg": dg,
            "movable_ok": mov,
            "pamix_strategies": f"{p['subspace']}/{p['products']}",
            **{f"pamix_{k}_s": v for k, v in p["timings"].items()},
            **{f"ref_{k}_s": v for k, v in r["timings"].items()},
            "pamix_rss_mb": p["rss_mb"],
            "ref_rss_mb": r["rss_mb"],
        }
        rows.append(row)
        print(
            f"{p['n_states']:>6} {p['n_vars']:>5} {p['dim']:>3} | {p['total']:>8.2f} "
            f"{r['total']:>8.2f} {row['ratio']:>6.1f} | {du:>8.1e} {dg:>8.1e} {str(mov):>7} | "
            f"{p['rss_mb']:>6.0f} {r['rss_mb']:>6.0f}"
        )
        print("   pamix phases: " + ", ".join(f"{k} {v:.2f}" for k, v in p["timings"].items()))
        print("   ref phases:   " + ", ".join(f"{k} {v:.2f}" for k, v in r["timings"].items()))
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {args.csv}")
    print(f"same answer everywhere: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
