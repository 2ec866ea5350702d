"""Voronoi-particle operators (document §5.1, §5.2) on the dual of :mod:`partdiff.geometry.voronoi`.

Operators (all ``(N, N)`` CSR acting on nodal values):

* gradient, eq. 5.2, in difference form
  ``(grad p)_a = (1/V_a) sum_b A_ab [u_ab/2 + c_ab/r_ab] (p_b - p_a)``. It equals eq. 5.2
  on cells closed by their faces, annihilates constants in box-clipped cells too, and is
  exact for linear fields on every cell closed by its faces;
* divergence, eq. 5.1,
  ``(div v)_a = (1/V_a) sum_b A_ab [u_ab/2 - c_ab/r_ab] . (v_b - v_a)``;
* ``voronoi-divgrad``: ``Dx @ Gx + Dy @ Gy``;
* covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)`` (document §5.3.3 with the
  sign fixed).
"""

from __future__ import annotations

from .._sparse import csr_from_parts
from .._validate import as_optional_mask, as_points
from ..particles import Particles, as_particles

__all__ = [
    "covolume_laplacian",
    "voronoi_divergence",
    "voronoi_divgrad",
    "voronoi_gradient",
]


def _particles(points, closure=None, box=None) -> Particles:
    """``points`` as a :class:`partdiff.Particles` with the Voronoi closure rules: "box"
    (the default) or "periodic", default box ``(0, 0, 1, 1)``. A :class:`Particles` is
    used as it is."""
    if isinstance(points, Particles):
        return as_particles(points, closure, box)
    closure = "box" if closure is None else closure
    if closure not in ("box", "periodic"):
        raise ValueError(f"closure must be one of ('box', 'periodic'), got {closure!r}")
    pts = as_points(points, dims=(2,), min_points=3 if closure == "box" else 1)
    return Particles(pts, closure, (0.0, 0.0, 1.0, 1.0) if box is None else box)


def _operators(points, closure, box, which: str, boundary=None):
    """The operator matrices ``which`` (a list of csr_array), with the rows of the
    ``boundary`` particles empty.

    Built in Rust on the particle set's Voronoi dual, which is kept on its internal
    labels along the Hilbert curve (cache locality) and shared by every operator of one
    :class:`partdiff.Particles`; nothing of the dual is materialised in numpy.
    """
    P = _particles(points, closure, box)
    mask = as_optional_mask(boundary, P.n)
    return [csr_from_parts(m) for m in P._set.voronoi_operators(which, mask)]


def voronoi_gradient(points, closure: str | None = None, box=None, boundary=None):
    """Voronoi-particle gradient (document eq. 5.2, difference form).

    Parameters
    ----------
    points : (N, 2) array_like or Particles
        Particle positions (a :class:`partdiff.Particles` brings its own closure).
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`partdiff.Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period. Default ``(0, 0, 1, 1)``.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    Gx, Gy : (N, N) scipy.sparse.csr_array
        ``(grad p)_a ~ (Gx @ p, Gy @ p)``; exact for linear ``p`` on cells closed by
        their faces, zero for constants everywhere.
    """
    return tuple(_operators(points, closure, box, "gradient", boundary))


def voronoi_divergence(
    points, closure: str | None = None, box=None, boundary=None
):
    """Voronoi-particle divergence (document eq. 5.1).

    Parameters
    ----------
    points : (N, 2) array_like or Particles
        Particle positions (a :class:`partdiff.Particles` brings its own closure).
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`partdiff.Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period. Default ``(0, 0, 1, 1)``.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    Dx, Dy : (N, N) scipy.sparse.csr_array
        ``(div v)_a ~ Dx @ vx + Dy @ vy``.
    """
    return tuple(_operators(points, closure, box, "divergence", boundary))


def voronoi_divgrad(points, closure: str | None = None, box=None, boundary=None):
    """Laplacian as divergence of gradient, ``Dx @ Gx + Dy @ Gy`` (``voronoi-divgrad``).

    Parameters
    ----------
    points : (N, 2) array_like or Particles
        Particle positions (a :class:`partdiff.Particles` brings its own closure).
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`partdiff.Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period. Default ``(0, 0, 1, 1)``.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array
    """
    return _operators(points, closure, box, "divgrad", boundary)[0]


def covolume_laplacian(
    points, closure: str | None = None, box=None, boundary=None
):
    """Covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)`` (docs/definitions.md §3 item 2, §9).

    Parameters
    ----------
    points : (N, 2) array_like or Particles
        Particle positions (a :class:`partdiff.Particles` brings its own closure).
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`partdiff.Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period. Default ``(0, 0, 1, 1)``.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array
        Zero on linear functions at cells closed by their faces; exact on quadratics
        on a regular grid.
    """
    return _operators(points, closure, box, "covolume", boundary)[0]
