"""Voronoi dual and Voronoi-particle operators against exact answers.

Oracles: scipy.spatial.Voronoi (unclipped cells and faces; the full 3x3 tiling for the
periodic closure), finite differences of our own cell areas, exact identities (Gauss
closure, polynomial reproduction, integration by parts) and regular grids.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import Voronoi as ScipyVoronoi

import partdiff
from partdiff.geometry.voronoi import Voronoi
from partdiff.operators.voronoi import (
    covolume_laplacian,
    voronoi_divergence,
    voronoi_divgrad,
    voronoi_gradient,
)

SEED = 20260512


def random_cloud(n, seed, box=(0.0, 0.0, 1.0, 1.0)):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = box
    return np.column_stack([x0 + (x1 - x0) * rng.random(n), y0 + (y1 - y0) * rng.random(n)])


def grid(n, h=None):
    h = 1.0 / n if h is None else h
    g = (np.arange(n) + 0.5) * h
    x, y = np.meshgrid(g, g, indexing="xy")
    return np.column_stack([x.ravel(), y.ravel()]), h


def polygon_area(v):
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def edge_index(vor):
    return {(int(a), int(b)): k for k, (a, b) in enumerate(vor.edges)}


def closed(vor):
    """Cells closed by their faces alone (no box-wall piece)."""
    return np.all(vor.wall_vectors == 0.0, axis=1)


def face_sums(vor):
    """sum_b A_ab u_ab per cell, from both ends of every edge."""
    s = np.zeros((vor.n, 2))
    au = vor.face_lengths[:, None] * vor.unit_vectors
    np.add.at(s, vor.edges[:, 0], au)
    np.add.at(s, vor.edges[:, 1], -au)
    return s


# ---------------------------------------------------------------- the dual, box closure


@pytest.mark.parametrize("n, seed", [(50, SEED), (300, SEED + 1), (2000, SEED + 2)])
def test_box_dual_matches_scipy_voronoi_on_unclipped_cells(n, seed):
    pts = random_cloud(n, seed)
    vor = Voronoi(pts)
    assert vor.areas.sum() == pytest.approx(1.0, rel=1e-12)
    ref = ScipyVoronoi(pts)
    inside = np.all((ref.vertices > 0) & (ref.vertices < 1), axis=1)
    n_cells = 0
    for a in range(n):
        region = ref.regions[ref.point_region[a]]
        if region and -1 not in region and inside[region].all():
            assert vor.areas[a] == pytest.approx(polygon_area(ref.vertices[region]), rel=1e-12)
            n_cells += 1
    assert n_cells > n // 3
    idx = edge_index(vor)
    n_faces = 0
    for (a, b), (v, w) in zip(ref.ridge_points, ref.ridge_vertices, strict=True):
        if v < 0 or w < 0 or not (inside[v] and inside[w]):
            continue
        k = idx[(min(a, b), max(a, b))]
        p, q = ref.vertices[v], ref.vertices[w]
        assert vor.face_lengths[k] == pytest.approx(np.linalg.norm(q - p), rel=1e-9, abs=1e-14)
        if vor.face_lengths[k] > 0:
            np.testing.assert_allclose(vor.face_midpoints[k], 0.5 * (p + q), rtol=0, atol=1e-13)
        n_faces += 1
    assert n_faces > n


def test_box_dual_geometry_of_every_edge():
    pts = random_cloud(500, SEED + 3)
    vor = Voronoi(pts)
    a, b = vor.edges.T
    d = pts[b] - pts[a]
    np.testing.assert_allclose(vor.distances, np.linalg.norm(d, axis=1), rtol=1e-15)
    np.testing.assert_allclose(vor.unit_vectors * vor.distances[:, None], d, atol=1e-15)
    np.testing.assert_allclose(vor.c, vor.face_midpoints - 0.5 * (pts[a] + pts[b]), atol=1e-15)
    # c is transversal: the face midpoint lies on the bisector
    assert np.abs(np.sum(vor.c * vor.unit_vectors, axis=1)).max() < 1e-14
    # every cell is closed: faces plus box walls (interior cells: faces alone)
    s = face_sums(vor)
    np.testing.assert_allclose(s + vor.wall_vectors, 0.0, atol=1e-14)
    inner = closed(vor)
    assert inner.sum() > 300
    assert np.abs(s[inner]).max() < 1e-14
    # pyramid formula on closed cells: V_a = sum_b A_ab r_ab / 4
    pyr = np.zeros(vor.n)
    np.add.at(pyr, a, 0.25 * vor.face_lengths * vor.distances)
    np.add.at(pyr, b, 0.25 * vor.face_lengths * vor.distances)
    np.testing.assert_allclose(pyr[inner], vor.areas[inner], rtol=1e-12)


def test_box_areas_with_offset_box():
    box = (-3.0, 10.0, 2.0, 12.5)
    pts = random_cloud(400, SEED + 4, box)
    vor = Voronoi(pts, box=box)
    assert vor.areas.sum() == pytest.approx(5.0 * 2.5, rel=1e-12)
    np.testing.assert_allclose(face_sums(vor) + vor.wall_vectors, 0.0, atol=1e-13)


@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_scale_invariance(closure):
    """No absolute epsilon: scaling by a power of two scales every result exactly."""
    pts = random_cloud(300, SEED + 21)
    ref = Voronoi(pts, closure=closure)
    for e in (-30, 30):
        s = 2.0**e
        vor = Voronoi(pts * s, closure=closure, box=(0, 0, s, s))
        np.testing.assert_array_equal(vor.edges, ref.edges)
        np.testing.assert_array_equal(vor.areas, ref.areas * s * s)
        np.testing.assert_array_equal(vor.face_lengths, ref.face_lengths * s)
        np.testing.assert_array_equal(vor.c, ref.c * s)
    for s in (1e-9, 1e9):  # decimal scales round the input: agreement to round-off
        vor = Voronoi(pts * s, closure=closure, box=(0, 0, s, s))
        np.testing.assert_array_equal(vor.edges, ref.edges)
        np.testing.assert_allclose(vor.areas, ref.areas * s * s, rtol=1e-12)
        np.testing.assert_allclose(
            vor.face_lengths, ref.face_lengths * s, rtol=1e-10, atol=1e-14 * s
        )


@pytest.mark.parametrize("n", [8, 10, 13])
def test_regular_grid_cells_are_squares(n):
    pts, h = grid(n)
    for closure in ("box", "periodic"):
        vor = Voronoi(pts, closure=closure)
        np.testing.assert_allclose(vor.areas, h * h, rtol=1e-13)
        d = vor.unit_vectors
        diagonal = (np.abs(d[:, 0]) > 0.5) & (np.abs(d[:, 1]) > 0.5)
        # the diagonal of every cocircular square has a face of (round-off) zero length
        assert diagonal.any()
        assert vor.face_lengths[diagonal].max() <= 1e-13 * h
        np.testing.assert_allclose(vor.face_lengths[~diagonal], h, rtol=1e-13)
        assert (~diagonal).sum() == (2 * n * (n - 1) if closure == "box" else 2 * n * n)
        if n == 8:  # binary coordinates: exactly cocircular, exactly zero
            assert (vor.face_lengths[diagonal] == 0.0).all()


def ring(m):
    """Equispaced points on the unit square's perimeter, corners included (docs/definitions.md §4)."""
    t = np.arange(m) / m
    z, o = np.zeros(m), np.ones(m)
    return np.vstack([np.column_stack(c) for c in ((t, z), (o, t), (1 - t, o), (z, 1 - t))])


