r"""The paper's Example 4: a two-bay portal frame redesigned for its OVC controller.

What the paper gives: 10 members, fixed base, combined axial + bending beam
elements with consistent mass, E = 1e7 lbf/in², ρ = 2.591e-4 lbf·s²/in⁴, square 1 in² sections,
proportional damping with a maximum damping ratio of 1 % that does not depend on the design,
thrusters in x and y and a torquer at node 2, outputs x/y displacement and velocity at node 4,
all nodes measured, an OVC controller with σ² = [0.005, 0.00015, 5000, 1000], member depths
b_i >= 0 as design variables. Printed result: 9.07 % less power, Δb₁ = +0.7268 in,
Δb₇ = −0.8022 in, all other Δb = 0. Figure 3 (geometry, node and member numbers) is missing.

Geometry chosen here (documented guess)
---------------------------------------
A two-bay, two-storey frame: 6 columns + 4 beams is the only regular two-bay frame with
exactly 10 members and no bracing. Bays and storeys are 100 in (not given by the paper).
Nodes (1-based, as printed): the six free nodes first, floor by floor from the left —
1 (0,100), 2 (100,100), 3 (200,100), 4 (0,200), 5 (100,200), 6 (200,200) — then the fixed
base 7 (0,0), 8 (100,0), 9 (200,0). So node 2 (actuators) is the middle of the first floor
and node 4 (outputs) the top left corner. Members: 1 = the column under node 2 (8–2),
2 = 7–1, 3 = 9–3, 4–6 the upper columns 1–4, 2–5, 3–6, 7 = floor beam 1–2, 8 = 2–3,
9 = roof beam 4–5, 10 = 5–6.

Why the paper's member-7 change cannot appear here: with every DOF measured (H = I) and
B spanning exactly node 2's three DOFs, a change is realisable (Lemma 1) only if its force
lands on node 2's DOFs, i.e. only members joining node 2 to the ground can change. In this
frame there is one (member 1). In the paper members 1 and 7 both change, so its Figure 3
very likely had two ground members at node 2 (e.g. a brace) — a geometry we cannot recover.

Damping: Rayleigh, 1 % in the first and the highest mode, so every mode has ζ <= 1 %
("maximum damping ratio of 1 %"); D stays fixed during the redesign (the paper's assumption).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from .analysis import control
from .models.base import closed_loop
from .models.fem import Frame2D
from .redesign import redesign

__all__ = ["PAPER", "SIGMA2", "build", "Example4", "redesign_frame", "run_example4"]

#: The paper's printed numbers.
PAPER = {
    "U0": 4.2584e4,
    "U": 3.8721e4,
    "reduction": 0.0907,
    "db": np.array([0.7268, 0, 0, 0, 0, 0, -0.8022, 0, 0, 0]),
}
#: The paper's output variance bounds (x, y displacement in², x, y velocity (in/s)²) at node 4.
SIGMA2 = np.array([0.005, 0.00015, 5000.0, 1000.0])
E, RHO = 1e7, 2.591e-4

_NODES = [
    [0, 100],
    [100, 100],
    [200, 100],
    [0, 200],
    [100, 200],
    [200, 200],
    [0, 0],
    [100, 0],
    [200, 0],
]
_MEMBERS = [[7, 1], [6, 0], [8, 2], [0, 3], [1, 4], [2, 5], [0, 1], [1, 2], [3, 4], [4, 5]]
#: Variant "braced": member 7 is a diagonal brace from the base (node 7) to node 2 instead of
#: the floor beam 1–2, so that two members (1 and 7) join node 2 to the ground, as the
#: paper's result suggests.
_MEMBERS_BRACED = [[7, 1], [6, 0], [8, 2], [0, 3], [1, 4], [2, 5], [6, 1], [1, 2], [3, 4], [4, 5]]


@dataclass
class Example4:
    """Inputs of Example 4 and the OVC controller designed for them."""

    model: Frame2D
    D: np.ndarray
    B: np.ndarray
    H: np.ndarray
    C: np.ndarray
    sigma2: np.ndarray
    factor: float
    ovc: control.OVCResult
    G: np.ndarray
    X0: np.ndarray

    def problem(self) -> dict[str, Any]:
        """The keyword arguments of ``pamix.redesign`` for this example: the frame with its
        member depths as the design variables, bounded below by 0."""
        return dict(
            model=self.model,
            B=self.B,
            H=self.H,
            G=self.G,
            D=self.D,
            X0=self.X0,
            variables="depth",
            lower=0.0,
        )


def build(bay: float = 100.0, story: float = 100.0, geometry: str = "frame") -> Example4:
    """Model, damping, actuators, outputs and the OVC controller of Example 4.

    ``geometry="frame"`` (default): the unbraced two-storey frame described in the module
    docstring; ``"braced"``: member 7 is a brace from node 7 (base, left) to node 2.

    The σ² bounds are the paper's times one factor: 1 if some bound binds for this geometry,
    else half the largest ratio open-loop variance / σ² (so that the tightest one binds)."""
    nodes = np.array(_NODES, dtype=float) * np.array([bay / 100.0, story / 100.0])
    if geometry not in ("frame", "braced"):
        raise ValueError(f"geometry: expected 'frame' or 'braced', got {geometry!r}")
    mem = _MEMBERS if geometry == "frame" else _MEMBERS_BRACED
    f = Frame2D(nodes, mem, E=E, rho=RHO, A=1.0, I=1.0 / 12.0, fixed=[6, 7, 8])
    D = f.damping(0.01, modes=(0, -1))
    f.D = D
    nq = f.n_dofs
    B = np.zeros((nq, 3))
    for j, d in enumerate(("x", "y", "rz")):
        B[f.dof_index(1, d), j] = 1.0  # node 2 (1-based) is index 1
    H = np.eye(2 * nq)
    C = np.zeros((4, 2 * nq))
    ix, iy = f.dof_index(3, "x"), f.dof_index(3, "y")  # node 4 (1-based)
    C[0, ix], C[1, iy], C[2, nq + ix], C[3, nq + iy] = 1.0, 1.0, 1.0, 1.0
    A, Bs = control.state_space(f.M, D, f.K, B)
    X0 = control.impulse_covariance_input(f.M)
    Xol = control.covariance(A, X0)
    ratio = np.einsum("ij,jk,ik->i", C, Xol, C) / SIGMA2
    factor = 1.0 if np.max(ratio) > 1.0 else 0.5 * float(np.max(ratio))
    s2 = SIGMA2 * factor
    res = control.ovc(A, Bs, C, s2, X0=X0, tol=1e-6, max_iter=2000)
    return Example4(model=f, D=D, B=B, H=H, C=C, sigma2=s2, factor=factor, ovc=res, G=-res.K, X0=X0)


def closed_loop_mismatch(ex: Example4, dw: np.ndarray) -> tuple[float, np.ndarray, float]:
    r"""Exact check of a change of term weights ``dw`` (not linearised).

    The passive force is :math:`F = \sum_t \delta w_t a_t l_t^T` with
    :math:`l_t^T = [a_t^T, 0]` (stiffness) or :math:`a_t^T M^{-1}(BGH - [K\;D])` (mass);
    the redesigned loop with :math:`G_a = G + B^+FH^+` (Eq. 24) equals the ideal one iff
    :math:`F = BB^+FH^+H` (Eq. 23). Returns the relative residual
    :math:`\|F - BB^+FH^+H\|_F / \|M'\ddot q\text{-map}\|_F`, the gain Ga and the power U."""
    f = ex.model
    tr = f.terms()
    nq = f.n_dofs
    acc = closed_loop(f.M, ex.D, f.K, ex.B, ex.G, ex.H)[nq:]
    a = tr.vectors
    Lr = np.where(
        (tr.kind == "mass")[:, None], a.T @ acc, np.hstack([a.T, np.zeros((a.shape[1], nq))])
    )
    F = (a * dw) @ Lr
    Bp, Hp = np.linalg.pinv(ex.B), np.linalg.pinv(ex.H)
    Ga = ex.G + Bp @ F @ Hp
    Mp = f.M + (a * np.where(tr.kind == "mass", dw, 0.0)) @ a.T
    res = np.linalg.norm(F - ex.B @ (Bp @ F @ Hp) @ ex.H) / np.linalg.norm(Mp @ acc)
    X = ex.ovc.X
    U = float(np.trace(Ga @ ex.H @ X @ ex.H.T @ Ga.T))
    return float(res), Ga, U


@dataclass
class FrameRedesign:
    """Outcome of :func:`redesign_frame`."""

    b0: np.ndarray
    b: np.ndarray
    U0: float
    U: float
    mismatch: float
    iterations: int
    law: str
    engine: str

    @property
    def db(self) -> np.ndarray:
        return self.b - self.b0

    @property
    def reduction(self) -> float:
        return 1.0 - self.U / self.U0


def redesign_frame(ex: Example4, law: str = "first-order") -> FrameRedesign:
    r"""Redesign the member depths b (b >= 0) for the ideal loop of ``ex`` with
    ``pamix.redesign(frame, variables="depth", law=...)``.

    ``law="first-order"``: the paper's treatment (term weights :math:`w = w_0 + T\Delta b`,
    T the linking matrix at the current design); ``mismatch`` is then the closed-loop
    mismatch of the *physical* frame built with the exact section law at that b.
    ``law="exact"``: :math:`A = wb`, :math:`I = wb^3/12` exactly, by re-linearising (see
    ``pamix.redesign``); its self-check certifies the exact frame's closed loop."""
    if law not in ("first-order", "exact"):
        raise ValueError(f"law: expected 'first-order' or 'exact', got {law!r}")
    f = ex.model
    b0 = f.design_values("depth")
    r = redesign(**ex.problem(), law="linear" if law == "first-order" else "exact")
    b = b0 + r.delta
    mm, _, U = closed_loop_mismatch(
        ex, f.term_weights(np.maximum(b, 0), "depth") - f.terms().weights
    )
    its = int(getattr(r, "law_iterations", 1))
    return FrameRedesign(
        b0, b, r.U0, r.U if law == "first-order" else U, mm, its, law, "pamix.redesign"
    )


