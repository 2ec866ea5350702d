"""Voronoi dual and Voronoi-particle operators (docs/definitions.md §2, §3 item 2; document §5.1, §5.2).

The dual of the Delaunay triangulation: cell areas ``V_a`` and, per Delaunay edge
``a-b``, the shared face length ``A_ab``, the face midpoint, the unit vector ``u_ab``
(``a`` to ``b``), the distance ``r_ab`` and ``c_ab`` (face midpoint minus the midpoint of
``a-b``). Hull cells are closed either by clipping them to a box (``closure="box"``) or
by periodic ghost images (``closure="periodic"``). The computation is in Rust
(``partdiff._core.VoronoiDual``); this module triangulates, validates and hands back
numpy arrays and ``scipy.sparse.csr_array`` operators.

Operators (all ``(N, N)`` CSR acting on nodal values):

* gradient, eq. 5.2, in difference form
  ``(grad p)_a = (1/V_a) sum_b A_ab [u_ab/2 + c_ab/r_ab] (p_b - p_a)``. It equals eq. 5.2
  on cells closed by their faces, annihilates constants in box-clipped cells too, and is
  exact for linear fields on every cell closed by its faces;
* divergence, eq. 5.1,
  ``(div v)_a = (1/V_a) sum_b A_ab [u_ab/2 - c_ab/r_ab] . (v_b - v_a)``;
* ``voronoi-divgrad``: ``Dx @ Gx + Dy @ Gy``;
* covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)`` (document §5.3.3 with the
  sign fixed, docs/definitions.md §9).
"""

from __future__ import annotations

import itertools
from functools import cached_property

import numpy as np

from .. import _core
from .._sparse import csr_from_parts
from .._validate import as_points

__all__ = ["Voronoi"]

_CLOSURES = ("box", "periodic", "unbounded")
_DUAL_ATTRS = (
    "areas",
    "edges",
    "face_lengths",
    "face_midpoints",
    "unit_vectors",
    "distances",
    "c",
    "wall_vectors",
)


