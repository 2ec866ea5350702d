"""kd-tree neighbour search and the local particle spacing ``h``.

A thin layer over the Rust core (``partdiff._core.KDTree``): coercion and validation
here, the search in Rust with the GIL released and the queries run in parallel.
Names and conventions follow :class:`scipy.spatial.cKDTree` (docs/scipy-parity.md):
true (not squared) distances, nearest first, missing neighbours reported as ``inf`` and
index ``n``. Ties in distance are broken by the smaller index, so results are
deterministic. Minkowski ``p``, approximate ``eps``, periodic ``boxsize``, radius lists,
pairs, sparse distance matrices and (weighted) pair counts all run in Rust.
"""

from __future__ import annotations

import itertools
import operator

import numpy as np

from .. import _core
from .._validate import as_points, as_real, real_scalar

__all__ = ["KDTree", "local_h"]

_DIMS = (1, 2, 3, 4, 5, 6)
_LOCAL_H_DIMS = (1, 2, 3)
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


_OUTPUT_PAIRS = ("set", "ndarray")
_OUTPUT_SPARSE = ("dok_matrix", "coo_matrix", "dict", "ndarray")
_SPARSE_DTYPE = np.dtype([("i", np.intp), ("j", np.intp), ("v", np.float64)], align=True)


def _minkowski_p(p) -> float:
    try:
        p = real_scalar(p, "p")
    except TypeError:
        raise
    except ValueError:
        raise ValueError(f"p must be a number with 1 <= p <= inf, got {p!r}") from None
    if not p >= 1:
        raise ValueError(f"p must satisfy 1 <= p <= inf, got {p}")
    return p


def _eps(eps) -> float:
    try:
        eps = real_scalar(eps, "eps")
    except TypeError:
        raise
    except ValueError:
        raise ValueError(f"eps must be a number >= 0, got {eps!r}") from None
    if not (np.isfinite(eps) and eps >= 0):
        raise ValueError(f"eps must be finite and >= 0, got {eps}")
    return eps


def _ks(k):
    """``(kmax, columns or None)`` from scipy's ``k``: an int or a sequence of 1-based ranks."""
    msg = "k must be an integer or a sequence of integers, each a positive integer"
    if k is None or isinstance(k, bool):
        raise ValueError(f"{msg}; got {k!r}")
    if np.ndim(k) == 0:
        return _positive_int(k, "k"), None
    try:
        ks = np.asarray(k)
    except (TypeError, ValueError):
        raise ValueError(f"{msg}; got {k!r}") from None
    if ks.ndim != 1 or ks.size == 0 or not np.issubdtype(ks.dtype, np.integer):
        raise ValueError(f"{msg}; got {k!r}")
    if (ks < 1).any():
        raise ValueError(f"k must be >= 1, got {k!r}")
    return int(ks.max()), ks.astype(np.intp) - 1


def _rows(indptr: np.ndarray, indices: np.ndarray) -> list[list[int]]:
    """CSR rows as lists of Python ints (scipy's list-of-lists output)."""
    flat = indices.tolist()
    ptr = indptr.tolist()
    return [flat[a:b] for a, b in itertools.pairwise(ptr)]


def _object_array(rows: list, shape: tuple) -> np.ndarray:
    out = np.empty(len(rows), dtype=object)
    for a, row in enumerate(rows):
        out[a] = row
    return out.reshape(shape)


