r"""Model files: a structure, its controller and the redesign problem in one TOML file.

:func:`load` reads a model file and returns the keyword arguments of :func:`pamix.redesign`,
the structure under ``"model"``::

    kwargs = pamix.modelfile.load("example1.toml")
    res = pamix.redesign(**kwargs)

The format is documented in ``docs/model-files.md``; the paper's Examples 1–4 ship with the
package (:func:`example_path`, ``pamix examples --export DIR``). In short::

    title = "..."                       # optional
    [structure]   type = "lumped" | "truss" | "frame2d" | "matrices" | "opensees", then its data
    [damping]     FE and matrix models: type = "rayleigh" | "modal" | "matrix" | "none"
    [actuators]   B = matrix | coordinates = [i, ...] | at = [[node, "x"], ...]
    [sensors]     H = "full state" | matrix | at = [[node, "x", "displacement"], ...]
    [controller]  type = "gain" (G = ...) | "lqr" (Q, R) | "ovc" (outputs, sigma2, R)
                  | "statespace" (Ac, Bc, Cc, Dc) | "lqg" (Q, R, W, V)
    [bounds]      lower, upper = scalar | list | {name = value}
    [redesign]    method, R, X0, variables, members, law, [redesign.options]

Indices (coordinates, nodes, members) are 0-based, as in the Python API; names of design
variables are 1-based (``k1``, ``m3``, ``b1``), as in the paper.

Errors in a file raise :class:`pamix.InputError` naming the file, the line (where it can be
found) and the key, e.g. ``example1.toml:12: [structure] k: expected 6 values ...``.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, PamixError
from ..models.base import member_variable_names
from ..redesign import METHODS, OPTIONS, redesign

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.9/3.10 only
    import tomli as tomllib

__all__ = [
    "load",
    "load_model",
    "loads",
    "ModelFile",
    "example_path",
    "example_names",
    "export_examples",
    "FORMAT",
]

#: The format identifier written by the shipped files (``format = "pamix-model/1"``).
FORMAT = "pamix-model/1"

_TOP = {"format", "title", "description", "structure", "damping", "actuators", "sensors"}
_TOP |= {"controller", "bounds", "redesign"}
_DIRS = {"x": 0, "y": 1, "z": 2, "rz": 2, "theta": 2}
_QUANT = {"displacement": 0, "q": 0, "position": 0, "velocity": 1, "v": 1}


# --------------------------------------------------------------------------------------
# locating keys in the text (tomllib gives positions only for syntax errors)
# --------------------------------------------------------------------------------------


class _Source:
    """The text of a model file, to name the line of a key in error messages."""

    def __init__(self, name: str, text: str) -> None:
        self.name = name
        self.lines = text.splitlines()

    def line_of(self, table: str, key: str | None) -> int | None:
        """1-based line of ``key`` inside ``[table]`` (or of the table header)."""
        cur = ""
        header_line = None
        depth = 0  # open brackets of a multi-line array value
        want = ".".join((table.split(".") if table else []) + ([key] if key else []))
        for i, raw in enumerate(self.lines, start=1):
            s = re.sub(r'"[^"]*"|\'[^\']*\'', '""', raw.split("#", 1)[0]).strip()
            if depth == 0:
                m = re.match(r"^\[\[?\s*([A-Za-z0-9_\-.\" ]+?)\s*\]\]?$", s)
                if m:
                    cur = m.group(1).replace(" ", "").replace('"', "")
                    if cur == table and header_line is None:
                        header_line = i
                    continue
                km = re.match(r"^([A-Za-z0-9_\-.\" ]+?)\s*=", s)
                if km and key is not None:
                    name = km.group(1).replace(" ", "").replace('"', "")
                    full = (cur + "." if cur else "") + name
                    if full == want or full.startswith(want + "."):
                        return i
                s = s.split("=", 1)[1] if km else s
            depth = max(0, depth + s.count("[") + s.count("{") - s.count("]") - s.count("}"))
        return header_line

    def error(self, table: str, key: str | None, msg: str) -> InputError:
        line = self.line_of(table, key)
        where = f"{self.name}:{line}" if line else self.name
        what = f"[{table}]" if table else "(top level)"
        if key:
            what += f" {key}"
        return InputError(f"{where}: {what}: {msg}")


class _Ctx:
    """Re-raise errors of one key as InputError with the file, line and key."""

    def __init__(self, src: _Source, table: str, key: str | None) -> None:
        self.src, self.table, self.key = src, table, key

    def __enter__(self) -> None:
        return None

    def __exit__(self, et: Any, ev: Any, tb: Any) -> None:
        if ev is None or isinstance(ev, _FileError):
            return
        if isinstance(ev, (PamixError, ValueError, TypeError, KeyError, IndexError)):
            msg = f"the key {ev} is missing" if isinstance(ev, KeyError) else str(ev)
            raise _FileError(str(self.src.error(self.table, self.key, msg))) from None


class _FileError(InputError):
    """An InputError that already names the file (not wrapped twice)."""


# --------------------------------------------------------------------------------------
# the result of loading
# --------------------------------------------------------------------------------------


@dataclass
class ModelFile:
    """A loaded model file.

    Attributes
    ----------
    path : str
        Where it was read from (``"<string>"`` for :func:`loads`).
    title, description : str
    kwargs : dict
        Keyword arguments of :func:`pamix.redesign`; the structure is ``kwargs["model"]``
        (a :class:`pamix.LumpedStructure`, :class:`pamix.fem.Truss`,
        :class:`pamix.fem.Frame2D` or :class:`pamix.interop.MatrixModel`).
    controller : dict
        How G was obtained: ``{"type": "gain"}``, or for LQR/OVC the design's result
        (``"result"``: :class:`pamix.control.LQRResult` / ``OVCResult``).
    data : dict
        The parsed TOML.
    """

    path: str
    title: str
    description: str
    kwargs: dict[str, Any]
    controller: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> Any:
        return self.kwargs["model"]

    def redesign(self, **overrides: Any) -> Any:
        """Solve the file's problem (``overrides`` replace keyword arguments, e.g. ``method``)."""
        return _solve({**self.kwargs, **overrides})


