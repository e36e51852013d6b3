r"""Controller design for structures: LQR (Hamiltonian sign function + Newton–Kleinman on the Rust core) and the
output-variance-constrained (OVC) controller of Hsieh, Skelton & Damra (1989).

Conventions: state :math:`x = (q, \dot q)`, :math:`\dot x = A x + B u`, full-state feedback
:math:`u = -K x` (scipy / python-control's sign). In the paper's notation :math:`u = G H x`,
so :math:`G H = -K`. The disturbance convention for covariances (a unit impulse at each coordinate):
:math:`X_0 = B_w B_w^T` with :math:`B_w = [0; M^{-1}]` (a unit impulse at each coordinate).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from .._validate import as_matrix, as_vector
from ..errors import ConvergenceError, InputError
from ..models.base import first_order
from .controller import Controller

__all__ = [
    "lqg",
    "LQGController",
    "Controller",
    "lqr",
    "ovc",
    "state_space",
    "covariance",
    "LQRResult",
    "OVCResult",
    "impulse_covariance_input",
]

#: ``lqr`` warns when the closed loop's max Re λ is above −MARGIN_WARN · max |λ|.
MARGIN_WARN = 1e-8

#: Default Newton–Kleinman stopping tolerance on the relative step ‖P_k − P_{k−1}‖/‖P_k‖.
NK_TOL = 1e-13
#: The Riccati residual every LQR result must meet (relative, see :class:`LQRResult`).
CARE_RESIDUAL_MAX = 1e-9


def state_space(M: Any, D: Any, K: Any, B: Any | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""First-order form of :math:`M\ddot q + D\dot q + Kq = B u` (paper Eq. 29):
    :math:`A = [0, I; -M^{-1}K, -M^{-1}D]`, :math:`B_s = [0; M^{-1}B]`.

    ``B`` defaults to the identity (a force at every coordinate)."""
    Mm = as_matrix("M", M)
    n = Mm.shape[0]
    Dm = as_matrix("D", D, (n, n))
    Km = as_matrix("K", K, (n, n))
    Bm = np.eye(n) if B is None else as_matrix("B", B, (n, None))
    try:
        L = np.linalg.cholesky(0.5 * (Mm + Mm.T))
    except np.linalg.LinAlgError:
        raise InputError("M: must be symmetric positive definite") from None
    del L
    return first_order(0.5 * (Mm + Mm.T), Dm, Km, Bm)


def covariance(A: Any, X0: Any) -> np.ndarray:
    r"""Closed-loop covariance X of :math:`AX + XA^T + X_0 = 0` (paper Eq. 30), solved by
    :func:`pamix.lyap` after diagonal balancing of A (exact powers of 2): structural state
    matrices have :math:`\|A\| \sim \omega_{max}^2` but eigenvalues of modulus
    :math:`\omega_{max}`, and balancing closes that gap."""
    a = as_matrix("A", A)
    n = a.shape[0]
    if a.shape[1] != n:
        raise InputError(f"A: must be square, found shape {a.shape}")
    return _core.lyap(a, as_matrix("X0", X0, (n, n)), False)


def impulse_covariance_input(M: Any) -> np.ndarray:
    r""":math:`X_0 = [0; M^{-1}][0; M^{-1}]^T` — a unit impulse at each coordinate, the disturbance convention of the redesign."""
    Mm = as_matrix("M", M)
    n = Mm.shape[0]
    z = np.zeros((n, n))
    Bw = first_order(Mm, z, z)[1]
    X0 = Bw @ Bw.T
    return 0.5 * (X0 + X0.T)


