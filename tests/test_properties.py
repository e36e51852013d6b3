"""Property-based tests (hypothesis): the promises of the redesign on inputs nobody wrote by
hand, and garbage at the public boundary. Fixed seeds (derandomized) for the bulk, plus one
fresh-seed run per property."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402
from reference import reference_redesign  # noqa: E402

import pamix  # noqa: E402

FIXED = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
FRESH = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def chains(draw):
    """A random chain of 2–5 masses (springs and dampers to ground and neighbours), a
    collocated PD loop at 1–2 coordinates (stable by construction) and bounds."""
    nq = draw(st.integers(2, 5))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    cols = [np.eye(nq)[i] for i in range(nq)]
    for i in range(nq - 1):
        e = np.zeros(nq)
        e[i], e[i + 1] = 1.0, -1.0
        cols.append(e)
    Bk = np.array(cols).T
    s = pamix.LumpedStructure(
        Bk=Bk,
        k=10 ** rng.uniform(-1, 1, Bk.shape[1]),
        Bd=Bk,
        d=10 ** rng.uniform(-3, -1, Bk.shape[1]),
        Bm=np.eye(nq),
        m=10 ** rng.uniform(-0.5, 0.5, nq),
    )
    nu = draw(st.integers(1, min(2, nq)))
    act = rng.choice(nq, nu, replace=False)
    B = np.eye(nq)[:, act]
    kp, kv = 10 ** rng.uniform(-1, 1, nu), 10 ** rng.uniform(-1, 0.5, nu)
    G = np.hstack([-(B * kp).T, -(B * kv).T])
    lo = rng.uniform(0.3, 0.9, s.values.size) * s.values
    hi = rng.uniform(1.1, 3.0, s.values.size) * s.values
    return s, B, np.eye(2 * nq), G, lo, hi


def _solve(s, B, H, G, lo, hi, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
        return pamix.redesign(s, B=B, H=H, G=G, lower=lo, upper=hi, **kw)


def _promises(prob) -> None:
    s, B, H, G, lo, hi = prob
    r = _solve(*prob)
    assert r.converged and r.checks["passed"]
    assert r.check()
    assert r.U <= r.U0 * (1 + 1e-12)
    v = s.values + r.delta
    assert np.all(v >= lo * (1 - 1e-12)) and np.all(v <= hi * (1 + 1e-12))
    assert r.kkt["stationarity"] < 1e-8 and r.kkt["min_multiplier"] >= -1e-9
    # never beaten by Algorithms 1 and 2 (when they converge) nor by a generic QP solve
    for m in ("algorithm1", "algorithm2"):
        a = _solve(*prob, method=m, accept_failed=True)
        if a.converged:
            assert r.U <= a.U + 1e-9 * r.U0
    ref = reference_redesign(s.M, s.D, s.K, B, H, G, s.terms, s.kinds, s.values, lo, hi)
    assert r.U <= ref.U + 1e-7 * r.U0
    # scaling every element value, bound and the gain by c: same U0 and U, changes ×c
    c = 7.3
    s2 = pamix.LumpedStructure(s.Bk, c * s.k, s.Bd, c * s.d, s.Bm, c * s.m)
    r2 = _solve(s2, B, H, c * G, c * lo, c * hi)
    assert abs(r2.U0 - r.U0) <= 1e-9 * r.U0 and abs(r2.U - r.U) <= 1e-8 * r.U0
    assert np.allclose(r2.delta, c * r.delta, rtol=1e-6, atol=1e-9 * c * s.values.max())
    # renumbering the springs permutes the answer and changes nothing else
    nk = s.sizes[0]
    perm = np.random.default_rng(1).permutation(nk)
    s3 = pamix.LumpedStructure(s.Bk[:, perm], s.k[perm], s.Bd, s.d, s.Bm, s.m)
    order = np.concatenate([perm, np.arange(nk, s.values.size)])
    r3 = _solve(s3, B, H, G, lo[order], hi[order])
    assert abs(r3.U - r.U) <= 1e-9 * r.U0
    assert np.allclose(r3.delta, r.delta[order], rtol=1e-6, atol=1e-9 * s.values.max())


@FIXED
@given(chains())
def test_redesign_promises(prob) -> None:
    _promises(prob)


@FRESH
@given(chains())
def test_redesign_promises_fresh_seed(prob) -> None:
    _promises(prob)


@st.composite
def stable_matrices(draw):
    n = draw(st.integers(1, 40))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    if draw(st.booleans()):  # random stable
        A = rng.standard_normal((n, n)) / np.sqrt(n)
        A -= (np.max(np.linalg.eigvals(A).real) + 10 ** rng.uniform(-2, 0)) * np.eye(n)
    else:  # lightly damped second-order system, ζ in [1e-4, 1e-1], ω over 3 decades
        k = max(1, n // 2)
        w = 10 ** rng.uniform(0, 3, k)
        z = 10 ** rng.uniform(-4, -1, k)
        A = np.block([[np.zeros((k, k)), np.eye(k)], [-np.diag(w**2), -np.diag(2 * z * w)]])
        Q0 = rng.standard_normal((2 * k, 2 * k))
        V, _ = np.linalg.qr(Q0)
        A = V @ A @ V.T
    Qr = rng.standard_normal((A.shape[0], A.shape[0]))
    return A, Qr @ Qr.T


@FIXED
@given(stable_matrices())
def test_lyap_meets_its_residual_bound(data) -> None:
    A, Q = data
    try:
        X = pamix.lyap(A, Q)
    except pamix.SingularProblemError:
        return  # refused as ill-conditioned: an allowed outcome, never a wrong X
    assert pamix.lyap_residual(A, X, Q) <= 1e-10
    assert np.array_equal(X, X.T)


# ---- garbage at the boundary -------------------------------------------------------------

ELEMENTS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, np.nan, np.inf]),
)


def arrays(max_dims: int = 2):
    return hnp.arrays(
        dtype=st.sampled_from([np.float64, np.float32, np.int64, np.complex128, np.bool_]),
        shape=hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=5),
        elements=None,
    ) | hnp.arrays(
        np.float64, hnp.array_shapes(min_dims=1, max_dims=2, max_side=5), elements=ELEMENTS
    )


def _allowed(call) -> None:
    """The only outcomes allowed: an answer, or a pamix error naming an argument."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            call()
        except pamix.PamixError as e:
            assert ":" in str(e), str(e)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(arrays(), arrays())
