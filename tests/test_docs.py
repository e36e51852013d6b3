"""The documentation's code runs: the README's truss example and the model-file page."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import pamix
from pamix import modelfile

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _blocks(page: str, lang: str) -> list[str]:
    text = (ROOT / page if page == "README.md" else DOCS / page).read_text(encoding="utf-8")
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def test_readme_lead_truss_example(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The truss example of the README runs and prints what its comments say."""
    pytest.importorskip("matplotlib").use("Agg")
    pytest.importorskip("control")
    (code,) = _blocks("README.md", "python")
    monkeypatch.chdir(tmp_path)
    ns: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), ns)
    res = ns["res"]
    assert abs(res.reduction - 0.4369) < 5e-4  # the number the comment prints
    assert np.flatnonzero(np.abs(res.delta) > 1e-6).tolist() == [0, 2, 4, 6]
    assert (tmp_path / "truss.json").exists() and (tmp_path / "truss.png").exists()
    assert pamix.load_result(tmp_path / "truss.json").U == res.U


def test_model_file_page_example_loads(tmp_path: Path) -> None:
    blocks = _blocks("model-files.md", "toml")
    assert blocks, "docs/model-files.md has no toml example"
    for i, text in enumerate(blocks):
        if text.lstrip().startswith("# fragment"):
            continue
        p = tmp_path / f"doc{i}.toml"
        p.write_text(text, encoding="utf-8")
        res = modelfile.load_model(p).redesign()
        assert res.check()


def test_mkdocs_build_strict(tmp_path: Path) -> None:
    """The documentation site, API reference included, builds without a warning."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    import subprocess
    import sys

    root = DOCS.parent
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=root,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").stat().st_size > 50_000
