"""Model generators: counts, determinism, stability of the generated structures."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix.generators import planar_frame, planar_truss, space_truss, truss_as_lumped


@pytest.mark.parametrize(("bays", "stories"), [(1, 1), (3, 2), (6, 5)])
def test_planar_truss_counts(bays: int, stories: int) -> None:
    g = planar_truss(bays, stories)
    assert g.nodes.shape == ((bays + 1) * (stories + 1), 2)
    assert g.members.shape[0] == stories * (bays + 1) + stories * bays + 2 * stories * bays
    assert g.n_free_dofs_truss == 2 * (bays + 1) * stories
    assert len({tuple(sorted(m)) for m in g.members.tolist()}) == g.members.shape[0]


@pytest.mark.parametrize(
    "geom",
    [
        planar_truss(4, 3),
        planar_truss(3, 4, bracing="single"),
        space_truss(4, 1),
        space_truss(3, 2),
    ],
    ids=lambda g: g.name,
)
def test_lumped_truss_is_stable_structure(geom: pamix.generators.Geometry) -> None:
    d = truss_as_lumped(geom)
    K = d["Bk"] @ np.diag(d["k"]) @ d["Bk"].T
    ev = np.linalg.eigvalsh(K)
    assert ev.min() > 1e-8 * ev.max()  # no mechanism once the base is fixed
    assert np.all(d["m"] > 0) and np.all(d["d"] > 0)
    assert d["Bk"].shape == (geom.n_free_dofs_truss, geom.members.shape[0])


def test_unbraced_planar_truss_is_a_mechanism() -> None:
    d = truss_as_lumped(planar_truss(2, 2, bracing="none"))
    K = d["Bk"] @ np.diag(d["k"]) @ d["Bk"].T
    ev = np.linalg.eigvalsh(K)
    assert ev.min() < 1e-10 * ev.max()


def test_generators_are_deterministic() -> None:
    a, b = space_truss(5, 2), space_truss(5, 2)
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.members, b.members)


def test_frame_has_columns_and_beams_only() -> None:
    g = planar_frame(2, 3)
    assert g.members.shape[0] == 3 * 3 + 3 * 2


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: planar_truss(0, 2), "bays"),
        (lambda: planar_truss(2, 2, story=-1.0), "story"),
        (lambda: planar_truss(2, 2, bracing="k"), "bracing"),
        (lambda: space_truss(2.5), "cells"),
    ],
)
def test_bad_arguments(call: object, match: str) -> None:
    with pytest.raises(pamix.InputError, match=match):
        call()  # type: ignore[operator]
