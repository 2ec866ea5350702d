"""Simulations as sweep cases: :func:`simulation_case` runs one :func:`partdiff.simulate`
parameter set, :func:`case_summary` turns its result into one row of the sweep's table,
and :func:`fronts_figure` draws the dam-break fronts of every case of a sweep on one plot
with Martin & Moyce's measurements.

It is registered as ``"simulate"`` in :mod:`partdiff.sweeps`:

>>> import tempfile, partdiff as pdf
>>> grid = {"scenario": ["periodic-box"], "resolution": [10], "max_steps": [20],
...         "seed": [0, 1]}
>>> with tempfile.TemporaryDirectory() as out:
...     res = pdf.sweep("simulate", grid, out=out, progress=False)
>>> [r["steps"] for r in res.rows]
[20, 20]

Summary columns (every case): ``n_particles``, ``steps``, ``t`` (simulated time reached),
``particle_steps_per_s`` (particles × steps / wall seconds of the run),
``energy_drift`` (``(E_end − E_0)/E_ref``, E = kinetic + potential + internal, E_ref the
largest of |E_0| and the largest kinetic energy: a conservation check for the
inviscid, unforced periodic box, the work of body force, walls and viscosity otherwise),
``momentum_drift`` (|P_end − P_0| over
Σ m times the largest speed of the run; None for a run that never moves), ``max_speed``; and per scenario the
error measures of :mod:`partdiff.sim.validation` against the exact solutions of
docs/definitions.md §5:

* hydrostatic: ``p_rel_l2`` (below the top two layers), ``max_speed_over_sqrt_gH``,
  ``inside``;
* poiseuille: ``vx_rel_l2`` against the start-up series at the final time;
* taylor-green: ``decay_rate`` (fit of log kinetic energy over the run) and
  ``decay_rate_error`` (relative to 16π²ν/L²);
* dam-break: ``front_lead_mean`` and ``front_lead_max`` (Z_sim − Z_exp in units of a,
  over the measurements with T ≤ 3 that the run reached) and ``Z_final``.

The record kept in each case's ``result.json`` holds the parameters and the monitors
(the dam-break figure is drawn from them, so the figure needs no shared file system).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["case_record", "case_summary", "check_simulation_case", "fronts_figure",
           "simulation_case"]


def simulation_case(
    scenario: str = "dam-break",
    scheme: str = "sph",
    resolution: int | None = None,
    t_end: float | None = None,
    viscosity: float | None = None,
    viscous_operator: str = "morris",
    density: str | None = None,
    transport: float | None = None,
    kernel: str = "wendland",
    h_factor: float | None = None,
    alpha: float | None = None,
    dt: float | None = None,
    max_steps: int | None = None,
    seed: int = 0,
    frames: bool = False,
    out: str | None = None,
):
    """Run one simulation of a sweep (the arguments of :func:`partdiff.simulate`).

    The run writes its outputs to ``out`` (the sweep gives each case a folder); frames
    are off unless asked for. Returns the :class:`~partdiff.sim.SimulationResult`.
    """
    from . import simulate

    return simulate(
        scenario, scheme=scheme, resolution=resolution, t_end=t_end, viscosity=viscosity,
        viscous_operator=viscous_operator, density=density, transport=transport, kernel=kernel,
        h_factor=h_factor, alpha=alpha, dt=dt, max_steps=max_steps, seed=seed,
        frames=frames, out=out, progress=False,
    )


def check_simulation_case(scenario="dam-break", scheme="sph", **options) -> None:
    """Reject a parameter set before any task runs: unknown scenario or scheme, and the
    option checks of :class:`~partdiff.sim.SimConfig`."""
    from . import SCENARIOS
    from .config import SimConfig

    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {sorted(SCENARIOS)}")
    cfg_keys = ("viscosity", "viscous_operator", "density", "transport", "kernel", "h_factor",
                "alpha", "dt", "max_steps", "seed", "t_end")
    kw = {k: options[k] for k in cfg_keys if options.get(k) is not None}
    SimConfig(scheme=scheme, **{"t_end": 1.0, **kw}).validate()
    res = options.get("resolution")
    if res is not None and (isinstance(res, bool) or not isinstance(res, int) or res < 1):
        raise ValueError(f"resolution must be a positive int, got {res!r}")


def _energy(mon) -> np.ndarray:
    return mon["kinetic"] + mon["potential"] + mon["internal"]


def case_summary(run) -> dict:
    """The summary row of one simulation (columns: see the module docstring)."""
    from . import validation as val

    mon, p, st = run.monitors, run.params, run.state
    n = len(st["x"])
    e = _energy(mon)
    e_ref = max(abs(float(e[0])), float(np.max(mon["kinetic"])), np.finfo(float).tiny)
    mom0 = np.array([mon["momentum_x"][0], mon["momentum_y"][0]])
    mom1 = np.array([mon["momentum_x"][-1], mon["momentum_y"][-1]])
    scale = float(np.sum(st["m"])) * float(np.max(mon["max_speed"]))
    row = {
        "n_particles": n,
        "steps": int(mon["step"][-1]),
        "t": float(mon["t"][-1]),
        "particle_steps_per_s": n * run.steps / run.seconds if run.seconds > 0 else None,
        "energy_drift": float((e[-1] - e[0]) / e_ref),
        "momentum_drift": float(np.linalg.norm(mom1 - mom0) / scale) if scale > 0 else None,
        "max_speed": float(mon["max_speed"][-1]),
    }
    name = p["scenario"]
    if name == "hydrostatic":
        row.update(val.hydrostatic_errors(run))
    elif name == "poiseuille":
        fl = st["fluid"]
        ex = val.poiseuille_exact(st["x"][fl, 1], row["t"], p["F"], p["L"], p["nu"])
        row["vx_rel_l2"] = val.rel_l2(st["v"][fl, 0], ex) if row["t"] > 0 else None
    elif name == "taylor-green":
        rate = val.decay_rate(mon) if len(mon["t"]) > 2 else math.nan
        row["decay_rate"] = rate
        row["decay_rate_error"] = rate / p["decay_rate"] - 1.0
    elif name == "dam-break":
        a, g = p["a"], p["g"]
        t_reached = row["t"] * math.sqrt(2 * g / a)
        leads = [
            lead[tt <= t_reached]
            for tt, lead in val.experiment_lead(mon, a, g).values()
        ]
        leads = np.concatenate(leads) if leads else np.empty(0)
        row["front_lead_mean"] = float(np.mean(leads)) if leads.size else None
        row["front_lead_max"] = float(np.max(np.abs(leads))) if leads.size else None
        row["Z_final"] = float(mon["front_x"][-1] / a)
    return row


def case_record(run) -> dict:
    """What a case keeps in its ``result.json``: parameters and monitors (lists)."""
    return {
        "params": run.params,
        "monitors": {k: np.asarray(c).tolist() for k, c in run.monitors.items()},
    }


def fronts_figure(res, records: dict, out: str) -> dict:
    """The dam-break fronts of every dam-break case of a sweep on one plot, with the
    experiment: ``out/fronts.png``. ``records`` maps case → its :func:`case_record`.
    Returns ``{"fronts": path}``, or ``{}`` when the sweep has no dam-break case."""
    from .plots import front_plot

    runs, scale = {}, None
    for row in res.rows:
        rec = records.get(row["case"])
        if not rec or rec["params"].get("scenario") != "dam-break":
            continue
        prm = rec["params"]
        if scale is None:
            scale = (prm["a"], prm["g"])
        elif not np.allclose(scale, (prm["a"], prm["g"])):
            continue  # one plot in one unit: cases of another a or g are left out
        label = ", ".join(f"{k}={row[k]}" for k in res.grid) or row["case"]
        runs[label] = {k: np.asarray(c) for k, c in rec["monitors"].items()}
    if not runs:
        return {}
    path = front_plot(os.path.join(out, "fronts.png"), runs, *scale)
    return {"fronts": path}
