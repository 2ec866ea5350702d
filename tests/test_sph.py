"""SPH operators against an independent NumPy implementation and exact answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from partdiff.operators.sph import sph_divergence, sph_gradient, sph_laplacian, sph_volumes

SEED = 4177


def wendland(d):
    """(W, F = W'/r, lap W) of Wendland C2 in d dimensions, as functions of (r, h)."""
    if d == 1:
        s = 5 / 8

        def parts(r, h):
            q = r / h
            t = np.clip(1 - q / 2, 0, None)
            return (
                s / h * t**3 * (1.5 * q + 1),
                s / h**3 * (-3 * t**2),
                s / h**3 * t * (4.5 * q - 3),
            )
    else:
        s = 7 / (4 * np.pi)

        def parts(r, h):
            q = r / h
            t = np.clip(1 - q / 2, 0, None)
            w2 = s / h**4 * t**2 * (10 * q - 5)  # W''
            f = s / h**4 * (-5 * t**3)
            return s / h**2 * t**4 * (2 * q + 1), f, w2 + (d - 1) * f

    return parts


def numpy_sph(p, h, eta, k):
    """Dense SPH operators written from the formulas (O(n²), independent of the core)."""
    n, d = p.shape
    if h is None:
        dist, _ = cKDTree(p).query(p, k=k + 1)
        ha = eta * dist[:, k]
    else:
        ha = np.full(n, h)
    hab = 0.5 * (ha[:, None] + ha[None, :])
    r = cdist(p, p)
    inside = r < 2 * hab
    w, f, lap = wendland(d)(r, hab)
    w, f, lap = (np.where(inside, x, 0.0) for x in (w, f, lap))
    v = 1 / w.sum(axis=1)
    np.fill_diagonal(f, 0.0)  # b != a in the pair sums
    dx = p[:, None, :] - p[None, :, :]  # x_a - x_b
    grad_w = f[:, :, None] * dx  # ∇_a W_ab
    gsym, gdiff, div = [], [], []
    for i in range(d):
        gi = grad_w[:, :, i]
        gsym.append(np.diag(v * gi.sum(axis=1)) + gi * v[None, :] ** 2 / v[:, None])
        gd = gi * v[None, :]
        gdiff.append(gd - np.diag(gd.sum(axis=1)))
        dv = v[:, None] * gi
        div.append(dv - np.diag(dv.sum(axis=1)))
    b = -2 * f * v[None, :]
    brook = b - np.diag(b.sum(axis=1))
    direct = lap * v[None, :]
    return {"v": v, "gsym": gsym, "gdiff": gdiff, "div": div, "brook": brook, "direct": direct}


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("h", [None, 0.12])
def test_operators_match_numpy_oracle(dim, h):
    rng = np.random.default_rng(SEED + dim)
    p = rng.random((150, dim))
    k = 2 * dim + 2
    ref = numpy_sph(p, h, 1.3, k)
    kw = {"kernel": "wendland", "h": h, "eta": 1.3, "k": k}
    np.testing.assert_allclose(sph_volumes(p, **kw), ref["v"], rtol=1e-12)

    def close(a, b):
        np.testing.assert_allclose(a.toarray(), b, rtol=0, atol=1e-11 * np.abs(b).max())

    for a, b in zip(sph_gradient(p, form="symmetric", **kw), ref["gsym"], strict=True):
        close(a, b)
    for a, b in zip(sph_gradient(p, form="difference", **kw), ref["gdiff"], strict=True):
        close(a, b)
    for a, b in zip(sph_divergence(p, **kw), ref["div"], strict=True):
        close(a, b)
    close(sph_laplacian(p, **kw), ref["brook"])
    close(sph_laplacian(p, form="direct", **kw), ref["direct"])


@pytest.mark.parametrize("kernel", ["wendland", "cubic", "gaussian"])
def test_constants_vanish_and_shapes(kernel):
    rng = np.random.default_rng(SEED)
    p = rng.random((2000, 2))
    one = np.ones(len(p))
    ops = [*sph_gradient(p, form="difference", kernel=kernel), *sph_divergence(p, kernel=kernel)]
    ops.append(sph_laplacian(p, kernel=kernel))
    for op in ops:
        assert op.shape == (2000, 2000)
        scale = abs(op).sum(axis=1)
        assert np.all(np.abs(op @ one) <= 1e-14 * scale)
    v, h = sph_volumes(p, kernel=kernel, return_h=True)
    d, _ = cKDTree(p).query(p, k=7)
    np.testing.assert_allclose(h, 1.3 * d[:, 6], rtol=1e-15)
    assert np.all(v > 0)


def test_regular_grid_bulk_values():
    """Deep in a regular grid the Gaussian kernel's lattice error is ~1e-3 (its truncation)."""
    n = 51
    g = np.linspace(0.0, 1.0, n)
    p = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    dx = g[1]
    h = 1.3 * dx
    deep = np.all((p > 0.35) & (p < 0.65), axis=1)
    L = sph_laplacian(p, kernel="gaussian", h=h)
    np.testing.assert_allclose((L @ (p**2).sum(axis=1))[deep], 4.0, rtol=2e-3)
    Gx, Gy = sph_gradient(p, kernel="gaussian", h=h)
    f = 2 * p[:, 0] - 3 * p[:, 1]
    np.testing.assert_allclose((Gx @ f)[deep], 2.0, rtol=2e-3)
    np.testing.assert_allclose((Gy @ f)[deep], -3.0, rtol=2e-3)
    Dx, Dy = sph_divergence(p, kernel="gaussian", h=h)
    np.testing.assert_allclose((Dx @ p[:, 0] + Dy @ p[:, 1])[deep], 2.0, rtol=2e-3)
    # 1D Brookshaw of x² = 2 (Wendland at h = 1.3 dx: lattice error 7.5e-3)
    x = np.linspace(0.0, 1.0, 401)
    L1 = sph_laplacian(x, h=1.3 * x[1])
    np.testing.assert_allclose((L1 @ x**2)[100:300], 2.0, rtol=8e-3)


def test_bad_input():
    p = np.random.default_rng(SEED).random((20, 2))
    with pytest.raises(ValueError, match="kernel must be one of"):
        sph_laplacian(p, kernel="quartic")
    with pytest.raises(ValueError, match="h must be a finite positive"):
        sph_laplacian(p, h=-1.0)
    with pytest.raises(ValueError, match="eta must be a finite positive"):
        sph_gradient(p, eta=0.0)
    with pytest.raises(ValueError, match="form must be"):
        sph_laplacian(p, form="usual")
    with pytest.raises(ValueError, match="form must be"):
        sph_gradient(p, form="antisymmetric")
    with pytest.raises(ValueError, match="at least 21 points"):
        sph_volumes(p, k=20)
    with pytest.raises(ValueError, match="k must be"):
        sph_volumes(p, k=0)
    with pytest.raises(ValueError, match="non-finite"):
        sph_divergence(np.array([[0.0, 0.0], [np.nan, 1.0]]), h=0.1)
    with pytest.raises(ValueError, match="shape"):
        sph_volumes(np.zeros((3, 4)), h=0.1)
    with pytest.raises(ValueError, match="duplicates"):
        sph_volumes(np.zeros((8, 2)))


def test_boundary_rows_are_empty_and_the_rest_unchanged():
    # the mask only empties rows; the boundary particles still act as neighbours
    rng = np.random.default_rng(11)
    pts = rng.random((3000, 2))
    mask = rng.random(3000) < 0.1
    for build in (
        lambda **kw: sph_laplacian(pts, **kw),
        lambda **kw: sph_laplacian(pts, form="direct", **kw),
        lambda **kw: sph_gradient(pts, **kw)[1],
        lambda **kw: sph_divergence(pts, **kw)[0],
    ):
        full, cut = build(), build(boundary=mask)
        assert cut[np.flatnonzero(mask)].nnz == 0
        keep = np.flatnonzero(~mask)
        np.testing.assert_array_equal(cut[keep].toarray(), full[keep].toarray())
    with pytest.raises(ValueError, match="shape"):
        sph_laplacian(pts, boundary=mask[:10])
