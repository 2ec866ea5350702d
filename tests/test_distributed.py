"""Studies and sweeps on Dask: identical to serial, resumable, robust to failures.

One 2-worker ``LocalCluster`` (started through ``partdiff.distributed.client_for``, the
same code as ``scheduler="local:2"``) serves the whole module. The reference of every
comparison is the in-process serial run; the reference of the build-once restructuring
is a verbatim copy of the previous ``run_case`` (below), which built the operator once
per test function and the gradient and divergence each from scratch.
"""

from __future__ import annotations

import doctest
import json
import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import partdiff as pdf
import partdiff.distributed as pdd
import partdiff.sweeps as psw
from partdiff import layouts
from partdiff.cli import main
from partdiff.convergence import _METHOD_OPTIONS, STUDIES, Study, error_metrics, run_case
from partdiff.operators import divergence, gradient, laplacian


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.INFO)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def cluster():
    """A 2-process local Dask cluster for the module; yields (client, startup messages)."""
    log = logging.getLogger("partdiff.distributed")
    rec, old = _Records(), log.level
    log.addHandler(rec)
    log.setLevel(logging.INFO)
    try:
        ctx = pdd.client_for("local:2", progress=False)
        client = ctx.__enter__()
    finally:
        log.removeHandler(rec)
        log.setLevel(old)
    try:
        yield client, rec.messages
    finally:
        ctx.__exit__(None, None, None)


def _values(rows, drop=("seconds",)):
    """Rows without the measured columns, NaN made comparable."""
    out = []
    for r in rows:
        out.append(
            {
                k: ("NaN" if isinstance(v, float) and math.isnan(v) else v)
                for k, v in r.items()
                if k not in drop
            }
        )
    return out


# -- the package does not need Dask --------------------------------------------------


