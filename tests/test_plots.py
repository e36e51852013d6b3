"""The pictures of a redesign: written, opened again and looked at (not blank)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pamix
from pamix import modelfile
from pamix.examples import paper_example

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from pamix import plots  # noqa: E402


def _looked_at(path: Path) -> None:
    """The PNG exists, is not blank and has several colours."""
    img = mpimg.imread(str(path))
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    rgb = img[..., :3]
    assert float(rgb.var()) > 1e-3
    colours = np.unique((rgb.reshape(-1, 3) * 31).round().astype(int), axis=0)
    assert len(colours) >= 8, len(colours)
    # something that is neither white nor grey: the coloured bars/members/lines
    sat = rgb.max(axis=2) - rgb.min(axis=2)
    assert float((sat > 0.3).mean()) > 1e-4


@pytest.fixture(scope="module")
def lumped() -> pamix.RedesignResult:
    return paper_example(1).run()


@pytest.fixture(scope="module")
def frame_file() -> modelfile.ModelFile:
    return modelfile.load_model(modelfile.example_path(4))


@pytest.fixture(scope="module")
def frame(frame_file: modelfile.ModelFile) -> pamix.RedesignResult:
    return frame_file.redesign()


def _save(fig_or_ax: object, path: Path) -> Path:
    fig = getattr(fig_or_ax, "figure", fig_or_ax)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


@pytest.mark.parametrize("which", ["lumped", "frame"])
def test_each_picture(which: str, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    res = request.getfixturevalue(which)
    model = request.getfixturevalue("frame_file").model if which == "frame" else None
    _looked_at(_save(res.plot_changes(), tmp_path / "changes.png"))
    _looked_at(_save(res.plot_response(), tmp_path / "response.png"))
    _looked_at(_save(res.plot_structure(model=model), tmp_path / "structure.png"))
    fig = res.plot(tmp_path / "overview.png", model=model)
    plt.close(fig)
    _looked_at(tmp_path / "overview.png")


@pytest.mark.parametrize("which", ["lumped", "frame"])
def test_responses_coincide(which: str, request: pytest.FixtureRequest) -> None:
    res = request.getfixturevalue(which)
    r = plots.impulse_responses(res)
    scale = np.abs(r["x_ideal"]).max()
    assert scale > 0
    assert np.abs(r["x_ideal"] - r["x_redesigned"]).max() <= 1e-10 * scale
    assert np.abs(r["u"] - r["u_a"]).max() > 1e-3 * np.abs(r["u"]).max()


def test_effort_energy_is_the_power(lumped: pamix.RedesignResult) -> None:
    """Σ_i ∫ |u(t)|² dt over unit impulses at each coordinate is U (X0 = Σ_i x0_i x0_iᵀ)."""
    nq = lumped.plant("original").M.shape[0]
    t = np.linspace(0.0, 120.0, 24001)
    e0 = e1 = 0.0

    def trapezoid(f: np.ndarray) -> float:  # np.trapezoid needs numpy >= 2
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))

    for i in range(nq):
        r = plots.impulse_responses(lumped, t=t, input=i)
        e0 += trapezoid(np.sum(r["u"] ** 2, axis=1))
        e1 += trapezoid(np.sum(r["u_a"] ** 2, axis=1))
    assert abs(e0 - lumped.U0) <= 1e-4 * lumped.U0
    assert abs(e1 - lumped.U) <= 1e-4 * lumped.U0


def test_changes_bars_match_delta(lumped: pamix.RedesignResult) -> None:
    ax = plots.plot_changes(lumped)
    heights = [p.get_height() for c in ax.containers[1:] for p in c]
    assert np.allclose(heights, lumped.delta)
    plt.close(ax.figure)


def test_structure_colours_the_changed_member(
    frame: pamix.RedesignResult, frame_file: modelfile.ModelFile
) -> None:
    vals = plots._member_changes(frame, frame_file.model)
    assert vals[0] == frame.delta[0] and np.all(vals[1:] == frame.delta[1:])


def test_errors(lumped: pamix.RedesignResult) -> None:
    with pytest.raises(pamix.InputError, match="input"):
        plots.impulse_responses(lumped, input=7)
    with pytest.raises(pamix.InputError, match="equally spaced"):
        plots.impulse_responses(lumped, t=[0.0, 1.0, 3.0])


def test_without_matplotlib_the_message_says_what_to_install(
    lumped: pamix.RedesignResult, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import sys

    from pamix.cli import main

    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'pamix\[plot\]'"):
        plots.plot_changes(lumped)
    path = str(modelfile.example_path(1))
    assert main(["redesign", path, "--quiet", "--plot", str(tmp_path / "x.png")]) == 2
