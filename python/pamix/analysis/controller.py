r"""Dynamic output-feedback controllers: :class:`Controller` and :func:`as_controller`.

A controller maps the measured outputs :math:`y = H x` of a structure to its actuator
commands through states of its own,

.. math:: \dot x_c = A_c x_c + B_c y, \qquad u = C_c x_c + D_c y,

so a static gain :math:`u = G y` is the controller without states (:math:`D_c = G`).
:class:`Controller` holds :math:`(A_c, B_c, C_c, D_c)` as ``A``, ``B``, ``C``, ``D``;
:func:`as_controller` accepts that, a tuple ``(Ac, Bc, Cc, Dc)``, a python-control
``StateSpace`` or a ``scipy.signal.StateSpace`` (any continuous-time object with ``A``,
``B``, ``C`` and ``D`` attributes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_matrix
from ..errors import InputError
from ..models.base import first_order

__all__ = ["Controller", "as_controller", "augmented_loop"]


@dataclass(frozen=True, eq=False)
class Controller:
    r"""A continuous-time controller :math:`\dot x_c = A x_c + B y`, :math:`u = C x_c + D y`.

    Attributes
    ----------
    A : (n_c, n_c) ndarray
    B : (n_c, n_y) ndarray
    C : (n_u, n_c) ndarray
    D : (n_u, n_y) ndarray

    Unpacks as ``Ac, Bc, Cc, Dc = controller``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def n_states(self) -> int:
        """n_c, the controller's own states (0 for a static gain)."""
        return int(self.A.shape[0])

    @property
    def n_measurements(self) -> int:
        """n_y, the measured outputs it reads."""
        return int(self.D.shape[1])

    @property
    def n_actuators(self) -> int:
        """n_u, the actuator commands it gives."""
        return int(self.D.shape[0])

    def __iter__(self) -> Any:
        return iter((self.A, self.B, self.C, self.D))

    def to_statespace(self) -> Any:
        """The controller as python-control's ``StateSpace`` when python-control is
        installed, else as ``scipy.signal.StateSpace``."""
        try:
            import control
        except ImportError:
            from scipy import signal

            return signal.StateSpace(self.A, self.B, self.C, self.D)
        return control.ss(self.A, self.B, self.C, self.D)

    def __repr__(self) -> str:
        return (
            f"Controller(n_states={self.n_states}, measurements={self.n_measurements}, "
            f"actuators={self.n_actuators})"
        )


def as_controller(
    c: Any, n_u: int | None = None, n_y: int | None = None, name: str = "controller"
) -> Controller:
    """``c`` as a checked :class:`Controller` (shapes, finiteness, continuous time).

    ``c`` is a tuple or list ``(Ac, Bc, Cc, Dc)``, or any object with ``A``, ``B``, ``C``
    and ``D`` attributes (:class:`Controller`, python-control's or scipy's
    ``StateSpace``). ``n_u`` and ``n_y``, when given, are the actuators and measurements
    it must match. Errors name ``name`` and the matrix.
    """
    if isinstance(c, (tuple, list)):
        if len(c) != 4:
            raise InputError(
                f"{name}: expected (Ac, Bc, Cc, Dc) — four matrices — got {len(c)} items"
            )
        mats = list(c)
    elif all(hasattr(c, k) for k in ("A", "B", "C", "D")):
        dt = getattr(c, "dt", None)
        if dt is not None and (dt is True or dt != 0):
            raise InputError(
                f"{name}: a discrete-time system (dt = {dt!r}); the redesign needs a "
                "continuous-time controller"
            )
        mats = [getattr(c, k) for k in ("A", "B", "C", "D")]
    else:
        raise InputError(
            f"{name}: expected (Ac, Bc, Cc, Dc), a python-control StateSpace or a "
            f"scipy.signal.StateSpace, got {type(c).__name__}"
        )
    labels = ("A (Ac)", "B (Bc)", "C (Cc)", "D (Dc)")
    arrs = []
    for lab, m in zip(labels, mats):
        try:
            a = np.asarray(m, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"{name} {lab}: cannot be converted to a float array ({exc})"
            ) from None
        if a.ndim == 0:
            a = a.reshape(1, 1)
        arrs.append(a)
    # an empty A of any 1-D/0-size form is a controller without states
    nc = int(arrs[0].shape[0]) if arrs[0].ndim == 2 else 0
    if arrs[0].size == 0:
        nc = 0
        arrs[0] = np.zeros((0, 0))
    D = as_matrix(f"{name} {labels[3]}", arrs[3], (n_u, n_y))
    nu, ny = D.shape
    if nc == 0:
        A = np.zeros((0, 0))
        B = np.zeros((0, ny))
        C = np.zeros((nu, 0))
        for lab, a in ((labels[1], arrs[1]), (labels[2], arrs[2])):
            if np.size(a) != 0:
                raise InputError(f"{name} {lab}: must be empty for a controller without states")
        return Controller(A, B, C, D)
    A = as_matrix(f"{name} {labels[0]}", arrs[0], (nc, nc))
    B = as_matrix(f"{name} {labels[1]}", arrs[1], (nc, ny))
    C = as_matrix(f"{name} {labels[2]}", arrs[2], (nu, nc))
    return Controller(A, B, C, D)


def augmented_loop(
    M: np.ndarray,
    D: np.ndarray,
    K: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    controller: Controller,
) -> np.ndarray:
    r"""The closed loop of the structure :math:`M\ddot q + D\dot q + Kq = Bu` with the
    controller, over :math:`\xi = (q, \dot q, x_c)`:

    .. math:: A_\xi = \begin{bmatrix} A + B_s D_c H & B_s C_c \\ B_c H & A_c \end{bmatrix},
              \qquad A = \begin{bmatrix} 0 & I \\ -M^{-1}K & -M^{-1}D \end{bmatrix},\;
              B_s = \begin{bmatrix} 0 \\ M^{-1}B \end{bmatrix}

    (for a controller without states, the static loop :math:`A + B_s D_c H`).
    """
    A, Bs = first_order(M, D, K, B)
    Ac, Bc, Cc, Dc = controller
    return np.block([[A + Bs @ Dc @ H, Bs @ Cc], [Bc @ H, Ac]])
