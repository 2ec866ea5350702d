"""Exact solutions and error measures of the validation scenarios, and the study that
produces the README's simulation tables and figures (``python -m partdiff.sim.validation
OUT``).

* Hydrostatic tank: ``p = ρ₀ g (H − y)``.
* Poiseuille flow from rest (Morris, Fox & Zhu 1997):
  ``v_x(y, t) = F y (L − y)/(2ν) − Σ_{k odd} 4 F L²/(ν π³ k³) sin(kπy/L) exp(−k²π²νt/L²)``.
* Taylor–Green vortex: kinetic energy ``∝ exp(−16π²νt/L²)``.
* Dam break: Martin & Moyce (1952) surge front Z/a against T = t√(2g/a).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np


def rel_l2(approx, exact) -> float:
    """``sqrt(Σ (approx − exact)² / Σ exact²)``."""
    approx, exact = np.asarray(approx, float), np.asarray(exact, float)
    return float(np.sqrt(np.sum((approx - exact) ** 2) / np.sum(exact**2)))


def poiseuille_exact(y, t: float, F: float, L: float, nu: float, terms: int = 200):
    """Morris et al. (1997) series for the start-up of plane Poiseuille flow.

    >>> float(poiseuille_exact(0.5, 1e9, 2e-4, 1e-3, 1e-6))  # steady: F L²/(8ν)
    2.5e-05
    """
    y = np.asarray(y, float)
    v = F * y * (L - y) / (2 * nu)
    for k in range(1, 2 * terms, 2):
        v = v - 4 * F * L**2 / (nu * math.pi**3 * k**3) * np.sin(k * math.pi * y / L) * math.exp(
            -(k**2) * math.pi**2 * nu * t / L**2
        )
    return v


def hydrostatic_errors(run, layers_excluded: int = 2) -> dict:
    """Pressure error (relative L2 over the fluid below the top ``layers_excluded``
    layers), largest speed over √(gH), and whether all fluid stayed in the tank."""
    st, p = run.state, run.params
    fl = st["fluid"]
    y = st["x"][fl, 1]
    H, g, rho0, dx = p["H"], p["g"], p["rho0"], p["dx"]
    sel = y < H - layers_excluded * dx
    exact = rho0 * g * (H - y[sel])
    x = st["x"][fl]
    inside = bool(np.all((x[:, 0] >= 0) & (x[:, 0] <= p["W"]) & (x[:, 1] >= 0)))
    return {
        "p_rel_l2": rel_l2(st["p"][fl][sel], exact),
        "max_speed_over_sqrt_gH": float(run.monitors["max_speed"][-1] / math.sqrt(g * H)),
        "inside": inside,
    }


def poiseuille_errors(run) -> dict:
    """Relative L2 of v_x against the series at every kept snapshot time."""
    p = run.params
    out = {}
    for t, st in run.snapshots:
        fl = st["fluid"]
        y = st["x"][fl, 1]
        ex = poiseuille_exact(y, t, p["F"], p["L"], p["nu"])
        if t > 0:
            out[t / p["t_visc"]] = rel_l2(st["v"][fl, 0], ex)
    return out


def decay_rate(monitors, t_from: float = 0.0) -> float:
    """Least-squares slope of −log(kinetic energy) against t for t ≥ ``t_from``."""
    t, e = monitors["t"], monitors["kinetic"]
    sel = t >= t_from
    return float(-np.polyfit(t[sel], np.log(e[sel]), 1)[0])


def front_at(monitors, a: float, g: float, T):
    """Z/a interpolated at dimensionless times T."""
    ts = monitors["t"] * math.sqrt(2 * g / a)
    return np.interp(np.asarray(T, float), ts, monitors["front_x"] / a)


def experiment_lead(monitors, a: float, g: float, T_max: float = 3.0) -> dict:
    """Z_SPH − Z_exp (in units of a) at each Martin & Moyce point with T ≤ T_max."""
    from .plots import martin_moyce

    out = {}
    for width, (tt, z) in martin_moyce().items():
        sel = tt <= T_max
        out[width] = (tt[sel], front_at(monitors, a, g, tt[sel]) - z[sel])
    return out


def main(out: str = "docs/results/sim") -> int:  # pragma: no cover - the long study
    """Run every validation case and write tables and figures to ``out``."""
    from . import simulate
    from .plots import front_plot

    os.makedirs(out, exist_ok=True)
    lines = []
    # dam break at three resolutions
    runs = {}
    for n in (20, 40, 80):
        r = simulate("dam-break", resolution=n, t_end=None, progress=True, frames=False,
                     out=os.path.join(out, f"dam-break-{n}"))
        runs[n] = r
    a, g = runs[20].params["a"], runs[20].params["g"]
    front_plot(os.path.join(out, "dam_break_front.png"),
               {f"SPH, {n} across a": r.monitors for n, r in runs.items()}, a, g)
    from .plots import martin_moyce

    lines.append("| T | Martin & Moyce (a = 2.25 in) | SPH 20 | SPH 40 | SPH 80 |")
    lines.append("| --- | --- | --- | --- | --- |")
    tt, zz = martin_moyce()[2.25]
    for T, z in zip(tt, zz):
        if T <= 3.0:
            vals = " | ".join(f"{float(front_at(r.monitors, a, g, T)):.3f}" for r in runs.values())
            lines.append(f"| {T:.3f} | {z:.3f} | {vals} |")
    Tg = np.linspace(0.0, 2.5, 26)
    d = np.abs(front_at(runs[40].monitors, a, g, Tg) - front_at(runs[80].monitors, a, g, Tg))
    lines.append(f"\nmax |Z40 − Z80| / a for T ≤ 2.5: {d.max():.4f}")
    for n, r in runs.items():
        lead = experiment_lead(r.monitors, a, g)
        for w, (_, dz) in lead.items():
            lines.append(f"resolution {n}, a = {w} in: lead over experiment mean {dz.mean():+.3f} a,"
                         f" max {dz.max():+.3f} a (T ≤ 3)")
    with open(os.path.join(out, "dam_break.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(*sys.argv[1:]))
