"""Results to JSON and back (pamix.save_result / pamix.load_result): nothing is lost."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import pamix
import pamix.results_io
from pamix import modelfile
from pamix.examples import paper_example


def _same(a: object, b: object, where: str) -> None:
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def _roundtrip(res: pamix.RedesignResult, tmp_path: Path) -> pamix.RedesignResult:
    p = tmp_path / "r.json"
    pamix.save_result(res, p)
    json.loads(p.read_text())  # strict JSON: no NaN/Infinity literals
    assert "Infinity" not in p.read_text() and "NaN" not in p.read_text()
    back = pamix.load_result(p)
    _same(res._raw, back._raw, "raw")
    for f in dataclasses.fields(res._in):
        _same(getattr(res._in, f.name), getattr(back._in, f.name), f"inputs.{f.name}")
    for name in ("U0", "U", "reduction", "names", "method", "iterations", "converged"):
        _same(getattr(res, name), getattr(back, name), name)
    _same(res.Ga, back.Ga, "Ga")
    _same(res.values, back.values, "values")
    assert back.summary() == res.summary()
    assert bool(back.check()) == bool(res.check(raise_on_failure=False))
    return back


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("method", ["exact", "algorithm1"])
def test_lumped_roundtrip(n: int, method: str, tmp_path: Path) -> None:
    res = paper_example(n).run(method)
    back = _roundtrip(res, tmp_path)
    assert isinstance(back.structure, pamix.LumpedStructure)
    assert np.array_equal(back.structure.M, res.structure.M)
    assert np.array_equal(back.dk, res.dk)
    # infinite upper bounds survive as "inf"
    assert np.all(np.isinf(back.upper))


def test_frame_roundtrip_keeps_the_model(tmp_path: Path) -> None:
    mf = modelfile.load_model(modelfile.example_path(4))
    res = mf.redesign()
    p = tmp_path / "f.json"
    pamix.save_result(res, p, model=mf.model)
    back = pamix.load_result(p)
    assert back.law == res.law == "linear"
    _roundtrip(res, tmp_path)
    m0, m1 = mf.model, back._original
    assert type(m1) is type(m0)
    assert np.array_equal(m1.M, m0.M) and np.array_equal(m1.K, m0.K)
    p0, p1 = res.plant("redesigned"), back.plant("redesigned")
    for a, b in zip(p0, p1):
        assert np.array_equal(a, b)


def test_special_floats_and_dtypes() -> None:
    from pamix.io.results import _dec, _enc

    v = {
        "a": np.array([1.0, np.inf, -np.inf, np.nan, 0.1 + 0.2, 5e-324]),
        "i": np.array([[1, 2], [3, 4]], dtype=np.int64),
        "c": np.array([1 + 2j, np.inf - 1j]),
        "x": float("-inf"),
        "t": (1, "two"),
        "s": np.array(["k1", "m3"]),
    }
    back = _dec(json.loads(json.dumps(_enc(v), allow_nan=False)))
    _same(v, back, "v")


def test_bad_files(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text('{"format": "something else"}')
    with pytest.raises(pamix.InputError, match="not a pamix result file"):
        pamix.load_result(p)
    p.write_text("{not json")
    with pytest.raises(pamix.InputError, match=r"x.json:1: not valid JSON"):
        pamix.load_result(p)
    with pytest.raises(pamix.InputError, match="cannot read"):
        pamix.load_result(tmp_path / "missing.json")
    with pytest.raises(pamix.InputError, match="expected a pamix.RedesignResult"):
        pamix.save_result(object(), tmp_path / "y.json")


def test_method_and_summary_dict(tmp_path: Path) -> None:
    res = paper_example(1).run()
    res.save(tmp_path / "m.json")
    d = res.to_dict()
    assert d["delta"]["m3"] == res.dm[2] and d["converged"] is True
    assert d["check"]["ok"] is True
    assert pamix.load_result(tmp_path / "m.json").U == res.U


def test_a_large_result_round_trips(tmp_path: Path) -> None:
    """≥ 1,000 elements take the structured/matrix-free strategy (no P, EᵀE): still lossless."""
    from pamix.scaling import truss_problem

    p = truss_problem(8, 20)
    res = pamix.redesign(**p)
    assert sum(p["model"].sizes) >= 1000 and res.P is None  # the matrix-free strategy
    back = _roundtrip(res, tmp_path)
    assert back.to_dict()["delta"] == res.to_dict()["delta"]
