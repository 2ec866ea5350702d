"""scipy.spatial parity: KDTree, Delaunay and Voronoi against scipy and brute force."""

from __future__ import annotations

import copy
import itertools
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import Delaunay as SciDelaunay
from scipy.spatial import Voronoi as SciVoronoi
from scipy.spatial import cKDTree

from partdiff import Delaunay, KDTree, Voronoi

SEED = 4242


def brute(a, b, p, boxsize=None):
    """All distances between rows of a and b (Minkowski p, minimum image)."""
    diff = np.abs(a[:, None, :] - b[None, :, :])
    if boxsize is not None:
        L = np.broadcast_to(boxsize, diff.shape[-1])
        per = L > 0
        diff[..., per] = np.minimum(diff[..., per], L[per] - diff[..., per])
    if p == np.inf:
        return diff.max(axis=-1)
    if p == 1:
        return diff.sum(axis=-1)
    if p == 2:
        return np.sqrt((diff**2).sum(axis=-1))
    return (diff**p).sum(axis=-1) ** (1.0 / p)


# ---------------------------------------------------------------------------- KDTree


@pytest.mark.parametrize("m", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("p", [1, 2, 3.5, np.inf])
@pytest.mark.parametrize("boxsize", [None, 1.0])
def test_query_p_and_boxsize_match_scipy(m, p, boxsize):
    rng = np.random.default_rng(SEED + m)
    pts = rng.random((700, m))
    q = rng.uniform(-1.5, 2.5, (300, m)) if boxsize else rng.uniform(-0.2, 1.2, (300, m))
    tree = KDTree(pts, boxsize=boxsize, leafsize=5)
    ref = cKDTree(pts, boxsize=boxsize)
    d, i = tree.query(q, k=6, p=p)
    ds, is_ = ref.query(q, k=6, p=p)
    np.testing.assert_allclose(d, ds, rtol=1e-12)
    np.testing.assert_array_equal(i, is_)
    # the distances are the brute-force ones of the reported points
    qw = np.mod(q, boxsize) if boxsize else q
    full = brute(qw, pts, p, boxsize)
    np.testing.assert_allclose(np.take_along_axis(full, i, axis=1), d, rtol=1e-12)
    # distance_upper_bound is strict, and k as a list selects ranks
    d2, i2 = tree.query(q, k=[2, 5], p=p, distance_upper_bound=0.3)
    keep = d[:, [1, 4]] < 0.3
    np.testing.assert_array_equal(np.where(keep, d[:, [1, 4]], np.inf), d2)
    np.testing.assert_array_equal(np.where(keep, i[:, [1, 4]], len(pts)), i2)


@pytest.mark.parametrize("eps", [0.1, 1.0])
def test_query_eps_guarantee(eps):
    rng = np.random.default_rng(SEED)
    pts = rng.standard_normal((3000, 3))
    q = rng.standard_normal((500, 3))
    tree = KDTree(pts)
    exact, _ = tree.query(q, k=8)
    approx, ia = tree.query(q, k=8, eps=eps)
    assert (approx <= exact * (1 + eps) * (1 + 1e-12)).all()
    # reported distances are true distances of the reported points
    np.testing.assert_allclose(np.linalg.norm(pts[ia] - q[:, None], axis=-1), approx, rtol=1e-12)


@pytest.mark.parametrize("p", [1, 2, np.inf])
@pytest.mark.parametrize("boxsize", [None, [1.0, 0.0, 1.0]])
def test_ball_point_matches_scipy(p, boxsize):
    rng = np.random.default_rng(SEED + 1)
    pts = rng.random((2000, 3))
    q = rng.random((400, 3))
    r = rng.uniform(0, 0.2, 400)
    tree = KDTree(pts, boxsize=boxsize)
    ref = cKDTree(pts, boxsize=boxsize)
    got = tree.query_ball_point(q, r, p=p)
    want = ref.query_ball_point(q, r, p=p, return_sorted=True)
    assert got.shape == (400,) and got.dtype == object
    assert [list(g) for g in got] == [list(w) for w in want]
    np.testing.assert_array_equal(
        tree.query_ball_point(q, r, p=p, return_length=True), [len(w) for w in want]
    )
    _, indices = tree.query_radius(q, r, p=p)
    assert indices.tolist() == list(itertools.chain.from_iterable(want))
    # single point and an (a, b, m) batch with broadcast radii
    assert tree.query_ball_point(q[0], r[0], p=p) == list(want[0])
    batch = tree.query_ball_point(q[:6].reshape(2, 3, 3), np.array([[0.1], [0.2]]), p=p)
    assert batch.shape == (2, 3)
    assert batch[1, 2] == sorted(ref.query_ball_point(q[5], 0.2, p=p))


def test_ball_point_eps_bounds():
    rng = np.random.default_rng(SEED + 2)
    pts = rng.random((3000, 2))
    q = rng.random((300, 2))
    tree = KDTree(pts, leafsize=4)
    eps, r = 0.3, 0.05
    d = brute(q, pts, 2)
    for a, row in enumerate(tree.query_ball_point(q, r, eps=eps)):
        inside = np.zeros(len(pts), bool)
        inside[row] = True
        assert (d[a, inside] <= r * (1 + eps)).all()
        assert (d[a, ~inside] > r / (1 + eps)).all()


@pytest.mark.parametrize("p", [1, 2, np.inf])
@pytest.mark.parametrize("boxsize", [None, 1.0])
def test_pairs_sparse_and_counts_match_scipy(p, boxsize):
    rng = np.random.default_rng(SEED + 3)
    a = rng.random((800, 2))
    b = rng.random((500, 2))
    ta, tb = KDTree(a, boxsize=boxsize), KDTree(b, boxsize=boxsize)
    ra, rb = cKDTree(a, boxsize=boxsize), cKDTree(b, boxsize=boxsize)
    r = 0.07
    assert ta.query_pairs(r, p=p) == ra.query_pairs(r, p=p)
    arr = ta.query_pairs(r, p=p, output_type="ndarray")
    assert arr.dtype == np.intp and (arr[:, 0] < arr[:, 1]).all()
    assert arr.tolist() == sorted(map(list, ra.query_pairs(r, p=p)))
    m = ta.sparse_distance_matrix(tb, r, p=p, output_type="coo_matrix")
    ms = ra.sparse_distance_matrix(rb, r, p=p, output_type="coo_matrix")
    np.testing.assert_allclose(m.toarray(), ms.toarray(), rtol=1e-13)
    dist = brute(a, b, p, boxsize)
    np.testing.assert_array_equal(m.toarray() > 0, (dist <= r) & (dist > 0))
    rec = ta.sparse_distance_matrix(tb, r, p=p, output_type="ndarray")
    assert rec.dtype.names == ("i", "j", "v")
    np.testing.assert_array_equal(dist[rec["i"], rec["j"]], rec["v"])
    assert len(rec) == int((dist <= r).sum())
    radii = np.array([0.2, 0.0, 0.05, 0.1, 0.05])
    wa, wb = rng.random(len(a)), rng.random(len(b))
    np.testing.assert_array_equal(
        ta.count_neighbors(tb, radii, p=p), rb.count_neighbors(ra, radii, p=p)
    )
    want = [(np.outer(wa, wb) * (dist <= x)).sum() for x in radii]
    got = ta.count_neighbors(tb, radii, p=p, weights=(wa, wb))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    srt = np.sort(radii)
    nc = ta.count_neighbors(tb, srt, p=p, cumulative=False)
    c = ta.count_neighbors(tb, srt, p=p)
    assert nc.dtype == np.intp
    np.testing.assert_array_equal(np.cumsum(nc), c)
    assert ta.count_neighbors(tb, 0.1, p=p) == int((dist <= 0.1).sum())


def test_empty_tree_as_scipy():
    t = KDTree(np.zeros((0, 3)))
    assert (t.n, t.m) == (0, 3)
    d, i = t.query(np.ones((2, 3)), k=2)
    assert np.isinf(d).all() and (i == 0).all() and i.shape == (2, 2)
    assert t.query_ball_point([1.0, 1.0, 1.0], 0.3) == []
    assert t.query_ball_point(np.ones((4, 3)), 0.3, return_length=True).tolist() == [0] * 4
    assert t.query_pairs(1.0) == set()
    np.testing.assert_array_equal(t.count_neighbors(t, [0.0, 1.0]), [0, 0])
    assert t.sparse_distance_matrix(t, 0.3).shape == (0, 0)
    full = KDTree(np.ones((5, 3)))
    assert full.query_ball_tree(t, 1.0) == [[]] * 5
    assert t.query_ball_tree(full, 1.0) == []


def test_data_view_is_kept_once_and_read_only():
    pts = np.random.default_rng(0).random((50, 2))
    t = KDTree(pts)
    assert t.data is t.data
    assert not t.data.flags.writeable
    pts[:] = 0  # the tree owns its copy
    assert t.data.max() > 0
    np.testing.assert_array_equal(t.maxes, t.data.max(axis=0))


def test_boxsize_validation():
    with pytest.raises(ValueError, match=r"\[0, boxsize\)"):
        KDTree([[0.5, 1.0]], boxsize=1.0)
    with pytest.raises(ValueError, match="boxsize must be finite"):
        KDTree([[0.5, 0.5]], boxsize=[1.0, -1.0])
    with pytest.raises(ValueError, match="one entry per dimension"):
        KDTree([[0.5, 0.5]], boxsize=[1.0, 1.0, 1.0])
    t = KDTree([[0.5, 7.0]], boxsize=[1.0, 0.0])
    np.testing.assert_array_equal(t.boxsize, [1.0, 0.0])
    with pytest.raises(ValueError, match="same boxsize"):
        t.count_neighbors(KDTree([[0.5, 7.0]]), 1.0)


def test_bad_arguments_raise():
    t = KDTree(np.random.default_rng(1).random((20, 2)))
    with pytest.raises(ValueError, match="p must satisfy"):
        t.query([0.5, 0.5], p=0.5)
    with pytest.raises(ValueError, match="eps must be finite"):
        t.query([0.5, 0.5], eps=-1)
    with pytest.raises(ValueError, match="k must be an integer or"):
        t.query([0.5, 0.5], k=None)
    with pytest.raises(ValueError, match="output_type"):
        t.query_pairs(0.1, output_type="list")
    with pytest.raises(ValueError, match="output_type"):
        t.sparse_distance_matrix(t, 0.1, output_type="csr")
    with pytest.raises(ValueError, match="non-decreasing"):
        t.count_neighbors(t, [0.2, 0.1], cumulative=False)
    with pytest.raises(ValueError, match="single weights array"):
        t.count_neighbors(KDTree(t.data), 0.1, weights=np.ones(20))
    with pytest.raises(TypeError, match="partdiff KDTree"):
        t.query_ball_tree(cKDTree(t.data), 0.1)
    with pytest.raises(ValueError, match="dimension"):
        t.query_ball_tree(KDTree(np.zeros((3, 3))), 0.1)
    with pytest.raises(ValueError, match="d in"):
        KDTree(np.zeros((4, 7)))


def test_workers_give_identical_pair_results():
    rng = np.random.default_rng(9)
    pts = rng.random((20000, 2))
    t = KDTree(pts)
    w = rng.random(len(pts))
    r = [0.002, 0.005, 0.01]
    one = t._tree.count_neighbors(t._tree, np.array(r), 1, 2.0, w, w)
    many = t._tree.count_neighbors(t._tree, np.array(r), 3, 2.0, w, w)
    np.testing.assert_array_equal(one, many)
    assert t._tree.query_pairs(0.01, 1, 2.0, 0.0).tolist() == t.query_pairs(
        0.01, output_type="ndarray"
    ).tolist()


# -------------------------------------------------------------------------- Delaunay


def test_delaunay_transform_and_barycentric_as_scipy():
    rng = np.random.default_rng(SEED + 5)
    pts = rng.random((400, 2))
    tri = Delaunay(pts)
    T = tri.transform
    assert T.shape == (tri.nsimplex, 3, 2)
    # the transform maps each triangle's own vertices to the unit barycentric vectors
    v = pts[tri.simplices]
    c = np.einsum("sij,skj->ski", T[:, :2], v - T[:, None, 2])
    bary = np.concatenate([c, 1 - c.sum(-1, keepdims=True)], -1)
    np.testing.assert_allclose(bary, np.broadcast_to(np.eye(3), bary.shape), atol=1e-10)
    # scipy's transform of the same triangles (its own simplices matched as sets)
    ref = SciDelaunay(pts)
    key = {tuple(sorted(s)): k for k, s in enumerate(ref.simplices.tolist())}
    assert set(key) == {tuple(sorted(s)) for s in tri.simplices.tolist()}
    for k in range(0, tri.nsimplex, 37):
        s = tri.simplices[k]
        ks = key[tuple(sorted(s))]
        x = pts[s].mean(axis=0) + 0.01
        mine = T[k, :2] @ (x - T[k, 2])
        mine = dict(zip(s.tolist(), np.append(mine, 1 - mine.sum()), strict=True))
        theirs = ref.transform[ks, :2] @ (x - ref.transform[ks, 2])
        theirs = dict(zip(ref.simplices[ks].tolist(), np.append(theirs, 1 - theirs.sum()), strict=True))
        for vtx in mine:
            assert abs(mine[vtx] - theirs[vtx]) < 1e-10


def test_degenerate_pointset_barycentric_checks_of_scipy():
    """scipy's test_degenerate_barycentric_transforms without Qhull's NaN count: a NaN
    transform only for slivers, centroids at barycentric 1/3, found by find_simplex."""
    from pathlib import Path

    path = Path(__file__).parent / "scipy_compat" / "data" / "degenerate_pointset.npz"
    with np.load(path) as data:
        pts = data["c"]
    tri = Delaunay(pts, duplicates="merge")
    T = tri.transform
    bad = np.isnan(T[:, 0, 0])
    assert 0 < bad.sum() < 0.01 * tri.nsimplex
    v = pts[tri.simplices]
    centroids = v.mean(axis=1)
    c = np.einsum("sij,sj->si", T[:, :2], centroids - T[:, 2])
    assert (np.abs(c[~bad] - 1 / 3) / (1 / 3) < 0.1).all()
    q = v[:, :2] - v[:, 2:]
    volume = np.abs(q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] * q[:, 1, 0])
    assert (volume[bad] < np.sqrt(np.finfo(float).eps)).all()
    assert (tri.find_simplex(centroids)[~bad] != -1).all()


