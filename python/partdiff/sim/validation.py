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

    >>> round(float(poiseuille_exact(0.5e-3, 1e9, 2e-4, 1e-3, 1e-6)), 12)  # F L²/(8ν)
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


def initial_decay_rate(setup, cfg) -> float:
    """``−2 Σ m a·v / Σ m v·v`` at t = 0: the kinetic-energy decay rate the viscous
    operator gives the initial field (Taylor–Green: 16π²ν/L² exactly)."""
    from .driver import build

    sim, _ = build(setup, cfg)
    st = sim.state()
    fl = st["fluid"]
    m, a, v = st["m"][fl], st["acc"][fl], st["v"][fl]
    return float(-2 * np.sum(m[:, None] * a * v) / np.sum(m[:, None] * v * v))


def main(out: str = "docs/results/sim", quick: bool = False, parts=None) -> int:  # pragma: no cover
    """Run every validation case and write ``validation.md`` and figures to ``out``."""

    os.makedirs(out, exist_ok=True)
    md = []
    parts = set(parts or ("hydrostatic", "poiseuille", "taylor-green", "box", "dam-break"))

    def emit(line=""):
        print(line, flush=True)
        md.append(line)

    # hydrostatic tank
    if "hydrostatic" in parts:
        _hydrostatic(emit)
    if "poiseuille" in parts:
        _poiseuille(emit)
    if "taylor-green" in parts:
        _taylor_green(emit)
    if "box" in parts:
        _box(emit)
    if "dam-break" in parts:
        _dam_break(emit, out, quick)
    name = "validation.md" if len(parts) == 5 else f"validation-{'-'.join(sorted(parts))}.md"
    with open(os.path.join(out, name), "w", encoding="utf-8") as f:
        f.write("\n".join(md) + "\n")
    return 0


def _hydrostatic(emit):  # pragma: no cover
    from . import simulate

    emit("## Hydrostatic tank (20 particles across H, t = 3 s)\n")
    emit("| density | h/Δx | p error (rel. L2, below the top 2 layers) | max speed / √(gH) | all inside |")
    emit("| --- | --- | --- | --- | --- |")
    for dens, hf in [("continuity", 2.0), ("continuity", 1.3), ("summation", 2.0), ("summation", 1.3)]:
        r = simulate("hydrostatic", resolution=20, t_end=3.0, density=dens, h_factor=hf,
                     progress=False, frames=False)
        e = hydrostatic_errors(r)
        emit(f"| {dens} | {hf} | {e['p_rel_l2']:.4f} | {e['max_speed_over_sqrt_gH']:.4f} | {e['inside']} |")


def _poiseuille(emit):  # pragma: no cover
    from . import simulate
    from .scenarios import poiseuille

    emit("\n## Poiseuille flow from rest (Morris et al. 1997 set-up)\n")
    emit("| resolution | h/Δx | t/(L²/ν) = 0.1 | 0.2 | 0.5 | 1.0 (steady) |")
    emit("| --- | --- | --- | --- | --- | --- |")
    for n, hf in [(20, 2.0), (40, 2.0), (20, 1.3)]:
        tv = poiseuille(n, h_factor=hf).params["t_visc"]
        r = simulate("poiseuille", resolution=n, h_factor=hf, t_end=tv, output_every=0.05 * tv,
                     keep_snapshots=True, progress=False, frames=False)
        errs = poiseuille_errors(r)
        vals = [errs[min(errs, key=lambda t, f=f: abs(t - f))] for f in (0.1, 0.2, 0.5, 1.0)]
        emit(f"| {n} | {hf} | " + " | ".join(f"{v:.4f}" for v in vals) + " |")


def _taylor_green(emit):  # pragma: no cover
    from . import SimConfig, simulate
    from .scenarios import taylor_green

    emit("\n## Taylor–Green vortex, Re = 100\n")
    emit("Fitted kinetic-energy decay rate over t ∈ [0, 1] / 16π²ν/L²; p_t = transport-velocity "
         "background pressure / ρ₀c₀² (0 = plain WCSPH), p_b = equation-of-state background.\n")
    emit("| resolution | viscous operator | density | p_t | p_b | initial rate | fitted rate |")
    emit("| --- | --- | --- | --- | --- | --- | --- |")
    cases = [(50, op, "summation", pt, None) for op in ("morris", "monaghan")
             for pt in (5.0, 2.0, 1.0, 0.0)]
    cases += [(50, "morris", "summation", 0.0, 0.0), (50, "morris", "continuity", 0.0, None)]
    cases += [(n, "morris", "summation", 5.0, None) for n in (25, 100)]
    cases += [(n, "morris", "summation", 1.0, None) for n in (25, 100)]
    for n, op, dens, pt, pb in cases:
        s = taylor_green(n, background=pb, transport=pt)
        want = s.params["decay_rate"]
        r0 = initial_decay_rate(s, SimConfig(t_end=1.0, viscous_operator=op, density=dens))
        r = simulate("taylor-green", resolution=n, viscous_operator=op, density=dens,
                     background=pb, transport=pt, progress=False, frames=False)
        emit(f"| {n} | {op} | {dens} | {pt:g} | {s.background:g} | {r0 / want:.4f} | "
             f"{decay_rate(r.monitors) / want:.3f} |")


