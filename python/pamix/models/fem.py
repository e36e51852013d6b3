r"""Finite-element trusses and plane frames (element matrices and assembly in Rust).

Models expose the mass and stiffness matrices over the free DOFs, the DOF list, natural
frequencies, Rayleigh damping, and the split of every member's stiffness and mass into
*elementary rank-one terms* :math:`w_t a_t a_t^T` that the redesign uses as its parameters:

.. math:: K = \sum_{t \in \text{stiffness}} w_t a_t a_t^T, \qquad
          M = \sum_{t \in \text{mass}} w_t a_t a_t^T .

Elements
--------
* Truss bar (2-D or 3-D): :math:`K_e = (EA/L)\, c c^T`, :math:`c = [-e; e]`; lumped mass
  :math:`\rho A L/2` per translational DOF, or consistent mass
  :math:`\rho A L/6\,[2\;1;1\;2]\otimes I`.
* Plane beam-column (x, y, θz per node): axial bar + Euler–Bernoulli beam, consistent mass
  (cubic Hermite bending, linear axial). Stiffness has rank 3 (axial, symmetric and
  antisymmetric bending); mass has rank 6.

Units are the caller's: any consistent set (the paper's Example 4 uses lbf, in, s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np

from .. import _core
from .._validate import as_matrix, as_vector
from ..errors import InputError
from .base import (
    MASS,
    STIFFNESS,
    DesignSpace,
    ModalModel,
    TermColumns,
    rayleigh_coefficients,
)
from .opensees import read_opensees, with_tags

__all__ = ["Truss", "Frame2D", "ElementaryTerms", "rayleigh_coefficients", "from_opensees"]

_DIRS_TRUSS = {"x": 0, "y": 1, "z": 2}
_DIRS_FRAME = {"x": 0, "y": 1, "rz": 2, "theta": 2}


def _parse_fixed(fixed: Any, nnodes: int, dpn: int, names: dict[str, int]) -> np.ndarray:
    """``fixed`` items: an int (node fully fixed) or a pair (node, direction)."""
    out: list[tuple[int, int]] = []
    if fixed is None:
        fixed = ()
    if isinstance(fixed, (int, np.integer)):
        fixed = (fixed,)
    for item in fixed:
        if isinstance(item, (int, np.integer)):
            node = int(item)
            if not 0 <= node < nnodes:
                raise InputError(f"fixed: node {node} does not exist ({nnodes} nodes, 0-based)")
            out.extend((node, d) for d in range(dpn))
            continue
        try:
            node, d = item
        except (TypeError, ValueError):
            raise InputError(
                f"fixed: each item must be a node index or a (node, direction) pair, got {item!r}"
            ) from None
        if isinstance(d, str):
            if d not in names:
                raise InputError(f"fixed: unknown direction {d!r} (use one of {sorted(names)})")
            d = names[d]
        if not 0 <= int(node) < nnodes:
            raise InputError(f"fixed: node {int(node)} does not exist ({nnodes} nodes, 0-based)")
        if not 0 <= int(d) < dpn:
            raise InputError(
                f"fixed: node {int(node)} direction {d} does not exist ({dpn} per node)"
            )
        out.append((int(node), int(d)))
    out = sorted(set(out))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _parse_node_masses(node_masses: Any, nnodes: int, dpn: int, ntrans: int) -> np.ndarray:
    """``node_masses``: {node: m} (m on every translation) or {node: (per-DOF values)}, or an
    (n_nodes, dpn) array; returns one value per global DOF (node·dpn + dir), or an empty array."""
    if node_masses is None:
        return np.zeros(0)
    out = np.zeros((nnodes, dpn))
    if isinstance(node_masses, dict):
        for node, val in node_masses.items():
            try:
                k = int(node)
            except (TypeError, ValueError):
                raise InputError(f"node_masses: {node!r} is not a node index") from None
            if not 0 <= k < nnodes or k != node:
                raise InputError(
                    f"node_masses: node {node!r} does not exist ({nnodes} nodes, 0-based)"
                )
            v = np.atleast_1d(np.asarray(val, dtype=float))
            if v.size == 1:
                out[k, :ntrans] = v[0]
            elif v.size == dpn:
                out[k] = v
            else:
                raise InputError(
                    f"node_masses: node {k} needs one mass or {dpn} values (one per DOF), got {v.size}"
                )
    else:
        try:
            arr = np.asarray(node_masses, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"node_masses: cannot be converted to a float array ({exc})") from None
        if arr.shape != (nnodes, dpn):
            raise InputError(
                f"node_masses: expected a dict node -> mass or shape ({nnodes}, {dpn}), found {arr.shape}"
            )
        out[:] = arr
    return out.ravel()


def _mass_flags(mass: Any, nm: int, default: str) -> np.ndarray:
    """``mass``: "lumped" / "consistent" for every member, or one of them per member."""
    kinds = (
        [default if mass is None else mass] if isinstance(mass, (str, type(None))) else list(mass)
    )
    if len(kinds) not in (1, nm) or any(k not in ("lumped", "consistent") for k in kinds):
        raise InputError(
            f"mass: expected 'lumped' or 'consistent', or one of them per member ({nm}), got {mass!r}"
        )
    return np.array([k == "consistent" for k in kinds] * (nm if len(kinds) == 1 else 1), dtype=bool)


def _names(what: str, names: Any, n: int) -> list[Any] | None:
    if names is None:
        return None
    out = list(names)
    if len(out) != n or len(set(out)) != n:
        raise InputError(
            f"{what}: expected {n} distinct names, got {len(out)} ({len(set(out))} distinct)"
        )
    return out


def _parse_nodes(nodes: Any) -> np.ndarray:
    try:
        arr = np.asarray(nodes, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"nodes: cannot be converted to a float array ({exc})") from None
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise InputError(f"nodes: expected shape (n_nodes, dim), found {arr.shape}")
    return np.ascontiguousarray(arr)


def _parse_members(members: Any, nnodes: int) -> np.ndarray:
    try:
        arr = np.asarray(members)
    except (TypeError, ValueError) as exc:
        raise InputError(f"members: cannot be converted to an array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise InputError(f"members: expected shape (n_members, 2), found {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr.astype(float))) or np.any(arr != np.round(arr)):
            raise InputError("members: node indices must be integers")
    arr = arr.astype(np.int64)
    bad = np.argwhere((arr < 0) | (arr >= nnodes))
    if bad.size:
        e, k = (int(v) for v in bad[0])
        raise InputError(
            f"members: member {e} names node {int(arr[e, k])}, but there are only {nnodes} "
            "nodes (0-based)"
        )
    return np.ascontiguousarray(arr)


def _member_indices(members: Any, all_names: list[str]) -> np.ndarray:
    """Sorted unique member indices of ``members`` (None: all; indices or names)."""
    nm = len(all_names)
    if members is None:
        return np.arange(nm)
    idx_list = []
    for mem in np.atleast_1d(np.asarray(members, dtype=object)):
        if isinstance(mem, str):
            if mem not in all_names:
                raise InputError(
                    f"members: unknown member {mem!r} (names are {all_names[0]}..{all_names[-1]})"
                )
            idx_list.append(all_names.index(mem))
        else:
            try:
                k = int(mem)
            except (TypeError, ValueError):
                raise InputError(f"members: {mem!r} is not a member index or name") from None
            if not 0 <= k < nm or k != mem:
                raise InputError(f"members: index {mem!r} out of range 0..{nm - 1}")
            idx_list.append(k)
    idx = np.unique(np.asarray(idx_list, dtype=np.int64))
    if idx.size == 0:
        raise InputError("members: no member given")
    return idx


@dataclass(frozen=True)
class ElementaryTerms:
    r"""Rank-one split of a model: :math:`K = \sum w_t a_t a_t^T` (stiffness terms),
    :math:`M = \sum w_t a_t a_t^T` (mass terms).

    Attributes
    ----------
    columns : TermColumns
        The vectors :math:`a_t` over the free DOFs, as sparse columns (a member touches a
        few DOFs); what the redesign passes to the core.
    weights : (n_t,) ndarray
        Current coefficient :math:`w_t > 0`.
    kind : (n_t,) ndarray of str
        ``"stiffness"`` or ``"mass"``.
    member : (n_t,) ndarray of int
        The member the term belongs to.
    prop : (n_t,) ndarray of str
        ``"A"`` (weight ∝ area: axial stiffness, mass) or ``"I"`` (∝ second moment: bending).
    """

    columns: TermColumns
    weights: np.ndarray
    kind: np.ndarray
    member: np.ndarray
    prop: np.ndarray

    @property
    def vectors(self) -> np.ndarray:
        """The vectors :math:`a_t` as a dense ``(n_q, n_t)`` array (column t is :math:`a_t`):
        built on each access, n_q · n_t doubles — use :attr:`columns` on large models."""
        return self.columns.toarray()

    @property
    def n_terms(self) -> int:
        return int(self.weights.shape[0])

    def matrix(self, kind: str) -> np.ndarray:
        """Rebuild ``K`` (kind="stiffness") or ``M`` (kind="mass") from the terms."""
        return self.columns.weighted_sum(self.weights, self.kind == kind)

    def __repr__(self) -> str:
        ns = int(np.sum(self.kind == "stiffness"))
        return (
            f"ElementaryTerms({self.n_terms} terms: {ns} stiffness, "
            f"{self.n_terms - ns} mass, over {self.columns.shape[0]} DOFs)"
        )


@dataclass(eq=False)
class LinkingTriplets:
    """A sparse linking matrix as (row, col, data) triplets of shape ``shape`` (the
    coordinate form the redesign reads through ``tocoo()``; ``toarray()`` gives it dense)."""

    row: np.ndarray
    col: np.ndarray
    data: np.ndarray
    shape: tuple[int, int]

    def tocoo(self) -> LinkingTriplets:
        return self

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        out[self.row, self.col] = self.data
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinkingTriplets):
            return NotImplemented
        return tuple(self.shape) == tuple(other.shape) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("row", "col", "data")
        )


class FEModel(ModalModel):
    """What trusses and frames share: matrices, DOFs, modal quantities, elementary terms
    and the member design variables."""

    _dir_names: tuple[str, ...] = ()
    #: Other names of directions (``"theta"`` for a frame's rotation).
    _dir_aliases: dict[str, int] = {}
    #: The member design variables the model offers, its default first.
    variables: tuple[str, ...] = ("area",)
    #: The mass formulation: "lumped" / "consistent", or one of them per member.
    mass: str | Sequence[str]

    def __init__(
        self,
        raw: dict[str, Any],
        nodes: np.ndarray,
        members: np.ndarray,
        E: np.ndarray,
        rho: np.ndarray,
        A: np.ndarray,
        fixed: np.ndarray,
        node_masses: np.ndarray,
        node_names: list[Any] | None = None,
        member_names: list[Any] | None = None,
    ) -> None:
        self._raw = raw
        dpn = 3 if isinstance(self, Frame2D) else nodes.shape[1]
        #: fixed, non-designed node masses, (n_nodes, DOFs per node); zero where none
        self.node_masses = (
            node_masses.reshape(-1, dpn) if node_masses.size else np.zeros((nodes.shape[0], dpn))
        )
        self.node_names = node_names
        self.member_names = member_names
        self.nodes = nodes
        self.members = members
        self.E, self.rho, self.A = E, rho, A
        self.fixed = fixed
        self._freq: np.ndarray | None = None
        self._modes: np.ndarray | None = None

    # -- matrices -------------------------------------------------------------------------
    @property
    def M(self) -> np.ndarray:
        """Mass matrix over the free DOFs (symmetric positive definite)."""
        return self._raw["M"]

    @property
    def K(self) -> np.ndarray:
        """Stiffness matrix over the free DOFs (symmetric positive definite)."""
        return self._raw["K"]

    @property
    def dofs(self) -> list[tuple[int, int]]:
        """(node, direction) of each free DOF, in the order of the rows of M and K.

        Directions are integers as in ``fixed``: 0 = x, 1 = y, 2 = z (truss) or θz (frame);
        :attr:`dof_labels` gives them as names."""
        return [(int(n), int(d)) for n, d in self._raw["dofs"]]

    @property
    def dof_labels(self) -> list[tuple[int, str]]:
        """(node, direction name) of each free DOF, e.g. ``(3, "rz")``."""
        return [(int(n), self._dir_names[int(d)]) for n, d in self._raw["dofs"]]

    @property
    def n_dofs(self) -> int:
        return int(self.M.shape[0])

    @property
    def lengths(self) -> np.ndarray:
        """Member lengths."""
        return self._raw["lengths"]

    def node_index(self, name: Any) -> int:
        """0-based index of the node called ``name`` (e.g. an OpenSees node tag); without
        ``node_names`` the name is the index."""
        if self.node_names is None:
            k = int(name)
            if not 0 <= k < self.nodes.shape[0]:
                raise InputError(f"node: {name!r} does not exist ({self.nodes.shape[0]} nodes)")
            return k
        try:
            return self.node_names.index(name)
        except ValueError:
            raise InputError(f"node: no node is called {name!r}") from None

    def member_index(self, name: Any) -> int:
        """0-based index of the member called ``name`` (e.g. an OpenSees element tag)."""
        if self.member_names is None:
            k = int(name)
            if not 0 <= k < self.members.shape[0]:
                raise InputError(
                    f"member: {name!r} does not exist ({self.members.shape[0]} members)"
                )
            return k
        try:
            return self.member_names.index(name)
        except ValueError:
            raise InputError(f"member: no member is called {name!r}") from None

    def node_label(self, k: int) -> str:
        """How pictures and messages name node ``k`` (its name, else its number from 1)."""
        return str(self.node_names[k]) if self.node_names is not None else str(k + 1)

    def member_label(self, e: int) -> str:
        """How pictures name member ``e`` (its name, else its number from 1)."""
        return str(self.member_names[e]) if self.member_names is not None else str(e + 1)

    def dof_index(self, node: int, direction: str | int) -> int:
        """Row of M and K of the free DOF (node, direction)."""
        names = {n: k for k, n in enumerate(self._dir_names)}
        names.update(self._dir_aliases)
        d = names.get(direction, -1) if isinstance(direction, str) else int(direction)
        try:
            return self.dofs.index((int(node), d))
        except ValueError:
            raise InputError(
                f"dof: node {node} direction {d!r} is fixed or does not exist"
            ) from None

    # -- elementary terms -----------------------------------------------------------------
    def terms(self) -> ElementaryTerms:
        """The rank-one split of K and M (see :class:`ElementaryTerms`)."""
        r = self._raw
        return ElementaryTerms(
            columns=TermColumns(r["term_ptr"], r["term_idx"], r["term_val"], len(r["dofs"])),
            weights=r["term_weight"],
            kind=np.where(r["term_is_mass"] == 1, "mass", "stiffness"),
            member=r["term_member"],
            prop=np.where(r["term_is_inertia"] == 1, "I", "A"),
        )

    # -- design variables ---------------------------------------------------------------
    def _law(self, variable: str | None) -> tuple[np.ndarray, np.ndarray]:
        """(x0, p): current design-variable values per member and the exponent per term,
        so that every term weight follows w_t(x) = w_t0 · (x_m / x_m0)^p_t."""
        variable = self._variable(variable, "variable")
        tr = self.terms()
        if variable == "area":
            return self.A.copy(), np.ones(tr.n_terms)
        inertia = getattr(self, "I", None)
        if variable == "depth" and inertia is not None:
            # rectangular section of fixed width w: A = w b, I = w b³/12
            b0 = np.sqrt(12.0 * np.asarray(inertia, dtype=float) / self.A)
            return b0, np.where(tr.prop == "I", 3.0, 1.0)
        raise InputError(f"variable: expected 'area' or 'depth', got {variable!r}")

    def _variable(self, variable: str | None, arg: str) -> str:
        """The member variable ``variable`` (None: the model's default), or InputError."""
        if variable is None:
            return self.variables[0]
        if variable not in ("area", "depth"):
            raise InputError(f"{arg}: expected 'area' or 'depth', got {variable!r}")
        if variable not in self.variables:
            raise InputError(f"{arg}: 'depth' needs a Frame2D (a truss member has no I)")
        return variable

    def design_values(self, variable: str | None = None) -> np.ndarray:
        """Current values of the member design variables (area A, or depth b = √(12 I/A));
        ``variable`` defaults to the model's first (:attr:`variables`)."""
        return self._law(variable)[0]

    def term_weights(self, x: Any, variable: str | None = None) -> np.ndarray:
        r"""Exact term weights for member variables ``x``: area (truss or frame with I ∝ A
        is not offered) :math:`w_t \propto A`; depth of a rectangular section of fixed width
        (:math:`A = w b`, :math:`I = w b^3/12`): axial and mass terms :math:`\propto b`, bending
        terms :math:`\propto b^3`."""
        x0, p = self._law(variable)
        xv = as_vector("x", x, x0.shape[0])
        tr = self.terms()
        return tr.weights * (xv[tr.member] / x0[tr.member]) ** p

    def linking(self, x: Any | None = None, variable: str | None = None) -> np.ndarray:
        r"""Linking matrix :math:`T = \partial w / \partial x` (n_terms × n_members) at ``x``
        (default: the current design): a change Δx of the member variables changes the term
        weights by :math:`T\,\Delta x` to first order (the paper's treatment)."""
        x0, p = self._law(variable)
        xv = x0 if x is None else as_vector("x", x, x0.shape[0])
        tr = self.terms()
        m = tr.member
        T = np.zeros((tr.n_terms, x0.shape[0]))
        T[np.arange(tr.n_terms), m] = tr.weights * p * xv[m] ** (p - 1) / x0[m] ** p
        return T

    def _linking_columns(self, variable: str, idx: np.ndarray) -> LinkingTriplets:
        """The columns ``idx`` of :meth:`linking` at the current design as triplets (one
        non-zero per term: the dense n_terms × n_members array is never formed)."""
        x0, p = self._law(variable)
        tr = self.terms()
        m = tr.member
        col = np.full(x0.shape[0], -1, dtype=np.int64)
        col[idx] = np.arange(len(idx))
        keep = np.flatnonzero(col[m] >= 0)
        vals = tr.weights[keep] * p[keep] * x0[m[keep]] ** (p[keep] - 1) / x0[m[keep]] ** p[keep]
        nz = vals != 0
        return LinkingTriplets(
            row=keep[nz].astype(np.int64),
            col=col[m[keep[nz]]],
            data=vals[nz].astype(np.float64),
            shape=(tr.n_terms, len(idx)),
        )

    def design_space(
        self, D: Any = None, variables: str | None = None, members: Any = None, law: str = "linear"
    ) -> DesignSpace:
        """The redesign's view of this model: one design variable per member in ``members``
        (default all; 0-based indices or names such as "A3"), ``variables`` ("area" or, for
        frames, "depth"; default :attr:`variables`\\ [0]), its stiffness and mass terms moved
        together through the linking matrix; the damping ``D`` (default 0) stays fixed.
        ``law="exact"`` adds the arrays of the exact section law for the core."""
        var = self._variable(variables, "variables")
        sym = {"area": "A", "depth": "b"}[var]
        nm = self.members.shape[0]
        all_names = [f"{sym}{m + 1}" for m in range(nm)]
        idx = _member_indices(members, all_names)
        nq = self.n_dofs
        Dm = np.zeros((nq, nq)) if D is None else as_matrix("D", D, (nq, nq))
        tr = self.terms()
        x0_all, power = self._law(var)
        arrays = None
        if law == "exact":
            arrays = {
                "law_member": np.asarray(tr.member, dtype=np.int64),
                "law_power": np.asarray(power, dtype=np.float64),
                "law_w0": np.asarray(tr.weights, dtype=np.float64),
                "law_x0": np.asarray(x0_all, dtype=np.float64),
                "law_vars": np.asarray(idx, dtype=np.int64),
            }
        return DesignSpace(
            M=self.M,
            D=Dm,
            K=self.K,
            terms=tr.columns,
            kinds=np.where(tr.kind == "mass", MASS, STIFFNESS).astype(np.int64),
            T=self._linking_columns(var, idx),
            s=x0_all[idx],
            names=[all_names[m] for m in idx],
            labels=[f"{d} at node {self.node_label(n)}" for n, d in self.dof_labels],
            law=arrays,
            law_name=law,
        )

    # -- drawing --------------------------------------------------------------------------
    def plot(
        self,
        ax: Any = None,
        values: Sequence[float] | None = None,
        label: str = "",
        numbers: bool = True,
        cmap: str = "coolwarm",
    ) -> Any:
        """Draw the members (numbered from 1, as in the paper's figures), optionally coloured
        by ``values`` (one per member, e.g. the redesign's changes). Needs matplotlib."""
        import matplotlib.pyplot as plt
        from matplotlib import colors

        if self.nodes.shape[1] != 2:
            raise InputError("plot: only 2-D models can be drawn")
        if ax is None:
            _, ax = plt.subplots(figsize=(7, 5))
        nm = self.members.shape[0]
        vals = None if values is None else as_vector("values", values, nm)
        if vals is not None:
            vmax = float(np.max(np.abs(vals))) or 1.0
            norm = colors.TwoSlopeNorm(vmin=-vmax, vcenter=0.0, vmax=vmax)
            cm = plt.get_cmap(cmap)
        for e, (i, j) in enumerate(self.members):
            p, q = self.nodes[i], self.nodes[j]
            col = "k" if vals is None else cm(norm(vals[e]))
            ax.plot([p[0], q[0]], [p[1], q[1]], "-", color=col, lw=4 if vals is not None else 2)
            if numbers:
                mid = 0.5 * (p + q)
                lab = self.member_label(e)
                txt = lab if vals is None else f"{lab}\n{vals[e]:+.3g}"
                ax.text(
                    mid[0],
                    mid[1],
                    txt,
                    ha="center",
                    va="center",
                    fontsize=8,
                    bbox={"boxstyle": "round", "fc": "w", "alpha": 0.8},
                )
        fixed_nodes = sorted({int(n) for n, _ in self.fixed})
        ax.plot(self.nodes[:, 0], self.nodes[:, 1], "o", color="0.3", ms=5)
        if fixed_nodes:
            ax.plot(self.nodes[fixed_nodes, 0], self.nodes[fixed_nodes, 1], "s", color="k", ms=9)
        for k, p in enumerate(self.nodes):
            ax.annotate(
                f"n{self.node_label(k)}",
                p,
                textcoords="offset points",
                xytext=(6, 6),
                fontsize=8,
                color="0.3",
            )
        if vals is not None:
            sm = plt.cm.ScalarMappable(norm=norm, cmap=cm)
            ax.figure.colorbar(sm, ax=ax, label=label or "change")
        ax.set_aspect("equal")
        ax.margins(0.1)
        return ax

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from ..html import model_html

        return model_html(self)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.nodes.shape[0]} nodes, {self.members.shape[0]} "
            f"members, {self.n_dofs} free DOFs)"
        )


