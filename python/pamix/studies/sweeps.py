r"""Design sweeps: many redesigns, serially or on any ``concurrent.futures.Executor``.

A *problem* is a dict of :func:`pamix.redesign` keyword arguments with the model under
``"model"``::

    problems = [{"model": st, "B": B, "H": H, "G": G, "lower": lo} for lo in bounds]
    results = pamix.sweep(problems)                                  # serial
    with pamix.sweeps.process_pool(2) as ex:                         # spawn, not fork
        results = pamix.sweep(problems, executor=ex)                 # local processes
    with dask.distributed.Client(address) as client:
        results = pamix.sweep(problems, executor=client.get_executor())  # a Dask cluster

Results come back in the order of ``problems``. A problem that fails gives its exception
object in its slot (the others still run): test with ``isinstance(r, Exception)``.

Large inputs travel once
------------------------
Objects shared by several problems — the model, and numpy arrays of at least
:data:`SHARE_MIN_BYTES` that are the *same object* (``is``) in several problems — are sent
to the workers once, not once per problem:

* Dask (``Client.get_executor()``): ``client.scatter(obj, broadcast=True, hash=False)``;
  the tasks carry the scattered futures, which Dask resolves on the worker. A model used
  by one problem only is scattered too (without broadcast), so that no model passes
  through the scheduler inside a task.
* ``ProcessPoolExecutor`` (and its subclasses): each shared object is pickled once to a
  temporary file; the tasks carry a small handle (a token and the path) and each worker
  process unpickles the object on first use and keeps it in a per-process cache
  (so it is read once per worker process). The files are deleted when the sweep ends.
* ``ThreadPoolExecutor``: nothing is copied (same process).
* Any other executor: objects are sent with every task (always correct; slower for big
  models). Pass ``share="none"`` to force this for the executors above too.

On the way back, a result that references a shared object (``res._original`` is the
model; ``res._in`` holds H and the model's term vectors) is pickled in the worker with
those objects as persistent ids and re-linked to the caller's objects: the result does not
carry a copy of the model back, and ``res._original is model`` as in a serial run.

Problems are submitted in the order given; the result list is in input order.
"""

from __future__ import annotations

import os
import pickle
import shutil
import tempfile
import traceback
import uuid
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from ..errors import InputError, PamixError
from ..redesign import redesign
from ..result import RedesignResult

__all__ = [
    "sweep",
    "process_pool",
    "solve_problem",
    "expand",
    "SweepTaskError",
    "SHARE_MIN_BYTES",
    "SweepOutcome",
]

#: numpy arrays at least this large that are the same object in several problems are sent
#: to the workers once (like the model).
SHARE_MIN_BYTES: int = 16 * 1024

#: What a slot of :func:`sweep`'s result holds.
SweepOutcome = Union[RedesignResult, BaseException]


class SweepTaskError(PamixError, RuntimeError):
    """Stands in for an exception that could not be sent back from a worker (not picklable),
    or for a failure of the executor itself (a worker died); the message says which."""


# --------------------------------------------------------------------------------------
# One problem
# --------------------------------------------------------------------------------------


def solve_problem(problem: Mapping[str, Any]) -> RedesignResult:
    """Solve one sweep problem: ``pamix.redesign(problem["model"], **rest)`` (any model
    ``pamix.redesign`` takes; the result keeps the model as ``res._original``).
    Exceptions propagate.
    """
    if not isinstance(problem, Mapping):
        raise InputError(f"problem: expected a dict of redesign arguments, got {type(problem)}")
    if "model" not in problem:
        raise InputError("problem: the model must be given under the key 'model'")
    kw = dict(problem)
    model = kw.pop("model")
    return redesign(model, **kw)


# --------------------------------------------------------------------------------------
# Shared objects: handles resolved in the worker
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _FileRef:
    """Handle of an object pickled once to a file; resolved once per worker process."""

    sweep: str
    token: str
    path: str


#: Per-process cache of objects loaded from :class:`_FileRef` (only the current sweep's).
_CACHE: dict[str, Any] = {"sweep": None, "objects": {}}


def _resolve(v: Any) -> Any:
    if not isinstance(v, _FileRef):
        return v
    if _CACHE["sweep"] != v.sweep:
        _CACHE["sweep"], _CACHE["objects"] = v.sweep, {}
    objs = _CACHE["objects"]
    if v.token not in objs:
        with open(v.path, "rb") as fh:
            objs[v.token] = pickle.load(fh)
    return objs[v.token]