def test_box_with_boundary_ring_random_and_regular():
    """The convergence layouts: interior points plus a ring on the box walls."""
    pts = np.vstack([random_cloud(400, SEED + 20), ring(20)])
    vor = Voronoi(pts)
    assert vor.areas.sum() == pytest.approx(1.0, rel=1e-12)
    assert vor.areas.min() > 0
    np.testing.assert_allclose(face_sums(vor) + vor.wall_vectors, 0.0, atol=1e-14)
    # regular interior grid with spacing 1/(L+1) and the ring at the same spacing
    n_in = 10
    h = 1.0 / (n_in + 1)
    g = np.arange(1, n_in + 1) * h
    x, y = np.meshgrid(g, g)
    pts = np.vstack([np.column_stack([x.ravel(), y.ravel()]), ring(n_in + 1)])
    vor = Voronoi(pts)
    inner = np.arange(n_in * n_in)
    np.testing.assert_allclose(vor.areas[inner], h * h, rtol=1e-12)
    assert vor.areas.sum() == pytest.approx(1.0, rel=1e-12)
    gx, gy = vor.gradient()
    f = 2.0 * pts[:, 0] - pts[:, 1]
    np.testing.assert_allclose((gx @ f)[inner], 2.0, atol=1e-12)
    np.testing.assert_allclose((gy @ f)[inner], -1.0, atol=1e-12)
    lap = vor.covolume_laplacian()
    np.testing.assert_allclose((lap @ pts[:, 0] ** 2)[inner], 2.0, atol=1e-11)


