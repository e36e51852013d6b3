"""Continuous Lyapunov equation on the Rust core."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._validate import as_matrix

__all__ = ["lyap", "lyap_residual", "LyapunovSolver", "schur"]


def lyap(A: object, Q: object, full_output: bool = False, refine: bool | None = None) -> Any:
    r"""Solve the continuous Lyapunov equation :math:`A X + X A^T + Q = 0`.

    This is python-control's ``lyap(A, Q)`` convention and the paper's Eq. (30)
    with :math:`A \leftarrow A + B G H`, :math:`Q \leftarrow X_0`.

    Parameters
    ----------
    A : (n, n) array_like or LyapunovSolver
        Real square matrix (or a :class:`LyapunovSolver`, whose Schur form is reused). The
        solution is unique iff :math:`\lambda_i + \lambda_j \ne 0`
        for all eigenvalues of ``A`` (always true when ``A`` is stable).
    Q : (n, n) array_like
        Real symmetric matrix (relative asymmetry at most 1e-10).
    full_output : bool
        Also return a dict with the quality of the solve: ``condition`` (the condition
        estimate of X ↦ AX + XAᵀ, the larger of 2ρ/min|λi + λj| from the spectrum and
        2‖Â‖_F‖X̂‖_F/‖Q̂‖_F from the solution, both in the balanced frame), ``digits``
        (≈ the significant digits of X that rounding leaves, −log₁₀(ε·condition)),
        ``separation`` (min |λi + λj|), ``spectral_radius`` (max |λi|), ``balanced_norm``
        (‖Â‖_F of the balanced A), ``condition_lower_bound`` (2‖Â‖_F‖X̂‖_F/‖Q̂‖_F alone),
        ``residual`` (the relative residual of the balanced equation, checked ≤ 1e-10),
        ``max_re_eig`` (the spectral abscissa of ``A``, from its Schur form) and the
        seconds per stage (``t_schur`` — balancing and Schur form —, ``t_transform``,
        ``t_solve``, ``t_back``, ``t_residual``), and ``refined`` / ``correction`` (whether a
        refinement step was taken, and ‖δ‖_F/‖X̂‖_F of it: a measured estimate of the
        unrefined solve's relative error).
    refine : bool or None
        One step of iterative refinement, X̂ ← X̂ + δ with Âδ + δÂᵀ + R = 0 for the residual
        R of the balanced equation, solved with the same Schur form. ``None`` (default)
        refines when the spectral estimate leaves fewer than 10 digits (lightly damped
        structures with wide spectra lose more in the unrefined solve than their spectrum
        predicts); ``True`` / ``False`` always / never. The residual and the solve with the
        triangular factor are in double precision; from 500 states on, the step's two
        orthogonal transforms are in single precision (twice the speed; they add about
        √n·6e-8 relative to δ, itself the error being removed).

    Returns
    -------
    X : (n, n) ndarray
        The symmetric solution (``(X, info)`` with ``full_output=True``).

    Raises
    ------
    InputError
        Wrong shapes, non-finite entries, non-symmetric ``Q``.
    SingularProblemError
        No unique solution to working precision: X would be noise. Decided by the
        equation's own conditioning — the spectral bound 2ρ/min|λi + λj| or the bound
        2‖Â‖_F‖X̂‖_F/‖Q̂‖_F above 0.1/ε ≈ 4.5e14 — never by the norm of the unbalanced
        ``A`` (a stable structural loop in SI units is not refused for its ‖A‖_F ~ 1e10).
    NumericalError
        The relative residual of the computed ``X`` exceeds 1e-10 (it is checked on every call).

    Warns
    -----
    AccuracyWarning
        Fewer than 6 significant digits are left (condition estimate above ≈ 4.5e9):
        the answer is returned, but judge it by ``info["digits"]``.

    Notes
    -----
    Balanced Bartels–Stewart on the Rust core: a diagonal similarity
    :math:`\hat A = D^{-1} A D` by powers of two (LAPACK's xGEBAL 'S': exact, and it brings
    ‖A‖ to the scale of the spectrum, which structural state matrices in SI units miss by
    up to five orders), pamix's own real Schur form :math:`\hat A = U T U^T`
    (:func:`schur`: blocked Hessenberg reduction + small-bulge multishift QR with
    aggressive early deflation), :math:`C = U^T \hat Q U` (from the rows and columns of ``Q``
    that are not zero; upper triangle only), a recursive quasi-triangular
    solve of :math:`T Y + Y T^T + C = 0` whose work is matrix products (level 3),
    :math:`\hat X = U Y U^T` (exactly symmetric), the relative residual
    :math:`\|\hat A\hat X + \hat X\hat A^T + \hat Q\|_F / (2\|\hat A\|_F\|\hat X\|_F + \|\hat Q\|_F)`,
    then :math:`X = D \hat X D`. The GIL is released and both cores are used for the products.

    Examples
    --------
    >>> import numpy as np, pamix
    >>> A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    >>> X = pamix.lyap(A, np.eye(2))
    >>> bool(np.allclose(A @ X + X @ A.T + np.eye(2), 0))
    True
    """
    if refine is not None and not isinstance(refine, (bool, np.bool_)):
        raise ValueError(f"refine: expected True, False or None, got {refine!r}")
    if isinstance(A, LyapunovSolver):
        if refine is not None:
            raise ValueError("refine: not an option of a LyapunovSolver's solve; pass the matrix A")
        return A.solve(Q, full_output)
    a = as_matrix("A", A)
    if a.shape[0] != a.shape[1]:
        raise_square("A", a)
    q = as_matrix("Q", Q, (a.shape[0], a.shape[0]))
    return _with_accuracy(
        _core.lyap(a, q, True, None if refine is None else bool(refine)), full_output
    )


# Fewer significant digits than this in X raise an AccuracyWarning.
MIN_DIGITS = 6.0


def _with_accuracy(out: tuple[np.ndarray, dict[str, Any]], full_output: bool) -> Any:
    """Warn when the solve's condition estimate leaves fewer than ``MIN_DIGITS`` digits."""
    x, info = out
    if info["digits"] < MIN_DIGITS:
        import warnings

        from .errors import AccuracyWarning

        warnings.warn(
            f"lyap: about {info['digits']:.1f} significant digits left in X (condition "
            f"estimate {info['condition']:.2e}: min |λi + λj| = {info['separation']:.2e} "
            f"against max |λi| = {info['spectral_radius']:.2e})",
            AccuracyWarning,
            stacklevel=3,
        )
    return (x, info) if full_output else x


class LyapunovSolver:
    r"""The real Schur form of one A, computed once, for many equations
    :math:`A X + X A^T + Q = 0` (``pamix.lyap(solver, Q)`` or ``solver.solve(Q)``).

    The Schur form is two thirds of a Lyapunov solve; every further right-hand side costs
    the two congruences and the quasi-triangular solve only. Each solve checks its residual
    as :func:`lyap` does.

    Parameters
    ----------
    A : (n, n) array_like
        Real square matrix (finite).

    Examples
    --------
    >>> import numpy as np, pamix
    >>> s = pamix.LyapunovSolver(np.array([[-1.0, 2.0], [0.0, -3.0]]))
    >>> X1, X2 = s.solve(np.eye(2)), pamix.lyap(s, 2 * np.eye(2))
    >>> bool(np.allclose(X2, 2 * X1)), round(s.max_re_eig, 12)
    (True, -1.0)
    """

    def __init__(self, A: object) -> None:
        a = as_matrix("A", A)
        if a.shape[0] != a.shape[1]:
            raise_square("A", a)
        self._core = _core.LyapunovSolver(a)
        self.n: int = int(a.shape[0])

    @property
    def max_re_eig(self) -> float:
        """Largest real part of the eigenvalues of A (from its Schur form)."""
        return float(self._core.max_re_eig)

    def solve(self, Q: object, full_output: bool = False) -> Any:
        """X solving A X + X Aᵀ + Q = 0 (``(X, info)`` with ``full_output``, as :func:`lyap`)."""
        q = as_matrix("Q", Q, (self.n, self.n))
        return _with_accuracy(self._core.solve(q, True), full_output)

    def __repr__(self) -> str:
        return f"LyapunovSolver(n={self.n}, max_re_eig={self.max_re_eig:.4g})"


def schur(A: object, full_output: bool = False) -> Any:
    r"""Real Schur factorisation :math:`A = Z T Z^T` (pamix's own, on the Rust core).

    Parameters
    ----------
    A : (n, n) array_like
        Real, finite, square matrix.
    full_output : bool
        Also return a dict with the seconds of the two phases (``t_hessenberg``: reduction
        to Hessenberg form and the explicit orthogonal factor; ``t_qr``: the multishift QR
        iteration).

    Returns
    -------
    T : (n, n) ndarray
        Upper quasi-triangular: zero below the subdiagonal; 1×1 blocks are the real
        eigenvalues, 2×2 blocks are standardised (equal diagonal entries, off-diagonal
        entries of opposite sign) and hold a complex-conjugate pair — LAPACK's convention.
    Z : (n, n) ndarray
        Orthogonal.
    info : dict
        Only with ``full_output=True``.

    Raises
    ------
    InputError
        ``A`` not square or not finite.
    ConvergenceError
        The QR iteration did not converge (30 sweeps per eigenvalue, as LAPACK).

    Notes
    -----
    Blocked Householder reduction to Hessenberg form (faer), then the small-bulge
    multishift QR iteration with aggressive early deflation (Braman, Byers and Mathias
    2002) in the structure of LAPACK's xLAQR0/3/5, with the orthogonal updates applied by
    matrix products. This is the factorisation behind :func:`lyap` and
    :class:`LyapunovSolver`. Deterministic: the same bits on every run.

    Examples
    --------
    >>> import numpy as np, pamix
    >>> A = np.array([[1.0, 2.0], [-3.0, 1.0]])
    >>> T, Z = pamix.schur(A)
    >>> bool(np.allclose(Z @ T @ Z.T, A)), bool(np.allclose(Z.T @ Z, np.eye(2)))
    (True, True)
    """
    a = as_matrix("A", A)
    if a.shape[0] != a.shape[1]:
        raise_square("A", a)
    t, z, info = _core.schur(a)
    return (t, z, info) if full_output else (t, z)


def lyap_residual(A: object, X: object, Q: object) -> float:
    r"""Relative residual :math:`\|AX + XA^T + Q\|_F / (2\|A\|_F\|X\|_F + \|Q\|_F)`."""
    a = as_matrix("A", A)
    n = a.shape[0]
    return _core.lyap_residual(a, as_matrix("X", X, (n, n)), as_matrix("Q", Q, (n, n)))


def raise_square(name: str, a: np.ndarray) -> None:
    from .errors import InputError

    raise InputError(f"{name}: must be square, found shape {a.shape}")
