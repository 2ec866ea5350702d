"""Max-ent defaults, failure explanations, re-solves of ill-conditioned nodes, the SME
error indicator and the Rust SME-Galerkin assembly.

Oracles: scipy's convex hull (Qhull), the scipy sparse product the Galerkin operator
used to be formed with, the Taylor bound of the Laplacian error, and the fixed-gap
solve (the document's method) for the rows the retries must leave alone.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import ConvexHull

from partdiff import _core, layouts
from partdiff.convergence import error_metrics
from partdiff.operators import maxent as me
from partdiff.operators.maxent import (
    DEFAULTS,
    STATUS_NAMES,
    maxent_gradient,
    maxent_laplacian,
    shape_functions,
    solved,
)

ConvergenceError = _core.ConvergenceError


def test_defaults_and_status_names_are_read_from_rust():
    assert DEFAULTS == dict(_core._maxent_defaults())
    assert DEFAULTS["gap"] == "adaptive" and DEFAULTS["kappa_max"] == 50.0
    for fn in (shape_functions, maxent_laplacian, maxent_gradient):
        params = inspect.signature(fn).parameters
        for key in ("g_star", "gamma", "cutoff", "tol", "max_iter", "gap", "max_gap_halvings",
                    "kappa_max"):
            assert params[key].default == DEFAULTS[key], (fn.__name__, key)
    table = _core._maxent_status_table()
    assert [row[0] for row in table] == list(range(len(table)))
    assert STATUS_NAMES == {code: name for code, name, _, _ in table}
    assert STATUS_NAMES[4] == "re-solved: ill-conditioned"
    np.testing.assert_array_equal(solved(np.arange(6)), [1, 0, 0, 0, 1, 1])
    assert me.ILL_CONDITIONED == 5 and STATUS_NAMES[5] == "ill-conditioned"


@pytest.mark.parametrize("method", ["sme", "lme"])
def test_a_plain_cloud_fails_exactly_on_its_convex_hull(method):
    # no ring: accepting every solution (kappa_max=inf), the only nodes without shape
    # functions are the vertices of the convex hull, and the error says so
    pts = np.random.default_rng(21).random((400, 2))
    hull = np.sort(ConvexHull(pts).vertices)
    with pytest.raises(ConvergenceError) as info:
        maxent_laplacian(pts, method=method, kappa_max=np.inf)
    e = info.value
    np.testing.assert_array_equal(np.sort(e.nodes), hull)
    assert "on the convex hull of the cloud" in str(e)
    assert "gap='adaptive'" not in str(e)
    sf = shape_functions(pts, method=method, derivatives=0, on_failure="drop", kappa_max=np.inf)
    np.testing.assert_array_equal(sf.failed, hull)
    np.testing.assert_array_equal(np.flatnonzero(sf.on_hull), hull)


def test_the_advice_in_the_error_works():
    pts = np.random.default_rng(22).random((400, 2))
    hull = set(ConvexHull(pts).vertices.tolist())
    # the document's fixed gap fails next to the hull and advises the adaptive gap
    with pytest.raises(ConvergenceError, match="pass gap='adaptive'") as info:
        maxent_laplacian(pts, gap="fixed")
    fixed = set(info.value.nodes.tolist())
    assert len(fixed - hull) > 20
    # the defaults fail exactly on the hull, advise leaving those rows out, and the
    # advice works: every other node has a row (ill-conditioned ones flagged, status 5)
    import partdiff as pdf

    layer = set(pdf.Particles(pts).boundary_layer.tolist())
    with pytest.raises(ConvergenceError, match="out with boundary= or at=") as info:
        maxent_laplacian(pts, kappa_max=DEFAULTS["kappa_max"])
    nodes = set(info.value.nodes.tolist())
    assert hull <= nodes <= layer  # the hull, and a few within the boundary layer
    assert np.all(info.value.status == 2)
    inside = np.setdiff1d(np.arange(len(pts)), sorted(nodes))
    L = maxent_laplacian(pts, at=inside)
    assert L.failed.size == 0 and np.all(solved(L.status))
    x, y = pts.T
    np.testing.assert_allclose(L @ (x * x + y * y), 4.0, atol=1e-8)
    # the public default (boundary layer left out) raises nowhere
    _, info = pdf.laplacian(pts, "sme", return_info=True)
    assert info.failed.size == 0 and info.evaluated.size > 250
    assert np.all(solved(info.status))
    # too few neighbours for a small cutoff: a larger cutoff helps
    with pytest.raises(ConvergenceError, match="pass a larger cutoff") as info:
        maxent_laplacian(pts, cutoff=0.9, gap="fixed")
    inner = np.array(sorted(set(info.value.nodes.tolist()) - hull - fixed))
    assert inner.size > 0
    L = maxent_laplacian(pts, at=inner, gap="fixed")
    assert L.failed.size == 0


def test_kappa_bounds_the_laplacian_error():
    # |L f - lap f| <= M3 h kappa / 6 for f = sin(w x + 0.3 w y), M3 = |w (1, 0.3)|^3
    cloud = layouts.layout("random", 900, 2, seed=5)
    pts = cloud.points
    w = 6.0
    f = np.sin(w * (pts[:, 0] + 0.3 * pts[:, 1]))
    m3 = (w * np.hypot(1.0, 0.3)) ** 3
    L = maxent_laplacian(pts, boundary=cloud.boundary, on_failure="drop")
    h = shape_functions(pts, at=L.at, derivatives=0, gap="fixed", on_failure="drop").h
    ok = solved(L.status)
    exact = -(w**2) * (1 + 0.09) * f[L.at]
    err = np.abs((L @ f)[L.at] - exact)
    certified = ok & (L.status != 5)
    assert np.all(L.kappa[certified] <= DEFAULTS["kappa_max"])
    assert np.all(L.kappa[ok & ~certified] > DEFAULTS["kappa_max"])
    assert np.all(err[ok] <= m3 * h[ok] * L.kappa[ok] / 6 * (1 + 1e-9) + 1e-9)


def test_ill_conditioned_nodes_are_re_solved_and_the_others_left_alone():
    cloud = layouts.layout("random", 1600, 2, seed=6)
    pts, b = cloud.points, cloud.boundary
    fixed = maxent_laplacian(pts, boundary=b, on_failure="drop", gap="fixed")
    new = maxent_laplacian(pts, boundary=b, on_failure="drop")
    kmax = DEFAULTS["kappa_max"]
    well = (fixed.status == 0) & (fixed.kappa <= kmax)
    rows = fixed.at[well]
    assert np.all(new.status[well] == 0)
    assert (fixed[rows] != new[rows]).nnz == 0  # bit-identical rows
    re = new.status == 4
    assert re.sum() > 5
    assert np.all(fixed.status[re] == 0) and np.all(fixed.kappa[re] > kmax)
    assert np.all(new.kappa[re] <= kmax)
    # re-solved rows still reproduce quadratics
    x, y = pts.T
    np.testing.assert_allclose((new @ (x * x + y * y))[new.at[re]], 4.0, atol=1e-8)
    # those still above the bound keep the row of their smallest kappa, flagged: it
    # reproduces quadratics, and its kappa is no larger than the first solve's
    left = new.status == 5
    assert left.sum() > 0
    assert np.all(np.diff(new.indptr)[new.at[left]] > 0)
    assert np.all(new.kappa[left] > kmax)
    np.testing.assert_allclose((new @ (x * x + y * y))[new.at[left]], 4.0, atol=1e-6)
    first = left & (fixed.status == 0)
    assert np.all(new.kappa[first] <= fixed.kappa[first])


def _outlier_metrics(n, seed, **kw):
    cloud = layouts.layout("random", n, 2, seed=seed)
    fn = layouts.test_function("cos2d")
    pts = cloud.points
    L = maxent_laplacian(pts, boundary=cloud.boundary, on_failure="drop", **kw)
    ev = cloud.interior.copy()
    out = me.left_out(L)  # failed and flagged ill-conditioned rows, as the studies do
    ev[out] = False
    m = error_metrics((L @ fn.value(pts))[ev], fn.laplacian(pts)[ev], cloud.deep[ev])
    return m, out.size


@pytest.mark.slow
def test_no_sme_outliers_at_25600_particles():
    # the study's metrics (errors relative to rms(exact), ring rows empty, failed dropped)
    for seed in (0, 1, 2):
        new, dropped = _outlier_metrics(25_600, seed)
        old, failed = _outlier_metrics(25_600, seed, gap="fixed")
        assert old["max"] > 200 * old["med"], "the fixed gap has outliers"
        assert new["max"] <= 30 * new["med"], (seed, new)
        assert abs(new["med"] / old["med"] - 1) <= 0.1, (seed, new, old)
        assert new["p99"] <= 1.1 * old["p99"], (seed, new, old)
        # no gaming by dropping: barely more nodes left out than the fixed gap fails
        assert dropped <= 1.3 * failed, (seed, dropped, failed)


def _scipy_galerkin(pts, w, **opts):
    """The SME-Galerkin operator as formed before with scipy: K = -sum_i G_i^T W G_i."""
    q = shape_functions(pts, derivatives=1, on_failure="drop", **opts)
    ok = solved(q.status)
    wq = sp.diags_array(np.where(ok, w, 0.0))
    stiff = -sum(g.T @ wq @ g for g in q.gradient)
    mass = q.values.T @ np.where(ok, w, 0.0)
    return sp.csr_array(stiff), mass


@pytest.mark.parametrize("seed", [31, 32])
def test_sme_galerkin_in_rust_equals_the_scipy_product(seed):
    pts = layouts.layout("random", 400, 2, seed=seed).points
    w = me._pu_weights(pts)
    L = maxent_laplacian(pts, method="sme-galerkin", on_failure="drop")
    K, m = _scipy_galerkin(pts, w)
    scale = abs(K).max()
    assert abs(L.stiffness - K).max() <= 1e-13 * scale
    np.testing.assert_allclose(L.mass, m, rtol=1e-13, atol=1e-16)
    assert (L.stiffness != L.stiffness.T).nnz == 0  # exact symmetry, no averaging
    good = m > 0
    ref = sp.diags_array(np.where(good, 1.0 / np.where(good, m, 1.0), 0.0)) @ K
    assert abs(L - ref).max() <= 1e-13 * abs(ref).max()
    # explicit weights and rows
    w2 = np.linspace(0.5, 1.5, len(pts))
    L2 = maxent_laplacian(pts, method="sme-galerkin", weights=w2, at=np.arange(10),
                          on_failure="drop")
    K2, m2 = _scipy_galerkin(pts, w2)
    assert L2.shape == (10, len(pts))
    ref2 = sp.diags_array(1.0 / m2[:10]) @ sp.csr_array(K2)[:10]
    assert abs(L2 - ref2).max() <= 1e-13 * abs(ref2).max()


def test_sme_galerkin_zero_mass_rows_raise_with_nodes():
    # a particle far away from every other: nothing has it as a neighbour
    pts = np.vstack([np.random.default_rng(9).random((200, 2)), [[30.0, 30.0]]])
    with pytest.raises(ConvergenceError, match="no quadrature support") as info:
        maxent_laplacian(pts, method="sme-galerkin", at=np.arange(199, 201),
                         kappa_max=np.inf)
    assert 200 in info.value.nodes.tolist() and np.all(info.value.status == 2)


def test_one_dimensional_clouds_and_bad_arguments():
    x = np.sort(np.random.default_rng(4).random(80))
    L = maxent_laplacian(x, at=np.arange(10, 70))
    np.testing.assert_allclose(L @ (x - 0.3) ** 2, 2.0, rtol=1e-9)
    # x[0] and x[-1] are the hull of a 1D cloud
    with pytest.raises(ConvergenceError, match="on the convex hull") as info:
        maxent_laplacian(x, at=[0, 40, 79], kappa_max=np.inf)
    np.testing.assert_array_equal(np.sort(info.value.nodes), [0, 79])
    with pytest.raises(ValueError, match="kappa_max"):
        maxent_laplacian(x, kappa_max=-1.0)
    with pytest.raises(ValueError, match="at"):
        maxent_laplacian(x, at=[-1])
    with pytest.raises(ValueError, match="g_star"):
        shape_functions(x, g_star=np.ones(3))


@pytest.mark.parametrize("method", ["sme", "lme"])
def test_public_defaults_solve_every_evaluated_row_of_plain_clouds(method):
    # laplacian(pts, method) on plain random clouds (no ring): the default rows (the
    # boundary layer left out) all have shape functions, which reproduce quadratics
    # (Laplacian) and linear and quadratic functions (gradient) to round-off
    import partdiff as pdf

    for seed in range(8):
        pts = np.random.default_rng(100 + seed).random((400, 2))
        x, y = pts.T
        L, info = pdf.laplacian(pts, method, return_info=True)
        ev = info.evaluated
        assert info.failed.size == 0 and np.all(solved(info.status)), seed
        assert ev.size + info.boundary.size == len(pts)
        lap = 4.0 if method == "sme" else None
        if lap is not None:
            np.testing.assert_allclose((L @ (x * x + y * y))[ev], lap, atol=1e-8)
            np.testing.assert_allclose((L @ (x * y - 3 * x + y))[ev], 0.0, atol=1e-8)
        (gx, gy), ginfo = pdf.gradient(pts, method, return_info=True)
        assert ginfo.failed.size == 0
        np.testing.assert_allclose((gx @ (2 * x - y))[ev], 2.0, atol=1e-9)
        np.testing.assert_allclose((gy @ (2 * x - y))[ev], -1.0, atol=1e-9)
        if method == "sme":
            np.testing.assert_allclose((gx @ (x * x))[ev], 2 * x[ev], atol=1e-8)
            np.testing.assert_allclose((gy @ (x * y))[ev], x[ev], atol=1e-8)
        # every row outside the boundary layer is evaluated: no interior node fails
        assert set(info.boundary.tolist()) == set(pdf.Particles(pts).boundary_layer.tolist())
        # the record survives arithmetic: it is the OperatorInfo, not matrix attributes
        M = (2 * L).copy()
        assert not hasattr(M, "failed")
        np.testing.assert_array_equal(info.status, L.status)


def test_a_particles_object_is_reused_and_gives_the_same_operator():
    import partdiff as pdf

    pts = np.random.default_rng(5).random((500, 2))
    P = pdf.Particles(pts)
    L1 = pdf.laplacian(pts, "sme")
    L2 = pdf.laplacian(P, "sme")
    L3 = pdf.laplacian(P, "sme")  # the set's kd-tree, spacing and lists reused
    assert (L1 != L2).nnz == 0 and (L2 != L3).nnz == 0
    sf = shape_functions(P, at=[10, 20], derivatives=2)
    sf2 = shape_functions(pts, at=[10, 20], derivatives=2)
    assert (sf.values != sf2.values).nnz == 0
    with pytest.raises(ValueError, match="closure"):
        maxent_laplacian(pdf.Particles(pts, closure="box", box=(0, 0, 1, 1)))


def test_left_out_lists_failed_and_flagged_rows():
    cloud = layouts.layout("random", 1600, 2, seed=6)
    L = maxent_laplacian(cloud.points, boundary=cloud.boundary, on_failure="drop")
    out = me.left_out(L)
    expect = np.union1d(L.failed, L.at[L.status == 5])
    np.testing.assert_array_equal(out, expect)
    assert out.size < 0.02 * len(L.at)
    with pytest.raises(TypeError, match="max-ent operator"):
        me.left_out(sp.eye_array(3, format="csr"))