def test_delaunay_vertex_to_simplex_coplanar_and_find_simplex_tol():
    rng = np.random.default_rng(SEED + 6)
    pts = rng.random((60, 2))
    pts = np.vstack([pts, pts[:7]])  # seven duplicates
    tri = Delaunay(pts, duplicates="merge")
    v2s = tri.vertex_to_simplex
    assert all(tri.merged[i] in tri.simplices[v2s[i]] for i in range(len(pts)))
    cop = tri.coplanar
    assert cop.shape == (7, 3)
    np.testing.assert_array_equal(cop[:, 0], np.arange(60, 67))
    np.testing.assert_array_equal(cop[:, 2], np.arange(7))
    # a point just outside a hull edge is found with a tolerance only
    a, b = pts[tri.hull[0]], pts[tri.hull[1]]
    nrm = np.array([b[1] - a[1], a[0] - b[0]])  # outward for a counter-clockwise hull
    x = 0.5 * (a + b) + 1e-9 * nrm / np.linalg.norm(nrm)
    assert tri.find_simplex(x) == -1
    assert tri.find_simplex(x, tol=1e-9) == -1  # the coordinate is about -3e-6
    s = tri.find_simplex(x, tol=1e-3)
    assert s >= 0 and {tri.hull[0], tri.hull[1]} <= set(tri.simplices[s].tolist())
    assert tri.find_simplex(x, bruteforce=True) == -1


