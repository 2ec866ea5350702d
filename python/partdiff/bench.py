"""Benchmarks: partdiff against scipy / NumPy run in the same process.

``partdiff bench`` (or ``python benches/geometry.py``) prints, for each size, the
time of partdiff and of the obvious alternative and their ratio:

* kd-tree build + kNN (k = 7) of every point vs ``scipy.spatial.cKDTree(workers=1)``;
* radius neighbour lists (~50 neighbours per point) as CSR vs ``query_ball_point``;
* Delaunay vs ``scipy.spatial.Delaunay`` (Qhull);
* Delaunay + Voronoi dual (areas, face lengths, midpoints) vs scipy Delaunay + a
  NumPy dual, and vs ``scipy.spatial.Voronoi``;
* FEM lumped Laplacian (triangulation + cotangent assembly) vs scipy + NumPy;
* SME Laplacian throughput (particles per second, random interior + ring);
* assembly time per particle of every Laplacian (``operators``), and the fitted
  exponent of time vs N for every partdiff task (1.0 = linear);
* the time of the full ``laplacians2d`` convergence sweep (``sweep``).

Single-thread numbers come from a worker process started with
``RAYON_NUM_THREADS=1``, two-thread numbers from one with 2; each worker times
partdiff and the alternative itself, so every ratio is taken in one process.
Extra memory is the peak resident set (VmHWM) of a fresh process minus its
resident set before the call.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

#: Largest N at which the scipy / NumPy baselines are run (they take ~10-20 s at 1e6).
BASELINE_MAX = 1_000_000

#: Largest N at which the Laplacians of every method are assembled (``operators``).
OPS_MAX = 1_000_000

#: Largest N for the max-ent Laplacians in ``operators`` (a Newton solve per particle;
#: ``sme-galerkin`` also forms the Gᵀ W G product in scipy).
OPS_MAXENT_MAX = 100_000


def _best(f, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def numpy_dual(points, simplices):
    """Voronoi dual from a triangulation with NumPy: cell areas, faces, midpoints.

    Cell areas use V_a = Σ_b A_ab r_ab / 4 over interior Delaunay edges (hull
    cells are unbounded and come out truncated; the benchmark only times it).
    """
    p = points[simplices]  # (M, 3, 2)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    d = 2 * (
        a[:, 0] * (b[:, 1] - c[:, 1])
        + b[:, 0] * (c[:, 1] - a[:, 1])
        + c[:, 0] * (a[:, 1] - b[:, 1])
    )
    na, nb, nc = (a**2).sum(1), (b**2).sum(1), (c**2).sum(1)
    cc = np.column_stack(
        [
            (na * (b[:, 1] - c[:, 1]) + nb * (c[:, 1] - a[:, 1]) + nc * (a[:, 1] - b[:, 1])) / d,
            (na * (c[:, 0] - b[:, 0]) + nb * (a[:, 0] - c[:, 0]) + nc * (b[:, 0] - a[:, 0])) / d,
        ]
    )
    m = len(simplices)
    e = np.concatenate([simplices[:, [1, 2]], simplices[:, [2, 0]], simplices[:, [0, 1]]])
    tri = np.tile(np.arange(m), 3)
    lo, hi = e.min(1), e.max(1)
    key = lo.astype(np.int64) * len(points) + hi
    order = np.argsort(key, kind="stable")
    key, tri, lo, hi = key[order], tri[order], lo[order], hi[order]
    pair = np.flatnonzero(key[1:] == key[:-1])
    t1, t2 = tri[pair], tri[pair + 1]
    ea, eb = lo[pair], hi[pair]
    length = np.linalg.norm(cc[t1] - cc[t2], axis=1)
    mid = 0.5 * (cc[t1] + cc[t2])
    r = np.linalg.norm(points[eb] - points[ea], axis=1)
    areas = np.bincount(ea, length * r / 4, len(points)) + np.bincount(
        eb, length * r / 4, len(points)
    )
    return areas, np.column_stack([ea, eb]), length, mid


def numpy_fem_lumped_laplacian(points, simplices):
    """FEM lumped Laplacian m0⁻¹ Λ with NumPy + scipy.sparse (cotangent formula)."""
    import scipy.sparse as sp

    n = len(points)
    p = points[simplices]
    rows, cols, vals = [], [], []
    area = 0.5 * np.abs(
        (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
        - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1])
    )
    for k in range(3):
        i, j, o = simplices[:, (k + 1) % 3], simplices[:, (k + 2) % 3], simplices[:, k]
        u = points[i] - points[o]
        v = points[j] - points[o]
        cot = (u * v).sum(1) / np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        w = 0.5 * cot
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [w, w, -w, -w]
    K = sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    m0 = np.bincount(simplices.ravel(), np.repeat(area / 3, 3), n)
    return sp.diags_array(1.0 / m0) @ K


def _vm(key: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key):
                return int(line.split()[1]) * 1024
    return 0


def _worker(sizes, repeat, parts) -> dict:
    return {str(n): _bench_size(n, repeat, parts, sizes) for n in sizes}


def _bench_size(n, repeat, parts, sizes_of_run=()) -> dict:
    import scipy.spatial as ss

    import partdiff as pdf

    pts = np.random.default_rng(0).random((n, 2))
    res = {}
    if "kdtree" in parts:

        def pd_knn():
            pdf.KDTree(pts).query(pts, k=7)

        def sp_knn():
            ss.cKDTree(pts).query(pts, k=7, workers=1)

        res["knn7_partdiff"] = _best(pd_knn, repeat)
        if n <= BASELINE_MAX:
            res["knn7_scipy"] = _best(sp_knn, repeat)
        r = np.sqrt(50.0 / (np.pi * n))
        tree = pdf.KDTree(pts)
        res["radius_partdiff"] = _best(lambda: tree.query_radius(pts, r), repeat)
        indptr, indices = tree.query_radius(pts, r)
        res["radius_mean_neighbours"] = float(len(indices) / n)
        res["radius_csr_bytes"] = int(indptr.nbytes + indices.nbytes)
        if n <= 200_000:
            ct = ss.cKDTree(pts)
            res["radius_scipy"] = _best(lambda: ct.query_ball_point(pts, r, workers=1), 1)
    if "delaunay" in parts:
        res["delaunay_partdiff"] = _best(lambda: pdf.Delaunay(pts), repeat)
        if n <= BASELINE_MAX:
            res["delaunay_scipy"] = _best(lambda: ss.Delaunay(pts), max(1, repeat - 1))
        res["dual_partdiff"] = _best(lambda: pdf.Voronoi(pts, closure="box"), repeat)
        if n <= BASELINE_MAX:
            res["dual_scipy_numpy"] = _best(lambda: numpy_dual(pts, ss.Delaunay(pts).simplices), 1)
        if n <= 200_000:
            res["voronoi_scipy"] = _best(lambda: ss.Voronoi(pts), 1)
    if "fem" in parts:
        res["fem_lumped_partdiff"] = _best(lambda: pdf.laplacian(pts, method="fem-lumped"), repeat)
        if n <= BASELINE_MAX:
            res["fem_lumped_numpy"] = _best(
                lambda: numpy_fem_lumped_laplacian(pts, ss.Delaunay(pts).simplices), 1
            )
        # assembly alone, both on the same (partdiff) triangulation
        from .operators.fem import fem_laplacian

        simplices = pdf.Delaunay(pts).simplices
        res["fem_assembly_partdiff"] = _best(lambda: fem_laplacian(pts, simplices), repeat)
        res["fem_assembly_numpy"] = _best(
            lambda: numpy_fem_lumped_laplacian(pts, simplices), max(1, repeat - 1)
        )
    if "sme" in parts:
        # random interior particles plus the boundary ring (docs/definitions.md §4); ring rows not built
        cloud = pdf.layout("random", n, 2, seed=0)
        res["sme_laplacian_partdiff"] = _best(
            lambda: pdf.laplacian(
                cloud.points, method="sme", boundary=cloud.boundary, on_failure="drop"
            ),
            1,
        )
    if "operators" in parts and n <= OPS_MAX:
        from .operators import LAPLACIANS

        cloud = pdf.layout("random", n, 2, seed=0)
        ones = np.ones(len(cloud.points))
        for method in LAPLACIANS:
            maxent = method in ("lme", "sme", "sme-galerkin")
            if maxent and n > OPS_MAXENT_MAX:
                continue
            opts = {"on_failure": "drop"} if maxent else {}

            def build(m=method, o=opts):
                L = pdf.laplacian(cloud.points, method=m, boundary=cloud.boundary, **o)
                if m == "fem-full":
                    L @ ones  # the mass solve happens per application (iterative at scale)

            res[f"op_{method}"] = _best(build, 1)
    if "sweep" in parts and n == max(sizes_of_run):
        t = time.perf_counter()
        pdf.convergence("laplacians2d", progress=False, workers=1)
        res["sweep_laplacians2d"] = time.perf_counter() - t
    return res


def _memory(part: str, n: int) -> int:
    import partdiff as pdf

    pts = np.random.default_rng(0).random((n, 2))
    pdf.KDTree(pts[:10])  # load the extension before the baseline
    base = _vm("VmRSS")
    if part == "delaunay":
        t = pdf.Delaunay(pts)
        del t
    elif part == "radius":
        r = np.sqrt(50.0 / (np.pi * n))
        res = pdf.KDTree(pts).query_radius(pts, r)
        del res
    return _vm("VmHWM") - base


def _spawn(args, threads: int):
    """Run a worker process; its JSON answer, or a RuntimeError with its last error line."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    cmd = [sys.executable, "-m", "partdiff.bench", *args]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise RuntimeError(
            f"the benchmark worker ({' '.join(args)}, {threads} thread(s)) exited with "
            f"status {r.returncode}: {last}"
        )
    return json.loads(r.stdout.strip().splitlines()[-1])


