"""The ``laplacians2d`` study on a local Dask cluster vs in-process serial, and the cost per task.

Run from a release install with the ``distributed`` extra (``pip install '.[distributed]'``)::

    python benches/distributed.py                          # the full study, local:2
    python benches/distributed.py --sizes 100,400 --seeds 0 --tasks 50   # a quick check

Prints the wall time of the serial run (``scheduler=None, workers=1``), of the same study
on ``local:N`` (the cluster's start-up timed apart), their ratio, whether the two tables
are equal (they must be, row for row), and the overhead per task: the time of ``--tasks``
trivial tasks through the same machinery (submit, run, return, record), on the cluster and
on threads. Wall-clock numbers: meaningful on a quiet machine only.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time

# This file's name would shadow the `distributed` package for `python benches/distributed.py`
# (the script's folder comes first on sys.path): take the folder off the path.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]


def _strip(rows):
    return [
        {
            k: ("NaN" if isinstance(v, float) and math.isnan(v) else v)
            for k, v in r.items()
            if k != "seconds"
        }
        for r in rows
    ]


def _overhead(n_tasks: int, scheduler, workers: int = 1) -> float:
    """Seconds per trivial task (``abs(i)``) through ``run_tasks``."""
    from partdiff.distributed import Task, run_tasks

    got = []
    tasks = [Task(f"noop-{i}", abs, (-i,)) for i in range(n_tasks)]
    t0 = time.perf_counter()
    run_tasks(
        tasks,
        lambda t, o: got.append(o["value"]),
        scheduler=scheduler,
        workers=workers,
        progress=False,
    )
    dt = time.perf_counter() - t0
    if sorted(got) != list(range(n_tasks)):
        raise RuntimeError("trivial tasks returned wrong values")
    return dt / n_tasks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default=None, help="comma-separated N (default: the study's)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (default: 0,1,2)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes")
    p.add_argument("--tasks", type=int, default=200, help="trivial tasks for the overhead")
    args = p.parse_args(argv)

    import partdiff as pdf
    from partdiff.distributed import client_for

    kw = {"progress": False}
    if args.sizes:
        kw["sizes"] = [int(float(s)) for s in args.sizes.split(",")]
    if args.seeds:
        kw["seeds"] = [int(s) for s in args.seeds.split(",")]

    t0 = time.perf_counter()
    serial = pdf.convergence("laplacians2d", workers=1, **kw)
    t_serial = time.perf_counter() - t0
    n_cases = serial.cases["total"]

    t0 = time.perf_counter()
    with client_for(f"local:{args.workers}", progress=False) as client:
        client.run(importlib.import_module, "partdiff.convergence")  # warm the workers up
        t_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        dist = pdf.convergence("laplacians2d", scheduler=client, **kw)
        t_dist = time.perf_counter() - t0
        per_task_dask = _overhead(args.tasks, client)
    per_task_threads = _overhead(args.tasks, None)

    same = _strip(dist.table) == _strip(serial.table)
    w = args.workers
    print(
        f"laplacians2d: {n_cases} cases, sizes {sorted(serial.study.sizes)}, "
        f"seeds {list(serial.study.seeds)}"
    )
    rows = [
        ("serial (threads, workers=1)", f"{t_serial:8.2f} s"),
        (f"local:{w} start-up + warm-up", f"{t_start:8.2f} s"),
        (
            f"local:{w} study",
            f"{t_dist:8.2f} s   serial / local = {t_serial / t_dist:.2f}"
            + f" (with start-up {t_serial / (t_dist + t_start):.2f})",
        ),
        ("tables equal row for row", str(same)),
        (
            f"overhead per task ({args.tasks})",
            f"Dask {per_task_dask * 1e3:.2f} ms, threads {per_task_threads * 1e3:.3f} ms",
        ),
    ]
    for label, value in rows:
        print(f"  {label:<30}: {value}")
    print("  (wall clock: meaningful on a quiet machine only)")
    return 0 if same else 1


if __name__ == "__main__":  # the guard matters: Dask's worker processes re-import __main__
    raise SystemExit(main())
