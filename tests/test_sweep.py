"""pamix.sweep: serial, process pool and a local Dask cluster agree bit for bit; failures
stay in their slot; models, problems and results pickle exactly; shared inputs go once."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import pamix
from pamix.studies import placement_problems, truss_tower
from pamix.sweeps import expand, process_pool, solve_problem


def _problems() -> list[dict]:
    """Examples 1–3, three methods, bounds varied, one bad problem in the middle."""
    out = []
    for n in (1, 2, 3):
        ex = pamix.examples.paper_example(n)
        for method in ("exact", "algorithm1", "algorithm2"):
            out.append(dict(model=ex.structure, **ex.kwargs(), method=method))
    ex = pamix.examples.paper_example(1)
    lo = ex.lower.copy()
    for m3 in (6.0, 7.0):
        lo[-1] = m3
        out.append(dict(model=ex.structure, B=ex.B, H=ex.H, G=ex.G, lower=lo.copy()))
    out.insert(5, dict(model=ex.structure, B=ex.B, H=ex.H, G=ex.G[:, :4]))  # wrong G shape
    ex2 = pamix.examples.paper_example(2)
    out.append(dict(model=ex2.structure, **ex2.kwargs()))  # a model used by one problem only
    return out


BAD = 5


def _same(a: object, b: object) -> None:
    """Bit-for-bit equality of two outcomes (results, or exceptions of the same type/text)."""
    if isinstance(a, BaseException):
        assert type(a) is type(b) and str(a) == str(b)
        return
    assert isinstance(b, pamix.RedesignResult)
    for name in ("U0", "U", "U_qp", "iterations", "converged", "message", "method", "names"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("delta", "w", "Ga", "X", "P", "q", "EtE", "history", "s", "lower", "upper"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), name
        assert x.tobytes() == y.tobytes(), name  # bit for bit (also NaN/−0 patterns)
    assert a.kkt.keys() == b.kkt.keys()


@pytest.fixture(scope="module")
def serial() -> list:
    return pamix.sweep(_problems(), progress=False)


def test_serial_sweep_is_redesign_in_order_and_fails_alone(serial: list) -> None:
    probs = _problems()
    assert len(serial) == len(probs)
    for i, (p, r) in enumerate(zip(probs, serial)):
        if i == BAD:
            assert isinstance(r, pamix.InputError) and "G" in str(r)
            assert any("problem 5" in note for note in getattr(r, "__notes__", ["problem 5"]))
            continue
        kw = {k: v for k, v in p.items() if k != "model"}
        _same(pamix.redesign(p["model"], **kw), r)
    # the bounds variations did something: m3 >= 6, 7 cost more power than m3 >= 5
    assert serial[-3].U > serial[0].U and serial[-2].U > serial[-3].U


def test_pickle_round_trips_exactly(serial: list) -> None:
    ex = pamix.examples.paper_example(1)
    st = pickle.loads(pickle.dumps(ex.structure))
    for name in ("Bk", "Bd", "Bm", "k", "d", "m"):
        assert getattr(st, name).tobytes() == getattr(ex.structure, name).tobytes()
    truss, D = truss_tower(1, 2)
    t2 = pickle.loads(pickle.dumps(truss))
    assert t2.M.tobytes() == truss.M.tobytes() and t2.K.tobytes() == truss.K.tobytes()
    a, b = t2.terms(), truss.terms()
    assert a.vectors.tobytes() == b.vectors.tobytes()
    assert a.weights.tobytes() == b.weights.tobytes()
    assert np.array_equal(a.kind, b.kind) and t2.dofs == truss.dofs
    for r in serial:
        r2 = pickle.loads(pickle.dumps(r))
        _same(r, r2)
        if isinstance(r, pamix.RedesignResult):
            for which in ("original", "redesigned"):
                for x, y in zip(r.plant(which), r2.plant(which)):
                    assert x.tobytes() == y.tobytes()
            assert r2.summary() == r.summary()
    probs = _problems()
    p2 = pickle.loads(pickle.dumps(probs))
    assert all(p.keys() == q.keys() for p, q in zip(probs, p2))


def test_process_pool_equals_serial_and_guards_fork(serial: list) -> None:
    with process_pool(2) as pool:
        par = pamix.sweep(_problems(), executor=pool, progress=False)
        par3 = pamix.sweep(_problems(), executor=pool, progress=False, chunksize=3)
    for a, b, c in zip(serial, par, par3):
        _same(a, b)
        _same(a, c)
    assert isinstance(par[BAD], pamix.InputError) and isinstance(par3[BAD], pamix.InputError)
    import multiprocessing as mp

    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as pool:
        with pytest.raises(pamix.InputError, match="executor: .*fork"):
            pamix.sweep(_problems()[:2], executor=pool, progress=False)


class _Recording(ProcessPoolExecutor):
    """Records the pickled size of every task's arguments."""

    def __init__(self, *a: object, **k: object) -> None:
        super().__init__(*a, **k)
        self.sizes: list[int] = []

    def submit(self, fn, /, *args, **kwargs):  # noqa: ANN001, ANN201
        self.sizes.append(len(pickle.dumps(args)))
        return super().submit(fn, *args, **kwargs)


