"""Particle-steps per CPU-second of the dam break (partdiff's SPH and Voronoi schemes)
and, where PySPH is installed, of PySPH's ``dam_break_2d`` WCSPH example on the same
machine.

    python benches/sim.py                       # resolutions 40 and 80, 1 and 2 threads
    python benches/sim.py --resolutions 20 --steps 50 --repeat 1 # a quick check
    python benches/sim.py --pysph /path/to/venv/bin/python       # add PySPH's numbers

partdiff: Martin & Moyce dam break (a column of ``resolution`` × 2 ``resolution``
fluid particles, 3 wall layers, Wendland C2 at h = 1.3 Δx, summation density, Adami
walls, α = 0.1; the Voronoi scheme with its defaults, ``voronoi`` with the FEM viscosity
and ``voronoi-sme`` with the SME one), stepped from a column already released for
``--warmup`` steps.
CPU-seconds are the process's (all threads); "fluid" counts fluid particles only,
"all" counts wall particles too. The 2-thread speed-up is the ratio of wall-clock times.
Each thread count keeps its fastest of ``--repeat`` interleaved blocks (PySPH: its
fastest of ``--repeat`` differenced runs).
Run on a quiet machine: the numbers are meaningless while other jobs compete for the
cores.

PySPH (``pysph.examples.dam_break_2d``, its own WCSPH with defaults) is run in a
subprocess with ``--max-steps`` and ``--disable-output``; it reports the same counts. Its
set-up and code generation are not counted (runs of 1 and N + 1 steps are differenced,
after a first run that fills its compiled-code cache).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

PYSPH_SNIPPET = r"""
import json, sys, time
from pysph.examples.dam_break_2d import DamBreak2D
steps = int(sys.argv[1])
app = DamBreak2D(fname="pysph_bench")
t0, c0 = time.perf_counter(), time.process_time()
app.run(["--max-steps", str(steps), "--disable-output", "-q", "--openmp"] if sys.argv[2] == "omp"
        else ["--max-steps", str(steps), "--disable-output", "-q"])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
