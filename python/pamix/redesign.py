r"""Structure redesign for minimum active control power (Lu & Skelton, Sections II–IV).

Given a structure :math:`M\ddot q + D\dot q + Kq = Bu` with the controller
:math:`u = G H x`, :math:`x = (q, \dot q)` that gives the *ideal* closed loop, find changes of
the structure's elements that keep that closed loop exactly, with a new active gain
:math:`G_a`, and need the least active power

.. math::  U = \operatorname{trace}(G_a H X H^T G_a^T R)            \quad\text{(paper Eq. 31)}

where :math:`(A+B_sGH)X + X(A+B_sGH)^T + X_0 = 0` (Eq. 30) is the ideal loop's state
correlation. The changes must be realisable passively (Lemma 1, Eq. 23); then
:math:`G_a = G + B^+ F H^+` (Eq. 24).

Two entry points:

* :func:`redesign` for a :class:`LumpedStructure` (springs, dampers, masses and their
  connectivity matrices Bk, Bd, Bm — the paper's setting), and
* :func:`redesign_terms`, the generic low-level entry used by finite-element models: the
  structure changes through *elementary rank-one terms* :math:`a_t` (columns of ``terms``)
  of a kind (0 stiffness, 1 damping, 2 mass) moved by design variables :math:`g` through a
  linking matrix :math:`T`: :math:`\Delta K = \sum_{t\in K} (Tg)_t\, a_t a_t^T`, likewise
  :math:`\Delta D`, :math:`\Delta M`; bounds ``lower <= s + g <= upper`` on the design
  variables (``s`` their current values). For a lumped structure ``T = I`` and the terms are
  the columns of Bk, Bd, Bm.

Methods: ``"exact"`` (default; feasible subspace + active-set QP with a KKT certificate),
``"algorithm1"`` and ``"algorithm2"`` (the paper's two algorithms; see the README for the
corrections of the OCR'd rules and the option ``printed=True`` that restores them).
"""

from __future__ import annotations

import hashlib
import warnings
from typing import Any

import numpy as np

from . import _core
from ._validate import as_matrix, as_vector
from .analysis.controller import Controller, as_controller
from .errors import (
    AccuracyWarning,
    DegenerateSolutionError,
    InputError,
    NoFeasibleChangeWarning,
)
from .models.base import DAMPING, KIND_CODES, MASS, STIFFNESS, TermColumns, as_term_columns
from .models.lumped import LumpedStructure
from .models.matrix import MatrixModel
from .result import CheckReport, Inputs, Plant, RedesignResult

__all__ = [
    "STIFFNESS",
    "DAMPING",
    "MASS",
    "LumpedStructure",
    "RedesignResult",
    "CheckReport",
    "Plant",
    "redesign",
    "redesign_terms",
    "redesign_defaults",
    "redesign_matrix",
    "METHODS",
    "OPTIONS",
]

#: The solver methods (the core's list).
METHODS: tuple[str, ...] = tuple(_core.REDESIGN_METHODS)
#: The solver options (keywords of :func:`redesign` and :func:`redesign_terms`; the core's
#: list); their defaults are the core's (:func:`redesign_defaults`).
OPTIONS: tuple[str, ...] = tuple(_core.REDESIGN_OPTIONS)


def redesign_defaults() -> dict[str, Any]:
    """The default solver options (defined once, in the Rust core).

    >>> import pamix
    >>> pamix.redesign_defaults()["method"]
    'exact'
    """
    return dict(_core.redesign_defaults())


# --------------------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------------------


