"""The documentation runs as written.

Every ```python block of README.md and docs/*.md runs, page by page, in a fresh interpreter
(in an empty directory, blocks in page order, as a reader copying them would). A block
followed by an ```output block must print that text (doctest rules: ``...`` matches
anything, whitespace runs compare equal), so every number a page states beside a command is
the number the command prints. A block is left out only when the line before it says
``<!-- doc-test: skip (REASON) -->``; the reasons are long benchmarks and clusters
(:data:`SKIPPED` lists them, and a test keeps that list honest).
"""

from __future__ import annotations

import doctest
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import pamix
from pamix import modelfile

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = ["README.md"] + sorted(p.name for p in DOCS.glob("*.md"))
_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```\s*$", re.S | re.M)
_SKIP = re.compile(r"<!-- doc-test: skip \((?P<why>[^)]*)\) -->\s*$")
_SEP = "<<<pamix-doc-block>>>"

#: (page, first line of the block): blocks the test does not run, and why
SKIPPED = {
    ("sweeps.md", "from dask.distributed import Client"): "needs a running Dask cluster",
    ("sweeps.md", "import concurrent.futures as cf, ray"): "needs a Ray cluster",
}


@dataclass
class Block:
    page: str
    line: int
    code: str
    output: str | None
    skip: str | None


def _path(page: str) -> Path:
    return ROOT / page if page == "README.md" else DOCS / page


def blocks(page: str) -> list[Block]:
    """The python blocks of a page with the output block that follows each, if any."""
    text = _path(page).read_text(encoding="utf-8")
    fences = list(_FENCE.finditer(text))
    out = []
    for k, m in enumerate(fences):
        if m.group(1) != "python":
            continue
        nxt = fences[k + 1] if k + 1 < len(fences) else None
        gap = text[m.end() : nxt.start()] if nxt else ""
        output = nxt.group(2) if nxt and nxt.group(1) == "output" and not gap.strip() else None
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        sk = _SKIP.search(before)
        line = text[: m.start()].count("\n") + 1
        out.append(Block(page, line, m.group(2), output, sk.group("why") if sk else None))
    return out


def _blocks(page: str, lang: str) -> list[str]:
    text = _path(page).read_text(encoding="utf-8")
    return [m.group(2) for m in _FENCE.finditer(text) if m.group(1) == lang]


def _run_page(page: str, tmp: Path) -> list[tuple[Block, str]]:
    todo = [b for b in blocks(page) if b.skip is None]
    script = []
    for b in todo:
        script.append(f"print({_SEP!r}, flush=True)")
        script.append(f"exec(compile({b.code!r}, '{page}:{b.line}', 'exec'))")
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    env.pop("PYTHONPATH", None)
    p = subprocess.run(
        [sys.executable, "-c", "\n".join(script)],
        cwd=tmp,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, f"{page}: a block failed\n{p.stderr[-4000:]}"
    printed = p.stdout.split(_SEP + "\n")[1:]
    assert len(printed) == len(todo)
    return list(zip(todo, printed))


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)])
def test_page_runs_and_prints_what_it_says(page: str, tmp_path: Path) -> None:
    if page in ("README.md", "results.md", "walkthrough.md"):
        pytest.importorskip("control")
    if page == "opensees.md":
        try:
            import openseespy.opensees  # noqa: F401
        except (ImportError, RuntimeError) as exc:  # RuntimeError: the wheel found no BLAS
            pytest.skip(f"docs/opensees.md builds its model in OpenSeesPy, not usable here ({exc})")
    checker = doctest.OutputChecker()
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    for b, got in _run_page(page, tmp_path):
        if b.output is not None and not checker.check_output(b.output, got, flags):
            pytest.fail(f"{page}:{b.line}: the page says\n{b.output}\nthe block prints\n{got}")


def test_skipped_blocks_are_the_listed_ones() -> None:
    found = {
        (b.page, b.code.strip().splitlines()[0]): b.skip
        for page in PAGES
        for b in blocks(page)
        if b.skip is not None
    }
    assert set(found) == set(SKIPPED), found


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
    blocks_ = _blocks("model-files.md", "toml")
    assert blocks_, "docs/model-files.md has no toml example"
    for i, text in enumerate(blocks_):
        if text.lstrip().startswith("# fragment"):
            continue
        p = tmp_path / f"doc{i}.toml"
        p.write_text(text, encoding="utf-8")
        res = modelfile.load_model(p).redesign()
        assert res.check()


def test_blocks_labelled_with_a_file_are_that_file() -> None:
    """A block whose first line is ``# FILE`` (a path in the repository) shows that file."""
    for page in PAGES:
        for lang in ("toml", "python"):
            for text in _blocks(page, lang):
                first = text.splitlines()[0] if text.strip() else ""
                m = re.fullmatch(r"# ((?:examples|benches)/[\w./-]+)", first.strip())
                if m:
                    shown = "\n".join(text.splitlines()[1:]).strip()
                    assert shown == (ROOT / m.group(1)).read_text(encoding="utf-8").strip(), (
                        f"{page}: the block labelled {m.group(1)} is not that file"
                    )


def test_mkdocs_nav_lists_every_page() -> None:
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for p in DOCS.glob("*.md"):
        assert f": {p.name}" in nav, f"mkdocs.yml nav leaves out {p.name}"


def test_mkdocs_build_strict(tmp_path: Path) -> None:
    """The documentation site, API reference included, builds without a warning."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    root = DOCS.parent
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=root,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").stat().st_size > 50_000


def test_cli_page_examples_table_is_what_pamix_examples_prints(tmp_path: Path) -> None:
    """docs/cli.md's `pamix examples` table: every row is a row the command prints."""
    (table,) = [b for b in _blocks("cli.md", "text") if b.startswith("Example 1")]
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run(
        [sys.executable, "-m", "pamix", "examples", "--plot", "none"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    printed = {" ".join(line.split()) for line in p.stdout.splitlines()}
    for line in table.splitlines():
        assert " ".join(line.split()) in printed, f"docs/cli.md shows {line!r}, not printed"
