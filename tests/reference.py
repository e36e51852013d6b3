"""A plain numpy + scipy + Clarabel implementation of the redesign (oracle and benchmark peer).

This is the paper's method written the obvious way, independently of the Rust core, from
the paper: X by ``scipy.linalg.solve_continuous_lyapunov``, the QP matrices by numpy
GEMMs and Hadamard products (paper Lemma 3, Eqs. 42–43), the feasible subspace by
``numpy.linalg.eigh`` of the constraint Gram matrix EᵀE under the documented units-invariant
rank rule (README "Units": coordinates scaled by √M_ii, time by ω_c, design variables by
1/‖F̃_j‖; eigenvalues ≤ rank_tol count as zero), and the bound-constrained QP on that
subspace by the Clarabel interior-point solver. Tests use it as an oracle; the benchmarks
use it as the peer. It lives with the tests (not in the installed package) and needs the
test extras (scipy, clarabel).

Notation: terms t = 1..n_t, each a vector a_t over the n_q coordinates and a kind
(0 stiffness, 1 damping, 2 mass); design variables g (n_v) move the terms by ``T @ g``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STIFFNESS, DAMPING, MASS = 0, 1, 2


@dataclass
class ReferenceResult:
    """Outcome of :func:`reference_redesign` (all values in the design variables)."""

    g: np.ndarray
    U0: float
    U: float
    Ga: np.ndarray
    null_dim: int
    timings: dict[str, float]


def qp_matrices(
    M: np.ndarray,
    D: np.ndarray,
    K: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    G: np.ndarray,
    terms: np.ndarray,
    kinds: np.ndarray,
    X: np.ndarray,
    R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """P, q, EᵀE over the terms, plus Â = B⁺A and the rows l_t (as the matrix Lr, n_t × 2n_q).

    U(g) = U0 + gᵀ P g + 2 qᵀ g for g over the terms; ‖E g‖² = gᵀ (EᵀE) g.
    """
    Bp = np.linalg.pinv(B)
    Hp = np.linalg.pinv(H)
    Lr = _rows(M, D, K, B, H, G, terms, kinds)
    Ahat = Bp @ terms  # n_u × n_t
    Lam = Lr @ Hp  # n_t × n_z : rows λ_tᵀ = l_tᵀ H⁺
    Z = H @ X @ H.T
    LZ = Lam @ Z
    P = (Ahat.T @ R @ Ahat) * (LZ @ Lam.T)
    q = np.einsum("ij,ij->i", (Ahat.T @ R @ G), LZ)
    BBp = B @ Bp
    Ph = np.eye(H.shape[1]) - Hp @ H
    LPh = Lr @ Ph
    EtE = (terms.T @ terms - terms.T @ BBp @ terms) * (Lr @ Lr.T) + (terms.T @ BBp @ terms) * (
        LPh @ LPh.T
    )
    return P, q, EtE, Ahat, Lam


def reference_redesign(
    M: np.ndarray,
    D: np.ndarray,
    K: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    G: np.ndarray,
    terms: np.ndarray,
    kinds: np.ndarray,
    s: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray | None = None,
    T: np.ndarray | None = None,
    R: np.ndarray | None = None,
    X0: np.ndarray | None = None,
    rank_tol: float = 1e-10,
) -> ReferenceResult:
    """Minimum active power redesign, the numpy/scipy/Clarabel way (see module docstring).

    ``s``, ``lower``, ``upper`` are over the design variables (``T`` maps them to terms;
    identity when None). The feasible subspace is spanned by the eigenvectors of the
    nondimensional, variable-scaled ÊᵀÊ with eigenvalue ≤ ``rank_tol``.
    """
    import time

    import scipy.linalg as sla

    t: dict[str, float] = {}
    t0 = time.perf_counter()
    nq = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-Minv @ K, -Minv @ D]])
    Bs = np.vstack([np.zeros((nq, B.shape[1])), Minv @ B])
    Acl = A + Bs @ G @ H
    if X0 is None:
        W = np.vstack([np.zeros((nq, nq)), Minv])
        X0 = W @ W.T
    R = np.eye(B.shape[1]) if R is None else R
    # solved in the balanced frame x̃ = diag(S ω², S ω) x (README "Units"): for stiff FE
    # models scipy's unbalanced solve loses ~5 digits (cond(Acl) ~ 1e9)
    S0 = np.sqrt(np.diag(M))
    acc0 = np.linalg.solve(M, B @ G @ H - np.hstack([K, D]))
    om0 = np.sqrt(np.linalg.norm(S0[:, None] * acc0[:, :nq] / S0[None, :]) / np.sqrt(nq))
    tx = np.concatenate([S0 * om0 * om0, S0 * om0])
    Xt = sla.solve_continuous_lyapunov(
        tx[:, None] * Acl / tx[None, :], -(tx[:, None] * X0 * tx[None, :])
    )
    X = Xt / (tx[:, None] * tx[None, :])
    X = 0.5 * (X + X.T)
    t["lyapunov"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    P, q, _, _, _ = qp_matrices(M, D, K, B, H, G, terms, kinds, X, R)
    Tm = np.eye(terms.shape[1]) if T is None else np.asarray(T)
    P, q = Tm.T @ P @ Tm, Tm.T @ q
    t["assembly"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # the nondimensional frame: q̃ = S q, t̃ = ω t (README "Units")
    S = np.sqrt(np.diag(M))
    acc = np.linalg.solve(M, B @ G @ H - np.hstack([K, D]))
    w2 = np.linalg.norm(S[:, None] * acc[:, :nq] / S[None, :]) / np.sqrt(nq)
    om = np.sqrt(w2)
    c = np.concatenate([1.0 / (S * om * om), 1.0 / (S * om)])
    at = terms / S[:, None]
    Lt = _rows(M, D, K, B, H, G, terms, kinds) * c[None, :]
    Bt, Ht = B / S[:, None], H * c[None, :]
    BBp = Bt @ np.linalg.pinv(Bt)
    Ph = np.eye(H.shape[1]) - np.linalg.pinv(Ht) @ Ht
    LPh = Lt @ Ph
    EtE = (
        Tm.T
        @ ((at.T @ at - at.T @ BBp @ at) * (Lt @ Lt.T) + (at.T @ BBp @ at) * (LPh @ LPh.T))
        @ Tm
    )
    C = Tm.T @ ((at.T @ at) * (Lt @ Lt.T)) @ Tm
    f = np.sqrt(np.maximum(np.diag(C), 0.0))
    sig = np.where(f > 0, 1.0 / np.where(f > 0, f, 1.0), np.maximum(np.abs(s), 1.0))
    Et = sig[:, None] * EtE * sig[None, :]
    w, V = np.linalg.eigh(0.5 * (Et + Et.T))
    N = sig[:, None] * V[:, w <= rank_tol]
    t["null_space"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    nv = P.shape[0]
    U0 = float(np.trace(R @ G @ H @ X @ H.T @ G.T))
    y = _qp_on_subspace(P, q, U0, N, sig, s, lower, upper)
    g = N @ y if N.shape[1] else np.zeros(nv)
    t["qp"] = time.perf_counter() - t0
    U = U0 + float(g @ P @ g + 2.0 * q @ g)
    # Ga on the terms
    g_terms = g if T is None else T @ g
    F = (terms * g_terms) @ _rows(M, D, K, B, H, G, terms, kinds)
    Ga = G + np.linalg.pinv(B) @ F @ np.linalg.pinv(H)
    return ReferenceResult(g=g, U0=U0, U=U, Ga=Ga, null_dim=N.shape[1], timings=t)


def _qp_on_subspace(
    P: np.ndarray,
    q: np.ndarray,
    U0: float,
    N: np.ndarray,
    sig: np.ndarray,
    s: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray | None,
) -> np.ndarray:
    """min U0 + 2qᵀg + gᵀPg over g = N y with lower ≤ s + g ≤ upper, by Clarabel (returns y)."""
    import clarabel
    import scipy.sparse as sp

    if N.shape[1] == 0:
        return np.zeros(0)
    uref = U0 if U0 > 0 else 1.0
    Pr = N.T @ P @ N / uref
    Pr = 0.5 * (Pr + Pr.T)
    qr = N.T @ q / uref
    # rows of variables the constraint pins (zero rows of the orthonormal basis) drop out
    moves = np.linalg.norm(N / sig[:, None], axis=1) > 1e-10
    fl = np.isfinite(lower) & moves
    rows = [-N[fl] / sig[fl, None]]
    rhs = [(s - lower)[fl] / sig[fl]]
    if upper is not None:
        fu = np.isfinite(upper) & moves
        rows.append(N[fu] / sig[fu, None])
        rhs.append((upper - s)[fu] / sig[fu])
    Acon = np.vstack(rows)
    bcon = np.concatenate(rhs)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-12
    settings.tol_feas = 1e-12
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(np.triu(2.0 * Pr)),
        2.0 * qr,
        sp.csc_matrix(Acon),
        bcon,
        [clarabel.NonnegativeConeT(Acon.shape[0])],
        settings,
    )
    sol = solver.solve()
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise RuntimeError(f"reference: Clarabel did not solve the QP ({status})")
    return np.asarray(sol.x)


@dataclass
class ReferenceControllerResult:
    """Outcome of :func:`reference_redesign_controller` (values in the design variables)."""

    g: np.ndarray
    U0: float
    U: float
    Cc: np.ndarray
    Dc: np.ndarray
    null_dim: int
    X: np.ndarray


def augmented_loop_matrix(
    M: np.ndarray,
    D: np.ndarray,
    K: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    Ac: np.ndarray,
    Bc: np.ndarray,
    Cc: np.ndarray,
    Dc: np.ndarray,
) -> np.ndarray:
    """The closed loop of M q'' + D q' + K q = B u, u = Cc xc + Dc H x, xc' = Ac xc + Bc H x
    over ξ = (q, q', xc), written out from the equations of motion."""
    nq = M.shape[0]
    nc = Ac.shape[0]
    Minv = np.linalg.inv(M)
    Hq, Hv = H[:, :nq], H[:, nq:]
    top = np.hstack([np.zeros((nq, nq)), np.eye(nq), np.zeros((nq, nc))])
    acc = Minv @ np.hstack([-K + B @ Dc @ Hq, -D + B @ Dc @ Hv, B @ Cc])
    ctrl = np.hstack([Bc @ Hq, Bc @ Hv, Ac])
    return np.vstack([top, acc, ctrl])


def reference_redesign_controller(
    M: np.ndarray,
    D: np.ndarray,
    K: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    controller: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    terms: np.ndarray,
    kinds: np.ndarray,
    s: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray | None = None,
    T: np.ndarray | None = None,
    R: np.ndarray | None = None,
    rank_tol: float = 1e-10,
) -> ReferenceControllerResult:
    """Minimum-power redesign under a dynamic controller, from the closed-loop identity.

    The augmented loop over ξ = (q, q', xc) stays the same when the passive change of the
    structure is produced by new controller outputs: for all ξ,
    ΔM q''(ξ) + ΔD q' + ΔK q = B ΔG H_ξ ξ with H_ξ = blkdiag(H, I) and ΔG = [ΔDc ΔCc], q''(ξ)
    the ideal acceleration. Each term t gives its force map F_t over ξ; the identity
    F_t = B ΔG_t H_ξ is solved by least squares on its Kronecker form
    vec F_t = (H_ξᵀ ⊗ B) vec ΔG_t, in a frame of its own (coordinates by √M_ii, time by the
    loop's frequency, each controller state by its RMS value in the ideal loop), and the
    residuals of the design variables' force maps, scaled to unit force maps, span the
    constraint (eigenvalues of its Gram ≤ ``rank_tol`` are zero). The power is
    trace(R G' Y G'ᵀ) with Y = H_ξ X H_ξᵀ, X the augmented loop's Lyapunov solution with
    X0 = blkdiag([0; M⁻¹][0; M⁻¹]ᵀ, 0), and G' = G_ξ + Σ w_t ΔG_t; the QP by Clarabel.
    """
    import scipy.linalg as sla

    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in controller)
    terms = np.asarray(terms, dtype=float)  # dense columns (a model's TermColumns too)
    nq = M.shape[0]
    nx = 2 * nq
    nc = Ac.shape[0]
    nz = H.shape[0]
    nxi = nx + nc
    nu = B.shape[1]
    R = np.eye(nu) if R is None else R
    A = augmented_loop_matrix(M, D, K, B, H, Ac, Bc, Cc, Dc)
    Minv = np.linalg.inv(M)
    W = np.vstack([np.zeros((nq, nq)), Minv, np.zeros((nc, nq))])
    X0 = W @ W.T
    # scipy's balancing (a diagonal similarity), then its Lyapunov solver
    _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
    Ab = A * (1.0 / sc)[:, None] * sc[None, :]
    Xb = sla.solve_continuous_lyapunov(Ab, -(X0 / sc[:, None] / sc[None, :]))
    X = Xb * sc[:, None] * sc[None, :]
    X = 0.5 * (X + X.T)
    Hxi = np.zeros((nz + nc, nxi))
    Hxi[:nz, :nx] = H
    Hxi[nz:, nx:] = np.eye(nc)
    Gxi = np.hstack([Dc, Cc])
    Y = Hxi @ X @ Hxi.T
    U0 = float(np.trace(R @ Gxi @ Y @ Gxi.T))
    acc = A[nq:nx]  # the ideal q'' over ξ
    nt = terms.shape[1]
    F = np.zeros((nt, nq, nxi))
    for t in range(nt):
        a = terms[:, t]
        if kinds[t] == STIFFNESS:
            F[t, :, :nq] = np.outer(a, a)
        elif kinds[t] == DAMPING:
            F[t, :, nq:nx] = np.outer(a, a)
        else:
            F[t] = np.outer(a, a @ acc)
    # the frame
    S = np.sqrt(np.diag(M))
    om = np.sqrt(np.linalg.norm(S[:, None] * acc[:, :nq] / S[None, :]) / np.sqrt(nq))
    rho = np.sqrt(np.mean(S**2 * np.diag(X)[:nq]))
    xc_rms = np.sqrt(np.maximum(np.diag(X)[nx:], 0.0))
    tau = np.where(xc_rms > 0, rho / np.where(xc_rms > 0, xc_rms, 1.0), 1.0)
    c = np.concatenate([1.0 / (S * om * om), 1.0 / (S * om), 1.0 / (tau * om * om)])
    Ft = F / S[None, :, None] * c[None, None, :]
    Bt = B / S[:, None]
    Ht = Hxi * c[None, :]
    # vec in column-major order: vec(B X H) = (Hᵀ ⊗ B) vec X
    Kr = np.kron(Ht.T, Bt)
    vecF = Ft.transpose(0, 2, 1).reshape(nt, -1).T  # (nq·nxi) × nt
    sol, *_ = np.linalg.lstsq(Kr, vecF, rcond=None)
    resid = vecF - Kr @ sol
    dG = sol.T.reshape(nt, nz + nc, nu).transpose(0, 2, 1)  # ΔG_t (nu × (nz + nc))
    Tm = np.eye(nt) if T is None else np.asarray(T)
    Fv = vecF @ Tm
    f = np.linalg.norm(Fv, axis=0)
    sig = np.where(f > 0, 1.0 / np.where(f > 0, f, 1.0), np.maximum(np.abs(s), 1.0))
    Ev = (resid @ Tm) * sig[None, :]
    w, V = np.linalg.eigh(Ev.T @ Ev)
    N = sig[:, None] * V[:, w <= rank_tol]
    # the power over the terms
    RdG = np.einsum("ij,tjk->tik", R, dG)
    P = np.einsum("tik,kl,sil->ts", RdG, Y, dG)
    P = 0.5 * (P + P.T)
    q = np.einsum("ik,kl,til->t", R @ Gxi, Y, dG)
    Pv, qv = Tm.T @ P @ Tm, Tm.T @ q
    y = _qp_on_subspace(Pv, qv, U0, N, sig, s, lower, upper)
    g = N @ y if N.shape[1] else np.zeros(Tm.shape[1])
    wt = Tm @ g
    Gn = Gxi + np.einsum("t,tij->ij", wt, dG)
    U = float(np.trace(R @ Gn @ Y @ Gn.T))
    return ReferenceControllerResult(
        g=g, U0=U0, U=U, Cc=Gn[:, nz:], Dc=Gn[:, :nz], null_dim=N.shape[1], X=X
    )


