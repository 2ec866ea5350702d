"""The ``partdiff`` command: demo, convergence, sweep, simulate, compare-schemes, bench.

:func:`build_parser` declares every option once, with its help text and, where the
values are a fixed set, the set taken from the library's registries (``STUDIES``,
``METRICS``, ``LAPLACIANS``, ``KINDS``, ``SCHEMES``, ...). Comma-separated lists are
parsed by ``type=`` functions that name the bad item, so a bad value is an argparse
error (exit status 2, the usage and one line naming the option). Errors the library
raises while a command runs are one line on stderr, exit status 2 for bad input
(``ValueError``, ``RuntimeError``, ...) and 1 for the system (``OSError``,
``MemoryError``); never a traceback. :func:`reference_markdown` renders the options as
the README's tables.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import textwrap
import time

import numpy as np

DESCRIPTION = (
    "partdiff: differential operators on scattered particles (FEM, Voronoi, SPH, LME, SME) "
    "and particle hydrodynamics. Each subcommand has its own --help."
)

#: Example command lines shown in the epilog of each (sub)command (None: the top level);
#: tests/test_cli.py parses every one of them.
EXAMPLES: dict[str | None, tuple[str, ...]] = {
    None: (
        "partdiff demo --seed 1",
        "partdiff convergence --study laplacians2d --sizes 400,1600",
        "partdiff simulate dam-break --resolution 20 --t-end 1",
        "partdiff --version",
    ),
    "demo": (
        "partdiff demo",
        "partdiff demo --seed 1 --out demo-seed1",
        "partdiff demo --sizes 100,400,1600 --dam-break 0 --error-map 6400 --quiet",
    ),
    "convergence": (
        "partdiff convergence --study laplacians2d --sizes 400,1600",
        "partdiff convergence --study fem1d --layouts random --seeds 0,1,2 --metric max",
        "partdiff convergence --study maxent2d --methods sme,fem-lumped --scheduler local:2",
    ),
    "sweep": (
        "partdiff sweep --list",
        (
            "partdiff sweep convergence-case --grid study=fem2d --grid method=fem-full,fem-lumped "
            "--grid layout=random --grid n=100,400 --grid seed=0,1 --out runs/sw"
        ),
        (
            "partdiff sweep simulate --grid scenario=dam-break --grid resolution=10,20 "
            "--grid viscosity=0,1e-6 --out runs/dam"
        ),
    ),
    "simulate": (
        "partdiff simulate dam-break --resolution 20 --t-end 1",
        "partdiff simulate taylor-green --scheme voronoi --viscous-operator covolume",
        "partdiff simulate custom --particles mine.npz --t-end 0.5 --no-frames",
        "partdiff simulate dam-break --restart partdiff-dam-break --t-end 2",
    ),
    "compare-schemes": (
        "partdiff compare-schemes",
        ("partdiff compare-schemes --size hydrostatic=8 --size taylor-green=10,20 "
        "--size dam-break=10,20 --out cmp.md"),
    ),
    "bench": (
        "partdiff bench --sizes 10000 --repeat 1",
        "partdiff bench --sizes 1e4,1e5,1e6",
    ),
}

#: Largest cloud of the error map that ``partdiff convergence`` draws for the 2D
#: Laplacian studies (it stays a second or two).
CONVERGENCE_ERROR_MAP_MAX = 6400


# -- argument types ----------------------------------------------------------------------


def _integer(text: str, minimum: int) -> int:
    """An integer (``1e4`` is allowed when it is exactly one), at least ``minimum``."""
    s = text.strip()
    try:
        value = int(s)
    except ValueError:
        try:
            x = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not (math.isfinite(x) and x.is_integer()):
            raise argparse.ArgumentTypeError(f"expected a finite integer, got {text!r}") from None
        value = int(x)
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
    return value


def _int_arg(minimum: int):
    def parse(text: str) -> int:
        return _integer(text, minimum)

    parse.__name__ = f"integer >= {minimum}"
    return parse


def _float_arg(minimum: float = 0.0, strict: bool = True, maximum: float = math.inf):
    """A finite number ``> minimum`` (``strict``) or ``>= minimum``, and ``<= maximum``."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(x) or (x <= minimum if strict else x < minimum):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {'>' if strict else '>='} {minimum:g}, got {text!r}"
            )
        if x > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum:g}, got {text!r}")
        return x

    parse.__name__ = "number"
    return parse