def test_delaunay_plane_distance_is_the_incircle_sign():
    rng = np.random.default_rng(SEED + 7)
    pts = rng.random((50, 2))
    tri = Delaunay(pts)
    x = rng.random(2)
    d = tri.plane_distance(x)
    v = pts[tri.simplices]
    centre = np.array([_circumcentre(*t) for t in v])
    rad = np.linalg.norm(v[:, 0] - centre, axis=1)
    inside = np.linalg.norm(x - centre, axis=1) < rad
    np.testing.assert_array_equal(d > 0, inside)  # below the lifted plane
    np.testing.assert_allclose(np.linalg.norm(tri.equations[:, :3], axis=1), 1.0)


def _circumcentre(a, b, c):
    m = np.array([b - a, c - a])
    rhs = 0.5 * np.array([(b - a) @ (b - a), (c - a) @ (c - a)])
    return a + np.linalg.solve(m, rhs)


# --------------------------------------------------------------------------- Voronoi


def test_voronoi_diagram_matches_scipy():
    rng = np.random.default_rng(SEED + 8)
    pts = rng.random((200, 2))
    vor = Voronoi(pts, closure="unbounded")
    ref = SciVoronoi(pts)
    # same vertices (matched by position)
    order = np.lexsort(vor.vertices.T[::-1])
    rorder = np.lexsort(ref.vertices.T[::-1])
    np.testing.assert_allclose(vor.vertices[order], ref.vertices[rorder], atol=1e-9)
    to_ref = np.empty(len(order), dtype=np.intp)
    to_ref[order] = rorder
    to_ref_v = dict(enumerate(to_ref.tolist()))
    to_ref_v[-1] = -1
    mine = {tuple(p): sorted(to_ref_v[v] for v in rv)
            for p, rv in zip(vor.ridge_points.tolist(), vor.ridge_vertices, strict=True)}
    theirs = {tuple(sorted(p)): sorted(rv) for p, rv in zip(ref.ridge_points.tolist(),
                                                          ref.ridge_vertices, strict=True)}
    assert mine == theirs
    for a in range(len(pts)):
        got = [to_ref_v[v] for v in vor.regions[vor.point_region[a]]]
        want = ref.regions[ref.point_region[a]]
        assert sorted(got) == sorted(want)
        if -1 not in got:  # closed regions: the same cycle, counter-clockwise here
            poly = vor.vertices[vor.regions[a]]
            x, y = poly.T
            assert (x * np.roll(y, -1) - np.roll(x, -1) * y).sum() > 0


