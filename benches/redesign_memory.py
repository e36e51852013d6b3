"""Peak memory and time of ``pamix.redesign`` on the 3-D SI space truss, one fresh process
per size.

    python benches/redesign_memory.py 19 37 74            # cells of space_truss(cells, bays=2)
    python benches/redesign_memory.py 185 --gemm --out /tmp/mem10k.json

The model: ``pamix.studies.scaling.space_truss_problem(cells)`` — ``generators.space_truss
(cells, bays=2)``, aluminium in SI units (E = 70e9, rho = 2700, A = 1e-4, lumped mass),
Rayleigh damping 2 % on the first and last modes, collocated PD actuators in x, y, z at the 3
nodes nearest the tip, areas as design variables bounded to [0.5, 2] × their values. ``cells`` = 19, 37, 74, 111, 185 give about 1,000, 2,000,
4,000, 6,000 and 10,000 states.

Reported per size: the states n, the peak RSS of the redesign above the process's peak before
it (the interpreter, numpy, pamix and the model already built), that figure in n² doubles
(8 n² bytes), the wall time and the pipeline's phases, and the self-check. ``--gemm`` times
one numpy n × n matrix product in the same process, after the redesign (so that its three
n × n arrays do not raise the baseline), and reports the redesign's time as a multiple of it.
``--mass-min X`` adds the design constraint Δm_total ≥ X kg
(``pamix.constraints.mass(lower=X)``; the unconstrained optimum removes 9.2 g at 1,998 states,
so ``--mass-min -0.004`` binds there). ``--sensors identity`` passes ``H=np.eye(n)`` (recognised as full-state feedback without a
copy) instead of ``H="full state"``. Output: one JSON line per size on stdout, and the list
in ``--out`` when given (keep it outside the repository's tracked files).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, os, resource, sys, time
import numpy as np, pamix
from pamix.studies.scaling import gemm_seconds, space_truss_problem

cells, sensors, gemm = int(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
budget = None if sys.argv[4] == "none" else float(sys.argv[4])
prob = space_truss_problem(cells)
if budget is not None:
    prob["constraints"] = [pamix.constraints.mass(lower=budget)]
truss = prob["model"]
n = 2 * truss.n_dofs
if sensors != "full-state":
    prob["H"] = np.eye(n)
load0 = os.getloadavg()[0]
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
res = pamix.redesign(**prob)
el = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
prob.pop("H")
t = time.perf_counter()
ok = bool(res.check().ok)
t_check = time.perf_counter() - t
out = {
    "states": n,
    "members": int(len(truss.members)),
    "terms": int(truss.terms().n_terms),
    "sensors": sensors,
    "mass_min": budget,
    "constraint_multiplier": float(
        np.sum(res.kkt.get("lambda_constraint_lower", [0.0]))
    ) if budget is not None else None,
    "time_s": round(el, 2),
    "baseline_mib": round(base),
    "peak_mib": round(peak),
    "above_mib": round(peak - base),
    "n2_doubles": round((peak - base) * 2**20 / 8 / n**2, 2),
    "timings": {k: round(v, 2) for k, v in res.timings.items()},
    "reduction_pct": round(100 * (1 - res.U / res.U0), 4),
    "check": ok,
    "python_check_s": round(t_check, 2),
    "load_before": round(load0, 2),
}
del res
if gemm:
    out["gemm_s"] = round(gemm_seconds(n), 2)
    out["time_per_gemm"] = round(el / out["gemm_s"], 2)
out["load_after"] = round(os.getloadavg()[0], 2)
print(json.dumps(out))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cells", type=int, nargs="+", help="space_truss cells (19, 37, 74, ...)")
    ap.add_argument("--sensors", choices=("full-state", "identity"), default="full-state")
    ap.add_argument("--gemm", action="store_true", help="time one n × n numpy product too")
    ap.add_argument(
        "--mass-min",
        type=float,
        default=None,
        help="add the design constraint Δm_total >= this (kg): pamix.constraints.mass(lower=...)",
    )
    ap.add_argument("--out", help="write the rows as JSON to this file")
    args = ap.parse_args()
    rows = []
    for cells in args.cells:
        run = subprocess.run(
            [
                sys.executable,
                "-c",
                CHILD,
                str(cells),
                args.sensors,
                "1" if args.gemm else "0",
                "none" if args.mass_min is None else repr(args.mass_min),
            ],
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            print(run.stderr, file=sys.stderr)
            return run.returncode
        row = json.loads(run.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
