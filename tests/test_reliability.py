"""Reliability: threads, Ctrl-C, memory limits, determinism."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import pamix
from pamix.scaling import truss_problem

HERE = os.path.dirname(__file__)


def _digest(res: pamix.RedesignResult) -> str:
    h = hashlib.sha256()
    for a in (res.delta, res.Ga, np.array([res.U, res.U0])):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _problems(n: int = 10) -> list[dict]:
    sizes = [(1, 2), (2, 2), (1, 3), (2, 3), (3, 3), (2, 4), (1, 5), (3, 4), (2, 5), (4, 4)]
    return [truss_problem(*sizes[i % len(sizes)]) for i in range(n)]


def test_thread_pool_results_are_bit_identical_to_serial() -> None:
    """4 threads × 10 problems: the GIL is released during the solve, results do not change."""
    probs = _problems(10)
    serial = [_digest(pamix.redesign(**p)) for p in probs]
    with ThreadPoolExecutor(max_workers=4) as ex:
        threaded = list(ex.map(lambda p: _digest(pamix.redesign(**p)), probs))
    assert threaded == serial
    rng = np.random.default_rng(3)
    mats = [rng.standard_normal((60, 60)) / 8 - 1.2 * np.eye(60) for _ in range(10)]
    xs = [pamix.lyap(a, np.eye(60)) for a in mats]
    with ThreadPoolExecutor(max_workers=4) as ex:
        xt = list(ex.map(lambda a: pamix.lyap(a, np.eye(60)), mats))
    assert all(np.array_equal(a, b) for a, b in zip(xs, xt))


def _run(code: str, env: dict | None = None, timeout: float = 120) -> str:
    e = dict(os.environ)
    e.update(env or {})
    p = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=e,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    return p.stdout


DIGEST = """
import hashlib, numpy as np, pamix
from pamix.scaling import truss_problem
from pamix.generators import fe_tower_problem
h = hashlib.sha256()
for prob in (truss_problem(3, 8), fe_tower_problem(30, "truss")):
    for kw in ({}, {"subspace": "structured", "products": "matrix_free"}):
        r = pamix.redesign(**prob, **kw)
        for a in (r.delta, r.Ga, r.X):
            h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_same_bits_on_every_run_and_thread_count() -> None:
    """The core splits its work into as many tasks as the machine has cores, whatever size
    rayon's pool has, so the sums run in the same order with 1 thread or 2."""
    one = _run(DIGEST, {"RAYON_NUM_THREADS": "1"})
    two = _run(DIGEST, {"RAYON_NUM_THREADS": "2"})
    again = _run(DIGEST, {"RAYON_NUM_THREADS": "2"})
    assert one == two == again


INTERRUPT = """
import os, signal, threading, time, numpy as np, pamix
from pamix.scaling import truss_problem
def timed(f):
    t0 = time.perf_counter()
    threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    try:
        f()
        return "finished", time.perf_counter() - t0
    except KeyboardInterrupt:
        return "interrupted", time.perf_counter() - t0
n = 1400
rng = np.random.default_rng(0)
A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
print(*timed(lambda: pamix.lyap(A, np.eye(n))))
prob = truss_problem(8, 40)
print(*timed(lambda: pamix.redesign(**prob)))
X = pamix.lyap(A[:40, :40], np.eye(40))  # the interpreter is still usable
print("usable", X.shape[0])
"""


def test_ctrl_c_stops_a_long_solve_within_a_second() -> None:
    out = _run(INTERRUPT).split("\n")
    for line in out[:2]:
        what, secs = line.split()
        assert what == "interrupted" and float(secs) < 0.3 + 1.0, out
    assert out[2] == "usable 40"


def test_a_solve_larger_than_the_machine_is_refused_before_allocating() -> None:
    """Explicit products over 150,000 terms would need ~720 GB: MemoryError, not an OOM kill."""
    nq, nt = 6, 150_000
    rng = np.random.default_rng(0)
    terms = np.zeros((nq, nt))
    terms[rng.integers(0, nq, nt), np.arange(nt)] = 1.0
    st = pamix.LumpedStructure(
        Bk=terms[:, : nt // 3],
        k=np.ones(nt // 3),
        Bd=terms[:, nt // 3 : 2 * nt // 3],
        d=np.full(nt // 3, 0.01),
        Bm=np.eye(nq),
        m=np.ones(nq),
    )
    B = np.eye(nq)[:, :2]
    G = -np.hstack([B.T, B.T])
    with pytest.raises(MemoryError, match=r"redesign: needs about .* GB .* available"):
        pamix.redesign(st, B=B, H=np.eye(2 * nq), G=G, products="explicit", subspace="dense")


def test_lyap_states_its_quality() -> None:
    rng = np.random.default_rng(5)
    A = rng.standard_normal((30, 30)) / 6 - 1.5 * np.eye(30)
    Q = np.eye(30)
    X, info = pamix.lyap(A, Q, full_output=True)
    assert np.array_equal(X, pamix.lyap(A, Q))
    assert info["residual"] <= 1e-10
    assert abs(info["residual"] - pamix.lyap_residual(A, X, Q)) <= 1e-15
    nx = np.linalg.norm(X)
    assert np.isclose(info["condition_lower_bound"], 2 * np.linalg.norm(A) * nx / np.sqrt(30))
    assert np.isclose(info["max_re_eig"], np.linalg.eigvals(A).real.max(), atol=1e-12)
    assert all(info[k] >= 0 for k in ("t_schur", "t_transform", "t_solve", "t_back"))
