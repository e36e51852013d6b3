"""Actuator placement on an FE truss: every pair of actuated nodes, serial vs a Dask cluster.

    python examples/placement.py                 # local cluster, 2 workers
    python examples/placement.py --scheduler tcp://host:8786   # a real one
    python examples/placement.py --bays 1 --stories 4 --workers 2

Prints the ranking, the serial and parallel wall times and the speed-up, checks that both
runs agree bit for bit, measures the per-task overhead of the executor with tiny problems
(the paper's Example 1, ~1 ms each), and the robustness of the best placement.
See docs/sweeps.md.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import pamix
from pamix.studies import placement_study


def same(a: object, b: object) -> bool:
    """Bit-for-bit equality of two sweep outcomes."""
    if isinstance(a, BaseException) or isinstance(b, BaseException):
        return type(a) is type(b) and str(a) == str(b)
    return (
        a.U == b.U
        and a.U0 == b.U0
        and np.array_equal(a.delta, b.delta)
        and np.array_equal(a.Ga, b.Ga)
        and np.array_equal(a.X, b.X)
    )


def overhead(executor: object, workers: int, n: int = 400) -> tuple[float, float, float]:
    """(serial s/task, executor wall s/task, overhead s/task = workers·wall − serial)."""
    ex = pamix.examples.paper_example(1)
    probs = [dict(model=ex.structure, **ex.kwargs()) for _ in range(n)]
    pamix.sweep(probs[:20], progress=False)
    t0 = time.perf_counter()
    pamix.sweep(probs, progress=False)
    ts = (time.perf_counter() - t0) / n
    pamix.sweep(probs[:20], executor=executor, progress=False)  # warm the workers
    t0 = time.perf_counter()
    pamix.sweep(probs, executor=executor, progress=False)
    tp = (time.perf_counter() - t0) / n
    return ts, tp, workers * tp - ts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bays", type=int, default=2)
    ap.add_argument("--stories", type=int, default=6)
    ap.add_argument("--workers", type=int, default=2, help="local cluster worker processes")
    ap.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    ap.add_argument("--samples", type=int, default=1000, help="robustness Monte-Carlo samples")
    ap.add_argument("--chunksize", type=int, default=4, help="redesigns per Dask task")
    args = ap.parse_args()

    import os

    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    serial = placement_study(args.bays, args.stories)
    print(serial.table())

    from dask.distributed import Client, LocalCluster

    if args.scheduler:
        client, cluster = Client(args.scheduler), None
    else:
        # one thread per worker everywhere: the Rust core (rayon) and BLAS would otherwise
        # each start one thread per core in every worker and oversubscribe the machine
        one = {"RAYON_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        cluster = LocalCluster(
            n_workers=args.workers,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
            env=one,
        )
        client = Client(cluster)
    try:
        nw = len(client.scheduler_info()["workers"])
        executor = client.get_executor()
        placement_study(1, 2, executor=executor)  # warm-up: imports on every worker
        par = placement_study(args.bays, args.stories, executor=executor, chunksize=args.chunksize)
        equal = all(same(a, b) for a, b in zip(serial.results, par.results))
        print(
            f"\nserial {serial.seconds:.2f} s (controllers {serial.seconds_controllers:.2f} s, "
            f"redesigns {serial.seconds_redesign:.2f} s); Dask with {nw} workers "
            f"{par.seconds:.2f} s (controllers {par.seconds_controllers:.2f} s, redesigns "
            f"{par.seconds_redesign:.2f} s, chunksize {args.chunksize}): speed-up "
            f"{serial.seconds / par.seconds:.2f}x; "
            f"same results bit for bit: {equal}"
        )
        ts, tp, oh = overhead(executor, nw)
        print(
            f"per-task overhead (Example 1, {400} tasks): serial {1e3 * ts:.2f} ms/task, "
            f"Dask wall {1e3 * tp:.2f} ms/task on {nw} workers -> overhead "
            f"{1e3 * oh:.2f} ms of worker time per task"
        )
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    from pamix.sweeps import process_pool

    with process_pool(args.workers) as pool:
        ts, tp, oh = overhead(pool, args.workers)
    print(
        f"per-task overhead, process_pool({args.workers}): wall {1e3 * tp:.2f} ms/task -> "
        f"overhead {1e3 * oh:.2f} ms of worker time per task"
    )

    best = serial.best()
    row = serial.rows[0]
    print(
        f"\nrobustness of the best placement (nodes {row.nodes[0] + 1}, {row.nodes[1] + 1}; "
        f"{100 * row.reduction:.2f} % less power):"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    rep = best.robustness(samples=args.samples)
    print(rep.table())
    print(f"({rep.seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
