"""kd-tree neighbour search and the local particle spacing ``h``.

A thin layer over the Rust core (``partdiff._core.KDTree``): coercion and validation
here, the search in Rust with the GIL released and the queries run in parallel.
Names and conventions follow :class:`scipy.spatial.cKDTree`: true (not squared)
distances, nearest first, missing neighbours reported as ``inf`` and index ``n``.
Ties in distance are broken by the smaller index, so results are deterministic.
"""

from __future__ import annotations

import operator

import numpy as np

from .. import _core
from .._validate import as_points, as_real, real_scalar

__all__ = ["KDTree", "local_h"]

_DIMS = (1, 2, 3)
_MAX_WORKERS = 1024  # threads of one query (a larger value is a mistake, not a request)


def _as_int(x, what: str) -> int:
    try:
        if isinstance(x, bool):
            raise TypeError
        return operator.index(x)
    except TypeError:
        raise ValueError(f"{what}, got {x!r}") from None


def _workers(workers) -> int:
    workers = _as_int(workers, "workers must be an integer (-1 for all cores)")
    if workers == -1 or 1 <= workers <= _MAX_WORKERS:
        return workers
    raise ValueError(
        f"workers must be -1 (all cores) or between 1 and {_MAX_WORKERS}, got {workers}"
    )


def _positive_int(k, name: str) -> int:
    k = _as_int(k, f"{name} must be a positive integer")
    if k < 1:
        raise ValueError(f"{name} must be >= 1, got {k}")
    return int(k)


