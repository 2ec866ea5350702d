"""Delaunay triangulation: scipy as oracle in general position, sanity checks on
degenerate inputs, the delaunator robustness fixtures, grid diagonals, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial import Delaunay as ScipyDelaunay

import partdiff
from partdiff.geometry.delaunay import Delaunay

FIXTURES = Path(__file__).parent / "fixtures" / "delaunator"
SEED = 20240607


def sorted_simplices(s: np.ndarray) -> np.ndarray:
    s = np.sort(s, axis=1)
    return s[np.lexsort(s.T[::-1])]


def grid(nx: int, ny: int, origin=(0.0, 0.0), u=(1.0, 0.0), v=(0.0, 1.0)) -> np.ndarray:
    """Points origin + i u + j v, index i * ny + j."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel()[:, None], j.ravel()[:, None]
    return np.asarray(origin) + i * np.asarray(u) + j * np.asarray(v)


def diagonals(tri: Delaunay, nx: int, ny: int) -> np.ndarray:
    """+1 where cell (i, j) is cut by (i,j)-(i+1,j+1), -1 for (i+1,j)-(i,j+1)."""
    edges = {tuple(e) for e in tri.edges.tolist()}
    out = np.zeros((nx - 1, ny - 1), dtype=int)
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b = i * ny + j, (i + 1) * ny + j + 1
            c, d = (i + 1) * ny + j, i * ny + j + 1
            main, anti = (a, b) in edges, (min(c, d), max(c, d)) in edges
            assert main != anti, (i, j)
            out[i, j] = 1 if main else -1
    return out


def check(points, **kw) -> Delaunay:
    tri = Delaunay(points, **kw)
    tri.sanity_check()
    return tri


@pytest.mark.parametrize("n", [3, 10, 100, 1000, 20000])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_triangles_as_scipy_in_general_position(n, seed):
    pts = np.random.default_rng(SEED + seed).random((n, 2))
    ours = check(pts)
    ref = ScipyDelaunay(pts)
    np.testing.assert_array_equal(sorted_simplices(ours.simplices), sorted_simplices(ref.simplices))
    # hull: same vertex set as Qhull's convex hull, counter-clockwise
    assert set(ours.hull.tolist()) == set(ConvexHull(pts).vertices.tolist())
    h = pts[ours.hull]
    area2 = np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])
    assert area2 > 0


