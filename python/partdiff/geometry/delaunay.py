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
        The input points (a read-only copy).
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
        duplicate).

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

    def __init__(self, points, duplicates: str = "raise"):
        if duplicates not in _DUPLICATES:
            raise ValueError(f"duplicates must be one of {_DUPLICATES}, got {duplicates!r}")
        pts = as_points(points, dims=(2,), min_points=3)
        self._tri = _core.delaunay(pts, merge_duplicates=duplicates == "merge")
        if pts is points or not pts.flags.owndata:  # never alias the caller's array
            pts = pts.copy()
        pts.flags.writeable = False
        self.points = pts
        self.simplices = self._tri.simplices()
        self.neighbors = self._tri.neighbors()
        self.hull = self._tri.hull()
        self.merged = self._tri.merged()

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

    def find_simplex(self, xi) -> np.ndarray:
        """Triangle containing each query point (walking point location).

        Parameters
        ----------
        xi : (..., 2) array_like
            Finite query coordinates.

        Returns
        -------
        i : (...) ndarray of intp
            Index of a triangle whose closure contains the point (points on an
            edge or vertex get one of the incident triangles), ``-1`` outside the
            convex hull.
        """
        x = as_real(xi, name="xi", what="an array of shape (..., 2)")
        if x.ndim == 0 or x.shape[-1] != 2:
            raise ValueError(f"xi must have shape (..., 2), got {x.shape}")
        shape = x.shape[:-1]
        flat = as_points(x.reshape(-1, 2), name="xi", dims=(2,), min_points=0)
        return self._tri.find_simplex(flat).reshape(shape)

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
