"""The one pipeline at scale: the structured subspace and matrix-free products against the
dense strategies and the numpy/scipy/Clarabel reference; determinism; the scaling CLI."""

from __future__ import annotations

import numpy as np
import pytest
from reference import qp_matrices, reference_redesign

import pamix
from pamix import InputError
from pamix.generators import member_actuators, planar_truss, truss_as_lumped
from pamix.scaling import truss_problem

pytest.importorskip("scipy")
pytest.importorskip("clarabel")


def _reference(prob, **kw):
    st = prob["model"]
    return reference_redesign(
        st.M,
        st.D,
        st.K,
        prob["B"],
        prob["H"],
        prob["G"],
        st.terms,
        st.kinds,
        st.values,
        prob["lower"],
        **kw,
    )


def _projector(N):
    Q, _ = np.linalg.qr(N)
    return Q @ Q.T


LARGE = {"subspace": "structured", "products": "matrix_free"}
DENSE = {"subspace": "dense", "products": "explicit"}


@pytest.mark.parametrize("size", [(2, 2), (3, 4), (4, 6)])
def test_structured_subspace_matches_dense(size):
    prob = truss_problem(*size)
    a = pamix.redesign(**prob, **LARGE)
    b = pamix.redesign(**prob, **DENSE)
    assert a.subspace == "structured" and b.subspace == "dense"
    assert a.products == "matrix_free" and b.products == "explicit"
    assert a.feasible_dim == b.feasible_dim > 0
    assert a.movable == b.movable
    # same subspace (in the user's variables): the projectors agree
    assert np.abs(_projector(a.basis) - _projector(b.basis)).max() < 1e-8
    assert abs(a.U - b.U) <= 1e-9 * a.U0
    assert np.abs(a.delta - b.delta).max() <= 1e-7 * np.abs(b.delta).max()
    # every basis vector really is feasible: the plain (unscaled) EᵀE of the reference
    st = prob["model"]
    _, _, EtE, _, _ = qp_matrices(
        st.M,
        st.D,
        st.K,
        prob["B"],
        prob["H"],
        prob["G"],
        st.terms,
        st.kinds,
        np.eye(2 * st.n_q),
        np.eye(3),
    )
    Nn = a.basis / np.linalg.norm(a.basis, axis=0)
    assert np.abs(Nn.T @ EtE @ Nn).max() <= 1e-12 * np.abs(EtE).max()


@pytest.mark.parametrize("size", [(2, 2), (3, 5), (5, 8)])
def test_same_optimum_as_reference_pipeline(size):
    prob = truss_problem(*size)
    res = pamix.redesign(**prob, **LARGE)
    ref = _reference(prob)
    assert res.feasible_dim == ref.null_dim
    assert abs(res.U0 - ref.U0) <= 1e-10 * ref.U0
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert np.abs(res.delta - ref.g).max() <= 1e-6 * np.abs(ref.g).max()
    assert np.abs(res.Ga - ref.Ga).max() <= 1e-6 * np.abs(ref.Ga).max()
    assert res.U < res.U0
    c = res.checks
    assert c["passed"] and c["closed_loop_residual"] < 1e-9 and c["power_mismatch"] < 1e-9
    assert c["bound_violation"] <= 1e-12
    assert res.kkt["stationarity"] < 1e-9 and res.kkt["min_multiplier"] >= -1e-9
    assert list(res.timings) == ["ideal_loop", "rows", "subspace", "reduce", "qp", "check"]
    assert res.check()


