"""2D Delaunay triangulation (Bowyer–Watson, exact predicates) with scipy's names."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .. import _core
from .._validate import as_points, as_real

__all__ = ["Delaunay"]

_DUPLICATES = ("raise", "merge")


class Delaunay:
    """Delaunay triangulation of points in the plane.

    Bowyer–Watson insertion along a Hilbert curve with exact orientation and
    in-circle predicates (Shewchuk) and a ghost vertex, so the convex hull carries
    no artefacts. Cocircular ties (every square of a regular grid) are broken by a
    translation-invariant symbolic perturbation of the lifting map: every square
    of a regular grid is cut along the same diagonal, ``(1, 0)–(0, 1)`` for an
    axis-aligned unit square, and the triangulation depends only on the point set,
    not on the order of the input. Points on hull edges are hull vertices.

    Parameters
    ----------
    points : (N, 2) array_like
        Coordinates, finite, at least 3 distinct points not all on one line.
    duplicates : {"raise", "merge"}, optional
        Exactly coincident points: ``"raise"`` (default) raises
        :class:`partdiff.GeometryError` naming the first pair; ``"merge"`` keeps the
        smallest index of each group of equal points and leaves the others out of
        every triangle (see :attr:`merged`).

    Attributes
    ----------
    points : (N, 2) ndarray of float64
        The input points (a read-only copy, the one the Rust triangulation keeps:
        not a second one).
    simplices : (M, 3) ndarray of intp
        Vertex indices of each triangle, counter-clockwise.
    neighbors : (M, 3) ndarray of intp
        ``neighbors[t, j]`` is the triangle across the edge opposite
        ``simplices[t, j]``, ``-1`` on the hull.
    hull : (K,) ndarray of intp
        Every boundary vertex, counter-clockwise (collinear ones included),
        starting at the lexicographically smallest point.
    merged : (N,) ndarray of intp
        ``merged[i]`` is the representative of point ``i`` (``i`` if it is not a
        duplicate); read-only, a view of the Rust triangulation's array.
    ndim : int
        2.
    transform, vertex_to_simplex, coplanar, equations : ndarray
        scipy's barycentric transforms, a triangle per vertex, the merged duplicates and
        the lifted plane equations (see each attribute; docs/scipy-parity.md lists
        the differences from :class:`scipy.spatial.Delaunay`).

    Raises
    ------
    ValueError
        Wrong shape, non-finite coordinates, fewer than 3 (distinct) points, or
        an unknown ``duplicates`` option.
    partdiff.GeometryError
        All points collinear, or duplicates with ``duplicates="raise"``.

    Notes
    -----
    The triangulation runs in Rust with the GIL released. ``M = 2n - 2 - K`` for
    ``n`` distinct points and ``K`` hull vertices.

    References
    ----------
    .. [1] A. Bowyer, "Computing Dirichlet tessellations", Comput. J. 24 (1981);
       D. F. Watson, same issue.
    .. [2] J. R. Shewchuk, "Adaptive precision floating-point arithmetic and fast
       robust geometric predicates", Discrete Comput. Geom. 18 (1997).
    .. [3] O. Devillers, M. Teillaud, "Perturbations for Delaunay and weighted
       Delaunay 3D triangulations", Comput. Geom. 44 (2011).

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.geometry.delaunay import Delaunay
    >>> tri = Delaunay([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> tri.simplices.shape
    (2, 3)
    >>> sorted(map(sorted, tri.simplices.tolist()))   # the (1,0)-(0,1) diagonal
    [[0, 1, 3], [1, 2, 3]]
    >>> tri.hull.tolist()
    [0, 1, 2, 3]
    >>> tri.find_simplex([[0.9, 0.9], [2.0, 0.0]]).tolist()[1]
    -1
    """

    ndim = 2
    furthest_site = False
    paraboloid_scale = 1.0
    paraboloid_shift = 0.0

    def __init__(self, points, duplicates: str = "raise"):
        if duplicates not in _DUPLICATES:
            raise ValueError(f"duplicates must be one of {_DUPLICATES}, got {duplicates!r}")
        pts = as_points(points, dims=(2,), min_points=3)
        try:
            tri = _core.delaunay(pts, merge_duplicates=duplicates == "merge")
        except _core.GeometryError as e:
            if "duplicates" in str(e):
                raise _core.GeometryError(
                    f"{e}, or pass duplicates='merge' to merge them (the smallest index is "
                    "kept)"
                ) from None
            raise
        # the triangulation's own copy of the points, read-only: never the caller's array
        self._init(tri, tri.points())

    @classmethod
    def _from_core(cls, tri, points: np.ndarray) -> Delaunay:
        """Wrap a core triangulation of the read-only ``points`` (a particle set's)."""
        obj = cls.__new__(cls)
        obj._init(tri, points)
        return obj

    def _init(self, tri, pts: np.ndarray) -> None:
        self._tri = tri
        self.points = pts
        self.simplices = self._tri.simplices()
        self.neighbors = self._tri.neighbors()
        self.hull = self._tri.hull()
        self.merged = self._tri.merged()
        # what rebuilds the same triangulation on unpickling
        merged_any = bool((self.merged != np.arange(self.merged.size)).any())
        self._duplicates = "merge" if merged_any else "raise"

    def __reduce__(self):
        # rebuilt from the points: the triangulation depends only on the point set
        return (_rebuild, (self.points, self._duplicates))

    @property
    def npoints(self) -> int:
        """Number of input points ``N`` (merged duplicates included)."""
        return self.points.shape[0]

    @property
    def nsimplex(self) -> int:
        """Number of triangles ``M``."""
        return self.simplices.shape[0]

    @cached_property
    def convex_hull(self) -> np.ndarray:
        """(K, 2) ndarray of intp: the hull edges ``(hull[k], hull[k + 1])``,
        counter-clockwise (scipy's ``convex_hull``, here ordered)."""
        return np.column_stack([self.hull, np.roll(self.hull, -1)])

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) ndarray of intp: each undirected edge once, ``i < j``, sorted."""
        return self._tri.edges()

    @cached_property
    def vertex_neighbor_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indptr, indices)``: the neighbours of vertex ``i`` are
        ``indices[indptr[i]:indptr[i + 1]]``, sorted; merged duplicates have none.

        Returns
        -------
        indptr : (N + 1,) ndarray of intp
        indices : (2 E,) ndarray of intp
        """
        return self._tri.vertex_neighbor_vertices()

    @property
    def min_bound(self) -> np.ndarray:
        """Smallest coordinates of the points, ``(2,)``."""
        return self.points.min(axis=0)

    @property
    def max_bound(self) -> np.ndarray:
        """Largest coordinates of the points, ``(2,)``."""
        return self.points.max(axis=0)

    @cached_property
    def transform(self) -> np.ndarray:
        """(M, 3, 2) ndarray: affine maps to barycentric coordinates (scipy's layout).

        For triangle ``s`` with vertices ``v0, v1, v2``, ``T = transform[s, :2]`` is the
        inverse of ``[v0 - v2, v1 - v2]`` (as columns) and ``r = transform[s, 2]`` is
        ``v2``, so ``c = T @ (x - r)`` are the first two barycentric coordinates of ``x``
        and ``1 - c.sum()`` the third. As scipy, a triangle whose matrix is too badly
        conditioned for the inverse to mean anything (reciprocal 1-norm condition
        number below ``1000 * eps``, a sliver) gets NaN (every triangle has positive
        area by the exact orientation test, but a sliver's transform is noise).
        """
        v = self.points[self.simplices]
        r = v[:, 2, :]
        a = v[:, 0, :] - r  # first column
        b = v[:, 1, :] - r  # second column
        det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        out = np.empty((self.nsimplex, 3, 2))
        out[:, 0, 0] = b[:, 1] / det
        out[:, 0, 1] = -b[:, 0] / det
        out[:, 1, 0] = -a[:, 1] / det
        out[:, 1, 1] = a[:, 0] / det
        out[:, 2, :] = r
        norm = np.maximum(np.abs(a).sum(axis=1), np.abs(b).sum(axis=1))  # ||A||_1
        inv = np.abs(out[:, :2, :]).sum(axis=1).max(axis=1)  # ||A^-1||_1
        with np.errstate(divide="ignore", invalid="ignore"):
            rcond = 1.0 / (norm * inv)
        out[~(rcond >= 1000 * np.finfo(float).eps)] = np.nan
        return out

    @cached_property
    def vertex_to_simplex(self) -> np.ndarray:
        """(N,) ndarray of intp: a triangle holding each vertex (the lowest-numbered one);
        a merged duplicate gets the triangle of its representative."""
        n = self.npoints
        v2s = np.full(n, self.nsimplex, dtype=np.intp)
        ids = np.repeat(np.arange(self.nsimplex, dtype=np.intp), 3)
        np.minimum.at(v2s, self.simplices.ravel(), ids)
        return v2s[self.merged]

    @cached_property
    def coplanar(self) -> np.ndarray:
        """(K, 3) ndarray of intp: the merged duplicates as scipy reports coplanar points,
        rows ``(point, a triangle of its representative, representative)``; empty
        unless ``duplicates="merge"`` merged some."""
        dup = np.flatnonzero(self.merged != np.arange(self.npoints))
        rep = self.merged[dup]
        return np.column_stack([dup, self.vertex_to_simplex[rep], rep]).astype(np.intp)

    def lift_points(self, x) -> np.ndarray:
        """Lift points onto the paraboloid: ``(x, y) -> (x, y, x² + y²)``.

        Parameters
        ----------
        x : (..., 2) array_like

        Returns
        -------
        z : (..., 3) ndarray
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 0 or x.shape[-1] != 2:
            raise ValueError(f"x must have shape (..., 2), got {x.shape}")
        sq = (x**2).sum(axis=-1, keepdims=True)
        return np.concatenate(
            [x, self.paraboloid_scale * sq + self.paraboloid_shift], axis=-1
        )

    @cached_property
    def equations(self) -> np.ndarray:
        """(M, 4) ndarray: plane ``n · z + offset = 0`` of each lifted triangle, ``n`` a
        unit normal pointing down (negative last component)."""
        z = self.lift_points(self.points)[self.simplices]
        nrm = np.cross(z[:, 0] - z[:, 2], z[:, 1] - z[:, 2])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm *= -np.sign(nrm[:, 2:3])
        off = -(nrm * z[:, 2]).sum(axis=1)
        return np.column_stack([nrm, off])

    def plane_distance(self, xi) -> np.ndarray:
        """Signed distance of the lifted point ``xi`` to the lifted plane of every triangle.

        Parameters
        ----------
        xi : (2,) array_like

        Returns
        -------
        d : (M,) ndarray
            ``equations[:, :3] @ lift(xi) + equations[:, 3]``; positive for the triangles
            whose circumcircle holds ``xi`` (its lift lies below their plane).
        """
        x = np.asarray(xi, dtype=np.float64)
        if x.shape != (2,):
            raise ValueError(f"xi must have shape (2,), got {x.shape}")
        eq = self.equations
        return eq[:, :3] @ self.lift_points(x) + eq[:, 3]

    def find_simplex(self, xi, bruteforce: bool = False, tol: float | None = None) -> np.ndarray:
        """Triangle containing each query point (walking point location).

        Parameters
        ----------
        xi : (..., 2) array_like
            Finite query coordinates.
        bruteforce : bool, optional
            Accepted for scipy compatibility. The walk uses exact orientation tests, so it
            never misses a containing triangle and a brute-force scan would give the
            same answer.
        tol : float, optional
            If given (>= 0), a point outside the hull is assigned a hull triangle in
            which all its barycentric coordinates are ``>= -tol`` (the lowest-numbered
            such triangle), as scipy's tolerance does; ``None`` (default): exact.

        Returns
        -------
        i : (...) ndarray of intp
            Index of a triangle whose closure contains the point (points on an
            edge or vertex get one of the incident triangles), ``-1`` outside the
            convex hull.
        """
        del bruteforce
        x = as_real(xi, name="xi", what="an array of shape (..., 2)")
        if x.ndim == 0 or x.shape[-1] != 2:
            raise ValueError(f"xi must have shape (..., 2), got {x.shape}")
        shape = x.shape[:-1]
        flat = as_points(x.reshape(-1, 2), name="xi", dims=(2,), min_points=0)
        res = self._tri.find_simplex(flat)
        if tol is not None:
            tol = float(tol)
            if not (np.isfinite(tol) and tol >= 0):
                raise ValueError(f"tol must be finite and >= 0, got {tol}")
            out = np.flatnonzero(res == -1)
            if out.size and tol > 0:
                hull_t = np.flatnonzero((self.neighbors == -1).any(axis=1))
                tr = self.transform[hull_t]
                for c0 in range(0, out.size, 1024):
                    at = out[c0 : c0 + 1024]
                    d = flat[at][:, None, :] - tr[None, :, 2, :]
                    c2 = np.einsum("tij,qtj->qti", tr[:, :2, :], d)
                    c = np.concatenate([c2, 1.0 - c2.sum(axis=-1, keepdims=True)], axis=-1)
                    ok = (c >= -tol).all(axis=-1)
                    has = ok.any(axis=1)
                    res[at[has]] = hull_t[ok.argmax(axis=1)[has]]
        return res.reshape(shape)

    def sanity_check(self) -> None:
        """Check every invariant of the triangulation with exact predicates.

        Counter-clockwise triangles, symmetric adjacency consistent with shared
        edges, empty (perturbed) circumcircle across every interior edge, Euler's
        count ``M = 2n - 2 - K``, a convex counter-clockwise hull whose area equals
        the sum of the triangle areas, every non-merged point used.

        Raises
        ------
        AssertionError
            With the first violated invariant.
        """
        msg = self._tri.sanity_check()
        if msg is not None:
            raise AssertionError(msg)

    def __repr__(self) -> str:
        return f"Delaunay(npoints={self.npoints}, nsimplex={self.nsimplex}, nhull={self.hull.size})"


def _rebuild(points, duplicates):
    """Unpickle a :class:`Delaunay` (``Delaunay.__reduce__``)."""
    return Delaunay(points, duplicates=duplicates)
