"""Command line: ``pamix examples`` (the paper's examples) and friends."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _lyap_demo() -> int:
    from . import lyap, lyap_residual
    from .models import chain_system

    for n in (3, 20):
        A, Q = chain_system(n, zeta=0.005)
        t0 = time.perf_counter()
        X = lyap(A, Q)
        dt = time.perf_counter() - t0
        res = lyap_residual(A, X, Q)
        print(f"lyap: {2 * n:5d} states  {dt * 1e3:8.2f} ms  relative residual {res:.2e}")
        if not res < 1e-12:
            print("error: residual above 1e-12", file=sys.stderr)
            return 1
    return 0


def cmd_examples(args: argparse.Namespace) -> int:
    """Run the paper's examples (until they exist: a Lyapunov demo)."""
    print("pamix examples: Lyapunov demo (the paper's examples are not built yet)")
    return _lyap_demo()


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
    ex.set_defaults(func=cmd_examples)
    add_scaling_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