class KDTree:
    """kd-tree for nearest-neighbour and radius queries on points in 1, 2 or 3 dimensions.

    Parameters
    ----------
    points : (n, m) array_like, or (n,) for points on a line
        The points, ``m`` in {1, 2, 3}. The tree keeps its own copy: later changes to
        ``points`` do not affect it.
    leafsize : int, optional
        Maximum number of points in a leaf bucket. Default: 16.

    Attributes
    ----------
    n : int
        Number of points.
    m : int
        Dimension.
    data : (n, m) ndarray
        A copy of the points.

    Notes
    -----
    A balanced median-split tree whose points are stored permuted into leaf order;
    batch queries are processed leaf by leaf for cache locality, in parallel.

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.geometry.kdtree import KDTree
    >>> tree = KDTree([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> d, i = tree.query([[0.9, 0.1]], k=2)
    >>> i.tolist(), np.round(d, 4).tolist()
    ([[1, 0]], [[0.1414, 0.9055]])
    >>> indptr, indices = tree.query_radius([[0.0, 0.0]], 1.0)
    >>> indices.tolist()
    [0, 1]
    """

    def __init__(self, points, leafsize: int = 16):
        pts = as_points(points, dims=_DIMS)
        leafsize = _positive_int(leafsize, "leafsize")
        # a leaf larger than the point set is the point set (no overflow into Rust)
        self._tree = _core.KDTree(pts, min(leafsize, pts.shape[0]))

    @property
    def n(self) -> int:
        """Number of points."""
        return self._tree.n

    @property
    def m(self) -> int:
        """Dimension of the points."""
        return self._tree.m

    @property
    def data(self) -> np.ndarray:
        """A copy of the points, shape ``(n, m)``."""
        return self._tree.data()

    def _queries(self, x):
        """Coerce queries to ``(q, single)``: a ``(M, m)`` array and whether x was one point."""
        a = as_real(x, name="x", what=f"a numeric array of shape (M, {self.m})")
        single = a.ndim == 1 and self.m > 1 and a.shape[0] == self.m
        if a.ndim == 0 and self.m == 1:
            single = True
            a = a.reshape(1, 1)
        if single:
            a = a.reshape(1, -1)
        q = as_points(a, name="x", dims=_DIMS, min_points=0)
        if q.shape[1] != self.m:
            raise ValueError(
                f"x must have {self.m} columns (the dimension of the tree), got shape {q.shape}"
            )
        return q, single

    def query(self, x, k: int = 1, distance_upper_bound: float = np.inf, workers: int = -1):
        """Find the ``k`` nearest points of each query.

        Parameters
        ----------
        x : (M, m) array_like
            Query points; a single point of shape ``(m,)`` gives scalar-shaped results, and
            for a 1-D tree an ``(M,)`` array is ``M`` points on the line.
        k : int, optional
            Number of neighbours. Default: 1.
        distance_upper_bound : float, optional
            Return only neighbours at distance strictly below this bound. Default: inf.
        workers : int, optional
            Threads to use; -1 (default) uses all cores.

        Returns
        -------
        d : (M,) ndarray if k == 1, else (M, k) ndarray
            True distances, nearest first (ties by index); ``inf`` where fewer than ``k``
            neighbours exist.
        i : (M,) or (M, k) ndarray of intp
            Indices of the neighbours; ``n`` where missing.

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> tree = KDTree([0.0, 1.0, 3.0])
        >>> d, i = tree.query([0.9, 2.5], k=2)
        >>> i.tolist()
        [[1, 0], [2, 1]]
        >>> tree.query([0.9], k=5)[1].tolist()
        [[1, 0, 2, 3, 3]]
        """
        k = _positive_int(k, "k")
        ub = real_scalar(distance_upper_bound, "distance_upper_bound")
        if np.isnan(ub) or ub < 0:
            raise ValueError(f"distance_upper_bound must be >= 0, got {distance_upper_bound}")
        q, single = self._queries(x)
        d, i = self._tree.query(q, min(k, self.n), ub, _workers(workers))
        if k > self.n:  # scipy's padding: (inf, n) beyond the n points
            if q.shape[0] * k > 2**60:
                raise MemoryError(
                    f"query with k={k} for {q.shape[0]} points needs an output of "
                    f"{q.shape[0]} x {k} entries"
                )
            d_all = np.full((q.shape[0], k), np.inf)
            i_all = np.full((q.shape[0], k), self.n, dtype=i.dtype)
            d_all[:, : self.n], i_all[:, : self.n] = d, i
            d, i = d_all, i_all
        if k == 1:
            d, i = d[:, 0], i[:, 0]
        if single:
            return (d[0].item(), int(i[0])) if k == 1 else (d[0], i[0])
        return d, i

    def query_radius(self, x, r, workers: int = -1):
        """Find all points within distance ``r`` of each query (inclusive), as CSR lists.

        Parameters
        ----------
        x : (M, m) array_like
            Query points (``(M,)`` for a 1-D tree).
        r : float or (M,) array_like
            Radius, common or one per query; finite and >= 0.
        workers : int, optional
            Threads to use; -1 (default) uses all cores.

        Returns
        -------
        indptr : (M + 1,) ndarray of intp
        indices : (indptr[-1],) ndarray of int32 (intp for trees of 2^31 points or more)
            The neighbours of query ``a`` are ``indices[indptr[a]:indptr[a + 1]]``, sorted
            by index (the query itself included when it is one of the points). The
            compact index type halves the memory of large lists (200 MB for 50
            neighbours of 10⁶ points); ``scipy.sparse`` takes it as is.

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> tree = KDTree([0.0, 1.0, 3.0])
        >>> indptr, indices = tree.query_radius([0.0, 3.0], [1.0, 0.5])
        >>> indptr.tolist(), indices.tolist()
        ([0, 2, 3], [0, 1, 2])
        """
        q, _ = self._queries(x)
        radii = as_real(r, name="r", what="a number or an array of numbers")
        if radii.ndim == 0:
            radii = np.full(q.shape[0], float(radii))
        if radii.shape != (q.shape[0],):
            raise ValueError(
                f"r must be a scalar or have shape ({q.shape[0]},) (one per query), "
                f"got shape {radii.shape}"
            )
        radii = np.ascontiguousarray(radii)
        bad = ~(np.isfinite(radii) & (radii >= 0))
        if bad.any():
            a = int(np.flatnonzero(bad)[0])
            raise ValueError(f"r must be finite and >= 0, got r[{a}] = {radii[a]}")
        return self._tree.query_radius(q, radii, _workers(workers))

    def __repr__(self) -> str:
        return f"KDTree(n={self.n}, m={self.m})"


def local_h(points, k: int | None = None, workers: int = -1) -> np.ndarray:
    """Distance from each point to its ``k``-th nearest *other* point.

    This is the local particle spacing ``h_a`` of docs/definitions.md §2 (the document's choice is the
    6th nearest in 2D, §7.2.3). Duplicate points count as other points at distance 0.

    Parameters
    ----------
    points : (n, m) array_like, or (n,) for points on a line
        Points, ``m`` in {1, 2, 3}.
    k : int, optional
        Which neighbour. Default: 2 in 1D, 6 in 2D, 12 in 3D.
    workers : int, optional
        Threads to use; -1 (default) uses all cores.

    Returns
    -------
    h : (n,) ndarray

    Raises
    ------
    ValueError
        If there are fewer than ``k + 1`` points, ``k < 1`` or a coordinate is not finite.

    Examples
    --------
    >>> from partdiff.geometry.kdtree import local_h
    >>> local_h([0.0, 1.0, 3.0, 6.0]).tolist()
    [3.0, 2.0, 3.0, 5.0]
    """
    pts = as_points(points, dims=_DIMS)
    if k is None:
        k = {1: 2, 2: 6, 3: 12}[pts.shape[1]]
    k = _positive_int(k, "k")
    if pts.shape[0] < k + 1:
        raise ValueError(f"local_h with k={k} needs at least {k + 1} points, got {pts.shape[0]}")
    return _core.local_h(pts, k, _workers(workers))
