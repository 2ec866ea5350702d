"""Validation runs of the particle simulation against exact answers and experiment
(slow: ``pytest -m slow``). Each test asserts the target of the simulation issue; where
a target is not met the test asserting the honest, measured bound is separate and
named so (``..._measured_bound``), and the README states the gap."""

from __future__ import annotations

import math

import numpy as np
import pytest

import partdiff as pdf
from partdiff.sim.plots import martin_moyce
from partdiff.sim.validation import (
    decay_rate,
    experiment_lead,
    front_at,
    hydrostatic_errors,
    poiseuille_errors,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hydro():
    return pdf.simulate("hydrostatic", resolution=20, t_end=3.0, progress=False)


def test_hydrostatic_tank_settles_at_rest_with_the_barometric_pressure(hydro):
    err = hydrostatic_errors(hydro)
    assert err["inside"], "a particle left the tank"
    assert err["max_speed_over_sqrt_gH"] < 0.01, err
    assert err["p_rel_l2"] < 0.02, err


@pytest.fixture(scope="module")
def dam_breaks():
    return {n: pdf.simulate("dam-break", resolution=n, t_end=3.0 / math.sqrt(2 * 9.81 / 0.05715),
                            progress=False, frames=False) for n in (20, 40, 80)}


DAM_BREAK_NOT_MET = (
    "at the default alpha = 0.1 the artificial viscosity alpha c0 h / 8 halves with h, so "
    "40 and 80 across solve different flows: max |Z40 - Z80| = 0.10 a for T <= 2.5 "
    "(|Z20 - Z40| = 0.14 a); at a fixed alpha h they agree within 0.038 a (next test)"
)


@pytest.mark.xfail(reason=DAM_BREAK_NOT_MET, strict=True)
def test_dam_break_front_converges_with_resolution(dam_breaks):
    a, g = 0.05715, 9.81
    T = np.linspace(0.0, 2.5, 51)
    z40 = front_at(dam_breaks[40].monitors, a, g, T)
    z80 = front_at(dam_breaks[80].monitors, a, g, T)
    assert np.abs(z40 - z80).max() < 0.05, np.abs(z40 - z80).max()


def test_dam_break_front_converges_with_resolution_measured_bound(dam_breaks):
    # measured: the differences between successive resolutions shrink, 40 vs 80 < 0.15 a
    a, g = 0.05715, 9.81
    T = np.linspace(0.0, 2.5, 51)
    z = {n: front_at(r.monitors, a, g, T) for n, r in dam_breaks.items()}
    d1 = np.abs(z[20] - z[40]).max()
    d2 = np.abs(z[40] - z[80]).max()
    assert d2 < d1 and d2 < 0.15, (d1, d2)


def test_dam_break_front_converges_at_a_fixed_artificial_viscosity(dam_breaks):
    """With α·h fixed (α = 0.1 at 40 across, 0.2 at 80) both runs have the same
    artificial viscosity α c₀ h/8 and the fronts agree within 0.05 a: measured 0.038 a
    for T ≤ 2.5 (0.099 a at the default α = 0.1 for both)."""
    a, g = 0.05715, 9.81
    T = np.linspace(0.0, 2.5, 51)
    fine = pdf.simulate("dam-break", resolution=80, alpha=0.2, t_end=2.5 / math.sqrt(2 * g / a),
                        progress=False, frames=False)
    z40 = front_at(dam_breaks[40].monitors, a, g, T)
    z80 = front_at(fine.monitors, a, g, T)
    assert np.abs(z40 - z80).max() < 0.05, np.abs(z40 - z80).max()


def test_dam_break_front_leads_the_experiment_by_the_known_wcsph_gap(dam_breaks):
    # not tuned to the experiment: the front must be ahead of Martin & Moyce (WCSPH
    # without surface tension or a gate leads by ~0.2-0.3 a) but not by more than 0.5 a
    a, g = 0.05715, 9.81
    lead = experiment_lead(dam_breaks[80].monitors, a, g, T_max=2.5)
    for width, (tt, dz) in lead.items():
        late = tt >= 1.0
        assert np.all(dz[late] > -0.05) and np.all(dz < 0.5), (width, dz)
    assert martin_moyce()  # the shipped data loads


@pytest.fixture(scope="module")
def poiseuille_run():
    s = pdf.sim.poiseuille(20)
    tv = s.params["t_visc"]
    return pdf.simulate("poiseuille", resolution=20, t_end=1.0 * tv, output_every=0.05 * tv,
                        keep_snapshots=True, progress=False, frames=False)


def _at(errs, frac):
    k = min(errs, key=lambda t: abs(t - frac))
    assert abs(k - frac) < 0.01, (k, frac)
    return errs[k]


def test_poiseuille_transient_follows_the_series(poiseuille_run):
    errs = poiseuille_errors(poiseuille_run)
    for frac in (0.1, 0.2, 0.5):
        assert _at(errs, frac) < 0.02, (frac, errs)


def test_poiseuille_reaches_the_parabola(poiseuille_run):
    errs = poiseuille_errors(poiseuille_run)
    assert _at(errs, 1.0) < 0.01, errs


MONAGHAN_BIAS = (
    "Monaghan's form adds a bulk viscosity (it tends to nu lap v + 2 nu grad div v in 2D, "
    "test_sim.py), which damps the compressive part of the weakly compressible vortex: "
    "1.050 at 50 x 50 and the default Mach number 0.1 (1.003 at Mach 0.025); the Morris "
    "operator meets the target"
)


def _tg_rate(resolution, **kw):
    run = pdf.simulate("taylor-green", resolution=resolution, progress=False, frames=False,
                       **kw)
    return decay_rate(run.monitors) / run.params["decay_rate"]


@pytest.mark.parametrize(
    "op",
    ["morris", pytest.param("monaghan", marks=pytest.mark.xfail(reason=MONAGHAN_BIAS,
                                                                 strict=True))],
)
def test_taylor_green_energy_decay_rate(op):
    # transport-velocity SPH (the scenario's default): 0.992 x the exact rate (Morris)
    rate = _tg_rate(50, viscous_operator=op)
    assert abs(rate - 1) < 0.02, (op, rate)


def test_taylor_green_monaghan_within_2_percent_at_a_lower_mach_number():
    # the bulk-viscosity part of Monaghan's form acts on the compressive part of the
    # flow, which shrinks with the Mach number: measured 1.050 at Mach 0.1, 1.003 at
    # 0.025 (Morris: 0.992, 0.982)
    rate = _tg_rate(50, viscous_operator="monaghan", mach=0.025)
    assert abs(rate - 1) < 0.02, rate


def test_taylor_green_decay_rate_converges_with_resolution():
    # at a fixed transport pressure the error is the discretisation's: −4.6 % at 25 × 25,
    # −0.8 % at 50 × 50 (−0.3 % at 100 × 100, docs/simulation.md)
    e25, e50 = abs(_tg_rate(25) - 1), abs(_tg_rate(50) - 1)
    assert e50 < e25 / 3, (e25, e50)


def test_taylor_green_measured_bounds_of_the_other_formulations():
    # the honest bounds of what the other variants do (docs/simulation.md):
    # Monaghan's operator 1.050; plain WCSPH (no transport velocity) over-dissipates
    # through particle disorder, 2.65; the paper's transport pressure ρ₀c₀² leaves bursts
    # of disorder with Wendland C2 at h = 2Δx, 1.37
    assert 1.02 < _tg_rate(50, viscous_operator="monaghan") < 1.07
    assert 2.0 < _tg_rate(50, transport=False) < 3.5
    assert 1.1 < _tg_rate(50, transport=True) < 1.6


def test_periodic_box_energy_drift_is_bounded_and_shrinks_with_dt():
    base = pdf.simulate("periodic-box", resolution=24, max_steps=2, progress=False)
    dt0 = base.params["dt0"]
    drifts = []
    for f in (1.0, 0.5, 0.25):
        run = pdf.simulate("periodic-box", resolution=24, dt=f * dt0, t_end=400 * dt0,
                           progress=False, frames=False, monitor_every=dt0)
        m = run.monitors
        e = m["kinetic"] + m["internal"]
        drifts.append(np.abs(e - e[0]).max() / m["kinetic"][0])
    assert drifts[0] < 1e-2, drifts
    assert drifts[1] < drifts[0] and drifts[2] < drifts[1], drifts
