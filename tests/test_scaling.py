"""The exact redesign at scale (pamix.scaling): structured null space, agreement, determinism."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix import InputError
from pamix._reference import qp_matrices, reference_redesign
from pamix.generators import member_actuators, planar_truss, truss_as_lumped
from pamix.scaling import redesign_large, truss_problem

pytest.importorskip("scipy")
pytest.importorskip("clarabel")


def _terms(prob):
    terms = np.hstack([prob["Bk"], prob["Bd"], prob["Bm"]])
    kinds = np.concatenate([np.full(prob[b].shape[1], i) for i, b in enumerate(("Bk", "Bd", "Bm"))])
    s = np.concatenate([prob["k"], prob["d"], prob["m"]])
    return terms, kinds, s


def _mdk(prob):
    M = prob["Bm"] @ np.diag(prob["m"]) @ prob["Bm"].T
    D = prob["Bd"] @ np.diag(prob["d"]) @ prob["Bd"].T
    K = prob["Bk"] @ np.diag(prob["k"]) @ prob["Bk"].T
    return M, D, K


def _reference(prob, **kw):
    terms, kinds, s = _terms(prob)
    M, D, K = _mdk(prob)
    return reference_redesign(
        M, D, K, prob["B"], prob["H"], prob["G"], terms, kinds, s, prob["lower"], **kw
    )


def _projector(N):
    return N @ N.T


@pytest.mark.parametrize("size", [(2, 2), (3, 4), (4, 6)])
def test_structured_null_space_matches_dense_eigh(size):
    prob = truss_problem(*size)
    a = redesign_large(**prob, nullspace="structured")
    b = redesign_large(**prob, nullspace="dense")
    assert a.null["method"] == "structured" and b.null["method"] == "dense"
    assert a.null["dim"] == b.null["dim"] > 0
    # same subspace: the orthogonal projectors agree
    assert np.abs(_projector(a.N) - _projector(b.N)).max() < 1e-8
    # and the numpy eigh of the reference EᵀE has the same null dimension under the same rule
    terms, kinds, s = _terms(prob)
    M, D, K = _mdk(prob)
    from scipy.linalg import solve_continuous_lyapunov  # noqa: F401  (X is irrelevant for EᵀE)

    X = np.eye(M.shape[0] * 2)
    _, _, EtE, _, _ = qp_matrices(
        M, D, K, prob["B"], prob["H"], prob["G"], terms, kinds, X, np.eye(3)
    )
    w, V = np.linalg.eigh(EtE)
    Nr = V[:, w <= 1e-10 * w[-1]]
    assert Nr.shape[1] == a.null["dim"]
    assert np.abs(_projector(Nr) - _projector(a.N)).max() < 1e-8
    # every basis vector really is feasible
    assert np.abs(EtE @ a.N).max() <= 1e-10 * w[-1]


@pytest.mark.parametrize("size", [(2, 2), (3, 5), (5, 8)])
def test_same_optimum_as_reference_pipeline(size):
    prob = truss_problem(*size)
    res = redesign_large(**prob)
    ref = _reference(prob)
    assert res.null["dim"] == ref.null_dim
    assert abs(res.U0 - ref.U0) <= 1e-10 * ref.U0
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert np.abs(res.delta - ref.g).max() <= 1e-6 * np.abs(ref.g).max()
    assert np.abs(res.Ga - ref.Ga).max() <= 1e-6 * np.abs(ref.Ga).max()
    assert res.U < res.U0
    c = res.checks
    assert c["closed_loop_residual"] < 1e-9
    assert c["constraint_residual"] < 1e-9
    assert c["power_mismatch"] < 1e-9
    assert c["bound_violation"] <= 1e-12 and c["mass_pd"]
    q = res.qp
    assert q["stationarity"] < 1e-9 and q["primal_infeasibility"] < 1e-12
    assert q["min_multiplier"] >= -1e-9
    assert set(res.timings) == {"lyapunov", "assembly", "null_space", "reduction", "qp", "checks"}


def test_upper_bounds_and_partial_measurement():
    """H measures only some states (so BB⁺F(I − H⁺H) = 0 binds) and upper bounds are given."""
    prob = truss_problem(3, 3, n_act=2)
    nq = prob["Bk"].shape[0]
    act = np.flatnonzero(prob["B"].any(axis=1))
    keep = sorted(set(act) | set(range(0, nq, 3)))
    Hq = np.eye(nq)[keep]
    H = np.block([[Hq, np.zeros_like(Hq)], [np.zeros_like(Hq), Hq]])
    pos = [keep.index(i) for i in act]
    G = np.zeros((2, H.shape[0]))
    for j, p in enumerate(pos):
        G[j, p] = G[j, len(keep) + p] = -0.5
    prob = {**prob, "H": H, "G": G}
    terms, kinds, s = _terms(prob)
    upper = 1.3 * s
    res = redesign_large(**prob, upper=upper)
    ref = _reference(prob, upper=upper)
    dense = redesign_large(**prob, upper=upper, nullspace="dense")
    assert res.null["dim"] == ref.null_dim == dense.null["dim"]
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert abs(res.U - dense.U) <= 1e-9 * dense.U
    assert res.checks["closed_loop_residual"] < 1e-9
    assert np.all(s + res.delta <= upper + 1e-12)


def test_member_actuators_use_dense_fallback():
    geo = planar_truss(2, 3)
    parts = truss_as_lumped(geo, zeta_member=0.005)
    nq = parts["Bk"].shape[0]

    class _Model:
        dofs = [(nd, d) for nd in range(geo.nodes.shape[0]) if nd not in geo.fixed for d in (0, 1)]

    B = member_actuators(_Model, geo.nodes, geo.members, [0, 5])
    G = -0.5 * np.hstack([B.T, B.T])
    s = np.concatenate([parts["k"], parts["d"], parts["m"]])
    prob = {**parts, "B": B, "H": np.eye(2 * nq), "G": G, "lower": 0.5 * s}
    # an active member with rate + position feedback is a spring + damper on that bar: without
    # upper bounds the passive design replaces it (U = 0); upper bounds keep some control
    upper = 1.2 * s
    res = redesign_large(**prob, upper=upper)
    assert res.null["method"] == "dense"
    ref = _reference(prob, upper=upper)
    assert res.null["dim"] == ref.null_dim
    assert 0 < ref.U < ref.U0
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    with pytest.raises(InputError, match="nullspace"):
        redesign_large(**prob, upper=upper, nullspace="structured")


def test_degenerate_start_all_bounds_active():
    """lower = s: every bound is active at the start (a heavily degenerate vertex)."""
    prob = truss_problem(3, 4)
    terms, kinds, s = _terms(prob)
    prob = {**prob, "lower": s.copy()}
    res = redesign_large(**prob)
    ref = _reference(prob)
    assert res.qp["active"] <= res.null["dim"]
    assert np.isfinite(res.qp["stationarity"]) and res.qp["stationarity"] < 1e-9
    assert res.qp["min_multiplier"] >= -1e-9
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert np.all(res.delta >= -1e-12)


def test_deterministic_bits():
    prob = truss_problem(4, 6)
    a = redesign_large(**prob)
    b = redesign_large(**prob)
    assert a.U == b.U
    assert np.array_equal(a.delta, b.delta)
    assert np.array_equal(a.Ga, b.Ga)


def test_bad_input_names_the_argument():
    prob = truss_problem(2, 2)
    with pytest.raises(InputError, match="lower"):
        redesign_large(**{**prob, "lower": prob["lower"][:-1]})
    with pytest.raises(InputError, match="upper"):
        redesign_large(**prob, upper=0.1 * prob["lower"])
    bad = dict(prob)
    bad["k"] = -bad["k"]
    bad["lower"] = -10.0
    with pytest.raises(InputError, match="k: "):
        redesign_large(**bad)
    with pytest.raises(InputError, match="B"):
        redesign_large(
            **{
                **prob,
                "B": np.hstack([prob["B"], prob["B"][:, :1]]),
                "G": np.vstack([prob["G"], prob["G"][:1]]),
            }
        )
    with pytest.raises(InputError, match="G"):
        redesign_large(**{**prob, "G": prob["G"][:, :-1]})
    with pytest.raises(InputError, match="nullspace"):
        redesign_large(**prob, nullspace="qr")
    with pytest.raises(InputError, match="G: the ideal closed loop .* not asymptotically stable"):
        redesign_large(**{**prob, "G": -prob["G"] * 50})  # destabilising positive feedback


def test_repr_and_summary():
    res = redesign_large(**truss_problem(2, 2))
    assert "ScaleResult(optimal" in repr(res)
    assert "null space: structured" in res.summary()
    assert isinstance(pamix.__version__, str)


@pytest.mark.parametrize("size", [(2, 2), (3, 5)])
def test_same_optimum_as_dense_exact_redesign(size):
    """The scale path against pamix.redesign(method="exact") (dense Hadamard assembly + its QP)."""
    prob = truss_problem(*size)
    st = pamix.LumpedStructure(**{k: prob[k] for k in ("Bk", "k", "Bd", "d", "Bm", "m")})
    dense = pamix.redesign(st, B=prob["B"], H=prob["H"], G=prob["G"], lower=prob["lower"])
    res = redesign_large(st, B=prob["B"], H=prob["H"], G=prob["G"], lower=prob["lower"])
    assert abs(res.U0 - dense.U0) <= 1e-10 * dense.U0
    assert abs(res.U - dense.U) <= 1e-9 * dense.U
    assert np.abs(res.delta - dense.delta).max() <= 1e-7 * np.abs(dense.delta).max()


def test_result_parts_and_dispatch():
    prob = truss_problem(3, 5)
    st = pamix.LumpedStructure(**{k: prob[k] for k in ("Bk", "k", "Bd", "d", "Bm", "m")})
    res = redesign_large(st, B=prob["B"], H=prob["H"], G=prob["G"], lower=prob["lower"])
    assert np.array_equal(np.concatenate([res.dk, res.dd, res.dm]), res.delta)
    assert np.allclose(res.structure.K, st.K + prob["Bk"] @ np.diag(res.dk) @ prob["Bk"].T)
    from pamix.scaling import redesign_exact

    small = redesign_exact(st, prob["B"], prob["H"], prob["G"], prob["lower"])
    big = redesign_exact(st, prob["B"], prob["H"], prob["G"], prob["lower"], threshold=10)
    assert isinstance(big, type(res)) and not isinstance(small, type(res))
    assert abs(small.U - big.U) <= 1e-9 * small.U


def test_cli_scaling_writes_csv_json_png(tmp_path, capsys):
    import json

    from pamix.cli import main

    stem = tmp_path / "sc"
    assert main(["scaling", "--sizes", "2x2,3x3,3x5", "--out", str(stem)]) == 0
    data = json.loads((tmp_path / "sc.json").read_text())
    assert len(data["rows"]) == 3 and "lyapunov" in data["exponents_vs_states"]
    assert (tmp_path / "sc.csv").read_text().startswith("bays,stories,n_states")
    assert (tmp_path / "sc.png").stat().st_size > 1000
    assert main(["scaling", "--sizes", "2y2", "--out", str(stem)]) == 2


def test_redesign_dispatches_large_problems_to_the_scale_path() -> None:
    """pamix.redesign(method="exact") above DISPATCH_TERMS takes the O(n²) path, same optimum."""
    from pamix.scaling import DISPATCH_TERMS, ScaleResult

    prob = truss_problem(6, 20)  # 1,280 terms, 560 states
    st = pamix.LumpedStructure(**{k: prob[k] for k in ("Bk", "k", "Bd", "d", "Bm", "m")})
    assert st.values.size >= DISPATCH_TERMS
    args = {"B": prob["B"], "H": prob["H"], "G": prob["G"], "lower": prob["lower"]}
    auto = pamix.redesign(st, **args)
    dense = pamix.redesign(st, **args, solver="dense")
    assert isinstance(auto, ScaleResult) and not isinstance(dense, ScaleResult)
    assert auto.method == "exact-scale" and auto.check()
    assert abs(auto.U - dense.U) <= 1e-9 * dense.U0
    with pytest.raises(pamix.InputError, match="solver"):
        pamix.redesign(st, **args, solver="fast")
    with pytest.raises(pamix.InputError, match="solver"):
        pamix.redesign(st, **args, method="algorithm2", solver="large")
