"""The one pipeline on finite-element models: pamix.redesign(truss | frame, ...) against the
independent numpy/scipy/Clarabel reference, both strategies of every phase, the dispatch
threshold on both sides, members, named bounds, the exact section law."""

from __future__ import annotations

import numpy as np
import pytest
from reference import reference_redesign

import pamix
from pamix.generators import fe_tower_problem

pytest.importorskip("clarabel")

STRATEGIES = [
    {"subspace": "dense", "products": "explicit"},
    {"subspace": "structured", "products": "matrix_free"},
    {"subspace": "dense", "products": "matrix_free"},
]


def _reference(p: dict, **kw):
    m = p["model"]
    tr = m.terms()
    kinds = np.where(tr.kind == "mass", 2, 0)
    T = m.linking(variable=p["variables"])
    s = m.design_values(p["variables"])
    return reference_redesign(
        m.M,
        p["D"],
        m.K,
        p["B"],
        p["H"],
        p["G"],
        tr.vectors,
        kinds,
        s,
        p["lower"],
        upper=p["upper"],
        T=T,
        **kw,
    )


@pytest.mark.parametrize("kind, stories", [("truss", 12), ("frame", 8)])
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_fe_models_match_the_reference(kind: str, stories: int, strategy: dict) -> None:
    p = fe_tower_problem(stories, kind)
    r = pamix.redesign(**p, **strategy)
    ref = _reference(p)
    assert r.subspace == strategy["subspace"] and r.products == strategy["products"]
    assert r.feasible_dim == ref.null_dim > 0
    assert abs(r.U0 - ref.U0) <= 1e-9 * ref.U0
    assert abs(r.U - ref.U) <= 1e-8 * ref.U0
    assert np.abs(r.delta - ref.g).max() <= 1e-6 * np.abs(ref.g).max()
    # movable: at least the variables the reference changes (beyond its rounding noise)
    big = np.abs(ref.g) > 1e-9 * np.abs(ref.g).max()
    assert set(r.movable) >= {n for n, b in zip(r.variables, big) if b}
    assert np.all(r.delta[[n not in r.movable for n in r.variables]] == 0.0)
    assert r.check() and r.checks["passed"]
    names = {"truss": "A", "frame": "b"}[kind]
    assert all(v.startswith(names) for v in r.variables)


def test_dispatch_threshold_on_both_sides_gives_the_same_answer() -> None:
    """A truss just below and one above redesign_defaults()["dispatch_terms"] terms."""
    limit = pamix.redesign_defaults()["dispatch_terms"]
    seen = set()
    for stories in (30, 60):  # 30·(5 + 20) = 750 terms < 1000 <= 1500
        p = fe_tower_problem(stories, "truss")
        auto = pamix.redesign(**p)
        forced = pamix.redesign(**p, subspace="dense", products="explicit")
        n_terms = p["model"].terms().n_terms
        big = n_terms >= limit
        assert (auto.subspace, auto.products) == (
            ("structured", "matrix_free") if big else ("dense", "explicit")
        )
        seen.add(big)
        assert type(auto) is type(forced) and set(vars(auto)) == set(vars(forced))
        assert auto.feasible_dim == forced.feasible_dim and auto.movable == forced.movable
        assert abs(auto.U - forced.U) <= 1e-9 * auto.U0
        assert list(auto.timings) == ["ideal_loop", "rows", "subspace", "reduce", "qp", "check"]
    assert seen == {False, True}


def test_members_and_named_bounds() -> None:
    p = fe_tower_problem(6, "truss")
    full = pamix.redesign(**p)
    assert len(full.movable) >= 2
    keep = full.movable[:1]
    idx = int(keep[0][1:]) - 1
    x0 = p["model"].design_values("area")
    kw = {k: v for k, v in p.items() if k not in ("lower", "upper")}
    r = pamix.redesign(**kw, members=keep, lower={keep[0]: 0.5 * x0[idx]})
    assert r.variables == keep and r.delta.shape == (1,)
    r2 = pamix.redesign(**kw, members=[idx], lower=0.5 * x0[idx])
    assert r2.variables == keep and np.allclose(r2.delta, r.delta, rtol=1e-12)
    with pytest.raises(pamix.InputError, match="members"):
        pamix.redesign(**kw, members=["A999"])
    with pytest.raises(pamix.InputError, match="members"):
        pamix.redesign(**kw, members=[10_000])
    with pytest.raises(pamix.InputError, match="lower: unknown element 'A999'"):
        pamix.redesign(**kw, lower={"A999": 1.0})
    with pytest.raises(pamix.InputError, match="variables"):
        pamix.redesign(**kw | {"variables": "depth"})
    with pytest.raises(pamix.InputError, match="model"):
        pamix.redesign(object(), B=p["B"], H=p["H"], G=p["G"])
    with pytest.raises(pamix.InputError, match="law"):
        pamix.redesign(**p, law="quadratic")
    ex = pamix.examples.paper_example(1)
    with pytest.raises(pamix.InputError, match="D: only for finite-element"):
        pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, D=np.eye(3))


def test_exact_section_law_on_a_frame_keeps_the_exact_closed_loop() -> None:
    """law="exact": the returned change, put into the exact section law, keeps the loop."""
    p = fe_tower_problem(4, "frame")
    lin = pamix.redesign(**p)
    ex = pamix.redesign(**p, law="exact")
    assert ex.law == "exact" and ex.law_iterations >= 2 and lin.law == "linear"
    assert ex.variables == lin.variables and ex.delta.shape == lin.delta.shape
    m = p["model"]
    b = m.design_values("depth") + ex.delta
    w_exact = m.term_weights(b, "depth")
    assert np.allclose(m.terms().weights + ex.w, w_exact, rtol=1e-9, atol=1e-12 * w_exact.max())
    assert ex.check()
    assert abs(ex.reduction - lin.reduction) < 0.05
