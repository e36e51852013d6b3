"""The command line: pamix examples / redesign, --help, --quiet, --json, exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pamix
from pamix.cli import main


@pytest.mark.parametrize("cmd", [[], ["examples"], ["redesign"], ["show"], ["scaling"]])
def test_help_everywhere(cmd: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*cmd, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: pamix") and "exit status: 0 success" in out


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["redesign"]) == 2  # missing MODEL.toml
    assert main(["examples", "--method", "newton"]) == 2
    assert main(["frobnicate"]) == 2
    assert "usage:" in capsys.readouterr().err


def test_the_new_user_story(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Export the examples, edit example1.toml, redesign it: JSON, result file, picture."""
    models = tmp_path / "models"
    assert main(["examples", "--export", str(models)]) == 0
    assert "wrote" in capsys.readouterr().out
    f = models / "example1.toml"
    f.write_text(f.read_text().replace("lower = { m3 = 5.0 }", "lower = { m3 = 6.0 }"))
    out_json, png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(["redesign", str(f), "--json", "--out", str(out_json), "--plot", str(png)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)  # stdout is JSON only
    for key in ("U0", "U", "reduction", "delta", "converged"):
        assert key in doc
    assert doc["converged"] is True and doc["check"]["ok"] is True
    assert list(doc["delta"])[:2] == ["k1", "k2"]
    assert abs(doc["values"]["m3"] - 6.0) < 1e-9  # the edited bound binds
    res = pamix.load_result(out_json)
    assert res.U == doc["U"] and res.delta[-1] == doc["delta"]["m3"]
    # the edit changed the answer: Example 1 as printed ends at m3 = 5
    ref = pamix.examples.paper_example(1).run()
    assert res.U > ref.U
    # the saved result shows again, checked, as JSON
    assert main(["show", str(out_json), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["U"] == doc["U"] and shown["delta"] == doc["delta"] and shown["check"]["ok"]
    import matplotlib.image as mpimg

    img = mpimg.imread(str(png))
    assert img[..., :3].var() > 1e-3
    # the three pictures as files
    pics = tmp_path / "pics"
    assert main(["redesign", str(f), "--quiet", "--plots", str(pics)]) == 0
    for name in ("changes", "structure", "response"):
        im = mpimg.imread(str(pics / f"{name}.png"))
        assert im[..., :3].var() > 1e-3, name


def test_redesign_human_output_and_quiet(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(pamix.modelfile.example_path(2))
    assert main(["redesign", path, "--method", "algorithm2"]) == 0
    out = capsys.readouterr().out
    assert "redesign (algorithm2)" in out and "check: ok" in out and "m1" in out
    assert main(["redesign", path, "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""


def test_bad_model_file_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = pamix.modelfile.example_path(1).read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("d = [0.42,", "d = [-0.42,"))
    assert main(["redesign", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {bad}:") and "[structure] d" in err
    assert "Traceback" not in err
    assert main(["redesign", str(tmp_path / "none.toml")]) == 2


def test_failed_check_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = pamix.modelfile.example_path(1).read_text()
    f = tmp_path / "short.toml"
    f.write_text(
        text.replace('method = "exact"', 'method = "algorithm1"\n[redesign.options]\nmax_iter = 5')
    )
    assert main(["redesign", str(f), "--json"]) == 1
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["converged"] is False and doc["check"]["ok"] is False
    assert "converged" in cap.err


def test_examples_one_table_each(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["examples", "--plot", "none"]) == 0
    out = capsys.readouterr().out
    for n in (1, 2, 3, 4):
        assert out.count(f"Example {n}") == 1
    assert out.count("reduction") == 4  # one header per example
    for method in ("exact", "algorithm1", "algorithm2", "exact law"):
        assert method in out
    assert "FAILED" not in out and "all checks passed" in out
    assert main(["examples", "--plot", "none", "--json", "--method", "exact"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is True and {r["example"] for r in doc["rows"]} == {1, 2, 3, 4}
    ex1 = next(r for r in doc["rows"] if r["example"] == 1)
    assert abs(ex1["U"] - 8.0291e-4) < 1e-7 and ex1["check"] is True
    assert main(["examples", "--plot", "none", "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_exit_code_of_the_process(tmp_path: Path) -> None:
    bad = tmp_path / "b.toml"
    bad.write_text("[structure\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = subprocess.run(
        [sys.executable, "-m", "pamix", "redesign", str(bad)],
        capture_output=True,
        text=True,
        env=env,
    )
    assert p.returncode == 2 and "not valid TOML" in p.stderr and "Traceback" not in p.stderr


def test_progress_helper() -> None:
    from pamix.progress import bar, progress

    assert list(progress(range(4), disable=True)) == [0, 1, 2, 3]
    with bar(total=2, disable=True) as b:
        b.update(1)
        b.set_postfix_str("x")
    assert np.isclose(sum(progress([0.5, 0.25], disable=None)), 0.75)


def test_redesign_robustness_report(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("scipy")
    path = str(Path(pamix.__file__).parent / "models" / "example2.toml")
    assert main(["redesign", path, "--robustness"]) == 0
    out = capsys.readouterr().out
    assert "gain margin" in out and "before (G)" in out and "H2, ideal disturbance" in out
    assert main(["redesign", path, "--robustness", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert "gain margin" in doc["robustness"]


def test_core_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = pamix.modelfile.example_path(1).read_text()
    # element values whose assembled K overflows: named, one line, exit 2
    big = tmp_path / "big.toml"
    big.write_text(
        text.replace(
            "k = [2.0, 2.0, 4.0, 1.0, 3.0, 1.0]", "k = [1e308, 1e308, 1e308, 1e308, 1e308, 1e308]"
        )
    )
    assert main(["redesign", str(big)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "k" in err and "overflow" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    # a result file that cannot be written: one line, exit 2
    out = tmp_path / "missing-dir" / "r.json"
    assert main(["redesign", str(pamix.modelfile.example_path(1)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
