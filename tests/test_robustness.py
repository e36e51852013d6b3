"""res.robustness(): gain margins against closed forms, H2/H∞ against closed forms and
scipy, Monte-Carlo counts against an independent per-sample loop, before = after norms."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import pamix
from pamix import control
from pamix.robustness import (
    EXACT_MAX_STATES,
    _describe,
    _state_matrices,
    h2_norm,
    hinf_norm,
    robustness_cli_report,
    stability_interval,
)


def _sdof(m: float, d: float, k: float, g1: float, g2: float) -> tuple[np.ndarray, np.ndarray]:
    """m q'' + d q' + k q = u, u = [g1 g2] (q, q'): A_open and W = B_s G H."""
    A = np.array([[0.0, 1.0], [-k / m, -d / m]])
    W = np.array([[0.0, 0.0], [g1 / m, g2 / m]])
    return A, W


@pytest.mark.parametrize("method", ["exact", "scan"])
def test_gain_interval_of_one_mass_in_closed_form(method: str) -> None:
    # stiffness k − κ g1 > 0 ⇔ κ < k/g1 = 2; damping d + κ·1 > 0 ⇔ κ > 0.2 (d = −0.2)
    lo, hi = stability_interval(*_sdof(1.0, -0.2, 1.0, 0.5, -1.0), method=method)
    assert lo == pytest.approx(0.2, rel=1e-9) and hi == pytest.approx(2.0, rel=1e-9)
    # damped open loop, stabilising feedback: stable for every κ tried
    lo, hi = stability_interval(*_sdof(2.0, 0.1, 1.0, -1.0, -0.5), method=method)
    assert lo == 0.0 and hi == math.inf
    with pytest.raises(pamix.InputError, match="not asymptotically stable"):
        stability_interval(*_sdof(1.0, -1.0, 1.0, 0.0, 0.1), method=method)


def test_gain_interval_with_a_crossing_at_nonzero_frequency() -> None:
    """Example 1 after redesign: an oscillatory mode crosses at κ ≈ 33 (ω ≈ 1.28 rad/s);
    the exact (Kronecker) and the scan method agree, and the crossing is where they say."""
    res = pamix.examples.paper_example(1).run()
    p = res.plant("redesigned")
    A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
    lo_e, hi_e = stability_interval(A, W, "exact")
    lo_s, hi_s = stability_interval(A, W, "scan")
    assert lo_e == lo_s == 0.0
    assert hi_e == pytest.approx(hi_s, rel=1e-8) and 10 < hi_e < 100
    for k, stable in ((hi_e * (1 - 1e-6), True), (hi_e * (1 + 1e-6), False)):
        lam = np.linalg.eigvals(A + k * W)
        assert bool(lam.real.max() < 0) == stable
    lam = np.linalg.eigvals(A + hi_e * W)
    crossing = lam[np.argmax(lam.real)]
    assert abs(crossing.real) < 1e-7 and abs(crossing.imag) > 0.5


def test_h2_and_hinf_of_one_mass_in_closed_form() -> None:
    m, d, k = 2.0, 0.3, 5.0
    A = np.array([[0.0, 1.0], [-k / m, -d / m]])
    Bw = np.array([[0.0], [1.0 / m]])
    # white-noise force of unit intensity: E q² = 1/(2dk), E q'² = 1/(2dm)
    assert h2_norm(A, Bw) == pytest.approx(math.sqrt(1 / (2 * d * k) + 1 / (2 * d * m)), rel=1e-10)
    from scipy.optimize import minimize_scalar

    def neg(w: float) -> float:
        return -math.sqrt(1 + w * w) / abs(k - m * w * w + 1j * d * w)

    w0 = math.sqrt(k / m)
    best = minimize_scalar(
        neg, bounds=(0.5 * w0, 1.5 * w0), method="bounded", options={"xatol": 1e-12}
    )
    hinf, wpk = hinf_norm(A, Bw)
    assert hinf == pytest.approx(-best.fun, rel=1e-8)
    assert wpk == pytest.approx(best.x, rel=1e-4)


def test_hinf_against_scipy_frequency_grid_on_a_random_loop() -> None:
    rng = np.random.default_rng(3)
    A = rng.standard_normal((8, 8))
    A -= (np.linalg.eigvals(A).real.max() + 0.05) * np.eye(8)
    Bw = rng.standard_normal((8, 3))
    hinf, wpk = hinf_norm(A, Bw)
    w = np.concatenate([np.linspace(0, 20, 20001), [wpk]])
    grid = max(
        np.linalg.svd(np.linalg.solve(1j * x * np.eye(8) - A, Bw), compute_uv=False)[0] for x in w
    )
    assert grid <= hinf * (1 + 1e-8) and grid >= hinf * (1 - 1e-8)
    import scipy.linalg as sl

    X = sl.solve_continuous_lyapunov(A, -Bw @ Bw.T)
    assert h2_norm(A, Bw) == pytest.approx(math.sqrt(np.trace(X)), rel=1e-9)


def test_hinf_of_a_structure_by_the_half_size_form_matches_the_full_one() -> None:
    """A structure's first-order form takes the half-size dynamic matrix; the same loop with
    its halves swapped (an orthogonal similarity: the same gains) takes the full solve."""
    from pamix.analysis.robustness import _second_order, _sigma_max
    from pamix.models import first_order

    rng = np.random.default_rng(5)
    nq = 12
    L = rng.standard_normal((nq, nq))
    K = 1e9 * (L @ L.T + nq * np.eye(nq))  # SI-sized stiffness
    M = np.diag(rng.uniform(1.0, 3.0, nq))
    D = 2e-5 * K + 1e-1 * M
    A, Bw = first_order(M, D, K)
    blocks = _second_order(A, Bw)
    assert blocks is not None
    P = np.block([[np.zeros((nq, nq)), np.eye(nq)], [np.eye(nq), np.zeros((nq, nq))]])
    Ap, Bp = P @ A @ P.T, P @ Bw
    assert _second_order(Ap, Bp) is None
    w0 = float(np.abs(np.linalg.eigvals(A).imag).max())
    for w in (0.0, 0.3 * w0, w0):
        assert _sigma_max(A, Bw, w, blocks) == pytest.approx(_sigma_max(Ap, Bp, w), rel=1e-9)
    h, wh = hinf_norm(A, Bw)
    hp, whp = hinf_norm(Ap, Bp)
    assert h == pytest.approx(hp, rel=1e-8)
    assert wh == pytest.approx(whp, rel=1e-4)


@pytest.fixture(scope="module")
def reports() -> dict:
    out = {}
    t0 = time.perf_counter()
    for n in (1, 2, 3):
        res = pamix.examples.paper_example(n).run()
        out[n] = (res, res.robustness(seed=0, samples=1000, errors=(0.01, 0.05, 0.10)))
    out["seconds"] = time.perf_counter() - t0
    return out


def test_examples_1_to_3_norms_equal_before_and_after(reports: dict) -> None:
    for n in (1, 2, 3):
        res, rep = reports[n]
        b, a = rep.before, rep.after
        assert a.h2 == pytest.approx(b.h2, rel=1e-9)  # the ideal loop is kept
        assert a.hinf == pytest.approx(b.hinf, rel=1e-7)
        assert a.abscissa == pytest.approx(b.abscissa, rel=1e-9)
        assert b.power == res.U0 and a.power == res.U and a.power < b.power
        X = res.X  # the redesign's own state correlation: H2² = trace X (X0 = BwBwᵀ)
        assert b.h2**2 == pytest.approx(np.trace(X), rel=1e-9)
        assert set(b.unstable_fraction) == {0.01, 0.05, 0.10}
    # masses change in Example 1 (m3 10 → 5): a force on the lighter structure moves it more
    b, a = reports[1][1].before, reports[1][1].after
    assert b.h2_own_mass == pytest.approx(b.h2, rel=1e-12)
    assert a.h2_own_mass > 1.5 * b.h2_own_mass


def test_examples_take_seconds(reports: dict) -> None:
    assert reports["seconds"] < 20.0  # typically < 1 s (3 examples × 1000 samples × 3 levels)


def test_example1_is_half_of_example2(reports: dict) -> None:
    """Example 1's optimum is Example 2's scaled by 1/2 (the trivial direction, m3 10 → 5):
    every scale-free robustness figure is the same, U is 4x smaller."""
    r1, p1 = reports[1]
    r2, p2 = reports[2]
    assert np.allclose(r1.values, 0.5 * r2.values, rtol=1e-6, atol=1e-9)
    assert r1.U == pytest.approx(r2.U / 4, rel=1e-6)
    assert p1.after.gain_interval[1] == pytest.approx(p2.after.gain_interval[1], rel=1e-6)
    assert p1.after.unstable_count == p2.after.unstable_count


def _independent_counts(res: pamix.RedesignResult, seed: int, samples: int, e: float) -> tuple:
    """Per-sample loop with LumpedStructure and pamix.control.state_space (no batching)."""
    st0 = res._original
    st1 = res.structure
    xi = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(samples, st0.values.size))
    counts = []
    for st, G in ((st0, res.plant("original").G), (st1, res.Ga)):
        v = st.values
        nk, nd, _ = st.sizes
        bad = 0
        for s in range(samples):
            w = v * (1 + e * xi[s])
            p = pamix.LumpedStructure(st.Bk, w[:nk], st.Bd, w[nk : nk + nd], st.Bm, w[nk + nd :])
            A, Bs = control.state_space(p.M, p.D, p.K, res.plant("original").B)
            lam = np.linalg.eigvals(A + Bs @ G @ res.plant("original").H)
            bad += bool(lam.real.max() >= -1e-12 * np.abs(lam).max())
        counts.append(bad)
    return tuple(counts)


def test_monte_carlo_counts_match_an_independent_loop() -> None:
    res = pamix.examples.paper_example(3).run()
    rep = res.robustness(seed=7, samples=300, errors=(0.5, 0.9))
    for e in (0.5, 0.9):
        before, after = _independent_counts(res, 7, 300, e)
        assert rep.before.unstable_count[e] == before
        assert rep.after.unstable_count[e] == after
    assert rep.before.unstable_count[0.9] > 0  # the test can fail: something is unstable
    # gain-entry errors: the second draw of the same generator, nominal structure
    rng = np.random.default_rng(7)
    rng.uniform(-1.0, 1.0, size=(300, res._original.values.size))
    xg = rng.uniform(-1.0, 1.0, size=(300,) + res.Ga.shape)
    for e in (0.5, 0.9):
        for x, p in ((rep.before, res.plant("original")), (rep.after, res.plant("redesigned"))):
            A, Bs = control.state_space(p.M, p.D, p.K, p.B)
            bad = 0
            for s in range(300):
                lam = np.linalg.eigvals(A + Bs @ (p.G * (1 + e * xg[s])) @ p.H)
                bad += bool(lam.real.max() >= -1e-12 * np.abs(lam).max())
            assert x.gain_unstable_count[e] == bad
    assert rep.before.gain_unstable_count[0.9] > 0
    again = res.robustness(seed=7, samples=300, errors=(0.5, 0.9))
    assert again.before.unstable_count == rep.before.unstable_count


def test_fe_elements_rebuild_both_plants() -> None:
    from pamix.studies import placement_problems, truss_tower
    from pamix.sweeps import solve_problem

    truss, D = truss_tower(1, 3)
    probs, pairs, _ = placement_problems(truss, D, nodes=[6, 7])
    res = solve_problem(probs[0])
    assert res.reduction > 0.05
    for group in ("term", "member"):
        el, w0, w1 = _describe(res, group)
        for w, which in ((w0, "original"), (w1, "redesigned")):
            M, Dm, K = el.matrices(w[None, :])
            p = res.plant(which)
            scale = np.abs(p.K).max()
            assert np.abs(M[0] - p.M).max() <= 1e-12 * np.abs(p.M).max()
            assert np.abs(K[0] - p.K).max() <= 1e-12 * scale
            assert np.array_equal(Dm[0], p.D)
    el, _, _ = _describe(res, "member")
    assert el.n_groups == 2 * truss.members.shape[0]  # one stiffness, one mass factor each
    rep = res.robustness(samples=200, errors=(0.05, 0.5), group="member")
    assert rep.after.h2 == pytest.approx(rep.before.h2, rel=1e-8)
    assert rep.before.unstable_count.keys() == {0.05, 0.5}
    assert res.plant("original").M.shape[0] * 2 > EXACT_MAX_STATES  # the scan path ran
    # a result that does not keep its model (pamix.redesign of an FE model on main today)
    import copy

    bare = copy.copy(res)
    bare._original = None
    with pytest.raises(pamix.InputError, match="model=truss"):
        bare.robustness(samples=10)
    again = bare.robustness(samples=200, errors=(0.05, 0.5), group="member", model=truss)
    assert again.after.unstable_count == rep.after.unstable_count
    assert again.before.gain_interval == rep.before.gain_interval
    other, _ = truss_tower(1, 2)
    with pytest.raises(pamix.InputError, match="model: its terms"):
        bare.robustness(samples=10, model=other)


def test_table_plot_cli_and_bad_input(tmp_path: object, reports: dict) -> None:
    res, rep = reports[3]
    txt = rep.table()
    for key in ("gain margin", "unstable, ±5% errors", "H2, ideal", "before (G)", "after (Ga)"):
        assert key in txt
    png = tmp_path / "rob.png"  # type: ignore[operator]
    rep.plot(str(png))
    assert png.stat().st_size > 10_000
    assert "gain interval" in robustness_cli_report(res, samples=50)
    for kw, arg in (
        ({"samples": 0}, "samples"),
        ({"errors": (1.5,)}, "errors"),
        ({"errors": "x"}, "errors"),
        ({"distribution": "cauchy"}, "distribution"),
        ({"group": "node"}, "group"),
        ({"gain_method": "fast"}, "gain_method"),
    ):
        with pytest.raises(pamix.InputError, match=arg):
            res.robustness(**kw)
    normal = res.robustness(samples=100, distribution="normal", errors=(0.3,))
    assert normal.distribution == "normal"


def test_mcnemar_p_value() -> None:
    res = pamix.examples.paper_example(3).run()
    rep = res.robustness(samples=10, errors=(0.1,))
    rep.discordant = {0.1: (0, 0)}
    assert rep.paired_p_value(0.1) == 1.0
    rep.discordant = {0.1: (0, 10)}  # 2 · 0.5¹⁰
    assert rep.paired_p_value(0.1) == pytest.approx(2 / 1024)
    rep.discordant = {0.1: (3, 5)}  # 2 · (1 + 8 + 28 + 56) / 256
    assert rep.paired_p_value(0.1) == pytest.approx(2 * 93 / 256)
    assert "McNemar" in rep.table()


def _chain_loop(q: int, scale: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A lightly damped chain of q masses (frequencies ~ ``scale``), two forces at the first
    masses from positions and velocities of the last ones (not collocated), the gain halved
    until the loop is stable: (A_open, B_s, G H)."""
    rng = np.random.default_rng(seed)
    m = 1.0 + 0.5 * rng.random(q)
    K = scale**2 * (2 * np.eye(q) - np.eye(q, k=1) - np.eye(q, k=-1))
    D = 0.004 / scale * K + 0.002 * scale * np.diag(m)
    B = np.zeros((q, 2))
    B[0, 0] = B[1, 1] = 1.0
    GH = np.zeros((2, 2 * q))
    GH[0, q - 1], GH[1, q - 2] = -0.08 * scale**2, -0.05 * scale**2
    GH[0, 2 * q - 1], GH[1, 2 * q - 2] = -0.05 * scale, 0.03 * scale
    A, Bs = control.state_space(np.diag(m), D, K, B)
    while np.linalg.eigvals(A + Bs @ GH).real.max() >= 0:
        GH *= 0.5
    return A, Bs, GH