def _items(text: str) -> list[str]:
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not x for x in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
    if len(set(items)) != len(items):
        raise argparse.ArgumentTypeError(f"repeated values in {text!r}")
    return items


def _int_list(minimum: int):
    """Comma-separated integers, each at least ``minimum``, no repeats."""

    def parse(text: str) -> list[int]:
        values = [_integer(item, minimum) for item in _items(text)]
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"repeated values in {text!r}")
        return values

    parse.__name__ = "integer list"
    return parse


def _choice_list(choices, what: str):
    """Comma-separated names, each one of ``choices``, no repeats."""
    choices = tuple(choices)

    def parse(text: str) -> list[str]:
        items = _items(text)
        for item in items:
            if item not in choices:
                raise argparse.ArgumentTypeError(
                    f"unknown {what} {item!r}; choose from {', '.join(choices)}"
                )
        return items

    parse.__name__ = f"{what} list"
    return parse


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
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,..., got {text!r}")
    # an empty list is left to the sweep, which names the parameter
    return key.strip(), [_value(v.strip()) for v in values.split(",") if v.strip()]


def _case_size(text: str):
    from .sim.compare import DEFAULT_SIZES

    case, sep, value = text.partition("=")
    if not sep or case.strip() not in DEFAULT_SIZES or not value.strip():
        raise argparse.ArgumentTypeError(
            f"expected CASE=N[,N,...] with CASE one of {', '.join(DEFAULT_SIZES)}, got {text!r}"
        )
    return case.strip(), tuple(_integer(v, 1) for v in value.split(","))


# -- running -------------------------------------------------------------------------------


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


def _write_json(path: str, doc: dict) -> str:
    from ._io import atomic_write_json

    atomic_write_json(path, doc)
    return path


def _error_map_record(result, function: str, n: int, seed: int, methods) -> dict:
    from ._io import provenance

    return {
        "figure": result.path,
        "layout": "random",
        "n_interior": n,
        "function": function,
        "methods": list(methods),
        "stats": result.stats,
        "provenance": provenance([seed]),
    }


def _study_error_map(res, out: str):
    """The error map of a 2D Laplacian study on one of its random clouds, or None."""
    from .figures import error_map
    from .layouts import layout

    st = res.study
    if st.name not in ("laplacians2d", "maxent2d") or "random" not in st.layouts:
        return None
    methods = [m for m in ("fem-lumped", "sme") if m in st.methods]
    sizes = [n for n in st.sizes if n <= CONVERGENCE_ERROR_MAP_MAX]
    if not methods or not sizes:
        return None
    n, seed = max(sizes), st.seeds[0]
    function = "cos2d" if "cos2d" in st.functions else st.functions[0]
    r = error_map(
        layout("random", n, 2, seed=seed),
        methods,
        function=function,
        out=os.path.join(out, f"{st.name}_error_map.png"),
        title=f"{st.name}: pointwise error of ∇²f, f = {function}, random, N = {n}, seed {seed}",
    )
    path = os.path.join(out, f"{st.name}_error_map.json")
    _write_json(path, _error_map_record(r, function, n, seed, methods))
    return r.path, path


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
    paths = sorted(res.paths.values())
    if not args.no_error_map:
        extra = _study_error_map(res, args.out)
        if extra:
            paths += list(extra)
    print("wrote " + ", ".join(paths))
    return _failed_note(c)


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
    grid = dict(args.grid)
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
    """Delaunay triangulation and box-clipped Voronoi cells of a random cloud of ``n``
    points (seed ``seed``), written to ``out/geometry.png``; returns the path."""
    from .figures import geometry

    pts = np.random.default_rng(seed).random((n, 2))
    return geometry(pts, out=os.path.join(out, "geometry.png")).path


