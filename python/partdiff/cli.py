"""The ``partdiff`` command: ``demo``, ``convergence``, ``bench``."""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def _ints(s: str):
    return [int(float(x)) for x in s.split(",") if x]


def _strs(s: str):
    return [x for x in s.split(",") if x]


def cmd_convergence(args) -> int:
    from .convergence import STUDIES, convergence, save

    res = convergence(
        args.study,
        methods=args.methods,
        layouts=args.layouts,
        sizes=args.sizes,
        seeds=args.seeds,
        workers=args.workers,
        progress=not args.quiet,
    )
    paths = save(res, args.out)
    print(f"# {STUDIES[args.study].description}")
    print(res.exponent_table(args.metric))
    print("\nwrote " + ", ".join(sorted(paths.values())))
    return 0


def _geometry_picture(out: str, n: int = 300, seed: int = 0) -> str:
    """Delaunay triangulation and box-clipped Voronoi cells of a random cloud."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import Delaunay, Voronoi

    pts = np.random.default_rng(seed).random((n, 2))
    tri = Delaunay(pts)
    vor = Voronoi(pts, closure="box", box=(0.0, 0.0, 1.0, 1.0))
    fig, axs = plt.subplots(1, 2, figsize=(10, 5))
    axs[0].triplot(pts[:, 0], pts[:, 1], tri.simplices, lw=0.5, color="k")
    axs[0].plot(pts[tri.hull, 0], pts[tri.hull, 1], "r.", ms=4)
    axs[0].set_title(
        f"Delaunay (Bowyer–Watson), {n} points, {len(tri.simplices)} triangles", fontsize=9
    )
    # each Voronoi face: its midpoint ± (A_ab / 2) along the normal of u_ab
    from matplotlib.collections import LineCollection

    half = (
        0.5
        * vor.face_lengths[:, None]
        * np.column_stack([-vor.unit_vectors[:, 1], vor.unit_vectors[:, 0]])
    )
    segs = np.stack([vor.face_midpoints - half, vor.face_midpoints + half], axis=1)
    axs[1].add_collection(LineCollection(segs, colors="k", linewidths=0.5))
    sc = axs[1].scatter(pts[:, 0], pts[:, 1], c=vor.areas * n, s=6, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=axs[1], label="cell area × N", fraction=0.046, pad=0.04)
    axs[1].set_title(
        f"Voronoi cells clipped to the box, Σ V_a = {vor.areas.sum():.12f}", fontsize=9
    )
    for ax in axs:
        ax.set_aspect("equal")
        ax.set_xlim(-0.02, 1.02)
        ax.set_ylim(-0.02, 1.02)
    p = os.path.join(out, "geometry.png")
    fig.savefig(p, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return p


def cmd_demo(args) -> int:
    from .convergence import convergence, save

    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    print(f"partdiff demo: writing to {os.path.abspath(args.out)}")
    print("geometry picture:", _geometry_picture(args.out))
    sizes = args.sizes or [100, 400, 1600, 6400]
    res = convergence(
        "laplacians2d",
        sizes=sizes,
        seeds=[0],
        layouts=["regular", "random"],
        workers=args.workers,
        progress=not args.quiet,
    )
    paths = save(res, args.out)
    print("\nFitted exponents of the relative L2 error of ∇²f, f = sin(2πx) sin(2πy)/(2π)²:")
    print(res.exponent_table("L2_all"))
    print("\nMedian pointwise error exponents:")
    print(res.exponent_table("med"))
    print("\nwrote " + ", ".join(sorted(paths.values())))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(sizes=args.sizes, repeat=args.repeat)


def build_parser() -> argparse.ArgumentParser:
    from .convergence import STUDIES

    p = argparse.ArgumentParser(prog="partdiff", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="quick 2D comparison of every Laplacian, with plots and tables")
    d.add_argument("--out", default="partdiff-demo", help="output folder (default: partdiff-demo)")
    d.add_argument("--sizes", type=_ints, default=None, help="comma-separated N values")
    d.add_argument("--workers", type=int, default=2)
    d.add_argument("--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)

    c = sub.add_parser("convergence", help="run a convergence study of the document")
    c.add_argument("--study", required=True, choices=sorted(STUDIES))
    c.add_argument("--methods", type=_strs, default=None, help="comma-separated methods")
    c.add_argument("--layouts", type=_strs, default=None, help="comma-separated layouts")
    c.add_argument("--sizes", type=_ints, default=None, help="comma-separated N values")
    c.add_argument("--seeds", type=_ints, default=None, help="comma-separated seeds")
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--metric", default="L2_all", help="metric of the printed exponent table")
    c.add_argument("--out", default="partdiff-convergence", help="output folder")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=cmd_convergence)

    b = sub.add_parser("bench", help="time partdiff against scipy in this process")
    b.add_argument("--sizes", type=_ints, default=None, help="comma-separated point counts")
    b.add_argument("--repeat", type=int, default=3)
    b.set_defaults(func=cmd_bench)
    return p


def main(argv=None) -> int:
    """Entry point of the ``partdiff`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError) as exc:
        print(f"partdiff {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