def _rows(M, D, K, B, H, G, terms, kinds) -> np.ndarray:  # noqa: ANN001
    """Rows l_tᵀ of Bpᵀ L (n_t × 2n_q): (a_t, 0), (0, a_t) or a_tᵀ M⁻¹(BGH − [K D])."""
    acc = np.linalg.solve(M, B @ G @ H - np.hstack([K, D]))  # q'' = acc @ x
    Lr = np.empty((terms.shape[1], 2 * M.shape[0]))
    for kind in (STIFFNESS, DAMPING, MASS):
        sel = kinds == kind
        a = terms[:, sel]
        if kind == STIFFNESS:
            Lr[sel] = np.hstack([a.T, np.zeros_like(a.T)])
        elif kind == DAMPING:
            Lr[sel] = np.hstack([np.zeros_like(a.T), a.T])
        else:
            Lr[sel] = a.T @ acc
    return Lr


def lumped_terms(Bk: np.ndarray, Bd: np.ndarray, Bm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Terms and kinds of a lumped structure, ordered (k, d, m) as the columns of Bk, Bd, Bm."""
    terms = np.hstack([Bk, Bd, Bm])
    kinds = np.concatenate(
        [
            np.full(Bk.shape[1], STIFFNESS),
            np.full(Bd.shape[1], DAMPING),
            np.full(Bm.shape[1], MASS),
        ]
    )
    return terms, kinds