def test_voronoi_grid_merges_cocircular_vertices():
    g = np.arange(3.0)
    pts = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    vor = Voronoi(pts, closure="unbounded")
    assert sorted(map(tuple, vor.vertices.tolist())) == [
        (0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)]
    assert len(vor.ridge_points) == 12
    assert sum(-1 in rv for rv in vor.ridge_vertices) == 8


def test_voronoi_plot_2d_works():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import voronoi_plot_2d

    vor = Voronoi(np.random.default_rng(3).random((40, 2)))
    fig = voronoi_plot_2d(vor)
    assert len(fig.axes[0].collections) >= 2  # finite and infinite ridges
    plt.close(fig)


@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_voronoi_cells_are_the_dual_cells(closure):
    rng = np.random.default_rng(SEED + 9)
    pts = rng.random((300, 2))
    vor = Voronoi(pts, closure=closure)
    indptr, verts = vor.cells
    assert indptr.shape == (301,) and verts.shape == (indptr[-1], 2)
    for a in range(len(pts)):
        poly = verts[indptr[a] : indptr[a + 1]]
        x, y = poly.T
        area = 0.5 * (x * np.roll(y, -1) - np.roll(x, -1) * y).sum()
        assert area == pytest.approx(vor.areas[a], rel=1e-10, abs=1e-14)
        # the particle is inside its cell, and every corner is nearest to it
        # (minimum image for the periodic closure)
        c = poly.mean(axis=0)
        assert np.linalg.norm(c - pts[a]) < 0.5
    if closure == "box":
        assert verts.min() >= -1e-15 and verts.max() <= 1 + 1e-15
        ref = KDTree(pts)
    else:
        ref = KDTree(pts, boxsize=1.0)
    d, _ = ref.query(verts, k=1)
    owner = np.repeat(np.arange(len(pts)), np.diff(indptr))
    own = np.linalg.norm(
        (verts - pts[owner] + 0.5) % 1.0 - 0.5 if closure == "periodic" else verts - pts[owner],
        axis=1,
    )
    np.testing.assert_allclose(own, d, rtol=1e-9, atol=1e-12)


