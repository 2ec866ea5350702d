"""FEM operators (partdiff.operators.fem): exact answers, an independent NumPy assembly as oracle,
scipy solves as oracles for the factorised operators, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.linalg import LinearOperator

from partdiff import GeometryError, layouts
from partdiff.diagnostics import (
    consistency_residuals,
    max_symmetric_eigenvalue,
    symmetry_defect,
)
from partdiff.operators import fem
from partdiff.operators.fem import (
    FemFullLaplacian,
    fem_divergence,
    fem_divgrad,
    fem_gradient,
    fem_gradient_matrices,
    fem_laplacian,
    fem_mass,
    fem_poisson,
    fem_stiffness,
)

SEED = 20240611


def random_nodes_1d(n, seed):
    """n random nodes in (0, 1), unsorted, with 0 and 1 inserted; boundary = the ends."""
    x = np.random.default_rng(seed).random(n)
    x = np.insert(x, n // 2, 0.0)
    x = np.append(x, 1.0)
    return x, (x == 0.0) | (x == 1.0)


@pytest.fixture(scope="module")
def cloud2d():
    c = layouts.layout("random", 300, 2, seed=SEED)
    return c, fem._triangulate(c.points)


def numpy_assembly(pts, tris):
    """Independent reference: per-triangle P1 matrices from the inverse Jacobian."""
    n = len(pts)
    p = pts[tris]
    jac = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # columns e1, e2
    area = 0.5 * np.linalg.det(jac)
    ref = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    grads = np.einsum("tij,kj->tki", np.linalg.inv(jac).transpose(0, 2, 1), ref)  # (t, 3, 2)
    rows = np.repeat(tris, 3, axis=1).ravel()
    cols = np.tile(tris, (1, 3)).ravel()
    k_loc = -area[:, None, None] * np.einsum("tai,tbi->tab", grads, grads)
    m_loc = area[:, None, None] * (np.ones((3, 3)) + np.eye(3)) / 12.0
    g_loc = [
        np.broadcast_to(area[:, None, None] / 3.0 * grads[:, None, :, i], (len(tris), 3, 3))
        for i in range(2)
    ]
    mk = lambda v: sp.csr_array((v.ravel(), (rows, cols)), shape=(n, n))
    return mk(k_loc), mk(m_loc), [mk(g) for g in g_loc], area


def extrapolation_matrix(pts, m, b):
    """W (boundary × interior): linear least-squares fit over the interior nodes within
    two mesh edges of each boundary node, evaluated there."""
    adj = (abs(m) > 0).astype(float)
    two = (adj @ adj).tocsr()
    ii = np.flatnonzero(~b)
    comp = -np.ones(len(pts), dtype=int)
    comp[ii] = np.arange(ii.size)
    rows, cols, vals = [], [], []
    for k, node in enumerate(np.flatnonzero(b)):
        near = two[[node]].indices
        near = near[~b[near]]
        x = np.column_stack([np.ones(near.size), pts[near] - pts[node]])
        rows += [k] * near.size
        cols += list(comp[near])
        vals += list(np.linalg.pinv(x)[0])
    return sp.csr_array((vals, (rows, cols)), shape=(int(b.sum()), ii.size))


# -- matrices -----------------------------------------------------------------------


def test_matrices_match_an_independent_numpy_assembly(cloud2d):
    c, tris = cloud2d
    k_ref, m_ref, g_ref, area = numpy_assembly(c.points, tris)
    scale = abs(k_ref).max()
    np.testing.assert_allclose(
        fem_stiffness(c.points, tris).toarray(), k_ref.toarray(), rtol=0, atol=1e-12 * scale
    )
    np.testing.assert_allclose(fem_mass(c.points, tris).toarray(), m_ref.toarray(), atol=1e-16)
    np.testing.assert_allclose(fem_mass(c.points, tris, lumped=True), m_ref.sum(axis=1), rtol=1e-13)
    for g, r in zip(fem_gradient_matrices(c.points, tris), g_ref, strict=True):
        np.testing.assert_allclose(g.toarray(), r.toarray(), atol=1e-14)
    # The default triangulation is the one used here.
    np.testing.assert_array_equal(
        fem_stiffness(c.points).toarray(), fem_stiffness(c.points, tris).toarray()
    )
    assert area.min() > 0


def test_stiffness_is_symmetric_negative_semidefinite_with_zero_row_sums(cloud2d):
    c, tris = cloud2d
    k = fem_stiffness(c.points, tris)
    assert symmetry_defect(k) == 0.0
    scale = abs(k).max()
    np.testing.assert_allclose(k.sum(axis=1), 0.0, atol=1e-12 * scale)
    # Delaunay: θ + θ' ≤ π on every interior edge, so its weight ½(cot θ + cot θ') ≥ 0.
    # Hull edges (between ring nodes) have one triangle and may be negative.
    off = (k - sp.diags_array(k.diagonal())).tocoo()
    inner_edge = ~(c.boundary[off.row] & c.boundary[off.col])
    assert off.data[inner_edge].min() >= -1e-12 * scale
    eig = np.linalg.eigvalsh(k.toarray())
    assert eig[-1] < 1e-10 * scale
    assert np.count_nonzero(np.abs(eig) < 1e-9 * scale) == 1  # kernel = constants
    assert max_symmetric_eigenvalue(k) < 1e-10 * scale


def test_1d_matrices_follow_the_document(cloud2d):
    x = np.array([0.5, 0.0, 1.0, 0.2])  # any order
    k = fem_stiffness(x).toarray()
    m = fem_mass(x).toarray()
    np.testing.assert_allclose(k[3, [1, 3, 0]], [1 / 0.2, -1 / 0.2 - 1 / 0.3, 1 / 0.3], rtol=1e-14)
    np.testing.assert_allclose(m[3, [1, 3, 0]], [0.2 / 6, 0.5 / 3, 0.3 / 6], rtol=1e-14)
    np.testing.assert_allclose(fem_mass(x, lumped=True), [0.4, 0.1, 0.25, 0.25], rtol=1e-14)


def test_lumped_mass_sums_to_the_domain_area(cloud2d):
    c, tris = cloud2d
    assert fem_mass(c.points, tris, lumped=True).sum() == pytest.approx(1.0, rel=1e-14)
    x, _ = random_nodes_1d(40, SEED)
    assert fem_mass(x, lumped=True).sum() == pytest.approx(1.0, rel=1e-14)
    # xᵀ m x = ∫ x² over the square (the interpolant of x is x).
    m = fem_mass(c.points, tris)
    px = c.points[:, 0]
    assert px @ (m @ px) == pytest.approx(1.0 / 3.0, rel=1e-13)


# -- Laplacians ---------------------------------------------------------------------


def test_1d_lumped_laplacian_exact_on_quadratics_for_any_node_set():
    x, b = random_nodes_1d(80, SEED + 1)
    L = fem_laplacian(x, boundary=b)
    f = 0.3 - 2.0 * x + 1.75 * x**2
    g = L @ f
    np.testing.assert_allclose(g[~b], 3.5, atol=1e-6)
    assert np.all(g[b] == 0.0)
    r = consistency_residuals(L, x, rows=~b)
    assert set(r) == {"1", "x", "x2"} and max(r.values()) < 1e-6
    # Not exact on a cubic (second order only, on uneven spacing).
    assert np.abs((L @ x**3 - 6 * x)[~b]).max() > 1e-3


def test_1d_full_laplacian_rules():
    x, b = random_nodes_1d(50, SEED + 2)
    cubic, g_cubic = x**3 - x, 6 * x
    L = fem_laplacian(x, variant="full", boundary=b, boundary_rule="exclude")
    assert isinstance(L, FemFullLaplacian) and isinstance(L, LinearOperator)
    # Exclude rule + exact boundary Laplacian: exact on cubics.
    g = L.apply(cubic, g_boundary=g_cubic[b])
    np.testing.assert_allclose(g[~b], g_cubic[~b], atol=1e-8)
    np.testing.assert_array_equal(L.apply(cubic, g_boundary=g_cubic), g)  # full-length form
    # Lump rule: exact on quadratics without boundary data, not on cubics.
    Ll = fem_laplacian(x, variant="full", boundary=b, boundary_rule="lump")
    np.testing.assert_allclose((Ll @ x**2)[~b], 2.0, atol=1e-8)
    assert np.abs((Ll @ cubic - g_cubic)[~b]).max() > 1e-3
    # Extrapolate rule (the default): exact on cubics without boundary data.
    Le = fem_laplacian(x, variant="full", boundary=b)
    assert Le.boundary_rule == "extrapolate"
    np.testing.assert_allclose((Le @ cubic)[~b], g_cubic[~b], atol=1e-8)
    with pytest.raises(ValueError, match="Exclude"):
        Ll.apply(cubic, g_boundary=g_cubic[b])


def test_full_laplacian_matches_scipy_solves(cloud2d):
    c, tris = cloud2d
    pts, b = c.points, c.boundary
    f = np.sin(3 * pts[:, 0]) * np.cos(2 * pts[:, 1])
    k, m = fem_stiffness(pts, tris), fem_mass(pts, tris)
    ii = np.flatnonzero(~b)
    bb = np.flatnonzero(b)
    gb = pts[bb, 0] - pts[bb, 1]
    L = fem_laplacian(pts, tris, variant="full", boundary=b, boundary_rule="exclude")
    assert L.boundary_rule == "exclude"
    np.testing.assert_array_equal(L.stiffness.toarray(), k.toarray())
    np.testing.assert_array_equal(L.mass.toarray(), m.toarray())
    m_ii = m[ii][:, ii].tocsc()
    m_ib = m[ii][:, bb]
    want = spla.spsolve(m_ii, (k @ f)[ii] - m_ib @ gb)
    np.testing.assert_allclose(L.apply(f, g_boundary=gb)[ii], want, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose((L @ f)[ii], spla.spsolve(m_ii, (k @ f)[ii]), rtol=1e-9, atol=1e-9)
    # Lump rule: m_IB moved to the diagonal.
    Ll = fem_laplacian(pts, tris, variant="full", boundary=b, boundary_rule="lump")
    a = (m_ii + sp.diags_array(np.asarray(m_ib.sum(axis=1)).ravel())).tocsc()
    np.testing.assert_allclose((Ll @ f)[ii], spla.spsolve(a, (k @ f)[ii]), rtol=1e-9, atol=1e-9)
    # Extrapolate rule vs an independent NumPy construction of W (pseudo-inverse fits).
    Le = fem_laplacian(pts, tris, variant="full", boundary=b)
    w = extrapolation_matrix(pts, m, b)
    a = (m_ii + m_ib @ w).tocsc()
    np.testing.assert_allclose((Le @ f)[ii], spla.spsolve(a, (k @ f)[ii]), rtol=1e-9, atol=1e-9)
    # Several right-hand sides at once, and no mask (m g = Λ f everywhere).
    F = np.column_stack([f, pts[:, 1] ** 2])
    np.testing.assert_allclose(L @ F, np.column_stack([L @ F[:, 0], L @ F[:, 1]]))
    L0 = fem_laplacian(pts, tris, variant="full")
    np.testing.assert_allclose(m @ (L0 @ f), k @ f, rtol=1e-9, atol=1e-9)


def test_2d_laplacians_vanish_on_linear_functions(cloud2d):
    c, tris = cloud2d
    pts, b = c.points, c.boundary
    f = 0.4 + 1.5 * pts[:, 0] - 2.5 * pts[:, 1]
    ops = [
        fem_laplacian(pts, tris, boundary=b),
        fem_laplacian(pts, tris, variant="full", boundary=b),
        fem_laplacian(pts, tris, variant="full", boundary=b, boundary_rule="lump"),
        fem_divgrad(pts, tris, boundary=b),
    ]
    for L in ops:
        g = L @ f
        assert np.abs(g).max() < 1e-9
        r = consistency_residuals(L, pts, rows=~b)
        assert max(r["1"], r["x"], r["y"]) < 1e-9
    # Quadratics are not reproduced on a random cloud (the 2D failure of §5.3.2).
    assert consistency_residuals(ops[0], pts, rows=~b)["x2"] > 0.1


def test_regular_grid_with_consistent_diagonals_is_the_five_point_stencil():
    c = layouts.layout("regular", 49, 2)  # 7x7 interior + ring: a 9x9 grid, h = 1/8
    k = np.round(c.points * 8).astype(int)
    order = np.lexsort((k[:, 0], k[:, 1])).reshape(9, 9)
    tris = grid_simplices(c.points)
    L = fem_laplacian(c.points, tris, boundary=c.boundary)
    r = consistency_residuals(L, c.points, rows=c.interior)
    assert max(r.values()) < 1e-9  # exact on 1, x, y, x², xy, y²
    # The default triangulation breaks the cocircular ties the same way in every cell.
    Ld = fem_laplacian(c.points, boundary=c.boundary)
    assert max(consistency_residuals(Ld, c.points, rows=c.interior).values()) < 1e-9
    assert fem._triangulate(c.points).shape == (2 * 8 * 8, 3)
    row = L[[order[4, 4]]].toarray().ravel()
    assert row[order[4, 4]] == pytest.approx(-4 * 64)
    for j in (order[3, 4], order[5, 4], order[4, 3], order[4, 5]):
        assert row[j] == pytest.approx(64)
    assert np.count_nonzero(np.abs(row) > 1e-9) == 5


# -- gradient, divergence, div∘grad --------------------------------------------------


def test_gradient_exact_on_linear_fields_everywhere(cloud2d):
    c, tris = cloud2d
    G = fem_gradient(c.points, tris)
    assert len(G) == 2
    f = 2.0 - 0.5 * c.points[:, 0] + 4.0 * c.points[:, 1]
    np.testing.assert_allclose(G[0] @ f, -0.5, atol=1e-11)
    np.testing.assert_allclose(G[1] @ f, 4.0, atol=1e-11)
    r = consistency_residuals(G, c.points, kind="gradient")
    assert max(r["1"], r["x"], r["y"]) < 1e-11
    Gb = fem_gradient(c.points, tris, boundary=c.boundary)
    assert all(np.all((g @ f)[c.boundary] == 0) for g in Gb)
    (g1,) = fem_gradient(np.array([0.9, 0.0, 0.4, 1.0, 0.15]))
    np.testing.assert_allclose(g1 @ (3.0 * np.array([0.9, 0.0, 0.4, 1.0, 0.15])), 3.0, rtol=1e-13)


def test_divergence_is_adjoint_and_equals_the_direct_form_inside(cloud2d):
    c, tris = cloud2d
    pts, b = c.points, c.boundary
    m0 = fem_mass(pts, tris, lumped=True)
    G = fem_gradient(pts, tris)
    D = fem_divergence(pts, tris)
    Gm = fem_gradient_matrices(pts, tris)
    p = np.cos(2 * pts[:, 0]) + pts[:, 1] ** 2
    v = np.column_stack([pts[:, 0] * pts[:, 1], np.sin(pts[:, 0] - pts[:, 1])])
    divv = D[0] @ v[:, 0] + D[1] @ v[:, 1]
    lhs = np.sum(m0 * p * divv)
    rhs = -np.sum(m0 * (v[:, 0] * (G[0] @ p) + v[:, 1] * (G[1] @ p)))
    assert lhs == pytest.approx(rhs, rel=1e-12)
    for i in range(2):
        np.testing.assert_allclose(
            D[i].toarray()[~b], (-Gm[i].T.toarray() / m0[:, None])[~b], atol=1e-12
        )
        np.testing.assert_allclose(
            D[i].toarray()[~b], (Gm[i].toarray() / m0[:, None])[~b], atol=1e-9
        )
    # Linear field: exact divergence at interior nodes.
    u = np.column_stack([2 * pts[:, 0] - pts[:, 1], 0.5 * pts[:, 0] + 3 * pts[:, 1]])
    np.testing.assert_allclose((D[0] @ u[:, 0] + D[1] @ u[:, 1])[~b], 5.0, atol=1e-9)


def test_divgrad_is_the_product_of_the_matrices(cloud2d):
    c, tris = cloud2d
    b = c.boundary
    G = fem_gradient(c.points, tris)
    D = fem_divergence(c.points, tris, boundary=b)
    want = (D[0] @ G[0] + D[1] @ G[1]).toarray()
    got = fem_divgrad(c.points, tris, boundary=b).toarray()
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * abs(want).max())
    assert np.all(got[b] == 0)
    # m₀ · div∘grad is symmetric negative semi-definite.
    s = fem_mass(c.points, tris, lumped=True)[:, None] * fem_divgrad(c.points, tris).toarray()
    assert symmetry_defect(s) < 1e-13
    assert max_symmetric_eigenvalue(s) < 1e-10 * abs(s).max()


# -- Poisson ------------------------------------------------------------------------


def test_poisson_1d_exactness():
    x, b = random_nodes_1d(60, SEED + 3)
    q, gq = 1 - x + 2 * x**2, np.full_like(x, 4.0)
    c, gc = x**3 + x**2, 6 * x + 2
    for mass in ("lumped", "full"):
        np.testing.assert_allclose(fem_poisson(x, gq, b, q[b], mass=mass), q, atol=1e-12)
    np.testing.assert_allclose(fem_poisson(x, gc, b, c[b], mass="full"), c, atol=1e-12)
    assert np.abs(fem_poisson(x, gc, b, c[b], mass="lumped") - c).max() > 1e-5
    # Boundary values: per boundary node, full length, or a scalar.
    np.testing.assert_array_equal(fem_poisson(x, gq, b, q), fem_poisson(x, gq, b, q[b]))
    f0 = fem_poisson(x, np.zeros_like(x), np.flatnonzero(b), 2.5)
    np.testing.assert_allclose(f0, 2.5, atol=1e-13)


def test_poisson_matches_a_scipy_solve_and_converges_in_2d(cloud2d):
    c, tris = cloud2d
    pts, b = c.points, c.boundary
    fn = layouts.test_function("sin2d")
    g = fn.laplacian(pts)
    k, m = fem_stiffness(pts, tris), fem_mass(pts, tris)
    ii = np.flatnonzero(~b)
    want = spla.spsolve(k[ii][:, ii].tocsc(), (m @ g)[ii])
    np.testing.assert_allclose(fem_poisson(pts, g, b, 0.0, tris, mass="full")[ii], want, atol=1e-12)
    errs = []
    for n in (100, 400, 1600):
        cl = layouts.layout("perturbed", n, 2, seed=SEED)
        f = fn.value(cl.points)
        sol = fem_poisson(cl.points, fn.laplacian(cl.points), cl.boundary, f[cl.boundary])
        e = (sol - f)[cl.interior]
        errs.append(np.sqrt(np.sum(e**2) / np.sum(f[cl.interior] ** 2)))
    assert errs[0] / errs[1] > 3 and errs[1] / errs[2] > 3, errs


# -- convergence claims of the document (quick sizes; 1D is cheap) ------------------


def _slope(ns, errs):
    return np.polyfit(np.log(ns), np.log(errs), 1)[0]


def test_1d_convergence_exponents_of_figure_5_5():
    fn = layouts.test_function("sin1d")
    ns = [20 * 2**k for k in range(6)]
    out = {}
    for kind in ("regular", "random"):
        for variant in ("lumped", "full"):
            errs = []
            for n in ns:
                e = []
                for seed in (0, 1, 2):
                    cl = layouts.layout(kind, n, 1, seed=seed)
                    L = fem_laplacian(cl.points, variant=variant, boundary=cl.boundary)
                    g = fn.laplacian(cl.points)[cl.interior]
                    d = (L @ fn.value(cl.points))[cl.interior] - g
                    e.append(np.sqrt(np.sum(d**2) / np.sum(g**2)))
                errs.append(np.mean(e))
            out[kind, variant] = _slope(ns, errs)
    assert out["regular", "lumped"] == pytest.approx(-2, abs=0.2)
    assert out["regular", "full"] == pytest.approx(-2, abs=0.2)
    assert out["random", "full"] == pytest.approx(-2, abs=0.25)
    assert out["random", "lumped"] == pytest.approx(-1, abs=0.2)


def grid_simplices(points):
    """Triangles of a full square lattice (regular layout with its ring), every cell cut
    along the same diagonal."""
    side = round(np.sqrt(len(points)))
    k = np.round(points * (side - 1)).astype(int)  # lattice indices (coordinates differ by ulps)
    order = np.lexsort((k[:, 0], k[:, 1])).reshape(side, side)
    a, b, c, d = order[:-1, :-1], order[:-1, 1:], order[1:, 1:], order[1:, :-1]
    return np.vstack(
        [
            np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
            np.column_stack([a.ravel(), c.ravel(), d.ravel()]),
        ]
    )


def test_2d_convergence_claims_of_figure_5_9():
    # Regular grid (one diagonal direction): lumped ≈ N⁻¹; random: no convergence.
    # (With Qhull's arbitrary mix of diagonals the regular layout does not converge.)
    fn = layouts.test_function("sin2d")
    ns = [100, 400, 1600, 6400]
    reg, rnd = [], []
    for n in ns:
        cl = layouts.layout("regular", n, 2)
        L = fem_laplacian(cl.points, boundary=cl.boundary)  # default: consistent diagonals
        g = fn.laplacian(cl.points)[cl.interior]
        d = (L @ fn.value(cl.points))[cl.interior] - g
        reg.append(np.sqrt(np.sum(d**2) / np.sum(g**2)))
        cl = layouts.layout("random", n, 2, seed=SEED)
        L = fem_laplacian(cl.points, boundary=cl.boundary)
        g = fn.laplacian(cl.points)[cl.interior]
        d = (L @ fn.value(cl.points))[cl.interior] - g
        rnd.append(np.sqrt(np.sum(d**2) / np.sum(g**2)))
    assert _slope(ns, reg) == pytest.approx(-1.0, abs=0.1)
    # flat at the measured level (relative L2 0.45-0.66); a zero operator gives 1
    assert abs(_slope(ns, rnd)) < 0.2 and min(rnd) > 0.3 and max(rnd) < 0.8


def test_boundary_rules_on_functions_with_and_without_a_boundary_laplacian():
    # sin 2πx has ∇²f = 0 at x = 0, 1, cos 2πx has ∇²f = −1 there (and ∇³f = 0).
    # "extrapolate" converges at second order on both; "lump" loses half an order on sin
    # (its error next to the boundary is h·∇³f); "exclude" (g_B = 0) fails on cos.
    ns = [20 * 2**k for k in range(7)]
    slopes = {}
    for name in ("cos1d", "sin1d"):
        fn = layouts.test_function(name)
        for rule in ("extrapolate", "lump", "exclude"):
            errs = []
            for n in ns:
                e = []
                for seed in (0, 1, 2):
                    cl = layouts.layout("random", n, 1, seed=seed)
                    L = fem_laplacian(
                        cl.points, variant="full", boundary=cl.boundary, boundary_rule=rule
                    )
                    g = fn.laplacian(cl.points)[cl.interior]
                    d = (L @ fn.value(cl.points))[cl.interior] - g
                    e.append(np.sqrt(np.sum(d**2) / np.sum(g**2)))
                errs.append(np.mean(e))
            slopes[name, rule] = _slope(ns, errs)
    assert slopes["cos1d", "extrapolate"] < -1.7 and slopes["sin1d", "extrapolate"] < -1.7
    assert slopes["cos1d", "lump"] < -1.7 and slopes["sin1d", "lump"] > -1.7
    assert slopes["cos1d", "exclude"] > -0.7 and slopes["sin1d", "exclude"] < -1.7


# -- diagnostics and bad input -------------------------------------------------------


def test_diagnostics():
    a = sp.csr_array(np.array([[1.0, 2.0], [0.0, 1.0]]))
    assert symmetry_defect(a) == pytest.approx(np.sqrt(8.0) / np.sqrt(6.0))
    assert max_symmetric_eigenvalue(a) == pytest.approx(2.0)
    assert max_symmetric_eigenvalue(a, rows=[1]) == pytest.approx(1.0)
    x, b = random_nodes_1d(30, SEED + 4)
    L = fem_laplacian(x, variant="full", boundary=b, boundary_rule="lump")
    assert symmetry_defect(L) > 0  # materialised LinearOperator, not symmetric
    with pytest.raises(ValueError, match="kind"):
        consistency_residuals(L, x, kind="hessian")


def test_bad_input():
    x, b = random_nodes_1d(10, SEED + 5)
    with pytest.raises(ValueError, match="variant"):
        fem_laplacian(x, variant="dense")
    with pytest.raises(ValueError, match="boundary_rule"):
        fem_laplacian(x, variant="full", boundary_rule="ghost")
    with pytest.raises(ValueError, match="boundary"):
        fem_laplacian(x, boundary=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="non-finite"):
        fem_laplacian(np.array([0.0, np.nan, 1.0]))
    with pytest.raises(GeometryError, match="duplicates"):
        fem_laplacian(np.array([0.0, 0.5, 0.5, 1.0]))
    with pytest.raises(ValueError, match="only used in 2D"):
        fem_laplacian(x, np.array([[0, 1, 2]]))
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [3.0, 3.0]])
    with pytest.raises(ValueError, match="counter-clockwise"):
        fem_laplacian(pts, [[0, 2, 1]], boundary=[3, 4])
    with pytest.raises(ValueError, match=r"shape \(m, 3\)"):
        fem_laplacian(pts, [[0, 1]])
    with pytest.raises(ValueError, match="index"):
        fem_laplacian(pts, [[0, 1, 9]])
    with pytest.raises(ValueError, match="integer"):
        fem_laplacian(pts, [[0.0, 1.0, 2.0]])
    with pytest.raises(ValueError, match="no element"):
        fem_laplacian(pts, [[0, 1, 3], [0, 3, 2]])  # node 4 is in no triangle
    assert fem_laplacian(pts, [[0, 1, 3], [0, 3, 2]], boundary=[4]).shape == (5, 5)
    with pytest.raises(ValueError, match="at least one boundary"):
        fem_poisson(x, np.zeros_like(x), np.zeros_like(x, dtype=bool), 0.0)
    with pytest.raises(ValueError, match="f_boundary"):
        fem_poisson(x, np.zeros_like(x), b, np.zeros(5))
    with pytest.raises(ValueError, match="not connected"):
        fem_poisson(pts, np.zeros(5), [0], 0.0, [[0, 1, 3], [0, 3, 2]])
    with pytest.raises(ValueError, match="mass"):
        fem_poisson(x, np.zeros_like(x), b, 0.0, mass="consistent")
    with pytest.raises(ValueError, match="shape"):
        fem_poisson(x, np.zeros(3), b, 0.0)
    L = fem_laplacian(x, variant="full", boundary=b, boundary_rule="exclude")
    with pytest.raises(ValueError):
        L @ np.full(x.size, np.nan)
    with pytest.raises(ValueError, match="g_boundary"):
        L.apply(x, g_boundary=np.zeros(4))


# -- periodic closure -----------------------------------------------------------------


def _scipy_periodic_triangles(pts, box):
    """Independent oracle: Qhull's Delaunay triangulation of the 3 × 3 tiling, the
    triangles whose centroid lies in the cell, as (nodes, offsets) keys with the smallest
    node first and offsets relative to it."""
    from scipy.spatial import Delaunay as QhullDelaunay

    x0, y0, x1, y1 = box
    per = np.array([x1 - x0, y1 - y0])
    shifts = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
    ext = np.vstack([pts + s * per for s in shifts])
    owner = np.tile(np.arange(len(pts)), len(shifts))
    off = np.repeat(shifts, len(pts), axis=0)
    t = QhullDelaunay(ext).simplices
    cen = ext[t].mean(axis=1)
    t = t[np.all((cen >= [x0, y0]) & (cen < [x1, y1]), axis=1)]
    keys = set()
    for tri in t:
        p = ext[tri]
        if (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0]) < 0:
            tri = tri[[0, 2, 1]]
        nodes, offs = owner[tri], off[tri]
        k = int(np.argmin(nodes))
        nodes, offs = np.roll(nodes, -k), np.roll(offs, -k, axis=0)
        keys.add((tuple(nodes), tuple((offs - offs[0]).ravel())))
    return keys


def test_periodic_triangulation_tiles_the_torus():
    c = layouts.periodic_layout("random", 500, seed=SEED)
    box = (0, 0, 2, 1)  # a 2 × 1 cell
    pts = c.points * [2.0, 1.0]
    tris, offs = fem._periodic_triangles(pts, box)
    assert tris.shape == (2 * len(pts), 3) and offs.shape == (len(tris), 3, 2)  # Euler: T = 2V
    assert np.array_equal(np.unique(tris), np.arange(len(pts)))
    # the same triangles as Qhull's triangulation of the tiling (random points: no ties)
    ours = {(tuple(t), tuple(o.ravel())) for t, o in zip(tris, offs, strict=True)}
    assert ours == _scipy_periodic_triangles(pts, box)
    m0 = fem_mass(pts, lumped=True, closure="periodic", box=box)
    assert m0.sum() == pytest.approx(2.0, rel=1e-13)
    assert np.all(m0 > 0)
    k = fem_stiffness(pts, closure="periodic", box=box)
    assert symmetry_defect(k) == 0.0
    scale = abs(k).max()
    np.testing.assert_allclose(k.sum(axis=1), 0.0, atol=1e-12 * scale)
    eig = np.linalg.eigvalsh(k.toarray())
    assert eig[-1] < 1e-10 * scale and np.count_nonzero(np.abs(eig) < 1e-9 * scale) == 1
    # Passing the oracle's triangulation explicitly gives the same operator.
    keys = sorted(_scipy_periodic_triangles(pts, box))
    t2 = np.array([k[0] for k in keys])
    o2 = np.array([k[1] for k in keys]).reshape(-1, 3, 2)
    k2 = fem_stiffness(pts, (t2, o2), closure="periodic", box=box)
    np.testing.assert_allclose(k.toarray(), k2.toarray(), rtol=0, atol=1e-12 * scale)


def test_periodic_regular_grid_gives_the_discrete_eigenvalues():
    m = 16
    c = layouts.periodic_layout("regular", m * m)
    x = c.points
    h = 1.0 / m
    f = np.cos(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])
    lam = 2 * (2 * np.cos(2 * np.pi * h) - 2) / h**2  # five-point stencil eigenvalue
    L = fem_laplacian(x, closure="periodic")
    np.testing.assert_allclose(L @ f, lam * f, atol=1e-9)
    gx, gy = fem_gradient(x, closure="periodic")
    s = np.sin(2 * np.pi * x[:, 0])
    np.testing.assert_allclose(
        gx @ s, np.sin(2 * np.pi * h) / h * np.cos(2 * np.pi * x[:, 0]), atol=1e-10
    )
    np.testing.assert_allclose(gy @ s, 0.0, atol=1e-10)
    # On the torus the divergence equals the direct form on every row.
    m0 = fem_mass(x, lumped=True, closure="periodic")
    for d, g in zip(
        fem_divergence(x, closure="periodic"),
        fem_gradient_matrices(x, closure="periodic"),
        strict=True,
    ):
        np.testing.assert_allclose(d.toarray(), g.toarray() / m0[:, None], atol=1e-9)


def test_periodic_1d_is_the_folded_open_mesh():
    x = np.random.default_rng(SEED).random(30)
    i0 = np.argmin(x)
    ext = np.append(x, x[i0] + 1.0)
    owner = np.append(np.arange(30), i0)
    fold = sp.csr_array((np.ones(31), (owner, np.arange(31))), shape=(30, 31))
    for per, opn in [
        (fem_stiffness(x, closure="periodic"), fem_stiffness(ext)),
        (fem_mass(x, closure="periodic"), fem_mass(ext)),
    ]:
        np.testing.assert_allclose(per.toarray(), (fold @ opn @ fold.T).toarray(), atol=1e-12)
    L = fem_laplacian(np.linspace(0, 1, 20, endpoint=False), closure="periodic")
    t = np.linspace(0, 1, 20, endpoint=False)
    np.testing.assert_allclose(
        L @ np.cos(2 * np.pi * t),
        (2 * np.cos(2 * np.pi / 20) - 2) * 400 * np.cos(2 * np.pi * t),
        rtol=0,
        atol=1e-11,
    )


def test_periodic_gradient_and_divergence_converge_on_random_points():
    # The study of document §5.3.3 / docs/definitions.md §4 (L1 error on the periodic unit square).
    P, v = layouts.test_function("P"), layouts.test_function("v")
    ns = [200, 800, 3200]
    eg, ed = [], []
    for n in ns:
        a, b = [], []
        for seed in (0, 1, 2):
            x = layouts.periodic_layout("random", n, seed=seed).points
            G = fem_gradient(x, closure="periodic")
            D = fem_divergence(x, closure="periodic")
            gp = np.column_stack([g @ P.value(x) for g in G])
            vv = v.value(x)
            a.append(np.mean(np.abs(gp - P.gradient(x))))
            b.append(np.mean(np.abs(D[0] @ vv[:, 0] + D[1] @ vv[:, 1] - v.divergence(x))))
        eg.append(np.mean(a))
        ed.append(np.mean(b))
    assert _slope(ns, eg) == pytest.approx(-0.5, abs=0.15)
    assert _slope(ns, ed) == pytest.approx(-0.5, abs=0.15)


def test_periodic_bad_input():
    x = layouts.periodic_layout("random", 50, seed=1).points
    with pytest.raises(ValueError, match="closure='box'"):
        fem_laplacian(x, closure="box")
    with pytest.raises(ValueError, match="closure must be"):
        fem_laplacian(x, closure="torus")
    with pytest.raises(ValueError, match=r"\[x0, x1\)"):
        fem_laplacian(x + 0.5, closure="periodic")
    with pytest.raises(ValueError, match="pair"):
        fem_laplacian(x, fem._triangulate(x), closure="periodic")
    with pytest.raises(ValueError, match="box must be"):
        fem_laplacian(x, closure="periodic", box=(0, 1))
    with pytest.raises(ValueError, match="only used with"):
        fem_laplacian(x, box=(0, 0, 1, 1))
    tris, offs = fem._periodic_triangles(x, (0.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="offsets"):
        fem_laplacian(x, (tris, offs[:, :2]), closure="periodic")
    with pytest.raises(ValueError, match="counter-clockwise|repeats"):
        fem_laplacian(x, (tris, np.zeros_like(offs)), closure="periodic")
