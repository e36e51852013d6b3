"""Dynamic output-feedback controllers: the augmented loop (q, q', xc) kept by new (Cc', Dc'),
checked against an independent numpy/scipy/Clarabel implementation built from the
closed-loop identity (tests/reference.py), static controllers unchanged, unit independence,
pamix.control.lqg against scipy's Riccati solvers, and the argument checks."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from reference import augmented_loop_matrix, reference_redesign_controller
from scipy import signal

import pamix
import pamix.fem as fem
from pamix.control import Controller, lqg, state_space
from pamix.examples import paper_example
from pamix.generators import planar_truss, point_actuators

sys.path.insert(0, str(Path(__file__).parent / "data"))
import make_static_baseline  # noqa: E402


def frame_loop_error(res: pamix.RedesignResult) -> float:
    """max over the acceleration rows and controller rows of the relative change of the
    augmented loop, rebuilt here from the equations of motion, in the frame q̃ = S q,
    t̃ = ω t, each controller state by its RMS in the ideal loop."""
    inp = res.inputs
    M2, D2, K2 = res._redesigned_matrices()
    H = inp.sensors()
    c0, c1 = res.ideal_controller, res.controller
    A0 = augmented_loop_matrix(inp.M, inp.D, inp.K, inp.B, H, *c0)
    A1 = augmented_loop_matrix(M2, D2, K2, inp.B, H, *c1)
    nq = inp.M.shape[0]
    S = np.sqrt(np.diag(inp.M))
    w = np.sqrt(np.linalg.norm(S[:, None] * A0[nq : 2 * nq, :nq] / S[None, :]) / np.sqrt(nq))
    xc = np.sqrt(np.diag(res.X)[2 * nq :])
    t = np.concatenate([S, S / w, np.mean(S * np.sqrt(np.diag(res.X)[:nq])) / xc])
    d0 = t[:, None] * A0 / t[None, :]
    d1 = t[:, None] * A1 / t[None, :]
    errs = []
    for r, c in (
        (slice(nq, 2 * nq), slice(0, nq)),
        (slice(nq, 2 * nq), slice(nq, 2 * nq)),
        (slice(nq, 2 * nq), slice(2 * nq, None)),
        (slice(2 * nq, None), slice(None)),
    ):
        n0 = np.linalg.norm(d0[r, c])
        errs.append(np.linalg.norm(d1[r, c] - d0[r, c]) / (n0 if n0 > 0 else 1.0))
    return float(max(errs))


# --------------------------------------------------------------------------------------
# the paper's Example 1 with an LQG controller
# --------------------------------------------------------------------------------------


def example1_lqg(sensors: str) -> tuple:
    ex = paper_example(1)
    st = ex.structure
    A, Bs = state_space(st.M, st.D, st.K, ex.B)
    n = A.shape[0]
    if sensors == "positions":
        H = np.hstack([np.eye(3), np.zeros((3, 3))])
    else:
        H = np.eye(6)
    C = lqg(A, Bs, H, np.eye(n), np.eye(2), Bs @ Bs.T + 0.1 * np.eye(n), 0.01 * np.eye(len(H)))
    return ex, st, H, C


@pytest.mark.parametrize("sensors", ["positions", "full state"])
def test_example1_lqg_matches_the_reference(sensors: str) -> None:
    ex, st, H, C = example1_lqg(sensors)
    res = pamix.redesign(st, B=ex.B, H=H, controller=C, lower=ex.lower)
    ref = reference_redesign_controller(
        st.M, st.D, st.K, ex.B, H, tuple(C), st.terms, st.kinds, st.values, ex.lower
    )
    assert res.converged and res.checks["passed"] and res.check()
    assert res.lyapunov == "observer form"
    assert res.feasible_dim == ref.null_dim > 0
    assert abs(res.U0 - ref.U0) <= 1e-12 * ref.U0
    assert abs(res.U - ref.U) <= 1e-9 * ref.U0
    assert 0.5 < res.reduction < 1.0
    scale = np.abs(st.values).max()
    assert np.abs(res.delta - ref.g).max() <= 1e-8 * scale
    # the new controller: Ac, Bc unchanged; Cc', Dc' those of the reference
    new = res.controller
    assert np.array_equal(new.A, C.A) and np.array_equal(new.B, C.B)
    gs = np.abs(np.hstack([C.C, C.D])).max()
    assert np.abs(new.C - ref.Cc).max() <= 1e-8 * gs
    assert np.abs(new.D - ref.Dc).max() <= 1e-8 * gs
    assert np.array_equal(res.Ga, new.D)
    assert np.abs(res.X - ref.X).max() <= 1e-10 * np.abs(ref.X).max()
    # the redesigned augmented loop equals the ideal one, rebuilt independently
    assert frame_loop_error(res) <= 1e-9
    # the reference's own answer keeps it too (the oracle checks itself)
    v = st.values + ref.g
    nk, nd, _ = st.sizes
    M2 = (st.Bm * v[nk + nd :]) @ st.Bm.T
    D2 = (st.Bd * v[nk : nk + nd]) @ st.Bd.T
    K2 = (st.Bk * v[:nk]) @ st.Bk.T
    A0 = augmented_loop_matrix(st.M, st.D, st.K, ex.B, H, *C)
    A1 = augmented_loop_matrix(M2, D2, K2, ex.B, H, C.A, C.B, ref.Cc, ref.Dc)
    assert np.linalg.norm(A1 - A0) <= 1e-9 * np.linalg.norm(A0)


def test_example1_measuring_positions_only_keeps_only_the_uniform_scalings() -> None:
    """Without velocity sensors no damping change can be passed to the controller, so only
    changes that scale M, D, K together are feasible: the full-state loop keeps more."""
    ex, st, H, C = example1_lqg("positions")
    res = pamix.redesign(st, B=ex.B, H=H, controller=C, lower=ex.lower)
    full = pamix.redesign(
        st, B=ex.B, H=np.eye(6), controller=example1_lqg("full")[3], lower=ex.lower
    )
    assert res.feasible_dim < full.feasible_dim
    assert full.reduction > res.reduction


def test_controller_forms_agree() -> None:
    """A tuple, a scipy.signal.StateSpace, pamix's Controller and a duck-typed
    python-control-like object give the same answer."""
    ex, st, H, C = example1_lqg("positions")
    kw = dict(B=ex.B, H=H, lower=ex.lower)
    base = pamix.redesign(st, controller=C, **kw)

    class Duck:
        def __init__(self, c: Controller) -> None:
            self.A, self.B, self.C, self.D = c
            self.dt = 0

    for form in ((C.A, C.B, C.C, C.D), signal.StateSpace(*C), Duck(C), list(C)):
        r = pamix.redesign(st, controller=form, **kw)
        assert r.U == base.U and np.array_equal(r.delta, base.delta)
    # a general controller (not an observer: Ac perturbed) takes the general solve
    g = pamix.redesign(st, controller=(C.A - 0.01 * np.eye(6), C.B, C.C, C.D), **kw)
    assert g.lyapunov == "general" and g.check()


def test_controller_statespace_round_trip() -> None:
    ex, st, H, C = example1_lqg("full")
    res = pamix.redesign(st, B=ex.B, H=H, controller=C, lower=ex.lower)
    ss = res.controller.to_statespace()
    for name in "ABCD":
        assert np.allclose(np.asarray(getattr(ss, name)), getattr(res.controller, name))
    Ac, Bc, Cc, Dc = res.controller
    assert Ac.shape == (6, 6) and Cc.shape == (2, 6) and Dc.shape == (2, 6)
    e = res.effort()
    assert e["U0_measurements"] == 0.0 and e["U0_states"] == pytest.approx(res.U0, rel=1e-10)


# --------------------------------------------------------------------------------------
# an SI finite-element truss: displacement and velocity sensors at four DOFs, LQG
# --------------------------------------------------------------------------------------


def si_truss(length: float = 1.0, mass: float = 1.0) -> tuple:
    """A 4-storey aluminium truss tower (massless members, 50 kg at each joint) in units
    where 1 m = 1/length, 1 kg = 1/mass; actuators and displacement + velocity sensors at
    the x and y DOFs of the two first-floor joints; an LQG controller designed for the same
    physical weights in those units."""
    geo = planar_truss(1, 4)
    L, Mf = 1.0 / length, 1.0 / mass
    E = 70e9 * length / mass
    t = fem.Truss(
        geo.nodes * L,
        geo.members,
        E=E,
        rho=0.0,
        A=1e-4 * L**2,
        fixed=geo.fixed,
        node_masses={i: 50.0 * Mf for i in range(2, len(geo.nodes))},
    )
    D = t.damping(0.02, modes=(0, -1))
    places = [(2, 0), (2, 1), (3, 0), (3, 1)]
    B = point_actuators(t, places)
    nq = t.n_dofs
    H = np.block([[B.T, np.zeros_like(B.T)], [np.zeros_like(B.T), B.T]])
    A, Bs = state_space(t.M, D, t.K, B)
    n = 2 * nq
    # physical weights (energy, forces, noise) expressed in these units
    Q = sla.block_diag(t.K, t.M)
    R = 1e-6 * np.eye(4) * L  # J/N² → (N·length unit)/N²
    Bw = np.vstack([np.zeros((nq, nq)), np.linalg.inv(t.M)])
    W = 1e2 * Bw @ Bw.T  # force noise, N² s
    V = np.diag([(1e-6 * L) ** 2] * 4 + [(1e-4 * L) ** 2] * 4)
    C = lqg(A, Bs, H, Q, R, W, V)
    assert C.n_states == n
    return t, D, B, H, C


def _redesign_truss(t, D, B, H, C, **kw) -> pamix.RedesignResult:  # noqa: ANN001
    return pamix.redesign(
        t, B=B, H=H, controller=C, D=D, variables="area", lower=0.5 * t.A, upper=2.0 * t.A, **kw
    )


def test_si_truss_lqg_matches_the_reference() -> None:
    t, D, B, H, C = si_truss()
    res = _redesign_truss(t, D, B, H, C)
    sp = t.design_space(D=D, variables="area")
    ref = reference_redesign_controller(
        sp.M,
        sp.D,
        sp.K,
        B,
        H,
        tuple(C),
        sp.terms,
        sp.kinds,
        sp.s,
        0.5 * t.A,
        2.0 * t.A,
        T=np.asarray(sp.T.toarray() if hasattr(sp.T, "toarray") else sp.T),
    )
    assert res.converged and res.check()
    # the five members joining the sensed first-floor joints to the ground and each other
    assert res.feasible_dim == ref.null_dim == 5
    assert sorted(res.movable) == ["A1", "A2", "A3", "A4", "A5"]
    assert abs(res.U0 - ref.U0) <= 1e-9 * ref.U0
    assert abs(res.U - ref.U) <= 1e-8 * ref.U0
    assert 0.0 < res.reduction < 1.0
    assert np.abs(res.delta - ref.g).max() <= 1e-6 * t.A.max()
    assert frame_loop_error(res) <= 1e-9


def test_si_truss_lqg_is_unit_independent() -> None:
    """The same physical truss and LQG controller in mm-t-s: the same feasible members,
    the same reduction and the same physical area changes."""
    si = _redesign_truss(*si_truss())
    t, D, B, H, C = si_truss(length=1e-3, mass=1e3)
    mm = _redesign_truss(t, D, B, H, C)
    assert mm.feasible_dim == si.feasible_dim and mm.movable == si.movable
    assert abs(mm.reduction - si.reduction) <= 1e-8
    assert np.allclose(mm.delta * 1e-6, si.delta, rtol=1e-7, atol=1e-12 * 1e-4)
    assert mm.check() and frame_loop_error(mm) <= 1e-9


@pytest.mark.parametrize("tau", [1e-4, 1e4])
def test_controller_realisation_does_not_matter(tau: float) -> None:
    """A diagonal change of the controller's state coordinates (xc → τ xc) gives the same
    redesign: the frame scales the controller states by their own coupling."""
    t, D, B, H, C = si_truss()
    base = _redesign_truss(t, D, B, H, C)
    T = np.diag(tau ** np.linspace(-1, 1, C.n_states))
    Ti = np.linalg.inv(T)
    r = _redesign_truss(t, D, B, H, (T @ C.A @ Ti, T @ C.B, C.C @ Ti, C.D))
    # the LQG loop is solved in observer form, the rescaled one by the general solve
    assert (base.lyapunov, r.lyapunov) == ("observer form", "general")
    assert np.abs(r.X[:32, :32] - base.X[:32, :32]).max() <= 1e-9 * np.abs(base.X[:32, :32]).max()
    assert r.feasible_dim == base.feasible_dim
    assert abs(r.reduction - base.reduction) <= 1e-8
    assert np.allclose(r.delta, base.delta, rtol=1e-7, atol=1e-9 * t.A.max())


def test_structured_and_dense_strategies_agree_with_a_controller() -> None:
    t, D, B, H, C = si_truss()
    a = _redesign_truss(t, D, B, H, C, subspace="dense", products="explicit")
    b = _redesign_truss(t, D, B, H, C, subspace="structured", products="matrix_free")
    assert a.feasible_dim == b.feasible_dim
    assert abs(a.U - b.U) <= 1e-9 * a.U0
    assert b.check()


# --------------------------------------------------------------------------------------
# static controllers: exactly today's numbers
# --------------------------------------------------------------------------------------

BASELINE = json.loads((Path(__file__).parent / "data" / "static_baseline.json").read_text())


@pytest.mark.parametrize("name", sorted(BASELINE))
def test_static_redesigns_reproduce_the_recorded_numbers(name: str) -> None:
    case = make_static_baseline.cases()[name]
    r = make_static_baseline.run(case)
    b = BASELINE[name]
    U0, U = float(b["U0"]), float(b["U"])
    d = np.array([float(x) for x in b["delta"]])
    Ga = np.array([[float(x) for x in row] for row in b["Ga"]])
    assert abs(r.U0 - U0) <= 1e-12 * U0 and abs(r.U - U) <= 1e-12 * U0
    assert np.abs(r.delta - d).max() <= 1e-12 * max(np.abs(d).max(), np.abs(r.s).max())
    assert np.abs(r.Ga - Ga).max() <= 1e-12 * np.abs(Ga).max()


@pytest.mark.parametrize("method", ["exact", "algorithm1", "algorithm2"])
def test_a_controller_without_states_is_the_static_gain_bit_for_bit(method: str) -> None:
    ex = paper_example(2)
    st = ex.structure
    kw = dict(B=ex.B, H=ex.H, lower=ex.lower, method=method)
    g = pamix.redesign(st, G=ex.G, **kw)
    empty = (np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((2, 0)), ex.G)
    c = pamix.redesign(st, controller=empty, **kw)
    assert c.U == g.U and c.U0 == g.U0
    assert np.array_equal(c.delta, g.delta) and np.array_equal(c.Ga, g.Ga)
    assert c.controller.n_states == 0 and np.array_equal(c.controller.D, g.Ga)
    assert g.controller.n_states == 0 and np.array_equal(g.controller.D, g.Ga)


# --------------------------------------------------------------------------------------
# pamix.control.lqg
# --------------------------------------------------------------------------------------


def test_lqg_gains_match_scipy_riccati() -> None:
    ex = paper_example(1)
    st = ex.structure
    A, Bs = state_space(st.M, st.D, st.K, ex.B)
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    Q, R = np.diag([1.0, 2, 3, 4, 5, 6]), np.diag([1.0, 0.5])
    W, V = Bs @ Bs.T + 0.1 * np.eye(6), np.diag([0.01, 0.02, 0.03])
    c = lqg(A, Bs, C, Q, R, W, V)
    P = sla.solve_continuous_are(A, Bs, Q, R)
    S = sla.solve_continuous_are(A.T, C.T, W, V)
    K = np.linalg.solve(R, Bs.T @ P)
    L = S @ C.T @ np.linalg.inv(V)
    assert np.allclose(c.K, K, rtol=1e-9, atol=1e-12) and np.allclose(c.L, L, rtol=1e-9, atol=1e-12)
    assert np.allclose(c.A, A - Bs @ K - L @ C, rtol=1e-9, atol=1e-12)
    assert np.array_equal(c.B, c.L) and np.array_equal(c.C, -c.K) and not c.D.any()
    # the separation principle: the loop's poles are those of A − BK and A − LC
    Axi = np.block([[A + Bs @ c.D @ C, Bs @ c.C], [c.B @ C, c.A]])
    got = np.sort_complex(np.linalg.eigvals(Axi))
    want = np.sort_complex(
        np.concatenate([np.linalg.eigvals(A - Bs @ K), np.linalg.eigvals(A - L @ C)])
    )
    assert np.allclose(got, want, rtol=1e-7, atol=1e-9)


def test_lqg_from_a_model_and_with_feedthrough() -> None:
    t, D, B, H, _ = si_truss()
    t.D = D
    nq = t.n_dofs
    n = 2 * nq
    c = lqg(t, B, H, np.eye(n), np.eye(4), np.eye(n), np.eye(8))
    A, Bs = state_space(t.M, D, t.K, B)
    c2 = lqg(A, Bs, H, np.eye(n), np.eye(4), np.eye(n), np.eye(8))
    assert np.allclose(c.A, c2.A, rtol=1e-12, atol=0)
    Dp = 0.1 * np.ones((8, 4))
    c3 = lqg(A, Bs, H, np.eye(n), np.eye(4), np.eye(n), np.eye(8), D=Dp)
    assert np.allclose(c3.A, c2.A + c2.L @ Dp @ c2.K)


def test_lqg_bad_input() -> None:
    A = np.array([[0.0, 1.0], [-1.0, -0.1]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    good = dict(Q=np.eye(2), R=np.eye(1), W=np.eye(2), V=np.eye(1))
    with pytest.raises(pamix.InputError, match="V: must be positive definite"):
        lqg(A, B, C, **{**good, "V": np.zeros((1, 1))})
    with pytest.raises(pamix.InputError, match="C: expected shape"):
        lqg(A, B, np.ones((1, 3)), **good)
    with pytest.raises(pamix.InputError, match="W"):
        lqg(A, B, C, **{**good, "W": np.array([[1.0, np.nan], [0, 1]])})


# --------------------------------------------------------------------------------------
# argument checks
# --------------------------------------------------------------------------------------


def test_controller_argument_errors() -> None:
    ex, st, H, C = example1_lqg("positions")
    kw = dict(B=ex.B, H=H, lower=ex.lower)
    with pytest.raises(pamix.InputError, match="controller: give either G"):
        pamix.redesign(st, G=C.D, controller=C, **kw)
    with pytest.raises(pamix.InputError, match=r"controller B \(Bc\): expected shape"):
        pamix.redesign(st, controller=(C.A, C.B[:, :2], C.C, C.D), **kw)
    with pytest.raises(pamix.InputError, match=r"controller D \(Dc\): expected shape"):
        pamix.redesign(st, controller=(C.A, C.B, C.C, np.zeros((2, 6))), **kw)
    with pytest.raises(pamix.InputError, match=r"controller A \(Ac\).*not finite"):
        bad = C.A.copy()
        bad[0, 0] = np.nan
        pamix.redesign(st, controller=(bad, C.B, C.C, C.D), **kw)
    with pytest.raises(pamix.InputError, match="four matrices"):
        pamix.redesign(st, controller=(C.A, C.B, C.C), **kw)
    with pytest.raises(pamix.InputError, match="discrete-time"):
        pamix.redesign(st, controller=signal.StateSpace(*C, dt=0.01), **kw)
    with pytest.raises(pamix.InputError, match="expected .Ac, Bc, Cc, Dc."):
        pamix.redesign(st, controller="lqg", **kw)
    # an unstable augmented loop names the controller
    with pytest.raises(pamix.InputError, match="controller: the augmented closed loop"):
        pamix.redesign(st, controller=(C.A + 10 * np.eye(6), C.B, C.C, C.D), **kw)
    with pytest.raises(pamix.InputError, match="X0: expected shape"):
        pamix.redesign(st, controller=C, X0=np.eye(7), **kw)


def test_x0_over_the_whole_loop() -> None:
    ex, st, H, C = example1_lqg("positions")
    kw = dict(B=ex.B, H=H, lower=ex.lower, controller=C)
    base = pamix.redesign(st, **kw)
    W = np.vstack([np.zeros((3, 3)), np.linalg.inv(st.M)])
    X0 = W @ W.T
    same = pamix.redesign(st, X0=X0, **kw)
    assert abs(same.U - base.U) <= 1e-12 * base.U0
    big = np.zeros((12, 12))
    big[:6, :6] = X0
    big[6:, 6:] = 0.01 * np.eye(6)
    r = pamix.redesign(st, X0=big, **kw)
    assert r.U0 > base.U0 and r.check()


def test_reuse_and_save_with_a_controller(tmp_path: Path) -> None:
    ex, st, H, C = example1_lqg("full")
    kw = dict(B=ex.B, H=H, controller=C)
    a = pamix.redesign(st, lower=ex.lower, **kw)
    b = pamix.redesign(st, lower=0.5 * ex.lower, reuse=a, **kw)
    assert b.check()
    with pytest.raises(pamix.InputError, match="reuse"):
        pamix.redesign(
            st, lower=ex.lower, reuse=a, B=ex.B, H=H, controller=(C.A, C.B, 2 * C.C, C.D)
        )
    path = tmp_path / "r.json"
    a.save(path)
    back = pamix.load_result(path)
    assert back.U == a.U and np.array_equal(back.controller.C, a.controller.C)
    assert back.check()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert "U0" in a.effort()


# --------------------------------------------------------------------------------------
# model files and the command line
# --------------------------------------------------------------------------------------

_EX1_HEAD = """
format = "pamix-model/1"
title = "Example 1 with a dynamic controller"
[structure]
type = "lumped"
Bk = [[1.0, 0.0, 0.0, 1.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0, 0.0, -1.0], [0.0, 0.0, 1.0, 0.0, 1.0, 1.0]]
k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0]
Bd = "Bk"
d = [0.42, 0.22, 1.04, 0.01, 0.03, 0.01]
Bm = "identity"
m = [4.0, 2.0, 10.0]
[actuators]
coordinates = [1, 2]
[sensors]
H = [[1.0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0]]
[bounds]
lower = { m3 = 5.0 }
"""


def test_model_file_lqg_and_statespace(tmp_path: Path) -> None:
    ex, st, H, C = example1_lqg("positions")
    text = (
        _EX1_HEAD
        + """
