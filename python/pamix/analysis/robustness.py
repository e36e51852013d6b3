r"""Robustness of the loop before and after redesign, measured.

The paper conjectures (Introduction, Conclusions) that a loop that needs less active power
is more robust. :func:`robustness` measures three things for the *original* structure with
its ideal gain :math:`G` ("before") and the *redesigned* structure with :math:`G_a`
("after"); both have the same nominal closed loop :math:`A_{cl}`.

Gain margin
    The active gain is scaled by a real factor :math:`\kappa \ge 0`:
    :math:`A(\kappa) = A_{open} + \kappa\, B_s G H` (before) or
    :math:`A'_{open} + \kappa\, B'_s G_a H` (after), so :math:`\kappa = 1` is the nominal
    loop and :math:`\kappa = 0` the structure alone. The *stability interval*
    :math:`(\kappa_{lo}, \kappa_{hi})` is the largest interval containing 1 on which
    :math:`A(\kappa)` is asymptotically stable (:math:`\kappa_{lo} = 0`: stable down to the
    open loop — precisely: for every κ in [1/K, 1] with K = :data:`KAPPA_MAX`; the open
    loop itself may be only marginally stable, e.g. a rigid-body mode; :math:`\kappa_{hi} =
    \infty`: stable for every κ in [1, K]). The *gain margin* is
    :math:`\min(\kappa_{hi}, 1/\kappa_{lo})` — the smallest factor, up or down, that
    destabilises the loop (``inf`` when none does); in dB :math:`20\log_{10}` of it.
    Method: for at most :data:`EXACT_MAX_STATES` states, exactly — every :math:`\kappa` at
    which an eigenvalue can cross the imaginary axis is a real eigenvalue of the pencil
    :math:`(-A_{open}, W)` (crossing at 0) or of :math:`(-(A_{open}\oplus A_{open}),
    W \oplus W)` (a pair :math:`\pm j\omega`; :math:`\oplus` the Kronecker sum,
    :math:`W = B_sGH`), and stability is checked between consecutive candidates; above
    that size, by the loop transfer :math:`L(j\omega) = GH(j\omega I - A_{open})^{-1}B_s`
    (m × m, m actuators): κ is on the stability boundary iff 1/κ is a real eigenvalue of
    :math:`L(j\omega)` (or of L(0)). One real Schur form of :math:`A_{open}`, then
    O(n²m) per frequency on a grid that resolves every open-loop pole; each sign change of
    the imaginary part of an eigenvalue curve is refined to rounding level and stability is
    checked between consecutive candidates, in the core (``rust/src/analysis/gain.rs``; an
    instability window narrower than the grid's resolution of a curve can be missed).
    ``method="scan"`` keeps the former geometric scan (ratio :data:`SCAN_RATIO`, bisection
    to :math:`10^{-10}` relative) as an independent check.

Unstable fraction under element errors (Monte-Carlo)
    Every element value :math:`v_e` (lumped: each spring k, damper d, mass m; FE: each
    elementary term weight :math:`w_t` of the model, or one factor per member and kind with
    ``group="member"``) is multiplied by :math:`1 + \epsilon\,\xi_e` with :math:`\xi_e`
    independent, uniform on [−1, 1] (``distribution="uniform"``, default: the relative error
    is at most :math:`\epsilon`) or standard normal (``"normal"``: :math:`\epsilon` is the
    standard deviation; factors are clipped at 0). The controller (G or Ga) is kept, the
    perturbed closed loop's eigenvalues computed (in the core, without eigenvectors, the
    samples in parallel; the flags do not depend on the number of threads), and a sample
    counts as unstable when its
    spectral abscissa is :math:`\ge -10^{-12}\rho` (ρ its spectral radius). The same
    :math:`\xi` (one draw of ``samples`` × elements from ``numpy.random.default_rng(seed)``)
    is used for every error level and for both loops (common random numbers): the
    comparison before/after is paired, and :attr:`RobustnessReport.discordant` counts
    the samples that only one of the two loops survives. Fixed parts that have no element
    description are not perturbed: for FE models the damping matrix D (the paper's
    design-independent damping) and any part of M, K not covered by the terms.

Unstable fraction under gain errors ("misdirected control")
    The paper's argument for its conjecture: "a large amount of control power, even slightly
    misdirected (due to modeling errors in the control design), can more easily destabilize
    the closed-loop system". Every entry of the gain (G before, Ga after) is multiplied by
    :math:`1 + \epsilon\,\xi_{ij}` (same distribution, a second independent draw, the same
    :math:`\xi` for both loops), the structure kept nominal:
    ``gain_unstable_fraction``, ``gain_discordant``.

:math:`H_2` and :math:`H_\infty` norms
    From disturbance forces to the states :math:`x = (q, \dot q)` (C = I). ``h2``/``hinf``
    use the ideal loop's disturbance channel :math:`B_w = [0; M^{-1}]` of the *original*
    mass matrix — the paper's :math:`X_0 = B_wB_w^T` (a unit impulse at each coordinate), which the redesign keeps
    with the closed loop — so they are equal before and after (a consistency check of the
    redesign: :math:`H_2^2 = \operatorname{trace} X`). ``h2_own_mass``/``hinf_own_mass``
    apply a unit force to each structure's *own* masses, :math:`B_w = [0; M'^{-1}]`: these
    differ when the redesign changes the masses (a lighter structure is pushed around more
    by the same force).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..errors import InputError
from ..models.base import first_order
from ..models.lumped import LumpedStructure

__all__ = [
    "robustness",
    "RobustnessReport",
    "LoopRobustness",
    "stability_interval",
    "h2_norm",
    "hinf_norm",
    "robustness_cli_report",
    "KAPPA_MAX",
    "EXACT_MAX_STATES",
    "SCAN_RATIO",
]

#: The gain factor scan stops here (and at 1/KAPPA_MAX below 1); beyond it κ_hi = inf.
KAPPA_MAX: float = 1e4
#: Up to this many states the stability interval is computed exactly (Kronecker pencils).
EXACT_MAX_STATES: int = 20
#: Geometric step of the gain scan above EXACT_MAX_STATES (then bisection).
SCAN_RATIO: float = 1.01
#: A matrix is stable iff its spectral abscissa < −STAB_TOL · spectral radius.
STAB_TOL: float = 1e-12
#: Poles whose frequencies start the H∞ iteration (this many least damped, this many slowest).
_HINF_START: int = 8


@contextlib.contextmanager
def _one_blas_thread() -> Iterator[None]:
    """Small dense eigenproblems are faster on one BLAS thread (and do not fight other
    processes for the cores); uses threadpoolctl when it is installed."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