n = {pa.name: pa.get_number_of_particles() for pa in app.particles}
print(json.dumps({"wall": wall, "cpu": cpu, "steps": steps, "counts": n}))
"""


#: the benchmarked schemes: name -> options of the run
SCHEMES = {"sph": {"scheme": "sph"}, "voronoi": {"scheme": "voronoi"},
           "voronoi-sme": {"scheme": "voronoi", "viscous_operator": "sme"}}


def bench_partdiff(resolution: int, workers: list, steps: int, warmup: int,
                   repeat: int = 1, scheme: str = "sph") -> list:
    """One simulation per thread count, stepped in ``repeat`` interleaved blocks of
    ``steps``; each count keeps its fastest block (CPU and wall clock separately), so a
    burst of load on a shared machine spoils one block, not the result."""
    from partdiff.sim import SimConfig, dam_break
    from partdiff.sim.driver import build

    setup = dam_break(resolution)
    sims = {}
    for w in workers:
        sims[w] = build(setup, SimConfig(t_end=1.0, workers=w, **SCHEMES[scheme]))
        sims[w][0].advance(warmup, 1e9)
    best = {w: {"wall": float("inf"), "cpu": float("inf"), "steps": 0, "rebuilds": 0}
            for w in workers}
    for _ in range(repeat):
        for w, (sim, _params) in sims.items():
            t0, c0 = time.perf_counter(), time.process_time()
            b0 = sim.neighbour_builds
            done = sim.advance(steps, 1e9)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            b = best[w]
            b["wall"], b["cpu"] = min(b["wall"], wall), min(b["cpu"], cpu)
            b["steps"] = done
            b["rebuilds"] += sim.neighbour_builds - b0
    rows = []
    for w, (_sim, params) in sims.items():
        nf, nw = params["n_fluid"], params["n_wall"]
        b = best[w]
        done, cpu, wall = b["steps"], b["cpu"], b["wall"]
        rows.append({
            "scheme": scheme, "resolution": resolution, "workers": w, "steps": done, "wall": wall, "cpu": cpu,
            "n_fluid": nf, "n_wall": nw, "rebuilds": b["rebuilds"],
            "fluid_per_cpu_s": nf * done / cpu, "all_per_cpu_s": (nf + nw) * done / cpu,
            "fluid_per_wall_s": nf * done / wall,
        })
    return rows


def _pysph_run(python: str, steps: int, omp: bool) -> dict:
    # in a scratch folder: PySPH writes its output folder into the working directory
    with tempfile.TemporaryDirectory(prefix="pysph-bench-") as cwd:
        r = subprocess.run([python, "-c", PYSPH_SNIPPET, str(steps), "omp" if omp else "serial"],
                           capture_output=True, text=True, check=True, timeout=3600, cwd=cwd)
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench_pysph(python: str, steps: int, omp: bool, repeat: int = 1) -> dict | None:
    """PySPH's time per step without its set-up and code generation: a first run fills
    its compiled-code cache, then runs of 1 and ``steps + 1`` steps are differenced
    (``repeat`` times; the fastest difference is kept)."""
    cpu = wall = float("inf")
    try:
        _pysph_run(python, 1, omp)
        for _ in range(repeat):
            one = _pysph_run(python, 1, omp)
            res = _pysph_run(python, steps + 1, omp)
            cpu = min(cpu, res["cpu"] - one["cpu"])
            wall = min(wall, res["wall"] - one["wall"])
    except (OSError, subprocess.SubprocessError, ValueError) as exc:
        print(f"PySPH run failed: {exc}", file=sys.stderr)
        return None
    nf = res["counts"].get("fluid", 0)
    na = sum(res["counts"].values())
    res.update(steps=steps, cpu=cpu, wall=wall, fluid_per_cpu_s=nf * steps / cpu,
               all_per_cpu_s=na * steps / cpu)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolutions", default="40,80")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--schemes", default=",".join(SCHEMES),
                    help=f"comma-separated, of {', '.join(SCHEMES)}")
    ap.add_argument("--steps", type=int, default=400, help="timed steps per case")
    ap.add_argument("--warmup", type=int, default=200, help="steps before timing")
    ap.add_argument("--pysph", default=None, metavar="PYTHON",
                    help="a Python with pysph installed (e.g. a separate venv)")
    ap.add_argument("--pysph-steps", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed blocks per case, interleaved between thread counts; the "
                    "fastest is kept")
    args = ap.parse_args(argv)
    rows = []
    workers = [int(x) for x in args.workers.split(",") if x]
    for scheme in [x for x in args.schemes.split(",") if x]:
        for n in [int(x) for x in args.resolutions.split(",") if x]:
            # workers= gives each simulation a private pool of that many threads
            rows += bench_partdiff(n, workers, args.steps, args.warmup, args.repeat, scheme)
    print("| code | scheme | resolution | threads | fluid + wall particles | steps | "
          "fluid particle-steps / CPU-s | all particle-steps / CPU-s | wall-clock speed-up |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    base = {(r["scheme"], r["resolution"]): r["wall"] for r in rows if r["workers"] == 1}
    for r in rows:
        sp = base.get((r["scheme"], r["resolution"]), float("nan")) / r["wall"]
        print(f"| partdiff | {r['scheme']} | {r['resolution']} | {r['workers']} | {r['n_fluid']} + {r['n_wall']} | "
              f"{r['steps']} | {r['fluid_per_cpu_s'] / 1e6:.2f} M | {r['all_per_cpu_s'] / 1e6:.2f} M | "
              f"{sp:.2f}x |")
    py = args.pysph
    if py is None:
        try:
            import pysph  # noqa: F401

            py = sys.executable
        except ImportError:
            print("\nPySPH: not installed here (pass --pysph PYTHON); reference measured on "
                  "this machine's kind, one core: 1.0 M fluid / 1.7 M all particle-steps per "
                  "CPU-second.")
    if py is not None:
        serial = None
        for omp in (False, True):
            r = bench_pysph(py, args.pysph_steps, omp, args.repeat)
            serial = serial or r
            if r:
                print(f"| PySPH dam_break_2d{' (OpenMP)' if omp else ''} | WCSPH | — | "
                      f"{os.environ.get('OMP_NUM_THREADS', 'all') if omp else 1} | "
                      f"{r['counts']} | {r['steps']} | {r['fluid_per_cpu_s'] / 1e6:.2f} M | "
                      f"{r['all_per_cpu_s'] / 1e6:.2f} M | — |")
        if serial:
            print("\npartdiff / PySPH (one thread each, per CPU-second, fluid | all):")
            for r in rows:
                if r["workers"] == 1:
                    print(f"  {r['scheme']}, resolution {r['resolution']}: "
                          f"{r['fluid_per_cpu_s'] / serial['fluid_per_cpu_s']:.2f}x | "
                          f"{r['all_per_cpu_s'] / serial['all_per_cpu_s']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
