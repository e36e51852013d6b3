#!/usr/bin/env python
"""``res.robustness()`` on SI space trusses: pamix now against the all-Python implementation
it replaced (commit 076890a: numpy eigenvalues one batch at a time, the gain factor scanned
geometrically), in one run, on the same redesign, with the same draws.

Model: ``pamix.generators.space_truss(cells, bays=2)`` (aluminium, 1 cm² bars, lumped mass,
Rayleigh 2 % in the first and last modes), actuators: y and z forces at two tip nodes;
PD feedback u = −k_p y − k_d y' with k_p = 0.006·EA, k_d = 0.18·√(k_p m) on the
displacements and velocities of the actuator nodes (``--loop collocated``) or of two nodes
of the middle station (``--loop noncollocated``). Each case is ``cells:samples``.

It checks that both implementations give the same table (the gain interval to 1e-6
relative, the same unstable counts) and prints the times and their ratio; ``--no-before``
times pamix only (the former implementation needs about 0.1 s per sample and level on this
machine, so 1,000 samples at 432 states take about an hour).

Usage::

    python benches/robustness_vs_before.py --loop collocated --cases 4:100 8:100
    python benches/robustness_vs_before.py --loop noncollocated --cases 8:20
    python benches/robustness_vs_before.py --loop noncollocated --cases 8:1000 --no-before
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import pamix
from pamix import fem
from pamix import generators as gen

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "076890a"


def problem(cells: int, loop: str) -> dict[str, Any]:
    """Keyword arguments of pamix.redesign for the space truss described in the module doc."""
    geo = gen.space_truss(cells, bays=2)
    E, rho, A = 70e9, 2700.0, 1e-4
    m = fem.Truss(geo.nodes, geo.members, E=E, rho=rho, A=A, fixed=geo.fixed, mass="lumped")
    nn = geo.nodes.shape[0]
    tip = [nn - 1, nn - 9]
    B = gen.point_actuators(m, [(nd, d) for nd in tip for d in (1, 2)])
    if loop == "collocated":
        S = B
    else:
        mid = (cells // 2) * 9 + 8
        S = gen.point_actuators(m, [(nd, d) for nd in (mid, mid - 8) for d in (1, 2)])
    kp = 0.006 * E * A
    kd = 0.18 * np.sqrt(0.02 * E * A * rho * A * 2.5)
    k = B.shape[1]
    G = -np.hstack([kp * np.eye(k), kd * np.eye(k)])
    Z = np.zeros_like(S.T)
    H = np.block([[S.T, Z], [Z, S.T]])
    x0 = m.design_values("area")
    D = m.damping(0.02, modes=(0, -1))
    return dict(model=m, B=B, H=H, G=G, D=D, variables="area", lower=0.5 * x0, upper=2 * x0)


def former_module() -> Any:
    """python/pamix/robustness.py as of BEFORE, loaded as pamix._robustness_before."""
    src = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{BEFORE}:python/pamix/robustness.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = Path(tempfile.mkdtemp()) / "_robustness_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("pamix._robustness_before", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def same(a: Any, b: Any) -> bool:
    """The figures of two reports agree (gain interval 1e-6 relative, identical counts)."""
    ok = True
    for x, y in ((a.before, b.before), (a.after, b.after)):
        for u, v in zip(x.gain_interval, y.gain_interval):
            ok &= (u == v) or (math.isfinite(u) and abs(u - v) <= 1e-6 * abs(u))
        ok &= x.unstable_count == y.unstable_count
        ok &= x.gain_unstable_count == y.gain_unstable_count
        ok &= abs(x.hinf - y.hinf) <= 1e-8 * abs(x.hinf)
        ok &= abs(x.h2 - y.h2) <= 1e-8 * abs(x.h2)
    return bool(ok)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loop", choices=["collocated", "noncollocated"], default="noncollocated")
    ap.add_argument("--cases", nargs="+", default=["8:20"], help="cells:samples")
    ap.add_argument("--errors", type=float, nargs="+", default=[0.01, 0.05, 0.10])
    ap.add_argument("--no-before", action="store_true", help="time pamix only")
    args = ap.parse_args()
    warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
    former = None if args.no_before else former_module()
    print(
        f"{'states':>6} {'samples':>7} {'pamix s':>9} {'before s':>9} {'ratio':>6}  same  margins"
    )
    for case in args.cases:
        cells, samples = (int(v) for v in case.split(":"))
        res = pamix.redesign(**problem(cells, args.loop))
        kw = dict(seed=0, samples=samples, errors=tuple(args.errors))
        t = time.perf_counter()
        rep = res.robustness(**kw)
        tp = time.perf_counter() - t
        tb, agree = float("nan"), "-"
        if former is not None:
            t = time.perf_counter()
            old = former.robustness(res, **kw)
            tb = time.perf_counter() - t
            agree = "yes" if same(rep, old) else "NO"
        n = 2 * res.plant("original").M.shape[0]
        gm = f"{rep.before.gain_margin:.6g} / {rep.after.gain_margin:.6g}"
        print(
            f"{n:>6} {samples:>7} {tp:>9.2f} {tb:>9.2f} {tb / tp:>6.1f}  {agree:>4}  {gm}",
            flush=True,
        )
        print(rep.table(), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