def test_import_partdiff_and_threaded_runs_never_import_dask(tmp_path):
    code = f"""
import sys
import partdiff as pdf, partdiff.distributed, partdiff.sweeps
pdf.convergence("fem1d", layouts=["regular"], sizes=[10, 20], seeds=[0], progress=False)
pdf.sweep("convergence-case", {{"study": ["fem1d"], "method": ["fem-full"],
          "layout": ["regular"], "n": [10]}}, out={str(tmp_path / "s")!r}, progress=False)
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed", "tqdm"))
assert not bad, bad
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


def test_module_examples():
    for mod in (pdd, psw):  # partdiff.sim.sweep's example: tests/test_doctests.py
        res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        assert res.attempted > 0 and res.failed == 0, mod.__name__


# -- identical to serial ---------------------------------------------------------------


def test_fem2d_on_a_local_cluster_equals_the_serial_table_row_for_row(cluster):
    client, messages = cluster
    kw = {"sizes": [100, 400], "seeds": [0, 1], "progress": False}
    serial = pdf.convergence("fem2d", workers=1, **kw)
    dist = pdf.convergence("fem2d", scheduler=client, **kw)
    assert len(serial.table) == 2 * 3 * 2 * 2
    assert _values(dist.table) == _values(serial.table)  # same rows, same order, same bits
    assert dist.exponents == serial.exponents
    assert dist.cases == {"total": 24, "loaded": 0, "computed": 24, "failed": 0}
    # the local cluster announced itself with its dashboard address
    assert any("LocalCluster of 2 worker" in m and "dashboard http://" in m for m in messages)


def test_a_scheduler_address_runs_on_that_cluster_and_equals_serial(cluster, capsys):
    client, _ = cluster
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    kw = {"sizes": [100, 400], "seeds": [3]}
    serial = pdf.convergence("graddiv", progress=False, **kw)
    dist = pdf.convergence("graddiv", scheduler=address, progress=True, **kw)
    assert _values(dist.table) == _values(serial.table)
    # with progress on, the connection is announced on stderr (tqdm stays quiet: no tty)
    err = capsys.readouterr().err
    assert f"partdiff: connected to the Dask scheduler at {address}: 2 worker(s)" in err
    assert {(r["quantity"], r["function"]) for r in dist.table} == {
        ("gradient", "P"),
        ("divergence", "v"),
    }


# -- build once: equal to the previous run_case --------------------------------------------


def _previous_run_case(study, method, layout, n, seed):
    """``run_case`` as it was: one operator per test function, gradient and divergence
    built separately (kept verbatim as the reference of the restructuring)."""
    opts = {**_METHOD_OPTIONS.get(method, {}), **study.options.get(method, {})}
    rows = []
    if study.quantity == "graddiv":
        if method == "voronoi":
            cloud = layouts.periodic_layout(layout, n, seed=seed)
            opts = {"closure": "periodic", "box": (0.0, 0.0, 1.0, 1.0), **opts}
        else:
            cloud = layouts.layout(layout, n, study.dim, seed=seed)
        pts = cloud.points
        P = layouts.test_function("P")
        v = layouts.test_function("v")
        ev = cloud.interior
        G = gradient(pts, method=method, **opts)
        approx = np.column_stack([(g @ P.value(pts)) for g in G])[ev]
        rows.append(
            ("gradient", "P", error_metrics(approx, P.gradient(pts)[ev], cloud.deep[ev]), 0)
        )
        D = divergence(pts, method=method, **opts)
        vv = v.value(pts)
        approx = sum(d @ vv[:, i] for i, d in enumerate(D))[ev]
        rows.append(
            ("divergence", "v", error_metrics(approx, v.divergence(pts)[ev], cloud.deep[ev]), 0)
        )
    else:
        for fname in study.functions:
            cloud = layouts.layout(layout, n, study.dim, seed=seed)
            pts = cloud.points
            fn = layouts.test_function(fname)
            f = fn.value(pts)
            g = fn.laplacian(pts)
            ev = cloud.interior.copy()
            if study.quantity == "poisson":
                from partdiff.operators.fem import fem_poisson

                approx = fem_poisson(
                    pts, g, cloud.boundary, f[cloud.boundary], mass=method.split("-")[1]
                )
                rows.append(("poisson", fname, error_metrics(approx[ev], f[ev], cloud.deep[ev]), 0))
                continue
            L = laplacian(pts, method=method, boundary=cloud.boundary, **opts)
            if method in ("lme", "sme", "sme-galerkin"):
                from partdiff.operators.maxent import left_out

                failed = left_out(L)  # no solution or flagged ill-conditioned
            else:
                failed = np.asarray(getattr(L, "failed", np.zeros(0, dtype=int)), dtype=int)
            if failed.size:
                ev[failed] = False
            approx = L @ f
            rows.append(
                (
                    "laplacian",
                    fname,
                    error_metrics(approx[ev], g[ev], cloud.deep[ev]),
                    int(np.count_nonzero(cloud.interior) - np.count_nonzero(ev)),
                )
            )
    return [
        {"quantity": q, "function": f, "method": method, "layout": layout, "N": n, **e, "failed": k}
        for q, f, e, k in rows
    ]


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_run_case_builds_once_and_equals_the_previous_code(name):
    study = STUDIES[name]
    n = 20 if study.dim == 1 else 100
    for method in study.methods:
        for lay in study.layouts:
            old = _previous_run_case(study, method, lay, n, 1)
            new = run_case(study, method, lay, n, 1)
            assert len(new) == len(old), (method, lay)
            for a, b in zip(new, old, strict=True):
                for k, v in b.items():
                    if isinstance(v, float):
                        assert a[k] == pytest.approx(v, rel=1e-12, abs=0, nan_ok=True), (
                            method,
                            lay,
                            k,
                        )
                    else:
                        assert a[k] == v, (method, lay, k)
                assert a["error"] == "" and a["seed"] == 1 and a["dim"] == study.dim


def test_one_operator_per_case_for_every_test_function(monkeypatch):
    import partdiff.operators as ops
    from partdiff.particles import Particles

    calls = {"laplacian": 0, "particles": 0, "builds": []}

    def counting(f):
        def wrapper(*a, **k):
            calls["laplacian"] += 1
            return f(*a, **k)

        return wrapper

    init, cached = Particles.__init__, Particles._cached

    def counting_init(self, *a, **k):
        calls["particles"] += 1
        init(self, *a, **k)

    def counting_cached(self, key, build):
        if key not in self._cache:
            calls["builds"].append(key if isinstance(key, str) else key[0])
        return cached(self, key, build)

    monkeypatch.setattr(ops, "laplacian", counting(ops.laplacian))
    monkeypatch.setattr(Particles, "__init__", counting_init)
    monkeypatch.setattr(Particles, "_cached", counting_cached)
    rows = run_case(STUDIES["maxent2d"], "sme", "random", 100, 0)
    assert [r["function"] for r in rows] == ["cos2d_x", "cos2d"]
    assert calls["laplacian"] == 1  # one SME operator for both functions (it was 2)
    calls["particles"] = 0
    run_case(STUDIES["graddiv"], "fem", "random", 100, 0)
    # one particle set and one mesh give G and D (it was two meshes)
    assert calls["particles"] == 1 and calls["builds"] == ["fem_mesh"]
    calls["particles"] = 0
    run_case(STUDIES["graddiv"], "voronoi", "random", 100, 0)
    # one particle set, whose one periodic dual gives G and D (it was two duals)
    assert calls["particles"] == 1


# -- resumable -------------------------------------------------------------------------


def _records(folder):
    out = {}
    for name in sorted(os.listdir(folder)):
        p = os.path.join(folder, name)
        with open(p) as f:
            out[name] = (json.load(f)["run"]["id"], os.stat(p).st_mtime_ns)
    return out


def test_convergence_resumes_from_its_case_files(tmp_path):
    study = Study(
        "graddiv-box",
        2,
        "graddiv",
        ("P",),
        ("voronoi", "fem"),
        ("regular", "random"),
        (100, 400),
        (0,),
        options={"voronoi": {"box": (0.0, 0.0, 1.0, 1.0)}},  # a tuple: a list in JSON
    )
    kw = {"progress": False}
    first = pdf.convergence(study, out=tmp_path, **kw)
    cases = tmp_path / "cases"
    before = _records(cases)
    assert len(before) == 8 and first.cases["computed"] == 8
    gone = sorted(before)[:3]
    for name in gone:
        (cases / name).unlink()
    (cases / sorted(before)[3]).write_text("{ truncated")  # a damaged record runs again
    again = pdf.convergence(study, out=tmp_path, **kw)
    assert again.cases == {"total": 8, "loaded": 4, "computed": 4, "failed": 0}
    after = _records(cases)
    for name in sorted(before)[4:]:
        assert after[name] == before[name]  # untouched: same execution, same file
    for name in sorted(before)[:4]:
        assert after[name][0] != before[name][0]  # recomputed
    assert _values(again.table) == _values(first.table)
    # the CSV was rewritten from the full table (two rows per case: gradient, divergence)
    assert len((tmp_path / "graddiv-box.csv").read_text().splitlines()) == 1 + 16
    fresh = pdf.convergence(study, out=tmp_path, resume=False, **kw)
    assert fresh.cases["computed"] == 8
    assert all(_records(cases)[n][0] != after[n][0] for n in after)


def test_a_case_that_raises_is_a_row_with_its_error_and_runs_again(cluster, tmp_path, caplog):
    client, _ = cluster
    study = Study(
        "bad-sme",
        2,
        "laplacian",
        ("sin2d",),
        ("fem-lumped", "sme"),
        ("random",),
        (100, 400),
        (0,),
        options={"sme": {"g_star": -1.0}},  # rejected by the SME builder, on the worker
    )
    with caplog.at_level(logging.WARNING, logger="partdiff.convergence"):
        res = pdf.convergence(study, scheduler=client, out=tmp_path, progress=False)
    assert res.cases == {"total": 4, "loaded": 0, "computed": 4, "failed": 2}
    assert "2 of 4 case(s) of bad-sme raised" in caplog.text
    bad = [r for r in res.table if r["method"] == "sme"]
    good = [r for r in res.table if r["method"] == "fem-lumped"]
    assert res.errors == bad and len(bad) == 2
    for r in bad:
        assert r["error"].startswith("ValueError: g_star must be a finite positive number")
        assert math.isnan(r["L2_all"]) and r["failed"] is None
    assert all(r["error"] == "" and r["L2_all"] > 0 for r in good)
    csv_rows = (tmp_path / "bad-sme.csv").read_text().splitlines()
    assert csv_rows[0].endswith(",failed,seconds,error") and len(csv_rows) == 5
    records = _records(tmp_path / "cases")
    docs = [json.loads((tmp_path / "cases" / n).read_text()) for n in records]
    assert sum("Traceback" in (d["traceback"] or "") for d in docs) == 2
    again = pdf.convergence(study, scheduler=client, out=tmp_path, progress=False)
    assert again.cases == {"total": 4, "loaded": 2, "computed": 2, "failed": 2}
    after = _records(tmp_path / "cases")
    for name, d in zip(records, docs, strict=True):
        same = after[name] == records[name]
        assert same == (d["error"] is None)  # the failed ones ran again, the others not


# -- sweeps ----------------------------------------------------------------------------

GRID = {
    "study": ["laplacians2d"],
    "method": ["fem-lumped", "covolume", "sme"],
    "layout": ["regular", "random"],
    "n": [100, 400],
    "seed": [0],
}


class _Stop(Exception):
    pass


@pytest.mark.parametrize("where", ["threads", "cluster"])
def test_an_interrupted_sweep_resumes_without_recomputing(cluster, tmp_path, where):
    scheduler = None if where == "threads" else cluster[0]
    full = pdf.sweep("convergence-case", GRID, out=tmp_path / "full", progress=False)
    assert len(full.rows) == 12 and not full.errors
    seen = []

    def stop_after_four(row):
        seen.append(row["case"])
        if len(seen) == 4:
            raise _Stop

    out = tmp_path / "cut"
    with pytest.raises(_Stop):
        pdf.sweep(
            "convergence-case",
            GRID,
            out=out,
            scheduler=scheduler,
            progress=False,
            callback=stop_after_four,
        )
    done = {n: _records(out / n) for n in os.listdir(out)}
    assert sorted(done) == sorted(seen)  # exactly the finished cases are on disk
    assert all(list(r) == ["result.json"] for r in done.values())
    res = pdf.sweep("convergence-case", GRID, out=out, scheduler=scheduler, progress=False)
    assert res.cases == {"total": 12, "loaded": 4, "computed": 8, "failed": 0}
    for name, rec in done.items():
        assert _records(out / name) == rec  # not recomputed: same run id, same file
    assert _values(res.rows) == _values(full.rows)
    assert res.columns == full.columns
    summary = json.loads((out / "summary.json").read_text())
    assert _values(summary["rows"]) == _values(full.rows)
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["case", "study", "method", "layout", "n", "seed"]
    assert header[-2:] == ["error", "seconds"] and "laplacian.sin2d.L2_all" in header


def test_sweep_rows_follow_the_grid_and_hold_the_case_results(tmp_path):
    res = pdf.sweep("convergence-case", GRID, out=tmp_path, progress=False)
    combos = [(r["method"], r["layout"], r["n"]) for r in res.rows]
    assert combos == [
        (m, lay, n) for m in GRID["method"] for lay in GRID["layout"] for n in GRID["n"]
    ]
    for r in res.rows:
        doc = json.loads((tmp_path / r["case"] / "result.json").read_text())
        assert doc["function"] == "convergence-case"
        assert doc["params"] == {k: r[k] for k in GRID}
        expect = run_case(STUDIES["laplacians2d"], r["method"], r["layout"], r["n"], 0)
        assert _values(doc["result"]) == _values(expect)
        assert r["laplacian.sin2d.L2_all"] == expect[0]["L2_all"]
        assert doc["summary"]["laplacian.sin2d.failed"] == expect[0]["failed"]
    back = psw.SweepResult.from_json(tmp_path / "summary.json")
    assert _values(back.rows) == _values(res.rows) and back.columns == res.columns


SIM_GRID = {"scenario": ["periodic-box", "dam-break"], "resolution": [10], "t_end": [0.05]}
SIM_EXACT = ("n_particles", "steps", "t", "energy_drift", "momentum_drift", "max_speed")


def test_a_simulation_sweep_on_a_cluster_equals_direct_runs_and_draws_the_fronts(
    cluster, tmp_path
):
    from partdiff.sim.sweep import case_summary

    client, _ = cluster
    res = pdf.sweep("simulate", SIM_GRID, out=tmp_path / "c", scheduler=client, progress=False)
    assert [r["scenario"] for r in res.rows] == SIM_GRID["scenario"] and not res.errors
    for r in res.rows:
        run = pdf.simulate(r["scenario"], resolution=10, t_end=0.05, progress=False,
                           frames=False)
        direct = case_summary(run)
        # another process, the same run bit for bit (fixed summation order)
        assert {k: r[k] for k in SIM_EXACT} == {k: direct[k] for k in SIM_EXACT}
        assert r["steps"] == run.params["steps"] > 10
        case = tmp_path / "c" / r["case"]
        assert (case / "monitors.csv").is_file() and (case / "particles.pvd").is_file()
        doc = json.loads((case / "result.json").read_text())
        assert doc["result"]["monitors"]["t"] == run.monitors["t"].tolist()
    box, dam = res.rows
    assert box["momentum_drift"] < 1e-13  # pairwise forces, periodic, no walls
    # t = 0.05 s is T = t√(2g/a) = 0.93: Martin & Moyce measured Z/a = 1.245 at T = 0.85
    # and 1.443 at T = 1.21, so the front is past its start and far from 1.6
    assert 1.0 < dam["Z_final"] < 1.6 and dam["front_lead_mean"] is not None
    assert os.path.getsize(res.files["fronts"]) > 10_000
    # resumed: nothing recomputed, the figure redrawn from the stored records
    os.remove(res.files["fronts"])
    again = pdf.sweep("simulate", SIM_GRID, out=tmp_path / "c", progress=False)
    assert again.cases["computed"] == 0 and os.path.isfile(again.files["fronts"])


def test_a_simulation_sweep_without_a_dam_break_draws_no_figure_and_checks_its_grid(tmp_path):
    grid = {"scenario": ["periodic-box"], "resolution": [10], "max_steps": [5]}
    res = pdf.sweep("simulate", grid, out=tmp_path, progress=False)
    assert "fronts" not in res.files and res.rows[0]["steps"] == 5
    with pytest.raises(ValueError, match="unknown scenario 'dambreak'"):
        pdf.sweep("simulate", {"scenario": ["dambreak"]}, out=tmp_path, progress=False)
    with pytest.raises(ValueError, match="viscous_operator"):
        pdf.sweep("simulate", {"viscous_operator": ["brookshaw"]}, out=tmp_path,
                  progress=False)
    with pytest.raises(ValueError, match="resolution must be a positive int"):
        pdf.sweep("simulate", {"resolution": [0]}, out=tmp_path, progress=False)


def sph_gradient_error(n: int, kernel: str, seed: int = 0) -> float:
    """Max error of the SPH gradient (difference form) of f = x + 2y at deep particles."""
    cloud = layouts.layout("perturbed", n, 2, seed=seed)
    pts = cloud.points
    gx, gy = gradient(pts, method="sph", form="difference", kernel=kernel)
    f = pts[:, 0] + 2.0 * pts[:, 1]
    return float(
        max(np.abs(gx @ f - 1.0)[cloud.deep].max(), np.abs(gy @ f - 2.0)[cloud.deep].max())
    )


@pytest.fixture
def registered_sph():
    psw.register(
        "sph-gradient-error",
        sph_gradient_error,
        summarize=lambda e: {"max_error": e},
        description="SPH gradient error on a perturbed grid",
    )
    yield
    del psw.SWEEPABLE["sph-gradient-error"]


def test_a_failing_case_does_not_stop_a_sweep_and_runs_again(
    registered_sph, tmp_path, cluster, capsys
):
    grid = {"n": [400], "kernel": ["wendland", "nope", "gaussian"]}
    res = pdf.sweep("sph-gradient-error", grid, out=tmp_path, scheduler=cluster[0], progress=False)
    assert res.cases == {"total": 3, "loaded": 0, "computed": 3, "failed": 1}
    by_kernel = {r["kernel"]: r for r in res.rows}
    assert by_kernel["nope"]["error"].startswith("ValueError: kernel must be one of")
    assert "max_error" not in by_kernel["nope"]  # no summary: blank in the CSV
    for k in ("wendland", "gaussian"):
        # the summary is the function's value, computed on a worker
        assert by_kernel[k]["max_error"] == sph_gradient_error(400, k)
        assert by_kernel[k]["error"] == ""
    again = pdf.sweep("sph-gradient-error", grid, out=tmp_path, progress=False)
    assert again.cases == {"total": 3, "loaded": 2, "computed": 1, "failed": 1}
    # the command writes everything, says so, and exits with status 1
    args = ["sweep", "sph-gradient-error", "--grid", "n=400", "--grid", "kernel=wendland,nope"]
    assert main([*args, "--out", str(tmp_path), "--quiet"]) == 1
    assert "1 of 2 case(s) raised" in capsys.readouterr().err
    assert len((tmp_path / "summary.csv").read_text().splitlines()) == 3


def _executing(dask_worker):
    """The keys a worker is running now (runs on the worker, through ``client.run``)."""
    return sorted(str(ts.key) for ts in dask_worker.state.executing)


def test_a_killed_worker_has_its_case_rescheduled(cluster, tmp_path):
    client, _ = cluster
    grid = {
        "study": ["laplacians2d"],
        "method": ["sme"],
        "layout": ["random"],
        "n": [25600],  # 0.4-0.8 s per case on one core (6400 took 0.1 s on a fast day): caught running
        "seed": [0, 1, 2, 3],
    }
    pids = client.run(os.getpid)
    killed = {}

    def kill_a_worker_in_mid_case():
        # kill a worker once it has been running the same case for 0.1 s
        seen = {}
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            for worker, keys in client.run(_executing).items():
                for key in keys:
                    t = seen.setdefault((worker, key), time.monotonic())
                    if time.monotonic() - t >= 0.1:
                        os.kill(pids[worker], signal.SIGKILL)
                        killed.update(pid=pids[worker], case=key.rsplit("-", 1)[0])
                        return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_worker_in_mid_case, daemon=True)
    killer.start()
    try:
        res = pdf.sweep(
            "convergence-case", grid, out=tmp_path / "dist", scheduler=client, progress=False
        )
    finally:
        killer.join(60)
        client.wait_for_workers(2, timeout=60)  # the nanny restarts the worker
    assert killed, "no case was seen running"
    assert not res.errors and len(res.rows) == 4
    # the killed worker's case ran again, in another process
    doc = json.loads((tmp_path / "dist" / killed["case"] / "result.json").read_text())
    assert doc["error"] is None and doc["run"]["pid"] != killed["pid"]
    assert killed["pid"] not in client.run(os.getpid).values()
    serial = pdf.sweep("convergence-case", grid, out=tmp_path / "serial", progress=False)
    assert _values(res.rows) == _values(serial.rows)


# -- the task runner -------------------------------------------------------------------


def test_run_tasks_reports_every_outcome_and_checks_its_arguments():
    got = {}
    tasks = [pdd.Task(f"t{i}", math.sqrt, (x,)) for i, x in enumerate([4.0, -1.0, 9.0])]
    pdd.run_tasks(tasks, lambda t, o: got.update({t.key: o}), workers=2, progress=False)
    assert got["t0"]["value"] == 2.0 and got["t2"]["value"] == 3.0
    assert got["t1"]["value"] is None and got["t1"]["error"] == "ValueError: math domain error"
    assert "Traceback" in got["t1"]["traceback"]
    assert {o["run"]["pid"] for o in got.values()} == {os.getpid()}
    assert len({o["run"]["id"] for o in got.values()}) == 3
    with pytest.raises(ValueError, match="unique"):
        pdd.run_tasks([tasks[0], tasks[0]], lambda t, o: None, progress=False)
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        pdd.run_tasks(tasks, lambda t, o: None, workers=0)
    with pytest.raises(ValueError, match="needs a Dask scheduler"), pdd.client_for(None):
        pass


# -- bad input -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad", ["foo", "local:0", "local:x", "local:-1", "127.0.0.1:8786", "tcp://host", "http://a:1"]
)
def test_unknown_scheduler_strings_are_value_errors(bad):
    with pytest.raises(ValueError, match="scheduler"):
        pdd.parse_scheduler(bad)
    with pytest.raises(ValueError, match="scheduler"):
        pdf.convergence("fem1d", sizes=[10, 20], seeds=[0], scheduler=bad, progress=False)


def test_scheduler_of_another_type_is_a_type_error():
    with pytest.raises(TypeError, match="scheduler must be"):
        pdd.parse_scheduler(8786)
    assert pdd.parse_scheduler("local:3") == ("local", 3)
    assert pdd.parse_scheduler("tcp://10.0.0.5:8786/") == ("address", "tcp://10.0.0.5:8786")


def test_an_unreachable_scheduler_fails_fast_naming_the_address(monkeypatch):
    assert pdd.CONNECT_TIMEOUT == 5.0  # the default: "a few seconds"
    monkeypatch.setattr(pdd, "CONNECT_TIMEOUT", 1.0)  # the same code, a shorter test
    t0 = time.perf_counter()
    with pytest.raises(ConnectionError, match=r"scheduler at tcp://127\.0\.0\.1:1 within 1 s"):
        pdf.convergence("fem1d", sizes=[10, 20], seeds=[0], scheduler="tcp://127.0.0.1:1")
    assert time.perf_counter() - t0 < 1.0 + 2.0


def test_bad_convergence_arguments_fail_before_any_case(tmp_path):
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        pdf.convergence("fem2d", methods=["nope"], out=tmp_path)
    with pytest.raises(ValueError, match="unknown layout"):
        pdf.convergence("fem2d", layouts=["hexagonal"], out=tmp_path)
    with pytest.raises(ValueError, match="for a poisson study"):
        pdf.convergence("poisson1d", methods=["sme"], out=tmp_path)
    with pytest.raises(ValueError, match="repeated"):
        pdf.convergence("fem2d", sizes=[100, 100], out=tmp_path)
    with pytest.raises(ValueError, match="workers"):
        pdf.convergence("fem1d", sizes=[10, 20], seeds=[0], workers=0, progress=False)
    assert not (tmp_path / "cases").exists() or not os.listdir(tmp_path / "cases")


@pytest.mark.parametrize(
    ("grid", "match"),
    [
        ([("n", [100])], "grid must be a mapping"),
        ({}, "grid is empty"),
        ({**GRID, "h": [0.1]}, "has no parameter 'h'"),
        ({**GRID, "out": ["x"]}, "reserved"),
        ({k: v for k, v in GRID.items() if k != "layout"}, "misses the required parameter"),
        ({**GRID, "n": []}, r"grid\['n'\] is empty"),
        ({**GRID, "n": 100}, "must be a list of values"),
        ({**GRID, "method": "sme"}, "must be a list of values"),
        ({**GRID, "n": [100, 100]}, "repeated values"),
        ({**GRID, "n": [{"a": 1}]}, "values must be str, int, float"),
        ({**GRID, "n": [float("nan")]}, "finite"),
        ({**GRID, "method": ["nope"]}, "unknown method 'nope'"),
        ({**GRID, "study": ["nope"]}, "unknown study"),
        ({**GRID, "n": [100.5]}, "sizes must be integers"),
    ],
)
def test_bad_grids_are_value_errors(tmp_path, grid, match):
    with pytest.raises(ValueError, match=match):
        pdf.sweep("convergence-case", grid, out=tmp_path, progress=False)
    assert os.listdir(tmp_path) == []  # nothing ran


def test_unknown_sweep_function_and_bad_registrations():
    with pytest.raises(
        ValueError,
        match="unknown sweepable function 'simulation'; registered: convergence-case, simulate",
    ):
        pdf.sweep("simulation", {"t_end": [1.0]}, out="unused")
    with pytest.raises(TypeError, match="finish must be callable or None"):
        psw.register("x", run_case, summarize=dict, finish="fronts.png")
    with pytest.raises(ValueError, match="already registered"):
        psw.register("convergence-case", run_case, summarize=dict)
    with pytest.raises(TypeError, match="summarize must be callable"):
        psw.register("x", run_case, summarize=3)


# -- command line ----------------------------------------------------------------------


def test_cli_convergence_and_sweep_on_a_cluster(cluster, tmp_path, capsys):
    address = cluster[0].scheduler.address
    args = ["convergence", "--study", "fem1d", "--sizes", "20,40", "--seeds", "0,1"]
    args += ["--out", str(tmp_path / "c"), "--scheduler", address, "--quiet"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "| laplacian | sin1d | fem-lumped | regular |" in text
    assert "16 cases: 16 computed, 0 loaded" in text
    assert main(args) == 0
    assert "16 cases: 0 computed, 16 loaded" in capsys.readouterr().out
    sweep_args = ["sweep", "convergence-case", "--grid", "study=fem2d", "--grid"]
    sweep_args += ["method=fem-full,fem-lumped", "--grid", "layout=random", "--grid", "n=100"]
    sweep_args += ["--grid", "seed=0,1", "--out", str(tmp_path / "s"), "--scheduler", address]
    assert main([*sweep_args, "--quiet"]) == 0
    assert "4 cases: 4 computed, 0 loaded" in capsys.readouterr().out
    rows = (tmp_path / "s" / "summary.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[1].split(",")[1:6] == ["fem2d", "fem-full", "random", "100", "0"]


def test_cli_sweep_list_and_bad_arguments(tmp_path, capsys, monkeypatch):
    assert main(["sweep", "--list"]) == 0
    assert "convergence-case(study, method, layout, n, seed=0)" in capsys.readouterr().out
    assert main(["sweep", "convergence-case", "--grid", "n=", "--out", str(tmp_path)]) == 2
    assert "grid['n'] is empty" in capsys.readouterr().err
    assert main(["sweep", "convergence-case", "--grid", "n=100", "--out", str(tmp_path)]) == 2
    assert "misses the required parameter(s) study, method, layout" in capsys.readouterr().err
    assert main(["sweep", "--out", str(tmp_path)]) == 2
    assert "name the function" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "convergence-case", "--grid", "novalue"])
    bad = ["convergence", "--study", "fem1d", "--sizes", "10,20", "--seeds", "0", "--quiet"]
    assert main([*bad, "--scheduler", "locale", "--out", str(tmp_path / "b")]) == 2
    assert "unknown scheduler 'locale'" in capsys.readouterr().err
    monkeypatch.setattr(pdd, "CONNECT_TIMEOUT", 0.5)
    assert main([*bad, "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "c")]) == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in capsys.readouterr().err


def test_cli_sweeps_simulations_and_names_the_fronts_figure(tmp_path, capsys):
    out = tmp_path / "dam"
    args = ["sweep", "simulate", "--grid", "scenario=dam-break", "--grid", "resolution=10",
            "--grid", "t_end=0.01,0.02", "--out", str(out), "--quiet"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "2 cases: 2 computed, 0 loaded" in printed
    assert f"wrote {out / 'fronts.png'}" in printed and (out / "fronts.png").is_file()
    rows = psw.SweepResult.from_json(out / "summary.json").rows
    assert [r["t_end"] for r in rows] == [0.01, 0.02]
    assert rows[0]["steps"] < rows[1]["steps"] and rows[1]["Z_final"] >= rows[0]["Z_final"]
    assert main(["sweep", "--list"]) == 0
    assert "simulate(scenario='dam-break', scheme='sph'" in capsys.readouterr().out