def test_voronoi_unbounded_has_no_dual():
    vor = Voronoi(np.random.default_rng(1).uniform(-5, 5, (30, 2)), closure="unbounded")
    with pytest.raises(AttributeError, match="closed diagram"):
        _ = vor.areas
    with pytest.raises(ValueError, match="closed diagram"):
        vor.gradient()
    with pytest.raises(ValueError, match="closed diagram"):
        _ = vor.cells


# ------------------------------------------------------------------ pickling, deepcopy


def _answers(obj, q):
    if isinstance(obj, KDTree):
        return obj.query(q, k=4)[1].tolist(), sorted(obj.query_pairs(0.05))
    if isinstance(obj, Delaunay):
        return obj.simplices.tolist(), obj.find_simplex(q).tolist()
    return obj.areas.tolist(), obj.ridge_points.tolist(), obj.cells[1].tolist()


def _in_worker(blob):
    obj, q = pickle.loads(blob)
    return _answers(obj, q)


def _objects():
    rng = np.random.default_rng(SEED + 10)
    pts = rng.random((300, 2))
    return [
        KDTree(pts, leafsize=7),
        KDTree(pts, boxsize=1.0),
        KDTree(np.hstack([pts, pts[:, :1]])[:, :3]),
        Delaunay(np.vstack([pts, pts[:3]]), duplicates="merge"),
        Voronoi(pts),
        Voronoi(pts, closure="periodic"),
    ], rng.random((50, 2))


