"""Layouts (docs/definitions.md §4) and test functions: definitions checked exactly, derivatives checked
against finite differences of the functions themselves."""

from __future__ import annotations

import numpy as np
import pytest

from partdiff import layouts
from partdiff.layouts import TEST_FUNCTIONS, layout, periodic_layout, test_function

# -- layouts ------------------------------------------------------------------------


def test_regular_1d_grid_and_ring():
    c = layout("regular", 9, 1)
    assert c.points.shape == (11, 1) and c.dim == 1 and c.kind == "regular"
    np.testing.assert_allclose(c.points[:9, 0], np.arange(1, 10) / 10, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(c.points[9:, 0], [0.0, 1.0])
    np.testing.assert_array_equal(c.boundary, np.arange(11) >= 9)
    np.testing.assert_array_equal(c.interior, ~c.boundary)
    assert c.n_interior == 9 and c.n == 11 and c.spacing == pytest.approx(0.1)


@pytest.mark.parametrize("n", [100, 90, 110, 400])
def test_regular_2d_grid_and_ring_form_one_lattice(n):
    c = layout("regular", n, 2)
    side = round(np.sqrt(n))
    assert c.n_interior == side**2
    s = 1.0 / (side + 1)
    assert c.spacing == pytest.approx(s)
    inner = c.points[c.interior]
    # Every interior point is a lattice site k s, k = 1..side; every site is used once.
    k = inner / s
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert len({tuple(r) for r in np.round(k).astype(int)}) == side**2
    assert np.round(k).min() == 1 and np.round(k).max() == side
    # The ring: 4M equispaced perimeter points with M = side + 1, corners included, and
    # on the same lattice, so ring + interior is the full (side+2)^2 grid.
    ring = c.points[c.boundary]
    m = side + 1
    assert ring.shape == (4 * m, 2)
    on_perimeter = np.isclose(np.minimum(ring, 1 - ring).min(axis=1), 0.0, atol=0)
    assert on_perimeter.all()
    for corner in ([0, 0], [1, 0], [1, 1], [0, 1]):
        assert np.any(np.all(ring == corner, axis=1))
    kr = ring * m
    np.testing.assert_allclose(kr, np.round(kr), atol=1e-9)
    assert len({tuple(r) for r in np.round(kr).astype(int)}) == 4 * m
    # Consecutive ring points are 1/M apart (closed loop).
    gaps = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(gaps, 1.0 / m, rtol=1e-12)


def test_perturbed_displacements_within_ten_percent_square():
    reg = layout("regular", 225, 2)
    a = layout("perturbed", 225, 2, seed=7)
    b = layout("perturbed", 225, 2, seed=7)
    c = layout("perturbed", 225, 2, seed=8)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)
    d = (a.points - reg.points)[a.interior]
    half = 0.05 * reg.spacing
    assert np.abs(d).max() <= half
    assert np.abs(d).max() > 0.9 * half  # uses the whole square
    assert np.abs(d).mean() == pytest.approx(half / 2, rel=0.1)  # uniform: mean |U(-a,a)| = a/2
    np.testing.assert_array_equal(a.points[a.boundary], reg.points[reg.boundary])
    d1 = (layout("perturbed", 50, 1, seed=1).points - layout("regular", 50, 1).points)[:50]
    assert np.abs(d1).max() <= 0.05 / 51


def test_random_layout_in_the_open_domain():
    for dim in (1, 2):
        c = layout("random", 500, dim, seed=3)
        inner = c.points[c.interior]
        assert inner.shape == (500, dim)
        assert np.all((inner > 0) & (inner < 1))
        np.testing.assert_array_equal(inner, layout("random", 500, dim, seed=3).points[:500])
    # Seeded through np.random.default_rng(seed).
    want = np.random.default_rng(11).uniform(np.nextafter(0.0, 1.0), 1.0, size=(20, 2))
    np.testing.assert_array_equal(layout("random", 20, 2, seed=11).points[:20], want)


def test_deep_interior_and_no_ring():
    c = layout("random", 2000, 2, seed=5)
    dist = np.minimum(c.points, 1 - c.points).min(axis=1)
    np.testing.assert_array_equal(c.deep, c.interior & (dist >= 0.1 - 1e-12))
    assert 0.55 < c.deep.sum() / c.n_interior < 0.7  # area of [0.1, 0.9]^2 = 0.64
    c1 = layout("regular", 19, 1)
    np.testing.assert_allclose(c1.points[c1.deep, 0], np.arange(2, 19) / 20, rtol=0, atol=1e-15)
    c0 = layout("regular", 16, 2, ring=False)
    assert c0.n == 16 and not c0.boundary.any()


