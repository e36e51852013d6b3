"""Full-state sensors: ``H="full state"``, ``H=None`` and an identity array are one problem
(the identity is never formed), and an equivalent non-identity H (a permutation of the state,
G permuted to match) gives the same answer through the general path."""

from __future__ import annotations

import numpy as np
import pytest

import pamix
from pamix.generators import fe_tower_problem


@pytest.mark.parametrize("kind", ["truss", "frame"])
def test_full_state_forms_agree(kind: str) -> None:
    p = fe_tower_problem(6, kind)
    n = p["G"].shape[1]
    assert np.array_equal(p["H"], np.eye(n))
    ref = pamix.redesign(**p)
    for H in ("full state", None):
        r = pamix.redesign(**{**p, "H": H})
        assert r.U == ref.U and r.U0 == ref.U0  # the same computation, bit for bit
        assert np.array_equal(r.delta, ref.delta) and np.array_equal(r.Ga, ref.Ga)
        assert r.check()
    # H = P (a permutation of x, not the identity), G P: the same controller u = G x
    perm = np.random.default_rng(3).permutation(n)
    P = np.eye(n)[perm]
    r = pamix.redesign(**{**p, "H": P, "G": p["G"] @ P.T})
    assert abs(r.U0 - ref.U0) <= 1e-10 * ref.U0
    assert abs(r.U - ref.U) <= 1e-8 * ref.U0
    assert np.abs(r.delta - ref.delta).max() <= 1e-7 * np.abs(ref.delta).max()
    assert np.allclose(r.Ga @ P, ref.Ga, rtol=0, atol=1e-8 * np.abs(ref.Ga).max())
    assert r.check()


def test_full_state_reuse_and_bad_sensor_names() -> None:
    p = fe_tower_problem(4, "truss")
    first = pamix.redesign(**{**p, "H": "full state"})
    again = pamix.redesign(**p, reuse=first)  # the identity array is the same loop
    assert abs(again.U - first.U) <= 1e-12 * first.U0  # X reused (round trip of its frame)
    with pytest.raises(pamix.InputError, match="H: expected an array or 'full state'"):
        pamix.redesign(**{**p, "H": "all"})
    with pytest.raises(pamix.InputError, match="G: expected shape"):
        pamix.redesign(**{**p, "H": "full state", "G": p["G"][:, :3]})
