"""pamix's exact redesign at scale against the numpy + scipy + Clarabel pipeline, side by side.

For each generated planar truss tower (point actuators at the top, full-state feedback, lower
bounds at half the current values) this runs ``pamix.scaling.redesign_large`` and
``tests/reference.py: reference_redesign`` (X by scipy's solve_continuous_lyapunov, Hadamard
assembly by numpy, null space by numpy.linalg.eigh of EᵀE, QP by Clarabel) on the same inputs,
checks they give the same U to 1e-7 relative (and the same null-space dimension), and prints
and writes (CSV) the per-phase times and ratios. The peak RSS of each side is measured in a
fresh subprocess.

Usage::

    python benches/redesign_vs_reference.py [--sizes 4x8,10x45] [--csv redesign_vs_reference.csv]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time

import numpy as np

CHILD = r"""
import json, sys, time, resource
import numpy as np
from pamix.scaling import truss_problem, redesign_large
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import reference_redesign  # noqa: E402
b, st, side = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
prob = truss_problem(b, st)
out = {}
t0 = time.perf_counter()
if side == "pamix":
    r = redesign_large(**prob)
    out.update(U=r.U, U0=r.U0, dim=r.null["dim"], timings=r.timings, g=r.delta.tolist(),
               closed_loop=r.checks["closed_loop_residual"])
else:
    terms = np.hstack([prob["Bk"], prob["Bd"], prob["Bm"]])
    kinds = np.concatenate([np.full(prob[k].shape[1], i) for i, k in enumerate(("Bk", "Bd", "Bm"))])
    s = np.concatenate([prob["k"], prob["d"], prob["m"]])
    M = prob["Bm"] @ np.diag(prob["m"]) @ prob["Bm"].T
    D = prob["Bd"] @ np.diag(prob["d"]) @ prob["Bd"].T
    K = prob["Bk"] @ np.diag(prob["k"]) @ prob["Bk"].T
    r = reference_redesign(M, D, K, prob["B"], prob["H"], prob["G"], terms, kinds, s, prob["lower"])
    out.update(U=r.U, U0=r.U0, dim=r.null_dim, timings=r.timings, g=r.g.tolist())
out["total"] = time.perf_counter() - t0
out["n_states"] = 2 * prob["Bk"].shape[0]
out["n_terms"] = int(sum(prob[k].shape[1] for k in ("Bk", "Bd", "Bm")))
out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(out))
"""


def run(b: int, st: int, side: str) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", CHILD, str(b), str(st), side],
        capture_output=True,
        text=True,
        check=False,
    )
    if p.returncode != 0:
        raise RuntimeError(f"{side} {b}x{st} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="4x8,6x20,10x45")
    ap.add_argument("--csv", default="redesign_vs_reference.csv")
    args = ap.parse_args()
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    load = os.getloadavg()
    print(f"# load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {os.cpu_count()} cpus")
    rows = []
    head = (
        f"{'states':>6} {'terms':>6} {'d':>3} | {'pamix s':>8} {'ref s':>8} {'ratio':>6} | "
        f"{'lyap':>6} {'asm+N':>6} {'ref lyap':>8} {'ref asm':>8} {'ref eigh':>8} | "
        f"{'rel dU':>8} {'RSS p':>7} {'RSS r':>7}"
    )
    print(head)
    ok = True
    for i, (b, st) in enumerate(sizes):
        sys.stderr.write(f"[{i + 1}/{len(sizes)}] truss {b}x{st}: pamix ...")
        sys.stderr.flush()
        t0 = time.perf_counter()
        p = run(b, st, "pamix")
        sys.stderr.write(f" {time.perf_counter() - t0:.1f} s, reference ...")
        sys.stderr.flush()
        t0 = time.perf_counter()
        r = run(b, st, "reference")
        sys.stderr.write(f" {time.perf_counter() - t0:.1f} s\n")
        du = abs(p["U"] - r["U"]) / abs(r["U"])
        same = du <= 1e-7 and p["dim"] == r["dim"]
        ok &= same
        pt, rt = p["timings"], r["timings"]
        row = {
            "n_states": p["n_states"],
            "n_terms": p["n_terms"],
            "null_dim": p["dim"],
            "ref_null_dim": r["dim"],
            "pamix_total_s": p["total"],
            "ref_total_s": r["total"],
            "ratio": r["total"] / p["total"],
            **{f"pamix_{k}_s": v for k, v in pt.items()},
            **{f"ref_{k}_s": v for k, v in rt.items()},
            "U_pamix": p["U"],
            "U_ref": r["U"],
            "rel_dU": du,
            "max_dg": float(np.abs(np.array(p["g"]) - np.array(r["g"])).max()),
            "same_U_1e-7": same,
            "pamix_rss_mb": p["rss_mb"],
            "ref_rss_mb": r["rss_mb"],
            "load1": load[0],
        }
        rows.append(row)
        print(
            f"{p['n_states']:>6} {p['n_terms']:>6} {p['dim']:>3} | {p['total']:>8.2f} "
            f"{r['total']:>8.2f} {row['ratio']:>6.1f} | {pt['lyapunov']:>6.2f} "
            f"{pt['assembly'] + pt['null_space']:>6.2f} {rt['lyapunov']:>8.2f} "
            f"{rt['assembly']:>8.2f} {rt['null_space']:>8.2f} | {du:>8.1e} "
            f"{p['rss_mb']:>7.0f} {r['rss_mb']:>7.0f}"
        )
    with open(args.csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {args.csv}; same U to 1e-7 everywhere: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