def _bounds(name: str, v: object, n: int, default: float, names: list[str]) -> np.ndarray:
    if v is None:
        return np.full(n, default)
    if isinstance(v, dict):
        out = np.full(n, default)
        for key, val in v.items():
            if key not in names:
                raise InputError(f"{name}: unknown element {key!r} (known: {', '.join(names)})")
            out[names.index(key)] = float(val)
        return out
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be converted to a float array ({exc})") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.ndim != 1 or arr.shape[0] != n:
        raise InputError(f"{name}: expected length {n}, found shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise InputError(f"{name}: entry {int(np.flatnonzero(np.isnan(arr))[0])} is NaN")
    return arr


def _linking(T: object, nt: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, Any]:
    if T is None:
        e = np.zeros(0, dtype=np.int64)
        return e, e, np.zeros(0), nt, True, None
    if hasattr(T, "tocoo"):
        coo = T.tocoo()  # scipy.sparse
        shape = coo.shape
        rows, cols, vals = coo.row, coo.col, np.asarray(coo.data, dtype=np.float64)
        dense = T
    else:
        dense = as_matrix("T", T)
        shape = dense.shape
        rows, cols = np.nonzero(dense)
        vals = dense[rows, cols]
    if shape[0] != nt:
        raise InputError(f"T: expected {nt} rows (one per term), found {shape[0]}")
    if not np.all(np.isfinite(vals)):
        raise InputError("T: contains non-finite entries")
    return (
        np.asarray(rows, dtype=np.int64),
        np.asarray(cols, dtype=np.int64),
        np.asarray(vals, dtype=np.float64),
        int(shape[1]),
        False,
        dense,
    )


#: ``H="full state"`` (or ``H=None``): the sensors measure the whole state x = (q, q').
FULL_STATE = "full state"


def _sensors(H: object, nq: int) -> tuple[np.ndarray | None, bool]:
    """(H as a checked array or None, whether the sensors measure the full state): ``H`` is
    None, ``"full state"``, or exactly the identity (recognised in place, without a copy;
    the core is then not given it)."""
    if H is None:
        return None, True
    if isinstance(H, str):
        if H == FULL_STATE:
            return None, True
        raise InputError(f"H: expected an array or {FULL_STATE!r}, got {H!r}")
    Hm = as_matrix("H", H, (None, 2 * nq))
    n = 2 * nq
    full = Hm.shape == (n, n) and bool(np.all(Hm.diagonal() == 1.0))
    return Hm, full and np.count_nonzero(Hm) == n


def _gain_or_controller(
    G: object, controller: object, nu: int, nz: int
) -> tuple[Controller | None, np.ndarray]:
    """(the checked controller or None, the gain on the measurements: G, or its Dc)."""
    if controller is not None and G is not None:
        raise InputError(
            "controller: give either G (a static gain u = G y) or controller= (a dynamic "
            "one), not both"
        )
    if controller is None:
        if G is None:
            raise InputError("G: required (the ideal gain G, or controller=)")
        return None, as_matrix("G", G, (nu, nz))
    ctrl = as_controller(controller, nu, nz)
    return ctrl, ctrl.D


def _initial(name: str, X0: object, nx: int, nc: int) -> np.ndarray:
    """X0 over x (n_x × n_x) or, with a controller, over (x, x_c)."""
    a = as_matrix(name, X0)
    if nc and a.shape == (nx + nc, nx + nc):
        return a
    if a.shape != (nx, nx):
        also = f" or ({nx + nc}, {nx + nc}) over (x, x_c)" if nc else ""
        raise InputError(f"{name}: expected shape ({nx}, {nx}){also}, found {a.shape}")
    return a


def _terms_csc(A: np.ndarray | TermColumns) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr, indices, data) of the columns of ``A`` in compressed sparse columns."""
    tc = A if isinstance(A, TermColumns) else TermColumns.from_dense(A)
    return tc.indptr, tc.indices, tc.data


def _loop_key(*arrays: np.ndarray | str | None) -> str:
    """Fingerprint of the arrays that define the ideal closed loop (shapes and bits)."""
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        if a is None:
            h.update(b"default")
            continue
        if isinstance(a, str):
            h.update(a.encode())
            continue
        c = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(c.shape).encode())
        h.update(c.tobytes())
    return h.hexdigest()


def _law_arrays(law: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The exact section law's arrays as keywords of the core (none for the linear law)."""
    return dict(law) if law else {}