# ---------------------------------------------------------------- periodic closure


@pytest.mark.parametrize("n, seed", [(5, SEED + 5), (60, SEED + 6), (1000, SEED + 7)])
def test_periodic_dual_matches_scipy_on_the_tiling(n, seed):
    pts = random_cloud(n, seed)
    vor = Voronoi(pts, closure="periodic")
    assert vor.areas.sum() == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(face_sums(vor), 0.0, atol=1e-14)
    assert (vor.wall_vectors == 0).all()
    # oracle: scipy on the 5x5 tiling, cells of the centre copy
    shifts = np.array([(i, j) for i in range(-2, 3) for j in range(-2, 3)], dtype=float)
    tiling = (pts[None, :, :] + shifts[:, None, :]).reshape(-1, 2)
    centre = int(np.flatnonzero((shifts == 0).all(axis=1))[0]) * n
    ref = ScipyVoronoi(tiling)
    for a in range(n):
        region = ref.regions[ref.point_region[centre + a]]
        assert -1 not in region
        assert vor.areas[a] == pytest.approx(polygon_area(ref.vertices[region]), rel=1e-11)
    # faces: each ridge of a centre point, keyed by (a, b, image shift)
    ours = {}
    for k, (a, b) in enumerate(vor.edges):
        img = pts[a] + vor.unit_vectors[k] * vor.distances[k]
        s = tuple(np.round(img - pts[b]).astype(int))
        ours[(int(a), int(b), s)] = vor.face_lengths[k]
        ours[(int(b), int(a), tuple(-np.array(s)))] = vor.face_lengths[k]
    checked = 0
    for (p, q), (v, w) in zip(ref.ridge_points, ref.ridge_vertices, strict=True):
        for i, j in ((p, q), (q, p)):
            if centre <= i < centre + n:
                a, b = i - centre, j % n
                s = tuple(np.round(tiling[j] - pts[b]).astype(int))
                length = np.linalg.norm(ref.vertices[v] - ref.vertices[w])
                if length > 1e-12:
                    assert ours[(a, b, s)] == pytest.approx(length, rel=1e-9)
                    checked += 1
    assert checked >= 2 * len(vor.edges) - 2 * (vor.face_lengths <= 1e-12).sum()


def test_periodic_single_point_and_offset_period():
    vor = Voronoi([[0.25, 0.75]], closure="periodic", box=(0, 0, 2, 1))
    assert vor.areas == pytest.approx([2.0], rel=1e-14)
    assert (vor.edges == 0).all()
    np.testing.assert_allclose(face_sums(vor), 0.0, atol=1e-15)
    box = (-1.0, 5.0, 1.0, 6.0)
    pts = random_cloud(200, SEED + 8, box)
    vor = Voronoi(pts, closure="periodic", box=box)
    assert vor.areas.sum() == pytest.approx(2.0, rel=1e-12)
    fm = vor.face_midpoints
    assert (fm[:, 0] >= -1).all() and (fm[:, 0] < 1).all()
    assert (fm[:, 1] >= 5).all() and (fm[:, 1] < 6).all()