def test_shared_model_and_big_arrays_travel_once_to_a_process_pool() -> None:
    truss, D = truss_tower(1, 3)
    probs, pairs, fails = placement_problems(truss, D, nodes=[2, 3, 4, 5])
    assert not fails and len(probs) == 6
    import multiprocessing as mp

    per_task_full = len(pickle.dumps(probs[0]))
    with _Recording(2, mp_context=mp.get_context("spawn")) as pool:
        par = pamix.sweep(probs, executor=pool, progress=False)
        sizes = pool.sizes
    ser = pamix.sweep(probs, progress=False)
    for a, b in zip(ser, par):
        _same(a, b)
    # the model and H (one object, 24 KiB) are handles: a task is a fraction of a full problem
    assert max(sizes) < 0.5 * per_task_full, (sizes, per_task_full)
    with _Recording(2, mp_context=mp.get_context("spawn")) as pool:
        pamix.sweep(probs, executor=pool, progress=False, share="none")
        assert min(pool.sizes) >= per_task_full * 0.9


def test_fe_problems_match_direct_redesign_terms() -> None:
    truss, D = truss_tower(1, 2)
    probs, pairs, _ = placement_problems(truss, D)
    res = pamix.sweep(probs, executor=ThreadPoolExecutor(2), progress=True)
    tr = truss.terms()
    for p, r in zip(probs, res):
        assert isinstance(r, pamix.RedesignResult)
        direct = pamix.redesign_terms(
            truss.M,
            D,
            truss.K,
            p["B"],
            p["H"],
            p["G"],
            terms=tr.vectors,
            kinds=np.where(tr.kind == "mass", 2, 0),
            s=truss.A,
            T=truss.linking(variable="area"),
            lower=p["lower"],
            upper=p["upper"],
        )
        assert direct.U == r.U and np.array_equal(direct.delta, r.delta)
        assert r.check()
    # members restricts the design variables; bad keywords fail in their slot
    p = dict(probs[0], members=[0, 1], lower=0.2, upper=[5.0, 4.0])
    r = solve_problem(p)
    assert r.delta.shape == (2,) and r.names == ["A1", "A2"]
    r = pamix.sweep([dict(p, upper=[5.0] * 10)], progress=False)[0]
    assert isinstance(r, pamix.InputError) and "upper" in str(r)
    bad = pamix.sweep([dict(probs[0], law="cubic"), dict(probs[0], colour=1)], progress=False)
    assert isinstance(bad[0], pamix.InputError) and "law" in str(bad[0])
    assert isinstance(bad[1], pamix.InputError) and "colour" in str(bad[1])