def load(path: str | Path) -> dict[str, Any]:
    """Read a model file; return the keyword arguments of :func:`pamix.redesign`.

    The structure is under ``"model"``; the others are those of the problem: ``B``, ``H``,
    ``G`` and, when the file sets them, ``lower``, ``upper``, ``R``, ``X0``, ``method``,
    ``D`` (fixed damping of FE and matrix models), ``variables``, ``members``, ``law`` and
    solver options.

    Raises
    ------
    InputError
        The file cannot be read or parsed, or a value is wrong: the message names the file,
        the line and the key.

    Examples
    --------
    >>> import pamix
    >>> kw = pamix.modelfile.load(pamix.modelfile.example_path(1))
    >>> sorted(kw)
    ['B', 'G', 'H', 'lower', 'method', 'model']
    >>> res = pamix.redesign(kw.pop("model"), **kw)
    >>> round(res.U0, 4)
    0.2792
    """
    return load_model(path).kwargs


def load_model(path: str | Path) -> ModelFile:
    """Read a model file; return a :class:`ModelFile` (kwargs, title, controller details)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the model file ({exc.strerror or exc})") from None
    return loads(text, name=str(p), base=p.parent)


def loads(text: str, name: str = "<string>", base: str | Path | None = None) -> ModelFile:
    """Parse model-file text (``name`` is used in messages, ``base`` resolves file paths)."""
    src = _Source(name, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"line (\d+)", msg)
        where = f"{name}:{m.group(1)}" if m else name
        raise InputError(f"{where}: not valid TOML: {msg}") from None
    try:
        return _build(data, src, Path(base) if base is not None else Path.cwd())
    except _FileError as exc:
        raise InputError(str(exc)) from None


# --------------------------------------------------------------------------------------
# value helpers
# --------------------------------------------------------------------------------------


def _table(src: _Source, data: dict[str, Any], key: str, required: bool = True) -> dict[str, Any]:
    v = data.get(key)
    if v is None:
        if required:
            raise _FileError(str(src.error("", key, f"the table [{key}] is missing")))
        return {}
    if not isinstance(v, dict):
        raise _FileError(str(src.error("", key, "must be a table [" + key + "]")))
    return v


def _unknown(src: _Source, table: str, t: dict[str, Any], known: set[str]) -> None:
    bad = sorted(set(t) - known)
    if bad:
        raise _FileError(
            str(
                src.error(
                    table, bad[0], f"unknown key (known here: {', '.join(sorted(known)) or 'none'})"
                )
            )
        )


def _matrix(v: Any, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    if isinstance(v, str):
        if v.lower() in ("identity", "eye", "i", "full state", "full-state") and rows is not None:
            return np.eye(rows)
        raise ValueError(f"expected a matrix (list of rows) or 'identity', got {v!r}")
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            "expected a matrix: a list of rows of numbers, all of one length"
        ) from None
    if a.ndim != 2:
        raise ValueError(f"expected a matrix (list of rows), found {a.ndim}-D data")
    if rows is not None and a.shape[0] != rows:
        raise ValueError(f"expected {rows} rows, found {a.shape[0]}")
    if cols is not None and a.shape[1] != cols:
        raise ValueError(f"expected {cols} columns, found {a.shape[1]}")
    if not np.all(np.isfinite(a)):
        raise ValueError("entries must be finite numbers")
    return a


def _vector(v: Any, n: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("expected a number or a list of numbers") from None
    if a.ndim == 0 and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1:
        raise ValueError(f"expected a list of numbers, found shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"expected {n} values, found {a.shape[0]}")
    return a


def _weight(v: Any, n: int) -> np.ndarray:
    """A weight matrix: a number (times I), a list (diagonal) or a matrix."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v) * np.eye(n)
    if isinstance(v, str):
        return _matrix(v, n, n)
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 1:
        return np.diag(_vector(a, n))
    return _matrix(v, n, n)