class KDTree:
    """kd-tree for nearest-neighbour, radius and pair queries on points in 1 to 6 dimensions.

    The API follows :class:`scipy.spatial.KDTree` / :class:`scipy.spatial.cKDTree`
    (docs/scipy-parity.md lists the differences).

    Parameters
    ----------
    data : (n, m) array_like, or (n,) for points on a line
        The points, ``m`` in 1..6; ``n = 0`` gives an empty tree (every query finds
        nothing). The tree keeps its own copy: later changes to ``data`` do not affect
        it.
    leafsize : int, optional
        Maximum number of points in a leaf bucket. Default: 16.
    compact_nodes, copy_data, balanced_tree : bool, optional
        Accepted for scipy compatibility; partdiff always builds a balanced median-split
        tree with tight node boxes over a copy of the data.
    boxsize : float or (m,) array_like, optional
        Periodic (toroidal) axes: along axis ``i`` with ``boxsize[i] = L > 0`` the
        distance is the minimum image ``min(|t|, L - |t|)``; ``0`` leaves an axis open.
        The data must lie in ``[0, L)`` along periodic axes; queries are wrapped into it.

    Attributes
    ----------
    n, m : int
        Number of points and dimension.
    data : (n, m) ndarray
        The points (a read-only array made on first access and kept; no copy per
        access).
    leafsize : int
    maxes, mins : (m,) ndarray
        Bounding box of the data.
    boxsize : (m,) ndarray or None
        The periods, ``None`` for a non-periodic tree.

    Notes
    -----
    A balanced median-split tree whose points are stored permuted into leaf order;
    batch queries run in Rust in parallel with the GIL released. Euclidean exact
    queries use the leaf-batched searches; other Minkowski exponents ``p``, ``eps > 0``
    and periodic trees use the general descent (src/geometry/kdtree/search.rs).
    Trees pickle (and ``copy.deepcopy``) by their data and options and are rebuilt on
    loading.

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
    >>> tree.query_ball_point([0.0, 0.0], 1.0)
    [0, 1]
    >>> sorted(tree.query_pairs(1.5))
    [(0, 1)]
    """

    def __init__(
        self,
        data,
        leafsize: int = 16,
        compact_nodes: bool = True,
        copy_data: bool = False,
        balanced_tree: bool = True,
        boxsize=None,
    ):
        pts = as_points(data, dims=_DIMS, min_points=0)
        leafsize = _positive_int(leafsize, "leafsize")
        m = pts.shape[1]
        period = None
        if boxsize is not None:
            try:
                period = np.broadcast_to(
                    as_real(boxsize, name="boxsize", what="a number or one per dimension"), (m,)
                ).copy()
            except TypeError:
                raise
            except ValueError:
                raise ValueError(
                    f"boxsize must be a number or have one entry per dimension ({m}), "
                    f"got {boxsize!r}"
                ) from None
            if not (np.isfinite(period).all() and (period >= 0).all()):
                raise ValueError(f"boxsize must be finite and >= 0, got {period.tolist()}")
            per = period > 0
            bad = ((pts < 0) | (pts >= period)) & per
            if bad.any():
                a, ax = (int(v[0]) for v in np.nonzero(bad))
                raise ValueError(
                    f"data must lie in [0, boxsize) along the periodic axes: point {a} has "
                    f"coordinate {pts[a, ax]} on axis {ax} with boxsize {period[ax]}"
                )
            if not per.any():
                period = None
        self._leafsize = leafsize
        self._period = period
        self._shape = pts.shape
        if pts.shape[0] == 0:
            self._tree = None
            pts = pts.copy()
            pts.flags.writeable = False
            self._data = pts
        else:
            per_list = None if period is None else period.tolist()
            # a leaf larger than the point set is the point set (no overflow into Rust)
            self._tree = _core.KDTree(pts, min(leafsize, pts.shape[0]), per_list)
            self._data = None  # the tree's copy, handed out on first access

    # -- pickling: rebuilt from the data and options (cheap and exact) ------------------

    def __reduce__(self):
        return (_rebuild, (self.data, self._leafsize, self._period))

    # -- attributes --------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of points."""
        return int(self._shape[0])

    @property
    def m(self) -> int:
        """Dimension of the points."""
        return int(self._shape[1])

    @property
    def data(self) -> np.ndarray:
        """The points, shape ``(n, m)``, read-only (the same array on every access).

        Copied out of the tree on first access only, so building a tree costs no
        second copy of the points."""
        if self._data is None:
            d = self._tree.data()
            d.flags.writeable = False
            self._data = d
        return self._data

    @property
    def leafsize(self) -> int:
        """Maximum number of points in a leaf."""
        return self._leafsize

    @property
    def maxes(self) -> np.ndarray:
        """Largest coordinate along each axis, ``(m,)``."""
        return self.data.max(axis=0) if self.n else np.full(self.m, -np.inf)

    @property
    def mins(self) -> np.ndarray:
        """Smallest coordinate along each axis, ``(m,)``."""
        return self.data.min(axis=0) if self.n else np.full(self.m, np.inf)

    @property
    def boxsize(self) -> np.ndarray | None:
        """Periods of the axes (0: open), ``None`` for a non-periodic tree."""
        return None if self._period is None else self._period.copy()

    # -- helpers -----------------------------------------------------------------------

    def _queries(self, x):
        """Coerce queries to ``(q, lead, single)``: a ``(M, m)`` array, the leading shape of
        the results and whether x was one point."""
        a = as_real(x, name="x", what=f"a numeric array of shape (M, {self.m})")
        if a.ndim == 0:
            if self.m != 1:
                raise ValueError(
                    f"x must have {self.m} columns (the dimension of the tree), got a scalar"
                )
            return as_points(a.reshape(1, 1), name="x", dims=_DIMS, min_points=0), (), True
        if self.m == 1 and a.ndim == 1:  # points on a line
            q = as_points(a, name="x", dims=_DIMS, min_points=0)
            return q, a.shape, False
        if a.shape[-1] != self.m:
            raise ValueError(
                f"x must have {self.m} columns (the dimension of the tree), got shape {a.shape}"
            )
        lead = a.shape[:-1]
        q = as_points(a.reshape(-1, self.m), name="x", dims=_DIMS, min_points=0)
        return q, lead, a.ndim == 1

    def _radii(self, r, lead: tuple, nq: int) -> np.ndarray:
        radii = as_real(r, name="r", what="a number or an array of numbers")
        if radii.ndim == 0:
            radii = np.full(nq, float(radii))
        elif radii.shape == (nq,):
            pass
        else:
            try:
                radii = np.broadcast_to(radii, lead).reshape(nq)
            except ValueError:
                raise ValueError(
                    f"r must be a scalar or have shape ({nq},) (one per query), "
                    f"got shape {radii.shape}"
                ) from None
        radii = np.ascontiguousarray(radii)
        bad = ~(np.isfinite(radii) & (radii >= 0))
        if bad.any():
            a = int(np.flatnonzero(bad)[0])
            raise ValueError(f"r must be finite and >= 0, got r[{a}] = {radii[a]}")
        return radii

    def _other(self, other) -> KDTree:
        if not isinstance(other, KDTree):
            raise TypeError(f"other must be a partdiff KDTree, got {type(other).__name__}")
        if other.m != self.m:
            raise ValueError(f"other has dimension {other.m}, this tree {self.m}")
        same = (self._period is None and other._period is None) or (
            self._period is not None
            and other._period is not None
            and np.array_equal(self._period, other._period)
        )
        if not same:
            raise ValueError("other must have the same boxsize as this tree")
        return other

    # -- queries -----------------------------------------------------------------------

    def query(
        self,
        x,
        k=1,
        eps: float = 0,
        p: float = 2,
        distance_upper_bound: float = np.inf,
        workers: int = -1,
    ):
        """Find the ``k`` nearest points of each query.

        Parameters
        ----------
        x : (..., m) array_like
            Query points; a single point of shape ``(m,)`` gives scalar-shaped results, and
            for a 1-D tree an ``(M,)`` array is ``M`` points on the line.
        k : int or sequence of int, optional
            Number of neighbours, or the 1-based ranks to return (``[1, 3]``: the nearest
            and the third nearest). Default: 1.
        eps : float, optional
            Approximate search: the ``j``-th returned neighbour is at most ``1 + eps``
            times farther than the true ``j``-th nearest. Default: 0 (exact).
        p : float, optional
            Minkowski exponent, ``1 <= p <= inf``. Default: 2.
        distance_upper_bound : float, optional
            Return only neighbours at distance strictly below this bound. Default: inf.
        workers : int, optional
            Threads to use; -1 (default) uses all cores.

        Returns
        -------
        d : (...,) ndarray if k == 1, (..., k) for an integer k, (..., len(k)) for a list
            Distances, nearest first (ties by index); ``inf`` where fewer than ``k``
            neighbours exist. A single query with ``k == 1`` gives a float.
        i : ndarray of intp, same shape
            Indices of the neighbours; ``n`` where missing (an int for a single query
            with ``k == 1``).

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> tree = KDTree([0.0, 1.0, 3.0])
        >>> d, i = tree.query([0.9, 2.5], k=2)
        >>> i.tolist()
        [[1, 0], [2, 1]]
        >>> tree.query([0.9], k=5)[1].tolist()
        [[1, 0, 2, 3, 3]]
        >>> tree.query([0.9], k=[1, 3])[1].tolist()
        [[1, 2]]
        """
        kmax, cols = _ks(k)
        eps = _eps(eps)
        p = _minkowski_p(p)
        ub = real_scalar(distance_upper_bound, "distance_upper_bound")
        if np.isnan(ub) or ub < 0:
            raise ValueError(f"distance_upper_bound must be >= 0, got {distance_upper_bound}")
        workers = _workers(workers)
        q, lead, single = self._queries(x)
        if self._tree is None:
            d = np.full((q.shape[0], kmax), np.inf)
            i = np.full((q.shape[0], kmax), self.n, dtype=np.intp)
        else:
            # searched with min(k, n) slots; scipy's padding (inf, n) beyond the n points
            # is added here, where an impossible size is a MemoryError, not an abort
            d, i = self._tree.query(q, min(kmax, self.n), ub, workers, p, eps)
            if kmax > self.n:
                if q.shape[0] * kmax > 2**60:
                    raise MemoryError(
                        f"query with k={kmax} for {q.shape[0]} points needs an output of "
                        f"{q.shape[0]} x {kmax} entries"
                    )
                d_all = np.full((q.shape[0], kmax), np.inf)
                i_all = np.full((q.shape[0], kmax), self.n, dtype=i.dtype)
                d_all[:, : self.n], i_all[:, : self.n] = d, i
                d, i = d_all, i_all
        if cols is not None:
            d, i = d[:, cols], i[:, cols]
        elif kmax == 1:
            d, i = d[:, 0], i[:, 0]
        if single and cols is None and kmax == 1:
            return d[0].item(), int(i[0])
        tail = d.shape[1:]
        return d.reshape(lead + tail), i.reshape(lead + tail)

    def query_radius(self, x, r, workers: int = -1, p: float = 2, eps: float = 0):
        """Find all points within distance ``r`` of each query (inclusive), as CSR lists.

        Parameters
        ----------
        x : (M, m) array_like
            Query points (``(M,)`` for a 1-D tree).
        r : float or (M,) array_like
            Radius, common or one per query; finite and >= 0.
        workers : int, optional
            Threads to use; -1 (default) uses all cores.
        p : float, optional
            Minkowski exponent, ``1 <= p <= inf``. Default: 2.
        eps : float, optional
            Approximate search: every point within ``r / (1 + eps)`` is listed and none
            beyond ``r (1 + eps)``. Default: 0 (exact).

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
        q, lead, _ = self._queries(x)
        radii = self._radii(r, lead, q.shape[0])
        workers = _workers(workers)
        p, eps = _minkowski_p(p), _eps(eps)
        if self._tree is None:
            return np.zeros(q.shape[0] + 1, dtype=np.intp), np.zeros(0, dtype=np.int32)
        return self._tree.query_radius(q, radii, workers, p, eps)

    def query_ball_point(
        self,
        x,
        r,
        p: float = 2.0,
        eps: float = 0,
        workers: int = -1,
        return_sorted: bool | None = None,
        return_length: bool = False,
    ):
        """All points within distance ``r`` of ``x``, in scipy's list form.

        Parameters
        ----------
        x : (..., m) array_like
            One point ``(m,)`` or an array of points.
        r : float or array_like
            Radius, broadcast against ``x.shape[:-1]``; finite and >= 0.
        p : float, optional
            Minkowski exponent, ``1 <= p <= inf``. Default: 2.
        eps : float, optional
            Approximate search (see :meth:`query_radius`). Default: 0.
        workers : int, optional
            Threads to use; -1 (default) uses all cores.
        return_sorted : bool or None, optional
            Accepted for scipy compatibility: the lists are always sorted by index.
        return_length : bool, optional
            Return the number of points instead of the lists (no lists are built).

        Returns
        -------
        list of int, or object ndarray of lists with shape ``x.shape[:-1]``
            The indices of the points within ``r`` (sorted); with ``return_length`` an
            int or an intp array of that shape. :meth:`query_radius` gives the same
            lists as CSR arrays without Python lists.

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> tree = KDTree([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
        >>> tree.query_ball_point([[0.0, 0.0], [0.0, 1.5]], 1.0).tolist()
        [[0, 1], [2]]
        >>> tree.query_ball_point([0.0, 0.0], 1.0, return_length=True)
        2
        """
        del return_sorted  # always sorted
        q, lead, single = self._queries(x)
        radii = self._radii(r, lead, q.shape[0])
        workers = _workers(workers)
        p, eps = _minkowski_p(p), _eps(eps)
        if return_length:
            if self._tree is None:
                c = np.zeros(q.shape[0], dtype=np.intp)
            else:
                c = self._tree.count_radius(q, radii, workers, p, eps)
            return int(c[0]) if single else c.reshape(lead)
        if self._tree is None:
            rows = [[] for _ in range(q.shape[0])]
        else:
            rows = _rows(*self._tree.query_radius(q, radii, workers, p, eps))
        return rows[0] if single else _object_array(rows, lead)

    def query_ball_tree(self, other: KDTree, r: float, p: float = 2.0, eps: float = 0):
        """For each point of this tree, the points of ``other`` within distance ``r``.

        Parameters
        ----------
        other : KDTree
            A tree of the same dimension (and boxsize).
        r : float
            Radius, finite and >= 0.
        p, eps : float, optional
            Minkowski exponent and approximation, as :meth:`query_radius`.

        Returns
        -------
        list of lists of int
            ``result[i]`` lists the points of ``other`` near point ``i`` of this tree,
            sorted.

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> a, b = KDTree([[0.0, 0.0], [2.0, 0.0]]), KDTree([[0.5, 0.0], [0.0, 0.1]])
        >>> a.query_ball_tree(b, 0.6)
        [[0, 1], []]
        """
        other = self._other(other)
        if other._tree is None or self.n == 0:
            return [[] for _ in range(self.n)]
        return _rows(*other.query_radius(self.data, r, p=p, eps=eps))

    def query_pairs(self, r: float, p: float = 2.0, eps: float = 0, output_type: str = "set"):
        """All pairs of points of this tree within distance ``r`` of each other.

        Parameters
        ----------
        r : float
            Radius (inclusive), finite and >= 0.
        p, eps : float, optional
            Minkowski exponent and approximation: with ``eps > 0`` every pair within
            ``r / (1 + eps)`` is reported and none beyond ``r (1 + eps)``.
        output_type : {"set", "ndarray"}, optional
            A set of tuples ``(i, j)`` with ``i < j``, or an ``(K, 2)`` intp array of them
            sorted lexicographically. Default: "set".

        Returns
        -------
        set of tuple or (K, 2) ndarray of intp

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> KDTree([0.0, 0.5, 2.0, 2.2]).query_pairs(0.6, output_type="ndarray").tolist()
        [[0, 1], [2, 3]]
        """
        if output_type not in _OUTPUT_PAIRS:
            raise ValueError(f"output_type must be one of {_OUTPUT_PAIRS}, got {output_type!r}")
        r = self._radii(r, (1,), 1)[0]
        p, eps = _minkowski_p(p), _eps(eps)
        if self._tree is None:
            arr = np.zeros((0, 2), dtype=np.intp)
        else:
            arr = self._tree.query_pairs(r, -1, p, eps)
        if output_type == "ndarray":
            return arr
        return set(map(tuple, arr.tolist()))

    def sparse_distance_matrix(
        self, other: KDTree, max_distance: float, p: float = 2.0, output_type: str = "dok_matrix"
    ):
        """Distances between every point of this tree and of ``other`` up to ``max_distance``.

        Parameters
        ----------
        other : KDTree
            A tree of the same dimension (and boxsize).
        max_distance : float
            Pairs at distance ``<= max_distance`` are kept.
        p : float, optional
            Minkowski exponent. Default: 2.
        output_type : {"dok_matrix", "coo_matrix", "dict", "ndarray"}, optional
            ``scipy.sparse`` matrix of shape ``(n, other.n)``, a dict ``{(i, j): d}``, or a
            structured array with fields ``i``, ``j``, ``v`` sorted by ``(i, j)``.
            Default: "dok_matrix". Pairs at distance exactly 0 are explicit entries of
            the coo matrix, the dict and the array.

        Returns
        -------
        scipy.sparse.dok_matrix, scipy.sparse.coo_matrix, dict or ndarray

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> a, b = KDTree([[0.0, 0.0], [2.0, 0.0]]), KDTree([[0.5, 0.0]])
        >>> a.sparse_distance_matrix(b, 1.0, output_type="dict")
        {(0, 0): 0.5}
        """
        import scipy.sparse as sp

        if output_type not in _OUTPUT_SPARSE:
            raise ValueError(f"output_type must be one of {_OUTPUT_SPARSE}, got {output_type!r}")
        other = self._other(other)
        r = self._radii(max_distance, (1,), 1)[0]
        p = _minkowski_p(p)
        if self._tree is None or other._tree is None:
            i = j = np.zeros(0, dtype=np.intp)
            v = np.zeros(0)
        else:
            i, j, v = self._tree.sparse_distance_matrix(other._tree, r, -1, p)
        if output_type == "ndarray":
            out = np.empty(len(v), dtype=_SPARSE_DTYPE)
            out["i"], out["j"], out["v"] = i, j, v
            return out
        if output_type == "dict":
            return dict(zip(zip(i.tolist(), j.tolist(), strict=True), v.tolist(), strict=True))
        coo = sp.coo_matrix((v, (i, j)), shape=(self.n, other.n))
        return coo if output_type == "coo_matrix" else coo.todok()

    def count_neighbors(
        self, other: KDTree, r, p: float = 2.0, weights=None, cumulative: bool = True
    ):
        """Count the pairs ``(x in self, y in other)`` with ``distance(x, y) <= r``.

        Parameters
        ----------
        other : KDTree
            A tree of the same dimension (and boxsize); may be this tree.
        r : float or 1-D array_like
            Radii (any order when ``cumulative``; non-decreasing otherwise).
        p : float, optional
            Minkowski exponent. Default: 2.
        weights : None, array_like or tuple, optional
            ``None``: every pair counts 1. ``(w_self, w_other)``: a pair counts
            ``w_self[x] * w_other[y]`` (either may be ``None`` for ones). A single array
            weighs both sides and requires ``other is self``.
        cumulative : bool, optional
            ``True`` (default): the count at each radius. ``False``: the count in
            ``(r[i - 1], r[i]]`` (``r[-1] = -inf``).

        Returns
        -------
        int, float or ndarray
            Shaped as ``r``: intp counts without weights, float sums with them.

        Examples
        --------
        >>> from partdiff.geometry.kdtree import KDTree
        >>> t = KDTree([0.0, 1.0, 3.0])
        >>> t.count_neighbors(t, [0.5, 1.5, 10.0]).tolist()   # ordered pairs, self included
        [3, 5, 9]
        """
        other = self._other(other)
        p = _minkowski_p(p)
        rr = as_real(r, name="r", what="a number or a 1-D array of numbers")
        if rr.ndim > 1:
            raise ValueError(f"r must be a number or a 1-D array, got shape {rr.shape}")
        if np.isnan(rr).any():
            raise ValueError("r must not contain NaN")
        flat = rr.reshape(-1)
        if not cumulative and (np.diff(flat) < 0).any():
            raise ValueError("r must be non-decreasing when cumulative=False")
        w_self, w_other = self._count_weights(other, weights)
        weighted = w_self is not None or w_other is not None
        uniq = np.unique(flat)
        if self._tree is None or other._tree is None or uniq.size == 0:
            hist = np.zeros(uniq.size)
        else:
            hist = self._tree.count_neighbors(other._tree, uniq, -1, p, w_self, w_other)
        at = np.searchsorted(uniq, flat)
        if cumulative:
            out = np.cumsum(hist)[at] if uniq.size else np.zeros(0)
        else:
            first = np.ones(flat.size, dtype=bool)
            first[1:] = flat[1:] != flat[:-1]
            out = np.where(first, hist[at] if uniq.size else 0.0, 0.0)
        if not weighted:
            out = np.rint(out).astype(np.intp)
        out = out.reshape(rr.shape)
        return out.item() if rr.ndim == 0 else out

    def _count_weights(self, other, weights):
        def one(w, tree, name):
            if w is None:
                return None
            a = np.ascontiguousarray(as_real(w, name=name, what=f"an array of shape ({tree.n},)"))
            if a.shape != (tree.n,):
                raise ValueError(f"{name} must have shape ({tree.n},), got {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"{name} must be finite")
            return a

        if weights is None:
            return None, None
        if isinstance(weights, tuple):
            if len(weights) != 2:
                raise ValueError("weights must be an array or a tuple (w_self, w_other)")
            return one(weights[0], self, "weights[0]"), one(weights[1], other, "weights[1]")
        if other is not self:
            raise ValueError(
                "a single weights array needs other to be this tree; "
                "pass (w_self, w_other) for two trees"
            )
        w = one(weights, self, "weights")
        return w, w

    def _build_weights(self, weights) -> np.ndarray:
        """Weight sums of every node in pre-order (scipy's private ``_build_weights``)."""
        w = np.ascontiguousarray(as_real(weights, name="weights", what=f"an array of shape ({self.n},)"))
        if w.shape != (self.n,):
            raise ValueError(f"weights must have shape ({self.n},), got {w.shape}")
        if self._tree is None:
            return np.zeros(0)
        return self._tree.build_weights(w)

    def __repr__(self) -> str:
        per = "" if self._period is None else f", boxsize={self._period.tolist()}"
        return f"KDTree(n={self.n}, m={self.m}{per})"


def _rebuild(data, leafsize, boxsize):
    """Unpickle a :class:`KDTree` (``KDTree.__reduce__``)."""
    return KDTree(data, leafsize=leafsize, boxsize=boxsize)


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
    pts = as_points(points, dims=_LOCAL_H_DIMS)
    if k is None:
        k = {1: 2, 2: 6, 3: 12}[pts.shape[1]]
    k = _positive_int(k, "k")
    if pts.shape[0] < k + 1:
        raise ValueError(f"local_h with k={k} needs at least {k + 1} points, got {pts.shape[0]}")
    return _core.local_h(pts, k, _workers(workers))
