r"""Closed loops of a redesign result as state-space systems: (A, B, C, D) arrays and
python-control ``StateSpace`` objects."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..models.base import closed_loop, first_order
from .controller import augmented_loop

__all__ = ["closed_loop_matrices", "statespace"]


def closed_loop_matrices(
    res: Any, which: str = "redesigned", inputs: str = "impulse"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""(A, B, C, D) of the ideal or the redesigned closed loop of a redesign result.

    State :math:`x = (q, \dot q)`; ``A`` is :math:`A_{cl} = [0, I; -M^{-1}K, -M^{-1}D] +
    [0; M^{-1}B_u] G H` (ideal: the given structure and G; redesigned: M', D', K' and Ga).

    Inputs ``w`` (one per coordinate):

    * ``inputs="impulse"`` (default): :math:`B_w = [0; M^{-1}]` with the **original** M for
      both loops. A unit impulse in :math:`w_i` starts the state at
      :math:`(0, M^{-1}e_i)`, the initial conditions behind the redesign's
      :math:`X_0 = B_w B_w^T` (a unit impulse at each coordinate), so both loops have identical responses.
    * ``inputs="force"``: :math:`B_w = [0; M_\star^{-1}]` with the mass matrix of that loop
      (M' for the redesigned one): physical forces at the coordinates of that structure.

    Outputs: the states x, then the active control effort :math:`u = G H x` (ideal) or
    :math:`u_a = G_a H x` (redesigned); ``D`` is zero.

    With a dynamic controller (``res.controller.n_states > 0``) the state is
    :math:`\xi = (q, \dot q, x_c)` and A the augmented loop
    (:func:`pamix.analysis.controller.augmented_loop`; the controller starts at rest: the
    rows of ``B`` for x_c are zero); the outputs are x, then
    :math:`u = C_c x_c + D_c H x` (ideal or redesigned controller), then the controller
    states' part :math:`C_c x_c` alone.
    """
    if which in ("ideal", "original"):
        p = res.plant("original")
    elif which == "redesigned":
        p = res.plant("redesigned")
    else:
        raise InputError(f"which: must be 'redesigned' or 'ideal', got {which!r}")
    if inputs not in ("impulse", "force"):
        raise InputError(f"inputs: must be 'impulse' or 'force', got {inputs!r}")
    n = p.M.shape[0]
    Mw = res.plant("original").M if inputs == "impulse" else p.M
    Bw = first_order(Mw, p.D, p.K)[1]
    ctrl = res.ideal_controller if which in ("ideal", "original") else res.controller
    if ctrl.n_states:
        nc = ctrl.n_states
        A = augmented_loop(p.M, p.D, p.K, p.B, p.H, ctrl)
        Bw = np.vstack([Bw, np.zeros((nc, n))])
        Z = np.zeros((ctrl.C.shape[0], 2 * n))
        C = np.block(
            [
                [np.eye(2 * n), np.zeros((2 * n, nc))],
                [ctrl.D @ p.H, ctrl.C],
                [Z, ctrl.C],
            ]
        )
    else:
        A = closed_loop(p.M, p.D, p.K, p.B, p.G, p.H)
        C = np.vstack([np.eye(2 * n), p.G @ p.H])
    Dm = np.zeros((C.shape[0], n))
    return A, Bw, C, Dm


def statespace(res: Any, which: str = "redesigned", inputs: str = "impulse") -> Any:
    r"""The ideal (``which="ideal"``) or redesigned (default) closed loop as a
    ``control.StateSpace`` (needs python-control: ``pip install control``).

    Inputs ``w1..wn`` are disturbances at the coordinates, outputs ``q1..qn, v1..vn`` (the
    state) then ``u1..um`` (the active effort G H x, or Ga H x after redesign); see
    :func:`closed_loop_matrices` for ``inputs``. The two systems have the same A matrix and,
    with the default ``inputs="impulse"``, the same state responses; only the effort
    outputs differ.

    Examples
    --------
    >>> import pamix
    >>> from pamix.interop import statespace
    >>> ex = pamix.examples.paper_example(1)
    >>> res = ex.run()
    >>> sys_new, sys_ideal = statespace(res), statespace(res, "ideal")
    >>> sys_new.ninputs, sys_new.noutputs, sys_new.nstates
    (3, 8, 6)
    """
    try:
        import control
    except ImportError:
        raise ImportError(
            "statespace() needs python-control: pip install control (or pamix[control])"
        ) from None
    A, B, C, D = closed_loop_matrices(res, which, inputs)
    n = B.shape[1]
    nc = A.shape[0] - 2 * n
    m = C.shape[0] - 2 * n
    names = {
        "inputs": [f"w{i + 1}" for i in range(n)],
        "outputs": [f"q{i + 1}" for i in range(n)]
        + [f"v{i + 1}" for i in range(n)]
        + [f"u{i + 1}" for i in range(m if nc == 0 else m // 2)]
        + ([] if nc == 0 else [f"uc{i + 1}" for i in range(m // 2)]),
        "states": [f"q{i + 1}" for i in range(n)]
        + [f"v{i + 1}" for i in range(n)]
        + [f"xc{i + 1}" for i in range(nc)],
    }
    try:
        return control.ss(A, B, C, D, name=f"{which} closed loop", **names)
    except TypeError:  # python-control < 0.9.1: no signal names
        return control.ss(A, B, C, D)