def test_pickle_and_deepcopy_round_trips_in_worker_processes():
    objs, q = _objects()
    qs = [q if o.__class__ is not KDTree or o.m == 2 else np.hstack([q, q[:, :1]]) for o in objs]
    blobs = [pickle.dumps((o, x)) for o, x in zip(objs, qs, strict=True)]
    # "spawn": a child forked from a process whose rayon pool already runs would
    # deadlock in its first parallel call (docs/scipy-parity.md, worker processes)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        remote = list(ex.map(_in_worker, blobs))
    for o, x, r in zip(objs, qs, remote, strict=True):
        assert _answers(o, x) == r
        c = copy.deepcopy(o)
        assert c is not o and _answers(c, x) == _answers(o, x)
    t = objs[1]
    assert pickle.loads(pickle.dumps(t)).boxsize.tolist() == [1.0, 1.0]


def test_sparse_outputs_types():
    t = KDTree(np.random.default_rng(2).random((40, 2)))
    assert isinstance(t.sparse_distance_matrix(t, 0.2), sp.dok_matrix)
    assert isinstance(t.sparse_distance_matrix(t, 0.2, output_type="coo_matrix"), sp.coo_matrix)
    dct = t.sparse_distance_matrix(t, 0.2, output_type="dict")
    assert all(dct[(i, i)] == 0.0 for i in range(40))
