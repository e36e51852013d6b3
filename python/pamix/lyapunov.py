"""Continuous Lyapunov equation on the Rust core."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._validate import as_matrix

__all__ = ["lyap", "lyap_residual"]


def lyap(A: object, Q: object, full_output: bool = False) -> Any:
    r"""Solve the continuous Lyapunov equation :math:`A X + X A^T + Q = 0`.

    This is python-control's ``lyap(A, Q)`` convention and the paper's Eq. (30)
    with :math:`A \leftarrow A + B G H`, :math:`Q \leftarrow X_0`.

    Parameters
    ----------
    A : (n, n) array_like
        Real square matrix. The solution is unique iff :math:`\lambda_i + \lambda_j \ne 0`
        for all eigenvalues of ``A`` (always true when ``A`` is stable).
    Q : (n, n) array_like
        Real symmetric matrix (relative asymmetry at most 1e-10).
    full_output : bool
        Also return a dict with the quality of the solve: ``residual`` (the relative
        residual below, checked ≤ 1e-10), ``condition_lower_bound`` (2‖A‖_F‖X‖_F/‖Q‖_F, a
        lower bound of the condition number of X ↦ AX + XAᵀ; refused above 0.1/ε),
        ``max_re_eig`` (the spectral abscissa of ``A``, from its Schur form) and the
        seconds per stage (``t_schur``, ``t_transform``, ``t_solve``, ``t_back``,
        ``t_residual``).

    Returns
    -------
    X : (n, n) ndarray
        The symmetric solution (``(X, info)`` with ``full_output=True``).

    Raises
    ------
    InputError
        Wrong shapes, non-finite entries, non-symmetric ``Q``.
    SingularProblemError
        ``A`` has eigenvalues with :math:`\lambda_i + \lambda_j = 0` to working precision:
        a pivot of a 1×1/2×2/4×4 diagonal-block system at most :math:`10\,\varepsilon\|A\|_F`,
        or a computed ``X`` with :math:`2\|A\|_F\|X\|_F/\|Q\|_F > 0.1/\varepsilon`
        (a lower bound of the condition number).
    NumericalError
        The relative residual of the computed ``X`` exceeds 1e-10 (it is checked on every call).

    Notes
    -----
    Bartels–Stewart on the Rust core (faer): real Schur form :math:`A = U T U^T`
    (Hessenberg reduction + multishift QR), :math:`C = U^T Q U`, a recursive quasi-triangular
    solve of :math:`T Y + Y T^T + C = 0` whose work is matrix products (level 3),
    :math:`X = U Y U^T` (exactly symmetric), then the relative residual
    :math:`\|AX + XA^T + Q\|_F / (2\|A\|_F\|X\|_F + \|Q\|_F)`. The GIL is released and both
    cores are used for the products.

    Examples
    --------
    >>> import numpy as np, pamix
    >>> A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    >>> X = pamix.lyap(A, np.eye(2))
    >>> bool(np.allclose(A @ X + X @ A.T + np.eye(2), 0))
    True
    """
    a = as_matrix("A", A)
    if a.shape[0] != a.shape[1]:
        raise_square("A", a)
    q = as_matrix("Q", Q, (a.shape[0], a.shape[0]))
    return _core.lyap(a, q, full_output)


def lyap_residual(A: object, X: object, Q: object) -> float:
    r"""Relative residual :math:`\|AX + XA^T + Q\|_F / (2\|A\|_F\|X\|_F + \|Q\|_F)`."""
    a = as_matrix("A", A)
    n = a.shape[0]
    return _core.lyap_residual(a, as_matrix("X", X, (n, n)), as_matrix("Q", Q, (n, n)))


def raise_square(name: str, a: np.ndarray) -> None:
    from .errors import InputError

    raise InputError(f"{name}: must be square, found shape {a.shape}")
