"""Save redesign results to JSON and load them back without loss.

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

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["save_result", "load_result", "result_to_dict", "result_from_dict", "summary_dict"]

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
        if "__float__" in v:
            return float(v["__float__"])
        if "__tuple__" in v:
            return tuple(_dec(x) for x in v["__tuple__"])
        return {k: _dec(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_dec(x) for x in v]
    return v


# --------------------------------------------------------------------------------------
# structures
# --------------------------------------------------------------------------------------


def _structure_to_dict(st: Any) -> Any:
    from . import fem
    from .interop import MatrixModel
    from .redesign import LumpedStructure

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
        d = {"type": "matrices", "M": st.M, "K": st.K, "elements": st.element_names}
        d.update({"_vectors": np.array(st._vectors), "_weights": np.array(st._weights)})
        d.update({"_kind": list(st._kind), "_member": list(st._member)})
    else:
        raise InputError(f"save_result: cannot store a structure of type {type(st).__name__}")
    if isinstance(st, fem._Model):  # frame mass formulation, node masses, tags
        d.update({"mass": st.mass, "node_masses": st.node_masses})
        d.update({"node_names": st.node_names, "member_names": st.member_names})
    D = getattr(st, "D", None) if not isinstance(st, LumpedStructure) else None
    if D is not None:
        d["D"] = np.asarray(D)
    return _enc(d)


def _structure_from_dict(d: Any) -> Any:
    from . import fem
    from .interop import MatrixModel
    from .redesign import LumpedStructure

    if d is None:
        return None
    d = _dec(d)
    t = d.pop("type")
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
    elif t == "matrices":
        st = MatrixModel(d["M"], d["K"])
        st.element_names = list(d["elements"])
        st._vectors = [np.asarray(v) for v in d["_vectors"]]
        st._weights = [float(w) for w in d["_weights"]]
        st._kind = [str(k) for k in d["_kind"]]
        st._member = [int(m) for m in d["_member"]]
    else:
        raise InputError(f"load_result: unknown structure type {t!r}")
    if D is not None:
        st.D = D
    return st


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------


def summary_dict(res: Any, check: bool = True) -> dict[str, Any]:
    """The main numbers of a result as plain JSON-ready values.

    Keys: ``method``, ``status``, ``converged``, ``iterations``, ``message``, ``U0``,
    ``U``, ``reduction``, ``delta`` and ``values`` (dicts by variable name),
    ``closed_loop_residual``, ``null_dim`` (feasible-subspace dimension), ``kkt`` (the
    scalar residuals) and, with ``check=True``, ``check`` (``ok`` and the failures).
    """
    names = list(res.names)
    out: dict[str, Any] = {
        "method": res.method,
        "status": res.status,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "message": str(res.message),
        "U0": float(res.U0),
        "U": float(res.U),
        "reduction": float(res.reduction),
        "delta": {n: float(x) for n, x in zip(names, res.delta)},
        "values": {n: float(x) for n, x in zip(names, res.values)},
        "movable": list(getattr(res, "movable", [])),
        "closed_loop_residual": float(res.closed_loop_residual),
        "null_dim": int(res.null_dim),
        "kkt": {
            k: float(v) for k, v in res.kkt.items() if np.ndim(v) == 0 and not isinstance(v, str)
        },
    }
    if check:
        try:
            rep = res.check(raise_on_failure=False)
            out["check"] = {"ok": bool(rep.ok), "failures": list(rep.failures)}
        except Exception as exc:  # a degenerate result raises even without raise_on_failure
            out["check"] = {"ok": False, "failures": [str(exc)]}
    return _enc(out)


#: Attributes that :func:`pamix.redesign` sets on a result after building it.
_EXTRA = ("law", "law_iterations")


def result_to_dict(res: Any, model: Any = None) -> dict[str, Any]:
    """Everything needed to rebuild ``res``, as JSON-ready values (see the module doc).

    ``model`` is the structure to store when the result does not carry it (FE models);
    by default the one the result was computed for.
    """
    from . import __version__
    from .redesign import RedesignResult

    if not isinstance(res, RedesignResult):
        raise InputError(f"res: expected a pamix.RedesignResult, got {type(res).__name__}")
    inputs = {f.name: getattr(res._in, f.name) for f in dataclasses.fields(res._in)}
    structure = model if model is not None else res._original
    return {
        "format": FORMAT,
        "pamix_version": __version__,
        "summary": summary_dict(res),
        "raw": _enc(dict(res._raw)),
        "inputs": _enc(inputs),
        "structure": _structure_to_dict(structure),
        "extra": _enc({k: getattr(res, k) for k in _EXTRA if hasattr(res, k)}),
    }


def result_from_dict(d: dict[str, Any], name: str = "<dict>") -> Any:
    """Rebuild a :class:`pamix.RedesignResult` from :func:`result_to_dict`'s output."""
    from .redesign import RedesignResult, _Inputs

    if not isinstance(d, dict) or d.get("format") != FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise InputError(f"{name}: not a pamix result file (format {got!r}, expected {FORMAT!r})")
    try:
        raw = _dec(d["raw"])
        inp = _dec(d["inputs"])
        known = {f.name for f in dataclasses.fields(_Inputs)}
        missing = sorted(known - set(inp))
        if missing:
            raise InputError(f"{name}: inputs lack {', '.join(missing)}")
        inputs = _Inputs(**{k: inp[k] for k in known})
        structure = _structure_from_dict(d.get("structure"))
        res = RedesignResult(raw, inputs, structure)
        for k, v in _dec(d.get("extra", {})).items():
            if k in _EXTRA:
                setattr(res, k, v)
        return res
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{name}: damaged result file ({type(exc).__name__}: {exc})") from None


def save_result(res: Any, path: str | Path, model: Any = None) -> None:
    """Write ``res`` (a :class:`pamix.RedesignResult`) to the JSON file ``path``.

    ``model``: the structure to store with it when the result does not carry it (FE models
    of :func:`pamix.redesign`), so that :func:`pamix.plots.plot_structure` works on the
    loaded result.
    """
    d = result_to_dict(res, model)
    p = Path(path)
    try:
        p.write_text(json.dumps(d, allow_nan=False, indent=1) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot write the result ({exc.strerror or exc})") from None


def load_result(path: str | Path) -> Any:
    """Read a result written by :func:`save_result`; returns a :class:`pamix.RedesignResult`
    equal to the saved one in every array and number."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the result ({exc.strerror or exc})") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    return result_from_dict(d, str(p))