def _dir(d: Any, model: Any) -> int:
    names = getattr(model, "_dir_names", ("x", "y", "z"))
    if isinstance(d, str):
        if d not in _DIRS or _DIRS[d] >= len(names) or (d in ("rz", "theta") and "rz" not in names):
            raise ValueError(f"unknown direction {d!r} (this model has {', '.join(names)})")
        return _DIRS[d]
    if isinstance(d, bool) or not isinstance(d, int):
        raise ValueError(f"a direction is a name ({', '.join(names)}) or 0-based index, got {d!r}")
    return int(d)


def _index(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{what} must be a 0-based integer index, got {v!r}")
    return int(v)


def _node(v: Any, model: Any) -> int:
    """A node of ``at`` lists: its index, or its name (OpenSees tag) where the model has names."""
    if getattr(model, "node_names", None) is not None:
        try:
            return int(model.node_index(v))
        except InputError:
            raise ValueError(f"node {v!r} is not a node tag of the model") from None
    return _index(v, "a node")


def _node_masses(v: Any, nnodes: int) -> dict[int, Any]:
    """``node_masses = [[node, m], [node, mx, my, J], ...]`` as {node: values}."""
    if not isinstance(v, list) or not all(isinstance(r, list) and len(r) >= 2 for r in v):
        raise ValueError("expected a list of [node, mass] or [node, mass per DOF...]")
    out: dict[int, Any] = {}
    for r in v:
        k = _index(r[0], "a node")
        if k in out:
            raise ValueError(f"node {k} is given twice")
        out[k] = [float(x) for x in r[1:]]
    return out


def _opensees(st: dict[str, Any], src: _Source, base: Path) -> tuple[Any, str]:
    """``[structure] type = "opensees"``: a printModel -JSON file, its supports and -cMass."""
    from ..models import fem

    T = "structure"
    _unknown(src, T, st, {"type", "file", "supports", "consistent"})
    with _Ctx(src, T, "file"):
        if not isinstance(st.get("file"), str):
            raise ValueError('expected the printModel -JSON file, file = "model.json"')
    sup = st.get("supports")
    with _Ctx(src, T, "supports"):
        if sup is None:
            raise ValueError(
                "the JSON of printModel holds no supports: give supports = {TAG = [1, 1, 0], ...} "
                "(OpenSees fix flags) or a list of fully fixed tags"
            )
        if isinstance(sup, dict):
            sup = {_node_tag(k): v for k, v in sup.items()}
    with _Ctx(src, T, None):
        model = fem.from_opensees(base / st["file"], fixed=sup, consistent=st.get("consistent"))
    return model, ("frame2d" if isinstance(model, fem.Frame2D) else "truss")


def _node_tag(k: str) -> Any:
    try:
        return int(k)
    except ValueError:
        return k


def _file_matrix(v: dict[str, Any], base: Path) -> Any:
    """``{file = "K.mtx"}`` (Matrix Market, sparse), ``{file = "K.npy"}`` or
    ``{file = "model.npz", key = "K"}``."""
    unknown = sorted(set(v) - {"file", "key"})
    if unknown or "file" not in v:
        raise ValueError('a matrix read from a file is {file = "name.mtx|.npy|.npz", key = ...}')
    p = base / str(v["file"])
    suffix = p.suffix.lower()
    if not p.exists():
        raise ValueError(f"file {str(p)!r} does not exist")
    if suffix == ".mtx":
        import scipy.io

        return scipy.io.mmread(str(p)).tocsr()
    if suffix == ".npy":
        return np.load(p, allow_pickle=False)
    if suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            key = v.get("key")
            if key not in z.files:
                raise ValueError(f"{p.name} has no array {key!r} (it has {', '.join(z.files)})")
            return z[key]
    raise ValueError(f"unsupported matrix file {p.name!r} (use .mtx, .npy or .npz)")


# --------------------------------------------------------------------------------------
# the sections
# --------------------------------------------------------------------------------------


def _build(data: dict[str, Any], src: _Source, base: Path) -> ModelFile:
    _unknown(src, "", data, _TOP)
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise _FileError(str(src.error("", "format", f"expected {FORMAT!r}, got {fmt!r}")))
    st = _table(src, data, "structure")
    model, kind = _structure(st, src, base)
    nq = int(model.M.shape[0])
    D = _damping(_table(src, data, "damping", required=False), src, model, kind, base)
    B = _actuators(_table(src, data, "actuators"), src, model, kind)
    H = _sensors(_table(src, data, "sensors", required=False), src, model, kind, nq)
    rd = _table(src, data, "redesign", required=False)
    _unknown(src, "redesign", rd, {"method", "R", "X0", "variables", "members", "law", "options"})
    R = None
    if "R" in rd:
        with _Ctx(src, "redesign", "R"):
            R = _weight(rd["R"], B.shape[1])
    Dfull = model.D if kind == "lumped" else D
    G, ctrl = _controller(
        _table(src, data, "controller"), src, model, kind, B, H, Dfull, R, base=base
    )
    kw: dict[str, Any] = {"model": model, "B": B, "H": H, "G": G}
    if "controller" in ctrl:  # a dynamic controller of the measurements y = H x
        kw.pop("G")
        kw["controller"] = ctrl["controller"]
    bd = _table(src, data, "bounds", required=False)
    _unknown(src, "bounds", bd, {"lower", "upper"})
    for key in ("lower", "upper"):
        if key in bd:
            with _Ctx(src, "bounds", key):
                kw[key] = _bound(bd[key])
    # names of the design variables (FE: they depend on [redesign] variables, set below)
    known_names: list[str] | None = list(model.names) if kind == "lumped" else None
    if R is not None:
        kw["R"] = R
    if "X0" in rd:
        with _Ctx(src, "redesign", "X0"):
            if rd["X0"] == "impulse":
                pass  # the default of pamix.redesign
            else:
                kw["X0"] = _matrix(rd["X0"], 2 * nq, 2 * nq)
    with _Ctx(src, "redesign", "method"):
        method = rd.get("method", "exact")
        if method not in METHODS:
            raise ValueError(f"expected one of {', '.join(METHODS)}, got {method!r}")
        kw["method"] = method
    if kind != "lumped":
        kw["D"] = D
        with _Ctx(src, "redesign", "variables"):
            default = {"truss": "area", "frame2d": "depth", "matrices": "scale"}[kind]
            var = rd.get("variables", default)
            allowed = {"truss": ("area",), "frame2d": ("depth", "area"), "matrices": ("scale",)}
            if var not in allowed[kind]:
                raise ValueError(f"a {kind} model offers {', '.join(allowed[kind])}, got {var!r}")
            kw["variables"] = var
        if "members" in rd:
            with _Ctx(src, "redesign", "members"):
                n_el = _n_members(model)
                mem = [_index(m, "a member") for m in rd["members"]]
                bad = [m for m in mem if not 0 <= m < n_el]
                if bad:
                    raise ValueError(f"member {bad[0]} does not exist ({n_el} members, 0-based)")
                if len(set(mem)) != len(mem):
                    raise ValueError("a member is listed twice")
                kw["members"] = mem
        with _Ctx(src, "redesign", "law"):
            law = rd.get("law", "linear")
            if law not in ("linear", "exact"):
                raise ValueError(f"expected 'linear' or 'exact', got {law!r}")
            kw["law"] = law
        known_names = variable_names(model, kw["variables"])
        if "members" in kw:
            known_names = [known_names[i] for i in kw["members"]]
    else:
        for key in ("variables", "members", "law"):
            if key in rd:
                raise _FileError(
                    str(src.error("redesign", key, "applies to FE and matrix models only"))
                )
    for key in ("lower", "upper"):
        v = kw.get(key)
        if isinstance(v, np.ndarray) and known_names is not None and v.size != len(known_names):
            raise _FileError(
                str(
                    src.error(
                        "bounds",
                        key,
                        f"expected one value per design variable ({len(known_names)}: "
                        f"{', '.join(known_names)}), found {v.size}",
                    )
                )
            )
        if isinstance(v, dict):
            bad = [n for n in v if n not in (known_names or [])]
            if bad:
                raise _FileError(
                    str(
                        src.error(
                            "bounds",
                            key,
                            f"unknown design variable {bad[0]!r} "
                            f"(known: {', '.join(known_names or [])})",
                        )
                    )
                )
    if "options" in rd:
        with _Ctx(src, "redesign", "options"):
            if not isinstance(rd["options"], dict):
                raise ValueError("must be a table [redesign.options]")
            bad = sorted(set(rd["options"]) - set(OPTIONS))
            if bad:
                raise ValueError(f"unknown option {bad[0]!r} (known: {', '.join(OPTIONS)})")
            kw.update(rd["options"])
    return ModelFile(
        path=src.name,
        title=str(data.get("title", "")),
        description=str(data.get("description", "")),
        kwargs=kw,
        controller=ctrl,
        data=data,
    )


def _n_members(model: Any) -> int:
    if hasattr(model, "members"):
        return int(np.asarray(model.members).shape[0])
    return len(model.element_names)


def _bound(v: Any) -> Any:
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise ValueError(f"{k}: expected a number, got {x!r}")
            out[str(k)] = float(x)
        return out
    if isinstance(v, str):
        if v in ("inf", "-inf", "none"):
            return None if v == "none" else float(v)
        raise ValueError(f"expected a number, a list or a table of names, got {v!r}")
    a = np.asarray(v, dtype=np.float64)
    if a.ndim > 1:
        raise ValueError("expected a number, a list or a table of names")
    return float(a) if a.ndim == 0 else a


def _structure(st: dict[str, Any], src: _Source, base: Path) -> tuple[Any, str]:
    T = "structure"
    kind = st.get("type")
    if kind not in ("lumped", "truss", "frame2d", "matrices", "opensees"):
        raise _FileError(
            str(
                src.error(
                    T,
                    "type",
                    "expected 'lumped', 'truss', 'frame2d', 'matrices' or 'opensees', "
                    f"got {kind!r}",
                )
            )
        )
    if kind == "opensees":
        return _opensees(st, src, base)
    if kind == "lumped":
        from ..models.lumped import LumpedStructure

        _unknown(src, T, st, {"type", "Bk", "k", "Bd", "d", "Bm", "m"})
        mats: dict[str, np.ndarray] = {}
        with _Ctx(src, T, "Bk"):
            mats["Bk"] = _matrix(st["Bk"])
        nq = mats["Bk"].shape[0]
        for key in ("Bd", "Bm"):
            with _Ctx(src, T, key):
                v = st[key]
                if v == "Bk":
                    mats[key] = mats["Bk"].copy()
                else:
                    mats[key] = _matrix(v, rows=nq)
        vals: dict[str, np.ndarray] = {}
        for key, bk in (("k", "Bk"), ("d", "Bd"), ("m", "Bm")):
            with _Ctx(src, T, key):
                n = mats[bk].shape[1]
                vals[key] = _vector(st[key], n)
                if st.get(key) is not None and np.ndim(st[key]) == 1 and len(st[key]) != n:
                    raise ValueError(f"expected {n} values (one per column of {bk})")
        # LumpedStructure names the argument; attribute its message to the right key
        try:
            model: Any = LumpedStructure(**mats, **vals)
        except InputError as exc:
            key = str(exc).split(":", 1)[0].strip()
            raise _FileError(
                str(src.error(T, key if key in st else None, str(exc).split(":", 1)[-1].strip()))
            ) from None
        return model, kind
    if kind == "matrices":
        from ..models.matrix import MatrixModel

        _unknown(src, T, st, {"type", "M", "K", "elements"})
        mats2: dict[str, Any] = {}
        for key in ("M", "K"):
            with _Ctx(src, T, key):
                v = st[key]
                mats2[key] = _file_matrix(v, base) if isinstance(v, dict) else _matrix(v)
        with _Ctx(src, T, None):
            model = MatrixModel(mats2["M"], mats2["K"])
        els = st.get("elements", [])
        if not isinstance(els, list):
            raise _FileError(
                str(src.error(T, "elements", "must be an array [[structure.elements]]"))
            )
        for i, el in enumerate(els):
            with _Ctx(src, T + ".elements", None):
                if not isinstance(el, dict):
                    raise ValueError(f"element {i}: must be a table")
                bad = sorted(set(el) - {"name", "dofs", "K", "M"})
                if bad:
                    raise ValueError(f"element {i}: unknown key {bad[0]!r} (name, dofs, K, M)")
                dofs = [_index(d, "a DOF") for d in el.get("dofs", [])] or None
                parts = {}
                for key in ("K", "M"):
                    if key in el:
                        v = el[key]
                        parts[key] = _file_matrix(v, base) if isinstance(v, dict) else _matrix(v)
                model.add_element(str(el.get("name", f"e{i + 1}")), dofs=dofs, **parts)
        return model, kind
    # finite elements
    from ..models import fem

    known = {"type", "nodes", "members", "E", "rho", "A", "I", "supports", "sections", "mass"}
    known.add("node_masses")
    _unknown(src, T, st, known)
    with _Ctx(src, T, "nodes"):
        nodes = _matrix(st["nodes"])
    with _Ctx(src, T, "members"):
        raw_members = st["members"]
        if not isinstance(raw_members, list) or not raw_members:
            raise ValueError("expected a list of [node_i, node_j] or [node_i, node_j, section]")
        pairs, secnames = [], []
        for e, mm in enumerate(raw_members):
            if not isinstance(mm, list) or len(mm) not in (2, 3):
                raise ValueError(f"member {e}: expected [node_i, node_j] or [i, j, section]")
            pairs.append([_index(mm[0], "a node"), _index(mm[1], "a node")])
            secnames.append(str(mm[2]) if len(mm) == 3 else None)
    nm = len(pairs)
    props = ("E", "rho", "A", "I") if kind == "frame2d" else ("E", "rho", "A")
    if kind == "truss" and "I" in st:
        raise _FileError(str(src.error(T, "I", "a truss has no second moment of area")))
    per: dict[str, np.ndarray] = {}
    secs = st.get("sections")
    if secs is not None:
        with _Ctx(src, T + ".sections", None):
            if not isinstance(secs, dict) or not secs:
                raise ValueError("expected named tables [structure.sections.NAME]")
            for name, sec in secs.items():
                bad = sorted(set(sec) - set(props))
                if bad:
                    raise ValueError(
                        f"section {name!r}: unknown key {bad[0]!r} ({', '.join(props)})"
                    )
        default = "default" if "default" in secs else (next(iter(secs)) if len(secs) == 1 else None)
        for p in props:
            vals_p = np.empty(nm)
            for e, sname0 in enumerate(secnames):
                sname = sname0 or default
                with _Ctx(src, T, "members"):
                    if sname is None or sname not in secs:
                        raise ValueError(
                            f"member {e}: section {sname!r} is not defined "
                            f"(sections: {', '.join(secs)})"
                        )
                assert sname is not None
                sec = secs[sname]
                if p in sec:
                    with _Ctx(src, T + ".sections." + sname, p):
                        vals_p[e] = float(_vector(sec[p], 1)[0])
                elif p in st:
                    with _Ctx(src, T, p):
                        vals_p[e] = _vector(st[p], nm)[e]
                else:
                    raise _FileError(
                        str(
                            src.error(
                                T + ".sections." + sname, p, f"{p} is not given for this section"
                            )
                        )
                    )
            per[p] = vals_p
    else:
        for p in props:
            with _Ctx(src, T, p):
                if p not in st:
                    raise ValueError(f"{p} is required (a number, or one per member)")
                per[p] = _vector(st[p], nm)
    with _Ctx(src, T, "supports"):
        sup: list[Any] = []
        for item in st.get("supports", []):
            if isinstance(item, list):
                if len(item) != 2:
                    raise ValueError(f"expected a node or [node, direction], got {item!r}")
                sup.append((_index(item[0], "a node"), item[1]))
            else:
                sup.append(_index(item, "a node"))
    nmass = None
    if "node_masses" in st:
        with _Ctx(src, T, "node_masses"):
            nmass = _node_masses(st["node_masses"], len(nodes))
    with _Ctx(src, T, None):
        if kind == "truss":
            mass = st.get("mass", "lumped")
            model = fem.Truss(
                nodes, pairs, per["E"], per["rho"], per["A"], sup, mass, node_masses=nmass
            )
        else:
            mass = st.get("mass", "consistent")
            model = fem.Frame2D(
                nodes, pairs, per["E"], per["rho"], per["A"], per["I"], sup, mass, node_masses=nmass
            )
    return model, kind


def _damping(dm: dict[str, Any], src: _Source, model: Any, kind: str, base: Path) -> Any:
    T = "damping"
    nq = int(model.M.shape[0])
    if kind == "lumped":
        if dm:
            raise _FileError(
                str(
                    src.error(
                        T, None, "a lumped structure has its dampers in Bd and d; remove [damping]"
                    )
                )
            )
        return None
    if not dm:
        raise _FileError(
            str(
                src.error(
                    "",
                    "damping",
                    "FE and matrix models need [damping] (type = 'rayleigh', "
                    "'modal', 'matrix' or 'none')",
                )
            )
        )
    typ = dm.get("type")
    with _Ctx(src, T, "type"):
        if typ not in ("rayleigh", "modal", "matrix", "none"):
            raise ValueError(f"expected 'rayleigh', 'modal', 'matrix' or 'none', got {typ!r}")
    if typ == "none":
        _unknown(src, T, dm, {"type"})
        return np.zeros((nq, nq))
    if typ == "matrix":
        _unknown(src, T, dm, {"type", "D"})
        with _Ctx(src, T, "D"):
            v = dm["D"]
            D = _file_matrix(v, base) if isinstance(v, dict) else _matrix(v, nq, nq)
            return D.toarray() if hasattr(D, "toarray") else D
    _unknown(src, T, dm, {"type", "zeta", "modes"})
    with _Ctx(src, T, "zeta"):
        zeta = dm["zeta"]
    with _Ctx(src, T, "modes" if "modes" in dm else "zeta"):
        if typ == "rayleigh":
            modes = tuple(int(i) for i in dm.get("modes", [0, 1]))
            if len(modes) != 2:
                raise ValueError("expected two mode indices, e.g. [0, -1]")
            return model.damping(zeta, modes=modes)
        return model.damping(zeta, method="modal")


def _actuators(ac: dict[str, Any], src: _Source, model: Any, kind: str) -> np.ndarray:
    T = "actuators"
    nq = int(model.M.shape[0])
    _unknown(src, T, ac, {"B", "coordinates", "at"})
    given = [k for k in ("B", "coordinates", "at") if k in ac]
    if len(given) != 1:
        raise _FileError(
            str(
                src.error(
                    T, given[1] if given[1:] else None, "give exactly one of B, coordinates, at"
                )
            )
        )
    key = given[0]
    with _Ctx(src, T, key):
        if key == "B":
            return _matrix(ac["B"], rows=nq)
        if key == "coordinates":
            idx = [_index(i, "a coordinate") for i in ac["coordinates"]]
            B = np.zeros((nq, len(idx)))
            for j, i in enumerate(idx):
                if not 0 <= i < nq:
                    raise ValueError(f"coordinate {i} does not exist ({nq} coordinates, 0-based)")
                B[i, j] = 1.0
            return B
        if not hasattr(model, "dofs"):
            raise ValueError("'at' needs an FE model with nodes; use B or coordinates")
        from ..models.generators import point_actuators

        places = []
        for item in ac["at"]:
            if not isinstance(item, list) or len(item) != 2:
                raise ValueError(f"expected [node, direction], got {item!r}")
            places.append((_node(item[0], model), _dir(item[1], model)))
        return point_actuators(model, places)


def _dof_rows(model: Any, items: Any, nq: int) -> np.ndarray:
    """Rows selecting (node, direction, quantity) from x = (q, q')."""
    rows = []
    for item in items:
        if not isinstance(item, list) or len(item) != 3:
            raise ValueError(f"expected [node, direction, 'displacement'|'velocity'], got {item!r}")
        node, d, qty = item
        if qty not in _QUANT:
            raise ValueError(f"quantity must be 'displacement' or 'velocity', got {qty!r}")
        i = model.dof_index(_node(node, model), _dir(d, model))
        r = np.zeros(2 * nq)
        r[i + nq * _QUANT[qty]] = 1.0
        rows.append(r)
    if not rows:
        raise ValueError("no outputs given")
    return np.array(rows)


def _sensors(se: dict[str, Any], src: _Source, model: Any, kind: str, nq: int) -> np.ndarray:
    T = "sensors"
    _unknown(src, T, se, {"H", "at"})
    if "H" in se and "at" in se:
        raise _FileError(str(src.error(T, "at", "give H or at, not both")))
    if "at" in se:
        with _Ctx(src, T, "at"):
            if not hasattr(model, "dof_index"):
                raise ValueError("'at' needs an FE model with nodes; use H")
            return _dof_rows(model, se["at"], nq)
    with _Ctx(src, T, "H"):
        h = se.get("H", "full state")
        if isinstance(h, str) and h.lower() not in ("full state", "full-state", "identity"):
            raise ValueError(f"expected 'full state' or a matrix, got {h!r}")
        return _matrix(h, 2 * nq, 2 * nq) if isinstance(h, str) else _matrix(h, cols=2 * nq)


def _controller(
    c: dict[str, Any],
    src: _Source,
    model: Any,
    kind: str,
    B: np.ndarray,
    H: np.ndarray,
    D: np.ndarray,
    R: np.ndarray | None,
    base: Path | None = None,
) -> tuple[np.ndarray | None, dict[str, Any]]:
    from ..analysis import control

    T = "controller"
    typ = c.get("type", "gain" if "G" in c else None)
    nq = int(model.M.shape[0])
    with _Ctx(src, T, "type"):
        if typ not in ("gain", "lqr", "ovc", "statespace", "lqg"):
            raise ValueError(f"expected 'gain', 'lqr', 'ovc', 'statespace' or 'lqg', got {typ!r}")
    if typ == "gain":
        _unknown(src, T, c, {"type", "G"})
        with _Ctx(src, T, "G"):
            return _matrix(c["G"], B.shape[1], H.shape[0]), {"type": "gain"}
    if typ == "statespace":
        return None, _statespace_controller(c, src, B.shape[1], H.shape[0], base or Path("."))
    with _Ctx(src, T, None):
        A, Bs = control.state_space(model.M, D, model.K, B)
    m = B.shape[1]
    if typ == "lqg":
        return None, _lqg_controller(c, src, model, A, Bs, H, m)
    if typ == "lqr":
        _unknown(src, T, c, {"type", "Q", "R"})
        with _Ctx(src, T, "Q"):
            q = c.get("Q", "identity")
            if isinstance(q, dict):
                bad = sorted(set(q) - {"displacement", "velocity"})
                if bad:
                    raise ValueError(f"unknown key {bad[0]!r} (displacement, velocity)")
                wq = np.concatenate(
                    [
                        np.full(nq, float(q.get("displacement", 1.0))),
                        np.full(nq, float(q.get("velocity", 1.0))),
                    ]
                )
                Q = np.diag(wq)
            else:
                Q = _weight(q, 2 * nq)
        with _Ctx(src, T, "R"):
            Rc = _weight(c.get("R", 1.0), m)
        with _Ctx(src, T, None):
            res: Any = control.lqr(A, Bs, Q, Rc)
        K = res.K
        info: dict[str, Any] = {"type": "lqr", "result": res}
    else:
        _unknown(src, T, c, {"type", "outputs", "C", "sigma2", "R", "tol", "max_iter", "beta"})
        with _Ctx(src, T, "outputs" if "outputs" in c else "C"):
            if "outputs" in c:
                if not hasattr(model, "dof_index"):
                    raise ValueError("'outputs' needs an FE model with nodes; use C")
                C = _dof_rows(model, c["outputs"], nq)
            else:
                C = _matrix(c["C"], cols=2 * nq)
        with _Ctx(src, T, "sigma2"):
            s2 = _vector(c["sigma2"], C.shape[0])
        with _Ctx(src, T, "R"):
            Rc = _weight(c.get("R", 1.0), m)
        with _Ctx(src, T, None):
            res = control.ovc(
                A,
                Bs,
                C,
                s2,
                Rc,
                X0=control.impulse_covariance_input(model.M),
                tol=float(c.get("tol", 1e-6)),
                max_iter=int(c.get("max_iter", 500)),
                beta=float(c.get("beta", 1.0)),
            )
        K = res.K
        info = {"type": "ovc", "result": res}
    # full-state u = -K x  ->  G H = -K
    with _Ctx(src, "sensors", "H"):
        G = -K @ np.linalg.pinv(H)
        err = float(np.linalg.norm(G @ H + K)) / max(float(np.linalg.norm(K)), 1e-300)
        if err > 1e-9:
            raise ValueError(
                f"an {str(typ).upper()} controller is full-state feedback u = -K x; the sensors H "
                f"must measure the whole state (G H = -K misses by {err:.1e} relative)"
            )
    return G, info


def _state_weight(q: Any, nq: int) -> np.ndarray:
    """Q over x = (q, q'): "identity", {displacement = a, velocity = b}, a number, a list or
    a matrix."""
    if isinstance(q, dict):
        bad = sorted(set(q) - {"displacement", "velocity"})
        if bad:
            raise ValueError(f"unknown key {bad[0]!r} (displacement, velocity)")
        return np.diag(
            np.concatenate(
                [
                    np.full(nq, float(q.get("displacement", 1.0))),
                    np.full(nq, float(q.get("velocity", 1.0))),
                ]
            )
        )
    return _weight(q, 2 * nq)


def _statespace_controller(
    c: dict[str, Any], src: _Source, nu: int, nz: int, base: Path
) -> dict[str, Any]:
    """[controller] type = "statespace": Ac, Bc, Cc (and Dc, default 0), inline or files."""
    from ..analysis.controller import as_controller

    T = "controller"
    _unknown(src, T, c, {"type", "Ac", "Bc", "Cc", "Dc"})
    mats = []
    for key in ("Ac", "Bc", "Cc", "Dc"):
        with _Ctx(src, T, key):
            if key == "Dc" and key not in c:
                mats.append(np.zeros((nu, nz)))
                continue
            v = c[key]
            a = _file_matrix(v, base) if isinstance(v, dict) else _matrix(v)
            mats.append(np.asarray(a.toarray() if hasattr(a, "toarray") else a, dtype=float))
    with _Ctx(src, T, None):
        ctrl = as_controller(tuple(mats), nu, nz)
    return {"type": "statespace", "controller": ctrl}


def _lqg_controller(
    c: dict[str, Any],
    src: _Source,
    model: Any,
    A: np.ndarray,
    Bs: np.ndarray,
    H: np.ndarray,
    m: int,
) -> dict[str, Any]:
    """[controller] type = "lqg": Q, R (the regulator), W, V (the filter) on y = H x.

    W defaults to "forces" (unit force noise at every coordinate: [0; M⁻¹][0; M⁻¹]ᵀ; a
    number scales it); V (required) is a number (times I), a list (diagonal) or a matrix
    over the measurements."""
    from ..analysis import control

    T = "controller"
    nq = int(model.M.shape[0])
    _unknown(src, T, c, {"type", "Q", "R", "W", "V"})
    with _Ctx(src, T, "Q"):
        Q = _state_weight(c.get("Q", "identity"), nq)
    with _Ctx(src, T, "R"):
        Rc = _weight(c.get("R", 1.0), m)
    with _Ctx(src, T, "W"):
        w = c.get("W", "forces")
        forces = control.impulse_covariance_input(model.M)
        if isinstance(w, str) and w == "forces":
            W = forces
        elif isinstance(w, (int, float)) and not isinstance(w, bool):
            W = float(w) * forces
        else:
            W = _weight(w, 2 * nq)
    with _Ctx(src, T, "V"):
        V = _weight(c["V"], H.shape[0])
    with _Ctx(src, T, None):
        ctrl = control.lqg(A, Bs, H, Q, Rc, W, V)
    return {"type": "lqg", "controller": ctrl, "result": ctrl}


# --------------------------------------------------------------------------------------
# solving (temporary adapter) and the shipped examples
# --------------------------------------------------------------------------------------


def _solve(kw: dict[str, Any]) -> Any:
    """Solve the problem of :func:`load`'s keyword arguments with :func:`pamix.redesign`."""
    kw = dict(kw)
    model = kw.pop("model")
    return redesign(model, **kw)


def variable_names(model: Any, variable: str) -> list[str]:
    """Names of the member design variables: ``A1..`` (area), ``b1..`` (depth), element names."""
    return member_variable_names(model, variable)


_EXAMPLES = {1: "example1.toml", 2: "example2.toml", 3: "example3.toml", 4: "example4.toml"}


def example_names() -> list[str]:
    """File names of the shipped model files (the paper's Examples 1–4)."""
    return [_EXAMPLES[n] for n in sorted(_EXAMPLES)]


def example_path(n: int) -> Path:
    """Path of the shipped model file of the paper's Example ``n`` (1–4)."""
    if n not in _EXAMPLES:
        raise InputError(f"n: the paper's examples are 1, 2, 3 and 4, got {n!r}")
    ref = resources.files("pamix") / "models" / _EXAMPLES[n]
    return Path(str(ref))


def export_examples(directory: str | Path) -> list[Path]:
    """Write the shipped model files into ``directory`` (created if needed); return the paths.

    Existing files of the same name are overwritten.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--export: cannot create {str(d)!r} ({exc.strerror or exc})") from None
    out = []
    for n in sorted(_EXAMPLES):
        p = d / _EXAMPLES[n]
        p.write_text(example_path(n).read_text(encoding="utf-8"), encoding="utf-8")
        out.append(p)
    return out
