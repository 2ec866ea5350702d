"""Particle hydrodynamics: the SPH scheme of the document (§4.3.2) and its Voronoi scheme
(§4.3.1, §5.1, §8.1), Adami walls,
kick–drift–kick time stepping, the scenarios of docs/definitions.md §5, and outputs a
user can open (npz, VTU + PVD for ParaView, monitors.csv, pressure frames and GIF,
checkpoints).

>>> import partdiff as pdf
>>> run = pdf.simulate("hydrostatic", resolution=8, t_end=0.01, progress=False)
>>> sorted(run.state)
['fluid', 'm', 'p', 'rho', 'v', 'x']
>>> int(run.monitors["step"][-1]) > 0
True
"""

from __future__ import annotations

import dataclasses
import inspect
import os

from .config import PLANNED_SCHEMES, SCHEMES, VISCOUS_OPERATORS, VORONOI_H_FACTOR, SimConfig
from .driver import SimulationError, SimulationResult, run
from .outputs import load_checkpoint, read_monitors
from .scenarios import (
    SCENARIOS,
    Setup,
    custom,
    dam_break,
    hydrostatic,
    lattice,
    periodic_box,
    poiseuille,
    taylor_green,
)

_SETUP_SCALARS = [f.name for f in dataclasses.fields(Setup) if f.name not in ("x", "v", "m", "fluid")]


def _record(setup: Setup, cfg: SimConfig) -> dict:
    s = {k: getattr(setup, k) for k in _SETUP_SCALARS}
    for k in ("lo", "hi", "periodic", "body", "front"):
        if s[k] is not None:
            s[k] = list(s[k])
    return {"scenario": setup.name, "setup": s, "config": cfg.to_dict()}


def _setup_from_record(rec: dict, ck: dict) -> Setup:
    s = dict(rec["setup"])
    for k in ("lo", "hi", "periodic", "body", "front"):
        if s.get(k) is not None:
            s[k] = tuple(s[k])
    return Setup(x=ck["x"], v=ck["v"], m=ck["m"], fluid=ck["fluid"].astype(bool), **s)