def redesign_terms(
    M: object,
    D: object,
    K: object,
    B: object,
    H: object,
    G: object,
    *,
    terms: object,
    kinds: object,
    s: object,
    T: object = None,
    lower: object = None,
    upper: object = None,
    R: object = None,
    X0: object = None,
    method: str = "exact",
    names: list[str] | None = None,
    allow_degenerate: bool = False,
    _structure: Any = None,
    _labels: list[str] | None = None,
    _law: dict[str, np.ndarray] | None = None,
    reuse: RedesignResult | None = None,
    controller: Any = None,
    **options: Any,
) -> RedesignResult:
    r"""Minimum-active-power redesign over elementary rank-one terms (the generic entry).

    The structure :math:`M\ddot q + D\dot q + Kq = Bu`, :math:`u = GHx` changes by

    .. math:: \Delta K = \sum_{t:\,\kappa_t = 0} w_t a_t a_t^T,\quad
              \Delta D = \sum_{t:\,\kappa_t = 1} w_t a_t a_t^T,\quad
              \Delta M = \sum_{t:\,\kappa_t = 2} w_t a_t a_t^T,\qquad w = T g

    (paper Eqs. 10–15 with T = I). Over the design variables g the QP is
    :math:`U(g) = U_0 + 2 q^T g + g^T P g` with :math:`P = T^T P_t T`, :math:`q = T^T q_t`,
    the closed-loop constraint :math:`E g = 0` with Gram :math:`T^T (E^TE)_t T` (Lemma 1,
    Eq. 23; Lemma 3, Eqs. 42–43), and bounds ``lower <= s + g <= upper``.

    Parameters
    ----------
    M, D, K : (n_q, n_q) array_like
        Current mass (SPD), damping and stiffness (symmetric) matrices.
    B : (n_q, n_u) array_like
        Actuator influence, full column rank.
    H : (n_z, 2 n_q) array_like, "full state" or None
        Measurements of x = (q, q'), full row rank; ``"full state"`` or ``None`` (and an
        exact identity, recognised as such) when the sensors measure the whole state: the
        identity is then never formed.
    G : (n_u, n_z) array_like or None
        The controller of the ideal closed loop (must be asymptotically stable); None when
        ``controller`` is given.
    terms : (n_q, n_t) array_like
        Column t is the vector a_t of term t.
    kinds : (n_t,) array_like of int or str
        0/"stiffness"/"k", 1/"damping"/"d", 2/"mass"/"m".
    s : (n_v,) array_like
        Current values of the design variables.
    T : (n_t, n_v) array_like or scipy.sparse matrix, optional
        Linking matrix (default identity, n_v = n_t).
    lower, upper : scalar, (n_v,) array_like or dict name -> value, optional
        Bounds on s + g (default: no bounds; ±inf entries mean none).
    R : (n_u, n_u) array_like, optional
        Positive definite weight (default I).
    X0 : (2 n_q, 2 n_q) array_like, optional
        Initial-condition correlation in Eq. 30 (default [0; M⁻¹][0; M⁻¹]ᵀ: a unit impulse at each coordinate).
    method : {"exact", "algorithm1", "algorithm2"}
    names : list of str, optional
        Names of the design variables for messages (default g[i]).
    allow_degenerate : bool
        Return a degenerate answer (M' singular) instead of raising.
    reuse : RedesignResult, optional
        An earlier result of the same ideal closed loop (the same M, D, K, B, G, H and X0,
        compared bit for bit; R, the bounds, the variables and the method may differ): its
        X is reused instead of solving the Lyapunov equation again, after checking that it
        solves this loop's equation (relative residual ≤ 1e-10). At 2,000 states this
        skips ~4/5 of the time. :class:`InputError` if the loop differs.
    controller : (Ac, Bc, Cc, Dc), python-control or scipy.signal StateSpace, optional
        A dynamic controller of the measurements y = H x instead of the static ``G``:
        x_c' = Ac x_c + Bc y, u = Cc x_c + Dc y (docs/controllers.md). The augmented closed
        loop over (q, q', x_c) is kept; the new controller has the same Ac, Bc and new
        Cc', Dc' (``res.controller``; ``res.Ga`` is Dc'). ``X0`` may then be over x (the
        controller starts at rest) or over (x, x_c).
    **options
        ``rank_tol`` (feasible-subspace rank tolerance on the eigenvalues of the
        nondimensional, variable-scaled constraint Gram ÊᵀÊ, default 1e-10: README
        "Units"), ``max_iter``, ``alpha`` and ``eps`` (Algorithm 1),
        ``rho0``, ``rho_max`` (Algorithm 2), ``printed`` (the algorithms' rules exactly as
        printed), ``check_stability``; ``subspace`` ("auto", "dense", "structured") and
        ``products`` ("auto", "explicit", "matrix_free") choose the strategies of the
        feasible-subspace and reduced-QP phases (auto: dense and explicit below
        ``redesign_defaults()["dispatch_terms"]`` terms or for Algorithms 1 and 2, else
        structured when B selects coordinates, and matrix-free); ``check_tol`` (default
        1e-8) is the self-check's closed-loop tolerance; ``accept_failed=True`` returns an
        answer that fails the self-check marked ``converged=False`` instead of raising
        :class:`NumericalError`. Defaults: :func:`redesign_defaults`.

    Returns
    -------
    RedesignResult

    Raises
    ------
    InputError
        Bad shapes or values (the message names the argument), unstable ideal loop.
    InfeasibleError
        The bounds cannot all be met by a change that keeps the closed loop (names them).
    DegenerateSolutionError
        The optimum makes M' singular (unless ``allow_degenerate``).

    Examples
    --------
    >>> import numpy as np, pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> st = ex.structure
    >>> res = pamix.redesign_terms(st.M, st.D, st.K, ex.B, ex.H, ex.G, terms=st.terms,
    ...                            kinds=st.kinds, s=st.values, lower=ex.lower)
    >>> round(res.U0, 4), round(res.U, 6)
    (0.2792, 0.000803)
    """
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise InputError(
            f"options: unknown keyword(s) {', '.join(unknown)}; known: {', '.join(OPTIONS)}"
        )
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    Mm = as_matrix("M", M)
    nq = Mm.shape[0]
    if Mm.shape != (nq, nq):
        raise InputError(f"M: must be square, found shape {Mm.shape}")
    Dm = as_matrix("D", D, (nq, nq))
    Km = as_matrix("K", K, (nq, nq))
    Bm_ = as_matrix("B", B, (nq, None))
    Hm, full_state = _sensors(H, nq)
    nz = 2 * nq if Hm is None else Hm.shape[0]
    ctrl, Gm = _gain_or_controller(G, controller, Bm_.shape[1], nz)
    nc = 0 if ctrl is None else ctrl.n_states
    A = as_term_columns(terms, nq)
    nt = A.shape[1]
    kv = np.asarray(kinds)
    if kv.ndim != 1 or kv.shape[0] != nt:
        raise InputError(
            f"kinds: expected {nt} entries (one per column of terms), found shape {kv.shape}"
        )
    if kv.dtype.kind in "US":
        try:
            kv = np.array([KIND_CODES[str(x).lower()] for x in kv], dtype=np.int64)
        except KeyError as exc:
            raise InputError(f"kinds: unknown kind {exc}") from None
    else:
        kv = kv.astype(np.int64)
    rows, cols, vals, nv, ident, Tdense = _linking(T, nt)
    sv = as_vector("s", s, nv)
    nm = list(names) if names is not None else [f"g[{i}]" for i in range(nv)]
    if len(nm) != nv:
        raise InputError(f"names: expected {nv} names, found {len(nm)}")
    lo = _bounds("lower", lower, nv, -np.inf, nm)
    hi = _bounds("upper", upper, nv, np.inf, nm)
    Rm = None if R is None else as_matrix("R", R, (Bm_.shape[1], Bm_.shape[1]))
    X0m = None if X0 is None else _initial("X0", X0, 2 * nq, nc)
    key = _loop_key(
        Mm,
        Dm,
        Km,
        Bm_,
        FULL_STATE if full_state else Hm,
        Gm,
        X0m,
        *(() if nc == 0 else (ctrl.A, ctrl.B, ctrl.C)),  # type: ignore[union-attr]
    )
    t_ptr, t_idx, t_val = _terms_csc(A)
    x_ideal = None
    if reuse is not None:
        if not isinstance(reuse, RedesignResult):
            raise InputError(f"reuse: expected a pamix.RedesignResult, got {type(reuse).__name__}")
        if reuse.loop_key != key:
            raise InputError(
                "reuse: the earlier result is of a different ideal closed loop "
                "(M, D, K, B, G, H, X0 or the controller differ); only R, the bounds, the "
                "variables and the method may change"
            )
        x_ideal = reuse.X
    raw = _core.redesign_terms(
        Mm,
        Dm,
        Km,
        Bm_,
        None if full_state else Hm,
        Gm,
        nq,
        t_ptr,
        t_idx,
        t_val,
        kv,
        rows,
        cols,
        vals,
        nv,
        ident,
        sv,
        lo,
        hi,
        r=Rm,
        x0=X0m,
        names=nm,
        method=method,
        **_law_arrays(_law),
        x_ideal=x_ideal,
        **options,
        **({} if nc == 0 else {"controller": (ctrl.A, ctrl.B, ctrl.C)}),  # type: ignore[union-attr]
    )
    inputs = Inputs(Mm, Dm, Km, Bm_, Hm, Gm, A, kv, Tdense, sv, lo, hi, nm)
    inputs.R = Rm
    if ctrl is not None:
        inputs.controller = ctrl
    res = RedesignResult(raw, inputs, _structure, loop_key=key)
    _warn_quality(res, _labels)
    if res.degenerate and res.converged and not allow_degenerate:
        err = DegenerateSolutionError(
            f"redesign: the optimum is degenerate — {res.degenerate_reason} "
            f"(U = {res.U:.3e}; pass allow_degenerate=True to get the result anyway)"
        )
        err.result = res  # type: ignore[attr-defined]
        raise err
    return res