[controller]
type = "lqg"
Q = "identity"
R = 1.0
W = "forces"
V = 0.01
"""
    )
    kw = pamix.modelfile.loads(text, "lqg.toml").kwargs
    assert "G" not in kw and kw["controller"].n_states == 6
    res = pamix.redesign(**kw)
    assert res.check() and res.controller.n_states == 6
    # the same controller as a file of matrices
    np.save(tmp_path / "Ac.npy", C.A)
    np.savez(tmp_path / "ctrl.npz", Bc=C.B, Cc=C.C)
    ss = (
        _EX1_HEAD
        + """
[controller]
type = "statespace"
Ac = { file = "Ac.npy" }
Bc = { file = "ctrl.npz", key = "Bc" }
Cc = { file = "ctrl.npz", key = "Cc" }
"""
    )
    (tmp_path / "ss.toml").write_text(ss)
    kw2 = pamix.modelfile.load(tmp_path / "ss.toml")
    r2 = pamix.redesign(**kw2)
    r1 = pamix.redesign(st, B=ex.B, H=H, controller=C, lower=ex.lower)
    assert r2.U == r1.U and np.array_equal(r2.delta, r1.delta)
    bad = ss.replace('Ac = { file = "Ac.npy" }', "Ac = [[1.0, 2.0]]")
    with pytest.raises(pamix.InputError, match=r"\[controller\]"):
        pamix.modelfile.loads(bad, "bad.toml", base=tmp_path)
    with pytest.raises(pamix.InputError, match="V"):
        pamix.modelfile.loads(text.replace("V = 0.01", ""), "noV.toml")


def test_cli_prints_the_controller_states_effort(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from pamix.cli import main

    text = (
        _EX1_HEAD
        + """
[controller]
type = "lqg"
V = 0.01
"""
    )
    p = tmp_path / "lqg.toml"
    p.write_text(text)
    assert main(["redesign", str(p), "--plot", str(tmp_path / "r.png")]) == 0
    out = capsys.readouterr().out
    assert "controller: 6 states" in out and "states" in out and "measurements" in out
    assert (tmp_path / "r.png").exists()
    assert main(["redesign", str(p), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["controller"]["states"] == 6
    assert doc["controller"]["U0_states"] == pytest.approx(doc["U0"], rel=1e-9)
