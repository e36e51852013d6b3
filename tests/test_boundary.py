"""The Python ↔ Rust boundary: a typed status, the core's output as a class with getters,
one validation of the options, the method and option lists stated once in the core."""

from __future__ import annotations

import inspect
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_units import UNITS, tower

import pamix
from pamix import _core
from pamix.examples import paper_example

PKG = Path(pamix.__file__).resolve().parent


def _example(n: int = 1, method: str = "exact", **kw: object) -> pamix.RedesignResult:
    ex = paper_example(n)
    return pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=ex.lower, method=method, **kw)


def test_status_is_a_typed_enum_from_the_core() -> None:
    assert issubclass(pamix.Status, str)
    assert [s.value for s in pamix.Status] == list(_core.STATUSES)
    res = _example()
    assert res.status is pamix.Status.OPTIMAL and res.status == "optimal"
    assert f"{res.status}" == "optimal" and str(res.status) == "optimal"
    assert res.message.startswith("optimal")  # the message is kept as it was


def test_not_converged_status() -> None:
    res = _example(1, "algorithm1", max_iter=3)
    assert res.status is pamix.Status.NOT_CONVERGED and not res.converged


def test_failed_check_status_is_not_read_from_the_message() -> None:
    t, D, B, H, G = tower()
    kw = {"variables": "area", "lower": 0.5 * t.A, "upper": 2 * t.A, "D": D}
    good = pamix.redesign(t, B=B, H=H, G=G, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pamix.AccuracyWarning)
        bad = pamix.redesign(
            t, B=B, H=H, G=G, rank_tol=2 * good.rank_gap[1], accept_failed=True, **kw
        )
    assert bad.status is pamix.Status.FAILED_CHECK
    # the status survives a result file without decoding the message
    raw = dict(bad._raw)
    assert raw["status"] == "failed check"


def test_degenerate_status() -> None:
    ex = paper_example(1)
    res = pamix.redesign(ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=0.0, allow_degenerate=True)
    assert res.status is pamix.Status.DEGENERATE and res.degenerate


def test_no_status_is_decoded_from_a_message_prefix() -> None:
    for path in PKG.rglob("*.py"):
        text = path.read_text()
        assert "message.startswith(" not in text, path
        assert "FAILED self-check" not in text, path


def test_core_output_is_a_class_with_getters() -> None:
    ex = paper_example(1)
    st = ex.structure
    res = pamix.redesign_terms(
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
    )
    raw = res._raw
    assert isinstance(raw, dict)
    fields = list(_core.RedesignOutput.FIELDS)
    assert set(fields) <= set(raw) and "loop_key" in raw
    for name in fields:  # every listed field is a getter of the class
        assert isinstance(
            inspect.getattr_static(_core.RedesignOutput, name),
            type(inspect.getattr_static(_core.RedesignOutput, "U0")),
        ), name
    assert isinstance(raw["Ga"], np.ndarray) and raw["Ga"] is res.Ga  # no second copy
    assert res.X is raw["X"]
    assert res.U == raw["U"] and res.kkt["stationarity"] == raw["kkt"]["stationarity"]


def test_lyap_info_is_dict_like() -> None:
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    X, info = pamix.lyap(A, np.eye(2), full_output=True)
    assert isinstance(info, _core.LyapInfo)
    d = dict(info)
    assert set(d) == set(info.keys()) and len(info) == len(d)
    assert info["digits"] == info.digits == d["digits"]
    assert "residual" in info and "nope" not in info and info.get("nope", 3) == 3
    with pytest.raises(KeyError):
        info["nope"]
    assert isinstance(info["refined"], bool)


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("rho0", -1.0, "rho0: must be a positive finite number"),
        ("rho0", float("inf"), "rho0: must be a positive finite number"),
        ("rho_max", 1.0, "rho_max: must be at least rho0"),
        ("alpha", 0.0, "alpha: must be a positive finite number"),
        ("eps", 0.0, r"eps: must lie in \(0, 1\)"),
        ("eps", 2.0, r"eps: must lie in \(0, 1\)"),
        ("rank_tol", 0.0, r"rank_tol: must lie in \(0, 1\)"),
        ("check_tol", 1.5, r"check_tol: must lie in \(0, 1\)"),
        ("max_iter", 10**12, "max_iter: must be at most"),
        ("subspace", "sparse", "subspace: must be one of 'auto', 'dense' or 'structured'"),
        ("products", "fast", "products: must be one of"),
    ],
)
def test_options_are_validated_by_the_core(option: str, value: object, match: str) -> None:
    with pytest.raises(pamix.InputError, match=match):
        _example(**{option: value})


def test_method_specific_options_are_validated() -> None:
    with pytest.raises(pamix.InputError, match="products: algorithm1 needs the explicit P"):
        _example(1, "algorithm1", products="matrix_free")
    with pytest.raises(pamix.InputError, match="subspace: algorithm2 needs the dense"):
        _example(1, "algorithm2", subspace="structured")
    with pytest.raises(pamix.InputError, match="method: must be one of 'exact', 'algorithm1'"):
        _example(1, "newton")


def test_method_and_option_lists_are_the_cores() -> None:
    import pamix.redesign as rd_module  # noqa: F401  (the function shadows the module name)
    from pamix.io import modelfile
    from pamix.redesign import METHODS, OPTIONS

    assert METHODS == tuple(_core.REDESIGN_METHODS) == ("exact", "algorithm1", "algorithm2")
    assert OPTIONS == tuple(_core.REDESIGN_OPTIONS)
    assert set(pamix.redesign_defaults()) >= set(OPTIONS) | {"method"}
    sig = _core.redesign_terms.__text_signature__
    for name in OPTIONS:
        assert f"{name}=" in sig, name
    assert modelfile.METHODS is METHODS and modelfile.OPTIONS is OPTIONS
    # the CLI offers exactly the core's methods
    from pamix.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command" or a.choices)
    rd = sub.choices["redesign"]
    meth = next(a for a in rd._actions if a.dest == "method")
    assert tuple(meth.choices) == METHODS


@pytest.mark.parametrize("units", ["SI", "mm-t-s", "lbf-in"])
def test_bound_slacks_do_not_depend_on_the_units(units: str) -> None:
    t0, D0, B0, H0, G0 = tower()
    ref = pamix.redesign(
        t0, B=B0, H=H0, G=G0, D=D0, variables="area", lower=0.5 * t0.A, upper=2 * t0.A
    )
    t, D, B, H, G = tower(*UNITS[units])
    res = pamix.redesign(t, B=B, H=H, G=G, D=D, variables="area", lower=0.5 * t.A, upper=2 * t.A)
    for a, b in zip(ref.bound_slacks(), res.bound_slacks()):
        fin = np.isfinite(a)
        assert np.array_equal(fin, np.isfinite(b))
        assert np.allclose(a[fin], b[fin], rtol=1e-6, atol=1e-9)
    assert bool(res.check()) and bool(ref.check())
