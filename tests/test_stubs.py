"""The type stubs of the extension (python/pamix/_core.pyi) match the built module."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


def test_stubtest_core(tmp_path: Path) -> None:
    pytest.importorskip("mypy")
    import pamix

    pkg = Path(pamix.__file__).resolve().parent
    assert (pkg / "_core.pyi").exists() and (pkg / "py.typed").exists()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pkg.parent), *sys.path])}
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "pamix._core"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,  # mypy's cache goes there, not into the source tree
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-1000:]