# ---------------------------------------------------------------- volume derivatives


def fd_volume_gradient(pts, closure, cols, delta=1e-7):
    out = {}
    for b in cols:
        for k in range(2):
            p = pts.copy()
            p[b, k] += delta
            vp = Voronoi(p, closure=closure).areas
            p[b, k] -= 2 * delta
            vm = Voronoi(p, closure=closure).areas
            out[(b, k)] = (vp - vm) / (2 * delta)
    return out


@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_volume_gradient_matches_finite_differences(closure):
    pts = random_cloud(120, SEED + 9)
    vor = Voronoi(pts, closure=closure)
    dvx, dvy = vor.volume_gradient
    assert isinstance(dvx, sp.csr_array) and dvx.shape == (120, 120)
    dense = [dvx.toarray(), dvy.toarray()]
    # cells touching the walls and interior ones
    cols = [0, 1, 2, 3, 4, *np.argsort(pts[:, 0])[:3].tolist()]
    fd = fd_volume_gradient(pts, closure, cols)
    for (b, k), num in fd.items():
        col = dense[k][:, b]
        scale = np.abs(col).max()
        assert np.abs(col - num).max() <= 1e-6 * scale, (b, k)
    # the total area is fixed: columns sum to zero
    for m in dense:
        assert np.abs(m.sum(axis=0)).max() < 1e-14
    if closure == "periodic":  # translation invariance: rows sum to zero too
        for m in dense:
            assert np.abs(m.sum(axis=1)).max() < 1e-14


# ---------------------------------------------------------------- operators


@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_gradient_divergence_covolume_annihilate_constants(closure):
    pts = random_cloud(400, SEED + 10)
    one = np.ones(len(pts))
    gx, gy = voronoi_gradient(pts, closure=closure)
    dx, dy = voronoi_divergence(pts, closure=closure)
    for m in (gx, gy, dx, dy, covolume_laplacian(pts, closure=closure)):
        assert isinstance(m, sp.csr_array)
        assert np.abs(m @ one).max() < 1e-10


def test_gradient_exact_on_linear_fields_at_closed_cells():
    pts = random_cloud(600, SEED + 11)
    vor = Voronoi(pts)
    gx, gy = vor.gradient()
    p = 1.5 + 0.3 * pts[:, 0] - 2.0 * pts[:, 1]
    inner = closed(vor)
    np.testing.assert_allclose((gx @ p)[inner], 0.3, atol=1e-11)
    np.testing.assert_allclose((gy @ p)[inner], -2.0, atol=1e-11)
    # the printed eq. 5.2 (with sum_b A_ab u_ab = 0) gives the same on closed cells
    a, b = vor.edges.T
    q = np.sin(3 * pts[:, 0]) + pts[:, 1] ** 2
    g52 = np.zeros((vor.n, 2))
    A, u, c, r = vor.face_lengths[:, None], vor.unit_vectors, vor.c, vor.distances[:, None]
    np.add.at(g52, a, A * (u / 2 * (q[a] + q[b])[:, None] - c / r * (q[a] - q[b])[:, None]))
    np.add.at(g52, b, A * (-u / 2 * (q[a] + q[b])[:, None] - c / r * (q[b] - q[a])[:, None]))
    g52 /= vor.areas[:, None]
    np.testing.assert_allclose((gx @ q)[inner], g52[inner, 0], atol=1e-10)
    np.testing.assert_allclose((gy @ q)[inner], g52[inner, 1], atol=1e-10)