class Truss(FEModel):
    r"""Bar elements in 2-D or 3-D (the dimension is taken from the node coordinates).

    Parameters
    ----------
    nodes : (n_nodes, 2 or 3) array_like
        Node coordinates.
    members : (n_members, 2) array_like of int
        0-based node index pairs.
    E, rho, A : float or (n_members,) array_like
        Young's modulus, mass density (≥ 0) and cross-section area (> 0); a scalar broadcasts.
    fixed : sequence
        Supports: a node index fixes the node fully; a pair (node, direction) fixes one DOF
        (direction 0/1/2 or "x"/"y"/"z").
    mass : {"lumped", "consistent"} or sequence of them (one per member)
        Lumped: ρAL/2 per translational DOF at each end. Consistent: ρAL/6 [2 1; 1 2] ⊗ I.
    node_masses : dict or (n_nodes, dim) array_like, optional
        Fixed, non-designed masses (equipment, payloads): ``{node: m}`` puts m on every
        translation of the node, ``{node: (mx, my[, mz])}`` one per DOF. They enter M but no
        design variable moves them. A member may then be massless (``rho`` 0).
    node_names, member_names : sequence, optional
        Names of the nodes and members (e.g. OpenSees tags) used by :meth:`node_index`,
        :meth:`member_index` and the pictures.

    Examples
    --------
    >>> import pamix.fem as fem
    >>> t = fem.Truss([[0, 0], [4, 0], [0, 3]], [[0, 1], [1, 2], [0, 2]], E=1.0, rho=1.0,
    ...               A=1.0, fixed=[0, 2])
    >>> t.dofs, t.dof_labels
    ([(1, 0), (1, 1)], [(1, 'x'), (1, 'y')])
    """

    def __init__(
        self,
        nodes: Any,
        members: Any,
        E: Any,
        rho: Any,
        A: Any,
        fixed: Any = (),
        mass: str | Sequence[str] = "lumped",
        *,
        node_masses: Any = None,
        node_names: Sequence[Any] | None = None,
        member_names: Sequence[Any] | None = None,
    ) -> None:
        nd = _parse_nodes(nodes)
        dim = nd.shape[1]
        if dim not in (2, 3):
            raise InputError(f"nodes: a truss needs 2 or 3 coordinates per node, found {dim}")
        self._dir_names = ("x", "y", "z")[:dim]
        mem = _parse_members(members, nd.shape[0])
        nm = mem.shape[0]
        E_, rho_, A_ = (as_vector(n, v, nm) for n, v in (("E", E), ("rho", rho), ("A", A)))
        flags = _mass_flags(mass, nm, "lumped")
        names = {k: v for k, v in _DIRS_TRUSS.items() if v < dim}
        fx = _parse_fixed(fixed, nd.shape[0], dim, names)
        nmass = _parse_node_masses(node_masses, nd.shape[0], dim, dim)
        raw = _core.fem_truss(nd, mem, E_, rho_, A_, fx, flags, nmass)
        super().__init__(
            raw,
            nd,
            mem,
            E_,
            rho_,
            A_,
            fx,
            nmass,
            _names("node_names", node_names, nd.shape[0]),
            _names("member_names", member_names, nm),
        )
        self.mass = mass

    def member_forces(self, u: Any) -> np.ndarray:
        r"""Axial force of each member (tension > 0) for free-DOF displacements ``u``:
        :math:`N = (EA/L)\, e^T (u_j - u_i)`."""
        uv = as_vector("u", u, self.n_dofs)
        dim = self.nodes.shape[1]
        full = np.zeros(self.nodes.shape[0] * dim)
        for k, (n, d) in enumerate(self._raw["dofs"]):
            full[n * dim + d] = uv[k]
        full = full.reshape(-1, dim)
        i, j = self.members[:, 0], self.members[:, 1]
        e = (self.nodes[j] - self.nodes[i]) / self.lengths[:, None]
        return self.E * self.A / self.lengths * np.einsum("ij,ij->i", e, full[j] - full[i])


