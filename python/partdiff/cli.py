"""The ``partdiff`` command: ``demo``, ``convergence``, ``sweep``, ``simulate``, ``bench``."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import time

import numpy as np


def _ints(s: str):
    return [int(float(x)) for x in s.split(",") if x]


def _strs(s: str):
    return [x for x in s.split(",") if x]


@contextlib.contextmanager
def _log_to_stderr(quiet: bool):
    """Show the library's INFO messages (cluster start, dashboard) on stderr for one command."""
    log = logging.getLogger("partdiff")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("partdiff: %(message)s"))
    old_level = log.level
    log.addHandler(handler)
    log.setLevel(logging.WARNING if quiet else logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(old_level)


def _failed_note(cases) -> int:
    """Exit status of a run: 1 (and a note on stderr) if some cases raised."""
    if cases and cases["failed"]:
        print(
            f"{cases['failed']} of {cases['total']} case(s) raised: see the 'error' column; "
            "rerun the same command to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_convergence(args) -> int:
    from .convergence import convergence

    with _log_to_stderr(args.quiet):
        res = convergence(
            args.study,
            methods=args.methods,
            layouts=args.layouts,
            sizes=args.sizes,
            seeds=args.seeds,
            workers=args.workers,
            progress=not args.quiet,
            out=args.out,
            scheduler=args.scheduler,
            resume=not args.fresh,
        )
    print(f"# {res.study.description}")
    print(res.exponent_table(args.metric))
    c = res.cases
    print(
        f"\n{c['total']} cases: {c['computed']} computed, {c['loaded']} loaded from "
        f"{os.path.join(args.out, 'cases')}"
    )
    print("wrote " + ", ".join(sorted(res.paths.values())))
    return _failed_note(c)


def _value(text: str):
    """A grid value from the command line: int, then float, then the string itself."""
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False, "none": None}.get(text.lower(), text)


def _grid_item(text: str):
    key, sep, values = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,…, got {text!r}")
    return key.strip(), [_value(v.strip()) for v in values.split(",") if v.strip()]


def cmd_sweep(args) -> int:
    from .sweeps import SWEEPABLE, sweep

    if args.list:
        for name, entry in SWEEPABLE.items():
            sig = ", ".join(
                p.name if p.default is p.empty else f"{p.name}={p.default!r}"
                for p in entry.parameters.values()
            )
            print(f"{name}({sig})\n    {entry.description}")
        return 0
    if args.function is None:
        raise ValueError("name the function to sweep (partdiff sweep --list shows them)")
    if not args.grid:
        raise ValueError("give the grid as --grid NAME=V1,V2,… (once per parameter)")
    grid = {}
    for key, values in args.grid:
        if key in grid:
            raise ValueError(f"--grid {key}=… is given twice")
        grid[key] = values
    with _log_to_stderr(args.quiet):
        res = sweep(
            args.function,
            grid,
            out=args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=not args.quiet,
            resume=not args.fresh,
        )
    c = res.cases
    print(f"{c['total']} cases: {c['computed']} computed, {c['loaded']} loaded")
    print(f"wrote {os.path.join(args.out, 'summary.csv')} and summary.json")
    for name, path in res.files.items():
        if name not in ("csv", "json"):
            print(f"wrote {path}")
    return _failed_note(c)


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
    if args.dam_break > 0:
        _demo_dam_break(args)
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def _demo_dam_break(args) -> None:
    """The demo's last part: a short SPH dam break, pressure frames next to the figures."""
    from .sim import simulate

    out = os.path.join(args.out, "dam-break")
    t1 = time.perf_counter()
    run = simulate(
        "dam-break", resolution=args.dam_break, t_end=None, out=out,
        progress=False if args.quiet else None, workers=args.workers,
    )
    a, ts = run.params["a"], run.params["T_scale"]
    mon = run.monitors
    print(
        f"\nSPH dam break ({args.dam_break} particles across the column, "
        f"{run.params['n_fluid']} fluid + {run.params['n_wall']} wall particles, "
        f"{run.params['steps']} steps, {time.perf_counter() - t1:.1f} s):"
    )
    print("| T = t√(2g/a) | Z/a (front) | H/(2a) (column) |")
    print("| --- | --- | --- |")
    for T in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0):
        k = int(np.searchsorted(mon["t"] * ts, T))
        if k < len(mon["t"]):
            print(f"| {mon['t'][k] * ts:.2f} | {mon['front_x'][k] / a:.3f} | "
                  f"{mon['column_h'][k] / (2 * a):.3f} |")
    print(f"frames: {os.path.join(out, 'frames')}, animation: {run.files.get('gif')}, "
          f"front vs Martin & Moyce: {run.files.get('front_plot')}")


