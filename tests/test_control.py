"""pamix.control: LQR against scipy's CARE solver, OVC meets its variance bounds, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import pamix
import pamix.control as pc
import pamix.fem as fem
from pamix.models import chain_system, random_stable


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("n", [2, 6, 15, 30])
def test_lqr_matches_scipy_random(n: int) -> None:
    rng = np.random.default_rng(n)
    A = random_stable(n, seed=n, shift=0.1)
    B = rng.standard_normal((n, max(1, n // 3)))
    C = rng.standard_normal((n, n))
    Q = C @ C.T / n
    Rh = rng.standard_normal((B.shape[1], B.shape[1]))
    R = Rh @ Rh.T + np.eye(B.shape[1])
    r = pc.lqr(A, B, Q, R)
    P = sla.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    assert _rel(r.P, P) <= 1e-8
    assert _rel(r.K, K) <= 1e-8
    assert r.residual <= 1e-12 and r.converged
    assert np.max(r.eigenvalues.real) < 0
    assert np.allclose(
        np.sort_complex(r.eigenvalues), np.sort_complex(np.linalg.eigvals(A - B @ K))
    )


@pytest.mark.parametrize("n", [5, 30, 90])
def test_lqr_unstable_random_matches_scipy(n: int) -> None:
    # A with eigenvalues up to Re λ = +0.4: only the sign-function start can begin here
    rng = np.random.default_rng(100 + n)
    A = random_stable(n, seed=n, shift=0.1) + 0.5 * np.eye(n)
    B = rng.standard_normal((n, max(1, n // 4)))
    Q = np.eye(n)
    R = np.eye(B.shape[1])
    r = pc.lqr(A, B, Q, R)
    P = sla.solve_continuous_are(A, B, Q, R)
    assert r.start == "sign" and r.iterations <= 3
    assert _rel(r.P, P) <= 1e-8 and r.residual <= 1e-13
    assert r.abscissa < 0 < np.max(np.linalg.eigvals(A).real)


def small_frame() -> tuple[fem.Frame2D, np.ndarray]:
    f = fem.Frame2D(
        [[0, 0], [0, 40], [0, 80], [0, 120]],
        [[0, 1], [1, 2], [2, 3]],
        E=1e7,
        rho=2.591e-4,
        A=1.0,
        I=1 / 12,
        fixed=[0],
    )
    f.D = f.damping(0.01, modes=(0, -1))
    B = np.zeros((f.n_dofs, 2))
    B[f.dof_index(3, "x"), 0] = 1.0
    B[f.dof_index(3, "rz"), 1] = 1.0
    return f, B


def test_lqr_of_a_lightly_damped_frame() -> None:
    f, B = small_frame()
    A, Bs = pc.state_space(f.M, f.D, f.K, B)
    n = A.shape[0]
    Q = np.diag(np.concatenate([np.diag(f.K), np.diag(f.M)]))  # energy-like, well scaled
    r = pc.lqr(f, B, Q)  # the structure form
    P = sla.solve_continuous_are(A, Bs, Q, np.eye(2))
    assert _rel(r.P, P) <= 1e-8
    assert r.P.shape == (n, n) and r.K.shape == (2, n)


def test_lqr_unstable_a() -> None:
    A = np.array([[0.0, 1.0], [2.0, -1.0]])  # eigenvalues 1, −2
    B = np.array([[0.0], [1.0]])
    Q = np.eye(2)
    P = sla.solve_continuous_are(A, B, Q, np.eye(1))
    # the sign-function start needs no stabilising gain
    r = pc.lqr(A, B, Q)
    assert r.sign_iterations > 0 and _rel(r.P, P) <= 1e-12
    assert np.max(r.eigenvalues.real) < 0
    # Newton–Kleinman alone needs one, and says so
    with pytest.raises(pamix.InputError, match="K0"):
        pc.lqr(A, B, Q, method="newton")
    with pytest.raises(pamix.InputError, match="K0: A − B·K0 is not stable"):
        pc.lqr(A, B, Q, K0=np.zeros((1, 2)))
    r = pc.lqr(A, B, Q, K0=np.array([[5.0, 2.0]]))
    assert r.sign_iterations == 0 and _rel(r.P, P) <= 1e-10
    # no gain stabilises an unstable mode the input cannot reach
    with pytest.raises(pamix.InputError, match="stabilisable"):
        pc.lqr(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), Q)
    with pytest.raises(pamix.InputError, match="method"):
        pc.lqr(A, B, Q, method="schur")


@pytest.mark.parametrize("n", [40, 120])
def test_lqr_sign_and_newton_agree(n: int) -> None:
    A, Bw = chain_system(n // 2, zeta=0.01, seed=n)
    B = Bw[:, [n // 2, n - 1]]
    Q = np.eye(n)
    rs = pc.lqr(A, B, Q)
    rn = pc.lqr(A, B, Q, method="newton")
    assert rs.sign_iterations > 0 and rn.sign_iterations == 0
    assert rs.iterations <= 3 < rn.iterations
    assert _rel(rs.K, rn.K) <= 1e-10
    assert rs.residual <= 1e-13


@pytest.mark.parametrize("unit", [1.0, 1e-3, 1e3])
def test_lqr_stability_certificate_and_lazy_eigenvalues(unit: float) -> None:
    # the same lightly damped chain with time in s, ms and ks (A, B scale by 1/unit): the
    # Lyapunov certificate proves A − BK stable with margin in every unit, and the spectrum
    # asked for afterwards is the closed loop's and meets the margin it proved
    A, Bw = chain_system(30, zeta=0.02, seed=4)
    A, B = A / unit, Bw[:, [30, 59]] / unit
    r = pc.lqr(A, B, np.eye(60))
    assert r.stability == "Lyapunov certificate"
    assert "stable by Lyapunov certificate" in repr(r)
    ev = r.eigenvalues
    assert np.allclose(
        np.sort_complex(ev), np.sort_complex(np.linalg.eigvals(A - B @ r.K)), rtol=1e-9
    )
    assert np.max(ev.real) <= -pc.MARGIN_WARN * np.max(np.abs(ev))
    assert r.eigenvalues is ev and "max Re λ" in repr(r)
    # a weight of rank 2 on 60 states: Q + KᵀRK is singular, the certificate does not
    # decide and the eigenvalues are computed at once
    Q = np.zeros((60, 60))
    Q[0, 0] = Q[29, 29] = 1.0
    r2 = pc.lqr(A, B, Q)
    assert r2.stability == "eigenvalues" and r2.abscissa < 0


def test_lqr_weakly_controlled_undamped_chain_needs_the_hamiltonian_scaling() -> None:
    # ‖P‖ ≈ 1e9: without P = βP̃ scaling the sign iteration stalls (review finding);
    # scipy's QZ fails on this one. The closed loop is nearly marginal: a warning says so.
    m = 60
    K = 2 * np.eye(m) - np.eye(m, k=1) - np.eye(m, k=-1)
    K[-1, -1] = 1
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-K, np.zeros((m, m))]])
    B = np.zeros((2 * m, 1))
    B[m, 0] = 1
    with pytest.warns(RuntimeWarning, match="nearly marginally stable"):
        r = pc.lqr(A, B, np.eye(2 * m), 1e12 * np.eye(1))
    assert r.start == "sign" and r.residual <= 1e-12
    # a margin below 1e-8 ρ: the Lyapunov certificate cannot decide, the spectrum does
    assert r.stability == "eigenvalues"
    assert -1e-7 < np.max(r.eigenvalues.real) < 0
    with pytest.warns(RuntimeWarning):
        rk = pc.lqr(A, B, np.eye(2 * m), 1e12 * np.eye(1), K0=r.K)  # Newton from its own gain
    # both residuals ~2e-16; P itself is ill-conditioned here (closed-loop margin 5e-9)
    assert rk.start == "K0" and rk.residual <= 1e-12 and _rel(rk.P, r.P) <= 1e-7


def test_lqr_start_and_options() -> None:
    A, Bw = chain_system(10, zeta=0.02, seed=3)
    B = Bw[:, [10, 19]]
    assert pc.lqr(A, B, np.eye(20)).start == "sign"
    assert pc.lqr(A, B, np.eye(20), method="newton").start == "zero"
    r0 = pc.lqr(A, B, np.eye(20), method="newton")
    assert pc.lqr(A, B, np.eye(20), K0=0.5 * r0.K).start == "K0"
    r = pc.lqr(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)))
    assert r.P.shape == (0, 0) and r.K.shape == (1, 0) and "LQRResult" in repr(r)
    with pytest.raises(pamix.InputError, match="Q: must be positive semidefinite"):
        pc.lqr(-np.eye(2), np.ones((2, 1)), np.diag([1.0, -1.0]))
    with pytest.raises(pamix.InputError, match="max_iter"):
        pc.lqr(A, B, np.eye(20), max_iter=0)
    with pytest.raises(pamix.InputError, match="residual_tol"):
        pc.lqr(A, B, np.eye(20), residual_tol=-1.0)
    with pytest.raises(pamix.ConvergenceError, match="residual_tol"):
        pc.lqr(A, B, np.eye(20), residual_tol=1e-30)


def test_lqr_bad_input() -> None:
    A = -np.eye(3)
    B = np.ones((3, 1))
    with pytest.raises(pamix.InputError, match="R: must be symmetric positive definite"):
        pc.lqr(A, B, np.eye(3), R=np.array([[-1.0]]))
    with pytest.raises(pamix.InputError, match="B: expected shape"):
        pc.lqr(A, np.ones((2, 1)), np.eye(3))
    with pytest.raises(pamix.InputError, match="Q: must be symmetric"):
        pc.lqr(A, B, np.triu(np.ones((3, 3))))
    with pytest.raises(pamix.InputError, match="Q: entry"):
        pc.lqr(A, B, np.full((3, 3), np.nan))


def test_ovc_meets_variance_bounds() -> None:
    f, B = small_frame()
    A, Bs = pc.state_space(f.M, f.D, f.K, B)
    nq = f.n_dofs
    tip_x, tip_y = f.dof_index(3, "x"), f.dof_index(3, "y")
    C = np.zeros((3, 2 * nq))
    C[0, tip_x] = 1.0  # displacement x
    C[1, nq + tip_x] = 1.0  # velocity x
    C[2, tip_y] = 1.0  # displacement y (barely excited: its bound stays inactive)
    X0 = pc.impulse_covariance_input(f.M)
    Xol = pc.covariance(A, X0)
    var_ol = np.einsum("ij,jk,ik->i", C, Xol, C)
    s2 = var_ol * np.array([0.3, 0.5, 10.0])
    res = pc.ovc(A, Bs, C, s2, M=f.M, tol=1e-6)
    assert res.converged
    assert np.all(res.variances <= s2 * (1 + 1e-6))
    assert res.active[0] and not res.active[2]
    assert abs(res.variances[0] / s2[0] - 1) <= 1e-6
    # the controller's covariance is its own closed loop's
    Xc = pc.covariance(A - Bs @ res.K, X0)
    assert _rel(Xc, res.X) <= 1e-9
    assert np.isclose(res.power, np.trace(res.K @ Xc @ res.K.T))
    # less weight → the active bound is violated (the weights are not larger than needed)
    q = res.q * 0.9
    r2 = pc.lqr(A, Bs, C.T @ np.diag(q) @ C)
    X2 = pc.covariance(A - Bs @ r2.K, X0)
    var2 = np.einsum("ij,jk,ik->i", C, X2, C)
    assert np.any(var2[res.active] > s2[res.active])
    assert np.trace(r2.K @ X2 @ r2.K.T) < res.power
    assert "OVCResult" in repr(res)


def test_ovc_bad_input() -> None:
    f, B = small_frame()
    A, Bs = pc.state_space(f.M, f.D, f.K, B)
    C = np.eye(A.shape[0])[:2]
    with pytest.raises(pamix.InputError, match="sigma2: every bound must be > 0"):
        pc.ovc(A, Bs, C, [1.0, 0.0], M=f.M)
    with pytest.raises(pamix.InputError, match="X0: give X0, or M"):
        pc.ovc(A, Bs, C, [1.0, 1.0])
    with pytest.raises(pamix.InputError, match="C: expected shape"):
        pc.ovc(A, Bs, np.eye(3), [1.0, 1.0], M=f.M)
    with pytest.raises(pamix.ConvergenceError, match="ovc: no convergence"):
        pc.ovc(A, Bs, C, [1e-3, 1e-3], M=f.M, max_iter=2)
