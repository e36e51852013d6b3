"""Wide-spectrum SI towers through pamix.lyap and pamix.redesign, in several unit systems.

    python benches/wide_spectra.py [--cases 400 1600 4008] [--reference]

Aluminium x-braced truss towers (E = 70 GPa, ρ = 2700 kg/m³, A = 1 cm², lumped mass),
Rayleigh damping 2 % in the first and last modes, collocated PD actuators at the first
storey: 400 states (2-D, 50 storeys of 0.02 m × 1 m), 1,600 states (2-D, 200 storeys of
1 m × 1 m), 4,008 states (3-D, 167 cubic storeys of 1 m). For each: the spectrum's range,
‖Acl‖_F against the balanced norm, the solve's condition estimate and digits, and the
redesign's reduction in SI, mm-t-s and lbf-in (the same physical problem: the reductions
must agree). ``--reference`` also compares X with an extended-precision reference
(scipy's balanced solve refined twice with a long-double residual; minutes at 1,600 states).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import pamix
from pamix.control import state_space
from pamix.generators import wide_spectrum_tower

UNITS = ("SI", "mm-t-s", "lbf-in")
# states: (stories, width, story, dim) of pamix.generators.wide_spectrum_tower
CASES = {400: (50, 1.0, 0.02, 2), 1600: (200, 1.0, 1.0, 2), 4008: (167, 1.0, 1.0, 3)}


def tower(case: int, units: str) -> dict:
    stories, width, story, dim = CASES[case]
    return wide_spectrum_tower(stories, width, story, dim=dim, units=units)


def loop(p: dict) -> tuple[np.ndarray, np.ndarray]:
    Aq, Bs = state_space(p["model"].M, p["D"], p["model"].K, p["B"])
    Acl = Aq + Bs @ p["G"]
    n = Acl.shape[0] // 2
    Minv = np.linalg.inv(p["model"].M)
    X0 = np.zeros_like(Acl)
    X0[n:, n:] = Minv @ Minv.T
    return Acl, X0


def reference(Acl: np.ndarray, X0: np.ndarray) -> np.ndarray:
    import scipy.linalg as sl

    Ab, (s, _) = sl.matrix_balance(Acl, permute=False, separate=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        X = sl.solve_continuous_lyapunov(Ab, -(X0 / s[:, None]) / s[None, :])
    X = X * s[:, None] * s[None, :]
    for _ in range(2):  # refinement with the residual in long double
        Al, Xl = Acl.astype(np.longdouble), X.astype(np.longdouble)
        R = (Al @ Xl + Xl @ Al.T + X0.astype(np.longdouble)).astype(float)
        X = X + pamix.lyap(Acl, 0.5 * (R + R.T))
    return X


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, nargs="+", default=[400, 1600, 4008])
    ap.add_argument("--reference", action="store_true")
    args = ap.parse_args()
    for case in args.cases:
        Acl, X0 = loop(tower(case, "SI"))
        ev = np.linalg.eigvals(Acl)
        t = time.perf_counter()
        X, info = pamix.lyap(Acl, X0, full_output=True)
        tl = time.perf_counter() - t
        print(
            f"{Acl.shape[0]} states: |λ| {abs(ev).min():.3g}…{abs(ev).max():.3g} rad/s, max Re λ "
            f"{ev.real.max():.3g}; ‖Acl‖_F {np.linalg.norm(Acl):.2e}, balanced {info['balanced_norm']:.2e}; "
            f"condition {info['condition']:.2e} ({info['digits']:.1f} digits), refined {info['refined']} "
            f"(step {info['correction']:.1e}); lyap {tl:.1f} s"
        )
        if args.reference:
            Xr = reference(Acl, X0)
            print(
                f"  X against the extended-precision reference: {np.linalg.norm(X - Xr) / np.linalg.norm(Xr):.1e}"
            )
        red = {}
        for units in UNITS:
            p = tower(case, units)
            t = time.perf_counter()
            res = pamix.redesign(**p)
            red[units] = 1 - res.U / res.U0
            print(
                f"  redesign {units:7}: {100 * red[units]:.6f} % less power, feasible dimension "
                f"{res.feasible_dim}, check {res.check().ok}, {time.perf_counter() - t:.1f} s"
            )
        spread = max(red.values()) - min(red.values())
        print(f"  reductions agree across units to {spread / max(red.values()):.1e} relative")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