# --------------------------------------------------------------------------------------
# Linear-algebra building blocks
# --------------------------------------------------------------------------------------


def _state_matrices(
    M: np.ndarray, D: np.ndarray, K: np.ndarray, B: np.ndarray, G: np.ndarray, H: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(A_open, W = B_s G H) of M q'' + D q' + K q = B G H x."""
    return first_order(M, D, K, B @ G @ H)


def _abscissa(A: np.ndarray) -> np.ndarray:
    """Spectral abscissa of one matrix or of a stack, relative-tolerance aware: returns
    max Re λ + STAB_TOL·ρ (so that ``< 0`` means stable). One matrix: the core's
    eigenvalues; a stack: numpy's."""
    A = np.asarray(A, dtype=float)
    lam = _core.eigenvalues(A) if A.ndim == 2 else np.linalg.eigvals(A)
    if lam.shape[-1] == 0:
        return np.full(A.shape[:-2], -np.inf)
    return lam.real.max(axis=-1) + STAB_TOL * np.abs(lam).max(axis=-1)


def _is_stable(A: np.ndarray) -> bool:
    return bool(_abscissa(A) < 0)


def stability_interval(
    A_open: np.ndarray,
    W: np.ndarray,
    method: str = "auto",
    *,
    B: np.ndarray | None = None,
    C: np.ndarray | None = None,
) -> tuple[float, float]:
    r"""The largest interval :math:`(\kappa_{lo}, \kappa_{hi}) \ni 1` of factors
    :math:`\kappa \ge 0` on which :math:`A_{open} + \kappa W` is asymptotically stable.

    ``method``: "exact" (Kronecker pencils, see the module docstring), "transfer" (the
    loop transfer L(jω), in the core), "scan" (geometric scan + bisection) or "auto" (exact
    up to :data:`EXACT_MAX_STATES` states, else transfer). All search :math:`[1/K, K]`,
    K = :data:`KAPPA_MAX`: κ_lo = 0 when every κ in [1/K, 1] is stable, κ_hi = inf when
    every κ in [1, K] is. ``B`` and ``C`` (optional): factors W = B C (B_s and G H); without
    them the transfer method factors W by its singular value decomposition.

    Raises
    ------
    InputError
        The nominal matrix (κ = 1) is not stable.
    """
    A_open = np.asarray(A_open, dtype=float)
    W = np.asarray(W, dtype=float)
    n = A_open.shape[0]
    if not _is_stable(A_open + W):
        raise InputError("W: the nominal loop A_open + W is not asymptotically stable")
    if method == "auto":
        method = "exact" if n <= EXACT_MAX_STATES else "transfer"
    if method == "exact":
        return _interval_exact(A_open, W)
    if method == "transfer":
        if B is not None and C is not None:
            lo, hi, _, _ = _core.stability_interval(
                A_open, np.asarray(B, dtype=float), np.asarray(C, dtype=float), KAPPA_MAX
            )
        else:
            lo, hi, _, _ = _core.stability_interval_w(A_open, W, KAPPA_MAX)
        return float(lo), float(hi)
    if method == "scan":
        return _interval_scan(A_open, W)
    raise InputError(f"method: expected 'auto', 'exact', 'transfer' or 'scan', got {method!r}")


def _real_pencil_eigs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Finite real κ with det(a − κ b) = 0 (κ = α/β of the QZ pairs)."""
    import scipy.linalg as sl

    alpha, beta = sl.eigvals(a, b, homogeneous_eigvals=True)
    ok = np.abs(beta) > 1e-13 * np.maximum(np.abs(alpha), 1e-300)
    kap = alpha[ok] / beta[ok]
    real = np.abs(kap.imag) <= 1e-5 * np.maximum(np.abs(kap), 1.0)
    return kap[real].real


def _interval_exact(A: np.ndarray, W: np.ndarray) -> tuple[float, float]:
    n = A.shape[0]
    eye = np.eye(n)
    cands = [_real_pencil_eigs(-A, W)]
    ks_a = np.kron(A, eye) + np.kron(eye, A)
    ks_w = np.kron(W, eye) + np.kron(eye, W)
    cands.append(_real_pencil_eigs(-ks_a, ks_w))
    c = np.concatenate(cands)
    # the same search range as the scan: [1/KAPPA_MAX, KAPPA_MAX]
    c = np.unique(c[(c >= 1.0 / KAPPA_MAX) & (c <= KAPPA_MAX)])

    # Stability is constant between consecutive candidates (an eigenvalue on the imaginary
    # axis needs a candidate); the interval around 1 is stable. Spurious candidates (a
    # touch without crossing, rounding) only split an interval and do no harm.
    def stable(k: float) -> bool:
        return _is_stable(A + k * W)

    up = c[c > 1.0]
    k_hi = math.inf
    for j, cj in enumerate(up):
        probe = 0.5 * (cj + up[j + 1]) if j + 1 < up.size else 2.0 * cj
        if not stable(probe):
            k_hi = float(cj)
            break
    down = c[c < 1.0][::-1]
    k_lo = 0.0
    for j, cj in enumerate(down):
        probe = 0.5 * (cj + down[j + 1]) if j + 1 < down.size else 0.5 * cj
        if not stable(probe):
            k_lo = float(cj)
            break
    return k_lo, k_hi


def _bisect(A: np.ndarray, W: np.ndarray, good: float, bad: float) -> float:
    """Boundary between a stable ``good`` and an unstable ``bad`` factor."""
    for _ in range(200):
        if abs(bad - good) <= 1e-10 * max(abs(good), abs(bad)):
            break
        mid = 0.5 * (good + bad) if min(good, bad) <= 0 else math.sqrt(good * bad)
        if _is_stable(A + mid * W):
            good = mid
        else:
            bad = mid
    return bad


def _interval_scan(A: np.ndarray, W: np.ndarray) -> tuple[float, float]:
    k = 1.0
    k_hi = math.inf
    while k < KAPPA_MAX:
        nk = min(k * SCAN_RATIO, KAPPA_MAX)
        if not _is_stable(A + nk * W):
            k_hi = _bisect(A, W, k, nk)
            break
        k = nk
    k = 1.0
    k_lo = 0.0
    while k > 1.0 / KAPPA_MAX:
        nk = max(k / SCAN_RATIO, 1.0 / KAPPA_MAX)
        if not _is_stable(A + nk * W):
            k_lo = _bisect(A, W, k, nk)
            break
        k = nk
    return k_lo, k_hi


def h2_norm(A: np.ndarray, Bw: np.ndarray) -> float:
    r""":math:`H_2` norm of :math:`(sI - A)^{-1} B_w` (C = I): :math:`\sqrt{\operatorname{trace} X}`,
    :math:`AX + XA^T + B_wB_w^T = 0` (solved by :func:`pamix.control.covariance`)."""
    from .control import covariance

    X = covariance(A, Bw @ Bw.T)
    return float(math.sqrt(max(float(np.trace(X)), 0.0)))


def _second_order(
    A: np.ndarray, Bw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(A₂₁, A₂₂, B₂) when A = [0, I; A₂₁, A₂₂] and B_w = [0; B₂] exactly (a structure's
    first-order form, :func:`pamix.models.first_order`), else None."""
    n = A.shape[0]
    if n % 2 or n == 0:
        return None
    q = n // 2
    if (
        np.any(A[:q, :q])
        or not np.array_equal(A[:q, q:], np.eye(q))
        or np.any(Bw[:q])
        or Bw.shape[1] > q
    ):
        return None
    return A[q:, :q], A[q:, q:], Bw[q:]


def _sigma_max(
    A: np.ndarray,
    Bw: np.ndarray,
    w: float,
    blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> float:
    """Largest singular value of (jωI − A)⁻¹ B_w. With the second-order ``blocks`` of
    :func:`_second_order`, the half-size form √(1 + ω²) σ_max((−ω²I − jωA₂₂ − A₂₁)⁻¹ B₂)
    (the state is (q, jω q): [I; jωI] has orthogonal columns of norm √(1 + ω²))."""
    if blocks is not None:
        A21, A22, B2 = blocks
        P = -1j * w * A22 - A21
        P[np.diag_indices_from(P)] -= w * w
        Y = np.linalg.solve(P, B2)
        return float(math.sqrt(1.0 + w * w) * np.linalg.svd(Y, compute_uv=False)[0])
    n = A.shape[0]
    Gm = np.linalg.solve(1j * w * np.eye(n) - A, Bw)
    return float(np.linalg.svd(Gm, compute_uv=False)[0])


def _peak_near(
    f: Callable[[float], float], w0: float, width: float, rtol: float
) -> tuple[float, float]:
    """(ω, f(ω)) at the local maximum of ``f`` next to ``w0`` (a resonance of half-width
    ``width``), by bounded Brent steps on [w0 − 4·width, w0 + 4·width] ∩ [0, ∞); ``w0``
    itself when that is not better."""
    from scipy.optimize import minimize_scalar

    lo, hi = max(0.0, w0 - 4.0 * width), w0 + 4.0 * width
    best = minimize_scalar(
        lambda x: -f(x),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": max(1e-3 * rtol * width, 4 * np.finfo(float).eps * hi)},
    )
    return float(best.x), float(-best.fun)


def hinf_norm(
    A: np.ndarray, Bw: np.ndarray, rtol: float = 1e-9, poles: np.ndarray | None = None
) -> tuple[float, float]:
    r""":math:`H_\infty` norm of :math:`(sI - A)^{-1} B_w` (C = I, A stable) and the peak
    frequency (rad/s), by the Hamiltonian iteration of Bruinsma & Steinbuch (1990): γ is a
    singular value at frequency ω iff :math:`[A, B_wB_w^T/\gamma^2; -I, -A^T]` has the
    eigenvalue jω. Relative accuracy ``rtol`` (in γ).

    The first lower bound is the largest gain at ω = 0 and at the frequencies of the
    :data:`_HINF_START` least damped and the :data:`_HINF_START` slowest poles, refined to the
    local peak next to the best of them (bounded Brent steps), so that the first Hamiltonian
    eigenvalue computation usually certifies it (the iteration converges from any lower
    bound). ``poles``: the eigenvalues of A when the caller has them. A structure's
    first-order form (A = [0, I; A₂₁, A₂₂], B_w = [0; B₂]) evaluates the gains on the
    half-size dynamic matrix (:func:`_sigma_max`)."""
    n = A.shape[0]
    lam = _core.eigenvalues(A) if poles is None else np.asarray(poles)
    blocks = _second_order(A, Bw)

    def sig(w: float) -> float:
        return _sigma_max(A, Bw, w, blocks)

    mag = np.abs(lam)
    zeta = -lam.real / np.maximum(mag, 1e-300)
    pick = np.concatenate([np.argsort(zeta)[:_HINF_START], np.argsort(mag)[:_HINF_START]])
    cand = np.unique(np.concatenate([[0.0], np.abs(lam.imag[pick]), mag[pick]]))
    vals = [sig(w) for w in cand]
    j = int(np.argmax(vals))
    lb, wpk = vals[j], float(cand[j])
    if wpk > 0.0 and lam.size:
        # the pole nearest the best frequency gives the width of its resonance
        k = int(np.argmin(np.abs(np.abs(lam.imag) - wpk)))
        width = max(abs(float(lam.real[k])), 1e-9 * wpk)
        w1, v1 = _peak_near(sig, wpk, width, rtol)
        if v1 > lb:
            lb, wpk = v1, w1
    BB = Bw @ Bw.T
    for _ in range(100):
        g = (1.0 + 2.0 * rtol) * lb
        Hm = np.block([[A, BB / g**2], [-np.eye(n), -A.T]])
        ev = _core.eigenvalues(Hm)
        scale = max(1.0, float(np.abs(ev).max()))
        im = np.sort(ev.imag[(np.abs(ev.real) <= 1e-8 * scale) & (ev.imag >= 0)])
        if im.size < 2:
            return g, wpk
        mids = 0.5 * (im[:-1] + im[1:])
        vals = [sig(w) for w in mids]
        j = int(np.argmax(vals))
        if vals[j] < g:
            # no gain reaches g between the axis eigenvalues: they are the rounding of a
            # tangency at the peak, not crossings (a crossing pair brackets gains above g)
            if vals[j] > lb:
                lb, wpk = vals[j], float(mids[j])
            return (1.0 + 2.0 * rtol) * lb, wpk
        lb, wpk = vals[j], float(mids[j])
    return (1.0 + 2.0 * rtol) * lb, wpk


# --------------------------------------------------------------------------------------
# Element descriptions
# --------------------------------------------------------------------------------------


@dataclass
class _Elements:
    """M = M_fix + Σ_{mass t} w_t a_t a_tᵀ, likewise D, K; factors act on ``w`` per group."""

    vectors: np.ndarray  # (n_q, n_t)
    kinds: np.ndarray  # (n_t,) 0 stiffness, 1 damping, 2 mass
    groups: np.ndarray  # (n_t,) group index (one random factor per group)
    n_groups: int
    fixed: tuple[np.ndarray, np.ndarray, np.ndarray]  # (M_fix, D_fix, K_fix)
    description: str

    def matrices(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batched (S, n, n) M, D, K for weights ``w`` of shape (S, n_t)."""
        out = []
        for kind, base in zip((2, 1, 0), self.fixed):
            sel = self.kinds == kind
            a = self.vectors[:, sel]
            out.append(base + np.matmul(a * w[:, None, sel], a.T))
        return out[0], out[1], out[2]


def _describe(res: Any, group: str, model: Any = None) -> tuple[_Elements, np.ndarray, np.ndarray]:
    """The element description of a RedesignResult: (elements, w_before, w_after).

    ``model`` (optional) is the structure that was redesigned, for results that do not keep
    it (``res._original`` is None)."""
    orig = getattr(res, "_original", None) if model is None else model
    inp = res._in
    if group not in ("term", "member"):
        raise InputError(f"group: expected 'term' or 'member', got {group!r}")
    if isinstance(orig, LumpedStructure):
        after = res.structure.values if res.structure is not None else res.s + res.delta
        nt = orig.values.shape[0]
        z = np.zeros((orig.n_q, orig.n_q))
        el = _Elements(
            orig.terms,
            orig.kinds,
            np.arange(nt),
            nt,
            (z, z, z),
            "lumped: every spring k, damper d and mass m",
        )
        return el, orig.values.astype(float), np.asarray(after, dtype=float)
    if orig is not None and hasattr(orig, "terms") and callable(orig.terms):
        tr = orig.terms()
        vec = np.asarray(tr.vectors, dtype=float)
        if vec.shape != inp.terms.shape or not np.array_equal(vec, inp.terms):
            raise InputError("model: its terms differ from the terms of the redesign")
        kinds = np.asarray(inp.kinds, dtype=np.int64)
        w0 = np.asarray(tr.weights, dtype=float)
        Mf = inp.M - _sum_terms(vec, w0, kinds == 2)
        Kf = inp.K - _sum_terms(vec, w0, kinds == 0)
        Df = inp.D - _sum_terms(vec, w0, kinds == 1)
        if group == "member":
            key = np.asarray(tr.member, dtype=np.int64) * 3 + kinds
            _, groups = np.unique(key, return_inverse=True)
            what = "FE: one factor per member and kind (stiffness, mass)"
        else:
            groups = np.arange(w0.shape[0])
            what = "FE: every elementary term weight (member stiffness and mass terms)"
        el = _Elements(vec, kinds, groups, int(groups.max()) + 1, (Mf, Df, Kf), what)
        return el, w0, w0 + np.asarray(res.w, dtype=float)
    raise InputError(
        "res: robustness needs the element description — a redesign of a "
        "pamix.LumpedStructure or of a pamix.fem model (its terms); for a result that does "
        "not keep its model pass it: res.robustness(model=truss)"
    )


def _sum_terms(a: np.ndarray, w: np.ndarray, sel: np.ndarray) -> np.ndarray:
    return (a[:, sel] * w[sel]) @ a[:, sel].T


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - h), min(1.0, c + h))


@dataclass
class LoopRobustness:
    """Robustness figures of one loop ("before": original structure with G, "after":
    redesigned structure with Ga). See the module docstring for the definitions."""

    label: str
    power: float
    gain_interval: tuple[float, float]
    unstable_count: dict[float, int]
    samples: int
    h2: float
    hinf: float
    hinf_frequency: float
    h2_own_mass: float
    hinf_own_mass: float
    abscissa: float
    open_loop_abscissa: float
    gain_unstable_count: dict[float, int] = field(default_factory=dict)

    @property
    def gain_unstable_fraction(self) -> dict[float, float]:
        """Fraction of samples unstable when every entry of the gain (G, resp. Ga) is off by
        the relative error level ("misdirected control", the paper's argument)."""
        return {e: c / self.samples for e, c in self.gain_unstable_count.items()}

    @property
    def gain_margin(self) -> float:
        """min(κ_hi, 1/κ_lo): the smallest destabilising factor up or down (inf if none)."""
        lo, hi = self.gain_interval
        return min(hi, math.inf if lo == 0 else 1.0 / lo)

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin) if math.isfinite(self.gain_margin) else math.inf

    @property
    def unstable_fraction(self) -> dict[float, float]:
        """Fraction of Monte-Carlo samples that are unstable, per relative error level."""
        return {e: c / self.samples for e, c in self.unstable_count.items()}

    def unstable_interval(self, error: float) -> tuple[float, float]:
        """95 % Wilson interval of the unstable fraction at ``error``."""
        return _wilson(self.unstable_count[error], self.samples)


@dataclass
class RobustnessReport:
    """Outcome of :func:`robustness`: ``before`` and ``after`` (:class:`LoopRobustness`)."""

    before: LoopRobustness
    after: LoopRobustness
    errors: tuple[float, ...]
    samples: int
    seed: int
    distribution: str
    elements: str
    discordant: dict[float, tuple[int, int]] = field(default_factory=dict)
    gain_discordant: dict[float, tuple[int, int]] = field(default_factory=dict)
    gain_method: str = "auto"
    seconds: float = 0.0

    def paired_p_value(self, error: float, kind: str = "elements") -> float:
        """Exact two-sided McNemar test on the paired samples at ``error``: the probability,
        if both loops were equally robust, of a split of the discordant samples (only one
        loop unstable) at least this uneven. 1.0 when no sample is discordant.
        ``kind``: "elements" (structure errors) or "gain" (gain-entry errors)."""
        b, a = (self.discordant if kind == "elements" else self.gain_discordant)[error]
        n = a + b
        if n == 0:
            return 1.0
        k = min(a, b)
        tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
        return min(1.0, 2.0 * tail)

    def _repr_html_(self) -> str:
        """What a notebook shows (:mod:`pamix.html`)."""
        from ..html import robustness_html

        return robustness_html(self)

    def table(self) -> str:
        """A plain-text table of before vs after."""
        b, a = self.before, self.after

        def iv(t: tuple[float, float]) -> str:
            return f"({t[0]:.4g}, {t[1]:.4g})"

        def gm(x: LoopRobustness) -> str:
            g = x.gain_margin
            return "inf" if not math.isfinite(g) else f"{g:.4g} ({x.gain_margin_db:.1f} dB)"

        rows: list[tuple[str, str, str]] = [
            ("active power U", f"{b.power:.4g}", f"{a.power:.4g}"),
            ("gain interval (κ_lo, κ_hi)", iv(b.gain_interval), iv(a.gain_interval)),
            ("gain margin min(κ_hi, 1/κ_lo)", gm(b), gm(a)),
            (
                "open-loop abscissa max Re λ",
                f"{b.open_loop_abscissa:.3g}",
                f"{a.open_loop_abscissa:.3g}",
            ),
        ]
        for e in self.errors:
            cells = []
            for x in (b, a):
                lo, hi = x.unstable_interval(e)
                cells.append(
                    f"{100 * x.unstable_fraction[e]:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
                )
            rows.append((f"unstable, ±{100 * e:g}% errors", cells[0], cells[1]))
        for e in self.errors:
            only_b, only_a = self.discordant[e]
            rows.append(
                (
                    f"  only this loop unstable, {100 * e:g}% (McNemar p)",
                    f"{only_b}",
                    f"{only_a} (p = {self.paired_p_value(e):.2g})",
                )
            )
        for e in self.errors if self.gain_discordant else ():
            cells = []
            for x in (b, a):
                k = x.gain_unstable_count[e]
                lo, hi = _wilson(k, x.samples)
                cells.append(f"{100 * k / x.samples:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]")
            rows.append((f"unstable, ±{100 * e:g}% gain-entry errors", cells[0], cells[1]))
        for e in self.errors if self.gain_discordant else ():
            only_b, only_a = self.gain_discordant[e]
            rows.append(
                (
                    f"  only this loop unstable, {100 * e:g}% (McNemar p)",
                    f"{only_b}",
                    f"{only_a} (p = {self.paired_p_value(e, 'gain'):.2g})",
                )
            )
        rows += [
            ("H2, ideal disturbance [0; M⁻¹]", f"{b.h2:.6g}", f"{a.h2:.6g}"),
            ("H∞, ideal disturbance", f"{b.hinf:.6g}", f"{a.hinf:.6g}"),
            ("H2, force on own masses", f"{b.h2_own_mass:.6g}", f"{a.h2_own_mass:.6g}"),
            ("H∞, force on own masses", f"{b.hinf_own_mass:.6g}", f"{a.hinf_own_mass:.6g}"),
        ]
        w0 = max(len(r[0]) for r in rows)
        w1 = max(max(len(r[1]) for r in rows), len("before (G)"))
        w2 = max(max(len(r[2]) for r in rows), len("after (Ga)"))
        head = (
            f"robustness: {self.samples} samples per level, {self.distribution} relative "
            f"errors, seed {self.seed}; elements: {self.elements}"
        )
        lines = [head, f"{'':{w0}}  {'before (G)':>{w1}}  {'after (Ga)':>{w2}}"]
        lines += [f"{r[0]:{w0}}  {r[1]:>{w1}}  {r[2]:>{w2}}" for r in rows]
        lines.append("(unstable: fraction of samples, [95 % Wilson interval])")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def plot(self, path: str | None = None, kappa: Sequence[float] | None = None) -> Any:
        """Two panels: unstable fraction vs error for element and gain-entry errors (95 %
        intervals), and the least damping
        ratio min(−Re λ/|λ|) of the loop vs the gain factor κ (negative: unstable). Saves to ``path`` when given; returns the figure.
        Needs matplotlib."""
        import matplotlib

        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        e = np.array(self.errors) * 100
        for x, c in ((self.before, "C0"), (self.after, "C1")):
            for counts, ls, what in (
                (x.unstable_count, "-", "elements"),
                (x.gain_unstable_count, "--", "gain entries"),
            ):
                if not counts:
                    continue
                k = np.array([counts[e] for e in self.errors])
                f = 100 * k / x.samples
                ci = 100 * np.array([_wilson(int(v), x.samples) for v in k])
                ax1.errorbar(
                    e,
                    f,
                    yerr=[f - ci[:, 0], ci[:, 1] - f],
                    marker="o",
                    ls=ls,
                    capsize=3,
                    color=c,
                    label=f"{x.label} (U = {x.power:.3g}), {what}",
                )
        ax1.set_xlabel("relative error level ε (%)")
        ax1.set_ylabel("unstable samples (%)")
        ax1.set_title("Monte-Carlo errors (solid: elements, dashed: gains)")
        ax1.legend(fontsize=7)
        ks = np.logspace(-2, 2, 161) if kappa is None else np.asarray(kappa, dtype=float)
        for x, c, loop in ((self.before, "C0", self._loops[0]), (self.after, "C1", self._loops[1])):
            A, W = loop
            with _one_blas_thread():
                lam = np.linalg.eigvals(A[None] + ks[:, None, None] * W[None])
            zeta = np.min(-lam.real / np.maximum(np.abs(lam), 1e-300), axis=-1)
            ax2.semilogx(ks, 100 * zeta, color=c, label=f"{x.label}: margin {x.gain_margin:.3g}")
        ax2.axhline(0.0, color="k", lw=0.8)
        ax2.axvline(1.0, color="0.6", lw=0.8, ls="--")
        ax2.set_xlabel("gain factor κ")
        ax2.set_yscale("symlog", linthresh=0.1)
        ax2.set_ylabel("least damping ratio of A_open + κ B_s G H (%)")
        ax2.set_title("gain scaling (unstable below 0)")
        ax2.legend()
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig

    _loops: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] = field(
        default=None,  # type: ignore[assignment]
        repr=False,
    )


def _unstable_counts(
    el: _Elements,
    w: np.ndarray,
    xi: np.ndarray,
    errors: Sequence[float],
    B: np.ndarray,
    GH: np.ndarray,
    distribution: str,
) -> dict[float, np.ndarray]:
    """Per error level, the boolean vector of unstable samples (in the core, in parallel)."""
    flags = _core.element_flags(
        np.ascontiguousarray(el.vectors, dtype=float),
        np.ascontiguousarray(el.kinds, dtype=np.int64),
        np.ascontiguousarray(el.groups, dtype=np.int64),
        *(np.asarray(f, dtype=float) for f in el.fixed),
        np.asarray(w, dtype=float),
        np.asarray(xi, dtype=float),
        np.asarray(errors, dtype=float),
        np.asarray(B @ GH, dtype=float),
        distribution == "normal",
    )
    return {float(e): flags[k] for k, e in enumerate(errors)}


def _gain_unstable(
    A: np.ndarray,
    MB: np.ndarray,
    G: np.ndarray,
    H: np.ndarray,
    xg: np.ndarray,
    errors: Sequence[float],
) -> dict[float, np.ndarray]:
    """Per error level, which samples of A + [0; M⁻¹B] (G ∘ (1 + ε Ξ)) H are unstable (in
    the core, in parallel)."""
    S = xg.shape[0]
    flags = _core.gain_flags(
        A,
        np.asarray(MB, dtype=float),
        np.asarray(G, dtype=float),
        np.asarray(H, dtype=float),
        np.ascontiguousarray(xg, dtype=float).reshape(S, -1),
        np.asarray(errors, dtype=float),
    )
    return {float(e): flags[k] for k, e in enumerate(errors)}


def robustness(
    res: Any,
    seed: int = 0,
    samples: int = 1000,
    errors: Sequence[float] = (0.01, 0.05, 0.10),
    *,
    distribution: str = "uniform",
    group: str = "term",
    gain_method: str = "auto",
    model: Any = None,
) -> RobustnessReport:
    """Robustness before (original structure, G) and after (redesigned structure, Ga).

    Parameters
    ----------
    res : RedesignResult
        A redesign of a :class:`pamix.LumpedStructure` or of a :mod:`pamix.fem` model.
    seed : int
        Seed of ``numpy.random.default_rng`` for the Monte-Carlo draws.
    samples : int
        Monte-Carlo samples per error level (the same draws for every level and loop).
    errors : sequence of float
        Relative error levels ε (e.g. 0.05 = ±5 %), each in (0, 1).
    distribution : {"uniform", "normal"}
        ξ uniform on [−1, 1] (errors at most ε) or standard normal (ε = standard deviation).
    group : {"term", "member"}
        FE models: one random factor per elementary term, or per member and kind.
    gain_method : {"auto", "exact", "transfer", "scan"}
        See :func:`stability_interval`.
    model : optional
        The structure that was redesigned (default ``res._original``); needed for results
        that do not keep it. Its terms must be the redesign's.

    Returns
    -------
    RobustnessReport
        ``before``/``after`` with ``gain_margin``, ``gain_interval``, ``unstable_fraction``
        (dict error → fraction), ``h2``, ``hinf`` (and the own-mass variants); ``table()``,
        ``plot(path)``.

    Raises
    ------
    InputError
        Bad ``samples``/``errors``/``distribution``/``group``, or a result without an
        element description.
    """
    t0 = time.perf_counter()
    ctrl = getattr(res, "ideal_controller", None)
    if ctrl is not None and ctrl.n_states:
        raise InputError(
            "res: robustness() measures static gains u = G H x; this redesign has a dynamic "
            f"controller ({ctrl.n_states} states), which it does not cover"
        )
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples: expected a positive integer, got {samples!r}")
    try:
        errs = tuple(float(e) for e in errors)
    except (TypeError, ValueError):
        raise InputError(f"errors: expected a sequence of numbers, got {errors!r}") from None
    if not errs or any(not (0.0 < e < 1.0) for e in errs):
        raise InputError(f"errors: each relative error level must lie in (0, 1), got {errors!r}")
    if distribution not in ("uniform", "normal"):
        raise InputError(f"distribution: expected 'uniform' or 'normal', got {distribution!r}")
    if gain_method not in ("auto", "exact", "transfer", "scan"):
        raise InputError(
            f"gain_method: expected 'auto', 'exact', 'transfer' or 'scan', got {gain_method!r}"
        )
    el, w_before, w_after = _describe(res, group, model)
    p0, p1 = res.plant("original"), res.plant("redesigned")
    rng = np.random.default_rng(seed)
    if distribution == "uniform":
        xi = rng.uniform(-1.0, 1.0, size=(int(samples), el.n_groups))
    else:
        xi = rng.standard_normal(size=(int(samples), el.n_groups))
    gshape = (int(samples),) + p0.G.shape
    xg = (
        rng.uniform(-1.0, 1.0, gshape) if distribution == "uniform" else rng.standard_normal(gshape)
    )
    Bw_ideal = first_order(p0.M, p0.D, p0.K)[1]
    loops = []
    figures = []
    flags = []
    gflags = []
    for label, p, w, U in (
        ("before", p0, w_before, res.U0),
        ("after", p1, w_after, res.U),
    ):
        A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
        loops.append((A, W))
        Acl = A + W
        Bs = first_order(p.M, p.D, p.K, p.B)[1]
        MB = Bs[p.M.shape[0] :]
        with _one_blas_thread():
            interval = stability_interval(A, W, gain_method, B=Bs, C=p.G @ p.H)
            fl = _unstable_counts(el, w, xi, errs, p.B, p.G @ p.H, distribution)
            flags.append(fl)
            fg = _gain_unstable(A, MB, p.G, p.H, xg, errs)
            gflags.append(fg)
        # the norms' dense solves are large: numpy's own threads
        Bw_own = first_order(p.M, p.D, p.K)[1]
        poles = _core.eigenvalues(Acl)
        hinf, wpk = hinf_norm(Acl, Bw_ideal, poles=poles)
        h2 = h2_norm(Acl, Bw_ideal)
        # the same channel (always before; after when the masses are unchanged): the
        # same numbers, not computed twice
        same_channel = np.array_equal(Bw_own, Bw_ideal)
        figures.append(
            LoopRobustness(
                label=label,
                power=float(U),
                gain_interval=interval,
                unstable_count={e: int(fl[e].sum()) for e in errs},
                samples=int(samples),
                h2=h2,
                hinf=hinf,
                hinf_frequency=wpk,
                h2_own_mass=h2 if same_channel else h2_norm(Acl, Bw_own),
                hinf_own_mass=hinf if same_channel else hinf_norm(Acl, Bw_own, poles=poles)[0],
                abscissa=float(poles.real.max()),
                open_loop_abscissa=float(_core.eigenvalues(A).real.max()),
                gain_unstable_count={e: int(fg[e].sum()) for e in errs},
            )
        )
    disc = {
        e: (int(np.sum(flags[0][e] & ~flags[1][e])), int(np.sum(flags[1][e] & ~flags[0][e])))
        for e in errs
    }
    gdisc = {
        e: (
            int(np.sum(gflags[0][e] & ~gflags[1][e])),
            int(np.sum(gflags[1][e] & ~gflags[0][e])),
        )
        for e in errs
    }
    return RobustnessReport(
        before=figures[0],
        after=figures[1],
        errors=errs,
        samples=int(samples),
        seed=int(seed),
        distribution=distribution,
        elements=el.description,
        discordant=disc,
        gain_discordant=gdisc,
        gain_method=gain_method,
        seconds=time.perf_counter() - t0,
        _loops=(loops[0], loops[1]),
    )


def robustness_cli_report(res: Any, **options: Any) -> str:
    """Text for ``pamix redesign ... --robustness``: the robustness table of ``res`` with
    the defaults of :func:`robustness` (``options`` passed on)."""
    rep = robustness(res, **options)
    return rep.table() + f"\n(computed in {rep.seconds:.2f} s)"
