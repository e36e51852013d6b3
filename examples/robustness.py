"""Robustness before and after redesign on the paper's Examples 1–4 and the FE truss study.

    python examples/robustness.py [--samples 1000] [--plots DIR]

Prints a one-line summary per case for the error levels 1, 5, 10 % and, for a wider view,
30 % and 60 %, then every full table (docs/robustness.md shows the output). Takes about 2 minutes.
"""

from __future__ import annotations

import argparse
import os
import time

from pamix.studies import robustness_cases, robustness_summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plots", default=None, help="directory for one PNG per case")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cases = robustness_cases()
    print(f"redesigns: {time.perf_counter() - t0:.1f} s")
    for errors in ((0.01, 0.05, 0.10), (0.30, 0.60)):
        reps = []
        for name, res in cases:
            t = time.perf_counter()
            rep = res.robustness(seed=args.seed, samples=args.samples, errors=errors)
            reps.append((name, res, rep))
            print(f"  {name}: {time.perf_counter() - t:.2f} s", flush=True)
        print(robustness_summary(reps))
        print()
        for name, _, rep in reps:
            print(f"=== {name}")
            print(rep.table())
            print()
            if args.plots and errors[0] == 0.01:
                os.makedirs(args.plots, exist_ok=True)
                slug = "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")
                rep.plot(os.path.join(args.plots, f"robustness_{slug}.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
