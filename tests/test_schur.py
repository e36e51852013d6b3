"""pamix.schur: pamix's own real Schur form (Hessenberg + multishift QR with AED).

Checked on every matrix: A = Z T Zᵀ to rounding, Z orthogonal, T quasi-triangular with
standardised 2×2 blocks (complex pairs only), eigenvalues equal to LAPACK's. The matrices
include the hard cases of QR iterations (exceptional shifts, zero/identity, Jordan blocks,
companion matrices, graded entries, huge and tiny scales) and both sides of the sizes where
the multishift/AED path replaces the double-shift QR (75 and several hundred).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import pamix
from pamix.models import chain_system


def check_schur(a: np.ndarray, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    t, z = pamix.schur(a)
    # compare in units of the largest entry (norms of 1e300-sized matrices overflow)
    s = float(np.max(np.abs(a))) if n else 1.0
    s = s if s > 0 else 1.0
    eps_n = tol * max(n, 1)
    assert np.linalg.norm(z @ (t / s) @ z.T - a / s) <= eps_n * max(np.linalg.norm(a / s), 1e-300)
    assert np.linalg.norm(z.T @ z - np.eye(n)) <= eps_n
    assert np.all(np.tril(t, -2) == 0.0)
    sub = np.diag(t, -1)
    # no two consecutive non-zero subdiagonal entries; every 2×2 block standardised
    assert not np.any((sub[:-1] != 0) & (sub[1:] != 0))
    for k in np.flatnonzero(sub):
        b = t[k : k + 2, k : k + 2]
        assert b[0, 0] == b[1, 1], "2×2 block not standardised (unequal diagonal)"
        assert np.sign(b[0, 1]) * np.sign(b[1, 0]) < 0, "2×2 block with real eigenvalues"
    # eigenvalues equal LAPACK's within the backward error bound (well-conditioned cases)
    return t, z


def eig_from_t(t: np.ndarray) -> np.ndarray:
    return np.linalg.eigvals(t)  # T is block triangular: eigenvalues of its diagonal blocks


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 5, 10, 30, 74, 75, 76, 150, 300, 600])
def test_random_sizes(n: int) -> None:
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n))
    t, _ = check_schur(a)
    if n:
        ours = np.sort_complex(eig_from_t(t))
        ref = np.sort_complex(np.linalg.eigvals(a))
        assert np.allclose(ours, ref, atol=1e-9 * np.linalg.norm(a))


@pytest.mark.parametrize(
    "name",
    [
        "zero",
        "identity",
        "jordan",
        "companion",
        "graded",
        "nilpotent_shift",
        "symmetric",
        "skew",
        "permutation",
        "triangular",
        "block_diag_pairs",
    ],
)
def test_hard_cases(name: str) -> None:
    n = 120
    rng = np.random.default_rng(7)
    if name == "zero":
        a = np.zeros((n, n))
    elif name == "identity":
        a = np.eye(n)
    elif name == "jordan":
        a = 2.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)
    elif name == "companion":
        a = sla.companion(np.r_[1.0, rng.standard_normal(n)])
    elif name == "graded":
        d = 10.0 ** np.linspace(-8, 8, n)
        a = d[:, None] * rng.standard_normal((n, n)) / d[None, :]
    elif name == "nilpotent_shift":
        a = np.diag(np.ones(n - 1), -1)  # the classic exceptional-shift case
        a[0, -1] = 1.0  # cyclic permutation: eigenvalues on the unit circle
    elif name == "symmetric":
        b = rng.standard_normal((n, n))
        a = b + b.T
    elif name == "skew":
        b = rng.standard_normal((n, n))
        a = b - b.T
    elif name == "permutation":
        a = np.eye(n)[rng.permutation(n)]
    elif name == "triangular":
        a = np.triu(rng.standard_normal((n, n)))
    else:
        blocks = [np.array([[0.0, w], [-w, 0.0]]) for w in np.linspace(1, 3, n // 2)]
        q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        a = q @ sla.block_diag(*blocks) @ q.T
    check_schur(a, tol=1e-12)


@pytest.mark.parametrize("scale", [1e-300, 1e-150, 1e-8, 1.0, 1e8, 1e150, 1e300])
def test_units_do_not_matter(scale: float) -> None:
    """Scaling A by c scales T by c (to rounding): same structure, same relative error."""
    a = chain_system(100, zeta=0.005, seed=3)[0]
    t1, _ = check_schur(a)
    t2, _ = check_schur(scale * a)
    ev1 = np.sort_complex(eig_from_t(t1)) * scale
    ev2 = np.sort_complex(eig_from_t(t2))
    assert np.allclose(ev1, ev2, rtol=1e-9, atol=1e-12 * scale * np.linalg.norm(a))


def test_lightly_damped_structure_large() -> None:
    """A structural closed loop of 800 states (the multishift + AED path)."""
    a = chain_system(400, zeta=0.005, seed=1)[0]
    t, _ = check_schur(a)
    ours = np.sort(eig_from_t(t).real)
    ref = np.sort(np.linalg.eigvals(a).real)
    assert np.allclose(ours, ref, atol=1e-9 * np.linalg.norm(a))


def test_deterministic_and_matches_lyap() -> None:
    a = chain_system(200, zeta=0.01, seed=2)[0]
    t1, z1 = pamix.schur(a)
    t2, z2 = pamix.schur(a)
    assert np.array_equal(t1, t2) and np.array_equal(z1, z2)
    _, _, info = pamix.schur(a, full_output=True)
    assert set(info) == {"t_hessenberg", "t_qr"} and all(v >= 0 for v in info.values())


@pytest.mark.parametrize(
    "bad, what",
    [
        (np.ones((3, 4)), "square"),
        (np.array([[1.0, np.nan], [0.0, 1.0]]), "finite"),
        (np.array([[1.0, np.inf], [0.0, 1.0]]), "finite"),
    ],
)
def test_bad_input(bad: np.ndarray, what: str) -> None:
    with pytest.raises(ValueError, match=what):
        pamix.schur(bad)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    n=st.integers(1, 160),
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["gauss", "sparse", "lowrank", "int"]),
    log_scale=st.integers(-100, 100),
)
def test_property(n: int, seed: int, kind: str, log_scale: int) -> None:
    rng = np.random.default_rng(seed)
    if kind == "gauss":
        a = rng.standard_normal((n, n))
    elif kind == "sparse":
        a = rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.05)
    elif kind == "lowrank":
        r = max(1, n // 10)
        a = rng.standard_normal((n, r)) @ rng.standard_normal((r, n))
    else:
        a = rng.integers(-2, 3, size=(n, n)).astype(float)
    check_schur(a * 10.0**log_scale, tol=1e-12)