def simulate(
    scenario="dam-break",
    *,
    scheme: str = "sph",
    resolution: int | None = None,
    t_end: float | None = None,
    viscosity: float | None = None,
    viscous_operator: str | None = None,
    out: str | None = None,
    max_steps: int | None = None,
    output_every: float | None = None,
    monitor_every: float | None = None,
    seed: int = 0,
    restart: str | None = None,
    progress: bool | None = None,
    frames: bool = True,
    workers: int | None = None,
    alpha: float | None = None,
    kernel: str = "wendland",
    h_factor: float | None = None,
    dt: float | None = None,
    density: str | None = None,
    delta: float = 0.1,
    transport: bool | float | None = None,
    keep_snapshots: bool = False,
    eta: float = 1.0,
    **scenario_options,
) -> SimulationResult:
    """Run a particle simulation.

    Parameters
    ----------
    scenario : str or Setup
        ``"hydrostatic"``, ``"dam-break"``, ``"poiseuille"``, ``"taylor-green"``,
        ``"periodic-box"``, or a :class:`Setup` (e.g. from :func:`custom`, the user's own
        particles).
    scheme : str
        ``"sph"`` (document §4.3.2) or ``"voronoi"`` (the document's Voronoi particles,
        §4.3.1, §5.1, §8.1: closed Voronoi cells, exact volume derivatives, lumped FEM
        viscosity; docs/simulation.md). Every scenario runs with both.
    resolution : int, optional
        Particles across the characteristic width (dam break: the column width a;
        hydrostatic: the depth; Poiseuille: the gap; Taylor–Green, box: the side).
    t_end : float, optional
        End time in seconds (default: the scenario's).
    viscosity : float, optional
        Kinematic viscosity ν in m²/s (0 = inviscid; default: the scenario's).
    viscous_operator : str, optional
        SPH: ``"morris"`` (default) or ``"monaghan"``; Voronoi: ``"fem"`` (default),
        ``"covolume"`` or ``"sme"``.
    out : str, optional
        Output folder (snapshots, VTU/PVD, monitors.csv, frames, GIF, checkpoint). It is
        created and checked for writing before any step.
    max_steps : int, optional
        Stop after this many steps (a checkpoint is written; ``restart`` continues).
    output_every, monitor_every : float, optional
        Simulated time between snapshots (default t_end/20) and monitor rows
        (default output_every/10).
    seed : int
        Seed of random initial data.
    restart : str, optional
        A folder with ``checkpoint.npz``: continue that run bit for bit (to ``t_end``
        if given, else the saved one); the other options are taken from the checkpoint.
    progress : bool, optional
        tqdm progress bar with ETA (default: only on a terminal).
    frames : bool
        Write the figures: PNG pressure frames, their GIF, the monitors plot (and the
        dam-break front against Martin & Moyce).
    workers : int, optional
        Threads of the Rust core for this run.
    alpha, kernel, h_factor, dt
        Artificial viscosity, kernel, h/Δx, fixed time step (see :class:`SimConfig`).
    density, delta
        ``"summation"`` (the document's) or ``"continuity"`` (δ-SPH with coefficient
        ``delta``); default: the scenario's.
    transport : bool or float, optional
        The transport-velocity correction for flows without a free surface, its pressure
        ``p_t`` in units of ρ₀c₀² (True: 1; False: off); default: the scenario's
        (Taylor–Green: 5, elsewhere off). SPH: Adami, Hu & Adams (2013), the shift of a
        uniform background pressure. Voronoi: the shift towards each cell's centroid,
        projected so that it keeps every cell area to first order (docs/simulation.md).
    keep_snapshots : bool
        Also keep every snapshot in memory (``result.snapshots``).
    eta : float
        Voronoi: radius of the disks closing the free-surface cells, in units of Δx.
    **scenario_options
        Passed to the scenario function (e.g. ``a=``, ``g=``, ``rho0=``).

    Returns
    -------
    SimulationResult
        ``.monitors``, ``.params``, ``.state`` (docs/definitions.md §10).
    """
    if restart is not None:
        ck, rec = load_checkpoint(restart)
        cfg = SimConfig.from_dict(rec["config"])
        if t_end is not None:
            cfg.t_end = float(t_end)
        cfg.max_steps = max_steps
        if workers is not None:
            cfg.workers = workers
        setup = _setup_from_record(rec, ck)
        ck["_pvd"] = [tuple(e) for e in rec.get("pvd", [])]
        ck["_snap_index"] = rec.get("snap_index", 0)
        out = restart if out is None else out
        return run(setup, cfg.validate(), out=out, restart=ck, progress=progress,
                   frames=frames, keep_snapshots=keep_snapshots,
                   run_record={k: rec[k] for k in ("scenario", "setup", "config")}
                   | {"config": cfg.to_dict()})
    cfg = SimConfig(
        scheme=scheme, t_end=1.0, viscosity=viscosity, viscous_operator=viscous_operator,
        alpha=alpha, kernel=kernel, h_factor=h_factor, dt=dt, density=density, delta=delta,
        transport=transport,
        output_every=output_every,
        monitor_every=monitor_every, max_steps=max_steps, seed=seed, workers=workers, eta=eta,
    )
    cfg.validate()
    if isinstance(scenario, Setup):
        if resolution is not None or scenario_options:
            raise ValueError("resolution and scenario options apply to named scenarios only")
        setup = scenario
    else:
        if scenario not in SCENARIOS:
            raise ValueError(
                f"unknown scenario {scenario!r}; expected one of {sorted(SCENARIOS)} or a Setup"
            )
        opts = dict(scenario_options)
        opts["kernel"] = kernel
        if h_factor is not None:
            opts["h_factor"] = h_factor
        elif scheme == "voronoi":
            opts["h_factor"] = VORONOI_H_FACTOR
        if scenario == "periodic-box":
            opts.setdefault("seed", seed)
        if resolution is not None:
            opts["resolution"] = resolution
        if transport is not None and "transport" in inspect.signature(SCENARIOS[scenario]).parameters:
            # the scenario sets its equation of state for it (e.g. Taylor–Green's background)
            opts["transport"] = float(transport)
            cfg.transport = None
        try:
            setup = SCENARIOS[scenario](**opts)
        except TypeError as exc:
            raise ValueError(f"scenario {scenario!r}: {exc}") from None
    cfg.t_end = setup.t_end if t_end is None else t_end
    cfg.validate()
    if out is not None:
        out = os.fspath(out)
    return run(setup, cfg, out=out, progress=progress, frames=frames,
               keep_snapshots=keep_snapshots, run_record=_record(setup, cfg))


__all__ = [
    "PLANNED_SCHEMES",
    "SCENARIOS",
    "SCHEMES",
    "VISCOUS_OPERATORS",
    "Setup",
    "SimConfig",
    "SimulationError",
    "SimulationResult",
    "custom",
    "dam_break",
    "hydrostatic",
    "lattice",
    "periodic_box",
    "poiseuille",
    "read_monitors",
    "simulate",
    "taylor_green",
]