class Frame2D(FEModel):
    r"""Plane beam-column elements: axial bar + Euler–Bernoulli beam, consistent (default) or
    lumped mass, DOFs (x, y, θz) per node (the paper's Example 4 model).

    Parameters
    ----------
    nodes : (n_nodes, 2) array_like
    members : (n_members, 2) array_like of int
        0-based node index pairs.
    E, rho, A, I : float or (n_members,) array_like
        Young's modulus, density (≥ 0), area and second moment of area (> 0); scalars
        broadcast.
    fixed : sequence
        A node index (clamped: x, y and θz fixed) or (node, direction) pairs with direction
        0/1/2 or "x"/"y"/"rz" (a pin is ``(n, "x"), (n, "y")``).
    mass : {"consistent", "lumped"} or sequence of them (one per member)
        Consistent: linear axial, cubic-Hermite bending. Lumped: ρAL/2 on each translation
        of both ends, no rotary inertia (every free rotation then needs a node mass).
    node_masses : dict or (n_nodes, 3) array_like, optional
        Fixed, non-designed masses: ``{node: m}`` on x and y, ``{node: (mx, my, J)}`` with
        a rotary inertia J; see :class:`Truss`.
    node_names, member_names : sequence, optional
        Names of the nodes and members (e.g. OpenSees tags), see :class:`Truss`.

    Examples
    --------
    >>> import pamix.fem as fem
    >>> f = fem.Frame2D([[0, 0], [0, 10]], [[0, 1]], E=1e7, rho=2.591e-4, A=1, I=1/12, fixed=[0])
    >>> f.dof_labels
    [(1, 'x'), (1, 'y'), (1, 'rz')]
    """

    _dir_names = ("x", "y", "rz")
    _dir_aliases = {"theta": 2}
    variables = ("depth", "area")

    def __init__(
        self,
        nodes: Any,
        members: Any,
        E: Any,
        rho: Any,
        A: Any,
        I: Any,  # noqa: E741
        fixed: Any = (),
        mass: str | Sequence[str] = "consistent",
        *,
        node_masses: Any = None,
        node_names: Sequence[Any] | None = None,
        member_names: Sequence[Any] | None = None,
    ) -> None:
        nd = _parse_nodes(nodes)
        if nd.shape[1] != 2:
            raise InputError(
                f"nodes: a plane frame needs 2 coordinates per node, found {nd.shape[1]}"
            )
        mem = _parse_members(members, nd.shape[0])
        nm = mem.shape[0]
        E_, rho_, A_, I_ = (
            as_vector(n, v, nm) for n, v in (("E", E), ("rho", rho), ("A", A), ("I", I))
        )
        fx = _parse_fixed(fixed, nd.shape[0], 3, _DIRS_FRAME)
        flags = _mass_flags(mass, nm, "consistent")
        nmass = _parse_node_masses(node_masses, nd.shape[0], 3, 2)
        raw = _core.fem_frame2d(nd, mem, E_, rho_, A_, I_, fx, flags, nmass)
        super().__init__(
            raw,
            nd,
            mem,
            E_,
            rho_,
            A_,
            fx,
            nmass,
            _names("node_names", node_names, nd.shape[0]),
            _names("member_names", member_names, nm),
        )
        self.I = I_
        self.mass = mass


