r"""Design constraints beyond the bounds of single variables (``constraints=``, ``groups=``).

A redesign's changes :math:`\Delta` of the design variables may be bound by linear rows

.. math:: \text{lower} \le A\,\Delta \le \text{upper}

(:func:`linear`), by the change of the total mass (:func:`mass`: :math:`\sum \Delta m` for a
lumped structure, :math:`\sum \rho L \Delta A` over truss and frame members, the exact
linearisation :math:`\sum \rho L (A/b)\Delta b` for depths), and variables may be tied to
change together (``groups=[["A3", "A7"], ...]``: equal changes). The exact solver honours
them with multipliers in its KKT certificate; Algorithms 1 and 2 refuse them
(:class:`pamix.InputError`).

>>> import pamix
>>> ex = pamix.examples.paper_example(2)
>>> res = pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower,
...                      constraints=[pamix.constraints.mass(upper=0.1)])
>>> bool(sum(res.dm) <= 0.1 + 1e-9)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["Linear", "Mass", "linear", "mass", "Rows", "assemble"]


@dataclass(frozen=True)
class Rows:
    """Constraint rows over the design variables: ``lower <= A @ delta <= upper``."""

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: list[str]

    def record(self) -> dict[str, Any]:
        """The rows as plain arrays and lists (result files)."""
        return {"A": self.A, "lower": self.lower, "upper": self.upper, "names": list(self.names)}


def _side(name: str, v: Any, n: int, default: float) -> np.ndarray:
    if v is None:
        return np.full(n, default)
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"constraints: {name}: cannot be converted to floats ({exc})") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(f"constraints: {name}: expected {n} values, found shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise InputError(f"constraints: {name}: contains NaN")
    if np.any(arr == -default):
        raise InputError(
            f"constraints: {name}: {-default:+} excludes every value (leave it out, or None, "
            "for no bound)"
        )
    return arr


@dataclass(frozen=True)
class Linear:
    """``lower <= A @ delta <= upper`` on the changes of the design variables (:func:`linear`)."""

    A: Any
    lower: Any = None
    upper: Any = None
    name: str | None = None

    def rows(self, names: list[str], mass: np.ndarray | None = None) -> Rows:
        """The rows over the design variables ``names`` (in their order)."""
        nv = len(names)
        label = self.name or "linear"
        if isinstance(self.A, dict):
            unknown = [k for k in self.A if k not in names]
            if unknown:
                raise InputError(
                    f"constraints: {label}: unknown variable {unknown[0]!r} "
                    f"(known: {', '.join(names[:12])}{', ...' if nv > 12 else ''})"
                )
            A = np.zeros((1, nv))
            for k, v in self.A.items():
                A[0, names.index(k)] = float(v)
        else:
            try:
                A = np.asarray(self.A, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InputError(f"constraints: {label}: A: not a float array ({exc})") from None
            if A.ndim == 1:
                A = A[None, :]
            if A.ndim != 2 or A.shape[1] != nv:
                raise InputError(
                    f"constraints: {label}: A must have {nv} columns (one per design variable: "
                    f"{', '.join(names[:6])}{', ...' if nv > 6 else ''}), found shape {A.shape}"
                )
        if not np.all(np.isfinite(A)):
            raise InputError(f"constraints: {label}: A contains non-finite entries")
        nc = A.shape[0]
        lo = _side(f"{label}: lower", self.lower, nc, -np.inf)
        hi = _side(f"{label}: upper", self.upper, nc, np.inf)
        if self.lower is None and self.upper is None:
            raise InputError(f"constraints: {label}: give lower, upper or both")
        row_names = [label] if nc == 1 else [f"{label}[{i}]" for i in range(nc)]
        return Rows(A, lo, hi, row_names)


@dataclass(frozen=True)
class Mass:
    """``lower <= Δ(total mass) <= upper`` (:func:`mass`)."""

    lower: float | None = None
    upper: float | None = None

    def rows(self, names: list[str], mass: np.ndarray | None = None) -> Rows:
        """The row of the model's mass coefficients (``DesignSpace.mass``)."""
        if mass is None:
            raise InputError(
                "constraints: mass: this model does not know the mass of its design variables "
                "(pamix.redesign of a LumpedStructure, Truss or Frame2D does; otherwise give the "
                "row with pamix.constraints.linear)"
            )
        if self.lower is None and self.upper is None:
            raise InputError("constraints: mass: give lower, upper or both")
        row = np.asarray(mass, dtype=np.float64).reshape(1, -1)
        if row.shape[1] != len(names):
            raise InputError(
                f"constraints: mass: the model gave {row.shape[1]} coefficients for "
                f"{len(names)} design variables"
            )
        lo = _side("mass: lower", self.lower, 1, -np.inf)
        hi = _side("mass: upper", self.upper, 1, np.inf)
        return Rows(row, lo, hi, ["mass"])


