r"""``pamix sweep SWEEP.toml``: many redesigns from one file, serially or on a pool/cluster.

A sweep file is a base problem plus variations (TOML)::

    # every problem starts from [base]; [[variation]] tables override keys of it, and
    # [grid] lists values of keys whose every combination is taken (per variation)
    [base]
    example = 1            # the paper's Example 1..3 (structure, B, H, G, lower) ...
    # ... or a lumped model inline:
    # Bk = [[1, 0], [0, 1]]   k = [1, 2]   Bd = ...   d = ...   Bm = ...   m = ...
    # B = [[0], [1]]   H = "identity"   G = [[-1, 0, -1, 0]]   lower = [0, 0, 0, 0, 1, 1]
    # ... or a model file (pamix.modelfile.load: a dict of redesign arguments with "model"):
    # model = "frame.toml"
    method = "exact"

    [grid]
    method = ["exact", "algorithm1", "algorithm2"]

    [[variation]]
    label = "m3 >= 5"
    lower = {m3 = 5}       # a table sets single elements (others default to 0)

    [[variation]]
    label = "m3 >= 7"
    lower = {m3 = 7}

Keys: the element description of a lumped model (``Bk, k, Bd, d, Bm, m``), the arguments
of :func:`pamix.redesign` (``B, H, G, lower, upper, R, X0, method`` and solver options),
``label`` (shown in the table), ``example`` (1, 2, 3) and ``model`` (a model file, relative
to the sweep file). ``H = "identity"`` is the identity over the states. Problems that share
the same structure share one model object (sent to each worker once).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["add_parser", "run", "load_sweep", "problems_from_spec"]

_MODEL_KEYS = ("Bk", "k", "Bd", "d", "Bm", "m")


def _toml_load(path: str) -> dict[str, Any]:
    try:
        import tomllib  # type: ignore[import-not-found]
    except ImportError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"SWEEP: cannot read {path!r} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"SWEEP: {path} is not valid TOML ({exc})") from None


def load_sweep(path: str) -> tuple[list[dict[str, Any]], list[str]]:
    """Read a sweep file: ``(problems, labels)`` for :func:`pamix.sweep`."""
    spec = _toml_load(path)
    return problems_from_spec(spec, os.path.dirname(os.path.abspath(path)))


def problems_from_spec(
    spec: dict[str, Any], base_dir: str = "."
) -> tuple[list[dict[str, Any]], list[str]]:
    """Problems and labels from a parsed sweep file (see the module docstring)."""
    from ..studies.sweeps import expand

    unknown = sorted(set(spec) - {"base", "grid", "variation"})
    if unknown:
        raise InputError(f"SWEEP: unknown top-level table(s) {unknown} (use base, grid, variation)")
    base = spec.get("base")
    if not isinstance(base, dict):
        raise InputError("SWEEP: needs a [base] table (the base problem)")
    variations = spec.get("variation")
    if variations is not None and not isinstance(variations, list):
        raise InputError("SWEEP: variation must be an array of tables ([[variation]])")
    grid = spec.get("grid")
    if grid is not None and not isinstance(grid, dict):
        raise InputError("SWEEP: grid must be a table of lists ([grid])")
    raw = expand(base, variations, grid)
    models: dict[str, Any] = {}
    files: dict[str, dict[str, Any]] = {}
    problems, labels = [], []
    for i, p in enumerate(raw):
        p = dict(p)
        label = "; ".join(x for x in (str(p.pop("label", "")), _auto_label(p, grid)) if x)
        problems.append(_build(i, p, base_dir, models, files))
        labels.append(label)
    return problems, labels


def _auto_label(p: dict[str, Any], grid: dict[str, Any] | None) -> str:
    return ", ".join(f"{k}={p[k]}" for k in (grid or {}) if k in p)


def _build(
    i: int,
    p: dict[str, Any],
    base_dir: str,
    models: dict[str, Any],
    files: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    from ..examples import paper_example
    from ..models.lumped import LumpedStructure

    where = f"problem {i}"
    sources = [k for k in ("example", "model") if k in p]
    has_inline = any(k in p for k in _MODEL_KEYS)
    if len(sources) + has_inline > 1:
        raise InputError(f"{where}: give one of example, model or Bk/k/Bd/d/Bm/m")
    out: dict[str, Any] = {}
    if "example" in p:
        n = p.pop("example")
        key = f"example:{n}"
        if key not in models:
            models[key] = paper_example(int(n))
        ex = models[key]
        out.update(model=ex.structure, **ex.kwargs())
    elif "model" in p:
        path = os.path.join(base_dir, str(p.pop("model")))
        if path not in files:
            from .. import modelfile  # the package's model-file reader (pamix.modelfile)

            files[path] = dict(modelfile.load(path))
        out.update(files[path])
    elif has_inline:
        missing = [k for k in _MODEL_KEYS if k not in p]
        if missing:
            raise InputError(f"{where}: the lumped model needs {', '.join(missing)}")
        spec = {k: p.pop(k) for k in _MODEL_KEYS}
        key = json.dumps(spec, sort_keys=True)
        if key not in models:
            models[key] = LumpedStructure(**spec)
        out["model"] = models[key]
    else:
        raise InputError(f"{where}: no model (give example = n, model = 'file', or Bk/k/...)")
    for k, v in p.items():
        out[k] = v
    if isinstance(out.get("H"), str):
        if out["H"].lower() not in ("identity", "eye", "i"):
            raise InputError(f"{where}: H: a string must be 'identity', got {out['H']!r}")
        out["H"] = np.eye(2 * out["model"].M.shape[0])
    for k in ("B", "H", "G", "R", "X0"):
        if isinstance(out.get(k), list):
            out[k] = np.asarray(out[k], dtype=float)
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Register ``pamix sweep`` on the CLI's subparsers (sets ``func=run``)."""
    sp = subparsers.add_parser(
        "sweep",
        help="run the redesigns of a sweep file (base problem + variations/grid), optionally "
        "on worker processes or a Dask cluster",
        description=__doc__.split("\n\n")[0],
    )
    sp.add_argument("file", metavar="SWEEP.toml", help="the sweep file")
    where = sp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=0, help="local worker processes (0: serial)")
    where.add_argument(
        "--scheduler", default=None, help="address of a Dask scheduler, e.g. tcp://host:8786"
    )
    sp.add_argument("--out", default=None, help="write one row per problem to this CSV file")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.add_argument(
        "--robustness", action="store_true", help="also print the robustness report of each result"
    )
    sp.add_argument("--samples", type=int, default=1000, help="robustness Monte-Carlo samples")
    sp.set_defaults(func=run)
    return sp