def cmd_simulate(args) -> int:
    from .sim import simulate

    opts = {}
    if args.scenario == "custom":
        if not args.particles:
            raise ValueError("simulate custom needs --particles FILE.npz (arrays fluid, walls, ...)")
        from .sim import custom

        with np.load(args.particles) as z:
            arrays = {k: z[k] for k in z.files}
        if "fluid" not in arrays:
            raise ValueError(f"{args.particles}: needs an array 'fluid' of positions")
        kw = {k: arrays[k] for k in ("walls", "velocities", "masses") if k in arrays}
        for k in ("spacing", "rho0", "c0", "max_speed", "h_factor", "background"):
            if k in arrays:
                kw[k] = float(arrays[k])
        for k in ("box", "gravity", "periodic"):
            if k in arrays:
                kw[k] = tuple(arrays[k].tolist())
        if args.viscosity is not None:
            kw["viscosity"] = args.viscosity
        scenario = custom(arrays["fluid"], **kw)
    else:
        scenario = args.scenario
    if args.restart is None and args.scenario != "custom":
        opts["resolution"] = args.resolution
    run = simulate(
        scenario if args.restart is None else "dam-break",
        scheme=args.scheme,
        t_end=args.t_end,
        viscosity=args.viscosity if args.scenario != "custom" else None,
        viscous_operator=args.viscous_operator,
        out=args.out if args.out or args.restart else f"partdiff-{args.scenario}",
        max_steps=args.max_steps,
        output_every=args.output_every,
        seed=args.seed,
        restart=args.restart,
        progress=False if args.quiet else None,
        frames=not args.no_frames,
        workers=args.workers,
        alpha=args.alpha,
        kernel=args.kernel,
        h_factor=args.h_factor,
        dt=args.dt,
        eta=args.eta,
        density=args.density,
        transport=args.transport,
        **opts,
    )
    mon = run.monitors
    p = run.params
    print(
        f"{p['scenario']} ({p['scheme']}): {p['n_fluid']} fluid + {p['n_wall']} wall particles, "
        f"{run.steps} steps to t = {mon['t'][-1]:.6g} s in {run.seconds:.1f} s"
    )
    keys = [k for k in ("kinetic", "potential", "internal", "momentum_x", "momentum_y",
                        "max_speed", "front_x", "column_h") if k in mon]
    print("final: " + ", ".join(f"{k} = {mon[k][-1]:.6g}" for k in keys))
    print("wrote " + ", ".join(str(v) for k, v in sorted(run.files.items()) if k != "frames"))
    return 0


def cmd_compare_schemes(args) -> int:
    from .sim.compare import main as compare_main

    sizes = {}
    for item in args.size or []:
        k, _, v = item.partition("=")
        sizes[k] = int(v)
    path = compare_main(args.out, sizes)
    print(f"wrote {path}")
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(sizes=args.sizes, repeat=args.repeat)


def _scheduler_arguments(p) -> None:
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS|local[:N]",
        help="run the cases on Dask: 'local:N' starts N worker processes here, "
        "'tcp://host:port' uses a running scheduler (needs the 'distributed' extra)",
    )
    p.add_argument(
        "--fresh", action="store_true", help="recompute every case, ignoring finished ones"
    )


