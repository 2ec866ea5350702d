"""The Voronoi scheme (document §4.3.1, §5.1, §8.1) on the simulation engine: exact
momentum balance, energy drift that shrinks with the time step, the hydrostatic tank,
and every scenario running with ``scheme="voronoi"``. The analytic comparisons
(Poiseuille, Taylor–Green, dam break) are in ``test_sim_validation.py`` (slow)."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np
import pytest

import partdiff as pdf
from partdiff.sim import SimConfig, custom, scenarios
from partdiff.sim.driver import build


def _random_periodic(n=150, seed=0, background=3.0):
    rng = np.random.default_rng(seed)
    # random points at least 0.3 spacing apart (the engine refuses overlaps below 0.5 dx)
    dx = 1.0 / np.sqrt(n)
    pts = []
    while len(pts) < n:
        p = rng.random(2)
        if all(
            np.hypot(*((p - q + 0.5) % 1.0 - 0.5)) > 0.55 * dx for q in pts
        ):
            pts.append(p)
    x = np.array(pts)
    v = rng.uniform(-1, 1, size=x.shape)
    v -= v.mean(axis=0)
    return custom(x, velocities=v, spacing=dx, box=(0, 0, 1, 1), periodic=(True, True),
                  gravity=(0.0, 0.0), rho0=1.0, c0=10.0, background=background, clamp=False)


def test_total_pressure_force_is_zero_on_a_random_periodic_set():
    for seed in (0, 1, 2):
        setup = _random_periodic(seed=seed)
        sim, _ = build(setup, SimConfig(scheme="voronoi").validate())
        st = sim.state()
        f = st["m"][:, None] * st["acc"]
        # the densities vary widely, so do the forces: Σ_a F_a = Σ_b p_b Σ_a ∂V_b/∂r_a = 0
        assert np.abs(f).sum() > 1.0
        assert np.abs(f.sum(axis=0)).max() <= 1e-13 * np.abs(f).sum(), seed


def test_periodic_box_conserves_linear_momentum_over_1000_steps():
    run = pdf.simulate("periodic-box", scheme="voronoi", resolution=16, max_steps=1000,
                       t_end=10.0, progress=False, frames=False)
    mon = run.monitors
    assert int(mon["step"][-1]) == 1000
    m, v = run.state["m"], run.state["v"]
    scale = float((m * np.hypot(v[:, 0], v[:, 1])).sum())
    drift = max(np.abs(mon["momentum_x"] - mon["momentum_x"][0]).max(),
                np.abs(mon["momentum_y"] - mon["momentum_y"][0]).max())
    assert drift <= 1e-12 * scale, (drift, scale)


def _energy_drift(dt):
    run = pdf.simulate("periodic-box", scheme="voronoi", resolution=12, dt=dt, t_end=0.1,
                       progress=False, frames=False)
    mon = run.monitors
    e = mon["kinetic"] + mon["internal"]
    return float(np.abs(e - e[0]).max() / mon["kinetic"][0]), run


def test_periodic_box_energy_drift_shrinks_with_the_time_step():
    run = pdf.simulate("periodic-box", scheme="voronoi", resolution=12, max_steps=1,
                       progress=False, frames=False)
    dt0 = run.params["dt0"]
    drifts = [_energy_drift(dt0 * f)[0] for f in (1.0, 0.5, 0.25)]
    # kick-drift-kick is second order: halving dt quarters the energy error (measured:
    # 0.98 %, 0.24 %, 0.061 % of the initial kinetic energy over t = 0.1, 58 steps at dt0)
    assert drifts[0] < 0.02, drifts
    for a, b in itertools.pairwise(drifts):
        assert b < 0.35 * a, drifts


@pytest.mark.parametrize("op", ["fem", pytest.param("sme", marks=pytest.mark.slow)])
def test_hydrostatic_tank_settles_to_the_hydrostatic_pressure(op):
    n, g, H = 16, 9.81, 1.0
    run = pdf.simulate("hydrostatic", scheme="voronoi", resolution=n, t_end=2.0,
                       progress=False, frames=False, viscous_operator=op)
    mon, st = run.monitors, run.state
    late = mon["t"] > 1.0
    assert mon["max_speed"][late].max() < 0.01 * np.sqrt(g * H)
    fl = st["fluid"]
    y, p = st["x"][fl, 1], st["p"][fl]
    dx = H / n
    below = y < H - 2 * dx
    exact = run.params["rho0"] * g * (H - y[below])
    err = np.abs(p[below] - exact) / exact
    assert err.max() < 0.02, err.max()


@pytest.mark.parametrize(
    "scenario, kw",
    [
        ("dam-break", {"resolution": 8}),
        ("poiseuille", {"resolution": 8}),
        ("taylor-green", {"resolution": 12}),
        ("periodic-box", {"resolution": 8}),
        ("hydrostatic", {"resolution": 6, "viscous_operator": "covolume"}),
    ],
)
def test_every_scenario_runs_with_voronoi(scenario, kw, tmp_path):
    run = pdf.simulate(scenario, scheme="voronoi", max_steps=20, out=str(tmp_path),
                       progress=False, frames=scenario == "dam-break", **kw)
    assert run.params["scheme"] == "voronoi" and run.steps == 20
    assert np.isfinite(run.state["x"]).all() and np.isfinite(run.state["p"]).all()
    assert (tmp_path / "particles.pvd").exists() and (tmp_path / "checkpoint.npz").exists()
    if scenario == "dam-break":
        assert (tmp_path / "pressure.gif").exists()


def test_voronoi_restart_continues_bit_for_bit(tmp_path):
    full = pdf.simulate("dam-break", scheme="voronoi", resolution=6, max_steps=30,
                        progress=False, frames=False)
    pdf.simulate("dam-break", scheme="voronoi", resolution=6, max_steps=12,
                 out=str(tmp_path), progress=False, frames=False)
    cont = pdf.simulate(restart=str(tmp_path), max_steps=30, progress=False, frames=False)
    assert np.array_equal(cont.state["x"], full.state["x"])
    assert np.array_equal(cont.state["v"], full.state["v"])


def test_voronoi_sme_viscosity_restarts_bit_for_bit_on_1_and_2_threads(tmp_path):
    # the SME rows are rebuilt every step (FEM weights at the free surface): the run
    # depends only on the positions, not on the number of threads or a restart
    kw = {"scheme": "voronoi", "resolution": 6, "viscous_operator": "sme",
          "progress": False, "frames": False}
    full = pdf.simulate("dam-break", max_steps=30, **kw)
    two = pdf.simulate("dam-break", max_steps=30, workers=2, **kw)
    pdf.simulate("dam-break", max_steps=12, out=str(tmp_path), **kw)
    cont = pdf.simulate(restart=str(tmp_path), max_steps=30, progress=False, frames=False)
    fem = pdf.simulate("dam-break", max_steps=30, **{**kw, "viscous_operator": "fem"})
    # the free surface falls back to FEM; the interior does not
    assert 0 < full.params["viscous_fallbacks"] < full.params["n_fluid"]
    assert fem.params["viscous_fallbacks"] == 0
    for k in ("x", "v", "p"):
        assert np.array_equal(cont.state[k], full.state[k]), k
        assert np.array_equal(two.state[k], full.state[k]), k
    assert not np.array_equal(fem.state["v"], full.state["v"])


def test_voronoi_transport_velocity_restarts_bit_for_bit_and_keeps_momentum(tmp_path):
    # Taylor–Green runs with the centroidal transport velocity by default, on 1 and 2
    # threads alike
    kw = {"scheme": "voronoi", "resolution": 12, "progress": False, "frames": False}
    full = pdf.simulate("taylor-green", max_steps=40, **kw)
    assert full.params["transport"] == 5.0 * full.params["rho0"] * full.params["c0"] ** 2
    two = pdf.simulate("taylor-green", max_steps=40, workers=2, **kw)
    part = str(tmp_path / "part")
    pdf.simulate("taylor-green", max_steps=15, out=part, **kw)
    rest = pdf.simulate(restart=part, max_steps=40, progress=False, frames=False)
    for k in ("x", "v", "p", "rho"):
        assert np.array_equal(full.state[k], rest.state[k]), k
        assert np.array_equal(full.state[k], two.state[k]), k
    off = pdf.simulate("taylor-green", max_steps=40, transport=False, **kw)
    assert off.params["transport"] is None
    assert not np.array_equal(off.state["x"], full.state["x"])
    m = full.monitors
    scale = np.sum(full.state["m"] * np.hypot(*full.state["v"].T))
    drift = np.hypot(m["momentum_x"] - m["momentum_x"][0], m["momentum_y"] - m["momentum_y"][0])
    assert drift.max() < 1e-12 * scale, drift.max() / scale


def test_user_geometry_runs_with_voronoi():
    f = scenarios.lattice(8, 8, 0.1)
    w = np.vstack([scenarios.lattice(14, 3, 0.1, -0.3, -0.3),
                   scenarios.lattice(3, 8, 0.1, -0.3, 0.0),
                   scenarios.lattice(3, 8, 0.1, 0.8, 0.0)])
    setup = custom(f, w, spacing=0.1, rho0=1000.0)
    run = pdf.simulate(setup, scheme="voronoi", max_steps=10, progress=False, frames=False)
    assert run.steps == 10 and np.isfinite(run.state["v"]).all()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"viscous_operator": "morris"}, "unknown viscous_operator 'morris' for scheme"),
        ({"eta": 0.0}, "eta must be finite and > 0"),
        ({"eta": float("nan")}, "eta must be finite and > 0"),
        ({"transport": 1.0}, "without a free surface"),
    ],
)
def test_bad_voronoi_options_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        pdf.simulate("hydrostatic", scheme="voronoi", resolution=6, max_steps=1,
                     progress=False, **kw)


# ---- validation against analytic solutions and experiment (slow) -------------------

VORONOI_TG_NOT_MET = (
    "Voronoi-FEM Taylor-Green with the centroidal transport velocity at the default Mach "
    "number 0.1: 4.9 % fast at 50 x 50 (14.3 %, 8.0 %, 4.9 % at 20, 30, 50; it converges, "
    "but the 3 % target is met only at Mach 0.025: 2.6 %)"
)


@pytest.mark.slow
@pytest.mark.parametrize("op", ["fem", "sme"])
def test_voronoi_poiseuille_follows_the_series_and_reaches_the_parabola(op):
    from partdiff.sim.validation import poiseuille_errors

    s = pdf.sim.poiseuille(20)
    tv = s.params["t_visc"]
    run = pdf.simulate("poiseuille", scheme="voronoi", resolution=20, t_end=tv,
                       output_every=0.05 * tv, keep_snapshots=True, progress=False,
                       frames=False, viscous_operator=op)
    errs = poiseuille_errors(run)

    def at(frac):
        k = min(errs, key=lambda t: abs(t - frac))
        assert abs(k - frac) < 0.01
        return errs[k]

    # measured (relative L2 of v_x against the series): fem 0.25 %, 0.15 %, 0.07 % at
    # t = 0.1, 0.2, 0.5 L²/ν and 0.06 % at L²/ν (the lattice stays a lattice, and the
    # FEM Laplacian of the square lattice is exact on the parabola); sme 0.12 %, 0.07 %,
    # 0.06 % and 0.06 % (exact on quadratics wherever its neighbours surround the node;
    # its rows take the first wall layer only, whose no-slip velocity is the mirror of
    # the fluid's: with every wall particle of the support it was 2.2 % at L²/ν)
    for frac in (0.1, 0.2, 0.5):
        assert at(frac) < 0.005, (frac, errs)
    assert at(1.0) < 0.0015, errs


@pytest.mark.slow
def test_voronoi_taylor_green_decay_rate_before_the_lattice_collapses():
    from partdiff.sim.validation import decay_rate

    # the plain scheme (no transport velocity) before its lattice collapses at t = 0.23
    run = pdf.simulate("taylor-green", scheme="voronoi", resolution=30, t_end=0.15,
                       transport=False, progress=False, frames=False)
    rate = decay_rate(run.monitors) / run.params["decay_rate"]
    # measured 0.994 over t in [0, 0.15]
    assert abs(rate - 1) < 0.02, rate


@functools.cache
def _voronoi_tg_rate(resolution, mach=0.1, viscous_operator="fem"):
    from partdiff.sim.validation import decay_rate

    run = pdf.simulate("taylor-green", scheme="voronoi", resolution=resolution, mach=mach,
                       viscous_operator=viscous_operator, progress=False, frames=False)
    return decay_rate(run.monitors) / run.params["decay_rate"]


@pytest.mark.slow
def test_voronoi_taylor_green_runs_to_t_1_and_its_decay_rate_converges():
    # with the centroidal transport velocity (the default) the vortex runs to t = 1;
    # measured rates / exact: 1.143, 1.080, 1.049 at 20, 30, 50 (docs/simulation.md)
    with pytest.raises(pdf.SimulationError):
        pdf.simulate("taylor-green", scheme="voronoi", resolution=30, transport=False,
                     t_end=0.4, progress=False, frames=False)
    e = [abs(_voronoi_tg_rate(n) - 1) for n in (20, 30, 50)]
    assert e[0] < 0.2 and e[1] < 0.7 * e[0] and e[2] < 0.7 * e[1], e


@pytest.mark.slow
@pytest.mark.xfail(reason=VORONOI_TG_NOT_MET, strict=True)
def test_voronoi_taylor_green_decay_rate_within_3_percent_at_50():
    rate = _voronoi_tg_rate(50)
    assert abs(rate - 1) < 0.03, rate


@pytest.mark.slow
def test_voronoi_sme_taylor_green_converges_and_is_within_3_percent_at_50():
    # the SME Laplacian on the neighbours within the kernel support, rebuilt every step:
    # measured rates / exact 1.087, 1.040, 1.016 at 20, 30, 50 at the default Mach
    # number 0.1 (FEM: 1.143, 1.080, 1.049)
    e = [abs(_voronoi_tg_rate(n, viscous_operator="sme") - 1) for n in (20, 30, 50)]
    assert e[1] < 0.7 * e[0] and e[2] < 0.7 * e[1], e
    assert e[2] < 0.03, e


@pytest.mark.slow
def test_voronoi_taylor_green_error_falls_with_the_mach_number():
    """At fixed resolution the excess decay falls with c₀ (the drift per step is fixed by
    p_t ∝ ρ₀c₀² and the CFL step, so a smaller Mach number also means more drift steps
    per unit time: the two effects are not separated here). Measured rates / exact at
    30²: 1.080, 1.058, 1.044 at Mach 0.1, 0.05, 0.025; at 50² and Mach 0.025: 1.026."""
    # (30,) is the cached default-Mach run of the convergence test
    e = [abs(_voronoi_tg_rate(*args) - 1) for args in ((30,), (30, 0.05), (30, 0.025))]
    assert e[1] < 0.85 * e[0] and e[2] < 0.85 * e[1], e
    rate = _voronoi_tg_rate(50, 0.025)
    assert abs(rate - 1) < 0.03, rate


@pytest.mark.slow
def test_voronoi_dam_break_front_until_t_2():
    import math

    from partdiff.sim.validation import experiment_lead, front_at

    a, g = 0.05715, 9.81
    run = pdf.simulate("dam-break", scheme="voronoi", resolution=20,
                       t_end=2.0 / math.sqrt(2 * g / a), progress=False, frames=False)
    T = np.linspace(0.0, 2.0, 41)
    z = front_at(run.monitors, a, g, T)
    # the front moves out monotonically; not tuned to the experiment. Measured Z/a:
    # 1.34 at T = 1, 2.17 at T = 2; Z - Z_exp between -0.12 a and +0.05 a
    assert np.all(np.diff(z) >= -1e-9) and z[-1] > 2.0, z
    for _tt, dz in experiment_lead(run.monitors, a, g, T_max=2.0).values():
        assert np.all(np.abs(dz) < 0.2), dz


@pytest.mark.slow
def test_voronoi_dam_break_with_summation_density_runs_to_t_2_5():
    """Beyond T = 2.5 the summation run is marginal and its fate depends on round-off
    (presumably libm's last bits, which differ between CPUs): on one machine a particle
    left through the floor at T = 2.9, on another the run reaches T = 3.76, where a
    splash leaves through the top of the tank (docs/simulation.md)."""
    import math

    from partdiff.sim.validation import front_at

    a, g = 0.05715, 9.81
    run = pdf.simulate("dam-break", scheme="voronoi", resolution=20,
                       t_end=2.5 / math.sqrt(2 * g / a), progress=False, frames=False)
    z = front_at(run.monitors, a, g, np.linspace(0.0, 2.5, 51))
    # measured Z/a = 2.70 at T = 2.5; the front moves out monotonically
    assert np.all(np.diff(z) >= -1e-9) and z[-1] > 2.4, z


@functools.cache
def _voronoi_dam_fronts(T_end=2.5):
    """Z/a on T = 0 … T_end of the default Voronoi dam break at 40 and 80 across a."""
    import math

    from partdiff.sim.validation import front_at

    a, g = 0.05715, 9.81
    T = np.linspace(0.0, T_end, 51)
    out = {}
    for n in (40, 80):
        run = pdf.simulate("dam-break", scheme="voronoi", resolution=n,
                           t_end=T_end / math.sqrt(2 * g / a), progress=False, frames=False)
        out[n] = front_at(run.monitors, a, g, T)
    return out


VORONOI_SME_FRONT_ROUND_OFF = (
    "Voronoi-SME dam break at 40 across: whether its front follows FEM's depends on "
    "round-off. The same code (bit-identical runs of the previous and this build on one "
    "host) passed on the 2026-12-22 host (0.066 a) and fails on the 2026-12-24 one: a few "
    "particles are shot ahead of the front at T = 2.2-2.3 (largest speed 6.6 m/s, FEM "
    "1.47 m/s), Z/a = 3.93 at T = 2.5 against FEM's 2.90; not diagnosed"
)


@pytest.mark.slow
@pytest.mark.xfail(reason=VORONOI_SME_FRONT_ROUND_OFF, strict=False)
def test_voronoi_sme_dam_break_runs_to_T_2_5_and_follows_the_fem_front_at_40():
    """The SME rows that would anti-diffuse their node (L_aa >= 0, next to a wall just
    below the surface) fall back to FEM: without that the run blew up at T = 1.3 here.
    The SME front at 40 across must lie closer to the FEM front at 40 than the FEM
    front at 80 does, i.e. the two viscous operators differ by less than the FEM
    scheme's own resolution error. Measured: max |Z_sme - Z_fem| = 0.066 a over
    T <= 2.5 (at T = 2.4), against max |Z_fem(40) - Z_fem(80)| = 0.085 a; with the
    rows over every wall particle of the support (before the first-layer rule) it was
    0.017 a at 40, but 0.39 a between 40 and 80 (docs/simulation.md)."""
    import math

    from partdiff.sim.validation import front_at

    a, g = 0.05715, 9.81
    T = np.linspace(0.0, 2.5, 51)
    run = pdf.simulate("dam-break", scheme="voronoi", resolution=40, viscous_operator="sme",
                       t_end=2.5 / math.sqrt(2 * g / a), progress=False, frames=False)
    z = front_at(run.monitors, a, g, T)
    assert run.params["viscous_fallbacks"] > 0
    fem = _voronoi_dam_fronts()
    assert np.abs(z - fem[40]).max() < np.abs(fem[80] - fem[40]).max()


VORONOI_FRONT_NOT_MET = (
    "Voronoi dam break, summation density, the default alpha = 0.1 at both resolutions: "
    "the fronts at 40 and 80 across a differ by 0.085 a for T <= 2.5 on the 2026-12-22 "
    "host and by 0.074 a on the 2026-12-24 one (target 0.08 a; the same code, so the "
    "target is not met robustly: not strict); the artificial viscosity alpha c0 h / 8 "
    "halves with h, and at a fixed alpha h they agree within 0.026 a (next test)"
)


@pytest.mark.slow
@pytest.mark.xfail(reason=VORONOI_FRONT_NOT_MET, strict=False)
def test_voronoi_dam_break_fronts_at_40_and_80_agree_within_0_08_a():
    z = _voronoi_dam_fronts()
    assert np.abs(z[40] - z[80]).max() < 0.08


@pytest.mark.slow
def test_voronoi_dam_break_front_converges_at_a_fixed_artificial_viscosity():
    """As for SPH, the artificial viscosity α c₀ h/8 halves with h at a fixed α; with
    α·h fixed (α = 0.1 at 40 across, 0.2 at 80) the fronts agree within 0.08 a:
    measured 0.026 a for T ≤ 2.5 (0.085 a at α = 0.1 for both)."""
    import math

    from partdiff.sim.validation import front_at

    a, g = 0.05715, 9.81
    T = np.linspace(0.0, 2.5, 51)
    fine = pdf.simulate("dam-break", scheme="voronoi", resolution=80, alpha=0.2,
                        t_end=2.5 / math.sqrt(2 * g / a), progress=False, frames=False)
    d = np.abs(_voronoi_dam_fronts()[40] - front_at(fine.monitors, a, g, T)).max()
    assert d < 0.08, d


@pytest.mark.slow
def test_voronoi_dam_break_fronts_at_40_and_80_measured_bound():
    # measured max |Z(40) - Z(80)| = 0.0854 a over T <= 2.5; both fronts move out
    # monotonically, the finer one ahead (Z/a at T = 2.5: 2.887 and 2.972; docs/results/
    # compare-schemes.md has the figure with SPH and Martin & Moyce)
    z = _voronoi_dam_fronts()
    for n in (40, 80):
        assert np.all(np.diff(z[n]) >= -1e-9) and z[n][-1] > 2.7, (n, z[n][-1])
    assert np.abs(z[40] - z[80]).max() < 0.1


@pytest.mark.slow
def test_voronoi_dam_break_with_continuity_density_runs_to_t_3_and_its_front_converges():
    """The continuity density (ρ_a V_a constant) does not give a squeezed cell the jump
    in ρ = m/V of the summation form: the dam break runs to T = 3 at 20 and 40 across.
    The front is compared between the resolutions (not tuned to the experiment)."""
    import math

    from partdiff.sim.validation import experiment_lead, front_at

    a, g = 0.05715, 9.81
    runs = {
        n: pdf.simulate("dam-break", scheme="voronoi", density="continuity", resolution=n,
                        t_end=3.0 / math.sqrt(2 * g / a), progress=False, frames=False)
        for n in (20, 40)
    }
    T = np.linspace(0.0, 2.5, 51)
    z = {n: front_at(r.monitors, a, g, T) for n, r in runs.items()}
    for n, run in runs.items():
        assert np.all(np.diff(z[n]) >= -1e-9), n
        # measured Z/a at T = 3: 3.354 (20), 3.566 (40)
        assert front_at(run.monitors, a, g, 3.0) > 3.0, n
        for _tt, dz in experiment_lead(run.monitors, a, g, T_max=2.5).values():
            assert np.all(np.abs(dz) < 0.2), (n, dz)
    # measured max |Z(20) - Z(40)| = 0.106 a over T <= 2.5 (0.096 a between 40 and 80)
    assert np.abs(z[20] - z[40]).max() < 0.15


# ---- frames: the closed cells, coloured by pressure --------------------------------


def _shoelace(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _run_cells(name, steps, **kw):
    setup = getattr(scenarios, name.replace("-", "_"))(**kw)
    cfg = SimConfig(scheme="voronoi").validate()
    sim, _ = build(setup, cfg)
    sim.advance(steps, np.inf)
    cells = {"spacing": setup.spacing, "eta": cfg.eta, "lo": setup.lo, "hi": setup.hi,
             "periodic": setup.periodic}
    return sim.state(), cells


def test_frame_polygons_are_the_cells_whose_areas_the_run_uses():
    from partdiff.sim.plots import voronoi_polygons

    st, cells = _run_cells("dam-break", 25, resolution=8)
    x, fl = st["x"], st["fluid"]
    polys, owner = voronoi_polygons(x, cells)
    # no periodic axis: one polygon per particle, in order
    assert len(polys) == len(x) and np.array_equal(owner, np.arange(len(x)))
    r = cells["eta"] * cells["spacing"]
    theta = np.pi / 18  # the default chord angle
    bound = np.pi * r**2 * theta**2 / 6
    arcs = 0
    for a in np.flatnonzero(fl):
        p, v = polys[a], st["vol"][a]
        area = _shoelace(p - x[a])
        # counter-clockwise, convex, holding its particle: every edge has it on the left
        e = np.roll(p, -1, axis=0) - p
        rel = x[a] - p
        assert (e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0] > 0).all(), a
        on_circle = np.abs(np.hypot(*(p - x[a]).T) - r) < 1e-12 * r
        if on_circle.any():
            arcs += 1
            assert -1e-12 * v <= v - area <= bound + 1e-12 * v, (a, v, area)
        else:
            assert abs(v - area) <= 1e-12 * v, (a, v, area)
    assert arcs >= 8  # the free surface of the column


def test_frame_polygons_repeat_the_cells_across_periodic_sides():
    from partdiff.sim.plots import voronoi_polygons

    st, cells = _run_cells("taylor-green", 10, resolution=12)
    x = st["x"]
    polys, owner = voronoi_polygons(x, cells)
    n = len(x)
    assert np.array_equal(owner[:n], np.arange(n)) and len(polys) > n
    # doubly periodic, no disks: the cells are exact and tile the period
    areas = np.array([_shoelace(p) for p in polys[:n]])
    np.testing.assert_allclose(areas, st["vol"], rtol=1e-12)
    side = cells["hi"][0] - cells["lo"][0]
    assert abs(areas.sum() - side**2) < 1e-12 * side**2
    # every extra polygon is its particle's cell shifted by whole periods
    for p, a in zip(polys[n:], owner[n:], strict=True):
        k = np.round((p - polys[a]) / side)
        assert (k != 0).any() and np.abs(p - polys[a] - k * side).max() < 1e-12


def test_voronoi_frames_draw_one_coloured_cell_per_fluid_particle(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    from matplotlib.collections import PathCollection, PolyCollection

    from partdiff.sim import plots

    built = []
    real = plots.voronoi_polygons

    def spy(x, cells, max_angle=None):
        out = real(x, cells, max_angle)
        built.append(out)
        return out

    monkeypatch.setattr(plots, "voronoi_polygons", spy)
    run = pdf.simulate("dam-break", scheme="voronoi", resolution=6, max_steps=8,
                       output_every=1e-4, out=str(tmp_path), progress=False)
    frames = run.files["frames"]
    assert len(frames) >= 2 and len(built) == len(frames)
    assert all(Path(f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in frames)
    assert (tmp_path / "pressure.gif").exists()
    # the figure of the last state: the fluid cells as one PolyCollection coloured by p,
    # one polygon per fluid particle; the walls' cells in a grey one
    st = run.state
    fl = st["fluid"]
    setup = scenarios.dam_break(resolution=6)
    cells = {"spacing": setup.spacing, "eta": run.params["eta"], "lo": setup.lo,
             "hi": setup.hi, "periodic": setup.periodic}
    fig = plots.frame_figure(st, "t", (0.0, 1.0), (-0.1, -0.1, 1.0, 1.0), cells)
    polys = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    coloured = [c for c in polys if c.get_array() is not None]
    assert len(coloured) == 1 and len(coloured[0].get_paths()) == fl.sum()
    np.testing.assert_array_equal(coloured[0].get_array(), st["p"][fl])
    grey = [c for c in polys if c.get_array() is None]
    assert len(grey) == 1 and len(grey[0].get_paths()) == (~fl).sum()
    assert not any(isinstance(c, PathCollection) for c in fig.axes[0].collections)
    plt.close(fig)
    # an SPH run keeps the dots
    built.clear()
    pdf.simulate("dam-break", resolution=6, max_steps=2, out=str(tmp_path / "sph"),
                 progress=False)
    assert built == []
    fig = plots.frame_figure(st, "t", (0.0, 1.0), (-0.1, -0.1, 1.0, 1.0))
    assert not any(isinstance(c, PolyCollection) for c in fig.axes[0].collections)
    plt.close(fig)