def test_bad_input_is_rejected_before_running() -> None:
    with pytest.raises(pamix.InputError, match=r"problems\[1\]: the model"):
        pamix.sweep([{"model": 1}, {"B": 1}], progress=False)
    with pytest.raises(pamix.InputError, match=r"problems\[0\]: expected a dict"):
        pamix.sweep([3], progress=False)
    with pytest.raises(pamix.InputError, match="executor"):
        pamix.sweep([], executor=object(), progress=False)  # type: ignore[arg-type]
    for bad in (0, 1.5, True):
        with pytest.raises(pamix.InputError, match="chunksize"):
            pamix.sweep([], chunksize=bad, progress=False)  # type: ignore[arg-type]
    with pytest.raises(pamix.InputError, match="share"):
        pamix.sweep([], share="some", progress=False)
    r = pamix.sweep([{"model": "frame.toml"}], progress=False)
    assert isinstance(r[0], pamix.InputError) and "model" in str(r[0])
    assert pamix.sweep([], progress=False) == []


def test_expand_grid_and_variations() -> None:
    base = {"model": 0, "method": "exact", "lower": 0.0}
    ps = expand(base, [{"lower": 1.0}, {"lower": 2.0}], {"method": ["a", "b", "c"]})
    assert [(p["lower"], p["method"]) for p in ps] == [
        (1.0, "a"),
        (1.0, "b"),
        (1.0, "c"),
        (2.0, "a"),
        (2.0, "b"),
        (2.0, "c"),
    ]
    assert expand(base) == [base]
    with pytest.raises(pamix.InputError, match="grid.method"):
        expand(base, grid={"method": "exact"})


# ---- Dask ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_client():  # noqa: ANN201
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_dask_local_cluster_equals_serial_bit_for_bit(serial: list, dask_client) -> None:  # noqa: ANN001
    from dask.distributed import Future

    assert len(dask_client.scheduler_info()["workers"]) == 2
    submitted = []
    orig = dask_client.submit

    def recording_submit(fn, *args, **kwargs):  # noqa: ANN001, ANN202
        submitted.append(args)
        return orig(fn, *args, **kwargs)

    dask_client.submit = recording_submit
    try:
        par = pamix.sweep(_problems(), executor=dask_client.get_executor(), progress=False)
    finally:
        dask_client.submit = orig
    assert len(par) == len(serial)
    for a, b in zip(serial, par):
        _same(a, b)
    assert isinstance(par[BAD], pamix.InputError)
    assert any("problem 5" in n for n in getattr(par[BAD], "__notes__", ["problem 5"]))
    # the model went by scatter (tasks carry a Future); each worker process imported pamix
    assert all(isinstance(args[0][0][1]["model"], Future) for args in submitted)
    assert len(submitted) == len(serial)  # chunksize 1: one task per problem
    chunked = pamix.sweep(
        _problems(), executor=dask_client.get_executor(), progress=False, chunksize=4
    )
    for a, b in zip(serial, chunked):
        _same(a, b)
    assert isinstance(chunked[BAD], pamix.InputError)
    pids = dask_client.run(lambda: __import__("os").getpid())
    assert len(set(pids.values())) == 2


def test_dask_fe_sweep_equals_serial(dask_client) -> None:  # noqa: ANN001
    truss, D = truss_tower(1, 2)
    probs, _, _ = placement_problems(truss, D, executor=dask_client.get_executor())
    probs_serial, _, _ = placement_problems(truss, D)
    for p, q in zip(probs, probs_serial):
        assert p["G"].tobytes() == q["G"].tobytes()  # controllers on workers: same bits
    par = pamix.sweep(probs, executor=dask_client.get_executor(), progress=False)
    ser = pamix.sweep(probs, progress=False)
    for a, b in zip(ser, par):
        _same(a, b)


# ---- CLI: pamix sweep SWEEP.toml -----------------------------------------------------------