def _ratio(a, b):
    return f"{b / a:6.1f}x" if a and b and np.isfinite(a) and np.isfinite(b) else "     -"


#: The parts of the benchmark, in the order they run.
#: the point counts of a run without ``--sizes``
DEFAULT_SIZES = (10_000, 100_000, 1_000_000)

PARTS = ("kdtree", "delaunay", "fem", "sme", "operators", "sweep")


def main(sizes=None, repeat: int = 3, parts=PARTS) -> int:
    """Run every benchmark and print the tables (see the module docstring)."""
    sizes = list(sizes or DEFAULT_SIZES)
    s = ",".join(map(str, sizes))
    p = ",".join(parts)
    one = _spawn(["--worker", "--sizes", s, "--repeat", str(repeat), "--parts", p], 1)
    two = _spawn(["--worker", "--sizes", s, "--repeat", str(repeat), "--parts", p], 2)
    print("single thread (RAYON_NUM_THREADS=1); ratio = alternative / partdiff")
    print(f"{'N':>9} | {'task':<34} | {'partdiff s':>10} | {'other s':>9} | ratio")
    rows = [
        ("build + kNN(7) vs cKDTree", "knn7_partdiff", "knn7_scipy"),
        ("radius CSR (~50 nbrs) vs ball_point", "radius_partdiff", "radius_scipy"),
        ("Delaunay vs scipy (Qhull)", "delaunay_partdiff", "delaunay_scipy"),
        ("Delaunay+dual vs scipy+NumPy dual", "dual_partdiff", "dual_scipy_numpy"),
        ("Delaunay+dual vs scipy Voronoi", "dual_partdiff", "voronoi_scipy"),
        ("FEM lumped Laplacian vs scipy+NumPy", "fem_lumped_partdiff", "fem_lumped_numpy"),
        ("FEM lumped assembly vs NumPy", "fem_assembly_partdiff", "fem_assembly_numpy"),
    ]
    for n in sizes:
        r = one[str(n)]
        for label, a, b in rows:
            if a in r:
                print(
                    f"{n:>9} | {label:<34} | {r[a]:10.3f} | {r.get(b, np.nan):9.3f} | {_ratio(r[a], r.get(b))}"
                )
        if "sme_laplacian_partdiff" in r:
            print(
                f"{n:>9} | {'SME Laplacian (1 thread)':<34} | {r['sme_laplacian_partdiff']:10.3f} | "
                f"{'':>9} | {n / r['sme_laplacian_partdiff']:.3g} particles/s"
            )
    ops = [k for k in one[str(sizes[0])] if k.startswith("op_")]
    if ops:
        print(
            "\nLaplacian assembly (random interior + ring, triangulation/neighbour search "
            "included), µs per particle"
        )
        print(
            f"{'method':<16} | "
            + " | ".join(f"{'1T N=' + str(n):>12}" for n in sizes)
            + " | "
            + " | ".join(f"{'2T N=' + str(n):>12}" for n in sizes)
        )
        for k in ops:
            cells = [
                f"{1e6 * one[str(n)][k] / n:12.2f}" if k in one[str(n)] else f"{'-':>12}"
                for n in sizes
            ]
            cells2 = [
                f"{1e6 * two[str(n)][k] / n:12.2f}" if k in two[str(n)] else f"{'-':>12}"
                for n in sizes
            ]
            print(f"{k[3:]:<16} | " + " | ".join(cells) + " | " + " | ".join(cells2))
        print("(fem-full includes one application: its mass solve is iterative at scale)")
    big = str(max(sizes))
    if "sweep_laplacians2d" in one[big]:
        print(
            "\nfull laplacians2d sweep (9 methods x 2 layouts x sizes up to 25 600 x 3 seeds, "
            f"cases one at a time): 1 thread {one[big]['sweep_laplacians2d']:.1f} s, "
            f"2 threads {two[big]['sweep_laplacians2d']:.1f} s"
        )
    print("\nscaling with N, 1 thread: fitted exponent of time vs N (1.0 = linear)")
    for key in (
        "knn7_partdiff",
        "radius_partdiff",
        "delaunay_partdiff",
        "dual_partdiff",
        "fem_lumped_partdiff",
        "fem_assembly_partdiff",
        "sme_laplacian_partdiff",
        *ops,
    ):
        ns = [n for n in sizes if key in one[str(n)]]
        if len(ns) >= 2:
            t = [one[str(n)][key] for n in ns]
            p_ = float(np.polyfit(np.log(ns), np.log(t), 1)[0])
            print(f"{key:<34} | N {ns[0]:.0e} … {ns[-1]:.0e} | exponent {p_:.2f}")
    print("\nparallel speed-up, 2 threads vs 1 (same tasks)")
    for n in sizes:
        for key in (
            "knn7_partdiff",
            "radius_partdiff",
            "dual_partdiff",
            "fem_lumped_partdiff",
            "fem_assembly_partdiff",
            "sme_laplacian_partdiff",
        ):
            if key in one[str(n)]:
                a, b = one[str(n)][key], two[str(n)][key]
                extra = f"  ({n / b:.3g} particles/s)" if key == "sme_laplacian_partdiff" else ""
                print(f"{n:>9} | {key:<34} | 1T {a:8.3f} s | 2T {b:8.3f} s | {a / b:4.2f}x{extra}")
    if "kdtree" in parts or "delaunay" in parts:
        print("\nextra memory (peak RSS minus RSS before the call)")
        for n in sizes:
            mem_parts = [
                x for x, need in (("delaunay", "delaunay"), ("radius", "kdtree")) if need in parts
            ]
            for part in mem_parts:
                mem = _spawn(["--memory", part, "--sizes", str(n)], 1)
                print(f"{n:>9} | {part:<10} | {mem / 1e6:8.1f} MB")
    return 0


