"""The particle set behind every operator (partdiff.Particles): geometry built once and
shared, results equal to the free functions, neighbour search against brute force."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import partdiff as pdf
from partdiff import layouts

SEED = 20261217


def _close(a, b, tol=1e-12):
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    b = b.toarray() if hasattr(b, "toarray") else np.asarray(b)
    np.testing.assert_allclose(a, b, rtol=0, atol=tol * max(1.0, np.abs(b).max()))


def _brute_neighbours(pts, r, period=None):
    d = pts[:, None, :] - pts[None, :, :]
    if period is not None:
        d -= period * np.round(d / period)
    dist = np.sqrt((d**2).sum(axis=2))
    return [np.flatnonzero(dist[a] <= r) for a in range(len(pts))]


def test_basic_properties_and_copy():
    pts = np.random.default_rng(SEED).random((50, 2))
    P = pdf.Particles(pts, closure="box", box=(0, 0, 1, 1))
    assert (P.n, P.dim, P.closure, P.box, len(P)) == (50, 2, "box", (0.0, 0.0, 1.0, 1.0), 50)
    assert not np.shares_memory(P.points, pts) and not P.points.flags.writeable
    pts[0] = 7.0  # the set keeps its own copy
    assert P.points[0, 0] != 7.0
    assert "Particles(n=50" in repr(P)
    np.testing.assert_array_equal(P.h, pdf.local_h(P.points))
    np.testing.assert_array_equal(P.spacing(3), pdf.local_h(P.points, k=3))
    assert pdf.Particles(np.linspace(0, 1, 11)).dim == 1


@pytest.mark.parametrize("periodic", [False, True])
def test_neighbours_equal_brute_force(periodic):
    pts = np.random.default_rng(SEED + 1).random((300, 2))
    P = pdf.Particles(pts, closure="periodic" if periodic else None, box=(0, 0, 1, 1) if periodic else None)
    for r in (0.0, 0.05, 0.2):
        ip, ix = P.neighbours(r)
        want = _brute_neighbours(pts, r, 1.0 if periodic else None)
        for a in range(len(pts)):
            np.testing.assert_array_equal(ix[ip[a] : ip[a + 1]], want[a])
    radii = np.random.default_rng(0).random(300) * 0.1
    ip, ix = P.neighbours(radii)
    assert ix[ip[7] : ip[8]].tolist() == _brute_neighbours(pts, radii[7], 1.0 if periodic else None)[7].tolist()
    with pytest.raises(ValueError, match="half the period"):
        pdf.Particles(pts, closure="periodic", box=(0, 0, 1, 1)).neighbours(0.6)


def test_geometry_equals_the_standalone_objects():
    pts = np.random.default_rng(SEED + 2).random((400, 2))
    P = pdf.Particles(pts, closure="box", box=(0, 0, 1, 1))
    tri, want = P.delaunay, pdf.Delaunay(pts)
    np.testing.assert_array_equal(tri.simplices, want.simplices)
    np.testing.assert_array_equal(tri.neighbors, want.neighbors)
    np.testing.assert_array_equal(tri.hull, want.hull)
    tri.sanity_check()
    assert P.delaunay is tri  # built once
    vor = P.voronoi
    for closure in ("box", "periodic"):
        Q = pdf.Particles(pts, closure=closure, box=(0, 0, 1, 1))
        vor, want = Q.voronoi, pdf.Voronoi(pts, closure=closure)
        np.testing.assert_array_equal(vor.edges, want.edges)
        for name in ("areas", "face_lengths", "face_midpoints", "unit_vectors", "distances", "c"):
            _close(getattr(vor, name), getattr(want, name), 1e-13)
        assert abs(vor.areas.sum() - 1.0) < 1e-12


def test_gradient_and_divergence_share_one_mesh_and_one_set_up():
    c = layouts.layout("random", 400, 2, seed=SEED)
    P = pdf.Particles(c.points)
    g = P.gradient("fem")
    mesh = P._cache["fem_mesh"]
    d = P.divergence("fem")
    lap = P.laplacian("fem-lumped", boundary=c.boundary)
    assert P._cache["fem_mesh"] is mesh  # one mesh for the three
    P.gradient("sph")
    P.divergence("sph")
    P.laplacian("sph", boundary=c.boundary)
    assert len([k for k in P._cache if k[0] == "sph"]) == 1  # one SPH set-up
    for a, b in zip(g, pdf.gradient(c.points, "fem"), strict=True):
        _close(a, b)
    for a, b in zip(d, pdf.divergence(c.points, "fem"), strict=True):
        _close(a, b)
    _close(lap, pdf.laplacian(c.points, "fem-lumped", boundary=c.boundary))


@pytest.mark.parametrize("method", [m for m in pdf.operators.LAPLACIANS if m != "sme-galerkin"])
def test_every_laplacian_equals_the_free_function(method):
    c = layouts.layout("random", 400, 2, seed=SEED + 3)
    opts = {"on_failure": "drop"} if method in ("lme", "sme") else {}
    closure = {"closure": "box", "box": (0, 0, 1, 1)} if method in ("voronoi-divgrad", "covolume") else {}
    P = pdf.Particles(c.points, **closure)
    L = P.laplacian(method, boundary=c.boundary, **opts)
    want = pdf.laplacian(c.points, method, boundary=c.boundary, **closure, **opts)
    f = c.points[:, 0] ** 2 + np.sin(c.points[:, 1])
    np.testing.assert_allclose(L @ f, want @ f, rtol=0, atol=1e-12 * np.abs(want @ f).max())


def test_periodic_particles_reuse_the_periodic_mesh_and_dual():
    x = layouts.periodic_layout("random", 500, seed=SEED).points
    P = pdf.Particles(x, closure="periodic", box=(0, 0, 1, 1))
    for method in ("fem", "voronoi"):
        for a, b in zip(P.gradient(method), pdf.gradient(x, method, closure="periodic"), strict=True):
            _close(a, b)
    _close(P.laplacian("covolume"), pdf.laplacian(x, "covolume", closure="periodic"))
    # on the torus FEM has no boundary: zero row sums everywhere
    np.testing.assert_allclose(P.laplacian("fem-lumped") @ np.ones(500), 0.0, atol=1e-9)


def test_pickle_round_trip_and_update():
    pts = np.random.default_rng(SEED + 4).random((200, 2))
    P = pdf.Particles(pts, closure="box", box=(0, 0, 1, 1))
    Q = pickle.loads(pickle.dumps(P))
    assert (Q.closure, Q.box) == (P.closure, P.box)
    np.testing.assert_array_equal(Q.points, P.points)
    _close(Q.laplacian("covolume"), P.laplacian("covolume"))
    moved = np.clip(pts + 0.01 * np.random.default_rng(1).standard_normal(pts.shape), 0, 1)
    P.laplacian("fem-lumped")
    P.update(moved)
    assert "fem_mesh" not in P._cache
    _close(P.laplacian("covolume"), pdf.laplacian(moved, "covolume"))
    _close(P.laplacian("fem-lumped"), pdf.laplacian(moved, "fem-lumped"))
    with pytest.raises(ValueError, match="200 points"):
        P.update(moved[:10])
    with pytest.raises(ValueError, match="outside the box"):
        P.update(moved + 2.0)
    # periodic positions are wrapped
    R = pdf.Particles(pts, closure="periodic", box=(0, 0, 1, 1))
    R.update(pts + 1.0)
    np.testing.assert_allclose(R.points, pts, atol=1e-15)


def test_bad_input():
    pts = np.random.default_rng(SEED + 5).random((30, 2))
    with pytest.raises(ValueError, match="closure must be"):
        pdf.Particles(pts, closure="torus")
    with pytest.raises(ValueError, match="only used with"):
        pdf.Particles(pts, box=(0, 0, 1, 1))
    with pytest.raises(ValueError, match="needs box"):
        pdf.Particles(pts, closure="box")
    with pytest.raises(ValueError, match="box must be"):
        pdf.Particles(pts, closure="box", box=(0, 0, 1))
    with pytest.raises(ValueError, match="x1 > x0"):
        pdf.Particles(pts, closure="box", box=(0, 0, -1, 1))
    with pytest.raises(ValueError, match="non-finite"):
        pdf.Particles(np.where(np.arange(60).reshape(30, 2) == 7, np.nan, pts))
    P = pdf.Particles(pts)
    with pytest.raises(ValueError, match="closure"):
        P.voronoi  # noqa: B018 - no closure, no cells
    with pytest.raises(ValueError, match="fixed by the Particles"):
        pdf.laplacian(P, "covolume", closure="periodic", box=(0, 0, 1, 1))
    with pytest.raises(ValueError, match="1D or 2D"):
        pdf.Particles(np.random.default_rng(0).random((20, 3))).laplacian("fem-lumped")
