"""Design constraints (``constraints=``, ``groups=``): each answer against the independent
numpy/scipy/Clarabel implementation of the closed-loop identity (tests/reference.py, the
constraint rows built here from the geometry, not from pamix), constraints honoured,
multipliers = the sensitivity of U, unconstrained answers unchanged, units."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from reference import reference_redesign, reference_redesign_controller
from test_units import UNITS, tower

import pamix
from pamix import example4 as e4
from pamix.examples import paper_example
from pamix.generators import fe_tower_problem

TOL = 1e-9  # constraints honoured: relative to max(|bound|, ‖a_i ∘ σ‖)


def _lumped_ref(ex: object, lower: np.ndarray, **kw: object) -> object:
    st = ex.structure  # type: ignore[attr-defined]
    return reference_redesign(
        st.M,
        st.D,
        st.K,
        ex.B,
        ex.H,
        ex.G,
        st.terms,
        st.kinds,
        st.values,
        lower,  # type: ignore[attr-defined]
        **kw,
    )


def _member_masses_per_depth(f: pamix.fem.Frame2D) -> np.ndarray:
    """ρ L A / b per member from the node coordinates (independent of pamix's row)."""
    n = np.asarray(f.nodes, dtype=float)
    m = np.asarray(f.members)
    L = np.linalg.norm(n[m[:, 1]] - n[m[:, 0]], axis=1)
    A = np.broadcast_to(np.asarray(f.A, dtype=float), L.shape)
    b = np.sqrt(12.0 * np.asarray(f.I, dtype=float) / A)
    return e4.RHO * L * A / b


def _honoured(res: pamix.RedesignResult, A: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    v = np.atleast_2d(A) @ res.delta
    rho = np.linalg.norm(np.atleast_2d(A) * res.scales["var"], axis=1)
    for i in range(v.size):
        if np.isfinite(lo[i]):
            assert v[i] >= lo[i] - TOL * max(abs(lo[i]), rho[i]), (i, v[i], lo[i])
        if np.isfinite(hi[i]):
            assert v[i] <= hi[i] + TOL * max(abs(hi[i]), rho[i]), (i, v[i], hi[i])


def _agree(res: pamix.RedesignResult, ref: object, rel: float = 1e-6) -> None:
    g = ref.g  # type: ignore[attr-defined]
    assert abs(res.U - ref.U) <= 1e-7 * res.U0, (res.U, ref.U)  # type: ignore[attr-defined]
    assert res.U <= ref.U * (1 + 1e-9) + 1e-15  # type: ignore[attr-defined]
    assert np.max(np.abs(res.delta - g)) <= rel * max(np.max(np.abs(g)), 1e-300)


def _certified(res: pamix.RedesignResult) -> None:
    k = res.kkt
    assert res.status is pamix.Status.OPTIMAL
    assert k["stationarity"] < 1e-9 and k["complementarity"] < 1e-9
    assert k["min_multiplier"] >= 0.0 and k["constraint_violation"] <= TOL
    assert res.check()


# ---------------------------------------------------------------------------------------
# lumped: the paper's Example 2 under a mass budget, linear rows and groups
# ---------------------------------------------------------------------------------------


def _lumped(ex: Any, **kw: Any) -> pamix.RedesignResult:
    """``pamix.redesign`` of a paper example's lumped structure with its B, H, G and bounds."""
    return pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, **kw)


def _check_item(res: pamix.RedesignResult, name: str) -> bool:
    """Whether the item ``name`` of ``res.check()`` passed (its warnings silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = res.check(raise_on_failure=False)
    return dict((n, ok) for n, ok, _ in rep.items)[name]


@pytest.mark.parametrize("budget", [0.1, 0.05, 0.0])
def test_mass_budget_lumped_against_reference(budget: float) -> None:
    ex = paper_example(2)
    res = _lumped(
        ex,
        constraints=[pamix.constraints.mass(upper=budget)],
    )
    row = np.r_[np.zeros(12), np.ones(3)]  # Σ Δm over the three masses
    ref = _lumped_ref(ex, ex.lower, A_lin=row[None, :], lin_upper=np.array([budget]))
    _agree(res, ref)
    _honoured(res, row, np.array([-np.inf]), np.array([budget]))
    assert float(res.dm.sum()) == pytest.approx(budget, abs=1e-12)  # it binds
    assert res.kkt["lambda_constraint_upper"][0] > 0
    _certified(res)


def test_linear_rows_and_equalities_lumped_against_reference() -> None:
    ex = paper_example(1)
    nv = 15
    A = np.zeros((3, nv))
    A[0, 0], A[0, 1] = 1.0, 1.0  # Δk1 + Δk2 >= -1.0 (an inequality)
    A[1, 12], A[1, 13] = 1.0, -2.0  # Δm1 − 2Δm2 = 0.3 (an equality, right side ≠ 0)
    A[2, 2] = 1.0  # −0.5 <= Δk3 <= 0.5
    lo, hi = np.array([-1.0, 0.3, -0.5]), np.array([np.inf, 0.3, 0.5])
    res = _lumped(
        ex,
        constraints=[pamix.constraints.linear(A, lower=lo, upper=hi, name="rows")],
    )
    ref = _lumped_ref(ex, ex.lower, A_lin=A, lin_lower=lo, lin_upper=hi)
    _agree(res, ref)
    _honoured(res, A, lo, hi)
    assert res.dm[0] - 2 * res.dm[1] == pytest.approx(0.3, abs=1e-12)
    _certified(res)


def test_groups_lumped_against_reference() -> None:
    ex = paper_example(2)
    res = _lumped(
        ex,
        groups=[["k1", "k2"], ["k2", "k4"], ["d2", "d3"]],
    )
    idx = {n: i for i, n in enumerate(res.names)}
    A = np.zeros((3, 15))
    for r, (a, b) in enumerate([("k1", "k2"), ("k1", "k4"), ("d2", "d3")]):
        A[r, idx[a]], A[r, idx[b]] = 1.0, -1.0
    z = np.zeros(3)
    ref = _lumped_ref(ex, ex.lower, A_lin=A, lin_lower=z, lin_upper=z)
    _agree(res, ref)
    assert res.dk[0] == pytest.approx(res.dk[1], abs=1e-14) == pytest.approx(res.dk[3], abs=1e-14)
    assert res.dd[1] == pytest.approx(res.dd[2], abs=1e-14)
    _certified(res)


def test_multiplier_is_the_sensitivity_of_the_power() -> None:
    """dU/d(budget) = −2λ (λ in ½U per unit of the constraint), by the reference's solves."""
    ex = paper_example(2)
    row = np.r_[np.zeros(12), np.ones(3)][None, :]
    b, h = 0.08, 1e-5
    res = _lumped(
        ex,
        constraints=[pamix.constraints.mass(upper=b)],
    )
    up = _lumped_ref(ex, ex.lower, A_lin=row, lin_upper=np.array([b + h])).U
    dn = _lumped_ref(ex, ex.lower, A_lin=row, lin_upper=np.array([b - h])).U
    dUdb = (up - dn) / (2 * h)
    lam = res.kkt["lambda_constraint_upper"][0]
    assert lam > 0 and -2 * lam == pytest.approx(dUdb, rel=1e-4)


# ---------------------------------------------------------------------------------------
# the paper's Example 4 frame: a mass budget on the member depths
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def frame4() -> e4.Example4:
    return e4.build(geometry="braced")


def _frame(ex: e4.Example4, **kw: Any) -> pamix.RedesignResult:
    """``pamix.redesign`` of the Example 4 frame's depths (bounded below by 0)."""
    return pamix.redesign(**ex.problem(), **kw)


def _frame_ref(ex: e4.Example4, **kw: object) -> object:
    f = ex.model
    tr = f.terms()
    return reference_redesign(
        f.M,
        ex.D,
        f.K,
        ex.B,
        ex.H,
        ex.G,
        tr.vectors,
        np.where(tr.kind == "mass", 2, 0),
        f.design_values("depth"),
        np.zeros(10),
        T=f.linking(variable="depth"),
        X0=ex.X0,
        **kw,
    )


@pytest.mark.parametrize(("lower", "upper"), [(-0.002, None), (0.0, None), (0.0, 0.0)])
def test_example4_mass_budget_against_reference(
    frame4: e4.Example4, lower: float, upper: float | None
) -> None:
    ex = frame4
    f = ex.model
    row = _member_masses_per_depth(f)
    assert np.allclose(row, f.mass_coefficients("depth"), rtol=1e-12)
    res = _frame(
        ex,
        constraints=[pamix.constraints.mass(lower=lower, upper=upper)],
    )
    hi = np.inf if upper is None else upper
    ref = _frame_ref(ex, A_lin=row[None, :], lin_lower=np.array([lower]), lin_upper=np.array([hi]))
    _agree(res, ref, rel=1e-5)
    _honoured(res, row, np.array([lower]), np.array([hi]))
    assert float(row @ res.delta) == pytest.approx(lower, abs=1e-9 * abs(row).max())
    free = _frame(ex)
    assert row @ free.delta < lower  # the budget binds: less reduction than without it
    assert res.reduction < free.reduction
    _certified(res)


def test_example4_mass_budget_exact_law(frame4: e4.Example4) -> None:
    ex = frame4
    f = ex.model
    res = _frame(
        ex,
        law="exact",
        constraints=[pamix.constraints.mass(lower=-0.002)],
    )
    row = _member_masses_per_depth(f)  # the mass is linear in b: the row is exact
    assert float(row @ res.delta) == pytest.approx(-0.002, rel=1e-9)
    assert res.law == "exact" and res.law_iterations > 1 and res.check()


def test_constraints_with_a_dynamic_controller_against_reference() -> None:
    """The paper's Example 1 under an LQG controller (the augmented loop kept by new Cc',
    Dc') with a mass budget that binds and a group, against the reference built from the
    augmented closed-loop identity."""
    from test_controllers import example1_lqg, frame_loop_error

    ex, st, H, C = example1_lqg("full state")
    kw = {"B": ex.B, "H": H, "controller": C, "lower": ex.lower}
    free = pamix.redesign(st, **kw)
    lost = float(free.dm.sum())
    assert lost < 0  # without a budget the structure gets lighter
    budget = 0.5 * lost  # lose at most half of that
    res = pamix.redesign(
        st, **kw, constraints=[pamix.constraints.mass(lower=budget)], groups=[["k1", "k2"]]
    )
    A = np.zeros((2, 15))
    A[0, 12:] = 1.0  # Σ Δm
    A[1, 0], A[1, 1] = 1.0, -1.0  # Δk1 = Δk2
    lo, hi = np.array([budget, 0.0]), np.array([np.inf, 0.0])
    ref = reference_redesign_controller(
        st.M, st.D, st.K, ex.B, H, tuple(C), st.terms, st.kinds, st.values, ex.lower,
        A_lin=A, lin_lower=lo, lin_upper=hi,
    )  # fmt: skip
    _agree(res, ref)
    _honoured(res, A, lo, hi)
    assert float(res.dm.sum()) == pytest.approx(budget, rel=1e-12)  # it binds
    assert res.kkt["lambda_constraint_lower"][0] > 0 and res.reduction < free.reduction
    gs = np.abs(np.hstack([C.C, C.D])).max()
    assert np.abs(res.controller.C - ref.Cc).max() <= 1e-8 * gs
    assert np.abs(res.controller.D - ref.Dc).max() <= 1e-8 * gs
    assert frame_loop_error(res) <= 1e-9
    _certified(res)


# ---------------------------------------------------------------------------------------
# strategies, units, unconstrained answers, refusals
# ---------------------------------------------------------------------------------------


def test_large_truss_constraints_on_every_strategy() -> None:
    p = fe_tower_problem(60, "truss")  # 1,500 terms: structured subspace, matrix-free
    m = p["model"]
    budget = pamix.constraints.mass(lower=0.0)
    auto = pamix.redesign(**p, constraints=[budget])
    dense = pamix.redesign(**p, constraints=[budget], subspace="dense", products="explicit")
    assert (auto.subspace, auto.products) == ("structured", "matrix_free")
    free = pamix.redesign(**p)
    row = m.mass_coefficients("area")
    assert row @ free.delta < 0  # without the budget the tower gets lighter
    for r in (auto, dense):
        assert row @ r.delta >= -TOL * np.linalg.norm(row * r.scales["var"])
        _certified(r)
    assert abs(auto.U - dense.U) <= 1e-9 * auto.U0


@pytest.mark.parametrize("units", ["mm-t-s", "lbf-in", "SI, ms"])
def test_constrained_result_does_not_depend_on_the_units(units: str) -> None:
    def solve(length: float, mass: float, time: float) -> tuple[pamix.RedesignResult, object]:
        t, D, B, H, G = tower(length, mass, time)
        free = pamix.redesign(
            t, B=B, H=H, G=G, D=D, variables="area", lower=0.5 * t.A, upper=2 * t.A
        )
        row = t.mass_coefficients("area")
        names = free.names
        budget = 0.5 * float(row @ free.delta)  # half the free answer's mass change (binds)
        res = pamix.redesign(
            t,
            B=B,
            H=H,
            G=G,
            D=D,
            variables="area",
            lower=0.5 * t.A,
            upper=2 * t.A,
            constraints=[pamix.constraints.mass(lower=budget)],
            groups=[[names[0], names[1]]],
        )
        return res, t

    ref, t0 = solve(*UNITS["SI"])
    res, t1 = solve(*UNITS[units])
    assert res.reduction == pytest.approx(ref.reduction, rel=1e-8, abs=1e-12)
    rel0, rel1 = ref.delta / t0.A, res.delta / t1.A  # Δ relative to its own area
    assert np.allclose(rel0, rel1, rtol=1e-6, atol=1e-9)
    assert res.feasible_dim == ref.feasible_dim
    for r in (ref, res):
        _certified(r)


def test_unconstrained_answers_are_unchanged() -> None:
    ex = paper_example(1)
    kw = {"B": ex.B, "H": ex.H, "G": ex.G, "lower": ex.lower}
    base = pamix.redesign(ex.structure, **kw)
    for extra in ({"constraints": None}, {"constraints": []}, {"groups": []}, {"groups": None}):
        r = pamix.redesign(ex.structure, **kw, **extra)  # type: ignore[arg-type]
        assert np.array_equal(r.delta, base.delta) and r.U == base.U
        assert r.message == base.message and r.iterations == base.iterations
    # a constraint that holds at the unconstrained optimum with room to spare: same answer
    loose = pamix.redesign(ex.structure, **kw, constraints=[pamix.constraints.mass(upper=1e3)])
    assert abs(loose.U - base.U) <= 1e-12 * base.U0
    assert np.allclose(loose.delta, base.delta, rtol=0, atol=1e-9 * np.abs(base.delta).max())


@pytest.mark.parametrize("method", ["algorithm1", "algorithm2"])
def test_algorithms_refuse_constraints(method: str) -> None:
    ex = paper_example(2)
    kw = {"B": ex.B, "H": ex.H, "G": ex.G, "lower": ex.lower, "method": method}
    with pytest.raises(pamix.InputError, match=f"constraints: {method} honours only bounds"):
        pamix.redesign(ex.structure, **kw, constraints=[pamix.constraints.mass(upper=0.1)])
    with pytest.raises(pamix.InputError, match="method='exact'"):
        pamix.redesign(ex.structure, **kw, groups=[["k1", "k2"]])


def test_bad_constraints_are_named() -> None:
    ex = paper_example(2)
    kw = {"B": ex.B, "H": ex.H, "G": ex.G, "lower": ex.lower}
    with pytest.raises(pamix.InputError, match="groups: group 0: unknown variable 'A3'"):
        pamix.redesign(ex.structure, **kw, groups=[["A3", "k1"]])
    with pytest.raises(pamix.InputError, match="A must have 15 columns"):
        pamix.redesign(ex.structure, **kw, constraints=[pamix.constraints.linear(np.ones(3), 0)])
    with pytest.raises(pamix.InputError, match="lower bound 1 exceeds its upper bound 0"):
        pamix.redesign(
            ex.structure, **kw, constraints=[pamix.constraints.linear({"k1": 1}, 1.0, 0.0)]
        )
    with pytest.raises(pamix.InputError, match="give lower, upper or both"):
        pamix.redesign(ex.structure, **kw, constraints=[pamix.constraints.mass()])
    with pytest.raises(pamix.InputError, match="expected pamix.constraints.linear"):
        pamix.redesign(ex.structure, **kw, constraints=[(1, 2)])
    with pytest.raises(pamix.InputError, match="constraints: expected a list"):
        pamix.redesign(ex.structure, **kw, constraints=3)
    # non-finite input: each error names the constraint and the argument
    rows = np.zeros((2, 15))
    rows[0, 0] = rows[1, 1] = 1.0
    bad_rows = rows.copy()
    bad_rows[1, 1] = np.inf
    for con, msg in (
        (pamix.constraints.linear(bad_rows, lower=0.0, name="r"), "r: A contains non-finite"),
        (pamix.constraints.linear(rows, lower=[0.0, np.nan], name="r"), "r: lower: contains NaN"),
        (pamix.constraints.linear(rows, lower=[0.0, np.inf]), r"linear: lower: \+inf excludes"),
        (pamix.constraints.linear(rows, upper=-np.inf), "linear: upper: -inf excludes"),
        (pamix.constraints.linear(rows, lower=[0.0, 1.0, 2.0]), "lower: expected 2 values"),
        (pamix.constraints.mass(upper=np.nan), "mass: upper: contains NaN"),
        (pamix.constraints.mass(lower="a"), "mass: lower: cannot be converted"),
    ):
        with pytest.raises(pamix.InputError, match=msg):
            pamix.redesign(ex.structure, **kw, constraints=[con])
    # the masses may not grow beyond 0.1 but m1 must grow by 0.2: they conflict
    with pytest.raises(pamix.InfeasibleError, match="mass <= 0.1"):
        pamix.redesign(
            ex.structure,
            **kw,
            constraints=[
                pamix.constraints.mass(upper=0.1),
                pamix.constraints.linear({"m1": 1}, 0.2),
            ],
        )
    # a mass row on a model that does not know its masses
    st = ex.structure
    with pytest.raises(pamix.InputError, match="mass: this model does not know"):
        pamix.redesign_terms(
            st.M,
            st.D,
            st.K,
            ex.B,
            ex.H,
            ex.G,
            terms=st.terms,
            kinds=st.kinds,
            s=st.values,
            lower=ex.lower,
            constraints=[pamix.constraints.mass(upper=0.1)],
        )


def test_constrained_result_roundtrips_through_a_file(tmp_path: object) -> None:
    ex = paper_example(2)
    res = _lumped(
        ex,
        constraints=[pamix.constraints.mass(upper=0.05)],
        groups=[["k1", "k2"]],
    )
    path = tmp_path / "r.json"  # type: ignore[operator]
    res.save(path)
    back = pamix.load_result(path)
    assert back.inputs.constraints is not None
    assert back.summary() == res.summary() and bool(back.check())
    # the independent check sees a violated constraint
    bad = pamix.load_result(path)
    bad.delta = bad.delta + 0.01 * np.r_[np.zeros(12), np.ones(3)]
    assert not _check_item(bad, "constraints hold")
    # ... and a multiplier on a side that is not active (the budget binds, the group is an
    # equality: put a multiplier on the slack lower side of a loose linear row instead)
    loose = _lumped(
        ex,
        constraints=[
            pamix.constraints.mass(upper=0.05),
            pamix.constraints.linear({"k1": 1.0}, lower=-10.0, upper=10.0),
        ],
    )
    items = {n: ok for n, ok, _ in loose.check().items}
    assert items["constraint multipliers complementary"] and items["constraints hold"]
    assert loose.kkt["lambda_constraint_lower"][1] == 0.0  # the loose row carries none
    loose.kkt["lambda_constraint_lower"][1] = 1e-3 * loose.U0 / 10.0  # λ·slack ≈ 1e-3 U0
    assert not _check_item(loose, "constraint multipliers complementary")
    loose.kkt["lambda_constraint_lower"][1] = 0.0
    loose.kkt["lambda_constraint_upper"][0] *= -1.0  # a negative multiplier of the budget
    assert not _check_item(loose, "constraint multipliers complementary")


def test_model_file_constraints_and_groups() -> None:
    from pamix import modelfile

    text = modelfile.example_path(2).read_text()
    text = text.replace("[redesign]", '[redesign]\ngroups = [["k1", "k2"]]', 1)
    text += (
        '\n[[constraints]]\ntype = "mass"\nupper = 0.05\n'
        '\n[[constraints]]\ntype = "linear"\nname = "springs"\n'
        "coefficients = {k1 = 1.0, k3 = 1.0}\nlower = -0.5\nupper = 0.5\n"
    )
    mf = modelfile.loads(text, "ex2.toml")
    kw = mf.kwargs
    assert kw["groups"] == [["k1", "k2"]] and len(kw["constraints"]) == 2
    res = mf.redesign()
    ex = paper_example(2)
    direct = _lumped(
        ex,
        groups=[["k1", "k2"]],
        constraints=[
            pamix.constraints.mass(upper=0.05),
            pamix.constraints.linear({"k1": 1.0, "k3": 1.0}, -0.5, 0.5, name="springs"),
        ],
    )
    assert np.array_equal(res.delta, direct.delta)
    assert float(res.dm.sum()) <= 0.05 + 1e-12 and res.dk[0] == pytest.approx(res.dk[1])
    bad = text.replace("k3 = 1.0", "A3 = 1.0")
    with pytest.raises(
        pamix.InputError,
        match=r"ex2.toml:\d+: \[constraints\] coefficients: unknown design variable 'A3'",
    ):
        modelfile.loads(bad, "ex2.toml")
    bad = text.replace('type = "mass"', 'type = "weight"')
    with pytest.raises(pamix.InputError, match="expected 'mass' or 'linear'"):
        modelfile.loads(bad, "ex2.toml")
