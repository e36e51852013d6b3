"""Notebook views (_repr_html_) and node masses on FE models."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix import fem


def test_result_and_model_html_show_the_numbers() -> None:
    ex = pamix.examples.paper_example(1)
    res = ex.run()
    h = res._repr_html_()
    assert h.startswith("<div>") and "99.71 %" in h and "passed" in h
    for name in res.names:
        assert f">{name}<" in h  # one row per design variable
    assert "<table" in ex.structure._repr_html_()


def test_model_html_escapes_names_and_lists_node_masses() -> None:
    t = fem.Truss(
        [[0, 0], [1, 0], [0, 1]],
        [[0, 1], [1, 2], [0, 2]],
        1.0,
        1.0,
        1.0,
        fixed=[0, 2],
        node_masses={1: (2.0, 3.0)},
        node_names=["a", "<b>", "c"],
    )
    h = t._repr_html_()
    assert "&lt;b&gt;" in h and "<b>" not in h.replace("<b>pamix model</b>", "")
    assert "2, 3" in h
    assert t.node_index("<b>") == 1


def test_node_masses_enter_M_but_no_term() -> None:
    args = ([[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 2], [0, 2]], 1.0, 1.0, 1.0)
    bare = fem.Truss(*args, fixed=[0, 2])
    heavy = fem.Truss(*args, fixed=[0, 2], node_masses={1: 2.5})
    assert np.allclose(heavy.M - bare.M, 2.5 * np.eye(2), rtol=0, atol=1e-15)
    assert np.array_equal(heavy.terms().matrix("mass"), bare.terms().matrix("mass"))
    with pytest.raises(pamix.InputError, match="node_masses: node 7 does not exist"):
        fem.Truss(*args, fixed=[0, 2], node_masses={7: 1.0})
    with pytest.raises(pamix.InputError, match="node_masses: node 1 needs one mass or 2"):
        fem.Truss(*args, fixed=[0, 2], node_masses={1: (1.0, 2.0, 3.0)})
    with pytest.raises(pamix.InputError, match="node_masses: node 1 direction y has mass -1"):
        fem.Truss(*args, fixed=[0, 2], node_masses={1: (1.0, -1.0)})
    with pytest.raises(pamix.InputError, match="mass: expected 'lumped' or 'consistent'"):
        fem.Truss(*args, fixed=[0, 2], mass=["lumped", "wrong", "lumped"])
    # a lumped frame needs rotary inertia at every free rotation
    fr = ([[0, 0], [0, 1]], [[0, 1]], 1.0, 1.0, 1.0, 0.1)
    with pytest.raises(pamix.InputError, match="no mass at node 1 direction rz"):
        fem.Frame2D(*fr, fixed=[0], mass="lumped")
    f = fem.Frame2D(*fr, fixed=[0], mass="lumped", node_masses={1: (0.0, 0.0, 0.01)})
    assert f.M[2, 2] == 0.01 and f.M[0, 0] == 0.5