def from_opensees(
    source: str | PathLike[str] | None = None,
    *,
    fixed: Any = None,
    consistent: Any = None,
) -> Truss | Frame2D:
    r"""The model of the current OpenSeesPy domain, or of a ``printModel -JSON`` file.

    Parameters
    ----------
    source : path, optional
        A file written by OpenSees's ``printModel -JSON -file NAME`` (OpenSeesPy:
        ``ops.printModel("-JSON", "-file", name)``). Default: the live OpenSeesPy domain
        (supports from ``getFixedNodes``/``getFixedDOFs``, ``-cMass`` from the elements).
    fixed : dict or sequence, optional
        Supports, needed for a file (the JSON holds none): ``{tag: flags}`` with OpenSees's
        ``fix`` flags (``{1: [1, 1, 1], 4: [1, 1, 0]}``), or a list of fully fixed tags.
        Given with the live domain, it replaces the domain's supports.
    consistent : iterable of element tags, optional
        Elements with consistent mass (``-cMass``). The JSON does not record the flag, so a
        file's elements are lumped unless named here; the live domain's flags are read from
        the elements and this argument replaces them when given.

    Returns
    -------
    pamix.fem.Truss or pamix.fem.Frame2D
        Nodes in the file's order, named by their tags; members in element order, named by
        element tags; ``node_masses`` from ``ops.mass``. The natural frequencies equal
        OpenSees's ``eigen()`` (:math:`\omega = \sqrt{\lambda}`) to rounding.

    Raises
    ------
    pamix.InputError
        An element type, material, transformation, release or constraint pamix cannot
        represent (naming the element tag and type); a truss mixed with beam-columns; a
        free DOF with no mass (e.g. a rotation under lumped mass without a rotary node mass).

    Examples
    --------
    >>> import openseespy.opensees as ops  # doctest: +SKIP
    >>> ...                                # nodes, fix, mass, uniaxialMaterial, element
    >>> model = pamix.fem.from_opensees()  # doctest: +SKIP
    >>> model.natural_frequencies() ** 2   # == ops.eigen(n)  # doctest: +SKIP
    """
    om = read_opensees(source, fixed=fixed, consistent=consistent)
    kw: dict[str, Any] = {
        "node_masses": om.node_masses,
        "node_names": om.node_tags,
        "member_names": om.member_tags,
    }
    try:
        if om.kind == "frame2d":
            return Frame2D(om.nodes, om.members, om.E, om.rho, om.A, om.I, om.fixed, om.mass, **kw)
        return Truss(om.nodes, om.members, om.E, om.rho, om.A, om.fixed, om.mass, **kw)
    except InputError as exc:
        raise InputError(with_tags(str(exc), om.node_tags, om.member_tags)) from None