def test_upper_bounds_and_partial_measurement():
    """H measures only some states (so BB⁺F(I − H⁺H) = 0 binds) and upper bounds are given."""
    prob = truss_problem(3, 3, n_act=2)
    nq = prob["model"].n_q
    act = np.flatnonzero(prob["B"].any(axis=1))
    keep = sorted(set(act) | set(range(0, nq, 3)))
    Hq = np.eye(nq)[keep]
    H = np.block([[Hq, np.zeros_like(Hq)], [np.zeros_like(Hq), Hq]])
    pos = [keep.index(i) for i in act]
    G = np.zeros((2, H.shape[0]))
    for j, p in enumerate(pos):
        G[j, p] = G[j, len(keep) + p] = -0.5
    prob = {**prob, "H": H, "G": G}
    s = prob["model"].values
    upper = 1.3 * s
    res = pamix.redesign(**prob, upper=upper, **LARGE)
    ref = _reference(prob, upper=upper)
    dense = pamix.redesign(**prob, upper=upper, **DENSE)
    assert res.feasible_dim == ref.null_dim == dense.feasible_dim
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert abs(res.U - dense.U) <= 1e-9 * dense.U
    assert res.checks["closed_loop_residual"] < 1e-9
    assert np.all(s + res.delta <= upper * (1 + 1e-12))


def test_member_actuators_use_dense_subspace():
    geo = planar_truss(2, 3)
    parts = truss_as_lumped(geo, zeta_member=0.005)
    nq = parts["Bk"].shape[0]

    class _Model:
        dofs = [(nd, d) for nd in range(geo.nodes.shape[0]) if nd not in geo.fixed for d in (0, 1)]

    B = member_actuators(_Model, geo.nodes, geo.members, [0, 5])
    G = -0.5 * np.hstack([B.T, B.T])
    st = pamix.LumpedStructure(**parts)
    s = st.values
    prob = {"model": st, "B": B, "H": np.eye(2 * nq), "G": G, "lower": 0.5 * s}
    # an active member with rate + position feedback is a spring + damper on that bar: without
    # upper bounds the passive design replaces it (U = 0); upper bounds keep some control
    upper = 1.2 * s
    res = pamix.redesign(**prob, upper=upper, products="matrix_free")
    assert res.subspace == "dense"
    ref = _reference(prob, upper=upper)
    assert res.feasible_dim == ref.null_dim
    assert 0 < ref.U < ref.U0
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    with pytest.raises(InputError, match="subspace"):
        pamix.redesign(**prob, upper=upper, subspace="structured")


def test_degenerate_start_all_bounds_active():
    """lower = s: every bound is active at the start (a heavily degenerate vertex)."""
    prob = truss_problem(3, 4)
    s = prob["model"].values
    prob = {**prob, "lower": s.copy()}
    res = pamix.redesign(**prob, **LARGE)
    ref = _reference(prob)
    assert np.isfinite(res.kkt["stationarity"]) and res.kkt["stationarity"] < 1e-9
    assert res.kkt["min_multiplier"] >= -1e-9
    assert abs(res.U - ref.U) <= 1e-7 * ref.U
    assert np.all(res.delta >= -1e-12 * np.abs(s).max())


def test_deterministic_bits():
    prob = truss_problem(4, 6)
    a = pamix.redesign(**prob, **LARGE)
    b = pamix.redesign(**prob, **LARGE)
    assert a.U == b.U
    assert np.array_equal(a.delta, b.delta)
    assert np.array_equal(a.Ga, b.Ga)


def test_bad_input_names_the_argument():
    prob = truss_problem(2, 2)
    with pytest.raises(InputError, match="lower"):
        pamix.redesign(**{**prob, "lower": prob["lower"][:-1]})
    with pytest.raises(InputError, match="lower"):
        pamix.redesign(**prob, upper=0.1 * prob["lower"])
    with pytest.raises(InputError, match="B"):
        pamix.redesign(
            **{
                **prob,
                "B": np.hstack([prob["B"], prob["B"][:, :1]]),
                "G": np.vstack([prob["G"], prob["G"][:1]]),
            }
        )
    with pytest.raises(InputError, match="G"):
        pamix.redesign(**{**prob, "G": prob["G"][:, :-1]})
    with pytest.raises(InputError, match="subspace"):
        pamix.redesign(**prob, subspace="qr")
    with pytest.raises(InputError, match="products"):
        pamix.redesign(**prob, products="sparse")
    with pytest.raises(InputError, match="products"):
        pamix.redesign(**prob, method="algorithm2", products="matrix_free")
    with pytest.raises(InputError, match="G: the ideal closed loop .* not asymptotically stable"):
        pamix.redesign(**{**prob, "G": -prob["G"] * 50})  # destabilising positive feedback