def cmd_demo(args) -> int:
    from ._io import provenance
    from .convergence import convergence, save

    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    seed = args.seed
    record = {"seed": seed, "figures": {}, "provenance": provenance([seed])}
    print(f"partdiff demo (seed {seed}): writing to {os.path.abspath(args.out)}")
    record["figures"]["geometry"] = _geometry_picture(args.out, seed=seed)
    print("geometry picture:", record["figures"]["geometry"])
    sizes = args.sizes or [100, 400, 1600, 6400]
    res = convergence(
        "laplacians2d",
        sizes=sizes,
        seeds=[seed],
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
    record["convergence"] = {"study": "laplacians2d", "sizes": sizes, "files": paths}
    if args.error_map > 0:
        record["error_map"] = _demo_error_map(args)
        record["figures"]["error_map"] = record["error_map"]["figure"]
    if args.dam_break > 0:
        record["dam_break"] = _demo_dam_break(args)
    record["seconds"] = time.perf_counter() - t0
    print("wrote", _write_json(os.path.join(args.out, "demo.json"), record))
    print(f"done in {record['seconds']:.1f} s")
    return 0


def _demo_error_map(args) -> dict:
    """The demo's pointwise error map: FEM lumped vs SME on one random cloud."""
    from .figures import error_map
    from .layouts import layout

    methods, function = ("fem-lumped", "sme"), "cos2d"
    r = error_map(
        layout("random", args.error_map, 2, seed=args.seed),
        methods,
        function=function,
        out=os.path.join(args.out, "error_map.png"),
        title=f"pointwise error of ∇²f, f = cos 2πx cos 2πy / (2π)², random cloud of "
        f"{args.error_map} + ring, seed {args.seed}",
    )
    print(f"\nPointwise error |L f − ∇²f|, f = cos 2πx cos 2πy / (2π)², N = {args.error_map}:")
    print("| method | max | p99 | median | relative L2 | left out |")
    print("| --- | --- | --- | --- | --- | --- |")
    for m, s in r.stats.items():
        print(
            f"| {m} | {s['max']:.3g} | {s['p99']:.3g} | {s['median']:.3g} | {s['L2']:.3g} | "
            f"{s['left_out']} |"
        )
    print("error map:", r.path)
    return _error_map_record(r, function, args.error_map, args.seed, methods)


def _demo_dam_break(args) -> dict:
    """The demo's last part: a short SPH dam break, pressure frames next to the figures."""
    from .sim import simulate

    out = os.path.join(args.out, "dam-break")
    t1 = time.perf_counter()
    run = simulate(
        "dam-break",
        resolution=args.dam_break,
        t_end=None,
        out=out,
        seed=args.seed,
        progress=False if args.quiet else None,
        workers=args.workers,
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
            print(
                f"| {mon['t'][k] * ts:.2f} | {mon['front_x'][k] / a:.3f} | "
                f"{mon['column_h'][k] / (2 * a):.3f} |"
            )
    print(
        f"frames: {os.path.join(out, 'frames')}, animation: {run.files.get('gif')}, "
        f"front vs Martin & Moyce: {run.files.get('front_plot')}"
    )
    files = {k: str(v) for k, v in run.files.items() if k != "frames"}
    return {
        "resolution": args.dam_break,
        "folder": out,
        "files": files,
        "frames": len(run.files.get("frames", [])),
    }


def cmd_simulate(args) -> int:
    from .sim import simulate

    opts = {}
    if args.scenario == "custom":
        from .sim import custom

        arrays = _read_particles(args.particles)
        if "fluid" not in arrays:
            raise ValueError(f"--particles {args.particles}: needs an array 'fluid' of positions")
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
        if args.mach is not None:
            opts["mach"] = args.mach
    run = simulate(
        scenario if args.restart is None else "dam-break",
        scheme=args.scheme,
        t_end=args.t_end,
        viscosity=args.viscosity if args.scenario != "custom" else None,
        viscous_operator=args.viscous_operator,
        out=_simulate_out(args),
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
    keys = [
        k
        for k in (
            "kinetic",
            "potential",
            "internal",
            "momentum_x",
            "momentum_y",
            "max_speed",
            "front_x",
            "column_h",
        )
        if k in mon
    ]
    print("final: " + ", ".join(f"{k} = {mon[k][-1]:.6g}" for k in keys))
    print("wrote " + ", ".join(str(v) for k, v in sorted(run.files.items()) if k != "frames"))
    return 0


def _read_particles(path: str) -> dict:
    """The arrays of the ``--particles`` archive (every problem a ValueError naming it)."""
    import zipfile

    try:
        with open(path, "rb") as fh:  # ours to close, whatever np.load raises
            z = np.load(fh)
            if not hasattr(z, "files"):
                raise ValueError("a single array; give an .npz archive (np.savez)")
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"--particles {path}: not a readable .npz archive ({exc})") from None


def _simulate_out(args):
    return args.out if args.out or args.restart else f"partdiff-{args.scenario}"


def cmd_compare_schemes(args) -> int:
    from .sim.compare import main as compare_main

    path = compare_main(args.out, dict(args.size or []))
    print(f"wrote {path}")
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(sizes=args.sizes, repeat=args.repeat)


# -- checks after parsing (they need more than one option) --------------------------------


def _writable_folder(path: str) -> str | None:
    """None if the folder ``path`` exists or can be created and is writable, else why not."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        return f"cannot create the folder {path!r}: {exc.strerror or exc}"
    if not os.access(path, os.W_OK | os.X_OK):
        return f"the folder {path!r} is not writable"
    return None


def _check_out(args) -> str | None:
    why = _writable_folder(args.out)
    return f"argument --out: {why}" if why else None


def _check_convergence(args) -> str | None:
    from .convergence import STUDIES, _allowed_methods

    if args.methods is not None:
        allowed = _allowed_methods(STUDIES[args.study].quantity)
        for m in args.methods:
            if m not in allowed:
                return (
                    f"argument --methods: {m!r} is not a method of the {args.study} study; "
                    f"choose from {', '.join(allowed)}"
                )
    return _check_out(args)


def _check_sweep(args) -> str | None:
    if args.list:
        return None
    if args.function is None:
        return "name the function to sweep (partdiff sweep --list shows them)"
    if not args.grid:
        return "argument --grid: give the grid as --grid NAME=V1,V2,... (once per parameter)"
    names = [k for k, _ in args.grid]
    for k in names:
        if names.count(k) > 1:
            return f"argument --grid: {k}=... is given twice"
    return _check_out(args)


def _check_simulate(args) -> str | None:
    from .sim.config import SCHEME_VISCOUS

    ops = SCHEME_VISCOUS[args.scheme]
    if args.viscous_operator is not None and args.viscous_operator not in ops:
        return (
            f"argument --viscous-operator: no viscous operator {args.viscous_operator!r} "
            f"for scheme {args.scheme!r} (--scheme); choose from {', '.join(ops)}"
        )
    if args.scenario == "custom" and args.restart is None:
        if not args.particles:
            return "argument --particles: simulate custom needs --particles FILE.npz"
        if not os.path.isfile(args.particles):
            return f"argument --particles: no such file {args.particles!r}"
    if args.restart is not None and not os.path.isdir(args.restart):
        return f"argument --restart: no such folder {args.restart!r}"
    if args.mach is not None and (args.scenario == "custom" or args.restart is not None):
        return ("argument --mach: applies to a new run of a built-in scenario (custom: give "
                "c0 in the particle file; a restart keeps its run's c0)")
    out = _simulate_out(args)
    if out is not None:
        why = _writable_folder(out)
        if why:
            return f"argument --out: {why}"
    return None


def _check_compare_schemes(args) -> str | None:
    if os.path.isdir(args.out):
        return f"argument --out: {args.out!r} is a folder; give the markdown file to write"
    d = os.path.dirname(args.out)
    why = _writable_folder(d) if d else None
    return f"argument --out: {why}" if why else None


# -- the parser ----------------------------------------------------------------------------


def _epilog(name: str | None) -> str:
    return "examples:\n" + "\n".join(f"  {cmd}" for cmd in EXAMPLES[name])


def _wrap(text: str) -> str:
    return textwrap.fill(text, width=79)


def _subparser(sub, name: str, help: str, description: str):
    return sub.add_parser(
        name,
        help=help,
        description=_wrap(description),
        epilog=_epilog(name),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def _add_quiet(p) -> None:
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar and no progress messages (bars are shown only on a terminal)",
    )


def _add_workers(p, default, what: str) -> None:
    p.add_argument("--workers", type=_int_arg(1), default=default, metavar="W", help=what)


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
    """The ``partdiff`` argument parser (every subcommand, option, choice and example)."""
    from . import __version__
    from .convergence import METRICS, STUDIES, _allowed_methods
    from .layouts import KINDS
    from .sim.config import DENSITIES, KERNELS, SCHEME_VISCOUS, SCHEMES, VISCOUS_OPERATORS
    from .sim.scenarios import SCENARIOS
    from .sweeps import SWEEPABLE

    p = argparse.ArgumentParser(
        prog="partdiff",
        description=_wrap(DESCRIPTION),
        epilog=_epilog(None),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--version",
        action="version",
        version=f"partdiff {__version__}",
        help="print the version (partdiff X.Y.Z) and exit",
    )
    sub = p.add_subparsers(
        dest="command",
        required=True,
        metavar="COMMAND",
        help="what to run (partdiff COMMAND --help for its options)",
    )

    d = _subparser(
        sub,
        "demo",
        "quick 2D comparison of every Laplacian, with plots and tables",
        "Draw the Delaunay triangulation and Voronoi cells of a random cloud, run the "
        "laplacians2d study on regular and random clouds (figures, CSV/JSON, fitted "
        "exponents), draw the pointwise error map of FEM against SME, and end with a "
        "short SPH dam break. Every random cloud comes from --seed; demo.json records "
        "the seed, the versions and the files.",
    )
    d.add_argument(
        "--out",
        default="partdiff-demo",
        metavar="DIR",
        help="output folder (default: partdiff-demo)",
    )
    d.add_argument(
        "--sizes",
        type=_int_list(2),
        default=None,
        metavar="N,N,...",
        help="interior particle counts of the study (default: 100,400,1600,6400)",
    )
    d.add_argument(
        "--seed",
        type=_int_arg(0),
        default=0,
        metavar="S",
        help="seed of every random cloud: the geometry picture, the study's "
        "random layout and the error map (default: 0)",
    )
    _add_workers(d, 2, "threads running the study's cases (default: 2)")
    _add_quiet(d)
    d.add_argument(
        "--error-map",
        type=_int_arg(0),
        default=1600,
        metavar="N",
        help="interior particles of the pointwise error map, FEM lumped vs SME "
        "(0: skip; default: 1600)",
    )
    d.add_argument(
        "--dam-break",
        type=_int_arg(0),
        default=20,
        metavar="N",
        help="particles across the column of the closing SPH dam break (0: skip; default: 20)",
    )
    d.set_defaults(func=cmd_demo, _check=_check_out, _parser=d)

    by_quantity = {st.quantity: _allowed_methods(st.quantity) for st in STUDIES.values()}
    all_methods = tuple(dict.fromkeys(m for ms in by_quantity.values() for m in ms))
    c = _subparser(
        sub,
        "convergence",
        "run a convergence study of the document",
        "Run a convergence study: every method x layout x size x seed is one case; the "
        "table (CSV, JSON), the fitted exponents and the figures go to --out, and each "
        "finished case to OUT/cases, so a rerun computes only what is missing. The 2D "
        "Laplacian studies also draw a pointwise error map of FEM lumped vs SME.",
    )
    c.add_argument(
        "--study",
        required=True,
        choices=sorted(STUDIES),
        help="the study: " + "; ".join(f"{k}: {v.description}" for k, v in sorted(STUDIES.items())),
    )
    c.add_argument(
        "--methods",
        type=_choice_list(all_methods, "method"),
        default=None,
        metavar="M,M,...",
        help="comma-separated methods (default: the study's), among those of "
        "the study's quantity: "
        + "; ".join(f"{q}: {', '.join(ms)}" for q, ms in by_quantity.items()),
    )
    c.add_argument(
        "--layouts",
        type=_choice_list(KINDS, "layout"),
        default=None,
        metavar="L,L,...",
        help="comma-separated layouts: " + ", ".join(KINDS) + " (default: the study's)",
    )
    c.add_argument(
        "--sizes",
        type=_int_list(2),
        default=None,
        metavar="N,N,...",
        help="comma-separated interior particle counts, each >= 2 (default: the study's)",
    )
    c.add_argument(
        "--seeds",
        type=_int_list(0),
        default=None,
        metavar="S,S,...",
        help="comma-separated seeds, each >= 0 (default: the study's, 0,1,2)",
    )
    _add_workers(c, 2, "threads running the cases without --scheduler (default: 2)")
    _scheduler_arguments(c)
    c.add_argument(
        "--metric",
        default="L2_all",
        choices=METRICS,
        help="metric of the printed exponent table (default: L2_all)",
    )
    c.add_argument(
        "--out",
        default="partdiff-convergence",
        metavar="DIR",
        help="output folder; finished cases are kept in OUT/cases and not rerun "
        "(default: partdiff-convergence)",
    )
    c.add_argument(
        "--no-error-map",
        action="store_true",
        help="do not draw the pointwise error map of the laplacians2d and "
        f"maxent2d studies (drawn on the largest random cloud of at most "
        f"{CONVERGENCE_ERROR_MAP_MAX} particles, first seed)",
    )
    _add_quiet(c)
    c.set_defaults(func=cmd_convergence, _check=_check_convergence, _parser=c)

    w = _subparser(
        sub,
        "sweep",
        "run a registered function over a parameter grid (every combination)",
        "Run a registered function over the cartesian product of --grid values; one "
        "folder per case under --out, summary.csv and summary.json beside them.",
    )
    w.add_argument(
        "function",
        nargs="?",
        choices=sorted(SWEEPABLE),
        help="registered function (--list shows them with their parameters)",
    )
    w.add_argument(
        "--grid",
        type=_grid_item,
        action="append",
        metavar="NAME=V1,V2,...",
        help="a parameter and its values (repeat for each parameter)",
    )
    w.add_argument("--list", action="store_true", help="list the registered functions")
    _add_workers(w, 2, "threads running the cases without --scheduler (default: 2)")
    _scheduler_arguments(w)
    w.add_argument(
        "--out",
        default="partdiff-sweep",
        metavar="DIR",
        help="output folder (default: partdiff-sweep)",
    )
    _add_quiet(w)
    w.set_defaults(func=cmd_sweep, _check=_check_sweep, _parser=w)

    viscous = "; ".join(f"{s}: {', '.join(ops)}" for s, ops in SCHEME_VISCOUS.items())
    sm = _subparser(
        sub,
        "simulate",
        "run a particle simulation (docs/definitions.md §5)",
        "Run a particle simulation of a built-in scenario or of your own particles "
        "(custom): snapshots, VTU/PVD, monitors, checkpoint, PNG frames and a GIF go to "
        "--out.",
    )
    sm.add_argument(
        "scenario",
        choices=sorted(SCENARIOS) + ["custom"],
        help="built-in scenario, or custom with --particles",
    )
    sm.add_argument(
        "--resolution",
        type=_int_arg(1),
        default=None,
        metavar="N",
        help="particles across the characteristic width (default: the scenario's)",
    )
    sm.add_argument(
        "--t-end",
        type=_float_arg(0.0),
        default=None,
        metavar="T",
        help="end time [s] (default: the scenario's)",
    )
    sm.add_argument(
        "--scheme",
        default="sph",
        choices=SCHEMES,
        help="sph (kernel-sum volumes) or voronoi (closed Voronoi cells); default: sph",
    )
    sm.add_argument(
        "--viscosity",
        type=_float_arg(0.0, strict=False),
        default=None,
        metavar="NU",
        help="kinematic viscosity [m²/s], 0 inviscid (default: the scenario's)",
    )
    sm.add_argument(
        "--viscous-operator",
        default=None,
        choices=VISCOUS_OPERATORS,
        help=f"viscous operator of the scheme ({viscous}; default: the scheme's first)",
    )
    sm.add_argument(
        "--eta",
        type=_float_arg(0.0),
        default=1.0,
        metavar="ETA",
        help="voronoi: disk radius closing the free-surface cells, in units of "
        "the spacing (default: 1)",
    )
    sm.add_argument(
        "--alpha",
        type=_float_arg(0.0, strict=False),
        default=None,
        metavar="A",
        help="artificial viscosity α (default: the scenario's when inviscid, else 0)",
    )
    sm.add_argument(
        "--kernel",
        default="wendland",
        choices=KERNELS,
        help="SPH smoothing kernel (default: wendland)",
    )
    sm.add_argument(
        "--h-factor",
        type=_float_arg(0.0),
        default=None,
        metavar="F",
        help="smoothing length over the particle spacing (default: the scenario's)",
    )
    sm.add_argument(
        "--dt",
        type=_float_arg(0.0),
        default=None,
        metavar="DT",
        help="fixed time step [s] (default: adaptive)",
    )
    sm.add_argument(
        "--density",
        default=None,
        choices=DENSITIES,
        help="SPH density form (default: the scenario's)",
    )
    sm.add_argument(
        "--transport",
        type=_float_arg(0.0, strict=False),
        default=None,
        metavar="P",
        help="transport-velocity background pressure / (rho0 c0^2), closed "
        "flows; 0 = off (default: the scenario's)",
    )
    sm.add_argument(
        "--mach",
        type=_float_arg(0.0, maximum=0.1),
        default=None,
        metavar="M",
        help="Mach number of the equation of state, c0 = speed scale / M, in (0, 0.1] "
        "(default: 0.1; custom: give c0 in the particle file)",
    )
    sm.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: partdiff-SCENARIO)"
    )
    sm.add_argument(
        "--max-steps",
        type=_int_arg(0),
        default=None,
        metavar="K",
        help="stop after this many steps in total, writing a checkpoint (default: no limit)",
    )
    sm.add_argument(
        "--output-every",
        type=_float_arg(0.0),
        default=None,
        metavar="T",
        help="simulated time between snapshots [s] (default: t_end / 20)",
    )
    sm.add_argument(
        "--seed",
        type=_int_arg(0),
        default=0,
        metavar="S",
        help="seed of random initial data (periodic box; default: 0)",
    )
    sm.add_argument(
        "--restart", default=None, metavar="DIR", help="continue the run saved in DIR (bit for bit)"
    )
    sm.add_argument(
        "--particles",
        default=None,
        metavar="FILE.npz",
        help="custom: arrays fluid, walls, velocities, masses, spacing, box, ...",
    )
    sm.add_argument(
        "--workers",
        type=_int_arg(1),
        default=None,
        metavar="W",
        help="threads of the Rust core (default: all cores, or RAYON_NUM_THREADS)",
    )
    sm.add_argument("--no-frames", action="store_true", help="skip PNG frames and the GIF")
    _add_quiet(sm)
    sm.set_defaults(func=cmd_simulate, _check=_check_simulate, _parser=sm)

    cs = _subparser(
        sub,
        "compare-schemes",
        "SPH vs Voronoi-FEM vs Voronoi-SME at equal particle counts (markdown table)",
        "Run the hydrostatic tank, Taylor-Green vortex, Poiseuille flow, periodic box and "
        "dam break with SPH, Voronoi-FEM and Voronoi-SME at equal particle counts and write "
        "the errors against the exact answers (the dam break against Martin & Moyce) as a "
        "markdown table with figures.",
    )
    cs.add_argument(
        "--out",
        default="docs/results/compare-schemes.md",
        metavar="FILE.md",
        help="markdown file to write (default: docs/results/compare-schemes.md)",
    )
    cs.add_argument(
        "--size",
        type=_case_size,
        action="append",
        metavar="CASE=N[,N,...]",
        help="resolution(s) of a case (hydrostatic, taylor-green, poiseuille, "
        "periodic-box, dam-break; defaults 16; 20,30,50; 20; 12; 40,80); repeat for each "
        "case",
    )
    cs.set_defaults(func=cmd_compare_schemes, _check=_check_compare_schemes, _parser=cs)

    b = _subparser(
        sub,
        "bench",
        "time partdiff against scipy and NumPy (1- and 2-thread worker processes)",
        "Time partdiff against scipy and NumPy (kd-tree, Delaunay, Voronoi dual, FEM, "
        "SME, every Laplacian, the laplacians2d sweep) in worker processes with 1 and 2 "
        "threads, and print the ratios.",
    )
    from .bench import add_arguments as bench_arguments

    bench_arguments(b, parts=False)
    b.set_defaults(func=cmd_bench, _check=None, _parser=b)
    return p


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text


def main(argv=None) -> int:
    """Entry point of the ``partdiff`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    sub = args._parser
    if args._check is not None:
        why = args._check(args)
        if why:  # as argparse reports an error, but returned
            sub.print_usage(sys.stderr)
            print(f"{sub.prog}: error: {why}", file=sys.stderr)
            return 2
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{sub.prog}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, RuntimeError, ConnectionError, ImportError) as exc:
        print(f"{sub.prog}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (OSError, MemoryError, OverflowError) as exc:
        print(f"{sub.prog}: error: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return 1


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def reference_markdown() -> str:
    """The options of every subcommand as Markdown tables (the README's CLI reference)."""
    p = build_parser()
    out = []
    sub_action = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub_action._choices_actions}
    parsers = [("partdiff", p, "the command itself")]
    parsers += [(f"partdiff {name}", sp, helps[name]) for name, sp in sub_action.choices.items()]
    for name, sp, what in parsers:
        out.append(f"**`{name}`**: {what}.\n")
        out.append("| option | values | description |")
        out.append("| --- | --- | --- |")
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction | argparse._SubParsersAction):
                continue
            opt = ", ".join(f"`{s}`" for s in a.option_strings) or f"`{a.dest}`"
            if a.choices is not None:
                values = ", ".join(f"`{v}`" for v in a.choices)
            elif a.nargs == 0:
                values = "flag"
            else:
                values = f"`{a.metavar or a.dest.upper()}`"
            if a.required:
                values += " (required)"
            out.append("| " + " | ".join(_cell(x) for x in (opt, values, a.help)) + " |")
        out.append("")
    return "\n".join(out).rstrip("\n") + "\n"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
