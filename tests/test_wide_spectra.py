"""Wide-spectrum structural loops in several unit systems: decided by the equation's own
conditioning, never refused for the norm of an unbalanced state matrix."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sl

import pamix
from pamix.control import state_space
from pamix.generators import UNIT_SYSTEMS, wide_spectrum_tower

UNITS = list(UNIT_SYSTEMS)


def tower_loop(stories: int, bay: float, story: float, units: str = "SI"):
    """The tower of :func:`pamix.generators.wide_spectrum_tower` and its ideal loop:
    (model, D, B, G, Acl, X0) in the given units."""
    p = wide_spectrum_tower(stories, bay, story, units=units)
    truss, D, B, G = p["model"], p["D"], p["B"], p["G"]
    Aq, Bs = state_space(truss.M, D, truss.K, B)
    Acl = Aq + Bs @ G
    n = Acl.shape[0] // 2
    Minv = np.linalg.inv(truss.M)
    X0 = np.zeros_like(Acl)
    X0[n:, n:] = Minv @ Minv.T
    return truss, D, B, G, Acl, X0


def balanced_reference(Acl: np.ndarray, X0: np.ndarray) -> np.ndarray:
    """scipy's Bartels–Stewart on LAPACK's balancing of Acl (an independent solver)."""
    Ab, (s, _) = sl.matrix_balance(Acl, permute=False, separate=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        Xb = sl.solve_continuous_lyapunov(Ab, -(X0 / s[:, None]) / s[None, :])
    return Xb * s[:, None] * s[None, :]


@pytest.mark.parametrize("units", UNITS)
def test_400_state_tower_solves_in_every_unit_system(units: str) -> None:
    # 50 storeys of 0.02 m × 1 m: ‖Acl‖_F ~ 1e10 in SI, five orders above its spectrum.
    *_, Acl, X0 = tower_loop(50, 1.0, 0.02, units)
    assert Acl.shape == (400, 400)
    ev = np.linalg.eigvals(Acl)
    assert ev.real.max() < 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", pamix.AccuracyWarning)
        X, info = pamix.lyap(Acl, X0, full_output=True)
    Xr = balanced_reference(Acl, X0)
    err = np.linalg.norm(X - Xr) / np.linalg.norm(Xr)
    assert err <= 1e-8, err
    # the spectral estimate matches the spectrum numpy computes, in every unit system alike
    sep = min(abs(a + b) for a in ev for b in ev)
    T = UNIT_SYSTEMS[units][1]
    assert info["separation"] == pytest.approx(sep, rel=1e-6)
    assert info["condition"] == pytest.approx(2 * abs(ev).max() / sep, rel=1e-6)
    assert 9 < info["digits"] < 13
    assert info["balanced_norm"] < 30 * info["spectral_radius"]  # unit-free: ‖Â‖ at the spectrum
    assert info["residual"] <= 1e-14
    assert info["spectral_radius"] * T == pytest.approx(abs(ev).max() * T, rel=1e-9)


def test_400_state_tower_redesigns() -> None:
    red = []
    for units in ("SI", "lbf-in"):
        res = pamix.redesign(**wide_spectrum_tower(50, 1.0, 0.02, units=units))
        assert res.check().ok
        red.append(1 - res.U / res.U0)
    assert red[0] == pytest.approx(red[1], rel=1e-9)
    assert res.U <= res.U0


def test_refinement_is_reported_and_kept_small() -> None:
    # a lightly damped, wide-spectrum loop is refined once; the step is small
    *_, Acl, X0 = tower_loop(30, 0.05, 1.0)
    X, info = pamix.lyap(Acl, X0, full_output=True)
    assert info["digits"] < 10 and info["refined"]
    assert 0 < info["correction"] < 1e-4
    R = Acl @ X + X @ Acl.T + X0
    assert np.isfinite(X).all() and np.linalg.norm(R) < 1e-6 * np.linalg.norm(Acl) * np.linalg.norm(
        X
    )


def test_noise_is_refused_with_the_estimate() -> None:
    # λ = ±i·ω with a damping far below rounding: X would be noise
    w = 1e3
    A = np.array([[0.0, 1.0], [-(w**2), -1e-17 * w]])
    with pytest.raises(pamix.SingularProblemError, match="noise"):
        pamix.lyap(A, np.eye(2))


def test_few_digits_warn() -> None:
    # damping ratio 1e-11: about 5 digits left, returned with an AccuracyWarning
    w = 1.0
    A = np.array([[0.0, 1.0], [-(w**2), -2e-11 * w]])
    with pytest.warns(pamix.AccuracyWarning, match="significant digits"):
        X, info = pamix.lyap(A, np.diag([0.0, 1.0]), full_output=True)
    assert info["digits"] < 6
    c = 2e-11 * w
    exact = np.diag([1 / (2 * c * w**2), 1 / (2 * c)])  # X of a unit-mass oscillator
    assert np.allclose(X, exact, rtol=1e-4)


@pytest.mark.parametrize("units", ["SI", "lbf-in"])
def test_redesign_reports_the_ideal_loops_digits_as_lyap_does(units: str) -> None:
    # the redesign's condition estimate is pamix.lyap's on the same loop (spectral: the
    # frame's similarity and time scale leave it unchanged), in every unit system
    res = pamix.redesign(**wide_spectrum_tower(50, 1.0, 0.02, units=units))
    *_, Acl, X0 = tower_loop(50, 1.0, 0.02, units)
    _, info = pamix.lyap(Acl, X0, full_output=True)
    assert res.lyapunov == "general"
    assert res.lyap_condition == pytest.approx(info["condition"], rel=1e-6)
    assert res.lyap_digits == pytest.approx(info["digits"], rel=1e-6)
    assert f"about {res.lyap_digits:.1f} digits" in res.summary()


@pytest.mark.parametrize("units", ["SI", "lbf-in"])
def test_refine_option_forces_and_skips_the_step(units: str) -> None:
    # refine=None decides by the digit estimate; True and False override it. The refined X
    # is the balanced reference's to 1e-8 as the unrefined one is.
    *_, Acl, X0 = tower_loop(50, 1.0, 0.02, units)
    Xr = balanced_reference(Acl, X0)
    X0_, i0 = pamix.lyap(Acl, X0, full_output=True)
    X1, i1 = pamix.lyap(Acl, X0, full_output=True, refine=True)
    assert not i0["refined"] and i0["correction"] == 0
    assert i1["refined"] and 0 < i1["correction"] < 1e-8
    for X in (X0_, X1):
        assert np.linalg.norm(X - Xr) <= 1e-8 * np.linalg.norm(Xr)
    *_, Aw, Qw = tower_loop(30, 0.05, 1.0, units)
    _, iw = pamix.lyap(Aw, Qw, full_output=True, refine=False)
    assert iw["digits"] < 10 and not iw["refined"]
    with pytest.raises(ValueError, match="refine"):
        pamix.lyap(Acl, X0, refine="yes")  # type: ignore[arg-type]
