"""Command line: ``pamix examples`` (the paper's examples) and friends."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _vec(v: object) -> str:
    return np.array2string(
        np.asarray(v, dtype=float), precision=4, suppress_small=True, floatmode="fixed", sign=" "
    )


def cmd_examples(args: argparse.Namespace) -> int:
    """Run the paper's Examples 1–3 with every method; print paper vs pamix; check each."""
    from .examples import METHODS, paper_example

    methods = METHODS if args.method == "all" else (args.method,)
    failed = []
    for n in (1, 2, 3):
        ex = paper_example(n)
        p = ex.paper
        print(f"=== Example {n} " + "=" * 60)
        if not ex.reproducible:
            print("note: " + ex.note)
        for method in methods:
            t0 = time.perf_counter()
            res = ex.run(method)
            dt = time.perf_counter() - t0
            rep = res.check(raise_on_failure=False)
            printed = np.concatenate([p["dk"], p["dd"], p["dm"]])
            err = float(np.max(np.abs(res.delta - printed)))
            u0_note = f"  (Example 1 prints {p['U0_printed']})" if "U0_printed" in p else ""
            print(
                f"--- method {method}: {res.status}, {res.iterations} iterations, "
                f"{dt * 1e3:.1f} ms — {res.message}"
            )
            print(f"    {'':10s}{'paper':>14s}{'pamix':>16s}")
            print(f"    {'U0':10s}{p['U0']:>14.4f}{res.U0:>16.6f}{u0_note}")
            print(f"    {'U':10s}{p['U']:>14.4e}{res.U:>16.6e}")
            print(
                f"    {'reduction':10s}{100 * p['reduction']:>13.1f}%{100 * res.reduction:>15.2f}%"
            )
            for name, pv, cv in (
                ("dk", p["dk"], res.dk),
                ("dd", p["dd"], res.dd),
                ("dm", p["dm"], res.dm),
            ):
                print(f"    {name} paper {_vec(pv)}")
                print(f"    {name} pamix {_vec(cv)}")
            print(
                f"    max |Δ − Δ_paper| = {err:.1e}   closed-loop residual "
                f"{res.closed_loop_residual:.1e}   KKT stationarity "
                f"{res.kkt['stationarity']:.1e}, min multiplier {res.kkt['min_multiplier']:.1e}"
            )
            print(f"    check: {'ok' if rep.ok else 'FAILED'}")
            if not rep.ok:
                print(str(rep))
                failed.append(f"Example {n} / {method}")
    if _example4(None if args.plot.lower() == "none" else args.plot) != 0:
        failed.append("Example 4")
    if failed:
        print("error: checks failed for " + ", ".join(failed), file=sys.stderr)
        return 1
    print("all checks passed")
    return 0


def _example4(png: str | None) -> int:
    """Example 4 (finite-element two-bay frame): runs after Examples 1-3; draws ``png``."""
    from .example4 import run_example4

    return run_example4(png=png)


def add_scaling_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``pamix scaling``: size sweep of the exact redesign at scale (helper "scale")."""
    sc = sub.add_parser(
        "scaling", help="size sweep of the large-scale exact redesign: CSV, JSON and a log-log PNG"
    )
    sc.add_argument(
        "--sizes",
        default="2x2,3x4,4x8,6x12,8x20,10x30,10x45",
        help="comma-separated bays x stories of planar truss towers (default up to 1,980 states)",
    )
    sc.add_argument("--out", default="scaling", help="output stem (writes STEM.csv/.json/.png)")
    sc.add_argument("--no-plot", action="store_true", help="skip the PNG (no matplotlib needed)")
    sc.set_defaults(func=cmd_scaling)


def cmd_scaling(args: argparse.Namespace) -> int:
    """Run the sweep, print a table, write the files."""
    from .scaling import PHASES, sweep, write_outputs

    try:
        sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes.split(",")]
        if any(len(t) != 2 for t in sizes):
            raise ValueError
    except ValueError:
        print(f"error: --sizes: expected e.g. 2x2,4x8, got {args.sizes!r}", file=sys.stderr)
        return 2
    rows = sweep(sizes)  # type: ignore[arg-type]
    head = ["states", "terms", "d"] + [p[:8] for p in PHASES] + ["total", "RSS MiB"]
    print(" ".join(f"{h:>9}" for h in head))
    for r in rows:
        vals = [r["n_states"], r["n_terms"], r["null_dim"]] + [r[p] for p in PHASES]
        vals += [r["total"], r["peak_rss_mb"]]
        print(" ".join(f"{v:>9}" if isinstance(v, int) else f"{v:>9.3f}" for v in vals))
    files = write_outputs(rows, args.out, plot=not args.no_plot)
    print("wrote " + ", ".join(files.values()))
    bad = [r for r in rows if not r["closed_loop_residual"] <= 1e-9]
    if bad:
        print("error: closed-loop check failed for some sizes", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pamix", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("examples", help="run the paper's examples and compare with its numbers")
    ex.add_argument(
        "--method",
        default="all",
        choices=["all", "exact", "algorithm1", "algorithm2"],
        help="which solver (default: all three)",
    )
    ex.add_argument(
        "--plot",
        default="example4.png",
        metavar="PNG",
        help="where to draw Example 4's frame and redesign (default: example4.png; 'none' skips it)",
    )
    ex.set_defaults(func=cmd_examples)
    add_scaling_parser(sub)
    from .cli_sweep import add_parser as add_sweep_parser  # issue 14: pamix sweep SWEEP.toml

    add_sweep_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