def test_cli_sweep_file(tmp_path, capsys) -> None:  # noqa: ANN001
    from pamix.cli import main

    f = tmp_path / "s.toml"
    f.write_text(
        '[base]\nexample = 1\n[grid]\nmethod = ["exact", "algorithm2"]\n'
        '[[variation]]\nlabel = "paper"\n[[variation]]\nlabel = "bad"\nlower = {m9 = 1}\n'
    )
    out = tmp_path / "r.csv"
    rc = main(["sweep", str(f), "--no-progress", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 1  # two problems failed
    assert "paper; method=exact" in text and "unknown element 'm9'" in text
    assert "4 problems, 2 failed" in text
    rows = out.read_text().splitlines()
    assert len(rows) == 5 and rows[1].startswith("0,paper; method=exact,optimal,0.279")
    f.write_text('[base]\nexample = 2\n[grid]\nmethod = ["exact"]\n')
    assert main(["sweep", str(f), "--no-progress", "--robustness", "--samples", "50"]) == 0
    text = capsys.readouterr().out
    assert "gain margin" in text and "98.85%" in text


def test_cli_sweep_inline_model_and_errors(tmp_path, capsys, monkeypatch) -> None:  # noqa: ANN001
    import sys
    import types

    from pamix.cli import main

    inline = str(Path(__file__).resolve().parents[1] / "examples" / "sweep_inline.toml")
    rc = main(["sweep", inline, "--no-progress", "--workers", "2"])
    text = capsys.readouterr().out
    assert rc == 1 and "6 problems, 3 failed" in text and "60.71%" in text
    f = tmp_path / "s.toml"
    for body, msg in (
        ("[base]\nmethod = 1\n", "no model"),
        ("[base]\nexample = 1\nk = [1]\n", "one of example"),
        ("[base]\nk = [1.0]\n", "needs Bk"),
        ("[base]\nmodel = 'frame.toml'\n", "cannot read the model file"),
        ("[oops]\n", "unknown top-level"),
        ("[base\n", "not valid TOML"),
    ):
        f.write_text(body)
        assert main(["sweep", str(f), "--no-progress"]) == 2, body
        assert msg in capsys.readouterr().err, body
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    # with pamix.modelfile present, model = "file" is loaded lazily by it
    ex = pamix.examples.paper_example(1)
    seen = []

    def load(path: str) -> dict:
        seen.append(path)
        return dict(model=ex.structure, **ex.kwargs())

    fake = types.ModuleType("pamix.modelfile")
    fake.load = load  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "pamix.modelfile", fake)
    monkeypatch.setattr(pamix, "modelfile", fake, raising=False)
    f.write_text("[base]\nmodel = 'frame.toml'\n[grid]\nmethod = ['exact', 'algorithm1']\n")
    assert main(["sweep", str(f), "--no-progress"]) == 0
    assert seen == [str(tmp_path / "frame.toml")]  # loaded once, relative to the sweep file
    assert "99.71%" in capsys.readouterr().out


def test_results_come_back_linked_to_the_callers_shared_objects(dask_client, monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(pamix.sweeps, "SHARE_MIN_BYTES", 1024)  # H (4.6 KB) is shared too
    truss, D = truss_tower(1, 3)
    probs, _, _ = placement_problems(truss, D, nodes=[2, 3, 4])
    H = probs[0]["H"]
    ser = pamix.sweep(probs, progress=False)
    with process_pool(2) as pool:
        par = pamix.sweep(probs, executor=pool, progress=False)
    dsk = pamix.sweep(probs, executor=dask_client.get_executor(), progress=False)
    for a, b, c in zip(ser, par, dsk):
        _same(a, b)
        _same(a, c)
        for r in (a, b, c):
            assert r._original is truss and r._in.H is H
            cols = truss.terms().columns  # the model's own arrays, not copies
            assert all(
                getattr(r._in.terms, k) is getattr(cols, k) for k in ("indptr", "indices", "data")
            )
    from pamix.sweeps import _pack, _registry

    reg = _registry(truss, "t") | _registry(H, "h")
    packed = len(_pack(par[0], reg).data)
    # no model, H, terms on the way back: at least the model's own size is saved
    assert packed <= len(pickle.dumps(par[0])) - len(pickle.dumps(truss))


def test_unpicklable_exception_becomes_sweep_task_error(monkeypatch) -> None:  # noqa: ANN001
    import pamix.sweeps as sw

    class Local(Exception):  # a local class: cannot be pickled back from a worker
        pass

    def boom(problem: dict) -> None:
        raise Local("no pickle")

    monkeypatch.setattr(sw, "solve_problem", boom)
    out = sw._run_task(3, {"model": 1}, remote=True)
    assert isinstance(out, pamix.SweepTaskError)
    assert "problem 3: Local: no pickle (not picklable)" in str(out)
    assert isinstance(sw._run_task(3, {"model": 1}, remote=False), Local)  # in-process: as is
