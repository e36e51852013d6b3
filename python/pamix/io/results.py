"""The file format of redesign results: strict JSON that keeps every bit.

The file is plain JSON (no NaN/Infinity literals, so any JSON reader takes it)::

    {"format": "pamix-result/1", "pamix_version": "...",
     "summary": {"U0": ..., "U": ..., "reduction": ..., "delta": {"k1": ..., ...},
                 "converged": true, ...},
     "raw": {...}, "inputs": {...}, "structure": {...}}

``summary`` is for people and other tools (:func:`summary_dict`); ``raw`` (what the Rust
core returned), ``inputs`` (the checked problem data) and ``structure`` (the model) rebuild
the :class:`pamix.RedesignResult` exactly. Arrays are stored as
``{"__ndarray__": {"dtype": "float64", "shape": [...], "data": [...]}}``; floats are written
with Python's shortest round-trip ``repr``, so every bit survives; ±inf and NaN are the
strings ``"inf"``, ``"-inf"``, ``"nan"`` inside arrays and ``{"__float__": "inf"}`` outside.
Sparse term columns (finite-element models) are stored as ``{"__term_columns__": {"n_rows":
..., "indptr": ..., "indices": ..., "data": ...}}`` with those three arrays.

Examples
--------
>>> import pamix, tempfile, os
>>> res = pamix.examples.paper_example(1).run()
>>> path = os.path.join(tempfile.mkdtemp(), "ex1.json")
>>> pamix.save_result(res, path)
>>> back = pamix.load_result(path)
>>> back.U == res.U and (back.delta == res.delta).all()
True
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..models import fem
from ..models.base import TermColumns
from ..models.lumped import LumpedStructure
from ..models.matrix import MatrixModel

__all__ = [
    "FORMAT",
    "encode",
    "decode",
    "structure_record",
    "structure_from_record",
    "write",
    "read",
]

FORMAT = "pamix-result/1"


# --------------------------------------------------------------------------------------
# values
# --------------------------------------------------------------------------------------


def _f(x: float) -> Any:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf" if x < 0 else "nan")


def _enc(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        if v.dtype.kind == "c":
            data: list[Any] = [[_f(float(z.real)), _f(float(z.imag))] for z in v.ravel()]
        elif v.dtype.kind == "f":
            data = [_f(float(x)) for x in v.ravel()]
        elif v.dtype.kind in "iub":
            data = (
                [int(x) for x in v.ravel()] if v.dtype.kind != "b" else [bool(x) for x in v.ravel()]
            )
        elif v.dtype.kind in "UO":
            data = [str(x) for x in v.ravel()]
        else:
            raise InputError(f"save_result: cannot store an array of dtype {v.dtype}")
        return {"__ndarray__": {"dtype": v.dtype.str, "shape": list(v.shape), "data": data}}
    if isinstance(v, TermColumns):
        return {
            "__term_columns__": {
                "n_rows": v.n_rows,
                "indptr": _enc(v.indptr),
                "indices": _enc(v.indices),
                "data": _enc(v.data),
            }
        }
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        x = float(v)
        return x if math.isfinite(x) else {"__float__": _f(x)}
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, dict):
        return {str(k): _enc(x) for k, x in v.items()}
    if isinstance(v, tuple):
        return {"__tuple__": [_enc(x) for x in v]}
    if isinstance(v, list):
        return [_enc(x) for x in v]
    raise InputError(f"save_result: cannot store a value of type {type(v).__name__}")


def _dec(v: Any) -> Any:
    if isinstance(v, dict):
        if "__ndarray__" in v:
            a = v["__ndarray__"]
            dt = np.dtype(a["dtype"])
            if dt.kind == "c":
                flat = np.array([complex(float(r), float(i)) for r, i in a["data"]], dtype=dt)
            elif dt.kind == "f":
                flat = np.array([float(x) for x in a["data"]], dtype=dt)
            else:
                flat = np.array(a["data"], dtype=dt)
            return flat.reshape(a["shape"])
        if "__term_columns__" in v:
            c = v["__term_columns__"]
            return TermColumns(_dec(c["indptr"]), _dec(c["indices"]), _dec(c["data"]), c["n_rows"])
        if "__float__" in v:
            return float(v["__float__"])
        if "__tuple__" in v:
            return tuple(_dec(x) for x in v["__tuple__"])
        return {k: _dec(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_dec(x) for x in v]
    return v


def encode(v: Any) -> Any:
    """``v`` (arrays, numbers, dicts, lists, tuples) as JSON-ready values (module doc)."""
    return _enc(v)


def decode(v: Any) -> Any:
    """The values of :func:`encode`, back."""
    return _dec(v)


# --------------------------------------------------------------------------------------
# structures
# --------------------------------------------------------------------------------------


def structure_record(st: Any) -> Any:
    """The record of a model (lumped, truss, frame, matrices) that rebuilds it, encoded."""
    if st is None:
        return None
    if isinstance(st, LumpedStructure):
        d = {"type": "lumped", **{k: getattr(st, k) for k in ("Bk", "k", "Bd", "d", "Bm", "m")}}
    elif isinstance(st, fem.Frame2D):
        d = {"type": "frame2d", "nodes": st.nodes, "members": st.members, "E": st.E}
        d.update({"rho": st.rho, "A": st.A, "I": st.I, "fixed": st.fixed})
    elif isinstance(st, fem.Truss):
        d = {"type": "truss", "nodes": st.nodes, "members": st.members, "E": st.E}
        d.update({"rho": st.rho, "A": st.A, "fixed": st.fixed, "mass": st.mass})
    elif isinstance(st, MatrixModel):
        d = st.record()
    else:
        raise InputError(f"save_result: cannot store a structure of type {type(st).__name__}")
    if isinstance(st, fem.FEModel):  # frame mass formulation, node masses, tags
        d.update({"mass": st.mass, "node_masses": st.node_masses})
        d.update({"node_names": st.node_names, "member_names": st.member_names})
    D = getattr(st, "D", None) if not isinstance(st, (LumpedStructure, MatrixModel)) else None
    if D is not None:
        d["D"] = np.asarray(D)
    return _enc(d)


def structure_from_record(d: Any) -> Any:
    """The model of :func:`structure_record`."""
    if d is None:
        return None
    d = _dec(d)
    t = d.pop("type")
    if t == "matrices":
        return MatrixModel.from_record(d)
    D = d.pop("D", None)
    if t == "lumped":
        return LumpedStructure(**d)
    kw = {k: d.get(k) for k in ("node_masses", "node_names", "member_names")}
    if t == "frame2d":
        st: Any = fem.Frame2D(
            d["nodes"],
            d["members"],
            d["E"],
            d["rho"],
            d["A"],
            d["I"],
            d["fixed"],
            d.get("mass", "consistent"),
            **kw,
        )
    elif t == "truss":
        st = fem.Truss(
            d["nodes"], d["members"], d["E"], d["rho"], d["A"], d["fixed"], d["mass"], **kw
        )
    else:
        raise InputError(f"load_result: unknown structure type {t!r}")
    if D is not None:
        st.D = D
    return st


def write(path: str | Path, d: dict[str, Any]) -> None:
    """Write the record ``d`` (JSON-ready values) to ``path`` as strict JSON."""
    p = Path(path)
    try:
        p.write_text(json.dumps(d, allow_nan=False, indent=1) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot write the result ({exc.strerror or exc})") from None


def read(path: str | Path) -> Any:
    """The JSON value in the file ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the result ({exc.strerror or exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