def linear(A: Any, lower: Any = None, upper: Any = None, name: str | None = None) -> Linear:
    """Linear constraints ``lower <= A @ delta <= upper`` on the changes of the design variables.

    Parameters
    ----------
    A : (n_c, n_v) or (n_v,) array_like, or dict name -> coefficient
        One row per constraint over the design variables, in their order (``res.names``:
        k1.., d1.., m1.. for lumped structures, A1.. or b1.. for members); a dict gives one
        row by variable name.
    lower, upper : scalar or (n_c,) array_like, optional
        Bounds (None: none; equal values make an equality).
    name : str, optional
        A name for messages (default "linear").
    """
    return Linear(A, lower, upper, name)


def mass(lower: float | None = None, upper: float | None = None) -> Mass:
    r"""Bound the change of the total mass: ``lower <= Δm_total <= upper``.

    Σ Δm over the masses of a lumped structure; Σ ρ L ΔA over truss and frame members; for
    depths of a rectangular section of fixed width (A = w b) Σ ρ L (A/b) Δb, exact since the
    mass is linear in b. In the model's mass unit.
    """
    return Mass(lower, upper)


def _group_rows(groups: Any, names: list[str]) -> Rows:
    """Rows e_a − e_b = 0 tying each group's variables to equal changes (groups that share
    a variable merge)."""
    if isinstance(groups, (str, bytes)) or not isinstance(groups, Sequence):
        raise InputError('groups: expected a list of lists of variable names, e.g. [["A3", "A7"]]')
    parent = list(range(len(names)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for gi, grp in enumerate(groups):
        if isinstance(grp, (str, bytes)) or not isinstance(grp, Sequence) or len(grp) < 2:
            raise InputError(
                f"groups: group {gi} must list at least two variable names, got {grp!r}"
            )
        idx = []
        for n in grp:
            if n not in names:
                raise InputError(
                    f"groups: group {gi}: unknown variable {n!r} (known: "
                    f"{', '.join(names[:12])}{', ...' if len(names) > 12 else ''})"
                )
            idx.append(names.index(n))
        for j in idx[1:]:
            parent[find(j)] = find(idx[0])
    members: dict[int, list[int]] = {}
    for i in range(len(names)):
        members.setdefault(find(i), []).append(i)
    rows, labels = [], []
    for grp in members.values():
        for j in grp[1:]:
            r = np.zeros(len(names))
            r[grp[0]], r[j] = 1.0, -1.0
            rows.append(r)
            labels.append(f"group: Δ{names[grp[0]]} = Δ{names[j]}")
    A = np.array(rows) if rows else np.zeros((0, len(names)))
    z = np.zeros(len(rows))
    return Rows(A, z, z.copy(), labels)


def assemble(
    constraints: Any, groups: Any, names: list[str], mass: np.ndarray | None = None
) -> Rows | None:
    """All rows of ``constraints`` (objects of :func:`linear` and :func:`mass`) and
    ``groups`` over the design variables ``names``; None when there are none."""
    parts: list[Rows] = []
    if constraints is not None:
        if isinstance(constraints, (Linear, Mass)):
            constraints = [constraints]
        if isinstance(constraints, (str, bytes)) or not isinstance(constraints, Sequence):
            raise InputError(
                "constraints: expected a list of pamix.constraints.linear(...) and "
                f"pamix.constraints.mass(...), got {type(constraints).__name__}"
            )
        for c in constraints:
            if not isinstance(c, (Linear, Mass)):
                raise InputError(
                    "constraints: expected pamix.constraints.linear(...) or "
                    f"pamix.constraints.mass(...), got {type(c).__name__}"
                )
            parts.append(c.rows(names, mass))
    if groups is not None:
        parts.append(_group_rows(groups, names))
    parts = [p for p in parts if p.A.shape[0] > 0]
    if not parts:
        return None
    used: dict[str, int] = {}
    labels = []
    for p in parts:
        for n in p.names:
            used[n] = used.get(n, 0) + 1
            labels.append(n if used[n] == 1 else f"{n} #{used[n]}")
    return Rows(
        np.vstack([p.A for p in parts]),
        np.concatenate([p.lower for p in parts]),
        np.concatenate([p.upper for p in parts]),
        labels,
    )
