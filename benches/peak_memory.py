"""Peak memory (RSS) of one solve per size, each in a fresh process.

    python benches/peak_memory.py

``lyap``: ``pamix.lyap`` on a lightly damped chain of n states; ``redesign``: ``pamix.redesign``
on ``pamix.scaling.truss_problem`` (the large-problem strategies above 1,000 terms). The
baseline (Python + numpy + pamix imported, the inputs built) is subtracted.
"""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys
import numpy as np, pamix
from pamix.scaling import truss_problem
kind, size = sys.argv[1], sys.argv[2]
if kind == "lyap":
    from pamix.models import chain_system
    A, Q = chain_system(int(size) // 2)
    n = A.shape[0]
else:
    b, st = (int(v) for v in size.split("x"))
    prob = truss_problem(b, st)
    n = 2 * prob["model"].n_q
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
if kind == "lyap":
    pamix.lyap(A, Q)
else:
    pamix.redesign(**prob)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"kind": kind, "states": n, "baseline_mib": base, "peak_mib": peak}))
"""


def main() -> int:
    rows = []
    for kind, size in [
        ("lyap", "500"),
        ("lyap", "1000"),
        ("lyap", "2000"),
        ("redesign", "6x20"),
        ("redesign", "10x26"),
        ("redesign", "10x45"),
    ]:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, kind, size], capture_output=True, text=True, check=True
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        r["solve_mib"] = r["peak_mib"] - r["baseline_mib"]
        rows.append(r)
        print(
            f"{kind:9} {r['states']:6d} states: peak {r['peak_mib']:7.0f} MiB "
            f"(solve {r['solve_mib']:6.0f} MiB over a {r['baseline_mib']:.0f} MiB baseline)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