def test_transfer_method_agrees_with_the_exact_kronecker_method() -> None:
    """≤ 20 states: the loop transfer and the Kronecker pencils give the same interval."""
    cases = []
    for n in (1, 2, 3):
        res = pamix.examples.paper_example(n).run()
        for which in ("original", "redesigned"):
            p = res.plant(which)
            A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
            cases.append((A, W))
    for q, scale, seed in ((4, 1.0, 0), (6, 50.0, 1), (10, 2e3, 2), (10, 1.0, 3)):
        A, Bs, GH = _chain_loop(q, scale, seed)
        cases.append((A, Bs @ GH))
    finite = 0
    for A, W in cases:
        assert A.shape[0] <= EXACT_MAX_STATES
        exact = stability_interval(A, W, "exact")
        transfer = stability_interval(A, W, "transfer")
        for x, y in zip(exact, transfer):
            if math.isfinite(x) and x > 0:
                finite += 1
                assert y == pytest.approx(x, rel=1e-6)
            else:
                assert x == y
    assert finite >= 4  # the comparison is not only of (0, inf)


def test_transfer_method_agrees_with_bisection_on_the_spectral_abscissa() -> None:
    """Larger loops (40–120 states): the interval of the scan + bisection on the spectral
    abscissa, to 1e-6, in two unit systems (frequencies ~1 and ~3e3 rad/s)."""
    for q, scale, seed in ((20, 1.0, 4), (60, 3e3, 5)):
        A, Bs, GH = _chain_loop(q, scale, seed)
        W = Bs @ GH
        ref = stability_interval(A, W, "scan")
        got = stability_interval(A, W, "transfer", B=Bs, C=GH)
        assert math.isfinite(ref[1])
        for x, y in zip(ref, got):
            if math.isfinite(x) and x > 0:
                assert y == pytest.approx(x, rel=1e-6)
            else:
                assert x == y
        # the same loop on a time scale 1000× slower: the same factors
        slow = stability_interval(A / 1e3, W / 1e3, "transfer")
        assert slow == pytest.approx(got, rel=1e-9)


