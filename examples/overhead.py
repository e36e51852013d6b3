"""Per-task overhead of pamix.sweep on a process pool and on a local Dask cluster.

    python examples/overhead.py [--tasks 400] [--workers 2]

Tiny problems (the paper's Example 1, well under a millisecond of work each) so that the
overhead dominates. Two measures:

* wall: workers × (wall time per task on the executor) − (serial time per task); this is
  what a user sees, but on a machine shared with other work it includes waiting for a core;
* CPU: (CPU seconds of all processes — this one and every worker — for a run with the tasks,
  minus the same run without them, minus the serial CPU seconds of the tasks) / tasks;
  it does not depend on how loaded the machine is.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import pamix
from pamix.sweeps import process_pool


def cpu() -> float:
    """CPU seconds of this process and of its reaped descendants."""
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


_PLACEMENT: list[dict] = []


def problems(n: int) -> list[dict]:
    """n tiny problems (Example 1), or the first n of the truss placement study."""
    if _PLACEMENT:
        return _PLACEMENT[:n]
    ex = pamix.examples.paper_example(1)
    return [dict(model=ex.structure, **ex.kwargs()) for _ in range(n)]


def run_pool(kind: str, workers: int, n: int, chunksize: int = 1) -> tuple[float, float]:
    """(wall seconds of the n-task sweep, CPU seconds of the whole executor lifetime)."""
    c0 = cpu()
    if kind == "process":
        ex = process_pool(workers)
        client = cluster = None
    else:
        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(
            n_workers=workers,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
            env={"RAYON_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"},
        )
        client = Client(cluster)
        ex = client.get_executor()
    try:
        pamix.sweep(problems(2 * workers), executor=ex, progress=False)  # warm-up
        t0 = time.perf_counter()
        if n:
            pamix.sweep(problems(n), executor=ex, progress=False, chunksize=chunksize)
        wall = time.perf_counter() - t0
    finally:
        if kind == "process":
            ex.shutdown()
        else:
            client.close()
            cluster.close()
    return wall, cpu() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--placement",
        action="store_true",
        help="the 153 redesigns of the truss placement study instead (~20 ms each); also "
        "prints the speed-up expected on an idle machine from the CPU times",
    )
    args = ap.parse_args()
    if args.placement:
        from pamix.studies import placement_problems, truss_tower

        t, D = truss_tower(2, 6)
        _PLACEMENT.extend(placement_problems(t, D)[0])
        args.tasks = min(args.tasks, len(_PLACEMENT))
    n, w = args.tasks, args.workers
    probs = problems(n)
    pamix.sweep(probs[:20], progress=False)
    if args.placement:
        os.environ["RAYON_NUM_THREADS"] = "1"  # too late for this process's pool: see docs
    c0, t0 = cpu(), time.perf_counter()
    pamix.sweep(probs, progress=False)
    ser_wall, ser_cpu = time.perf_counter() - t0, cpu() - c0
    print(
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; serial: "
        f"{1e3 * ser_wall / n:.2f} ms wall, {1e3 * ser_cpu / n:.2f} ms CPU per task"
    )
    for kind, chunk in (("process", 1), ("dask", 1), ("process", 8), ("dask", 8)):
        _, base = run_pool(kind, w, 0)
        wall, full = run_pool(kind, w, n, chunk)
        oh_wall = (w * wall - ser_wall) / n
        oh_cpu = (full - base - ser_cpu) / n
        print(
            f"{kind:8s} {w} workers, chunksize {chunk}: {1e3 * wall / n:.2f} ms wall per problem; "
            "overhead "
            f"{1e3 * oh_wall:.2f} ms (wall) / {1e3 * oh_cpu:.2f} ms (CPU, all processes) per problem"
        )
        if args.placement:
            est = ser_cpu / max((full - base) / w, 1e-9)
            print(f"         speed-up expected on {w} idle cores from CPU time: {est:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