def run(args: argparse.Namespace) -> int:
    """Run ``pamix sweep``: 0 when every problem solved, 1 when some failed, 2 bad input."""
    from ..studies.sweeps import process_pool, sweep

    try:
        problems, labels = load_sweep(args.file)
    except (InputError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    if args.scheduler:
        from dask.distributed import Client

        with Client(args.scheduler) as client:
            results = sweep(problems, executor=client.get_executor(), progress=not args.no_progress)
    elif args.workers and args.workers > 0:
        with process_pool(args.workers) as pool:
            results = sweep(problems, executor=pool, progress=not args.no_progress)
    else:
        results = sweep(problems, progress=not args.no_progress)
    dt = time.perf_counter() - t0
    rows = []
    for i, (label, r) in enumerate(zip(labels, results)):
        if isinstance(r, BaseException):
            rows.append(
                {
                    "index": i,
                    "label": label,
                    "status": "error",
                    "U0": "",
                    "U": "",
                    "reduction": "",
                    "message": f"{type(r).__name__}: {r}",
                }
            )
        else:
            rows.append(
                {
                    "index": i,
                    "label": label,
                    "status": r.status,
                    "U0": r.U0,
                    "U": r.U,
                    "reduction": r.reduction,
                    "message": r.message,
                }
            )
    w = max([len(r["label"]) for r in rows] + [5])
    print(f"{'#':>3}  {'label':{w}}  {'status':>13}  {'U0':>11}  {'U':>11}  {'reduction':>9}")
    for row in rows:
        if row["status"] == "error":
            print(f"{row['index']:>3}  {row['label']:{w}}  {'error':>13}  {row['message']}")
        else:
            print(
                f"{row['index']:>3}  {row['label']:{w}}  {row['status']:>13}  {row['U0']:>11.5g}  "
                f"{row['U']:>11.5g}  {100 * row['reduction']:>8.2f}%"
            )
    nfail = sum(row["status"] == "error" for row in rows)
    print(f"{len(rows)} problems, {nfail} failed, {dt:.2f} s")
    if args.out:
        with open(args.out, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["index"])
            wr.writeheader()
            wr.writerows(rows)
        print(f"wrote {args.out}")
    if args.robustness:
        from ..analysis.robustness import robustness_cli_report

        for i, r in enumerate(results):
            if not isinstance(r, BaseException):
                print(f"\n--- problem {i} ({labels[i]}) ---")
                print(robustness_cli_report(r, samples=args.samples))
    return 1 if nfail else 0
