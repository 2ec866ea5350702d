"""SPH against the Voronoi scheme at equal particle counts (``partdiff compare-schemes``).

Each row runs one scenario with each of :data:`SCHEMES` — SPH, Voronoi with its default
FEM viscosity, Voronoi with the SME viscosity — every other option at its default, and
measures against the exact answer:

* hydrostatic tank: largest relative pressure error below the top two layers at the end
  (p = ρ₀ g (H − y));
* Taylor–Green: fitted kinetic-energy decay rate over ``t ≤ tg_t_end`` against
  16π²ν/L², at each resolution given, then the convergence exponent p of
  ``|error| ∝ n^−p`` (least squares in log–log over the resolutions);
* Poiseuille: relative L2 error of v_x against the series at t = L²/ν;
* periodic box: largest |ΔE| / E_kin(0) over ``box_t_end`` at the CFL step;
* dam break (Martin & Moyce 1952, n² = 2; no exact answer): at each resolution the
  mean lead Z − Z_exp over the experiment's points with 1 ≤ T ≤ ``dam_T_end`` (a
  description, not an error: weakly compressible codes are known to lead by
  0.2–0.3 a), then the resolution convergence max |Z(n₁) − Z(n₂)| over T ≤ ``dam_T_end``
  between the two finest resolutions.

The column *more accurate* names the scheme whose |error| is smaller than every other's
by more than 10 % (larger for the exponent; "even" otherwise; "—" for the dam-break lead, which is
measured against an experiment with a gate, not against an exact answer). Plus
particle-steps per CPU-second of each run (``time.process_time``: noisy on a shared
machine, and of whatever build is installed).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from .driver import SimulationError
from .validation import decay_rate, experiment_lead, front_at, poiseuille_errors

#: the compared schemes: name -> options of :func:`partdiff.simulate`
SCHEMES = {"sph": {"scheme": "sph"},
           "voronoi": {"scheme": "voronoi"},
           "voronoi-sme": {"scheme": "voronoi", "viscous_operator": "sme"}}
NAMES = {"sph": "SPH", "voronoi": "Voronoi-FEM", "voronoi-sme": "Voronoi-SME"}


def _timed(scheme, **kw):
    from . import simulate

    c0 = time.process_time()
    run = simulate(progress=False, frames=False, **SCHEMES[scheme], **kw)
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


def _dam_break(scheme, n, T_end):
    from .scenarios import dam_break

    p = dam_break(n).params
    a, g = p["a"], p["g"]
    run, rate = _timed(scenario="dam-break", scheme=scheme, resolution=n,
                       t_end=T_end / math.sqrt(2 * g / a))
    tt, dz = experiment_lead(run.monitors, a, g, T_max=T_end)[2.25]
    late = tt >= _lead_from(T_end)
    return (float(dz[late].mean()) if late.any() else math.nan), run, rate


def _lead_from(T_end: float) -> float:
    """The lead is averaged from T = 1 (past the start, where the gate matters most),
    or over the whole run when it is that short."""
    return 1.0 if T_end > 1.0 else 0.0


#: the cases of :func:`compare` and their default resolutions (particles across the
#: scenario's width; a tuple runs the case at each)
DEFAULT_SIZES = {"hydrostatic": (16,), "taylor-green": (20, 30, 50), "poiseuille": (20,),
                 "periodic-box": (12,), "dam-break": (40, 80)}


def _sizes(sizes: dict | None) -> dict:
    unknown = sorted(set(sizes or {}) - set(DEFAULT_SIZES))
    if unknown:
        raise ValueError(
            f"sizes: unknown case(s) {unknown}; the cases are {', '.join(DEFAULT_SIZES)}"
        )
    sz = dict(DEFAULT_SIZES)
    for case, v in (sizes or {}).items():
        ns = (v,) if isinstance(v, (int, np.integer)) else tuple(v)
        if not ns or any(int(k) != k or k < 1 for k in ns):
            raise ValueError(f"sizes[{case!r}]: resolutions must be integers >= 1, got {v!r}")
        sz[case] = tuple(sorted({int(k) for k in ns}))
    return sz


def _better(row: dict, larger: bool = False) -> str:
    """The name (:data:`NAMES`) of the scheme of ``row`` (the keys of :data:`SCHEMES` it
    has) whose |value| is smaller than every other's by more than 10 % (with ``larger``:
    whose value is larger than every other's by more than 10 % of it); a failed run (NaN)
    loses; "even" without such a scheme, "—" if every run failed."""
    vals = {k: row[k] for k in SCHEMES if k in row}
    ok = {k: v for k, v in vals.items() if math.isfinite(v)}
    if not ok:
        return "—"
    if len(ok) == 1:
        return NAMES[next(iter(ok))] if len(vals) > 1 else "—"
    if larger:
        (best, v1), (_, v2) = sorted(ok.items(), key=lambda kv: -kv[1])[:2]
        return NAMES[best] if v1 > v2 + 0.1 * abs(v2) else "even"
    (best, v1), (_, v2) = sorted(ok.items(), key=lambda kv: abs(kv[1]))[:2]
    return NAMES[best] if abs(v1) < 0.9 * abs(v2) else "even"


def _exponent(ns, errs) -> float:
    ok = [(n, abs(e)) for n, e in zip(ns, errs, strict=True) if math.isfinite(e) and e != 0.0]
    if len(ok) < 2:
        return math.nan
    x, y = np.log([n for n, _ in ok]), np.log([e for _, e in ok])
    return float(-np.polyfit(x, y, 1)[0])


def compare(sizes: dict | None = None, tg_t_end: float = 1.0, box_t_end: float = 0.1,
            dam_T_end: float = 2.5, keep_runs: bool = False) -> list:
    """Run every case with every scheme of :data:`SCHEMES`; a list of row dicts (case, resolution, n_fluid,
    measure, per scheme the value and particle-steps per CPU-second, ``better``).

    ``sizes`` maps ``hydrostatic``, ``taylor-green``, ``poiseuille``, ``periodic-box``,
    ``dam-break`` to a resolution or a sequence of them (defaults in
    :data:`DEFAULT_SIZES`). With ``keep_runs`` each measured row keeps its runs under
    ``"runs"`` (scheme -> :class:`~partdiff.sim.driver.SimulationResult`), for the
    figures of :func:`main`.

    >>> rows = compare({"hydrostatic": 4, "taylor-green": (10, 12), "poiseuille": 4,
    ...                 "periodic-box": 8, "dam-break": (4, 6)}, tg_t_end=0.01,
    ...                box_t_end=0.01, dam_T_end=0.2)
    >>> [(r["case"], r["resolution"]) for r in rows]  # doctest: +NORMALIZE_WHITESPACE
    [('hydrostatic', '4'), ('taylor-green', '10'), ('taylor-green', '12'),
     ('taylor-green', '10, 12'), ('poiseuille', '4'), ('periodic-box', '8'),
     ('dam-break', '4'), ('dam-break', '6'), ('dam-break', '4, 6')]
    """
    sz = _sizes(sizes)
    cases = [
        ("hydrostatic", "largest relative error of p vs ρ₀g(H−y) below the top two layers, t = 2 s",
         lambda s, n: _hydrostatic(s, n)),
        ("taylor-green", f"fitted KE decay rate / 16π²ν − 1, t ≤ {tg_t_end:g}",
         lambda s, n: _taylor_green(s, n, tg_t_end)),
        ("poiseuille", "rel. L2 of v_x vs the series at t = L²/ν",
         lambda s, n: _poiseuille(s, n)),
        ("periodic-box", f"largest ΔE / E_kin(0), t ≤ {box_t_end:g}, CFL step",
         lambda s, n: _box(s, n, box_t_end)),
        ("dam-break", ("mean front lead Z/a − Martin & Moyce (a = 2.25 in), "
                      f"{_lead_from(dam_T_end):g} ≤ T ≤ {dam_T_end:g}"),
         lambda s, n: _dam_break(s, n, dam_T_end)),
    ]
    rows = []
    for name, what, f in cases:
        case_rows = []
        for n in sz[name]:
            row = {"case": name, "resolution": str(n), "measure": what}
            runs = {}
            for s in SCHEMES:
                try:
                    err, run, rate = f(s, n)
                    row[s] = err
                    row[f"{s}_rate"] = rate
                    row["n_fluid"] = int(run.params["n_fluid"])
                    runs[s] = run
                except SimulationError as exc:  # a blow-up is a result of the comparison
                    row[s] = float("nan")
                    row[f"{s}_rate"] = float("nan")
                    row[f"{s}_error"] = str(exc).splitlines()[0]
            row["better"] = "—" if name == "dam-break" else _better(row)
            if keep_runs or name == "dam-break":
                row["runs"] = runs
            case_rows.append(row)
        rows += case_rows
        if len(case_rows) < 2:
            continue
        ns = [int(r["resolution"]) for r in case_rows]
        label = ", ".join(str(n) for n in ns)
        if name == "taylor-green":
            row = {"case": name, "resolution": label,
                   "measure": "convergence exponent p of |error| ∝ n^−p (least squares)"}
            for s in SCHEMES:
                row[s] = _exponent(ns, [r[s] for r in case_rows])
            row["better"] = _better(row, larger=True)
            rows.append(row)
        elif name == "dam-break":
            fine, finer = case_rows[-2:]
            row = {"case": name, "resolution": f"{fine['resolution']}, {finer['resolution']}",
                   "measure": f"max |Z(n₁) − Z(n₂)| / a over T ≤ {dam_T_end:g} (convergence)"}
            T = np.linspace(0.0, dam_T_end, 51)
            for s in SCHEMES:
                pair = [r["runs"].get(s) for r in (fine, finer)]
                if any(r is None for r in pair):
                    row[s] = float("nan")
                    continue
                a, g = pair[0].params["a"], pair[0].params["g"]
                z1, z2 = (front_at(r.monitors, a, g, T) for r in pair)
                row[s] = float(np.abs(z1 - z2).max())
            row["better"] = _better(row)
            rows.append(row)
    if not keep_runs:
        for r in rows:
            r.pop("runs", None)
    return rows


def _fmt(x):
    if isinstance(x, str):
        return x
    return "failed" if not math.isfinite(x) else f"{x:.3g}"


def to_markdown(rows: list, figures: dict | None = None) -> str:
    """The comparison table as markdown (values, the more accurate scheme, then
    particle-steps per CPU-second), a summary of which scheme wins where, and links to
    ``figures`` (caption -> relative path)."""
    lines = [
        "# SPH against Voronoi-FEM and Voronoi-SME at equal particle counts",
        "",
        "Written by `partdiff compare-schemes`. Errors against exact answers; every option",
        ("at its default (docs/simulation.md); resolution = particles across the "
         "scenario's width. Particle-steps per CPU-second are **noisy timings** (shared "
         "machine, whatever build is installed): compare them only on a quiet machine "
         "with a release build."),
        "",
        ("| case | resolution | fluid particles | measure | "
         + " | ".join(NAMES[s] for s in SCHEMES) + " | more accurate | "
         + " | ".join(f"{NAMES[s]} particle-steps/CPU-s" for s in SCHEMES) + " |"),
        "|" + " --- |" * (5 + 2 * len(SCHEMES)),
    ]
    for r in rows:
        vals = " | ".join(_fmt(r[s]) if s in r else "" for s in SCHEMES)
        rates = " | ".join(_fmt(r[f"{s}_rate"]) if f"{s}_rate" in r else "" for s in SCHEMES)
        lines.append(
            f"| {r['case']} | {r['resolution']} | {r.get('n_fluid', '')} | "
            f"{r['measure'].replace('|', chr(92) + '|')} | {vals} | {r['better']} | {rates} |"
        )
    for r in rows:
        for s in SCHEMES:
            if f"{s}_error" in r:
                lines.append(f"\n{r['case']} at {r['resolution']}, {NAMES[s]}: "
                             f"{r[f'{s}_error']}")
    wins = {k: [] for k in (*NAMES.values(), "even")}
    for r in rows:
        if r["better"] in wins:
            wins[r["better"]].append(f"{r['case']} {r['resolution']}"
                                     + (" (exponent)" if "exponent" in r["measure"] else "")
                                     + (" (convergence)" if "convergence)" in r["measure"]
                                        else ""))
    lines += ["", ("**Which scheme wins where** (|error| smaller than every other's by more "
                   "than 10 %):"), ""]
    for k, found in wins.items():
        label = "within 10 %" if k == "even" else k
        lines.append(f"- {label}: {', '.join(found) if found else 'none'}")
    for s in list(SCHEMES)[1:]:
        ratios = [r["sph_rate"] / r[f"{s}_rate"] for r in rows
                  if math.isfinite(r.get("sph_rate", math.nan) / r.get(f"{s}_rate", math.nan))]
        if ratios:
            lines.append(f"- speed: SPH's particle-steps per CPU-second are "
                         f"{np.median(ratios):.2g} × {NAMES[s]}'s (median over the rows; "
                         "noisy, see above)")
    for caption, rel in (figures or {}).items():
        lines += ["", f"![{caption}]({rel})"]
    return "\n".join(lines) + "\n"


def _figures(rows: list, out: str) -> dict:
    """The dam-break fronts of every scheme with the experiment, and the Taylor–Green
    rate errors against resolution; caption -> path relative to ``out``'s folder."""
    from .outputs import atomic_write
    from .plots import _plt, front_plot

    d, stem = os.path.split(os.path.splitext(out)[0])
    figs = {}
    fronts = {}
    a = g = None
    T_max = 0.0
    for r in rows:
        if r["case"] == "dam-break" and "runs" in r and "," not in r["resolution"]:
            for s, run in r["runs"].items():
                fronts[f"{NAMES[s]}, {r['resolution']} across a"] = run.monitors
                a, g = run.params["a"], run.params["g"]
                T_max = max(T_max, float(run.monitors["t"][-1]) * math.sqrt(2 * g / a))
    if fronts:
        name = f"{stem}-dam-break.png"
        front_plot(os.path.join(d, name), fronts, a, g, T_max=1.04 * T_max)
        figs["dam-break surge front, every scheme and Martin & Moyce"] = name
    tg = [r for r in rows if r["case"] == "taylor-green" and "," not in r["resolution"]]
    if len(tg) >= 2:
        plt = _plt()
        fig, ax = plt.subplots(figsize=(5, 3.8))
        ns = [int(r["resolution"]) for r in tg]
        for s in SCHEMES:
            e = [abs(r[s]) for r in tg]
            ax.loglog(ns, e, "o-", label=NAMES[s])
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.minorticks_off()
        ax.set_xlabel("particles across L")
        ax.set_ylabel("|decay rate / 16π²ν − 1|")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        name = f"{stem}-taylor-green.png"
        atomic_write(os.path.join(d, name),
                     lambda tmp: fig.savefig(tmp, dpi=120, format="png", bbox_inches="tight"))
        plt.close(fig)
        figs["Taylor–Green decay-rate error against resolution"] = name
    return figs


def main(out: str = "docs/results/compare-schemes.md", sizes: dict | None = None,
         **kw) -> str:
    """Run :func:`compare` (``kw``: its end times), write the markdown table to ``out`` and
    its figures beside it (``<stem>-dam-break.png``, ``<stem>-taylor-green.png``); returns
    the path."""
    from .outputs import atomic_text

    rows = compare(sizes, keep_runs=True, **kw)
    return atomic_text(out, to_markdown(rows, _figures(rows, out)))


__all__ = ["DEFAULT_SIZES", "compare", "main", "to_markdown"]