def _box(emit):  # pragma: no cover
    from . import simulate

    emit("\n## Periodic box, inviscid, 24 × 24, random velocities\n")
    base = simulate("periodic-box", resolution=24, max_steps=2, progress=False, frames=False)
    dt0 = base.params["dt0"]
    emit("| dt / dt_CFL | steps | max |ΔE| / E_kin(0) | max |ΔP| / Σ m|v| |")
    emit("| --- | --- | --- | --- |")
    for f in (1.0, 0.5, 0.25):
        r = simulate("periodic-box", resolution=24, dt=f * dt0, t_end=400 * dt0,
                     progress=False, frames=False, monitor_every=dt0)
        m, st = r.monitors, r.state
        e = m["kinetic"] + m["internal"]
        scale = np.sum(st["m"] * np.hypot(*st["v"].T))
        dp = np.hypot(m["momentum_x"] - m["momentum_x"][0], m["momentum_y"] - m["momentum_y"][0])
        emit(f"| {f} | {int(m['step'][-1])} | {np.abs(e - e[0]).max() / m['kinetic'][0]:.3e} | "
             f"{dp.max() / scale:.1e} |")


def _dam_break(emit, out, quick):  # pragma: no cover
    from . import simulate
    from .plots import front_plot, martin_moyce

    emit("\n## Dam break, Martin & Moyce (1952), n² = 2\n")
    a, g = 0.05715, 9.81
    T_end = 3.0 / math.sqrt(2 * g / a)
    runs = {}
    cases = [("summation", 20), ("summation", 40), ("summation", 80), ("continuity", 40)]
    if quick:
        cases = cases[:2]
    for dens, n in cases:
        runs[(dens, n)] = simulate("dam-break", resolution=n, t_end=T_end, density=dens,
                                   progress=False, frames=False)
    front_plot(os.path.join(out, "dam_break_front.png"),
               {f"SPH ({d}), {n} across a": r.monitors for (d, n), r in runs.items()}, a, g)
    heads = " | ".join(f"{d} {n}" for d, n in runs)
    emit(f"| T | Martin & Moyce, a = 2.25 in | Martin & Moyce, a = 1.125 in | {heads} |")
    emit("| --- | --- | --- |" + " --- |" * len(runs))
    exp = martin_moyce()
    for T in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0):
        e2 = np.interp(T, *exp[2.25])
        e1 = np.interp(T, *exp[1.125])
        vals = " | ".join(f"{float(front_at(r.monitors, a, g, T)):.3f}" for r in runs.values())
        emit(f"| {T:.1f} | {e2:.3f} | {e1:.3f} | {vals} |")
    Tg = np.linspace(0.0, 2.5, 51)
    if ("summation", 80) in runs:
        d = np.abs(front_at(runs[("summation", 40)].monitors, a, g, Tg)
                   - front_at(runs[("summation", 80)].monitors, a, g, Tg))
        emit(f"\nmax |Z(40) − Z(80)| / a over T ≤ 2.5 (summation): {d.max():.4f}")
    for (dens, n), r in runs.items():
        for w, (tt, dz) in experiment_lead(r.monitors, a, g, T_max=2.5).items():
            late = tt >= 1.0
            emit(f"- {dens} {n}: lead over Martin & Moyce (a = {w} in) for 1 ≤ T ≤ 2.5: "
                 f"mean {dz[late].mean():+.3f} a, max {dz[late].max():+.3f} a")


if __name__ == "__main__":  # pragma: no cover
    _parts = [a.split("=", 1)[1].split(",") for a in sys.argv if a.startswith("--parts=")]
    sys.exit(main(*sys.argv[1:2], quick="--quick" in sys.argv, parts=_parts[0] if _parts else None))