def test_regular_periodic_grid_linear_fields_exact_away_from_the_seam():
    pts, h = grid(16)
    vor = Voronoi(pts, closure="periodic")
    gx, gy = vor.gradient()
    dx, dy = vor.divergence()
    far = np.all((pts > h) & (pts < 1 - h), axis=1)
    assert far.sum() == 14 * 14
    p = 2.0 - pts[:, 0] + 4.0 * pts[:, 1]
    np.testing.assert_allclose((gx @ p)[far], -1.0, atol=1e-11)
    np.testing.assert_allclose((gy @ p)[far], 4.0, atol=1e-11)
    div = dx @ pts[:, 0] + dy @ pts[:, 1]
    np.testing.assert_allclose(div[far], 2.0, atol=1e-11)
    # a periodic field: on the grid the gradient is the central difference
    # (f(x + h) - f(x - h)) / (2h) everywhere, seam included
    f = np.sin(2 * np.pi * pts[:, 0])
    exact = (np.sin(2 * np.pi * (pts[:, 0] + h)) - np.sin(2 * np.pi * (pts[:, 0] - h))) / (2 * h)
    np.testing.assert_allclose(gx @ f, exact, atol=1e-11)
    np.testing.assert_allclose(gy @ f, 0.0, atol=1e-11)


def test_periodic_divergence_is_minus_adjoint_of_gradient():
    pts = random_cloud(300, SEED + 12)
    vor = Voronoi(pts, closure="periodic")
    v = sp.diags_array(vor.areas)
    for g, d in zip(vor.gradient(), vor.divergence(), strict=True):
        s = (v @ d + (v @ g).T).toarray()
        assert np.abs(s).max() <= 1e-13 * np.abs((v @ d).toarray()).max()


def test_covolume_laplacian_linear_and_quadratic():
    pts = random_cloud(600, SEED + 13)
    vor = Voronoi(pts)
    lap = vor.covolume_laplacian()
    inner = closed(vor)
    f = 1.0 + 2.0 * pts[:, 0] - 0.5 * pts[:, 1]
    assert np.abs((lap @ f)[inner]).max() < 1e-9
    gpts, _ = grid(12)
    vg = Voronoi(gpts)
    lap = vg.covolume_laplacian()
    inner = closed(vg)
    assert inner.sum() == 10 * 10
    x, y = gpts.T
    for f, exact in ((x * x, 2.0), (x * y, 0.0), (3 * y * y - x * x + x, 4.0)):
        np.testing.assert_allclose((lap @ f)[inner], exact, atol=1e-9)
    # sign (docs/definitions.md §9): f = -(x^2 + y^2) has a negative Laplacian
    assert ((lap @ -(x * x + y * y))[inner] < 0).all()


def test_divgrad_is_the_product():
    pts = random_cloud(200, SEED + 14)
    for closure in ("box", "periodic"):
        vor = Voronoi(pts, closure=closure)
        (gx, gy), (dx, dy) = vor.gradient(), vor.divergence()
        lap = voronoi_divgrad(pts, closure=closure)
        ref = (dx @ gx + dy @ gy).toarray()
        np.testing.assert_allclose(lap.toarray(), ref, atol=1e-10 * np.abs(ref).max())


def test_gradient_converges_on_random_points_divergence_does_not():
    """Document §5.2, fig. 5.2: L1 error of grad sin(2 pi x) ~ N^-1/2, divergence flat."""
    ns = np.array([256, 1024, 4096])
    eg, ed = [], []
    k = 2 * np.pi
    for n in ns:
        errs = []
        for seed in range(3):
            pts = random_cloud(n, SEED + 100 + seed)
            vor = Voronoi(pts, closure="periodic")
            p = np.sin(k * pts[:, 0])
            exact = k * np.cos(k * pts[:, 0])
            gx, gy = vor.gradient()
            dx, _ = vor.divergence()
            errs.append(
                (np.mean(np.abs(gx @ p - exact) + np.abs(gy @ p)), np.mean(np.abs(dx @ p - exact)))
            )
        eg.append(np.mean([e[0] for e in errs]))
        ed.append(np.mean([e[1] for e in errs]))
    slope_g = np.polyfit(np.log(ns), np.log(eg), 1)[0]
    slope_d = np.polyfit(np.log(ns), np.log(ed), 1)[0]
    assert -0.7 <= slope_g <= -0.3
    assert slope_d > -0.2


