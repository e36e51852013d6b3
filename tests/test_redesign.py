"""pamix.redesign / redesign_terms: oracle comparisons, generic terms, errors, degeneracy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from reference import reference_redesign

import pamix
from pamix.examples import paper_example


def random_chain(
    nq: int, seed: int
) -> tuple[pamix.LumpedStructure, np.ndarray, np.ndarray, np.ndarray]:
    """A random chain of masses with springs/dampers to ground and neighbours, collocated
    velocity + position feedback at two coordinates (stable by construction)."""
    rng = np.random.default_rng(seed)
    cols = []
    for i in range(nq):
        e = np.zeros(nq)
        e[i] = 1.0
        cols.append(e)
    for i in range(nq - 1):
        e = np.zeros(nq)
        e[i], e[i + 1] = 1.0, -1.0
        cols.append(e)
    Bk = np.array(cols).T
    st = pamix.LumpedStructure(
        Bk=Bk,
        k=1 + rng.random(Bk.shape[1]),
        Bd=Bk,
        d=0.05 + 0.05 * rng.random(Bk.shape[1]),
        Bm=np.eye(nq),
        m=1 + rng.random(nq),
    )
    B = np.zeros((nq, 2))
    B[0, 0] = B[nq - 1, 1] = 1.0
    kp, kv = 0.3 + rng.random(2), 0.5 + rng.random(2)
    G = np.hstack([-(B * kp).T, -(B * kv).T])  # u = −Kp Bᵀq − Kv Bᵀq'
    G = G + 0.05 * rng.standard_normal(G.shape)
    return st, B, np.eye(2 * nq), G


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_matches_clarabel_reference(seed: int) -> None:
    st, B, H, G = random_chain(4, seed)
    lower = 0.6 * st.values  # every element may lose at most 40 %
    upper = 1.5 * st.values
    res = pamix.redesign(st, B=B, H=H, G=G, lower=lower, upper=upper)
    ref = reference_redesign(st.M, st.D, st.K, B, H, G, st.terms, st.kinds, st.values, lower, upper)
    assert res.null_dim == ref.null_dim
    assert abs(res.U0 - ref.U0) <= 1e-12 * ref.U0
    assert abs(res.U - ref.U) <= 1e-7 * ref.U0  # Clarabel's own accuracy is ~1e-8
    assert res.U <= ref.U * (1 + 1e-9) + 1e-15
    assert res.check()


def brute_force(res: pamix.RedesignResult) -> float:
    """Enumerate active sets of the lower bounds on the feasible subspace (tiny problems)."""
    import scipy.linalg as sla

    Z = sla.null_space(res.EtE, rcond=1e-9)
    P, q, s, lo = res.P, res.q, res.s, res.lower
    H, c = Z.T @ P @ Z, Z.T @ q
    rows = [(Z[j], lo[j] - s[j]) for j in range(len(s)) if np.isfinite(lo[j])]
    best = np.inf
    nf = Z.shape[1]
    for k in range(nf + 1):
        for act in itertools.combinations(range(len(rows)), k):
            A = np.array([rows[i][0] for i in act]).reshape(k, nf)
            b = np.array([rows[i][1] for i in act])
            K = np.block([[H, A.T], [A, np.zeros((k, k))]])
            try:
                sol = np.linalg.lstsq(K, np.concatenate([-c, b]), rcond=None)[0]
            except np.linalg.LinAlgError:
                continue
            y = sol[:nf]
            if not np.allclose(K @ sol, np.concatenate([-c, b]), atol=1e-9):
                continue
            if all(r @ y >= bb - 1e-9 for r, bb in rows):
                g = Z @ y
                best = min(best, res.U0 + 2 * q @ g + g @ P @ g)
    return best


def test_exact_matches_brute_force_enumeration() -> None:
    st, B, H, G = random_chain(3, 7)
    res = pamix.redesign(st, B=B, H=H, G=G, lower=0.5 * st.values)
    assert res.null_dim <= 8
    best = brute_force(res)
    assert abs(res.U - best) <= 1e-9 * res.U0


def test_upper_bounds_all_methods() -> None:
    ex = paper_example(2)
    upper = np.full(15, np.inf)
    upper[8] = 3.0  # d3 <= 3.0 (the unbounded optimum is 1.04 + 1.2476)
    upper[7] = 1.1  # d2 <= 1.1 (would be 0.22 + 1.0405): binds
    exact = ex.run("exact", upper=upper)
    ref = reference_redesign(
        ex.structure.M,
        ex.structure.D,
        ex.structure.K,
        ex.B,
        ex.H,
        ex.G,
        ex.structure.terms,
        ex.structure.kinds,
        ex.structure.values,
        ex.lower,
        upper,
    )
    assert abs(exact.U - ref.U) <= 1e-7 * exact.U0
    assert exact.values[7] == pytest.approx(1.1, abs=1e-12)
    assert exact.kkt["lambda_upper"][7] > 0
    for method in ("algorithm2",):
        r = ex.run(method, upper=upper)
        assert r.converged and abs(r.U - exact.U) <= 1e-6 * exact.U
        assert r.check()


def test_generic_terms_with_linking_matrix() -> None:
    """Design variables that move several terms: k1 and d1 scale together (d1 = 0.1·k1)."""
    ex = paper_example(1)
    st = ex.structure
    n = 15
    T = np.eye(n)
    T[6, 0] = 0.1  # term d1 also moves with variable 0 (k1)
    T = np.delete(T, 6, axis=1)  # variable for d1 removed: 14 variables
    s = np.delete(st.values, 6)
    lower = np.delete(ex.lower, 6)
    res = pamix.redesign_terms(
        st.M,
        st.D,
        st.K,
        ex.B,
        ex.H,
        ex.G,
        terms=st.terms,
        kinds=st.kinds,
        T=T,
        s=s,
        lower=lower,
    )
    ref = reference_redesign(
        st.M, st.D, st.K, ex.B, ex.H, ex.G, st.terms, st.kinds, s, lower, None, T=T
    )
    # (the Clarabel reference stops short on this one: its U is higher, never lower)
    assert res.U <= ref.U + 1e-7 * res.U0
    assert res.kkt["stationarity"] < 1e-10 and res.kkt["min_multiplier"] >= 0
    assert abs(res.U - brute_force(res)) <= 1e-9 * res.U0
    assert np.allclose(res.w, T @ res.delta)
    assert res.check()
    import scipy.sparse as sp

    res2 = pamix.redesign_terms(
        st.M,
        st.D,
        st.K,
        ex.B,
        ex.H,
        ex.G,
        terms=st.terms,
        kinds=["k"] * 6 + ["d"] * 6 + ["m"] * 3,
        T=sp.csr_matrix(T),
        s=s,
        lower=lower,
    )
    assert abs(res2.U - res.U) <= 1e-12 * res.U0


def test_degenerate_solution_is_flagged() -> None:
    ex = paper_example(1)
    with pytest.raises(pamix.DegenerateSolutionError, match="mass matrix M' is singular"):
        pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=0.0)
    res = pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=0.0, allow_degenerate=True)
    assert res.degenerate and res.status == "degenerate" and res.U < 1e-12
    with pytest.raises(pamix.DegenerateSolutionError):
        res.check()
    assert not res.check(raise_on_failure=False)


def test_printed_rules_selectable() -> None:
    ex = paper_example(2)  # masses bounded at their current values: s = c
    r = ex.run("algorithm1", printed=True)
    assert not r.converged and "undefined" in r.message
    r1 = paper_example(1).run("algorithm1", printed=True, alpha=0.5)
    assert r1.converged
    r2 = paper_example(1).run("algorithm2", printed=True)
    assert not r2.converged or abs(r2.U - r1.U) > 1e-3 * r1.U


def test_result_repr_and_summary() -> None:
    res = paper_example(1).run()
    assert "RedesignResult exact optimal" in repr(res)
    s = res.summary()
    assert "U0 = 0.279188" in s and "dk =" in s
    assert res.structure is not None and np.allclose(
        res.structure.m, [4 - 1.9401, 2 - 0.9848, 5], atol=2e-4
    )
    assert pamix.redesign_defaults()["rank_tol"] == 1e-10


# ----------------------------------------------------------------------------- errors
def _ex1():
    ex = paper_example(1)
    return ex, ex.structure


def test_bad_structure_inputs() -> None:
    ex, st = _ex1()
    with pytest.raises(pamix.InputError, match="Bd: expected 3 rows"):
        pamix.LumpedStructure(Bk=st.Bk, k=st.k, Bd=st.Bd[:2], d=st.d, Bm=st.Bm, m=st.m)
    with pytest.raises(pamix.InputError, match="k: expected length 6"):
        pamix.LumpedStructure(Bk=st.Bk, k=st.k[:5], Bd=st.Bd, d=st.d, Bm=st.Bm, m=st.m)
    with pytest.raises(pamix.InputError, match="d: entry 2 is not finite"):
        d = st.d
        d[2] = np.nan
        pamix.LumpedStructure(Bk=st.Bk, k=st.k, Bd=st.Bd, d=d, Bm=st.Bm, m=st.m)
    with pytest.raises(pamix.InputError, match="k: element values must be >= 0, but k2"):
        k = st.k
        k[1] = -1.0
        pamix.LumpedStructure(Bk=st.Bk, k=k, Bd=st.Bd, d=st.d, Bm=st.Bm, m=st.m)
    with pytest.raises(pamix.InputError, match="m: the masses give a mass matrix"):
        pamix.LumpedStructure(Bk=st.Bk, k=st.k, Bd=st.Bd, d=st.d, Bm=st.Bm, m=[4.0, 0.0, 10.0])


def test_bad_controller_inputs() -> None:
    ex, st = _ex1()
    with pytest.raises(pamix.InputError, match="B: expected shape"):
        pamix.redesign(st, B=ex.B[:2], H=ex.H, G=ex.G, lower=ex.lower)
    with pytest.raises(pamix.InputError, match="B: must have full column rank"):
        pamix.redesign(st, B=np.array([[0, 0], [1, 2], [1, 2.0]]), H=ex.H, G=ex.G, lower=ex.lower)
    Hbad = np.vstack([ex.H[:5], ex.H[4]])
    with pytest.raises(pamix.InputError, match="H: must have full row rank"):
        pamix.redesign(st, B=ex.B, H=Hbad, G=ex.G, lower=ex.lower)
    with pytest.raises(pamix.InputError, match="G: expected shape"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G[:, :5], lower=ex.lower)
    with pytest.raises(pamix.InputError, match="G: entry"):
        G = ex.G.copy()
        G[0, 0] = np.inf
        pamix.redesign(st, B=ex.B, H=ex.H, G=G, lower=ex.lower)
    with pytest.raises(
        pamix.InputError, match="G: the ideal closed loop .* not asymptotically stable"
    ):
        pamix.redesign(st, B=ex.B, H=ex.H, G=-20 * ex.G, lower=ex.lower)
    with pytest.raises(pamix.InputError, match="R: must be positive definite"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, R=-np.eye(2))
    with pytest.raises(pamix.InputError, match="method: must be one of"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, method="simplex")
    with pytest.raises(pamix.InputError, match="options: unknown keyword"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, rho=3)


def test_bad_bounds() -> None:
    ex, st = _ex1()
    upper = np.full(15, np.inf)
    upper[14] = 4.0
    with pytest.raises(
        pamix.InputError, match="lower: lower bound of m3 .* exceeds its upper bound"
    ):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, upper=upper)
    with pytest.raises(pamix.InputError, match="lower: expected length 15"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=np.zeros(3))
    with pytest.raises(pamix.InputError, match="lower: unknown element 'm9'"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower={"m9": 1.0})


def test_infeasible_bounds_name_the_conflict() -> None:
    ex, st = _ex1()
    # keep every mass at least where it is, but m1 at most 3: mass m1 must drop while ...
    lower = ex.lower.copy()
    lower[12:] = [4.0, 2.0, 10.0]
    upper = np.full(15, np.inf)
    upper[12] = 3.0
    with pytest.raises(pamix.InputError):  # lower > upper for m1 is caught first
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=lower, upper=upper)
    # genuinely infeasible: m1 must grow by 50 % while every spring stays within ±1 %
    lower = np.concatenate([0.99 * st.k, np.zeros(6), [6.0, 0.0, 0.0]])
    upper = np.concatenate([1.01 * st.k, np.full(6, np.inf), np.full(3, np.inf)])
    with pytest.raises(pamix.InfeasibleError, match="bounds: .*conflict.*m1 >= 6"):
        pamix.redesign(st, B=ex.B, H=ex.H, G=ex.G, lower=lower, upper=upper)