def _explain_no_change(inp: Inputs, labels: list[str] | None) -> str:
    """Why no design variable can change (for :class:`NoFeasibleChangeWarning`)."""
    nq = inp.terms.shape[0]
    lab = labels or [f"coordinate q{i + 1}" for i in range(nq)]
    reached = np.abs(inp.B).sum(axis=1) > 0
    if inp.T is None:
        T_rows, T_cols = np.arange(inp.terms.shape[1]), np.arange(inp.terms.shape[1])
    elif hasattr(inp.T, "tocoo"):
        coo = inp.T.tocoo()
        T_rows, T_cols = np.asarray(coo.row)[coo.data != 0], np.asarray(coo.col)[coo.data != 0]
    else:
        T_rows, T_cols = np.nonzero(np.asarray(inp.T))
    kind_name = {STIFFNESS: "stiffness", DAMPING: "damping", MASS: "mass"}
    why = []
    for j, name in enumerate(inp.names[:6]):
        terms = T_rows[T_cols == j]
        bad: dict[int, set[str]] = {}
        for t in terms:
            rows_t = (
                inp.terms.column(t)[0]
                if isinstance(inp.terms, TermColumns)
                else np.flatnonzero(inp.terms[:, t])
            )
            for i in rows_t:
                if not reached[i]:
                    bad.setdefault(int(i), set()).add(kind_name[int(inp.kinds[t])])
        if bad:
            i0 = sorted(bad)[0]
            more = f" (and {len(bad) - 1} more coordinates)" if len(bad) > 1 else ""
            why.append(
                f"{name} changes {'/'.join(sorted(bad[i0]))} at {lab[i0]}{more}, which no "
                "actuator reaches"
            )
        else:
            why.append(
                f"{name} acts only on actuated coordinates, but its force depends on states "
                "the sensors H do not measure"
            )
    if len(inp.names) > 6:
        why.append(f"... ({len(inp.names)} variables in all)")
    return (
        "redesign: no design variable can change without changing the closed loop (Lemma 1: "
        "a passive change must produce forces only where actuators act, from measured "
        "states); the result is the original structure. " + "; ".join(why)
    )


