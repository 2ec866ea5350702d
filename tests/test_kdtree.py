"""KDTree and local_h against scipy.spatial.cKDTree and brute force on seeded clouds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from partdiff.geometry.kdtree import KDTree, local_h

SEED = 20261212


def brute_knn(pts, q, k):
    """(d, i) of the k nearest by (distance, index), padded with (inf, n)."""
    d = cdist(q, pts)
    order = np.argsort(d, axis=1, kind="stable")[:, :k]  # stable: ties by index
    dk = np.take_along_axis(d, order, axis=1)
    pad = k - dk.shape[1]
    if pad > 0:
        dk = np.hstack([dk, np.full((len(q), pad), np.inf)])
        order = np.hstack([order, np.full((len(q), pad), len(pts))])
    return dk, order


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("n", [1, 7, 500, 4000])
def test_query_matches_scipy_and_brute_force(dim, n):
    rng = np.random.default_rng(SEED + 10 * dim + n)
    pts = rng.random((n, dim))
    q = np.vstack([pts[:300], rng.uniform(-0.2, 1.2, (2500, dim))])
    tree = KDTree(pts)
    ref = cKDTree(pts)
    ks = (1, 2, 7, n + 2) if n <= 500 else (1, 2, 7)
    dball, iball = brute_knn(pts, q, max(ks))
    for k in ks:
        d, i = tree.query(q, k=k)
        ds, is_ = ref.query(q, k=k)
        np.testing.assert_allclose(d, ds, rtol=1e-12, atol=0)
        db, ib = dball[:, :k], iball[:, :k]
        if k == 1:
            db, ib = db[:, 0], ib[:, 0]
        np.testing.assert_allclose(d, db, rtol=1e-12, atol=1e-300)
        # random clouds have no ties, so the indices are those of scipy as well
        np.testing.assert_array_equal(i, is_)
        np.testing.assert_array_equal(i, ib)
        assert i.dtype == np.intp


def test_grid_ties_by_index():
    g = np.arange(12.0)
    pts = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    tree = KDTree(pts, leafsize=3)
    q = np.vstack([pts, pts[:50] + 0.5])
    d, i = tree.query(q, k=9)
    db, ib = brute_knn(pts, q, 9)
    np.testing.assert_array_equal(i, ib)
    np.testing.assert_array_equal(d, db)
    # radius exactly 1 on the unit grid is inclusive (scipy's query_ball_point is too)
    indptr, indices = tree.query_radius(pts, 1.0)
    ball = cKDTree(pts).query_ball_point(pts, 1.0)
    for a in range(len(pts)):
        assert indices[indptr[a] : indptr[a + 1]].tolist() == sorted(ball[a])
    assert (np.diff(indptr)[[0, 13]] == [3, 5]).all()


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_query_radius_matches_scipy(dim):
    rng = np.random.default_rng(SEED + dim)
    pts = rng.random((3000, dim))
    q = rng.uniform(-0.1, 1.1, (2200, dim))
    r = rng.uniform(0.0, 0.15, len(q))
    tree = KDTree(pts)
    ref = cKDTree(pts)
    for radius in (r, 0.05, 0.0):
        indptr, indices = tree.query_radius(q, radius)
        ball = ref.query_ball_point(q, radius)
        assert indptr.shape == (len(q) + 1,) and indptr[0] == 0
        assert indptr.dtype == np.intp and indices.dtype == np.int32  # n < 2^31
        for a in range(len(q)):
            assert indices[indptr[a] : indptr[a + 1]].tolist() == sorted(ball[a])


def test_distance_upper_bound_is_strict_like_scipy():
    rng = np.random.default_rng(SEED)
    pts = rng.random((2000, 2))
    tree, ref = KDTree(pts), cKDTree(pts)
    q = rng.random((2100, 2))
    d, i = tree.query(q, k=8, distance_upper_bound=0.03)
    ds, is_ = ref.query(q, k=8, distance_upper_bound=0.03)
    np.testing.assert_allclose(d, ds, rtol=1e-12)
    np.testing.assert_array_equal(i, is_)
    line = KDTree([0.0, 1.0, 2.0])
    d, i = line.query([0.0], k=3, distance_upper_bound=1.0)
    assert d.tolist() == [[0.0, np.inf, np.inf]] and i.tolist() == [[0, 3, 3]]


def test_duplicates_single_point_and_shapes():
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    tree = KDTree(pts)
    d, i = tree.query(pts, k=3)
    assert i[0].tolist() == [0, 2, 3] and i[2].tolist() == [0, 2, 3]
    assert (d[:, :3][[0, 2, 3]] == 0).all()
    _, indices = tree.query_radius([[0.0, 0.0]], 0.0)
    assert indices.tolist() == [0, 2, 3]
    one = KDTree([[2.0, 3.0]])
    d, i = one.query([[2.0, 4.0]], k=2)
    assert d.tolist() == [[1.0, np.inf]] and i.tolist() == [[0, 1]]
    # a single point gives scalars with k=1, like scipy
    d, i = one.query([2.0, 4.0])
    assert d == 1.0 and i == 0 and isinstance(i, int)
    assert tree.n == 4 and tree.m == 2
    data = tree.data
    np.testing.assert_array_equal(data, pts)
    # one read-only array, kept once (no copy per access)
    assert tree.data is data and not data.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        data[0, 0] = 99.0


def test_copy_and_noncontiguous_input():
    rng = np.random.default_rng(SEED + 5)
    big = rng.random((400, 4))
    pts = big[:, ::2]  # non-contiguous view
    tree = KDTree(pts)
    ref = cKDTree(np.ascontiguousarray(pts))
    q = big[::3, 1::2]
    np.testing.assert_allclose(tree.query(q, k=3)[0], ref.query(q, k=3)[0], rtol=1e-12)
    pts_list = pts.tolist()
    assert KDTree(pts_list).query(q, k=3)[1].tolist() == tree.query(q, k=3)[1].tolist()
    q = q.copy()
    before = tree.query(q, k=3)
    big[:] = 0.0  # the tree owns a copy of its points
    after = tree.query(q, k=3)
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])
    assert tree.query(q[:0], k=3)[0].shape == (0, 3)


def test_workers_give_identical_results():
    rng = np.random.default_rng(SEED + 6)
    pts = rng.random((5000, 2))
    tree = KDTree(pts)
    d1, i1 = tree.query(pts, k=7, workers=1)
    _, i2 = tree.query(pts, k=7, workers=2)
    d3, i3 = tree.query(pts, k=7)
    np.testing.assert_array_equal(i1, i2)
    np.testing.assert_array_equal(i1, i3)
    np.testing.assert_array_equal(d1, d3)
    a = tree.query_radius(pts, 0.02, workers=1)
    b = tree.query_radius(pts, 0.02, workers=2)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def brute_local_h(pts, k):
    d = cdist(pts, pts)
    np.fill_diagonal(d, np.inf)
    return np.sort(d, axis=1)[:, k - 1]


@pytest.mark.parametrize("dim,k", [(1, 2), (2, 6), (3, 12), (2, 1)])
def test_local_h_matches_brute_force(dim, k):
    rng = np.random.default_rng(SEED + 7 * dim + k)
    pts = rng.random((1500, dim))
    np.testing.assert_array_equal(local_h(pts, k), brute_local_h(pts, k))
    if k == {1: 2, 2: 6, 3: 12}[dim]:
        np.testing.assert_array_equal(local_h(pts), brute_local_h(pts, k))
    d, _ = cKDTree(pts).query(pts, k=k + 1)
    np.testing.assert_allclose(local_h(pts, k), d[:, k], rtol=1e-12)


def test_local_h_1d_input_and_duplicates():
    x = np.array([0.0, 1.0, 3.0, 6.0, 6.0])
    assert local_h(x).tolist() == [3.0, 2.0, 3.0, 3.0, 3.0]
    assert local_h(x, 1).tolist() == [1.0, 1.0, 2.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((5, 7)), "d in"),
        (np.zeros((2, 3, 2)), "shape"),
        (np.array([[0.0, np.nan], [1.0, 1.0]]), "non-finite"),
        ([["a", "b"]], "numeric"),
    ],
)
def test_bad_points_raise(bad, match):
    with pytest.raises(ValueError, match=match):
        KDTree(bad)


def test_bad_queries_raise():
    tree = KDTree(np.random.default_rng(SEED).random((20, 2)))
    with pytest.raises(ValueError, match="2 columns"):
        tree.query(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="2 columns"):
        tree.query_radius(np.zeros((3, 1)), 0.1)
    with pytest.raises(ValueError, match="non-finite"):
        tree.query([[np.inf, 0.0]])
    with pytest.raises(ValueError, match="k must be >= 1"):
        tree.query([[0.0, 0.0]], k=0)
    with pytest.raises(ValueError, match="positive integer"):
        tree.query([[0.0, 0.0]], k=1.5)
    with pytest.raises(ValueError, match="distance_upper_bound"):
        tree.query([[0.0, 0.0]], distance_upper_bound=-1.0)
    with pytest.raises(ValueError, match=r"r must be finite and >= 0, got r\[1\]"):
        tree.query_radius([[0.0, 0.0], [1.0, 1.0]], [0.1, -0.1])
    with pytest.raises(ValueError, match="r must be finite"):
        tree.query_radius([[0.0, 0.0]], np.nan)
    with pytest.raises(ValueError, match="one per query"):
        tree.query_radius([[0.0, 0.0], [1.0, 1.0]], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="workers"):
        tree.query([[0.0, 0.0]], workers=0)
    with pytest.raises(ValueError, match="leafsize"):
        KDTree([[0.0, 0.0]], leafsize=0)
    with pytest.raises(ValueError, match="at least 7 points"):
        local_h(np.zeros((6, 2)))
    with pytest.raises(ValueError, match="k must be >= 1"):
        local_h(np.zeros((6, 2)), k=0)