def test_garbage_into_lyap(a, q) -> None:
    _allowed(lambda: pamix.lyap(a, q))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(arrays(), arrays(), arrays(), st.integers(0, 3))
def test_garbage_into_redesign(b, g, lo, which) -> None:
    ex = pamix.examples.paper_example(1)
    args = {"B": ex.B, "H": ex.H, "G": ex.G, "lower": ex.lower}
    key = ["B", "G", "lower", "H"][which]
    args[key] = {"B": b, "G": g, "lower": lo, "H": g}[key]
    _allowed(lambda: pamix.redesign(ex.structure, **args))


@settings(max_examples=40, deadline=None, derandomize=True)
@given(arrays(), arrays(), arrays())
def test_garbage_into_models(bk, k, m) -> None:
    _allowed(lambda: pamix.LumpedStructure(Bk=bk, k=k, Bd=bk, d=k, Bm=bk, m=m))
    _allowed(lambda: pamix.fem.Truss(bk, [[0, 1]], E=1.0, rho=1.0, A=k, fixed=[0]))


@st.composite
def fe_towers(draw):
    """Random SI FE towers (truss or frame, 2–6 storeys) in random units of length and time."""
    from pamix.generators import fe_tower_problem

    kind = draw(st.sampled_from(["truss", "frame"]))
    n = draw(st.integers(2, 6))
    ln = 10.0 ** draw(st.floats(-3, 0))  # metres per unit length
    tm = 10.0 ** draw(st.floats(-3, 0))  # seconds per unit time
    E, rho, A = 70e9 * ln * tm**2, 2700.0 * ln**3, 1e-4 / ln**2
    return fe_tower_problem(n, kind, E=E, rho=rho, A=A, story=1.0 / ln)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(fe_towers())
def test_fe_redesign_promises(p) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
        r = pamix.redesign(**p)
    assert r.converged and r.check()
    assert r.U <= r.U0 * (1 + 1e-12)
    v = r.values
    assert np.all(v >= p["lower"] * (1 - 1e-12)) and np.all(v <= p["upper"] * (1 + 1e-12))
    m = p["model"]
    tr = m.terms()
    try:
        ref = reference_redesign(
            m.M,
            p["D"],
            m.K,
            p["B"],
            p["H"],
            p["G"],
            tr.vectors,
            np.where(tr.kind == "mass", 2, 0),
            m.design_values(p["variables"]),
            p["lower"],
            upper=p["upper"],
            T=m.linking(variable=p["variables"]),
        )
    except RuntimeError as e:
        # Clarabel stalls when the whole reduction is ~1e-6 of U0 (e.g. a 2-storey frame with
        # km as the unit of length): no oracle for that example, so no comparison is claimed
        assert "Clarabel" in str(e)
        return
    assert r.feasible_dim == ref.null_dim
    assert abs(r.U - ref.U) <= 1e-7 * r.U0


@settings(max_examples=80, deadline=None, derandomize=True)
@given(arrays(), arrays(), st.integers(0, 2))
def test_garbage_into_lqr_terms_and_frames(a, b, which) -> None:
    if which == 0:
        _allowed(lambda: pamix.control.lqr(a, b, np.eye(max(1, a.shape[0] if a.ndim else 1)), 1.0))
    elif which == 1:
        st_ = pamix.examples.paper_example(1).structure
        ex = pamix.examples.paper_example(1)
        _allowed(
            lambda: pamix.redesign_terms(
                st_.M, st_.D, st_.K, ex.B, ex.H, ex.G, terms=a, kinds=b, s=b, T=a
            )
        )
    else:
        _allowed(lambda: pamix.fem.Frame2D(a, [[0, 1]], E=1.0, rho=1.0, A=b, I=b, fixed=[0]))


def test_strided_and_non_contiguous_inputs_give_the_same_answer() -> None:
    ex = pamix.examples.paper_example(1)
    base = ex.run()
    big = np.zeros((2 * ex.G.shape[0], 2 * ex.G.shape[1]))
    big[::2, ::2] = ex.G
    Gs = big[::2, ::2]  # a strided view
    assert not Gs.flags.c_contiguous
    r = pamix.redesign(ex.structure, B=np.asfortranarray(ex.B), H=ex.H.T.T, G=Gs, lower=ex.lower)
    assert r.U == base.U and np.array_equal(r.delta, base.delta)
    A = np.asfortranarray(np.array([[-1.0, 2.0], [0.0, -3.0]]))
    assert np.array_equal(pamix.lyap(A, np.eye(2)), pamix.lyap(np.ascontiguousarray(A), np.eye(2)))