def test_arrays_are_consistent():
    pts = np.random.default_rng(SEED).random((500, 2))
    tri = check(pts)
    s, nb = tri.simplices, tri.neighbors
    assert s.dtype == np.intp and nb.dtype == np.intp and tri.hull.dtype == np.intp
    # counter-clockwise
    a, b, c = pts[s[:, 0]], pts[s[:, 1]], pts[s[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (cross > 0).all()
    # neighbors[t, j] shares the edge opposite simplices[t, j]
    for t in range(len(s)):
        for j in range(3):
            u = nb[t, j]
            edge = set(s[t].tolist()) - {s[t, j]}
            if u == -1:
                continue
            assert edge <= set(s[u].tolist()) and t in nb[u]
    assert (nb == -1).sum() == tri.hull.size
    # the hull edges are exactly the edges with no neighbour, oriented as in the
    # triangles (counter-clockwise)
    tt, jj = np.nonzero(nb == -1)
    boundary = {(s[t, (j + 1) % 3], s[t, (j + 2) % 3]) for t, j in zip(tt, jj, strict=True)}
    assert boundary == {tuple(e) for e in tri.convex_hull.tolist()}
    # edges: i < j, sorted, unique, exactly the simplex edges
    e = tri.edges
    assert (e[:, 0] < e[:, 1]).all()
    assert len({tuple(x) for x in e.tolist()}) == len(e)
    np.testing.assert_array_equal(e, e[np.lexsort(e.T[::-1])])
    from_simplices = {tuple(sorted((t[k], t[(k + 1) % 3]))) for t in s.tolist() for k in range(3)}
    assert from_simplices == {tuple(x) for x in e.tolist()}
    # vertex_neighbor_vertices vs scipy (rows sorted here, unsorted in scipy)
    indptr, indices = tri.vertex_neighbor_vertices
    sp, si = ScipyDelaunay(pts).vertex_neighbor_vertices
    for i in range(len(pts)):
        row = indices[indptr[i] : indptr[i + 1]]
        np.testing.assert_array_equal(row, np.sort(si[sp[i] : sp[i + 1]]))
    # points: a read-only copy, also of a view; the caller's array stays writeable
    assert not tri.points.flags.writeable
    np.testing.assert_array_equal(tri.points, pts)
    assert not np.shares_memory(tri.points, pts) and pts.flags.writeable
    view = pts[:300]
    assert not np.shares_memory(check(view).points, pts)
    assert tri.npoints == 500 and tri.nsimplex == len(s)


def test_points_and_merged_are_frozen_views_that_outlive_the_triangulation():
    # points and merged are views of the Rust triangulation's own arrays (not second
    # copies): read-only for good, and valid after the Delaunay object is gone
    import gc

    pts = np.random.default_rng(3).random((400, 2))
    dup = np.vstack([pts, pts[:7]])
    tri = Delaunay(dup, duplicates="merge")
    p, m = tri.points, tri.merged
    for a in (p, m):
        assert not a.flags.writeable and not a.flags.owndata
        with pytest.raises(ValueError, match="WRITEABLE"):
            a.flags.writeable = True
    del tri
    gc.collect()
    np.testing.assert_array_equal(p, dup)
    np.testing.assert_array_equal(m, np.r_[np.arange(400), np.arange(7)])
    # simplices and neighbors stay writeable copies, as scipy's (whose tests sort them)
    t2 = Delaunay(pts)
    assert t2.simplices.flags.writeable and t2.neighbors.flags.writeable


def test_find_simplex_against_scipy():
    rng = np.random.default_rng(SEED + 7)
    pts = rng.random((2000, 2))
    tri = check(pts)
    ref = ScipyDelaunay(pts)
    q = rng.random((5000, 2)) * 1.4 - 0.2
    ours = tri.find_simplex(q)
    theirs = ref.find_simplex(q)
    np.testing.assert_array_equal(ours == -1, theirs == -1)
    inside = ours >= 0
    np.testing.assert_array_equal(
        np.sort(tri.simplices[ours[inside]], axis=1), np.sort(ref.simplices[theirs[inside]], axis=1)
    )
    # shape (..., 2) -> (...)
    assert tri.find_simplex(q.reshape(50, 100, 2)).shape == (50, 100)
    assert tri.find_simplex([0.5, 0.5]).shape == ()
    assert tri.find_simplex(np.empty((0, 2))).shape == (0,)
    # grid vertices and edge midpoints (on triangle boundaries) are found
    g = grid(6, 6)
    gt = check(g)
    assert (gt.find_simplex(g) >= 0).all()
    assert (gt.find_simplex(g[:-1] + [0.5, 0.0]) >= 0).sum() > 0
    assert gt.find_simplex([[2.5, -1e-300]]).tolist() == [-1]


@pytest.mark.parametrize(
    ("nx", "ny", "origin", "u", "v"),
    [
        (2, 2, (0.0, 0.0), (1.0, 0.0), (0.0, 1.0)),
        (40, 30, (0.0, 0.0), (1.0, 0.0), (0.0, 1.0)),
        (25, 25, (-1.0e3, 7.25), (0.5, 0.0), (0.0, 0.5)),
        (20, 31, (3.0, -2.0), (0.0, 0.25), (0.25, 0.0)),
        (20, 20, (100.0, 100.0), (4.0, 3.0), (-3.0, 4.0)),  # exactly rotated
    ],
)
def test_regular_grid_same_diagonal_everywhere(nx, ny, origin, u, v):
    tri = check(grid(nx, ny, origin, u, v))
    assert tri.nsimplex == 2 * (nx - 1) * (ny - 1)
    assert tri.hull.size == 2 * (nx + ny) - 4
    d = diagonals(tri, nx, ny)
    assert (d == d.flat[0]).all()


def test_unit_grid_uses_anti_diagonal():
    assert (diagonals(check(grid(7, 5)), 7, 5) == -1).all()


def test_perturbed_rotated_offset_and_scaled_grids():
    rng = np.random.default_rng(SEED + 1)
    g = grid(50, 50) / 51.0 + 1 / 51.0
    check(g + (rng.random(g.shape) - 0.5) * 0.1 / 51.0)
    for angle in (0.3, 1e-9, np.pi / 4):
        c, s = np.cos(angle), np.sin(angle)
        check(grid(30, 20, (0.1, 0.2), (c, s), (-s, c)))
    # Qhull returns 2 triangles for this one
    tri = check(grid(60, 50, (1e6, 1e6), (1e-3, 0.0), (0.0, 1e-3)))
    assert tri.hull.size == 2 * (60 + 50) - 4
    for scale in (1e-9, 1e9):
        check(grid(30, 30) * scale)
        pts = rng.random((3000, 2))
        ref = sorted_simplices(check(pts).simplices)
        np.testing.assert_array_equal(sorted_simplices(check(pts * scale).simplices), ref)


def test_duplicates_merge_and_raise():
    g = grid(10, 10)
    pts = np.vstack([g, g[[42, 7, 42]]])
    with pytest.raises(partdiff.GeometryError, match=r"42 and 100"):
        Delaunay(pts)
    tri = check(pts, duplicates="merge")
    np.testing.assert_array_equal(tri.merged[100:], [42, 7, 42])
    np.testing.assert_array_equal(tri.merged[:100], np.arange(100))
    assert not np.isin([100, 101, 102], tri.simplices).any()
    np.testing.assert_array_equal(
        sorted_simplices(tri.simplices), sorted_simplices(check(g).simplices)
    )
    assert (tri.vertex_neighbor_vertices[0][100:] == tri.vertex_neighbor_vertices[0][-1]).all()


def test_collinear_plus_one_and_points_on_hull_edges():
    for n in (2, 3, 10, 100):
        line = np.column_stack([np.arange(n), 2.0 * np.arange(n)])
        tri = check(np.vstack([line, [[0.0, 1.0]]]))
        assert tri.nsimplex == n - 1 and tri.hull.size == n + 1
        check(np.vstack([[[1e6, -1e6]], line]))
    # a square with points on every edge and a diagonal run inside
    t = np.arange(1.0, 4.0)
    pts = np.vstack(
        [[[0, 0], [4, 0], [4, 4], [0, 4]]]
        + [
            np.column_stack(c)
            for c in ((t, 0 * t), (0 * t + 4, t), (t, 0 * t + 4), (0 * t, t), (t, t))
        ]
    )
    tri = check(pts)
    assert tri.hull.size == 16


def test_clusters():
    rng = np.random.default_rng(SEED + 3)
    parts = [rng.random(2) * 1e3 + 10.0 ** -(k % 10) * rng.random((200, 2)) for k in range(20)]
    check(np.vstack(parts))


FIXTURE_NAMES = sorted(p.stem for p in FIXTURES.glob("*.json"))


def test_fixture_folder_is_complete():
    assert len(FIXTURE_NAMES) == 16


@pytest.mark.parametrize("name", FIXTURE_NAMES)
def test_delaunator_fixtures(name):
    pts = np.asarray(json.loads((FIXTURES / f"{name}.json").read_text()), dtype=float)
    tri = check(pts, duplicates="merge")
    distinct = np.unique(pts + 0.0, axis=0).shape[0]
    assert (tri.merged == np.arange(len(pts))).sum() == distinct


@pytest.mark.parametrize("scale", [1e-9, 1e-2, 1e2, 1e9])
def test_robust1_rescaled(scale):
    pts = np.asarray(json.loads((FIXTURES / "robust1.json").read_text()), dtype=float)
    check(pts * scale, duplicates="merge")


def test_bad_input():
    with pytest.raises(ValueError, match="shape"):
        Delaunay(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        Delaunay([[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="non-finite"):
        Delaunay([[0, 0], [1, np.nan], [0, 1]])
    with pytest.raises(ValueError, match="numeric"):
        Delaunay([["a", "b"], [1, 1], [0, 1]])
    with pytest.raises(partdiff.GeometryError, match="collinear"):
        Delaunay([[0, 0], [1, 1], [2, 2], [-3, -3]])
    assert issubclass(partdiff.GeometryError, ValueError)
    with pytest.raises(ValueError, match="duplicates must be"):
        Delaunay(grid(3, 3), duplicates="drop")
    # only two distinct points once merged
    with pytest.raises(ValueError, match="at least 3"):
        Delaunay([[0, 0], [1, 0], [0, 0]], duplicates="merge")
    tri = Delaunay(grid(3, 3))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        tri.find_simplex(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        tri.find_simplex([[np.inf, 0.0]])


def test_non_contiguous_and_integer_input():
    g = grid(8, 9)
    wide = np.zeros((len(g), 4))
    wide[:, ::2] = g
    a = check(wide[:, ::2])
    b = check(g.astype(np.int64))
    np.testing.assert_array_equal(a.simplices, b.simplices)
