"""The thin driver: build the Rust simulation from a set-up, ask it for blocks of steps
between monitor and output times (the GIL is released for each block), and write the
outputs. It never loops over particles.

Outputs go to ``out`` (see :mod:`partdiff.sim.outputs`); stepping never depends on the
output cadence (no step is shortened to land on an output time), so a restarted run and
an uninterrupted one take the same steps whatever ``output_every`` is.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from . import outputs, plots
from .config import SimConfig
from .scenarios import Setup


class SimulationError(RuntimeError):
    """A run blew up (NaN, a particle outside the domain, a collapsing time step).

    Attributes ``step``, ``particle`` and ``t`` name where; ``last_snapshot`` is the
    last good snapshot written (or None).
    """

    def __init__(self, message, step=None, particle=None, t=None, last_snapshot=None):
        super().__init__(message)
        self.step, self.particle, self.t = step, particle, t
        self.last_snapshot = last_snapshot


@dataclass
class SimulationResult:
    """What :func:`partdiff.simulate` returns.

    Attributes
    ----------
    monitors : dict of ndarray
        Columns of docs/definitions.md §10 (``t``, ``step``, ``dt``, ``kinetic``,
        ``potential``, ``internal``, ``momentum_x``, ``momentum_y``, ``max_speed``, and
        for the dam break ``front_x``, ``column_h``).
    params : dict
        Physical and numerical parameters of the run, and counts of its last step:
        ``steps``, ``neighbour_builds``, ``viscous_fallbacks`` (fluid particles whose
        SME viscous row was unusable and took the FEM weights; 0 for other operators).
    state : dict of ndarray
        Last state: ``x``, ``v``, ``p``, ``rho``, ``m``, ``fluid``.
    out : str or None
        Output folder.
    files : dict
        Paths written.
    snapshots : list of (t, dict)
        In-memory snapshots (only with ``keep_snapshots=True``).
    """

    monitors: dict
    params: dict
    state: dict
    out: str | None = None
    files: dict = field(default_factory=dict)
    snapshots: list = field(default_factory=list)
    steps: int = 0
    seconds: float = 0.0


def build(setup: Setup, cfg: SimConfig):
    """The Rust ``Simulation2D`` for ``setup`` with the options of ``cfg``; and the
    resolved parameters."""
    nu = setup.nu if cfg.viscosity is None else float(cfg.viscosity)
    if cfg.alpha is not None:
        alpha = float(cfg.alpha)
    else:
        alpha = setup.alpha if nu == 0 else 0.0
    hf = setup.h_factor
    h = hf * setup.spacing
    density = cfg.density or setup.density
    transport = float(setup.transport if cfg.transport is None else cfg.transport)
    # p_t of the transport-velocity shift (either scheme), in units of ρ₀c₀²
    p_transport = (
        transport * setup.rho0 * setup.c0**2 if transport > 0 else None
    )
    m = np.asarray(setup.m, dtype=float)
    if cfg.scheme == "voronoi":
        # a lattice particle's Voronoi cell is Δx²: masses made as ρ·V_lattice(kernel)
        # become ρ·Δx², so the initial densities are the scenario's
        vcell = setup.spacing**2
        if setup.mass_volume is not None:
            m = m * (vcell / setup.mass_volume)
    else:
        # what the summation gives a lattice particle of this mass
        vcell = _core.sim_lattice_volume(setup.kernel, h, setup.spacing)
    rho = np.ascontiguousarray(m / vcell, dtype=float)
    kw = {
        "spacing": setup.spacing, "h": h, "kernel": setup.kernel, "skin": cfg.skin_factor * h,
        "rho0": setup.rho0, "c0": setup.c0, "gamma": 7, "background": setup.background,
        "clamp": setup.clamp, "nu": nu, "alpha": alpha, "viscous_operator": cfg.viscous,
        "body": tuple(float(b) for b in setup.body), "cfl": cfg.cfl, "visc_cfl": cfg.visc_cfl,
        "force_cfl": cfg.force_cfl, "dt": cfg.dt, "min_distance": 0.5 * setup.spacing,
        "front": setup.front, "scheme": cfg.scheme, "workers": cfg.workers, "density": density,
        "delta": float(cfg.delta), "rho": rho, "transport": p_transport, "eta": float(cfg.eta),
    }
    sim = _core.Simulation2D(
        np.ascontiguousarray(setup.x, dtype=float),
        np.ascontiguousarray(setup.v, dtype=float),
        np.ascontiguousarray(m, dtype=float),
        np.ascontiguousarray(setup.fluid, dtype=bool),
        tuple(float(c) for c in setup.lo),
        tuple(float(c) for c in setup.hi),
        tuple(bool(p) for p in setup.periodic),
        **kw,
    )
    params = dict(setup.params)
    params.update(
        scenario=setup.name, scheme=cfg.scheme, dx=setup.spacing, h=h, h_factor=hf,
        kernel=setup.kernel, nu=nu, alpha=alpha, viscous_operator=cfg.viscous,
        background=setup.background, clamp=setup.clamp, gamma=7, rho0=setup.rho0,
        c0=setup.c0, body=list(setup.body), n_fluid=setup.n_fluid, n_wall=setup.n_wall,
        skin=cfg.skin_factor * h, walls="Adami, Hu & Adams (2012)", density=density,
        delta=float(cfg.delta) if density == "continuity" and cfg.scheme == "sph" else None,
        transport=p_transport,
    )
    if cfg.scheme == "voronoi":
        params.update(eta=float(cfg.eta), walls="wall particles as Voronoi cells, Adami "
                      "pressure", volume="closed Voronoi cell")
    return sim, params


def _progress(enabled, total, desc):
    if enabled is False:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    disable = None if enabled is None else not enabled  # None: quiet off a terminal
    if enabled is None and not sys.stderr.isatty():
        disable = True
    return tqdm(total=total, desc=desc, unit="s(sim)", disable=disable,
                bar_format="{l_bar}{bar}| t={n:.4g}/{total:.4g} [{elapsed}<{remaining}]")


def run(
    setup: Setup,
    cfg: SimConfig,
    *,
    out: str | None = None,
    restart: dict | None = None,
    progress: bool | None = None,
    frames: bool = True,
    keep_snapshots: bool = False,
    run_record: dict | None = None,
) -> SimulationResult:
    """Run ``setup`` with ``cfg`` to ``cfg.t_end`` (or ``cfg.max_steps``), writing the
    outputs to ``out`` if given; ``restart`` is a loaded checkpoint to continue from."""
    cfg.validate()
    if out is not None:
        outputs.check_writable(out)
    t0 = time.perf_counter()
    sim, params = build(setup, cfg)
    t_end = float(cfg.t_end)
    out_every = cfg.output_every or t_end / 20.0
    mon_every = cfg.monitor_every or out_every / 10.0
    max_steps = math.inf if cfg.max_steps is None else int(cfg.max_steps)
    mon: dict = {}
    pvd: list = []
    frame_paths: list = []
    snaps: list = []
    files: dict = {}
    last_snapshot = None
    snap_index = 0
    state0 = sim.state()
    fl = state0["fluid"]
    # a fixed colour range for every frame: 0 .. 1.1 x the largest initial pressure
    # (or the scenario's hydrostatic scale)
    pmax = float(np.max(state0["p"][fl])) if fl.any() else 1.0
    pmin = float(np.min(state0["p"][fl]))
    if pmax - pmin <= 0:
        pmax = pmin + max(abs(pmin), 1.0) * 0.01
    plim = (min(0.0, pmin), 1.1 * pmax) if setup.clamp else (pmin, pmax)
    box = (*setup.lo, *setup.hi)
    # Voronoi frames draw the cells: the closure the run uses (src/sim/voronoi.rs)
    cells = None
    if cfg.scheme == "voronoi":
        cells = {"spacing": setup.spacing, "eta": float(cfg.eta), "lo": tuple(setup.lo),
                 "hi": tuple(setup.hi), "periodic": tuple(setup.periodic)}
    if setup.name in ("dam-break", "hydrostatic"):
        box = (setup.lo[0], setup.lo[1], setup.hi[0], setup.hi[1] / 1.5)

    if restart is not None:
        if not (np.array_equal(restart["m"], setup.m) and np.array_equal(restart["fluid"], setup.fluid)):
            raise ValueError("restart: the checkpoint's particles do not match this set-up")
        sim.restore(
            {k: v for k, v in restart.items() if k not in ("m", "fluid") and k[0] != "_"}
        )
        if out is not None and os.path.exists(os.path.join(out, "monitors.csv")):
            old = outputs.read_monitors(os.path.join(out, "monitors.csv"))
            keep = old["step"] <= sim.steps
            mon = {k: list(v[keep]) for k, v in old.items()}
        pvd = list(restart.get("_pvd", []))
        snap_index = int(restart.get("_snap_index", 0))

    def record():
        row = sim.monitors()
        for k, v in row.items():
            mon.setdefault(k, []).append(v)

    record_cols = run_record or {}

    def write_snapshot():
        nonlocal snap_index, last_snapshot
        st = sim.state()
        if keep_snapshots:
            snaps.append((sim.t, st))
        if out is None:
            return
        paths = outputs.snapshot(out, snap_index, st, sim.t, sim.steps)
        rel = os.path.relpath(paths["vtu"], out)
        pvd.append((sim.t, rel))
        outputs.write_pvd(out, pvd)
        last_snapshot = paths["npz"]
        if frames:
            fp = os.path.join(out, "frames", f"frame_{snap_index:05d}.png")
            title = f"{setup.name}, t = {sim.t:.4g} s, step {sim.steps}"
            if setup.name == "dam-break":
                title += f", T = t√(2g/a) = {sim.t * setup.params['T_scale']:.2f}"
            frame_paths.append(plots.pressure_frame(fp, st, sim.t, title, plim, box, cells))
        snap_index += 1

    def write_checkpoint():
        if out is None:
            return
        ck = sim.checkpoint()
        rec = dict(record_cols)
        rec["pvd"] = pvd
        rec["snap_index"] = snap_index
        outputs.save_checkpoint(out, ck, setup.m, setup.fluid, rec)
        files["checkpoint"] = os.path.join(out, "checkpoint.npz")

    if restart is None:
        record()
        write_snapshot()
    def after(t, every):
        # the first multiple of `every` strictly after t (robust to rounding of t/every)
        k = math.floor(t / every) + 1
        while k * every <= t:
            k += 1
        return k * every

    next_out = after(sim.t, out_every)
    next_mon = after(sim.t, mon_every)
    bar = _progress(progress, t_end, setup.name)
    steps_before = sim.steps
    try:
        while sim.t < t_end and sim.steps < max_steps:
            target = min(next_out, next_mon, t_end)
            left = max_steps - sim.steps
            t_prev = sim.t
            try:
                sim.advance(int(min(left, 2**62)), target)
            except _core.SimulationError as exc:
                msg, step, particle, t = exc.args
                if out is not None:
                    outputs.write_monitors(out, {k: np.asarray(v) for k, v in mon.items()})
                where = f"; last good snapshot: {last_snapshot}" if last_snapshot else ""
                raise SimulationError(msg + where, step, particle, t, last_snapshot) from None
            if bar is not None:
                bar.update(min(sim.t, t_end) - min(t_prev, t_end))
            if sim.t >= next_mon or sim.t >= t_end or sim.steps >= max_steps:
                record()
                next_mon = after(sim.t, mon_every)
            if sim.t >= next_out:
                write_snapshot()
                write_checkpoint()
                next_out = after(sim.t, out_every)
                if out is not None:
                    outputs.write_monitors(out, {k: np.asarray(v) for k, v in mon.items()})
    finally:
        if bar is not None:
            bar.close()
    if mon["step"][-1] != sim.steps:
        record()
    if not pvd or pvd[-1][0] != sim.t:
        write_snapshot()
    write_checkpoint()
    monitors = {k: np.asarray(v) for k, v in mon.items()}
    monitors["step"] = monitors["step"].astype(np.int64)
    if out is not None:
        files["monitors"] = outputs.write_monitors(out, monitors)
        files["pvd"] = os.path.join(out, "particles.pvd")
        if frames:
            files["monitors_plot"] = plots.monitors_plot(
                os.path.join(out, "monitors.png"), monitors, f"{setup.name} ({cfg.scheme})"
            )
            all_frames = sorted(
                os.path.join(out, "frames", f) for f in os.listdir(os.path.join(out, "frames"))
                if f.endswith(".png")
            )
            files["gif"] = plots.gif(os.path.join(out, "pressure.gif"), all_frames)
            files["frames"] = all_frames
        if frames and setup.name == "dam-break":
            files["front_plot"] = plots.front_plot(
                os.path.join(out, "front.png"),
                {f"{cfg.scheme.upper() if cfg.scheme == 'sph' else 'Voronoi'}, {setup.params['a'] / setup.spacing:.0f} particles across a": monitors},
                setup.params["a"], setup.params["g"],
            )
    st = sim.state()
    state = {k: st[k] for k in ("x", "v", "p", "rho", "m", "fluid")}
    params["steps"] = int(sim.steps)
    params["neighbour_builds"] = int(sim.neighbour_builds)
    params["viscous_fallbacks"] = int(sim.viscous_fallbacks)
    params["dt0"] = float(sim.dt0)
    return SimulationResult(
        monitors=monitors, params=params, state=state, out=out, files=files,
        snapshots=snaps, steps=int(sim.steps - steps_before),
        seconds=time.perf_counter() - t0,
    )
