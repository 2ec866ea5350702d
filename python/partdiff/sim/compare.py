"""SPH against the Voronoi scheme at equal particle counts (``partdiff compare-schemes``).

Each row runs one scenario with both schemes, every other option at its default, and
measures against the exact answer:

* hydrostatic tank: largest relative pressure error below the top two layers at the end
  (p = ρ₀ g (H − y));
* Taylor–Green: fitted kinetic-energy decay rate over ``t ≤ tg_t_end`` against
  16π²ν/L² (the window is short because the Voronoi scheme, without mesh
  regularisation, blows up at t ≈ 0.23; docs/simulation.md);
* Poiseuille: relative L2 error of v_x against the series at t = L²/ν;
* periodic box: largest |ΔE| / E_kin(0) over ``box_t_end`` at the CFL step.

Plus particle-steps per CPU-second of each run (``time.process_time``: noisy on a shared
machine, and of whatever build is installed).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from .driver import SimulationError
from .validation import decay_rate, poiseuille_errors

SCHEMES = ("sph", "voronoi")


def _timed(**kw):
    from . import simulate

    c0 = time.process_time()
    run = simulate(progress=False, frames=False, **kw)
    cpu = time.process_time() - c0
    n = int(run.params["n_fluid"])
    return run, n * run.steps / cpu if cpu > 0 else float("nan")


def _hydrostatic(scheme, n):
    run, rate = _timed(scenario="hydrostatic", scheme=scheme, resolution=n, t_end=2.0)
    st, p = run.state, run.params
    fl = st["fluid"]
    y = st["x"][fl, 1]
    sel = y < p["H"] - 2 * p["dx"]
    exact = p["rho0"] * p["g"] * (p["H"] - y[sel])
    return float(np.max(np.abs(st["p"][fl][sel] - exact) / exact)), run, rate


def _taylor_green(scheme, n, t_end):
    run, rate = _timed(scenario="taylor-green", scheme=scheme, resolution=n, t_end=t_end)
    return float(decay_rate(run.monitors) / run.params["decay_rate"] - 1.0), run, rate


def _poiseuille(scheme, n):
    from .scenarios import poiseuille

    tv = poiseuille(n).params["t_visc"]
    run, rate = _timed(scenario="poiseuille", scheme=scheme, resolution=n, t_end=tv,
                       output_every=0.5 * tv, keep_snapshots=True)
    errs = poiseuille_errors(run)
    return float(errs[max(errs)]), run, rate


def _box(scheme, n, t_end):
    run, rate = _timed(scenario="periodic-box", scheme=scheme, resolution=n, t_end=t_end)
    m = run.monitors
    e = m["kinetic"] + m["internal"]
    return float(np.max(np.abs(e - e[0])) / m["kinetic"][0]), run, rate


#: the cases of :func:`compare` and their default resolutions
DEFAULT_SIZES = {"hydrostatic": 16, "taylor-green": 30, "poiseuille": 20, "periodic-box": 12}


def compare(sizes: dict | None = None, tg_t_end: float = 0.15, box_t_end: float = 0.1) -> list:
    """Run every case with both schemes; a list of row dicts (case, n_fluid, measure,
    then per scheme the error and particle-steps per CPU-second).

    ``sizes`` maps ``hydrostatic``, ``taylor-green``, ``poiseuille``, ``periodic-box`` to
    resolutions (defaults 16, 30, 20, 12).

    >>> rows = compare({"hydrostatic": 4, "taylor-green": 10, "poiseuille": 4,
    ...                 "periodic-box": 8}, tg_t_end=0.01, box_t_end=0.01)
    >>> [r["case"] for r in rows]
    ['hydrostatic', 'taylor-green', 'poiseuille', 'periodic-box']
    """
    unknown = sorted(set(sizes or {}) - set(DEFAULT_SIZES))
    if unknown:
        raise ValueError(
            f"sizes: unknown case(s) {unknown}; the cases are {', '.join(DEFAULT_SIZES)}"
        )
    sz = dict(DEFAULT_SIZES)
    sz.update(sizes or {})
    cases = [
        ("hydrostatic", "largest relative error of p vs ρ₀g(H−y) below the top two layers, t = 2 s",
         lambda s: _hydrostatic(s, sz["hydrostatic"])),
        ("taylor-green", f"fitted KE decay rate / 16π²ν − 1, t ≤ {tg_t_end:g}",
         lambda s: _taylor_green(s, sz["taylor-green"], tg_t_end)),
        ("poiseuille", "rel. L2 of v_x vs the series at t = L²/ν",
         lambda s: _poiseuille(s, sz["poiseuille"])),
        ("periodic-box", f"largest ΔE / E_kin(0), t ≤ {box_t_end:g}, CFL step",
         lambda s: _box(s, sz["periodic-box"], box_t_end)),
    ]
    rows = []
    for name, what, f in cases:
        row = {"case": name, "resolution": sz[name], "measure": what}
        for s in SCHEMES:
            try:
                err, run, rate = f(s)
                row[s] = err
                row[f"{s}_rate"] = rate
                row["n_fluid"] = int(run.params["n_fluid"])
            except SimulationError as exc:  # a blow-up is a result of the comparison
                row[s] = float("nan")
                row[f"{s}_rate"] = float("nan")
                row[f"{s}_error"] = str(exc).splitlines()[0]
        rows.append(row)
    return rows


def to_markdown(rows: list) -> str:
    """The comparison table as markdown (errors, then particle-steps per CPU-second)."""
    lines = [
        "# SPH against Voronoi-FEM at equal particle counts",
        "",
        "Written by `partdiff compare-schemes`. Errors against exact answers; every option",
        ("at its default (docs/simulation.md). Particle-steps per CPU-second are "
         "**noisy timings** (shared machine, whatever build is installed): compare them only "
         "on a quiet machine with a release build."),
        "",
        ("Taylor–Green is fitted over a short window only: the Voronoi scheme (no mesh "
         "regularisation) blows up at t ≈ 0.23 at 30 × 30 (docs/simulation.md); the SPH "
         "rate over the full run t ≤ 1 is in the README."),
        "",
        ("| case | resolution | fluid particles | measure | SPH | Voronoi | "
         "SPH particle-steps/CPU-s | Voronoi particle-steps/CPU-s |"),
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def fmt(x):
        return "failed" if not math.isfinite(x) else f"{x:.3g}"

    for r in rows:
        lines.append(
            f"| {r['case']} | {r['resolution']} | {r.get('n_fluid', '')} | {r['measure']} | "
            f"{fmt(r['sph'])} | {fmt(r['voronoi'])} | {fmt(r['sph_rate'])} | "
            f"{fmt(r['voronoi_rate'])} |"
        )
    for r in rows:
        for s in SCHEMES:
            if f"{s}_error" in r:
                lines.append(f"\n{r['case']}, {s}: {r[f'{s}_error']}")
    return "\n".join(lines) + "\n"


def main(out: str = "docs/results/compare-schemes.md", sizes: dict | None = None) -> str:
    """Run :func:`compare` and write the markdown table to ``out``; returns the path."""
    rows = compare(sizes)
    d = os.path.dirname(out)
    if d:
        os.makedirs(d, exist_ok=True)
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(to_markdown(rows))
    return out


__all__ = ["compare", "main", "to_markdown"]
