"""Property-based tests (Hypothesis) of the public geometry and operator API.

Random clouds, grids (also rotated and offset), collinear / duplicate / near-duplicate
sets, clusters, nearly straight walls, scales from 1e-300 to 1e300, subnormal, NaN and
infinite coordinates, wrong shapes and dtypes, and degenerate or extreme boxes go to
``KDTree``, ``local_h``, ``Delaunay``, ``Voronoi`` (box and periodic) and every
``laplacian`` / ``gradient`` / ``divergence`` method. Each case runs in a worker process
with a time limit (``tests/fuzz/pool.py``), so a crash or a hang is a failure, not the
end of the test run. Every case must either give a valid result (``tests/fuzz/check.py``:
exact ``sanity_check`` and rational Delaunay oracle, area sums, closed cells, clipping
and brute-force oracles, finite operators annihilating constants) or fail with a
``ValueError`` / ``TypeError`` / ``GeometryError`` / ``ConvergenceError`` whose message
names the argument or the offending index.

The examples are derandomised (the same on every run) and few, so that this part of the
default suite stays within ~20 s; ``tests/fuzz/run_fuzz.py`` is the long fuzz.
"""

from __future__ import annotations

import numpy as np
import pytest
from fuzz.cases import (
    BOX_STYLES,
    DAMAGE,
    DIVERGENCES,
    GRADIENTS,
    LAPLACIANS,
    LAYOUTS,
    damage,
    describe,
    make_box,
    make_points,
)
from fuzz.pool import Worker
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

FINDS = ("invalid", "internal", "crash", "hang")

PROFILE = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@pytest.fixture(scope="module")
def worker():
    w = Worker(threads=1)
    yield w
    w.close()


def run(worker, case):
    outcome, detail, _ = worker.run(case, timeout=30.0)
    assert outcome not in FINDS, f"{outcome}: {describe(case)}\n{detail}"
    return outcome


@st.composite
def clouds(draw, max_n=40):
    """``(points, meta)``: a layout, a size, a scale and shift, and a kind of damage."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    layout = draw(st.sampled_from(LAYOUTS))
    n = draw(st.integers(1, max_n))
    scale = draw(st.one_of(st.just(0.0), st.floats(-300, 300)))
    shift = draw(st.one_of(st.just(0.0), st.floats(1e-3, 1e12)))
    how = draw(st.sampled_from([d for d, _ in DAMAGE] + ["none"] * 12))
    pts = make_points(rng, layout, n) * 10.0**scale + shift
    meta = {"seed": seed, "layout": layout, "scale_exp": scale, "shift": shift, "damage": how}
    return rng, pts, meta


def finish(rng, pts, meta, kind, **extra):
    case = dict(meta, kind=kind, opts=extra.pop("opts", {}), **extra)
    case["points"] = damage(rng, pts, meta["damage"])
    return case


@PROFILE
@given(clouds(), st.sampled_from(["raise", "merge"]))
def test_delaunay_is_valid_or_refused_clearly(worker, cloud, duplicates):
    rng, pts, meta = cloud
    run(worker, finish(rng, pts, meta, "delaunay", opts={"duplicates": duplicates}))


@PROFILE
@given(clouds(max_n=30), st.sampled_from(BOX_STYLES))
def test_voronoi_box_is_valid_or_refused_clearly(worker, cloud, style):
    rng, pts, meta = cloud
    box = make_box(rng, pts, style)
    run(worker, finish(rng, pts, meta, "voronoi-box", opts={"box": box}))


@PROFILE
@given(clouds(max_n=30), st.sampled_from(["loose", "unit", "elongated", "extreme", "tight"]))
def test_voronoi_periodic_is_valid_or_refused_clearly(worker, cloud, style):
    rng, pts, meta = cloud
    box = make_box(rng, pts, style)
    x0, y0, x1, y1 = box
    if x1 > x0 and y1 > y0 and np.isfinite(pts).all():
        pts = np.column_stack(
            [x0 + np.mod(pts[:, 0] - x0, x1 - x0), y0 + np.mod(pts[:, 1] - y0, y1 - y0)]
        )
        pts = np.minimum(pts, np.nextafter([x1, y1], -np.inf))
    run(worker, finish(rng, pts, meta, "voronoi-periodic", opts={"box": box}))


@PROFILE
@given(
    clouds(),
    st.sampled_from([1, 2, 3, 7, 50, 10**6]),
    st.floats(-3, 1),
    st.sampled_from([1, 2, 16, 10**6]),
    st.floats(-300, 300),
)
def test_kdtree_matches_brute_force(worker, cloud, k, log_r, leafsize, far):
    rng, pts, meta = cloud
    q = make_points(rng, "uniform", 8) * 10.0 ** meta["scale_exp"] + meta["shift"]
    q[0] = q[0] * 10.0**far
    opts = {
        "k": k,
        "queries": q,
        "r": float(10.0 ** (meta["scale_exp"] + log_r)),
        "leafsize": leafsize,
    }
    run(worker, finish(rng, pts, meta, "kdtree", opts=opts))


@PROFILE
@given(clouds(), st.sampled_from([1, 2, 6, 12]))
def test_local_h_matches_brute_force(worker, cloud, k):
    rng, pts, meta = cloud
    run(worker, finish(rng, pts, meta, "local_h", opts={"k": k}))


OPS = (
    [("laplacian", m) for m in LAPLACIANS]
    + [("gradient", m) for m in GRADIENTS]
    + [("divergence", m) for m in DIVERGENCES]
)


@settings(PROFILE, max_examples=60)
@given(
    clouds(max_n=50),
    st.sampled_from(OPS),
    st.booleans(),
    st.sampled_from([None, "h", "eta"]),
    st.floats(-310, 310),
    st.sampled_from([None, "periodic"]),
)
def test_operators_are_finite_or_refused_clearly(worker, cloud, op, masked, param, p10, closure):
    rng, pts, meta = cloud
    which, method = op
    opts = {}
    if param is not None and method.startswith("sph"):
        opts[param] = float(10.0**p10)
    if closure and method in ("voronoi", "voronoi-divgrad", "covolume"):
        opts["closure"] = closure
        opts["box"] = make_box(rng, pts, "loose")
    if masked and which == "laplacian" and np.ndim(pts) == 2:
        opts["boundary"] = rng.random(len(pts)) < 0.3
    run(worker, finish(rng, pts, meta, "op", op=which, method=method, opts=opts))