@dataclass(frozen=True)
class LQRResult:
    r"""Solution of the LQR problem :math:`\min \int x^TQx + u^TRu\,dt`, :math:`u = -Kx`.

    Attributes
    ----------
    K : (m, n) gain; P : (n, n) stabilising CARE solution; iterations : Newton–Kleinman
    steps; sign_iterations : steps of the Hamiltonian sign-function start (0 when
    Newton–Kleinman started from K0 or 0); start : how Newton–Kleinman started ("sign",
    "K0", "zero", or "zero (sign start abandoned: …why…)"); residual : relative CARE
    residual ‖AᵀP+PA−PBR⁻¹BᵀP+Q‖_F / (2‖A‖_F‖P‖_F + ‖PBR⁻¹BᵀP‖_F + ‖Q‖_F); step : last
    relative change of P; stability : how the stability of A − BK was proved —
    ``"Lyapunov certificate"`` (P ≻ 0 and −((A−BK)ᵀP + P(A−BK)) ⪰ 2μP + τI, see
    :func:`lqr`) or ``"eigenvalues"``.
    eigenvalues : closed-loop eigenvalues of A − BK (the core's, without eigenvectors).
        When the Lyapunov certificate decided stability they are computed on first access
        (about half a Lyapunov solve of the same size) and kept.
    """

    K: np.ndarray
    P: np.ndarray
    iterations: int
    residual: float
    step: float
    sign_iterations: int = 0
    start: str = ""
    stability: str = "eigenvalues"
    _eigenvalues: np.ndarray | None = field(default=None, repr=False, compare=False)
    _closed_loop: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Closed-loop eigenvalues of A − BK (computed on first access if not yet known)."""
        if self._eigenvalues is None:
            if self._closed_loop is None:
                raise InputError("LQRResult: built without its eigenvalues or its A − BK")
            acl = self._closed_loop
            ev = _core.eigenvalues(acl) if acl.shape[0] else np.zeros(0, dtype=complex)
            object.__setattr__(self, "_eigenvalues", ev)
            object.__setattr__(self, "_closed_loop", None)
        assert self._eigenvalues is not None
        return self._eigenvalues

    @property
    def converged(self) -> bool:
        return bool(self.residual <= CARE_RESIDUAL_MAX)

    @property
    def abscissa(self) -> float:
        """Largest real part of the closed-loop eigenvalues (−inf for an empty system)."""
        return float(np.max(self.eigenvalues.real)) if self.eigenvalues.size else -np.inf

    def __repr__(self) -> str:
        # the spectrum only when it is known: printing does not start an eigenvalue solve
        stab = (
            f"max Re λ={self.abscissa:.4g}"
            if self._eigenvalues is not None
            else f"stable by {self.stability}"
        )
        return (
            f"LQRResult(K: {self.K.shape}, sign_iterations={self.sign_iterations}, "
            f"iterations={self.iterations}, residual={self.residual:.2e}, {stab})"
        )


def lqr(
    A: Any,
    B: Any,
    Q: Any,
    R: Any | None = None,
    *,
    K0: Any | None = None,
    tol: float = NK_TOL,
    max_iter: int = 60,
    method: str = "sign",
    residual_tol: float = CARE_RESIDUAL_MAX,
) -> LQRResult:
    r"""Full-state LQR: Hamiltonian sign-function start, then Newton–Kleinman on :func:`pamix.lyap`.

    Solves :math:`A^TP + PA - PBR^{-1}B^TP + Q = 0` and returns :math:`K = R^{-1}B^TP`.

    * ``method="sign"`` (default): the matrix sign function of the Hamiltonian
      :math:`H = [A, -BR^{-1}B^T; -Q, -A^T]` (Newton iteration with determinant scaling,
      ~15 inversions of a 2n × 2n matrix, no Schur form; while Q ≻ 0 through the
      symmetric quasi-definite :math:`JH` at half the cost of LU) gives a first P;
      Newton–Kleinman then polishes it (usually 1 step). A need not be stable, only (A, B) stabilisable and
      (Q, A) detectable. If the sign-function gain does not stabilise, it falls back to
      ``"newton"``.
    * ``method="newton"``: Newton–Kleinman from ``K0``, or from :math:`K_0 = 0` when A is
      stable (every damped structure is); each step solves
      :math:`(A-BK_k)^TP_k + P_k(A-BK_k) + Q + K_k^TRK_k = 0`. A given ``K0`` always
      selects this.

    Every Newton step checks that A − BK is stable (from the Schur form of its Lyapunov
    solve). Stops when the relative step of P is below ``tol`` (or at the rounding floor)
    and checks the relative CARE residual (≤ ``residual_tol``, default 1e-9, else
    :class:`ConvergenceError`; very ill-conditioned problems, e.g. ‖Q‖/‖R‖ ≥ 1e10, can need
    a looser one).

    The returned gain's A − BK is then proved stable in the core, first by the Lyapunov
    function P itself. With :math:`W = -((A-BK)^TP + P(A-BK))`, an eigenpair
    :math:`(\lambda, v)` of A − BK has :math:`-2\,\mathrm{Re}\,\lambda \, v^*Pv = v^*Wv`, so
    two Cholesky factorisations showing P ≻ 0 and :math:`W \succeq 2\mu P + \tau I`, with
    :math:`\mu = 10^{-8} \min(\|A-BK\|_1, \|A-BK\|_\infty, \|A-BK\|_F)` and τ a bound on
    the rounding of W, prove every eigenvalue :math:`\mathrm{Re}\,\lambda \le -10^{-8}\rho`
    (the margin of the warning below). For the CARE's P, W is :math:`Q + K^TRK` less the
    Riccati residual (Kleinman's argument), so the test decides whenever
    :math:`Q + K^TRK` is definite above that residual (``stability="Lyapunov
    certificate"``; it costs one n × n product and two factorisations, a fraction of the
    spectrum, which :attr:`LQRResult.eigenvalues` then computes on first access). When it
    does not decide (Q + KᵀRK singular or nearly so, as with a weight of low rank; a
    smaller margin), the eigenvalues do, at once
    (``stability="eigenvalues"``): an unstable A − BK raises :class:`ConvergenceError`, and
    a closed loop within a relative 1e-8 of marginal stability draws a ``RuntimeWarning`` —
    with an undetectable mode of (Q, A) on the imaginary axis no stabilising solution
    exists.

    Parameters
    ----------
    A : (n, n) array_like, or a model with ``.M`` and ``.K`` (see below)
    B : (n, m) array_like
        Input matrix. If ``A`` is a structural model (``pamix.fem`` model), ``A`` is built
        with :func:`state_space` from its M, its K and ``A.D`` if set (pass the damping via
        ``model.D = model.damping(...)``), and ``B`` is the *force* input over the DOFs (n_q × m).
    Q : (n, n) array_like, symmetric ⪰ 0 (checked: min eigenvalue ≥ −1e-12·‖Q‖₂)
    R : (m, m) array_like, symmetric ≻ 0 (default I)

    Examples
    --------
    >>> import numpy as np, pamix.control as pc
    >>> r = pc.lqr(np.array([[-1.0]]), np.array([[1.0]]), np.array([[3.0]]))
    >>> round(float(r.P[0, 0]), 12)
    1.0
    """
    if hasattr(A, "M") and hasattr(A, "K"):
        D = getattr(A, "D", None)
        if D is None:
            raise InputError(
                "A: structural model has no damping D (set model.D = model.damping(...))"
            )
        A, B = state_space(A.M, D, A.K, B)
    a = as_matrix("A", A)
    n = a.shape[0]
    if a.shape[1] != n:
        raise InputError(f"A: must be square, found shape {a.shape}")
    b = as_matrix("B", B, (n, None))
    m = b.shape[1]
    q = as_matrix("Q", Q, (n, n))
    r = np.eye(m) if R is None else as_matrix("R", R, (m, m))
    k0 = None if K0 is None else as_matrix("K0", K0, (m, n))
    if not (tol > 0 and np.isfinite(tol)):
        raise InputError(f"tol: must be a positive number, got {tol}")
    if method not in ("sign", "newton"):
        raise InputError(f"method: must be 'sign' or 'newton', got {method!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError(f"max_iter: must be a positive integer, got {max_iter!r}")
    if not (residual_tol > 0 and np.isfinite(residual_tol)):
        raise InputError(f"residual_tol: must be a positive number, got {residual_tol}")
    if n and np.allclose(q, q.T, rtol=0, atol=1e-10 * max(1.0, float(np.max(np.abs(q))))):
        # a diagonal Q (the common weight) has its diagonal as spectrum
        ev_q = (
            np.sort(np.diag(q))
            if np.count_nonzero(q - np.diag(np.diag(q))) == 0
            else np.linalg.eigvalsh(0.5 * (q + q.T))
        )
        if ev_q[0] < -1e-12 * max(abs(ev_q[-1]), abs(ev_q[0])):
            raise InputError(
                f"Q: must be positive semidefinite (smallest eigenvalue {ev_q[0]:.3e}, "
                f"largest {ev_q[-1]:.3e})"
            )
    P, K, it, sit, res, step, start, certified = _core.care(
        a, b, q, r, k0, float(tol), int(max_iter), method == "sign"
    )
    if not res <= residual_tol:
        raise ConvergenceError(
            f"lqr: Riccati residual {res:.2e} > residual_tol = {residual_tol:.0e} after {it} "
            f"Newton steps (stalled at the rounding floor, step {step:.1e}: an ill-conditioned "
            "problem; a larger residual_tol accepts this P)"
        )
    ev: np.ndarray | None = None
    acl = a - b @ K
    if certified:
        # P proves A − BK stable with Re λ ≤ −MARGIN_WARN · ρ: the spectrum waits until asked
        stability = "Lyapunov certificate"
    else:
        # the certificate did not decide: the closed loop's spectrum (in the core, no vectors)
        stability = "eigenvalues"
        ev = _core.eigenvalues(acl) if n else np.zeros(0, dtype=complex)
        abscissa = float(np.max(ev.real)) if n else -np.inf
        if not abscissa < 0:
            raise ConvergenceError(
                f"lqr: the computed gain does not stabilise A − B·K (max Re λ = {abscissa:.3e}): "
                "no stabilising solution? check that (A, B) is stabilisable and (Q, A) detectable"
            )
        scale = float(np.max(np.abs(ev))) if n else 0.0
        if abscissa > -MARGIN_WARN * scale:
            warnings.warn(
                f"lqr: the closed loop is nearly marginally stable (max Re λ = {abscissa:.3e}, "
                f"max |λ| = {scale:.3e}); if (Q, A) has an undetectable mode on or near the "
                "imaginary axis, no stabilising solution exists and this P is not meaningful",
                RuntimeWarning,
                stacklevel=2,
            )
    return LQRResult(
        K=K,
        P=P,
        iterations=it,
        residual=res,
        step=step,
        sign_iterations=sit,
        start=start,
        stability=stability,
        _eigenvalues=ev,
        _closed_loop=acl if ev is None else None,
    )


@dataclass
class OVCResult:
    r"""Output-variance-constrained controller.

    Attributes
    ----------
    K : (m, n) gain (u = −K x; the paper's G H = −K); q : output weights
    (Q = Cᵀ diag(q) C); variances : final output variances diag(C X Cᵀ); bounds : σ²;
    active : constraints with q_i > 0 that bind; power : trace(R K X Kᵀ); X : closed-loop
    covariance; iterations; converged; history : (q, variances) per iteration.
    """

    K: np.ndarray
    q: np.ndarray
    variances: np.ndarray
    bounds: np.ndarray
    active: np.ndarray
    power: float
    X: np.ndarray
    iterations: int
    converged: bool
    violation: float
    complementarity: float
    history: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list, repr=False)

    def __repr__(self) -> str:
        ratio = np.array2string(self.variances / self.bounds, precision=4)
        return (
            f"OVCResult(power={self.power:.5g}, variance/bound={ratio}, "
            f"iterations={self.iterations}, converged={self.converged})"
        )


def ovc(
    A: Any,
    B: Any,
    C: Any,
    sigma2: Any,
    R: Any | None = None,
    *,
    X0: Any | None = None,
    M: Any | None = None,
    q0: Any | None = None,
    beta: float = 1.0,
    tol: float = 1e-6,
    max_iter: int = 500,
    lqr_tol: float = NK_TOL,
) -> OVCResult:
    r"""Output-variance-constrained (OVC) controller, Hsieh, Skelton & Damra (1989).

    Minimise the control power :math:`U = \mathrm{tr}(R K X K^T)` subject to
    :math:`(C X C^T)_{ii} \le \sigma_i^2`, where X solves
    :math:`(A-BK)X + X(A-BK)^T + X_0 = 0`. The solution is an LQR gain with output weight
    :math:`Q = C^T \mathrm{diag}(q) C` whose multipliers q are found by the iteration

    .. math:: q_i \leftarrow q_i\,(\mathrm{var}_i/\sigma_i^2)^{\beta},

    started at :math:`q_i = 1/\sigma_i^2` (or ``q0``). It stops when every output meets its
    bound to relative ``tol`` and every constraint with a non-negligible weight is active to
    ``tol`` (complementarity :math:`\max_i (q_i/\max q)\,|1-\mathrm{var}_i/\sigma_i^2|`);
    inactive constraints see their q_i shrink geometrically.

    Parameters
    ----------
    A, B : state-space matrices (n × n, n × m)
    C : (n_y, n) output matrix
    sigma2 : (n_y,) variance bounds σᵢ² > 0
    R : control weight (default I)
    X0 : disturbance covariance input; default (a unit impulse at each coordinate) :math:`[0;M^{-1}][0;M^{-1}]^T`
        (needs ``M``)
    M : mass matrix, used only to build the default X0
    beta : exponent of the update (1 is HSD's; smaller is more cautious)
    """
    a = as_matrix("A", A)
    n = a.shape[0]
    b = as_matrix("B", B, (n, None))
    m = b.shape[1]
    c = as_matrix("C", C, (None, n))
    ny = c.shape[0]
    s2 = as_vector("sigma2", sigma2, ny)
    if np.any(s2 <= 0):
        raise InputError(f"sigma2: every bound must be > 0, got {s2}")
    r = np.eye(m) if R is None else as_matrix("R", R, (m, m))
    if X0 is None:
        if M is None:
            raise InputError("X0: give X0, or M to use the default X0 = [0; M⁻¹][0; M⁻¹]ᵀ")
        X0m = impulse_covariance_input(M)
        if X0m.shape[0] != n:
            raise InputError(
                f"M: expected shape ({n // 2}, {n // 2}) for {n} states, found {np.shape(M)}"
            )
    else:
        X0m = as_matrix("X0", X0, (n, n))
    q = 1.0 / s2 if q0 is None else as_vector("q0", q0, ny).copy()
    if np.any(q < 0):
        raise InputError("q0: weights must be >= 0")
    if not (0 < beta <= 4):
        raise InputError(f"beta: must be in (0, 4], got {beta}")
    history: list[tuple[np.ndarray, np.ndarray]] = []
    K_prev = None
    viol = comp = np.inf
    for it in range(1, max_iter + 1):
        Q = c.T @ (q[:, None] * c)
        res = lqr(a, b, 0.5 * (Q + Q.T), r, K0=K_prev, tol=lqr_tol)
        K = res.K
        X = _core.lyap(a - b @ K, X0m, False)
        var = np.einsum("ij,jk,ik->i", c, X, c)
        history.append((q.copy(), var.copy()))
        ratio = var / s2
        viol = float(np.max(ratio - 1.0))
        weight = q / np.max(q) if np.max(q) > 0 else q
        comp = float(np.max(weight * np.abs(1.0 - ratio)))
        if viol <= tol and comp <= tol:
            power = float(np.trace(r @ K @ X @ K.T))
            return OVCResult(
                K=K,
                q=q,
                variances=var,
                bounds=s2,
                active=weight > 1e-6,
                power=power,
                X=X,
                iterations=it,
                converged=True,
                violation=viol,
                complementarity=comp,
                history=history,
            )
        q = q * ratio**beta
        K_prev = K
    raise ConvergenceError(
        f"ovc: no convergence in {max_iter} iterations (max violation {viol:.2e}, "
        f"complementarity {comp:.2e} > tol {tol:.0e}); try beta < 1 or more iterations"
    )


@dataclass(frozen=True, eq=False)
class LQGController(Controller):
    r"""The observer-based (LQG) controller of :func:`lqg`, a :class:`Controller` with
    :math:`A_c = A - BK - LC + LD_pK`, :math:`B_c = L`, :math:`C_c = -K`, :math:`D_c = 0`.

    Attributes
    ----------
    A, B, C, D : the controller (Ac, Bc, Cc, Dc)
    K : (m, n) regulator gain (u = −K x̂); L : (n, p) Kalman filter gain
    regulator, filter : the two :class:`LQRResult` (the filter's is the dual problem: its
    ``P`` is the estimation error covariance and its ``K`` is Lᵀ)
    """

    K: np.ndarray
    L: np.ndarray
    regulator: LQRResult
    filter: LQRResult

    def __repr__(self) -> str:
        return (
            f"LQGController(n_states={self.n_states}, measurements={self.n_measurements}, "
            f"actuators={self.n_actuators}, regulator residual {self.regulator.residual:.1e}, "
            f"filter residual {self.filter.residual:.1e})"
        )


def lqg(
    A_or_model: Any,
    B: Any,
    C: Any,
    Q: Any,
    R: Any,
    W: Any,
    V: Any,
    *,
    D: Any | None = None,
    tol: float = NK_TOL,
    residual_tol: float = CARE_RESIDUAL_MAX,
) -> LQGController:
    r"""The LQG controller: an LQR state feedback on a Kalman filter's estimate.

    For the plant :math:`\dot x = A x + B u + w`, :math:`y = C x + D u + v` with white
    noises of intensities :math:`E[ww^T] = W` (on the state) and :math:`E[vv^T] = V`, it
    solves two Riccati equations on the core's CARE solver (:func:`lqr`):

    * the regulator :math:`A^TP + PA - PBR^{-1}B^TP + Q = 0`, :math:`K = R^{-1}B^TP`;
    * the filter (the dual problem) :math:`AS + SA^T - SC^TV^{-1}CS + W = 0`,
      :math:`L = SC^TV^{-1}`;

    and returns the observer-based controller
    :math:`\dot{\hat x} = A\hat x + Bu + L(y - C\hat x - Du)`, :math:`u = -K\hat x` in the
    form :math:`\dot x_c = A_c x_c + B_c y`, :math:`u = C_c x_c + D_c y` that
    :func:`pamix.redesign` takes as ``controller=``:

    .. math:: A_c = A - BK - LC + LDK,\quad B_c = L,\quad C_c = -K,\quad D_c = 0.

    Signs: u = Cc x_c + Dc y is the actuator command (positive feedback convention of the
    redesign, u = G y); :math:`x_c = \hat x` is the state estimate.

    Parameters
    ----------
    A_or_model : (n, n) array_like, or a structural model with ``M``, ``K`` and ``D``
        With a model, A and the input matrix come from :func:`state_space` (``B`` is then
        the force input over the coordinates, n_q × m, as in :func:`lqr`).
    B : (n, m) array_like (or n_q × m forces with a model)
    C : (p, n) array_like, the measured outputs (for a redesign: the sensors H)
    Q : (n, n) state weight ⪰ 0;  R : (m, m) control weight ≻ 0
    W : (n, n) process-noise intensity ⪰ 0;  V : (p, p) measurement-noise intensity ≻ 0
    D : (p, m) array_like, optional
        The plant's feedthrough y = C x + D u (default 0).
    tol, residual_tol : as in :func:`lqr` (both Riccati equations)

    Returns
    -------
    LQGController
        A :class:`Controller` (``A``, ``B``, ``C``, ``D``, ``to_statespace()``) with the
        gains ``K``, ``L`` and both Riccati solutions.

    Examples
    --------
    >>> import numpy as np, pamix.control as pc
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.1]]); B = np.array([[0.0], [1.0]])
    >>> c = pc.lqg(A, B, np.array([[1.0, 0.0]]), np.eye(2), np.eye(1), np.eye(2), np.eye(1))
    >>> c.n_states, c.D.shape
    (2, (1, 1))
    """
    if hasattr(A_or_model, "M") and hasattr(A_or_model, "K"):
        Dm = getattr(A_or_model, "D", None)
        if Dm is None:
            raise InputError(
                "A_or_model: structural model has no damping D (set model.D = model.damping(...))"
            )
        A, B = state_space(A_or_model.M, Dm, A_or_model.K, B)
    else:
        A = A_or_model
    a = as_matrix("A", A)
    n = a.shape[0]
    if a.shape[1] != n:
        raise InputError(f"A: must be square, found shape {a.shape}")
    b = as_matrix("B", B, (n, None))
    m = b.shape[1]
    c = as_matrix("C", C, (None, n))
    p = c.shape[0]
    q = as_matrix("Q", Q, (n, n))
    r = as_matrix("R", R, (m, m))
    w = as_matrix("W", W, (n, n))
    v = as_matrix("V", V, (p, p))
    d = np.zeros((p, m)) if D is None else as_matrix("D", D, (p, m))
    for name, x in (("R", r), ("V", v)):
        xs = 0.5 * (x + x.T)
        if not np.allclose(x, x.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(x).max()))):
            raise InputError(f"{name}: must be symmetric")
        if np.linalg.eigvalsh(xs)[0] <= 0:
            raise InputError(f"{name}: must be positive definite")
    try:
        reg = lqr(a, b, q, r, tol=tol, residual_tol=residual_tol)
    except (InputError, ConvergenceError) as exc:
        raise type(exc)(f"lqg (regulator: A, B, Q, R): {exc}") from None
    try:
        fil = lqr(a.T, c.T, w, v, tol=tol, residual_tol=residual_tol)
    except (InputError, ConvergenceError) as exc:
        msg = str(exc).replace("Q:", "W:").replace("R:", "V:")
        raise type(exc)(f"lqg (filter: A, C, W, V; the dual problem): {msg}") from None
    K = reg.K
    L = fil.K.T
    Ac = a - b @ K - L @ c + L @ d @ K
    return LQGController(
        A=Ac,
        B=L,
        C=-K,
        D=np.zeros((m, p)),
        K=K,
        L=L,
        regulator=reg,
        filter=fil,
    )