def run_example4(png: str | None = "example4.png", out: Any = None) -> int:
    """Build, design the OVC controller, redesign (first order and exact law), print beside
    the paper, draw the frame. Returns 0 on success."""
    out = out or sys.stdout
    p = lambda *a: print(*a, file=out)  # noqa: E731
    ok = True
    for geometry in ("frame", "braced"):
        ex = build(geometry=geometry)
        o = ex.ovc
        title = (
            "two-bay two-storey frame (pamix/example4.py)"
            if geometry == "frame"
            else "variant: member 7 = brace from the base to node 2"
        )
        p(f"\n=== Example 4: {title} ===")
        p(
            f"model: {ex.model}; natural frequencies (rad/s) "
            f"{np.array2string(ex.model.natural_frequencies()[:4], precision=4)} ..."
        )
        p(
            f"OVC: sigma^2 = paper x {ex.factor:.4g}; {o.iterations} iterations, "
            f"converged={o.converged}, power {o.power:.5g}"
        )
        p(
            f"     variance/bound = {np.array2string(o.variances / o.bounds, precision=4)}, "
            f"active = {o.active.astype(int)}"
        )
        rows = []
        for law in ("first-order", "exact"):
            r = redesign_frame(ex, law)
            rows.append(r)
            p(
                f"redesign ({law}, {r.engine}): U0 = {r.U0:.5g}, U = {r.U:.5g}, reduction = "
                f"{100 * r.reduction:.2f} %  (paper 9.07 %), QP solves {r.iterations}, "
                f"closed-loop mismatch {r.mismatch:.2e}"
            )
        p("member   Δb first-order   Δb exact law   paper")
        for i in range(10):
            p(
                f"{i + 1:6d}   {rows[0].db[i]:+14.4f}   {rows[1].db[i]:+12.4f}   "
                f"{PAPER['db'][i]:+.4f}"
            )
        if geometry == "frame":
            p(
                f"paper: U0 = {PAPER['U0']:.5g}, U = {PAPER['U']:.5g}. Differences: Fig. 3 "
                "(lengths, numbering) is not in the paper, and the power scale depends on it; "
                "member 7 cannot change here (only member 1 joins node 2 to the ground, Lemma 1)."
            )
        ok = ok and rows[1].mismatch <= 1e-9 and o.converged
        if png and geometry == "frame":
            _draw(ex, rows[1], png, p)
    return 0 if ok else 1


def _draw(ex: Example4, r: FrameRedesign, png: str, p: Any) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        p("figure: matplotlib not installed, skipped")
        return
    ax = ex.model.plot(values=r.db, label="Δb (in), exact section law")
    ax.set_title(f"Example 4: member depth changes, {100 * r.reduction:.2f} % less control power")
    ax.figure.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(ax.figure)
    p(f"figure: {png}")