def test_fe_monte_carlo_flags_match_numpy_batched_spectra() -> None:
    """The core's element and gain flags equal numpy's eigenvalues of the same matrices."""
    from pamix.robustness import _gain_unstable, _unstable_counts
    from pamix.studies import placement_problems, truss_tower
    from pamix.sweeps import solve_problem

    truss, D = truss_tower(1, 3)
    probs, _, _ = placement_problems(truss, D, nodes=[6, 7])
    res = solve_problem(probs[0])
    el, w0, _ = _describe(res, "member")
    p = res.plant("original")
    rng = np.random.default_rng(11)
    xi = rng.uniform(-1, 1, (120, el.n_groups))
    xg = rng.uniform(-1, 1, (120,) + p.G.shape)
    errs = (0.2, 0.6)
    got = _unstable_counts(el, w0, xi, errs, p.B, p.G @ p.H, "uniform")
    A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
    MB = np.linalg.solve(p.M, p.B)
    gg = _gain_unstable(A, MB, p.G, p.H, xg, errs)
    n = p.M.shape[0]
    for e in errs:
        Ms, Ds, Ks = el.matrices(w0[None, :] * (1.0 + e * xi[:, el.groups]))
        low = np.linalg.solve(Ms, (p.B @ p.G @ p.H)[None] - np.concatenate([Ks, Ds], axis=2))
        As = np.zeros((xi.shape[0], 2 * n, 2 * n))
        As[:, :n, n:] = np.eye(n)
        As[:, n:, :] = low
        lam = np.linalg.eigvals(As)
        ref = lam.real.max(axis=-1) >= -1e-12 * np.abs(lam).max(axis=-1)
        assert np.array_equal(got[e], ref)
        Ag = np.repeat(A[None], xg.shape[0], axis=0)
        Ag[:, n:, :] += MB[None] @ (p.G[None] * (1 + e * xg)) @ p.H[None]
        lam = np.linalg.eigvals(Ag)
        ref = lam.real.max(axis=-1) >= -1e-12 * np.abs(lam).max(axis=-1)
        assert np.array_equal(gg[e], ref)
    assert got[0.6].any() or gg[0.6].any()  # something is unstable: the test can fail


