"""The paper's Examples 1–3 (Section V): printed numbers, all three methods, checks, CLI."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix.examples import METHODS, paper_example


@pytest.fixture(scope="module")
def results() -> dict[tuple[int, str], pamix.RedesignResult]:
    return {(n, m): paper_example(n).run(m) for n in (1, 2, 3) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
def test_example1(results, method: str) -> None:
    ex = paper_example(1)
    res = results[(1, method)]
    assert round(res.U0, 4) == 0.2792  # printed 0.2792 (Ex. 2) / 0.2972 (Ex. 1, digit swap)
    # printed U = 8.0273e-4; G is printed to 4 decimals, which moves U by a few 1e-7
    # (README: reproduction table), so compare to 3 significant digits.
    assert abs(res.U - 8.0273e-4) / 8.0273e-4 < 1e-3
    assert round(100 * res.reduction, 1) == 99.7
    printed = np.concatenate([ex.paper["dk"], ex.paper["dd"], ex.paper["dm"]])
    assert np.max(np.abs(res.delta - printed)) <= 2e-4
    assert res.check()


@pytest.mark.parametrize("method", METHODS)
def test_example2(results, method: str) -> None:
    ex = paper_example(2)
    res = results[(2, method)]
    assert round(res.U0, 4) == 0.2792
    assert round(res.U, 4) == 0.0032
    # the paper computes the reduction from the rounded powers: (0.2792 − 0.0032)/0.2792
    assert round(100 * (1 - round(res.U, 4) / round(res.U0, 4)), 1) == 98.9
    assert abs(res.reduction - 0.989) < 1e-3  # unrounded: 98.85 %
    for name in ("dk", "dd", "dm"):
        assert np.max(np.abs(getattr(res, name) - np.asarray(ex.paper[name]))) <= 2e-4, name
    assert res.check()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_methods_agree(results, n: int) -> None:
    ex = results[(n, "exact")]
    for method in ("algorithm1", "algorithm2"):
        res = results[(n, method)]
        assert res.converged, res.message
        assert abs(res.U - ex.U) <= 1e-6 * ex.U, (method, res.U, ex.U)
        assert np.max(np.abs(res.delta - ex.delta)) <= 1e-5 * np.max(np.abs(ex.s))


def test_example3_is_computed_not_matched(results) -> None:
    ex = paper_example(3)
    res = results[(3, "exact")]
    assert res.check()
    # the printed data give U0 = 1.0576, not the printed 0.9245 ...
    assert abs(res.U0 - 1.0576) < 1e-4 and abs(res.U0 - ex.paper["U0"]) > 0.1
    # ... and the printed Δd2 = −0.355 would make damper d2 = 0.01 negative
    assert ex.structure.d[1] + ex.paper["dd"][1] < 0
    assert res.values.min() >= -1e-12
    assert res.U <= ex.paper["U"]  # the optimum of the printed data is lower still


def test_kkt_certificate_exact(results) -> None:
    for n in (1, 2, 3):
        k = results[(n, "exact")].kkt
        assert k["stationarity"] < 1e-10
        assert k["bound_violation"] < 1e-12
        assert k["equality"] < 1e-8
        assert k["complementarity"] < 1e-12
        assert k["min_multiplier"] >= 0


def test_cli_examples_exit_zero(capsys, tmp_path) -> None:
    from pamix.cli import main

    png = tmp_path / "frame.png"
    assert main(["examples", "--verbose", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "Example 3" in out and "check: ok" in out and "FAILED" not in out
    assert png.stat().st_size > 0 and f"figure: {png}" in out
    assert main(["examples", "--method", "exact", "--plot", "none"]) == 0
    assert "figure:" not in capsys.readouterr().out
    png.unlink()
    assert main(["examples", "--method", "exact", "--plot", str(png)]) == 0  # compact tables
    assert png.stat().st_size > 0 and f"figure: {png}" in capsys.readouterr().out


def test_docstring_examples_run() -> None:
    import doctest
    import importlib

    for name in ("pamix.redesign", "pamix.examples"):
        mod = importlib.import_module(name)  # (pamix.redesign the attribute is the function)
        fails, _ = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert fails == 0, name