def build_parser() -> argparse.ArgumentParser:
    from .convergence import STUDIES

    p = argparse.ArgumentParser(prog="partdiff", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="quick 2D comparison of every Laplacian, with plots and tables")
    d.add_argument("--out", default="partdiff-demo", help="output folder (default: partdiff-demo)")
    d.add_argument("--sizes", type=_ints, default=None, help="comma-separated N values")
    d.add_argument("--workers", type=int, default=2)
    d.add_argument("--quiet", action="store_true")
    d.add_argument("--dam-break", type=int, default=20, metavar="N",
                   help="particles across the column of the closing SPH dam break (0: skip)")
    d.set_defaults(func=cmd_demo)

    c = sub.add_parser("convergence", help="run a convergence study of the document")
    c.add_argument("--study", required=True, choices=sorted(STUDIES))
    c.add_argument("--methods", type=_strs, default=None, help="comma-separated methods")
    c.add_argument("--layouts", type=_strs, default=None, help="comma-separated layouts")
    c.add_argument("--sizes", type=_ints, default=None, help="comma-separated N values")
    c.add_argument("--seeds", type=_ints, default=None, help="comma-separated seeds")
    c.add_argument("--workers", type=int, default=2, help="threads (without --scheduler)")
    _scheduler_arguments(c)
    c.add_argument("--metric", default="L2_all", help="metric of the printed exponent table")
    c.add_argument(
        "--out",
        default="partdiff-convergence",
        help="output folder; finished cases are kept in OUT/cases and not rerun",
    )
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=cmd_convergence)

    w = sub.add_parser(
        "sweep",
        help="run a registered function over a parameter grid (every combination)",
        description="Run a registered function over the cartesian product of --grid "
        "values; one folder per case under --out, summary.csv and summary.json beside them.",
    )
    w.add_argument("function", nargs="?", help="registered function (see --list)")
    w.add_argument(
        "--grid",
        type=_grid_item,
        action="append",
        metavar="NAME=V1,V2,…",
        help="a parameter and its values (repeat for each parameter)",
    )
    w.add_argument("--list", action="store_true", help="list the registered functions")
    w.add_argument("--workers", type=int, default=2, help="threads (without --scheduler)")
    _scheduler_arguments(w)
    w.add_argument("--out", default="partdiff-sweep", help="output folder")
    w.add_argument("--quiet", action="store_true")
    w.set_defaults(func=cmd_sweep)

    from .sim.config import KERNELS, SCHEMES, VISCOUS_OPERATORS
    from .sim.scenarios import SCENARIOS

    sm = sub.add_parser("simulate", help="run a particle simulation (docs/definitions.md §5)")
    sm.add_argument("scenario", choices=sorted(SCENARIOS) + ["custom"])
    sm.add_argument("--resolution", type=int, default=None,
                    help="particles across the characteristic width")
    sm.add_argument("--t-end", type=float, default=None, help="end time [s]")
    sm.add_argument("--scheme", default="sph", help=f"one of {SCHEMES}")
    sm.add_argument("--viscosity", type=float, default=None, help="kinematic viscosity [m²/s]")
    sm.add_argument("--viscous-operator", default=None,
                    help=f"one of {VISCOUS_OPERATORS} (sph: morris, monaghan; voronoi: fem, "
                    "covolume; default the scheme's first)")
    sm.add_argument("--eta", type=float, default=1.0,
                    help="voronoi: disk radius closing the free-surface cells, in units of Δx")
    sm.add_argument("--alpha", type=float, default=None, help="artificial viscosity α")
    sm.add_argument("--kernel", default="wendland", help=f"one of {KERNELS}")
    sm.add_argument("--h-factor", type=float, default=None, help="h / Δx")
    sm.add_argument("--dt", type=float, default=None, help="fixed time step [s]")
    sm.add_argument("--density", default=None, choices=["summation", "continuity"],
                    help="SPH density form (default: the scenario's)")
    sm.add_argument("--transport", type=float, default=None, metavar="P",
                    help="transport-velocity background pressure / (rho0 c0^2), closed flows; "
                    "0 = off (default: the scenario's)")
    sm.add_argument("--out", default=None, help="output folder (default partdiff-SCENARIO)")
    sm.add_argument("--max-steps", type=int, default=None)
    sm.add_argument("--output-every", type=float, default=None, help="time between snapshots")
    sm.add_argument("--seed", type=int, default=0)
    sm.add_argument("--restart", default=None, metavar="DIR",
                    help="continue the run saved in DIR (bit for bit)")
    sm.add_argument("--particles", default=None, metavar="FILE.npz",
                    help="custom: arrays fluid, walls, velocities, masses, spacing, box, ...")
    sm.add_argument("--workers", type=int, default=None)
    sm.add_argument("--no-frames", action="store_true", help="skip PNG frames and the GIF")
    sm.add_argument("--quiet", action="store_true")
    sm.set_defaults(func=cmd_simulate)

    cs = sub.add_parser("compare-schemes",
                        help="SPH vs Voronoi-FEM at equal particle counts (markdown table)")
    cs.add_argument("--out", default="docs/results/compare-schemes.md")
    cs.add_argument("--size", action="append", metavar="CASE=N",
                    help="resolution of a case (hydrostatic, taylor-green, poiseuille, "
                    "periodic-box)")
    cs.set_defaults(func=cmd_compare_schemes)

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
    except (ValueError, RuntimeError, ConnectionError, ImportError) as exc:
        print(f"partdiff {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