# ---------------------------------------------------------------- bad input


def test_bad_input():
    pts = random_cloud(20, SEED + 15)
    with pytest.raises(ValueError, match="closure"):
        Voronoi(pts, closure="none")
    with pytest.raises(ValueError, match="x1 > x0"):
        Voronoi(pts, box=(0, 0, -1, 1))
    with pytest.raises(ValueError, match="box"):
        Voronoi(pts, box=(0, 0, 1))
    with pytest.raises(ValueError, match="outside the box"):
        Voronoi(pts, box=(0, 0, 0.5, 1))
    with pytest.raises(ValueError, match="outside the period"):
        Voronoi(pts + 0.5, closure="periodic")
    with pytest.raises(ValueError, match="non-finite"):
        Voronoi(np.where(np.arange(40).reshape(20, 2) == 7, np.nan, pts))
    with pytest.raises(ValueError, match="shape"):
        Voronoi(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        Voronoi(pts[:2])
    with pytest.raises(partdiff.GeometryError, match="duplicates"):
        Voronoi(np.vstack([pts, pts[4:5]]))
    with pytest.raises(partdiff.GeometryError):
        Voronoi(np.column_stack([np.linspace(0.1, 0.9, 5), np.full(5, 0.5)]))


def test_operator_functions_equal_the_dual_object_operators():
    # voronoi_gradient & co. build the box dual on particles relabelled along the Hilbert
    # curve (Rust); the Voronoi object builds it in the caller's labels. Same matrices.
    pts = random_cloud(5000, SEED + 16)
    vor = Voronoi(pts)
    pairs = [
        (voronoi_gradient(pts), vor.gradient()),
        (voronoi_divergence(pts), vor.divergence()),
        ((voronoi_divgrad(pts),), (vor.divgrad(),)),
        ((covolume_laplacian(pts),), (vor.covolume_laplacian(),)),
    ]
    for got, want in pairs:
        for g, w in zip(got, want, strict=True):
            assert isinstance(g, sp.csr_array) and g.has_sorted_indices
            np.testing.assert_array_equal(g.indptr, w.indptr)
            np.testing.assert_array_equal(g.indices, w.indices)
            np.testing.assert_allclose(g.data, w.data, rtol=0, atol=1e-12 * abs(w.data).max())


def test_operator_functions_report_the_callers_indices():
    pts = random_cloud(3000, SEED + 17)
    dup = np.vstack([pts, pts[1234:1235]])
    with pytest.raises(partdiff.GeometryError, match="1234") as got:
        voronoi_divgrad(dup)
    with pytest.raises(partdiff.GeometryError) as want:
        Voronoi(dup)
    assert str(got.value) == str(want.value)
    out = pts.copy()
    out[2001] = (1.5, 0.5)
    with pytest.raises(ValueError, match="point 2001 .* outside the box"):
        covolume_laplacian(out)


@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_boundary_rows_are_empty_and_the_rest_unchanged(closure):
    pts = random_cloud(2000, SEED + 18)
    mask = np.random.default_rng(SEED).random(2000) < 0.1
    keep = np.flatnonzero(~mask)
    for f in (voronoi_divgrad, covolume_laplacian):
        full, cut = f(pts, closure=closure), f(pts, closure=closure, boundary=mask)
        assert cut[np.flatnonzero(mask)].nnz == 0
        np.testing.assert_array_equal(cut[keep].toarray(), full[keep].toarray())
    for f in (voronoi_gradient, voronoi_divergence):
        both = zip(f(pts, closure=closure), f(pts, closure=closure, boundary=mask), strict=True)
        for full, cut in both:
            assert cut[np.flatnonzero(mask)].nnz == 0
            np.testing.assert_array_equal(cut[keep].toarray(), full[keep].toarray())
