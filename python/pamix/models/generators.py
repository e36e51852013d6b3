"""Generators of large trusses and frames, actuator placements, and lumped models of trusses.

Geometry only is generated here (node coordinates, member node pairs, supports); the finite
elements come from :mod:`pamix.fem`. Every generator is deterministic.

Examples
--------
>>> from pamix.generators import planar_truss
>>> g = planar_truss(bays=3, stories=2)
>>> g.nodes.shape, g.members.shape, len(g.fixed)
((12, 2), (26, 2), 4)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "Geometry",
    "planar_truss",
    "space_truss",
    "planar_frame",
    "fe_tower_problem",
    "UNIT_SYSTEMS",
    "wide_spectrum_tower",
    "point_actuators",
    "member_actuators",
    "truss_as_lumped",
]


@dataclass(frozen=True)
class Geometry:
    """Nodes, members and supports of a generated structure.

    Attributes
    ----------
    nodes : (n_nodes, dim) ndarray
        Node coordinates.
    members : (n_members, 2) ndarray of int
        0-based node index pairs.
    fixed : list of int
        Fully fixed nodes.
    name : str
        A short description, e.g. ``"planar truss 3 bays x 2 stories"``.
    """

    nodes: np.ndarray
    members: np.ndarray
    fixed: list[int]
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_free_dofs_truss(self) -> int:
        """Number of free translational DOFs (a truss model of this geometry)."""
        dim = self.nodes.shape[1]
        return dim * (self.nodes.shape[0] - len(self.fixed))

    def __repr__(self) -> str:
        return (
            f"Geometry({self.name!r}: {self.nodes.shape[0]} nodes, "
            f"{self.members.shape[0]} members, {len(self.fixed)} fixed nodes)"
        )


def _positive_int(name: str, v: int) -> int:
    if int(v) != v or v < 1:
        raise InputError(f"{name}: must be a positive integer, got {v!r}")
    return int(v)


def _positive(name: str, v: float) -> float:
    v = float(v)
    if not (np.isfinite(v) and v > 0):
        raise InputError(f"{name}: must be positive and finite, got {v!r}")
    return v


def planar_truss(
    bays: int, stories: int, bay: float = 1.0, story: float = 1.0, bracing: str = "x"
) -> Geometry:
    """A planar truss tower: ``bays`` × ``stories`` rectangular panels on a fixed base.

    Nodes sit on the grid ``(i·bay, j·story)``, ``i = 0..bays``, ``j = 0..stories``; the
    base row ``j = 0`` is fixed. Each panel has its verticals and top horizontal, and
    diagonals: ``bracing="x"`` (both), ``"single"`` (one, alternating) or ``"none"``
    (a mechanism: only useful to test error handling).

    Members: ``stories·(bays+1)`` verticals + ``stories·bays`` horizontals + 2 or 1
    diagonals per panel. Free DOFs: ``2·(bays+1)·stories``.
    """
    b = _positive_int("bays", bays)
    s = _positive_int("stories", stories)
    bay = _positive("bay", bay)
    story = _positive("story", story)
    if bracing not in ("x", "single", "none"):
        raise InputError(f"bracing: must be 'x', 'single' or 'none', got {bracing!r}")

    def nid(i: int, j: int) -> int:
        return j * (b + 1) + i

    nodes = np.array([[i * bay, j * story] for j in range(s + 1) for i in range(b + 1)])
    members: list[tuple[int, int]] = []
    for j in range(1, s + 1):
        for i in range(b + 1):
            members.append((nid(i, j - 1), nid(i, j)))
        for i in range(b):
            members.append((nid(i, j), nid(i + 1, j)))
        for i in range(b):
            if bracing == "x":
                members.append((nid(i, j - 1), nid(i + 1, j)))
                members.append((nid(i + 1, j - 1), nid(i, j)))
            elif bracing == "single":
                if (i + j) % 2:
                    members.append((nid(i, j - 1), nid(i + 1, j)))
                else:
                    members.append((nid(i + 1, j - 1), nid(i, j)))
    return Geometry(
        nodes=nodes.astype(float),
        members=np.array(members, dtype=np.int64),
        fixed=list(range(b + 1)),
        name=f"planar truss {b} bays x {s} stories ({bracing} bracing)",
        meta={"bays": b, "stories": s},
    )


def space_truss(cells: int, bays: int = 1, width: float = 1.0, length: float = 1.0) -> Geometry:
    """A space-truss beam (cantilever): ``cells`` cubic cells along x, ``bays`` × ``bays`` in section.

    The cross-section is a ``(bays+1) × (bays+1)`` grid of nodes in the y–z plane at every
    station ``x = k·length``, ``k = 0..cells``; the root station is fixed. Members: the
    longitudinals, the in-section grid lines, one diagonal in every side panel of the
    section grid and every longitudinal face panel, and one body diagonal per cell.
    Free DOFs: ``3·(bays+1)²·cells``.
    """
    c = _positive_int("cells", cells)
    nb = _positive_int("bays", bays)
    w = _positive("width", width)
    ln = _positive("length", length)
    per = (nb + 1) ** 2

    def nid(k: int, a: int, bb: int) -> int:
        return k * per + a * (nb + 1) + bb

    nodes = np.array(
        [
            [k * ln, a * w, bb * w]
            for k in range(c + 1)
            for a in range(nb + 1)
            for bb in range(nb + 1)
        ]
    )
    members: list[tuple[int, int]] = []
    for k in range(c + 1):
        for a in range(nb + 1):  # section grid lines and diagonals
            for bb in range(nb + 1):
                if a < nb:
                    members.append((nid(k, a, bb), nid(k, a + 1, bb)))
                if bb < nb:
                    members.append((nid(k, a, bb), nid(k, a, bb + 1)))
                if a < nb and bb < nb and k > 0:
                    members.append((nid(k, a, bb), nid(k, a + 1, bb + 1)))
        if k == 0:
            continue
        for a in range(nb + 1):
            for bb in range(nb + 1):
                members.append((nid(k - 1, a, bb), nid(k, a, bb)))  # longitudinal
                if a < nb:
                    members.append((nid(k - 1, a, bb), nid(k, a + 1, bb)))  # face diagonal (y)
                if bb < nb:
                    members.append((nid(k - 1, a, bb), nid(k, a, bb + 1)))  # face diagonal (z)
                if a < nb and bb < nb:
                    members.append((nid(k - 1, a, bb), nid(k, a + 1, bb + 1)))  # body diagonal
    # the root section is fixed: its in-plane members carry nothing, drop them
    root = set(range(per))
    members = [m for m in members if not (m[0] in root and m[1] in root)]
    return Geometry(
        nodes=nodes.astype(float),
        members=np.array(members, dtype=np.int64),
        fixed=sorted(root),
        name=f"space truss {c} cells x {nb}x{nb} section",
        meta={"cells": c, "bays": nb},
    )


def planar_frame(bays: int, stories: int, bay: float = 1.0, story: float = 1.0) -> Geometry:
    """A plane moment frame: columns and beams on the ``bays`` × ``stories`` grid, fixed base.

    Members: ``stories·(bays+1)`` columns and ``stories·bays`` beams (use with
    :class:`pamix.fem.Frame2D`; 3 DOFs per free node).
    """
    g = planar_truss(bays, stories, bay, story, bracing="none")
    return Geometry(
        nodes=g.nodes,
        members=g.members,
        fixed=g.fixed,
        name=f"planar frame {g.meta['bays']} bays x {g.meta['stories']} stories",
        meta=g.meta,
    )


def _dof_index(model: Any) -> dict[tuple[int, int], int]:
    return {(int(nd), int(dr)): i for i, (nd, dr) in enumerate(model.dofs)}


def point_actuators(model: Any, places: list[tuple[int, int]]) -> np.ndarray:
    """Input matrix B (n_dofs × n_u) of point forces at ``places`` = [(node, direction), ...].

    ``direction`` is 0, 1, 2 for x, y, z (and 2 for the rotation of a :class:`Frame2D`
    node), as in ``model.dofs``.
    """
    idx = _dof_index(model)
    B = np.zeros((len(model.dofs), len(places)))
    for j, (nd, dr) in enumerate(places):
        key = (int(nd), int(dr))
        if key not in idx:
            raise InputError(
                f"places[{j}]: node {nd} direction {dr} is not a free DOF of the model"
            )
        B[idx[key], j] = 1.0
    return B


def member_actuators(
    model: Any, nodes: np.ndarray, members: np.ndarray, which: list[int]
) -> np.ndarray:
    """Input matrix B of active members: equal and opposite axial forces along each bar.

    Column j pulls the two end nodes of member ``which[j]`` towards each other with unit
    force (the bar direction vector over the free DOFs; components at fixed DOFs drop out).
    """
    nodes = np.asarray(nodes, dtype=float)
    members = np.asarray(members)
    idx = _dof_index(model)
    dim = nodes.shape[1]
    B = np.zeros((len(model.dofs), len(which)))
    for j, e in enumerate(which):
        if not 0 <= int(e) < members.shape[0]:
            raise InputError(f"which[{j}]: member {e} does not exist ({members.shape[0]} members)")
        a, b = (int(v) for v in members[int(e)])
        d = nodes[b] - nodes[a]
        d = d / np.linalg.norm(d)
        for k in range(dim):
            if (a, k) in idx:
                B[idx[(a, k)], j] += d[k]
            if (b, k) in idx:
                B[idx[(b, k)], j] -= d[k]
    if np.linalg.matrix_rank(B) < B.shape[1]:
        raise InputError("which: the chosen active members give dependent actuator directions")
    return B


def truss_as_lumped(
    geometry: Geometry, E: float = 1.0, rho: float = 1.0, A: float = 1.0, zeta_member: float = 0.01
) -> dict[str, np.ndarray]:
    """A truss as a lumped mass–spring–damper model: one spring and one damper per bar, one mass per DOF.

    Spring j has ``Bk[:, j]`` = the bar direction over the free DOFs and ``k_j = E·A/L_j``;
    damper j sits in parallel with stiffness-proportional value ``d_j = 2·ζ·k_j/ω₀`` with
    ``ω₀`` the first natural frequency scale ``sqrt(k̄/m̄)``; masses are the lumped bar
    masses ``ρ·A·L/2`` gathered at each node, one per translational DOF (``Bm = I``).
    Returns the keyword arguments of :class:`pamix.LumpedStructure` (``Bk, k, Bd, d, Bm, m``).

    This gives ``2·n_members + n_dofs`` redesign parameters: the scaling studies use it.
    """
    nodes = np.asarray(geometry.nodes, dtype=float)
    members = np.asarray(geometry.members)
    dim = nodes.shape[1]
    fixed = set(int(v) for v in geometry.fixed)
    free_nodes = [i for i in range(nodes.shape[0]) if i not in fixed]
    col = {nd: r for r, nd in enumerate(free_nodes)}
    ndof = dim * len(free_nodes)
    nm = members.shape[0]
    Bk = np.zeros((ndof, nm))
    k = np.empty(nm)
    mnode = np.zeros(nodes.shape[0])
    for j, (a, b) in enumerate(members):
        d = nodes[b] - nodes[a]
        L = float(np.linalg.norm(d))
        if L == 0.0:
            raise InputError(f"members[{j}]: nodes {a} and {b} coincide")
        d /= L
        for node, sign in ((int(a), 1.0), (int(b), -1.0)):
            if node in col:
                Bk[dim * col[node] : dim * col[node] + dim, j] = sign * d
        k[j] = E * A / L
        mnode[a] += rho * A * L / 2
        mnode[b] += rho * A * L / 2
    m = np.repeat(mnode[free_nodes], dim)
    w0 = np.sqrt(np.mean(k) / np.mean(m))
    d = 2.0 * zeta_member * k / w0
    return {"Bk": Bk, "k": k, "Bd": Bk.copy(), "d": d, "Bm": np.eye(ndof), "m": m}


def fe_tower_problem(
    stories: int,
    kind: str = "truss",
    act_nodes: int = 3,
    E: float = 70e9,
    rho: float = 2700.0,
    A: float = 1e-4,
    story: float = 1.0,
    zeta: float = 0.02,
) -> dict[str, Any]:
    """An SI-unit finite-element tower with a collocated PD loop: keyword arguments of
    ``pamix.redesign`` (the model under ``"model"``).

    ``kind="truss"``: a 1-bay x-braced planar truss (:func:`planar_truss`, aluminium by
    default, lumped mass): 5 members and 8 states per storey, design variable "area".
    ``kind="frame"``: a 1-bay moment frame (:func:`planar_frame`, square solid sections of
    area ``A``): 3 members and 12 states per storey, design variable "depth". Damping:
    Rayleigh, ``zeta`` in the first and the last mode (kept fixed). Actuators: x and y
    point forces (and a torquer, for frames) at ``act_nodes`` nodes — the two top nodes, then the left nodes of the
    storeys below, from the top. Full-state sensing H = I and u = −k_p Bᵀq − k_d Bᵀq' with
    k_p = 0.02·E A / story and k_d = 2·0.3·√(k_p m_node) (the same numbers on torquers, in
    N·m/rad): collocated, so stable. Bounds
    0.5 × to 2 × the current values.
    """
    from . import fem

    if kind not in ("truss", "frame"):
        raise InputError(f"kind: expected 'truss' or 'frame', got {kind!r}")
    n = _positive_int("stories", stories)
    if kind == "truss":
        geo = planar_truss(1, n, bay=story, story=story)
        model: Any = fem.Truss(
            geo.nodes, geo.members, E=E, rho=rho, A=A, fixed=geo.fixed, mass="lumped"
        )
        var = "area"
    else:
        geo = planar_frame(1, n, bay=story, story=story)
        model = fem.Frame2D(
            geo.nodes, geo.members, E=E, rho=rho, A=A, I=A * A / 12.0, fixed=geo.fixed
        )
        var = "depth"
    nodes = [2 * n + 1, 2 * n] + [2 * j for j in range(n - 1, 0, -1)]
    if not 1 <= act_nodes <= len(nodes):
        raise InputError(f"act_nodes: must be 1..{len(nodes)}, got {act_nodes}")
    dirs = (0, 1) if kind == "truss" else (0, 1, 2)
    B = point_actuators(model, [(nd, d) for nd in nodes[:act_nodes] for d in dirs])
    D = model.damping(zeta, modes=(0, -1))
    kp = 0.02 * E * A / story
    m_node = rho * A * story * 2.5
    kd = 2 * 0.3 * np.sqrt(kp * m_node)
    G = -np.hstack([kp * B.T, kd * B.T])
    x0 = model.design_values(var)
    return {
        "model": model,
        "B": B,
        "H": np.eye(2 * model.n_dofs),
        "G": G,
        "D": D,
        "variables": var,
        "lower": 0.5 * x0,
        "upper": 2.0 * x0,
    }


# (length, time, mass) factors from SI (metres, seconds, kilograms) into a unit system.
UNIT_SYSTEMS: dict[str, tuple[float, float, float]] = {
    "SI": (1.0, 1.0, 1.0),
    "mm-t-s": (1e3, 1.0, 1e-3),
    "lbf-in": (1 / 0.0254, 1.0, 1 / 175.126835),
    "ms": (1.0, 1e3, 1.0),
}


def wide_spectrum_tower(
    stories: int,
    width: float = 1.0,
    story: float = 1.0,
    dim: int = 2,
    units: str = "SI",
) -> dict[str, Any]:
    """An aluminium truss tower with a wide spectrum and a collocated PD loop at its base:
    keyword arguments of ``pamix.redesign`` (the model under ``"model"``), in ``units``.

    ``dim=2``: a 1-bay x-braced planar truss (:func:`planar_truss`) of ``stories`` storeys,
    ``width`` × ``story`` metres each; ``dim=3``: a 1 × 1-bay space truss
    (:func:`space_truss`) of ``stories`` cells. E = 70 GPa, ρ = 2700 kg/m³, A = 1 cm²,
    lumped mass; Rayleigh damping 2 % in the first and last modes (fixed). Actuators: point
    forces in every direction at the nodes of the first storey, u = −k_p Bᵀq − k_d Bᵀq' with
    k_p = 0.02 E A / story and k_d = 0.6 √(k_p · 2.5 ρ A story); full-state sensing; bounds
    0.5 × to 2 × the current areas. ``units`` is a key of :data:`UNIT_SYSTEMS` (the same
    physical tower in SI, mm-t-s, lbf-in or SI with milliseconds).

    Slender towers have state matrices whose ‖A‖_F in SI is 10⁴–10⁵ × their spectral
    radius, and frequency ratios of 10²–10⁵: the case the Lyapunov solver's balancing and
    conditioning rules exist for.
    """
    from . import fem

    if units not in UNIT_SYSTEMS:
        raise InputError(f"units: expected one of {sorted(UNIT_SYSTEMS)}, got {units!r}")
    if dim not in (2, 3):
        raise InputError(f"dim: expected 2 or 3, got {dim!r}")
    n = _positive_int("stories", stories)
    width, story = _positive("width", width), _positive("story", story)
    L, T, Mf = UNIT_SYSTEMS[units]
    if dim == 2:
        geo = planar_truss(1, n, bay=width, story=story)
        first, dirs = [2, 3], (0, 1)
    else:
        geo = space_truss(n, bays=1, width=width, length=story)
        first, dirs = [4, 5, 6, 7], (0, 1, 2)
    E, rho, A = 70e9 * Mf / (L * T**2), 2700.0 * Mf / L**3, 1e-4 * L**2
    model = fem.Truss(geo.nodes * L, geo.members, E=E, rho=rho, A=A, fixed=geo.fixed, mass="lumped")
    B = point_actuators(model, [(nd, d) for nd in first for d in dirs])
    kp = 0.02 * E * A / (story * L)
    kd = 0.6 * np.sqrt(kp * 2.5 * rho * A * story * L)
    x0 = model.design_values("area")
    return {
        "model": model,
        "B": B,
        "H": np.eye(2 * model.n_dofs),
        "G": -np.hstack([kp * B.T, kd * B.T]),
        "D": model.damping(0.02, modes=(0, -1)),
        "variables": "area",
        "lower": 0.5 * x0,
        "upper": 2.0 * x0,
    }
