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
    rc = _lyap_demo()
    return rc | _example4()


def _example4() -> int:
    """Example 4 (finite-element frame; helper "fem"): runs after Examples 1-3."""
    from .example4 import run_example4

    return run_example4()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pamix", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("examples", help="run the paper's examples and compare with its numbers")
    ex.set_defaults(func=cmd_examples)
    return p


def main(argv: list[str] | None = None) -> int:
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
