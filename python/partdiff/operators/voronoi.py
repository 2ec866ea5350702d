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

from .. import _core
from .._sparse import clear_rows, csr_from_parts
from .._validate import as_mask, as_optional_mask, as_points
from ..geometry.voronoi import Voronoi, _as_box

__all__ = [
    "covolume_laplacian",
    "voronoi_divergence",
    "voronoi_divgrad",
    "voronoi_gradient",
]


def _operators(points, closure, box, which: str, boundary=None):
    """The operator matrices ``which`` of :class:`Voronoi` (a list of csr_array), with
    the rows of the ``boundary`` particles empty.

    With the box closure they are built in Rust on the particles relabelled along the
    Hilbert curve (cache locality) without materialising the dual's arrays in numpy;
    the periodic closure goes through :class:`Voronoi`.
    """
    closure = "box" if closure is None else closure
    if closure == "box":
        b = _as_box(box)
        pts = as_points(points, dims=(2,), min_points=3)
        mask = as_optional_mask(boundary, len(pts))
        return [csr_from_parts(m) for m in _core.voronoi_box_operators(pts, b, which, mask)]
    vor = Voronoi(points, closure=closure, box=box)
    build = {
        "gradient": vor.gradient,
        "divergence": vor.divergence,
        "divgrad": vor.divgrad,
        "covolume": vor.covolume_laplacian,
    }[which]
    built = build()
    ops = list(built) if isinstance(built, tuple) else [built]
    if boundary is None:
        return ops
    mask = as_mask(boundary, vor.n)
    return [clear_rows(m, mask) for m in ops]


def voronoi_gradient(points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0), boundary=None):
    """Voronoi-particle gradient (document eq. 5.2, difference form).

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions.
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period.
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
    points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0), boundary=None
):
    """Voronoi-particle divergence (document eq. 5.1).

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions.
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    Dx, Dy : (N, N) scipy.sparse.csr_array
        ``(div v)_a ~ Dx @ vx + Dy @ vy``.
    """
    return tuple(_operators(points, closure, box, "divergence", boundary))


def voronoi_divgrad(points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0), boundary=None):
    """Laplacian as divergence of gradient, ``Dx @ Gx + Dy @ Gy`` (``voronoi-divgrad``).

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions.
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array
    """
    return _operators(points, closure, box, "divgrad", boundary)[0]


def covolume_laplacian(
    points, closure: str | None = "box", box=(0.0, 0.0, 1.0, 1.0), boundary=None
):
    """Covolume Laplacian ``(1/V_a) sum_b (A_ab/r_ab)(f_b - f_a)`` (docs/definitions.md §3 item 2, §9).

    Parameters
    ----------
    points : (N, 2) array_like
        Particle positions.
    closure : {"box", "periodic", None}, optional
        Cell closure, see :class:`Voronoi` (``None`` means ``"box"``).
    box : (4,) tuple of float, optional
        ``(x0, y0, x1, y1)``, the clipping box or the period.
    boundary : (N,) bool or index array, optional
        Particles on which nothing is evaluated: their rows are empty.

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array
        Zero on linear functions at cells closed by their faces; exact on quadratics
        on a regular grid.
    """
    return _operators(points, closure, box, "covolume", boundary)[0]
