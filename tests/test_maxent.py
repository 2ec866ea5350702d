"""Max-ent (LME, SME) shape functions through the Python API.

Oracles: exact polynomial reproduction, an independent scipy minimisation of
log Z (and finite differences of it), the Kronecker-delta limit of LME, and
brute-force h.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
import scipy.sparse as sp
from scipy.spatial import cKDTree

from partdiff import _core
from partdiff.operators.maxent import maxent_gradient, maxent_laplacian, shape_functions

ConvergenceError = _core.ConvergenceError


def cloud_2d(n, seed):
    """Random points in the open unit square plus a boundary ring (spacing ~ 1/sqrt(n))."""
    rng = np.random.default_rng(seed)
    m = round(np.sqrt(n))
    t = np.arange(m) / m
    ring = np.concatenate(
        [np.c_[t, 0 * t], np.c_[0 * t + 1, t], np.c_[1 - t, 0 * t + 1], np.c_[0 * t, 1 - t]]
    )
    return np.vstack([rng.random((n, 2)), ring])


def deep(points, margin):
    return np.flatnonzero(np.all((points >= margin) & (points <= 1 - margin), axis=1))


# ---------------------------------------------------------------- independent oracle
def oracle_sme(points, xq, h, nbr, g_star):
    """Minimise log Z with scipy (trust-region Newton), features scaled by h."""
    y = (points[nbr] - xq) / h
    d = points.shape[1]
    quad = [(k, l) for k in range(d) for l in range(k, d)]
    phi = np.column_stack(
        [y] + [y[:, k] * y[:, l] - (g_star if k == l else 0.0) for k, l in quad]
    )

    def fun(th):
        f = phi @ th
        m = f.max()
        e = np.exp(f - m)
        s = e / e.sum()
        return m + np.log(e.sum()), phi.T @ s

    def hess(th):
        f = phi @ th
        s = np.exp(f - f.max())
        s /= s.sum()
        mean = phi.T @ s
        return (phi * s[:, None]).T @ phi - np.outer(mean, mean)

    res = scipy.optimize.minimize(
        fun, np.zeros(phi.shape[1]), jac=True, hess=hess, method="trust-exact",
        options={"gtol": 1e-14, "maxiter": 500},
    )
    th = res.x
    for _ in range(5):  # polish: plain Newton steps in numpy
        th = th - np.linalg.solve(hess(th), fun(th)[1])
    assert np.max(np.abs(fun(th)[1])) < 1e-13, "oracle did not converge"
    f = phi @ th
    s = np.exp(f - f.max())
    return s / s.sum()


def test_sme_values_match_an_independent_scipy_minimisation():
    pts = cloud_2d(300, 11)
    h = cKDTree(pts).query(pts, k=7)[0][:, 6]
    nodes = deep(pts, 0.2)[:8]
    sf = shape_functions(pts, at=nodes, derivatives=0)
    for row, b in enumerate(nodes):
        nbr = np.sort(cKDTree(pts).query_ball_point(pts[b], 3 * h[b]))
        s = oracle_sme(pts, pts[b], h[b], nbr, 0.25)
        dense = sf.values[[row], :].toarray().ravel()
        np.testing.assert_allclose(dense[nbr], s, rtol=0, atol=1e-9)
        assert np.count_nonzero(dense) == nbr.size


def test_sme_gradient_matches_finite_differences_of_the_oracle():
    # FD of the *independent* solver at x_b ± delta, same neighbours, h and g
    pts = cloud_2d(300, 12)
    h = cKDTree(pts).query(pts, k=7)[0][:, 6]
    b = int(deep(pts, 0.25)[0])
    nbr = np.sort(cKDTree(pts).query_ball_point(pts[b], 3 * h[b]))
    sf = shape_functions(pts, at=[b], derivatives=1)
    delta = 1e-4 * h[b]
    for i in range(2):
        e = np.zeros(2)
        e[i] = delta
        fd = (oracle_sme(pts, pts[b] + e, h[b], nbr, 0.25)
              - oracle_sme(pts, pts[b] - e, h[b], nbr, 0.25)) / (2 * delta)
        g = sf.gradient[i][[0], :].toarray().ravel()[nbr]
        assert np.max(np.abs(fd - g)) <= 1e-5 * np.max(np.abs(g))


# ---------------------------------------------------------------- consistency
@pytest.mark.parametrize("seed", [1, 2])
def test_sme_2d_consistency_at_interior_particles(seed):
    pts = cloud_2d(400, seed)
    inner = deep(pts, 0.15)
    sf = shape_functions(pts, at=inner, gap="adaptive")
    assert np.all(sf.status == 0)
    x, y = pts[:, 0], pts[:, 1]
    xb, yb = x[inner], y[inner]
    s = sf.values
    h = sf.h
    one = np.ones(len(pts))
    np.testing.assert_allclose(s @ one, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose((s @ x - xb) / h, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose((s @ y - yb) / h, 0.0, rtol=0, atol=1e-12)
    # second moments equal the gap used at each node: g = g_hat * h^2
    m2 = np.stack(
        [s @ (x * x), s @ (x * y), s @ (y * y)], axis=1
    ) - np.stack([xb * xb, xb * yb, yb * yb], axis=1)
    g = sf.gap
    np.testing.assert_allclose(m2[:, 0] / h**2, g[:, 0, 0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(m2[:, 1] / h**2, g[:, 0, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(m2[:, 2] / h**2, g[:, 1, 1], rtol=0, atol=1e-11)
    gx, gy = sf.gradient
    for gi, e in ((gx, (1, 0)), (gy, (0, 1))):
        np.testing.assert_allclose((gi @ one) * h, 0.0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(gi @ x, e[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(gi @ y, e[1], rtol=0, atol=1e-9)
    hxx, hxy, hyx, hyy = sf.hessian
    assert (hxy != hyx).nnz == 0
    lap = hxx + hyy
    for f, exact in ((x * x, 2.0), (x * y, 0.0), (y * y, 2.0), (x, 0.0), (one, 0.0)):
        np.testing.assert_allclose(lap @ f, exact, rtol=0, atol=2e-9)
    np.testing.assert_allclose(hxy @ (x * y), 1.0, rtol=0, atol=1e-9)
    L = maxent_laplacian(pts, at=inner, gap="adaptive")
    assert isinstance(L, sp.csr_array)
    np.testing.assert_allclose(L.toarray(), lap.toarray(), rtol=0, atol=1e-9 * abs(lap).max())
    assert L.failed.size == 0


def test_sme_1d_reproduces_quadratics():
    rng = np.random.default_rng(3)
    x = np.concatenate([[0.0, 1.0], rng.random(60)])
    inner = np.flatnonzero((x > 0.1) & (x < 0.9))
    L = maxent_laplacian(x, at=inner, gap="adaptive")
    (g,) = maxent_gradient(x, at=inner, gap="adaptive")
    xb = x[inner]
    np.testing.assert_allclose(L @ (x - 0.5) ** 2, 2.0, rtol=1e-9)
    np.testing.assert_allclose(L @ x, 0.0, atol=1e-8)
    np.testing.assert_allclose(g @ (x - 0.5) ** 2, 2 * (xb - 0.5), rtol=0, atol=1e-9)


def test_lme_is_first_order_and_tends_to_kronecker_delta():
    pts = cloud_2d(200, 4)
    inner = deep(pts, 0.2)
    sf = shape_functions(pts, at=inner, method="lme", derivatives=1)
    assert np.all(sf.status == 0)
    x = pts[:, 0]
    np.testing.assert_allclose(sf.values @ x, x[inner], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sf.gradient[0] @ x, 1.0, rtol=0, atol=1e-9)
    # LME is not second-order: its Laplacian of x^2 is not 2
    lap = maxent_laplacian(pts, method="lme", at=inner)
    assert np.max(np.abs(lap @ (x * x) - 2.0)) > 0.1
    # gamma -> infinity: the shape functions become the FEM ones, delta_ab at nodes.
    # On a perturbed lattice (nearest neighbour >= 0.8 spacing ~ 0.55 h) the limit is
    # reached quickly.
    rng = np.random.default_rng(14)
    g = (np.arange(16) + 0.5) / 16
    lat = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    lat = lat + rng.uniform(-0.05, 0.05, lat.shape) / 16
    inner = deep(lat, 0.2)
    prev = 1.0
    for gamma in (4.0, 16.0, 64.0):
        sf = shape_functions(lat, at=inner, method="lme", gamma=gamma, derivatives=0)
        own = sf.values[np.arange(inner.size), inner]
        err = np.max(1.0 - own)
        assert err < prev
        prev = err
    assert prev < 1e-6


# ---------------------------------------------------------------- failures
def test_too_few_neighbours_raises_with_nodes():
    pts = cloud_2d(100, 5)
    with pytest.raises(ConvergenceError) as info:
        shape_functions(pts, cutoff=0.9)
    e = info.value
    assert isinstance(e, RuntimeError)
    # with 0.9 h most nodes have < 6 neighbours; the rest cannot surround their point
    assert e.nodes.size > 0 and np.all((e.status == 1) | (e.status == 2))
    assert np.any(e.status == 1)
    assert "too few neighbours" in str(e)
    sf = shape_functions(pts, cutoff=0.9, on_failure="drop")
    np.testing.assert_array_equal(sf.failed, e.nodes)
    assert np.all(np.diff(sf.values.indptr)[sf.failed] == 0)
    ok = np.flatnonzero(sf.status == 0)
    np.testing.assert_allclose(sf.values[ok] @ np.ones(len(pts)), 1.0, atol=1e-12)


def test_gap_too_large_is_infeasible():
    pts = cloud_2d(100, 6)
    inner = deep(pts, 0.3)
    with pytest.raises(ConvergenceError, match="infeasible") as info:
        maxent_laplacian(pts, at=inner, g_star=20.0)
    np.testing.assert_array_equal(np.sort(info.value.nodes), np.sort(inner))
    L = maxent_laplacian(pts, at=inner, g_star=20.0, on_failure="drop")
    assert L.nnz == 0 and np.all(L.status == 2)
    np.testing.assert_array_equal(L.failed, inner)


def test_boundary_nodes_fail_with_fixed_gap_and_are_rescued_by_adaptive():
    pts = cloud_2d(400, 7)
    n_random = 400
    sf = shape_functions(pts, at=np.arange(n_random), derivatives=0, on_failure="drop")
    assert sf.failed.size > 0
    with pytest.raises(ConvergenceError) as info:
        shape_functions(pts, at=np.arange(n_random), derivatives=0)
    np.testing.assert_array_equal(info.value.nodes, sf.failed)
    sa = shape_functions(pts, at=np.arange(n_random), derivatives=0, gap="adaptive")
    assert np.all(sa.status == 0)
    assert sa.num_adapted == sf.failed.size
    assert np.all(sa.gap_scale[sf.failed] < 1)
    kept = sf.status == 0
    np.testing.assert_array_equal(sa.gap_scale[kept], 1.0)


# ---------------------------------------------------------------- input validation
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "fem"}, "method"),
        ({"on_failure": "ignore"}, "on_failure"),
        ({"gap": "shrink"}, "gap"),
        ({"g_star": -1.0}, "g_star"),
        ({"g_star": [[0.2, 0.1], [0.0, 0.2]]}, "symmetric"),
        ({"g_star": [[0.2, 0.0, 0], [0.0, 0.2, 0]]}, "g_star"),
        ({"gamma": np.nan}, "gamma"),
        ({"cutoff": 0.0}, "cutoff"),
        ({"derivatives": 3}, "derivatives"),
        ({"at": [0, 10_000]}, "at"),
        ({"at": [0.5]}, "at"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    pts = cloud_2d(50, 8)
    with pytest.raises(ValueError, match=match):
        shape_functions(pts, **kwargs)


def test_bad_points_raise_value_error():
    with pytest.raises(ValueError, match="non-finite"):
        shape_functions([[0.0, 0.0], [np.nan, 1.0]] + [[i, i * i] for i in range(8)])
    with pytest.raises(ValueError, match="shape"):
        shape_functions(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="at least 7"):
        shape_functions(np.random.default_rng(0).random((5, 2)))
    pts = cloud_2d(50, 9)
    seven = np.vstack([pts, np.repeat(pts[[20]], 7, axis=0)])
    with pytest.raises(ValueError, match="coincident"):
        shape_functions(seven)


def test_coincident_pair_shares_its_weight_equally():
    pts = cloud_2d(300, 9)
    b = int(deep(pts, 0.3)[0])
    dup = np.vstack([pts, pts[[b]]])
    sf = shape_functions(dup, at=[b], derivatives=1, gap="adaptive")
    row = sf.values.toarray()[0]
    assert row[b] == pytest.approx(row[-1], rel=1e-12)
    gx = sf.gradient[0].toarray()[0]
    assert gx[b] == pytest.approx(gx[-1], rel=1e-9)
    np.testing.assert_allclose(sf.gradient[0] @ dup[:, 0], 1.0, atol=1e-9)


def test_anisotropic_gap_tensor_is_reproduced():
    pts = cloud_2d(300, 10)
    inner = deep(pts, 0.2)
    g = np.array([[0.3, 0.05], [0.05, 0.2]])
    sf = shape_functions(pts, at=inner, g_star=g, derivatives=0, gap="adaptive")
    ok = sf.gap_scale == 1
    assert ok.sum() > 0.9 * inner.size
    x, y = pts[:, 0], pts[:, 1]
    xb, yb = x[inner], y[inner]
    mxy = (sf.values @ (x * y) - xb * yb) / sf.h**2
    np.testing.assert_allclose(mxy[ok], 0.05, atol=1e-11)
    np.testing.assert_allclose(sf.gap[ok], np.broadcast_to(g, (ok.sum(), 2, 2)), atol=0)


def test_h_1d_rule_matches_brute_force():
    rng = np.random.default_rng(13)
    x = rng.random(50)
    xs = np.sort(x)
    gaps = np.diff(xs)
    left = np.r_[0.0, gaps]
    right = np.r_[gaps, 0.0]
    expect = np.empty_like(x)
    expect[np.argsort(x)] = np.maximum(left, right)
    np.testing.assert_array_equal(_core._h_1d_rule(x), expect)
    with pytest.raises(ValueError):
        _core._h_1d_rule(np.array([1.0]))


def test_boundary_rows_are_left_empty_and_the_operator_is_square():
    pts = cloud_2d(300, 15)
    boundary = np.zeros(len(pts), dtype=bool)
    boundary[300:] = True
    L = maxent_laplacian(pts, boundary=boundary, gap="adaptive")
    assert L.shape == (len(pts), len(pts))
    assert np.all(np.diff(L.indptr)[boundary] == 0)
    np.testing.assert_array_equal(L.at, np.arange(300))
    ref = maxent_laplacian(pts, at=np.arange(300), gap="adaptive")
    np.testing.assert_array_equal(L[:300].toarray(), ref.toarray())
    x, y = pts.T
    np.testing.assert_allclose((L @ (x * x + y * y))[:300], 4.0, atol=4e-9)
    gx, gy = maxent_gradient(pts, boundary=np.arange(300, len(pts)), gap="adaptive")
    assert gx.shape == (len(pts), len(pts))
    np.testing.assert_allclose((gy @ y)[:300], 1.0, atol=1e-9)
    with pytest.raises(ValueError, match="either at or boundary"):
        maxent_laplacian(pts, at=[0], boundary=boundary)
    with pytest.raises(ValueError, match="closure"):
        maxent_laplacian(pts, closure="periodic")


def test_appendix_a_second_derivatives():
    """Appendix A's A.10, A.26 and A.27 against FD of log Z at a converged node.

    Variables as in the appendix: x_a = r_a - r, f_a = lam.x_a + mu:(x_a x_a^T - g),
    "d/dx_i" shifts every x_a by e_i. The corrected forms hold; the printed ones do not.
    """
    rng = np.random.default_rng(16)
    x = rng.normal(size=(30, 2))
    g = np.array([[0.3, 0.05], [0.05, 0.2]])

    def log_z(lam, mu, shift=0.0):
        y = x + shift
        f = y @ lam + np.einsum("ai,ij,aj->a", y, mu, y) - np.sum(mu * g)
        return f.max() + np.log(np.exp(f - f.max()).sum())

    def feats(y):
        return np.column_stack(
            [y, y[:, 0] ** 2 - g[0, 0], 2 * (y[:, 0] * y[:, 1] - g[0, 1]), y[:, 1] ** 2 - g[1, 1]]
        )

    th = np.zeros(5)
    for _ in range(60):
        p = feats(x)
        s = np.exp(p @ th - (p @ th).max())
        s /= s.sum()
        grad = p.T @ s
        th -= np.linalg.solve((p * s[:, None]).T @ p - np.outer(grad, grad), grad)
    assert np.max(np.abs(grad)) < 1e-13
    lam, mu = th[:2], np.array([[th[2], th[3]], [th[3], th[4]]])
    eps = 1e-4
    e = np.eye(2) * eps
    for i in range(2):
        fd1 = (log_z(lam, mu, e[i]) - log_z(lam, mu, -e[i])) / (2 * eps)
        assert fd1 == pytest.approx(lam[i], abs=1e-7)  # A.10
        for j in range(2):
            fd = (log_z(lam, mu, e[i] + e[j]) - log_z(lam, mu, e[i] - e[j])
                  - log_z(lam, mu, -e[i] + e[j]) + log_z(lam, mu, -e[i] - e[j])) / (4 * eps**2)
            base = 4 * mu[i] @ g @ mu[j]
            assert fd == pytest.approx(base + 2 * mu[i, j], abs=1e-6)  # A.27 corrected
            assert abs(fd - (base + 2 * g[i, j])) > 0.01  # A.27 as printed
    j4 = np.einsum("a,as,at,au,av->stuv", s, x, x, x, x)
    for st, uv in (((0, 0), (1, 1)), ((0, 0), (0, 0)), ((0, 1), (0, 1))):
        a, b = np.zeros((2, 2)), np.zeros((2, 2))
        a[st], b[uv] = eps, eps
        fd = (log_z(lam, mu + a + b) - log_z(lam, mu + a - b)
              - log_z(lam, mu - a + b) + log_z(lam, mu - a - b)) / (4 * eps**2)
        assert fd == pytest.approx(j4[st + uv] - g[st] * g[uv], abs=1e-6)  # A.26 corrected
        assert abs(fd - (j4[st + uv] - g[st] - g[uv])) > 0.01  # A.26 as printed


def test_sme_galerkin_is_symmetric_negative_semidefinite_and_annihilates_constants():
    pts = cloud_2d(300, 17)
    boundary = np.arange(300, len(pts))
    L = maxent_laplacian(pts, method="sme-galerkin", boundary=boundary, gap="adaptive")
    K = L.stiffness
    assert abs(K - K.T).max() == 0.0
    evals = np.linalg.eigvalsh(K.toarray())
    assert evals.max() <= 1e-12 * abs(evals).max()
    np.testing.assert_allclose(K @ np.ones(len(pts)), 0.0, atol=1e-10 * abs(K).max())
    assert np.all(np.diff(L.indptr)[boundary] == 0)
    # lumped masses of the interior particles are positive and the weights sum to the area
    assert np.all(L.mass[:300] > 0)
    from partdiff.operators.maxent import _pu_weights

    assert _pu_weights(pts).sum() == pytest.approx(1.0, rel=1e-12)
    with pytest.raises(ValueError, match="weights"):
        maxent_laplacian(pts, method="sme-galerkin", weights=np.ones(3))
    with pytest.raises(ValueError, match="only used"):
        maxent_laplacian(pts, weights=np.ones(len(pts)))


def test_pu_weights_1d_are_hat_integrals():
    from partdiff.operators.maxent import _pu_weights

    x = np.array([[0.5], [0.0], [0.25], [1.0]])
    np.testing.assert_array_equal(_pu_weights(x), [0.375, 0.125, 0.25, 0.25])


def test_adaptive_widens_the_neighbourhood_of_a_node_on_the_edge_of_a_cluster():
    # a dense 5x5 cluster (spacing 0.05) between the points of a unit lattice: its corner
    # particle is a vertex of the hull of its 3h neighbourhood (only cluster points)
    g = np.arange(21.0)
    lattice = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    c = 10.5 + 0.05 * (np.arange(5) - 2)
    cluster = np.stack(np.meshgrid(c, c), axis=-1).reshape(-1, 2)
    pts = np.vstack([lattice, cluster])
    corner = len(lattice)  # (10.4, 10.4)
    assert np.allclose(pts[corner], [10.4, 10.4])
    for method in ("sme", "lme"):
        sf = shape_functions(pts, at=[corner], method=method, on_failure="drop")
        assert sf.status[0] == 2, method
        sa = shape_functions(pts, at=[corner], method=method, gap="adaptive")
        assert sa.status[0] == 0 and sa.cutoff[0] > 3.0, method
        x = pts[:, 0]
        np.testing.assert_allclose(sa.values @ x, x[corner], atol=1e-11)
        np.testing.assert_allclose(sa.gradient[0] @ x, 1.0, atol=1e-9)
    L = maxent_laplacian(pts, at=[corner], gap="adaptive")
    np.testing.assert_allclose(L @ (pts[:, 1] - 10.4) ** 2, 2.0, rtol=1e-9)
    assert L.cutoff[0] > 3.0