def _warn_quality(res: RedesignResult, labels: list[str] | None) -> None:
    lo, hi = res.rank_gap
    if res.feasible_dim > 0 and np.isfinite(hi):
        gap = float(np.sqrt(hi / max(lo, np.finfo(float).eps ** 2)))
        if gap < 1e3:
            warnings.warn(
                f"redesign: the feasible-subspace decision is unclear: the largest eigenvalue "
                f"taken as zero ({lo:.2e}) and the smallest kept ({hi:.2e}) of the scaled "
                f"constraint Gram are only {gap:.1e} apart in singular values (rank_tol "
                f"{res.rank_tol:.0e}); check the result or change rank_tol",
                AccuracyWarning,
                stacklevel=3,
            )
    if res.feasible_dim == 0 or not res.movable:
        warnings.warn(_explain_no_change(res.inputs, labels), NoFeasibleChangeWarning, stacklevel=3)


def redesign(
    model: Any,
    B: object = None,
    H: object = None,
    G: object = None,
    lower: object = None,
    upper: object = None,
    R: object = None,
    X0: object = None,
    method: str = "exact",
    D: object = None,
    variables: str | None = None,
    members: Any = None,
    law: str = "linear",
    *,
    allow_degenerate: bool = False,
    controller: Any = None,
    **options: Any,
) -> RedesignResult:
    r"""Redesign a structure for minimum active control power (paper Secs. II–IV).

    minimise :math:`U = \operatorname{trace}(G_a H X H^T G_a^T R)` over the changes g of the
    design variables subject to the closed loop staying the same (Lemma 1, Eq. 23) and
    ``lower <= s + g <= upper`` (Eq. 25). One entry for every model; all run the same
    pipeline (:func:`redesign_terms`, README "Architecture").

    Parameters
    ----------
    model : LumpedStructure, pamix.fem.Truss or pamix.fem.Frame2D
        Lumped: the design variables are every spring, damper and mass (k, d, m order).
        FE: one variable per member (``variables``), its stiffness and mass terms moved
        together through the linking matrix; the damping ``D`` stays fixed.
    B, H, G : array_like
        Actuators (n_q × n_u), sensors (n_z × 2n_q; ``"full state"`` when they measure the
        whole state x = (q, q'), then G is n_u × 2n_q), the ideal controller (n_u × n_z).
    lower, upper : scalar, array over the variables, or dict name -> value, optional
        Bounds on the values after redesign. Default lower 0 (nothing may become negative),
        no upper bound. Names: k1.., d1.., m1.. (lumped), A1.. (areas) or b1.. (depths),
        members numbered from 1 as in :meth:`pamix.fem.Truss.plot`.
    R, X0 : optional
        Power weight (default I) and initial-condition correlation (default
        [0; M⁻¹][0; M⁻¹]ᵀ, the convention that reproduces the paper).
    method : {"exact", "algorithm1", "algorithm2"}
    D : (n_q, n_q) array_like, optional
        FE models: the damping matrix, kept fixed (default 0). Not for lumped structures.
    variables : {"area", "depth"}, optional
        FE models: the design variable (trusses "area"; frames "depth" (default) of a
        rectangular section of fixed width, or "area").
    members : sequence of int or str, optional
        FE models: the members that may change (0-based indices or names such as "A3");
        default all.
    law : {"linear", "exact"}
        FE models: "linear" is the paper's first-order section law; "exact" re-linearises
        until the exact law (A = w b, I = w b³/12 for depths) keeps the closed loop.
    allow_degenerate : bool
        Return instead of raising when the optimum deletes the structure (M' singular).
    controller : (Ac, Bc, Cc, Dc), python-control or scipy.signal StateSpace, optional
        A dynamic controller u = C(s) y of the measurements y = H x in place of ``G``
        (x_c' = Ac x_c + Bc y, u = Cc x_c + Dc y; e.g. :func:`pamix.control.lqg`). The
        augmented closed loop over (q, q', x_c) stays identical; ``res.controller`` is the
        new controller (same Ac, Bc; new Cc', Dc'), ``res.Ga`` its Dc'. ``G`` and
        ``controller`` together: :class:`InputError`. See docs/controllers.md.
    **options
        Solver options, see :func:`redesign_terms` (e.g. ``subspace``, ``products``,
        ``rank_tol``, ``check_tol``, ``accept_failed``), and ``reuse=earlier_result``: a
        second redesign of the same ideal closed loop (other bounds, R, variables or
        method) reuses its Lyapunov solution instead of solving again (checked).

    Returns
    -------
    RedesignResult
        Warns :class:`pamix.NoFeasibleChangeWarning` (saying why) when nothing can change
        and :class:`pamix.AccuracyWarning` when the feasible-subspace decision was unclear.

    Examples
    --------
    >>> import pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> res = pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower)
    >>> print(f"{res.U0:.4f} {res.U:.4e} {100 * res.reduction:.1f}%")
    0.2792 8.0291e-04 99.7%
    >>> bool(res.check())
    True
    """
    design_space = getattr(model, "design_space", None)
    if not callable(design_space):
        raise InputError(
            "model: expected a pamix.LumpedStructure, pamix.fem.Truss, pamix.fem.Frame2D or "
            f"pamix.MatrixModel, got {type(model).__name__} (model files: pamix.modelfile.load)"
        )
    if B is None:
        raise InputError("B: required (actuators B and the ideal gain G)")
    if G is None and controller is None:
        raise InputError("G: required (actuators B and the ideal gain G, or controller=)")
    if law not in ("linear", "exact"):
        raise InputError(f"law: expected 'linear' or 'exact', got {law!r}")
    sp = design_space(D=D, variables=variables, members=members, law=law)
    res = redesign_terms(
        sp.M,
        sp.D,
        sp.K,
        B,
        H,
        G,
        terms=sp.terms,
        kinds=sp.kinds,
        s=sp.s,
        T=sp.T,
        lower=_bounds("lower", lower, len(sp.names), sp.lower, sp.names),
        upper=_bounds("upper", upper, len(sp.names), np.inf, sp.names),
        R=R,
        X0=X0,
        method=method,
        names=sp.names,
        allow_degenerate=allow_degenerate,
        _structure=model,
        _labels=sp.labels,
        _law=sp.law,
        controller=controller,
        **options,
    )
    res.law = sp.law_name
    return res


def redesign_matrix(
    model: MatrixModel,
    B: Any,
    H: Any,
    G: Any,
    lower: Any = None,
    upper: Any = None,
    R: Any = None,
    X0: Any = None,
    method: str = "exact",
    D: Any = None,
    variables: str | None = None,
    members: Any = None,
    law: str = "linear",
    **options: Any,
) -> Any:
    """:func:`pamix.redesign` for a :class:`MatrixModel`: one scale factor per element.

    The arguments are those of :func:`pamix.redesign`; ``members`` selects elements (0-based
    indices or names), ``D`` defaults to the model's fixed damping, ``lower`` to 0 (an
    element may disappear, not turn negative). The weights are linear in the scale
    factors, so ``law="linear"`` is exact.
    """
    return redesign(
        model, B, H, G, lower, upper, R, X0, method, D, variables, members, law, **options
    )