@pytest.mark.parametrize("geometry", ["frame", "braced"])
def test_transfer_method_on_example_4(geometry: str) -> None:
    """Example 4 (36 states, three actuators): eigenvalue curves of L(jω) that move far
    between two grid frequencies (an unstable window (0.29, 0.40) below the redesigned
    frame's κ_lo) are followed, and both loops' intervals are the scan's to 1e-6."""
    from pamix.example4 import build
    from pamix.sweeps import solve_problem

    ex = build(geometry=geometry)
    res = solve_problem(ex.problem())
    for which in ("original", "redesigned"):
        p = res.plant(which)
        A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
        ref = stability_interval(A, W, "scan")
        got = stability_interval(A, W, "transfer")
        for x, y in zip(ref, got):
            if math.isfinite(x) and x > 0:
                assert y == pytest.approx(x, rel=1e-6)
            else:
                assert x == y
        # H∞ of the loop (least damping ratio ~1e-3: a sharp peak): not below a fine grid
        nq = p.M.shape[0]
        Bw = np.vstack([np.zeros((nq, nq)), np.linalg.inv(p.M)])
        hinf, wpk = hinf_norm(A + W, Bw)
        grid = max(
            np.linalg.svd(np.linalg.solve(1j * w * np.eye(2 * nq) - A - W, Bw), compute_uv=False)[0]
            for w in np.linspace(0.999 * wpk, 1.001 * wpk, 401)
        )
        assert grid <= hinf * (1 + 1e-8) and grid >= hinf * (1 - 1e-6)


