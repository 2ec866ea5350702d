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

import math
from functools import cached_property

from .. import _core
from .._sparse import csr_from_parts
from .._validate import as_points

__all__ = ["Voronoi"]

_CLOSURES = ("box", "periodic")


def _as_box(box, name: str = "box") -> tuple[float, float, float, float]:
    try:
        b = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (x0, y0, x1, y1), got {box!r}") from None
    if len(b) != 4 or not all(math.isfinite(v) for v in b) or b[2] <= b[0] or b[3] <= b[1]:
        raise ValueError(
            f"{name} must be finite (x0, y0, x1, y1) with x1 > x0, y1 > y0, got {box!r}"
        )
    return b


class Voronoi:
    """Voronoi dual of a 2D point cloud with box or periodic closure.

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions. For ``closure="box"`` they must lie in the box, for
        ``closure="periodic"`` in ``[x0, x1) x [y0, y1)``.
    closure : {"box", "periodic", None}, optional
        ``"box"`` (or ``None``) clips the cells to ``box`` (walls are not faces; a face the box
        clips away keeps its edge with length 0). ``"periodic"`` makes ``box`` the
        period and closes the cells with ghost images. Default ``"box"``.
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

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.random.default_rng(0).random((100, 2))
    >>> vor = Voronoi(pts)
    >>> bool(np.isclose(vor.areas.sum(), 1.0))
    True
    """

    def __init__(self, points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0)):
        closure = "box" if closure is None else closure
        if closure not in _CLOSURES:
            raise ValueError(f"closure must be one of {_CLOSURES}, got {closure!r}")
        b = _as_box(box)
        pts = as_points(points, dims=(2,), min_points=3 if closure == "box" else 1)
        self.points = pts
        self.closure = closure
        self.box = b
        if closure == "box":
            # triangulated in Rust: no round trip of the triangles through numpy
            self._dual = _core.VoronoiDual.from_points_box(pts, b)
        else:
            # ghost images, triangulation and the margin loop in Rust
            self._dual = _core.VoronoiDual.from_points_periodic(pts, b)
        d = self._dual
        self.areas = d.areas
        self.edges = d.edges
        self.face_lengths = d.face_lengths
        self.face_midpoints = d.face_midpoints
        self.unit_vectors = d.unit_vectors
        self.distances = d.distances
        self.c = d.c
        self.wall_vectors = d.wall_vectors

    @property
    def n(self) -> int:
        """Number of particles ``N``."""
        return self._dual.n

    @cached_property
    def volume_gradient(self):
        """Volume derivatives ``dV_a/dr_b`` (document §5.1) as ``(dVx, dVy)``.

        Two ``(N, N)`` ``scipy.sparse.csr_array``, row ``a`` = cell, column ``b`` =
        particle moved: ``A_ab (u_ab/2 - c_ab/r_ab)`` for ``b != a`` and
        ``-sum_{b != a} dV_b/dr_a`` on the diagonal. Columns sum to zero.
        """
        x, y = self._dual.volume_gradient()
        return csr_from_parts(x), csr_from_parts(y)

    def gradient(self):
        """Gradient operators ``(Gx, Gy)``, eq. 5.2 in difference form.

        Returns
        -------
        Gx, Gy : (N, N) scipy.sparse.csr_array
            ``grad p ~ (Gx @ p, Gy @ p)``.
        """
        x, y = self._dual.gradient()
        return csr_from_parts(x), csr_from_parts(y)

    def divergence(self):
        """Divergence operators ``(Dx, Dy)``, eq. 5.1.

        Returns
        -------
        Dx, Dy : (N, N) scipy.sparse.csr_array
            ``div v ~ Dx @ vx + Dy @ vy``.
        """
        x, y = self._dual.divergence()
        return csr_from_parts(x), csr_from_parts(y)

    def divgrad(self):
        """The div-grad Laplacian ``Dx @ Gx + Dy @ Gy``, an ``(N, N)`` csr_array."""
        return csr_from_parts(self._dual.divgrad())

    def covolume_laplacian(self):
        """Covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)``, ``(N, N)`` csr_array."""
        return csr_from_parts(self._dual.covolume_laplacian())

    def __repr__(self) -> str:
        return f"Voronoi(n={self.n}, closure={self.closure!r}, box={self.box})"