def _registry(obj: Any, token: str, names: Sequence[str] | None = None) -> dict[str, Any]:
    """Sub-token -> object for a shared object and the numpy arrays it holds directly
    (attributes, and values of dict attributes such as a model's ``_raw``). A result that
    references any of them (``res._original``, ``res._in.H``, ``res._in.terms``) sends a
    token back instead of a copy. ``names`` restricts to the parent's sub-tokens."""
    out = {token: obj}
    attrs = getattr(obj, "__dict__", None)
    if isinstance(attrs, dict):
        for a, v in attrs.items():
            if isinstance(v, np.ndarray):
                out[f"{token}/{a}"] = v
            elif isinstance(v, dict):
                for k, x in v.items():
                    if isinstance(x, np.ndarray) and isinstance(k, str):
                        out[f"{token}/{a}/{k}"] = x
    if names is not None:
        keep = set(names)
        out = {k: v for k, v in out.items() if k in keep}
    return out


class _Packed:
    """A result pickled in the worker with the shared objects as persistent ids."""

    __slots__ = ("data",)

    def __init__(self, data: bytes) -> None:
        self.data = data

    def __reduce__(self) -> tuple[Any, tuple[bytes]]:
        return (_Packed, (self.data,))


def _pack(value: Any, registry: dict[str, Any]) -> _Packed:
    import io

    by_id = {id(v): k for k, v in registry.items()}
    by_mem = {}
    for k, v in registry.items():
        if isinstance(v, np.ndarray) and _array_key(v) is not None:
            by_mem[_array_key(v)] = k
    buf = io.BytesIO()

    class P(pickle.Pickler):
        def persistent_id(self, obj: Any) -> str | None:  # noqa: D102
            pid = by_id.get(id(obj))
            if pid is None and isinstance(obj, np.ndarray) and by_mem:
                pid = by_mem.get(_array_key(obj))
            return pid

    P(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(value)
    return _Packed(buf.getvalue())


def _array_key(a: np.ndarray) -> tuple[int, tuple[int, ...], tuple[int, ...], str] | None:
    """Memory identity of an array: two arrays with the same key show the same bytes
    (``np.asarray`` of an unpickled array returns a new view of the same memory)."""
    if a.size == 0:
        return None
    return (a.__array_interface__["data"][0], a.shape, a.strides, a.dtype.str)


def _unpack(packed: _Packed, registry: dict[str, Any]) -> Any:
    import io

    class U(pickle.Unpickler):
        def persistent_load(self, pid: Any) -> Any:  # noqa: D102
            return registry[pid]

    return U(io.BytesIO(packed.data)).load()


def _run_chunk(items: list[tuple[int, dict[str, Any], Any]], remote: bool) -> list[Any]:
    """Worker side: several problems in one task (``sweep(..., chunksize=k)``)."""
    return [_run_task(i, p, remote, back) for i, p, back in items]


def _run_task(
    index: int,
    problem: dict[str, Any],
    remote: bool,
    shared: dict[str, tuple[str, list[str]]] | None = None,
) -> Any:
    """Worker side: resolve the handles, solve, return the result or the exception.

    With ``shared`` (problem key -> (token, sub-tokens)) the outcome is returned
    :class:`_Packed`, the shared objects replaced by their tokens."""
    try:
        prob = {k: _resolve(v) for k, v in problem.items()}
    except Exception as exc:
        return SweepTaskError(f"problem {index}: a shared input could not be loaded ({exc})")
    try:
        out: Any = solve_problem(prob)
    except Exception as exc:  # a failed problem fails alone: its exception is its result
        if hasattr(exc, "add_note"):
            exc.add_note(f"pamix.sweep: problem {index}")
        out = exc
        if remote:
            try:
                pickle.dumps(exc)
            except Exception:
                tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                out = SweepTaskError(
                    f"problem {index}: {type(exc).__name__}: {exc} (not picklable)\n{tb}"
                )
    if remote and shared:
        reg: dict[str, Any] = {}
        for key, (token, names) in shared.items():
            reg.update(_registry(prob[key], token, names))
        return _pack(out, reg)
    return out


# --------------------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------------------


def _executor_kind(executor: Executor) -> str:
    mod = type(executor).__module__ or ""
    if mod.startswith("distributed") and hasattr(executor, "_client"):
        return "dask"
    if isinstance(executor, ProcessPoolExecutor):
        return "process"
    if isinstance(executor, ThreadPoolExecutor):
        return "thread"
    return "other"


def _check_not_forking(executor: ProcessPoolExecutor) -> None:
    """A pool that will fork *now* deadlocks: the Rust core's worker threads (rayon) do not
    survive ``fork`` (a forked child waits forever on a lock held by a thread it lacks)."""
    ctx = getattr(executor, "_mp_context", None)
    method = ctx.get_start_method() if ctx is not None else None
    started = bool(getattr(executor, "_processes", None))
    if method == "fork" and not started:
        raise InputError(
            "executor: this ProcessPoolExecutor starts its workers with fork, which deadlocks "
            "once pamix's Rust core has started its threads; use pamix.sweeps.process_pool(n) "
            "or ProcessPoolExecutor(n, mp_context=multiprocessing.get_context('spawn'))"
        )


def _init_worker(threads: int | None) -> None:
    if threads is not None:
        os.environ["RAYON_NUM_THREADS"] = str(int(threads))


def process_pool(max_workers: int | None = None, threads: int | None = 1) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` that is safe with pamix: ``spawn`` start method, and each
    worker's Rust thread pool limited to ``threads`` (``RAYON_NUM_THREADS``; ``None`` leaves
    it alone), so that ``max_workers`` workers do not oversubscribe the cores."""
    import multiprocessing as mp

    return ProcessPoolExecutor(
        max_workers,
        mp_context=mp.get_context("spawn"),
        initializer=_init_worker,
        initargs=(threads,),
    )


def _shared_ids(problems: Sequence[Mapping[str, Any]]) -> dict[int, int]:
    """id -> number of problems that hold this object (model or a big numpy array)."""
    count: dict[int, int] = {}
    for p in problems:
        seen = set()
        for k, v in p.items():
            big = isinstance(v, np.ndarray) and v.nbytes >= SHARE_MIN_BYTES
            if (k == "model" or big) and id(v) not in seen:
                seen.add(id(v))
                count[id(v)] = count.get(id(v), 0) + 1
    return count


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="problem", leave=False)


def sweep(
    problems: Iterable[Mapping[str, Any]],
    executor: Executor | None = None,
    progress: bool = True,
    *,
    share: str = "auto",
    chunksize: int = 1,
) -> list[SweepOutcome]:
    """Run many redesigns; results in input order, a failed problem's exception in its slot.

    Parameters
    ----------
    problems : iterable of dict
        Each a dict of :func:`pamix.redesign` keyword arguments with the model under
        ``"model"`` (a :class:`pamix.LumpedStructure` or a :mod:`pamix.fem` model).
    executor : concurrent.futures.Executor, optional
        ``None`` (default): serial, in this process. Otherwise any executor, e.g.
        :func:`process_pool` ``(2)`` or ``dask.distributed.Client(...).get_executor()``.
        The executor is not shut down.
    progress : bool
        Show a tqdm progress bar (on stderr; it removes itself when done).
    share : {"auto", "none"}
        ``"auto"``: objects shared by several problems travel to the workers once (module
        docstring); ``"none"``: every task carries its own copy.
    chunksize : int
        Problems per task (consecutive ones; default 1). Larger chunks divide the per-task
        overhead of the executor (a few ms on Dask) at the cost of coarser load balance;
        the results are the same. Ignored when serial.

    Returns
    -------
    list
        One entry per problem: a :class:`pamix.RedesignResult`, or the exception the
        problem raised (its notes name the problem index). Failures of the executor itself
        (a worker died) give a :class:`SweepTaskError` or the executor's exception.

    Raises
    ------
    InputError
        ``problems`` is not a sequence of dicts with a ``"model"`` (checked before
        anything runs), ``share`` unknown, ``chunksize`` not a positive integer,
        ``executor`` not an Executor, or a ``ProcessPoolExecutor`` that would fork its
        workers now (that deadlocks after the Rust core started its threads).

    Examples
    --------
    >>> import pamix
    >>> ex = pamix.examples.paper_example(1)
    >>> probs = [dict(model=ex.structure, **ex.kwargs(), method=m) for m in ("exact", "bogus")]
    >>> r = pamix.sweep(probs, progress=False)
    >>> round(r[0].U, 6), type(r[1]).__name__
    (0.000803, 'InputError')
    """
    probs = list(problems)
    for i, p in enumerate(probs):
        if not isinstance(p, Mapping):
            raise InputError(f"problems[{i}]: expected a dict of redesign arguments, got {type(p)}")
        if "model" not in p:
            raise InputError(f"problems[{i}]: the model must be given under the key 'model'")
    if isinstance(chunksize, bool) or not isinstance(chunksize, (int, np.integer)) or chunksize < 1:
        raise InputError(f"chunksize: expected a positive integer, got {chunksize!r}")
    chunksize = int(chunksize)
    if share not in ("auto", "none"):
        raise InputError(f"share: expected 'auto' or 'none', got {share!r}")
    if executor is not None and not isinstance(executor, Executor):
        raise InputError(
            f"executor: expected a concurrent.futures.Executor, got {type(executor).__name__}"
        )
    n = len(probs)
    results: list[SweepOutcome | None] = [None] * n
    if executor is None:
        with _progress(n, progress, "pamix.sweep") as bar:
            for i, p in enumerate(probs):
                results[i] = _run_task(i, dict(p), remote=False)
                bar.update(1)
        return results  # type: ignore[return-value]

    kind = _executor_kind(executor)
    if kind == "process":
        _check_not_forking(executor)
    counts = _shared_ids(probs) if share == "auto" else {}
    shared = {k for k, c in counts.items() if c > 1}
    if kind == "dask" and share == "auto":
        # a model used once still goes by scatter (not inside the task graph, which passes
        # through the scheduler); only the ones used several times are broadcast
        shared |= {id(p["model"]) for p in probs}
    handles: dict[int, Any] = {}
    tokens: dict[int, str] = {id_: uuid.uuid4().hex for id_ in shared}
    registry: dict[str, Any] = {}
    subnames: dict[int, list[str]] = {}
    for p in probs:
        for v in p.values():
            if id(v) in shared and id(v) not in subnames:
                reg = _registry(v, tokens[id(v)])
                registry.update(reg)
                subnames[id(v)] = list(reg)
    tmpdir: str | None = None
    sweep_id = uuid.uuid4().hex
    try:
        if kind == "dask" and shared:
            client = executor._client  # type: ignore[attr-defined]
            objs = {}
            for p in probs:
                for v in p.values():
                    if id(v) in shared:
                        objs[id(v)] = v
            for key, obj in objs.items():
                many = counts.get(key, 0) > 1
                handles[key] = client.scatter(obj, broadcast=many, hash=False)
        elif kind == "process" and shared:
            tmpdir = tempfile.mkdtemp(prefix="pamix-sweep-")
            for p in probs:
                for v in p.values():
                    if id(v) in shared and id(v) not in handles:
                        token = tokens[id(v)]
                        path = os.path.join(tmpdir, token + ".pkl")
                        with open(path, "wb") as fh:
                            pickle.dump(v, fh, protocol=pickle.HIGHEST_PROTOCOL)
                        handles[id(v)] = _FileRef(sweep_id, token, path)
        remote = kind != "thread"
        items = []
        for i, p in enumerate(probs):
            payload = {k: handles.get(id(v), v) for k, v in p.items()}
            back = {k: (tokens[id(v)], subnames[id(v)]) for k, v in p.items() if id(v) in shared}
            items.append((i, payload, back or None))
        futures: list[Future] = []
        chunks: list[list[int]] = []
        for c0 in range(0, n, chunksize):
            chunk = items[c0 : c0 + chunksize]
            chunks.append([it[0] for it in chunk])
            futures.append(executor.submit(_run_chunk, chunk, remote))
        index = {id(f): k for k, f in enumerate(futures)}
        from concurrent.futures import as_completed

        with _progress(n, progress, f"pamix.sweep ({kind})") as bar:
            for f in as_completed(futures):
                idx = chunks[index[id(f)]]
                try:
                    outs = f.result()
                    for i, out in zip(idx, outs):
                        results[i] = _unpack(out, registry) if isinstance(out, _Packed) else out
                except Exception as exc:  # the executor failed (worker died, pickling, ...)
                    if hasattr(exc, "add_note"):
                        exc.add_note(f"pamix.sweep: problems {idx} (executor failure)")
                    for i in idx:
                        results[i] = exc
                bar.update(len(idx))
    finally:
        handles.clear()
        registry.clear()
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
    return results  # type: ignore[return-value]


# --------------------------------------------------------------------------------------
# Building problem lists
# --------------------------------------------------------------------------------------


def expand(
    base: Mapping[str, Any],
    variations: Sequence[Mapping[str, Any]] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
) -> list[dict[str, Any]]:
    """Problems from a base problem: one per variation, times the Cartesian grid.

    Each variation (a dict) overrides keys of ``base``; ``grid`` maps keys to lists of
    values, and every combination is taken (the last key varies fastest). With neither,
    the result is ``[base]``.

    >>> [p["method"] for p in expand({"method": "exact"}, grid={"method": ["a", "b"]})]
    ['a', 'b']
    """
    import itertools

    vars_ = list(variations) if variations else [{}]
    keys = list(grid) if grid else []
    for k in keys:
        if isinstance(grid[k], (str, bytes)) or not isinstance(grid[k], Sequence):  # type: ignore[index]
            raise InputError(f"grid.{k}: expected a list of values")
    combos = list(itertools.product(*(grid[k] for k in keys))) if keys else [()]  # type: ignore[index]
    out = []
    for v in vars_:
        if not isinstance(v, Mapping):
            raise InputError(f"variations: each variation must be a dict, got {type(v)}")
        for c in combos:
            p = dict(base)
            p.update(v)
            p.update(dict(zip(keys, c)))
            out.append(p)
    return out