def _space_truss_pd(cells: int, loop: str) -> dict:
    """A small SI space truss with PD feedback from the actuator nodes (collocated) or from
    two mid-span nodes (non-collocated), as in benches/robustness_vs_before.py."""
    from pamix import fem
    from pamix import generators as gen

    geo = gen.space_truss(cells, bays=2)
    E, rho, A = 70e9, 2700.0, 1e-4
    m = fem.Truss(geo.nodes, geo.members, E=E, rho=rho, A=A, fixed=geo.fixed, mass="lumped")
    nn = geo.nodes.shape[0]
    tip = [nn - 1, nn - 9]
    B = gen.point_actuators(m, [(nd, d) for nd in tip for d in (1, 2)])
    if loop == "collocated":
        S = B
    else:
        mid = (cells // 2) * 9 + 8
        S = gen.point_actuators(m, [(nd, d) for nd in (mid, mid - 8) for d in (1, 2)])
    kp = 0.006 * E * A
    kd = 0.18 * np.sqrt(0.02 * E * A * rho * A * 2.5)
    k = B.shape[1]
    G = -np.hstack([kp * np.eye(k), kd * np.eye(k)])
    Z = np.zeros_like(S.T)
    H = np.block([[S.T, Z], [Z, S.T]])
    x0 = m.design_values("area")
    D = m.damping(0.02, modes=(0, -1))
    return dict(model=m, B=B, H=H, G=G, D=D, variables="area", lower=0.5 * x0, upper=2 * x0)


@pytest.mark.parametrize("loop", ["collocated", "noncollocated"])
def test_sample_flags_match_numpy_spectra(loop: str) -> None:
    """PD loops on a space truss — collocated (element samples decided by the energy
    certificate) and non-collocated (gain samples decided by the winding count of the
    nominal loop's transfer) — give the flags of numpy's eigenvalues of the same matrices,
    for element and gain errors, with unstable samples among them."""
    import warnings

    from pamix.robustness import _gain_unstable, _unstable_counts

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pamix.NoFeasibleChangeWarning)
        res = pamix.redesign(**_space_truss_pd(2, loop))
    el, w0, _ = _describe(res, "term")
    p = res.plant("original")
    rng = np.random.default_rng(5)
    xi = rng.uniform(-1, 1, (30, el.n_groups))
    xg = rng.uniform(-1, 1, (30,) + p.G.shape)
    n = p.M.shape[0]
    errs = (0.05, 0.9)
    A, W = _state_matrices(p.M, p.D, p.K, p.B, p.G, p.H)
    G = p.G
    hi = stability_interval(A, W)[1]
    if np.isfinite(hi):
        # near the upper end of the gain interval, so that gain errors destabilise
        G = 0.97 * hi * p.G
    MB = np.linalg.solve(p.M, p.B)
    got = _unstable_counts(el, w0, xi, errs, p.B, p.G @ p.H, "uniform")
    gg = _gain_unstable(A, MB, G, p.H, xg, errs)
    unstable = 0
    for e in errs:
        Ms, Ds, Ks = el.matrices(w0[None, :] * (1.0 + e * xi[:, el.groups]))
        low = np.linalg.solve(Ms, (p.B @ p.G @ p.H)[None] - np.concatenate([Ks, Ds], axis=2))
        As = np.zeros((xi.shape[0], 2 * n, 2 * n))
        As[:, :n, n:] = np.eye(n)
        As[:, n:, :] = low
        lam = np.linalg.eigvals(As)
        ref = lam.real.max(axis=-1) >= -1e-12 * np.abs(lam).max(axis=-1)
        assert np.array_equal(got[e], ref)
        Ag = np.repeat(A[None], xg.shape[0], axis=0)
        Ag[:, n:, :] += MB[None] @ (G[None] * (1 + e * xg)) @ p.H[None]
        lam = np.linalg.eigvals(Ag)
        ref = lam.real.max(axis=-1) >= -1e-12 * np.abs(lam).max(axis=-1)
        assert np.array_equal(gg[e], ref)
        unstable += int(ref.sum())
    if loop == "noncollocated":
        assert 0 < unstable < len(errs) * xg.shape[0], unstable


_THREADS_SCRIPT = """
import warnings, sys
import numpy as np, pamix
sys.path.insert(0, {tests!r})
from test_robustness import _space_truss_pd
warnings.simplefilter("ignore")
for loop in ("collocated", "noncollocated"):
    res = pamix.redesign(**_space_truss_pd(2, loop))
    rep = res.robustness(seed=3, samples=24, errors=(0.05, 0.6))
    for x in (rep.before, rep.after):
        print(loop, repr(x.gain_interval), x.unstable_count, x.gain_unstable_count,
              repr(x.h2), repr(x.hinf))
    print(sorted(rep.discordant.items()), sorted(rep.gain_discordant.items()))
"""


def test_robustness_identical_on_one_and_two_threads() -> None:
    """The same seed gives the same figures, to the last bit, on 1 and 2 core threads."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = _THREADS_SCRIPT.format(tests=str(Path(__file__).resolve().parent))
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        r = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        outs.append(r.stdout)
    assert outs[0] == outs[1]
    assert outs[0].count("collocated") == 4 and "inf" in outs[0]
