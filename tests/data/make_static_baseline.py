"""Write static_baseline.json: static-gain redesigns as computed before dynamic controllers.

Run with the pamix to record (``python tests/data/make_static_baseline.py``); the tests
(tests/test_controllers.py) check that today's static redesigns reproduce these numbers.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

import pamix
from pamix.generators import fe_tower_problem


def cases() -> dict[str, dict]:
    out: dict[str, dict] = {}
    for n in (1, 2, 3):
        ex = pamix.examples.paper_example(n)
        for m in ("exact", "algorithm1", "algorithm2"):
            out[f"example{n}-{m}"] = dict(
                model=ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, method=m
            )
    p = fe_tower_problem(6)
    out["truss6-full"] = dict(p)
    B = p["B"]
    nq = B.shape[0]
    Z = np.zeros_like(B.T)
    H = np.block([[B.T, Z], [Z, B.T]])
    G = np.asarray(p["G"]) @ np.linalg.pinv(H)
    q = dict(p, H=H, G=G)
    out["truss6-sensors"] = q
    q2 = dict(q, subspace="structured", products="matrix_free")
    out["truss6-sensors-structured"] = q2
    assert nq > 0
    return out


def run(case: dict) -> pamix.RedesignResult:
    kw = dict(case)
    model = kw.pop("model")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pamix.redesign(model, **kw)


def main() -> None:
    rec = {}
    for name, case in cases().items():
        r = run(case)
        rec[name] = {
            "U0": repr(r.U0),
            "U": repr(r.U),
            "delta": [repr(float(x)) for x in r.delta],
            "Ga": [[repr(float(x)) for x in row] for row in r.Ga],
        }
    path = Path(__file__).with_name("static_baseline.json")
    path.write_text(json.dumps(rec, indent=1) + "\n")
    print(f"wrote {path} ({len(rec)} cases)")


if __name__ == "__main__":
    main()