def test_small_and_large_dispatch_return_the_same_class_and_optimum() -> None:
    """Above the dispatch threshold "auto" takes the structured/matrix-free strategies."""
    prob = truss_problem(6, 20)  # 1,280 terms, 560 states
    assert prob["model"].values.size >= pamix.redesign_defaults()["dispatch_terms"]
    auto = pamix.redesign(**prob)
    dense = pamix.redesign(**prob, **DENSE)
    assert type(auto) is type(dense) is pamix.RedesignResult
    assert (auto.subspace, auto.products) == ("structured", "matrix_free")
    assert set(vars(auto)) == set(vars(dense))
    assert auto.check() and dense.check()
    assert auto.P is None and dense.P is not None
    assert abs(auto.U - dense.U) <= 1e-9 * dense.U0
    assert auto.movable == dense.movable and auto.feasible_dim == dense.feasible_dim


def test_cli_scaling_writes_csv_json_png(tmp_path, capsys):
    import json

    from pamix.cli import main

    stem = tmp_path / "sc"
    assert main(["scaling", "--sizes", "2x2,3x3,3x5", "--out", str(stem)]) == 0
    data = json.loads((tmp_path / "sc.json").read_text())
    assert len(data["rows"]) == 3 and "ideal_loop" in data["exponents_vs_states"]
    assert (tmp_path / "sc.csv").read_text().startswith("bays,stories,n_states")
    assert (tmp_path / "sc.png").stat().st_size > 1000
    assert main(["scaling", "--sizes", "2y2", "--out", str(stem)]) == 2


def test_cli_scaling_space_truss_memory_per_phase(tmp_path, capsys):
    """The FE space-truss family: per-phase resident memory, the memory exponent, and
    sizes given as cell counts (a planar size is refused for it)."""
    import json

    from pamix.cli import main

    stem = tmp_path / "st"
    assert (
        main(
            ["scaling", "--model", "space-truss", "--sizes", "2,3,4", "--gemm", "--out", str(stem)]
        )
        == 0
    )
    data = json.loads((tmp_path / "st.json").read_text())
    rows = data["rows"]
    assert [r["cells"] for r in rows] == [2, 3, 4]
    assert [r["n_states"] for r in rows] == [108, 162, 216]
    for r in rows:
        assert r["closed_loop_residual"] <= 1e-9 and r["U"] < r["U0"]
        peaks = [r[f"{p}_mib"] for p in ("ideal_loop", "rows", "subspace", "reduce", "qp", "check")]
        assert all(np.isfinite(peaks)) and min(peaks) > 0
        assert max(peaks) >= r["before_mib"] - 64  # samples of the same process, in MiB
        assert r["gemm_s"] > 0 and r["total_per_gemm"] > 0
    assert np.isfinite(data["memory_exponent_vs_states"])
    assert "states" in capsys.readouterr().out
    assert main(["scaling", "--model", "space-truss", "--sizes", "2x2", "--out", str(stem)]) == 2


def test_memory_sampler_windows():
    from pamix.studies.scaling import MemorySampler

    with MemorySampler(0.005) as mem:
        # 69 MiB, touched: above glibc's largest mmap threshold (32 MiB), so it is fresh
        # memory whatever the process freed before
        big = np.ones((3000, 3000))
        import time

        time.sleep(0.05)
        del big
        time.sleep(0.05)
    assert mem.peak() >= mem.samples[0][1] + 50
    peaks = mem.peaks([("a", 0.05), ("b", 0.05)])
    assert set(peaks) == {"a", "b"} and peaks["a"] >= peaks["b"] - 1
    with pytest.raises(InputError, match="interval"):
        MemorySampler(0)
