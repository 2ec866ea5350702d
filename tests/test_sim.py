"""Particle simulation: every scenario runs, outputs open, restarts are bit-identical,
momentum is conserved, bad input and blow-ups are reported (fast; the validation runs
are in test_sim_validation.py, marked slow)."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import partdiff as pdf
from partdiff.cli import main
from partdiff.sim import SCENARIOS, custom, lattice, read_monitors, scenarios

COLUMNS = ["t", "step", "dt", "kinetic", "potential", "internal", "momentum_x",
           "momentum_y", "max_speed"]


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_runs_a_few_steps(name, tmp_path):
    run = pdf.simulate(name, resolution=12, max_steps=5, out=str(tmp_path), progress=False,
                       frames=False)
    mon = run.monitors
    assert list(mon)[: len(COLUMNS)] == COLUMNS
    assert mon["step"][-1] == 5 and np.all(np.diff(mon["t"]) > 0)
    assert set(run.state) == {"x", "v", "p", "rho", "m", "fluid"}
    assert run.state["x"].shape == (run.params["n_fluid"] + run.params["n_wall"], 2)
    assert np.isfinite(run.state["p"]).all() and run.state["fluid"].sum() == run.params["n_fluid"]
    assert ("front_x" in mon) == (name == "dam-break")
    csv = read_monitors(str(tmp_path / "monitors.csv"))
    np.testing.assert_array_equal(csv["t"], mon["t"])  # exact repr round trip
    assert (tmp_path / "checkpoint.npz").exists() and (tmp_path / "particles.pvd").exists()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_runs_at_its_coarsest_resolution_and_refuses_coarser(name):
    least = 4
    while True:  # the smallest resolution the scenario accepts
        try:
            setup = SCENARIOS[name](resolution=least)
            break
        except ValueError as exc:
            assert "resolution must be an integer >= " in str(exc)
            least += 1
    # periodic axes: the neighbour radius (support 2h + skin 0.3h) below half the period
    for axis, periodic in enumerate(setup.periodic or ()):
        if periodic:
            period = setup.hi[axis] - setup.lo[axis]
            assert 2.3 * setup.h_factor * setup.spacing < period / 2
    run = pdf.simulate(name, resolution=least, max_steps=3, progress=False, frames=False)
    assert run.monitors["step"][-1] == 3
    if least > 4:
        with pytest.raises(ValueError, match=f"resolution must be an integer >= {least} for"):
            SCENARIOS[name](resolution=least - 1)


def test_outputs_open_in_meshio_and_paraview_series(tmp_path):
    import meshio

    run = pdf.simulate("dam-break", resolution=8, t_end=0.02, output_every=0.005,
                       out=str(tmp_path), progress=False)
    root = ET.parse(tmp_path / "particles.pvd").getroot()
    sets = root.findall("./Collection/DataSet")
    assert len(sets) >= 4
    times = [float(s.get("timestep")) for s in sets]
    assert times == sorted(times) and times[0] == 0.0
    for s in sets:
        mesh = meshio.read(tmp_path / s.get("file"))
        assert mesh.points.shape[1] == 3 and {"p", "rho", "v", "fluid"} <= set(mesh.point_data)
    last = meshio.read(tmp_path / sets[-1].get("file"))
    np.testing.assert_array_equal(last.point_data["p"], run.state["p"])
    with np.load(tmp_path / "snapshots" / "snap_00000.npz") as z:
        assert z["t"] == 0.0 and z["x"].shape == run.state["x"].shape
    for f in ("pressure.gif", "monitors.png", "front.png", "frames/frame_00000.png"):
        assert (tmp_path / f).stat().st_size > 1000, f
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]
    # the dam-break monitors start at the column: front = a − Δx/2, column = 2a − Δx/2
    a, dx = run.params["a"], run.params["dx"]
    assert run.monitors["front_x"][0] == pytest.approx(a - dx / 2, rel=1e-12)
    assert run.monitors["column_h"][0] == pytest.approx(2 * a - dx / 2, rel=1e-12)
    assert run.params["g"] == 9.81 and run.params["c0"] == pytest.approx(
        10 * np.sqrt(2 * 9.81 * 2 * a))


@pytest.mark.parametrize("workers", [1, 2])
def test_restart_continues_bit_for_bit(tmp_path, workers):
    kw = {"resolution": 10, "progress": False, "frames": False, "workers": workers,
              "output_every": 0.004}
    full = pdf.simulate("dam-break", max_steps=120, out=str(tmp_path / "full"), **kw)
    part = str(tmp_path / "part")
    first = pdf.simulate("dam-break", max_steps=50, out=part, **kw)
    assert first.monitors["step"][-1] == 50
    rest = pdf.simulate(restart=part, max_steps=120, progress=False, frames=False,
                        workers=workers)
    for k in ("x", "v", "p", "rho"):
        assert np.array_equal(full.state[k], rest.state[k]), k
    assert full.params["neighbour_builds"] == rest.params["neighbour_builds"]
    assert first.params["neighbour_builds"] < full.params["neighbour_builds"], "no rebuild"
    # the monitors of the restarted run continue the saved ones
    got = read_monitors(os.path.join(part, "monitors.csv"))
    np.testing.assert_array_equal(got["step"][-1], 120)
    np.testing.assert_array_equal(got["kinetic"][-1], full.monitors["kinetic"][-1])


def test_transport_velocity_restarts_bit_for_bit_and_keeps_momentum(tmp_path):
    # Taylor–Green runs with the transport-velocity correction by default
    kw = {"resolution": 12, "progress": False, "frames": False, "output_every": 0.01}
    full = pdf.simulate("taylor-green", max_steps=60, **kw)
    assert full.params["transport"] == 5.0 * full.params["rho0"] * full.params["c0"] ** 2
    part = str(tmp_path / "part")
    pdf.simulate("taylor-green", max_steps=25, out=part, **kw)
    rest = pdf.simulate(restart=part, max_steps=60, progress=False, frames=False)
    assert rest.params["transport"] == full.params["transport"]
    for k in ("x", "v", "p", "rho"):
        assert np.array_equal(full.state[k], rest.state[k]), k
    off = pdf.simulate("taylor-green", max_steps=60, transport=False, **kw)
    assert off.params["transport"] is None and off.params["background"] == 1.0
    assert not np.array_equal(off.state["x"], full.state["x"])
    box = pdf.simulate("periodic-box", resolution=16, max_steps=300, t_end=100.0,
                       transport=True, progress=False, monitor_every=1e-9)
    scale = np.sum(box.state["m"] * np.hypot(*box.state["v"].T))
    mom = np.hypot(box.monitors["momentum_x"] - box.monitors["momentum_x"][0],
                   box.monitors["momentum_y"] - box.monitors["momentum_y"][0])
    assert mom.max() <= 1e-12 * scale


def test_one_and_two_threads_give_the_same_bits():
    a = pdf.simulate("taylor-green", resolution=12, max_steps=40, workers=1, progress=False)
    b = pdf.simulate("taylor-green", resolution=12, max_steps=40, workers=2, progress=False)
    for k in ("x", "v", "p"):
        assert np.array_equal(a.state[k], b.state[k]), k
    for k in a.monitors:
        assert np.array_equal(a.monitors[k], b.monitors[k]), k


@pytest.mark.parametrize("op, tol", [("morris", 0.02), ("monaghan", 0.04)])
def test_taylor_green_initial_decay_rate_of_each_viscous_operator(op, tol):
    # on the initial lattice the viscous operators give the exact rate 16π²ν/L² up to
    # the lattice moments of the kernel at h = 2Δx (measured 0.989 Morris, 1.030
    # Monaghan's form)
    from partdiff.sim import SimConfig, taylor_green
    from partdiff.sim.validation import initial_decay_rate

    s = taylor_green(50)
    rate = initial_decay_rate(s, SimConfig(t_end=1.0, viscous_operator=op))
    assert abs(rate / s.params["decay_rate"] - 1) < tol, rate / s.params["decay_rate"]


@pytest.mark.parametrize(("op", "compressive"), [("morris", 1.0), ("monaghan", 3.0)])
def test_viscous_operators_on_shear_and_on_compression(op, compressive):
    """Morris's form is ν∇²v for any field; Monaghan's, built on (v_ab·x_ab), tends to
    ν∇²v + 2ν∇(∇·v) in 2D: a compressive mode (sin kx, 0) decays 3 × faster, a shear
    mode (sin ky, 0) at the viscous rate 2νk² (both up to the lattice moments at
    h = 2Δx: measured shear 0.994 / 0.954, compression 0.994 / 3.015)."""
    from partdiff.sim import SimConfig, taylor_green
    from partdiff.sim.validation import initial_decay_rate

    rates = {}
    for mode, axis in (("shear", 1), ("compression", 0)):
        s = taylor_green(50)
        k = 2 * np.pi / s.params["L"]
        s.v = np.column_stack([np.sin(k * s.x[:, axis]), np.zeros(len(s.x))])
        rate = initial_decay_rate(s, SimConfig(t_end=1.0, viscous_operator=op, transport=0))
        rates[mode] = rate / (2 * s.nu * k**2)
    assert abs(rates["shear"] - 1) < 0.05, rates
    assert abs(rates["compression"] / compressive - 1) < 0.05, rates


def test_periodic_box_conserves_momentum_to_round_off():
    run = pdf.simulate("periodic-box", resolution=16, max_steps=1000, t_end=100.0,
                       progress=False, monitor_every=1e-9)
    mon, st = run.monitors, run.state
    assert mon["step"][-1] == 1000
    scale = np.sum(st["m"] * np.hypot(*st["v"].T))
    p0 = np.array([mon["momentum_x"][0], mon["momentum_y"][0]])
    drift = np.hypot(mon["momentum_x"] - p0[0], mon["momentum_y"] - p0[1]).max()
    assert drift <= 1e-12 * scale, drift / scale


def test_custom_particles_and_their_errors(tmp_path):
    dx = 0.05
    fluid = lattice(10, 10, dx)
    walls = np.vstack([lattice(26, 3, dx, -0.15, -0.15), lattice(3, 20, dx, -0.15, 0.0),
                       lattice(3, 20, dx, 1.0, 0.0)])
    walls = walls[walls[:, 0] < 1.15]
    s = custom(fluid, walls, spacing=dx, box=(-0.15, -0.15, 1.15, 1.5))
    run = pdf.simulate(s, max_steps=3, progress=False)
    assert run.params["n_fluid"] == 100 and run.monitors["step"][-1] == 3
    with pytest.raises(ValueError, match="fluid particle 0 overlaps wall particle"):
        custom(fluid, np.vstack([walls, fluid[:1] + 0.1 * dx]), spacing=dx)
    with pytest.raises(ValueError, match="fluid particle 3 .* outside the box"):
        f = fluid.copy()
        f[3] = (2.0, 0.1)
        custom(f, walls, spacing=dx, box=(-0.15, -0.15, 1.15, 1.5))
    with pytest.raises(ValueError, match="spacing must be finite and > 0"):
        custom(fluid, walls, spacing=0.0)
    with pytest.raises(ValueError, match="give c0 or max_speed"):
        custom(fluid, walls, spacing=dx, gravity=(0, 0))
    with pytest.raises(ValueError, match="fluid must have shape"):
        custom(np.zeros((4, 3)), walls)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"scenario": "nope"}, "unknown scenario"),
        ({"scheme": "nope"}, "unknown scheme"),
        ({"scheme": "voronoi", "viscous_operator": "monaghan"}, "for scheme 'voronoi'"),
        ({"viscous_operator": "nope"}, "unknown viscous_operator"),
        ({"t_end": 0.0}, "t_end must be finite and > 0"),
        ({"t_end": -1.0}, "t_end"),
        ({"resolution": 0}, "resolution must be an integer"),
        ({"resolution": 2.5}, "resolution must be an integer"),
        ({"viscosity": -1.0}, "viscosity must be finite and >= 0"),
        ({"output_every": 0.0}, "output_every"),
        ({"max_steps": -3}, "max_steps"),
        ({"kernel": "box"}, "unknown kernel"),
        ({"dt": 0.0}, "dt must be"),
        ({"bogus": 1}, "unexpected keyword"),
        ({"scenario": "dam-break", "transport": True}, "cannot be combined with the p >= 0"),
        ({"density": "continuity", "transport": 1.0}, "cannot be combined"),
        ({"transport": -1.0}, "transport must be"),
        ({"scenario": "taylor-green", "resolution": 12, "transport": -1.0},
         "transport must be .*a number >= 0"),
        ({"transport": "yes"}, "transport must be"),
    ],
)
def test_bad_options_raise_value_errors(kw, match):
    kw = {"scenario": "hydrostatic", "resolution": 6, "max_steps": 1, "progress": False} | kw
    with pytest.raises(ValueError, match=match):
        pdf.simulate(**kw)


def test_unwritable_out_fails_before_stepping(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ValueError, match="out: cannot write"):
        pdf.simulate("hydrostatic", resolution=6, out=str(blocker / "run"), progress=False)
    assert not (tmp_path / "file" / "run").exists()


def test_blow_up_names_step_and_particle_and_keeps_the_last_snapshot(tmp_path):
    # a fixed step 40 times the acoustic limit
    run = pdf.simulate("hydrostatic", resolution=6, max_steps=2, progress=False)
    dt = 40 * run.params["dt0"]
    with pytest.raises(pdf.SimulationError, match=r"blew up at step \d+ .* particle \d+") as ei:
        pdf.simulate("hydrostatic", resolution=6, dt=dt, t_end=1.0, out=str(tmp_path),
                     output_every=dt, progress=False, frames=False)
    e = ei.value
    assert e.step >= 1 and e.particle >= 0 and e.last_snapshot is not None
    with np.load(e.last_snapshot) as z:
        assert np.isfinite(z["x"]).all() and z["step"] < e.step
    assert "last good snapshot" in str(e)
    assert read_monitors(str(tmp_path / "monitors.csv"))["step"][-1] < e.step


def test_cli_simulate_and_restart(tmp_path, capsys):
    out = tmp_path / "hs"
    assert main(["simulate", "hydrostatic", "--resolution", "6", "--max-steps", "4",
                 "--out", str(out), "--quiet", "--no-frames"]) == 0
    text = capsys.readouterr().out
    assert "hydrostatic (sph)" in text and "4 steps" in text
    assert main(["simulate", "hydrostatic", "--restart", str(out), "--max-steps", "8",
                 "--quiet", "--no-frames"]) == 0
    assert read_monitors(str(out / "monitors.csv"))["step"][-1] == 8
    rec = np.load(out / "checkpoint.npz")["run"]
    assert json.loads(str(rec))["scenario"] == "hydrostatic"
    assert main(["simulate", "dam-break", "--scheme", "voronoi", "--viscous-operator",
                 "morris", "--quiet"]) == 2
    assert "for scheme 'voronoi'" in capsys.readouterr().err
    np.savez(tmp_path / "mine.npz", fluid=lattice(6, 6, 0.1),
             walls=lattice(12, 3, 0.1, -0.3, -0.3), spacing=0.1)
    assert main(["simulate", "custom", "--particles", str(tmp_path / "mine.npz"),
                 "--max-steps", "2", "--out", str(tmp_path / "c"), "--quiet",
                 "--no-frames"]) == 0
    for args, key, want in [
        (["taylor-green", "--transport", "0"], ("setup", "transport"), 0.0),
        (["taylor-green", "--transport", "2"], ("setup", "transport"), 2.0),
        (["hydrostatic", "--density", "summation"], ("config", "density"), "summation"),
        (["taylor-green", "--mach", "0.025"], ("setup", "c0"), 40.0),
    ]:
        out = tmp_path / "-".join(args)
        assert main(["simulate", *args, "--resolution", "12", "--max-steps", "2", "--out",
                     str(out), "--quiet", "--no-frames"]) == 0
        rec = json.loads(str(np.load(out / "checkpoint.npz")["run"]))
        assert rec[key[0]][key[1]] == want, rec[key[0]]
    capsys.readouterr()
    assert main(["simulate", "dam-break", "--transport", "1", "--quiet", "--no-frames",
                 "--max-steps", "1", "--out", str(tmp_path / "db")]) == 2
    assert "cannot be combined with the p >= 0 clamp" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["hydrostatic", "dam_break", "poiseuille", "taylor_green",
                                  "periodic_box"])
def test_mach_sets_the_sound_speed_and_is_checked(name):
    make = getattr(scenarios, name)
    base = make(12)
    # the default is bit for bit 10 x the speed scale; c0 scales as 1/mach
    assert make(12, mach=0.1).c0 == base.c0
    assert make(12, mach=0.025).c0 == pytest.approx(4.0 * base.c0, rel=1e-15)
    assert make(12, mach=np.float32(0.05)).c0 == pytest.approx(2.0 * base.c0, rel=1e-7)
    for bad in (0.0, -0.1, 0.11, float("nan"), "fast", None):
        with pytest.raises(ValueError, match="mach must be in"):
            make(12, mach=bad)


@pytest.mark.parametrize(
    "name", ["partdiff.sim", "partdiff.sim.scenarios", "partdiff.sim.validation",
             "partdiff.sim.compare"]
)
def test_sim_module_examples(name):
    import doctest
    import importlib

    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted > 0, name