def add_arguments(ap, *, parts: bool) -> None:
    """The options of ``partdiff bench`` and of ``python -m partdiff.bench`` (declared
    once for both; ``parts``: also ``--parts``)."""
    from .cli import _choice_list, _int_arg, _int_list

    ap.add_argument(
        "--sizes",
        type=_int_list(3),
        default=None,
        metavar="N,N,...",
        help="comma-separated point counts, each >= 3 (default: "
        + ",".join(map(str, DEFAULT_SIZES))
        + ")",
    )
    ap.add_argument(
        "--repeat",
        type=_int_arg(1),
        default=3,
        metavar="R",
        help="timings per task; the best is kept (default: 3)",
    )
    if parts:
        ap.add_argument(
            "--parts",
            type=_choice_list(PARTS, "part"),
            default=list(PARTS),
            metavar="P,P,...",
            help=f"comma-separated parts: {', '.join(PARTS)} (default: all)",
        )


def _cli(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m partdiff.bench",
        description="Time partdiff against scipy and NumPy (what partdiff bench runs).",
    )
    add_arguments(ap, parts=True)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--memory", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    sizes, parts = list(a.sizes or DEFAULT_SIZES), tuple(a.parts)
    if a.worker:
        print(json.dumps(_worker(sizes, a.repeat, parts)))
        return 0
    if a.memory:
        print(json.dumps(_memory(a.memory, sizes[0])))
        return 0
    try:
        return main(sizes, a.repeat, parts)
    except RuntimeError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(_cli())