def test_periodic_layouts():
    c = periodic_layout("regular", 16)
    assert c.periodic and c.n == 16 and not c.boundary.any() and c.deep.all()
    np.testing.assert_allclose(np.unique(c.points[:, 0]), (np.arange(4) + 0.5) / 4)
    p = periodic_layout("perturbed", 400, seed=2)
    assert np.all((p.points >= 0) & (p.points < 1))
    d = p.points - periodic_layout("regular", 400).points
    d = (d + 0.5) % 1.0 - 0.5  # periodic difference
    assert np.abs(d).max() <= 0.05 / 20
    r = periodic_layout("random", 100, seed=4)
    np.testing.assert_array_equal(r.points, np.random.default_rng(4).random((100, 2)))


def test_layout_validation():
    with pytest.raises(ValueError, match="unknown layout"):
        layout("hexagonal", 10, 2)
    with pytest.raises(ValueError, match="positive integer"):
        layout("random", 0, 2)
    with pytest.raises(ValueError, match="positive integer"):
        layout("random", 2.5, 2)
    with pytest.raises(ValueError, match="dim"):
        layout("random", 10, 3)
    with pytest.raises(ValueError, match="seed"):
        layout("random", 10, 2, seed=-1)


# -- test functions -----------------------------------------------------------------


def _fd_gradient(fun, p, h=1e-6):
    cols = []
    for i in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[i] = h
        cols.append((fun(p + e) - fun(p - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("name", sorted(TEST_FUNCTIONS))
def test_derivatives_match_finite_differences(name):
    fn = test_function(name)
    dim = fn.dim or 2
    p = np.random.default_rng(1).random((50, dim))
    scale = 1.0 + np.abs(fn.gradient(p)).max()
    # Gradient vs central differences of the value (error ~ h² f''' ≈ 1e-12 · (2π)³).
    np.testing.assert_allclose(fn.gradient(p), _fd_gradient(fn.value, p), atol=1e-7 * scale)
    # Laplacian vs central differences of the exact gradient: Σ_i ∂_i (∂_i f).
    jac = _fd_gradient(fn.gradient, p)  # scalar: (n, d, d); vector: (n, 2, 2, 2)
    if fn.vector:
        lap = np.einsum("nkii->nk", jac)
        np.testing.assert_allclose(fn.divergence(p), np.einsum("nii->n", fn.gradient(p)))
    else:
        lap = np.einsum("nii->n", jac)
    lscale = 1.0 + np.abs(fn.laplacian(p)).max()
    np.testing.assert_allclose(fn.laplacian(p), lap, atol=1e-6 * lscale)


def test_known_values_and_boundary_conditions():
    x = np.array([[0.25, 0.25], [0.25, 0.75]])
    np.testing.assert_allclose(test_function("sin2d").laplacian(x), [-2.0, 2.0])
    np.testing.assert_allclose(
        test_function("cos2d").value(np.array([[0.0, 0.0]])), 1 / (2 * np.pi) ** 2
    )
    np.testing.assert_allclose(test_function("sin1d").laplacian(np.array([0.25])), [-1.0])
    np.testing.assert_allclose(test_function("v").divergence(np.array([[0.0, 0.3]])), [2 * np.pi])
    assert test_function("v").value(x).shape == (2, 2)
    # The FEM test functions vanish (with their Laplacians) on the boundary ring.
    c = layout("random", 100, 2, seed=0)
    ring = c.points[c.boundary]
    for name in ("sin2d",):
        f = test_function(name)
        assert np.abs(f.value(ring)).max() < 1e-15
        assert np.abs(f.laplacian(ring)).max() < 1e-14
    r1 = layout("random", 10, 1).points[-2:]
    assert np.abs(test_function("sin1d").value(r1)).max() < 1e-15
    # Monomials in 1D and 2D.
    xx = np.array([0.5, 2.0])
    np.testing.assert_allclose(test_function("x2").laplacian(xx), [2.0, 2.0])
    np.testing.assert_allclose(test_function("x2").gradient(xx), [[1.0], [4.0]])
    np.testing.assert_allclose(test_function("xy").gradient(np.array([[2.0, 3.0]])), [[3.0, 2.0]])


def test_test_function_validation():
    with pytest.raises(ValueError, match="unknown test function"):
        test_function("tanh")
    with pytest.raises(ValueError, match="2D"):
        test_function("sin2d").value(np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match="no divergence"):
        test_function("P").divergence(np.array([[0.1, 0.2]]))
    with pytest.raises(ValueError, match="2D"):
        test_function("y").value(np.array([0.1]))
    assert layouts.KINDS == ("regular", "perturbed", "random")