class Voronoi:
    """Voronoi dual of a 2D point cloud with box or periodic closure.

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions. For ``closure="box"`` they must lie in the box, for
        ``closure="periodic"`` in ``[x0, x1) x [y0, y1)``.
    closure : {"box", "periodic", "unbounded", None}, optional
        ``"box"`` (or ``None``) clips the cells to ``box`` (walls are not faces; a face the box
        clips away keeps its edge with length 0). ``"periodic"`` makes ``box`` the
        period and closes the cells with ghost images. ``"unbounded"``: only the
        unclipped diagram of scipy's attributes (points anywhere, ``box`` unused; the
        dual attributes and operators need a closure). Default ``"box"``.
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``. Default ``(0, 0, 1, 1)``.

    Attributes
    ----------
    areas : (N,) ndarray
        Cell areas ``V_a``; they sum to the box (period) area.
    edges : (E, 2) ndarray of intp
        Delaunay edges ``a <= b``, each face once. Periodic: a face towards an image
        of ``b`` is an edge ``(a, b)``; with very few points one pair may appear more
        than once (different images), or as ``(a, a)``.
    face_lengths : (E,) ndarray
        ``A_ab``, exactly 0 for the diagonals of exactly cocircular quads.
    face_midpoints : (E, 2) ndarray
        Midpoint of each face (periodic: wrapped into the period). A face of zero length
        reports the midpoint of ``a-b``.
    unit_vectors : (E, 2) ndarray
        ``u_ab`` from ``a`` to ``b`` (periodic: to the image of ``b`` sharing the face).
    distances : (E,) ndarray
        ``r_ab``.
    c : (E, 2) ndarray
        ``c_ab`` = face midpoint - midpoint of ``a-b`` (0 for faces of zero length).
    wall_vectors : (N, 2) ndarray
        Sum over the box-wall pieces of each cell of length x outward normal, so
        ``sum_b A_ab u_ab + wall_vectors[a] = 0`` for every cell (it is zero for cells
        off the walls and in the periodic closure).

    Notes
    -----
    scipy's attributes describe the **unbounded** Voronoi diagram of ``points`` for every
    closure (computed on first access, in Rust; docs/scipy-parity.md):

    * ``vertices`` (V, 2): circumcentres of the Delaunay triangles, one per exactly
      cocircular cluster (a grid square gives one vertex);
    * ``ridge_points`` (R, 2) and ``ridge_vertices`` (list of ``[v1, v2]``): a ridge per
      Delaunay edge of non-zero face length, ``-1`` for the vertex at infinity;
    * ``regions`` (list of lists, counter-clockwise, ``-1`` where a hull cell opens)
      and ``point_region`` (``regions[point_region[a]]`` is the region of point ``a``;
      here ``point_region[a] == a``), ``ridge_dict``, ``furthest_site = False``;

    so :func:`scipy.spatial.voronoi_plot_2d` draws the diagram. ``cells`` gives the
    closed cells of the closure as polygons.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.random.default_rng(0).random((100, 2))
    >>> vor = Voronoi(pts)
    >>> bool(np.isclose(vor.areas.sum(), 1.0))
    True
    """

    def __init__(self, points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0)):
        from ..particles import Particles

        closure = "box" if closure is None else closure
        if closure not in _CLOSURES:
            raise ValueError(f"closure must be one of {_CLOSURES}, got {closure!r}")
        pts = as_points(points, dims=(2,), min_points=1 if closure == "periodic" else 3)
        if closure == "unbounded":
            if pts is points or not pts.flags.owndata:  # never alias the caller's array
                pts = pts.copy()
            pts.flags.writeable = False
            self.points, self.closure, self.box, self._dual = pts, closure, None, None
            _ = self._diagram  # triangulate now: bad input fails here
            return
        self._init(Particles(pts, closure, box))

    @classmethod
    def _from_particles(cls, particles) -> Voronoi:
        """The dual a :class:`partdiff.Particles` keeps (its closure and box)."""
        obj = cls.__new__(cls)
        obj._init(particles)
        return obj

    def _init(self, particles) -> None:
        self.points = particles.points
        self.closure = particles.closure
        self.box = particles.box
        self._dual = d = particles._set.voronoi_dual()
        self.areas = d.areas
        self.edges = d.edges
        self.face_lengths = d.face_lengths
        self.face_midpoints = d.face_midpoints
        self.unit_vectors = d.unit_vectors
        self.distances = d.distances
        self.c = d.c
        self.wall_vectors = d.wall_vectors

    def __reduce__(self):
        # rebuilt from the points and options (the construction is deterministic)
        return (_rebuild, (self.points, self.closure, self.box))

    def __getattr__(self, name):
        # only called for missing attributes: the dual ones of the unbounded diagram
        if name in _DUAL_ATTRS:
            raise AttributeError(
                f"Voronoi.{name} needs a closed diagram (closure='box' or 'periodic'), "
                f"this one has closure={self.closure!r}"
            )
        raise AttributeError(f"'Voronoi' object has no attribute {name!r}")

    def _require_dual(self):
        if self._dual is None:
            raise ValueError(
                "the Voronoi operators need a closed diagram (closure='box' or 'periodic'), "
                f"this one has closure={self.closure!r}"
            )
        return self._dual

    @property
    def n(self) -> int:
        """Number of particles ``N``."""
        return int(self.points.shape[0])

    # -- scipy.spatial.Voronoi attributes (the unbounded diagram) -----------------------

    ndim = 2
    furthest_site = False

    @property
    def npoints(self) -> int:
        """Number of input points."""
        return self.n

    @property
    def min_bound(self) -> np.ndarray:
        """Smallest coordinates of the points, ``(2,)``."""
        return self.points.min(axis=0)

    @property
    def max_bound(self) -> np.ndarray:
        """Largest coordinates of the points, ``(2,)``."""
        return self.points.max(axis=0)

    @cached_property
    def _diagram(self):
        return _core.voronoi_diagram(self.points)

    @property
    def vertices(self) -> np.ndarray:
        """(V, 2) ndarray: Voronoi vertices of the unbounded diagram."""
        return self._diagram[0]

    @property
    def ridge_points(self) -> np.ndarray:
        """(R, 2) ndarray of intp: the two points ``a < b`` each ridge separates."""
        return self._diagram[1]

    @cached_property
    def ridge_vertices(self) -> list[list[int]]:
        """List of ``[v1, v2]`` per ridge (vertex indices, ``-1`` at infinity, first)."""
        return self._diagram[2].tolist()

    @cached_property
    def regions(self) -> list[list[int]]:
        """Vertex indices of each point's region, counter-clockwise; ``-1`` marks where a
        region is unbounded. ``regions[point_region[a]]`` belongs to point ``a``."""
        ptr, verts = self._diagram[3], self._diagram[4]
        flat, p = verts.tolist(), ptr.tolist()
        return [flat[a:b] for a, b in itertools.pairwise(p)]

    @cached_property
    def point_region(self) -> np.ndarray:
        """(N,) ndarray of intp: index of each point's region in ``regions`` (the identity)."""
        return np.arange(self.n, dtype=np.intp)

    @cached_property
    def ridge_dict(self) -> dict:
        """``{(a, b): [v1, v2]}`` for every ridge."""
        return dict(zip(map(tuple, self.ridge_points.tolist()), self.ridge_vertices, strict=True))

    @cached_property
    def cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed cells of the closure as polygons, CSR ``(indptr, vertices)``.

        Cell ``a`` is ``vertices[indptr[a]:indptr[a + 1]]``, a ``(k, 2)`` counter-clockwise
        polygon: clipped to ``box`` for ``closure="box"``; for ``closure="periodic"`` the
        periodic cell around point ``a`` in the plane (it may reach across the period
        boundary; its area is ``areas[a]``). Not available for ``"unbounded"``.
        """
        if self.closure == "unbounded":
            raise ValueError("cells needs a closed diagram (closure='box' or 'periodic')")
        if self.closure == "box":
            return _core.voronoi_box_cells(self.points, tuple(self.box))
        return _core.voronoi_periodic_cells(self.points, tuple(self.box))


    @cached_property
    def volume_gradient(self):
        """Volume derivatives ``dV_a/dr_b`` (document §5.1) as ``(dVx, dVy)``.

        Two ``(N, N)`` ``scipy.sparse.csr_array``, row ``a`` = cell, column ``b`` =
        particle moved: ``A_ab (u_ab/2 - c_ab/r_ab)`` for ``b != a`` and
        ``-sum_{b != a} dV_b/dr_a`` on the diagonal. Columns sum to zero.
        """
        x, y = self._require_dual().volume_gradient()
        return csr_from_parts(x), csr_from_parts(y)

    def gradient(self):
        """Gradient operators ``(Gx, Gy)``, eq. 5.2 in difference form.

        Returns
        -------
        Gx, Gy : (N, N) scipy.sparse.csr_array
            ``grad p ~ (Gx @ p, Gy @ p)``.
        """
        x, y = self._require_dual().gradient()
        return csr_from_parts(x), csr_from_parts(y)

    def divergence(self):
        """Divergence operators ``(Dx, Dy)``, eq. 5.1.

        Returns
        -------
        Dx, Dy : (N, N) scipy.sparse.csr_array
            ``div v ~ Dx @ vx + Dy @ vy``.
        """
        x, y = self._require_dual().divergence()
        return csr_from_parts(x), csr_from_parts(y)

    def divgrad(self):
        """The div-grad Laplacian ``Dx @ Gx + Dy @ Gy``, an ``(N, N)`` csr_array."""
        return csr_from_parts(self._require_dual().divgrad())

    def covolume_laplacian(self):
        """Covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)``, ``(N, N)`` csr_array."""
        return csr_from_parts(self._require_dual().covolume_laplacian())

    def __repr__(self) -> str:
        return f"Voronoi(n={self.n}, closure={self.closure!r}, box={self.box})"


def _rebuild(points, closure, box):
    """Unpickle a :class:`Voronoi` (``Voronoi.__reduce__``)."""
    return Voronoi(points, closure=closure, box=box)
