"""One particle set behind every operator: :class:`Particles`.

A :class:`Particles` object validates the positions and the closure once and keeps, in
the Rust core (``partdiff._core.ParticleSet``), everything derived from them: the
kd-tree, the local spacing ``h`` (distance to the 6th nearest other particle in 2D),
neighbour lists, the Delaunay triangulation and the Voronoi dual, and the set-ups of
the operators built on it (the FEM mesh, SPH smoothing lengths and volumes). Every
operator of one object reuses them: the gradient and the divergence of one cloud share
one mesh or one dual, and SPH and max-ent share one kd-tree and one ``h``.

The free functions (:func:`partdiff.laplacian`, :func:`partdiff.gradient`, ...) build a
:class:`Particles` from their points and call its methods; they accept a
:class:`Particles` in place of the points too.
"""

from __future__ import annotations

import warnings

import numpy as np

from . import _core
from ._validate import as_points

__all__ = ["NearDuplicateWarning", "Particles", "as_particles"]

#: Particles closer than this fraction of their local spacing are near-duplicates.
NEAR_DUPLICATE_FRACTION = 1e-8


class NearDuplicateWarning(UserWarning):
    """Two particles are much closer than the local spacing: operator entries scale like
    the inverse of their distance (or its square) and can reach 1e16 without an error."""

_CLOSURES = (None, "box", "periodic")


def _as_box(box, dim: int):
    """``box`` as a list of ``2 * dim`` floats (coercion only: the core checks it)."""
    if box is None:
        return None
    try:
        b = [float(v) for v in np.asarray(box, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError):
        raise ValueError(f"box must be (x0, y0, x1, y1) numbers, got {box!r}") from None
    return b


class Particles:
    """A particle cloud and everything derived from it, built once.

    Parameters
    ----------
    points : (N, d) array_like, d in {1, 2, 3}
        Particle positions (a 1-D array is N points on a line). The array is copied.
    closure : {None, "box", "periodic"}, optional
        How the cloud is closed: ``None`` (the operators cover the cloud's convex hull),
        ``"box"`` (Voronoi cells clipped to ``box``; every point must lie in it) or
        ``"periodic"`` (periodic images; points in ``[x0, x1) × [y0, y1)``).
    box : sequence of 2·d floats, optional
        ``(x0, x1)`` in 1D, ``(x0, y0, x1, y1)`` in 2D: the clipping box or the period.
        Required with a closure.

    Notes
    -----
    With ``closure="box"`` the box clips the Voronoi cells; the FEM mesh still covers
    the convex hull of the points and SPH and max-ent neighbourhoods are not cut.

    Examples
    --------
    >>> import numpy as np, partdiff as pdf
    >>> pts = np.random.default_rng(0).random((400, 2))
    >>> P = pdf.Particles(pts, closure="box", box=(0, 0, 1, 1))
    >>> Gx, Gy = P.gradient("fem")            # one mesh ...
    >>> Dx, Dy = P.divergence("fem")          # ... shared by both
    >>> bool(np.isclose(P.voronoi.areas.sum(), 1.0))
    True
    >>> P.h.shape
    (400,)
    """

    def __init__(self, points, closure: str | None = None, box=None):
        if closure not in _CLOSURES:
            raise ValueError(f"closure must be None, 'box' or 'periodic', got {closure!r}")
        pts = as_points(points, dims=(1, 2, 3), min_points=1)
        if pts is points or not pts.flags.owndata:  # never alias the caller's array
            pts = pts.copy()
        pts.flags.writeable = False
        self._set = _core.ParticleSet(pts, closure, _as_box(box, pts.shape[1]))
        self._points = pts
        self._cache: dict = {}

    # -- what it is --------------------------------------------------------------------

    @property
    def points(self) -> np.ndarray:
        """(N, d) read-only positions."""
        return self._points

    @property
    def n(self) -> int:
        """Number of particles."""
        return self._points.shape[0]

    @property
    def dim(self) -> int:
        """Dimension ``d``."""
        return self._points.shape[1]

    @property
    def closure(self) -> str | None:
        """``None``, ``"box"`` or ``"periodic"``."""
        return self._set.closure

    @property
    def box(self) -> tuple | None:
        """The box ``(lo..., hi...)``, or ``None``."""
        b = self._set.box
        return None if b is None else tuple(b)

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        return f"Particles(n={self.n}, dim={self.dim}, closure={self.closure!r}, box={self.box})"

    def __reduce__(self):
        # rebuilt from the positions and the closure (cheap and exact)
        return (Particles, (np.array(self._points), self.closure, self.box))

    # -- geometry ----------------------------------------------------------------------

    @property
    def h(self) -> np.ndarray:
        """(N,) local spacing: distance to the 6th nearest other particle in 2D (the
        2nd in 1D, the 12th in 3D), computed once."""
        return self.spacing()

    def spacing(self, k: int | None = None) -> np.ndarray:
        """Distance from each particle to its ``k``-th nearest other particle.

        Parameters
        ----------
        k : int, optional
            Default: 6 in 2D, 2 in 1D, 12 in 3D (cached).

        Returns
        -------
        h : (N,) ndarray
        """
        k = {1: 2, 2: 6, 3: 12}[self.dim] if k is None else _positive_int(k, "k")
        key = ("spacing", k)
        if key not in self._cache:
            h = self._set.spacing(k)
            h.flags.writeable = False
            self._cache[key] = h
        return self._cache[key]

    @property
    def hull(self) -> np.ndarray:
        """(K,) indices of the particles on the boundary of the convex hull, collinear
        ones included (2D: counter-clockwise; 1D: the two ends; 3D: Qhull's vertices and
        the points on its facets). Empty with a periodic closure. Their operator rows
        are one-sided: the operators leave them empty by default."""
        if "hull" not in self._cache:
            if self.dim == 3 and self.closure != "periodic":
                from scipy.spatial import ConvexHull, QhullError

                try:
                    q = ConvexHull(self._points, qhull_options="Qc")
                except QhullError as exc:
                    # flat (coplanar, collinear) sets and too few points: Qhull's own
                    # message names no argument and tells nothing of the way out
                    n = len(self._points)
                    raise _core.GeometryError(
                        f"points: the {n} points span no volume (they lie in one plane, "
                        "on one line, or are fewer than 4), so their 3D convex hull, "
                        "which the default boundary='hull' leaves out, does not exist; "
                        "pass boundary='none' or the boundary indices yourself"
                    ) from exc
                h = np.union1d(q.vertices, q.coplanar[:, 0]).astype(np.intp)
            else:
                h = self._set.hull()
            h.flags.writeable = False
            self._cache["hull"] = h
        return self._cache["hull"]

    @property
    def boundary_layer(self) -> np.ndarray:
        """(K,) sorted indices of the particles whose operator rows are one-sided: the
        :attr:`hull` particles and, in 2D, those closer to the hull's boundary than their
        local spacing :attr:`h` (they stand on the slivers along the hull of the Delaunay
        mesh). The operators leave these rows empty by default (``boundary="hull"``).
        Empty with a periodic closure."""
        if "boundary_layer" not in self._cache:
            b = self.hull if self.dim == 3 else self._set.boundary_layer()
            b = np.sort(b)
            b.flags.writeable = False
            self._cache["boundary_layer"] = b
        return self._cache["boundary_layer"]

    def neighbours(self, r):
        """Every particle within ``r`` of each particle (periodic images included).

        Parameters
        ----------
        r : float or (N,) array_like
            Radius, one for all or one per particle.

        Returns
        -------
        indptr : (N + 1,) ndarray of intp
        indices : ndarray of int32
            The neighbours of ``a`` (``a`` itself included) are
            ``indices[indptr[a]:indptr[a + 1]]``, sorted.
        """
        radii = np.asarray(r, dtype=np.float64)
        if radii.ndim == 0:
            radii = np.full(self.n, float(radii))
        if radii.shape != (self.n,):
            raise ValueError(f"r must be a number or an array of shape ({self.n},), got {radii.shape}")
        return self._set.within(np.ascontiguousarray(radii))

    @property
    def delaunay(self):
        """The Delaunay triangulation (2D), a :class:`partdiff.Delaunay`, built once."""
        if "delaunay" not in self._cache:
            from .geometry.delaunay import Delaunay

            self._cache["delaunay"] = Delaunay._from_core(self._set.triangulation(), self._points)
        return self._cache["delaunay"]

    @property
    def voronoi(self):
        """The Voronoi dual of the closure (2D), a :class:`partdiff.Voronoi`, built once."""
        if "voronoi" not in self._cache:
            from .geometry.voronoi import Voronoi

            self._cache["voronoi"] = Voronoi._from_particles(self)
        return self._cache["voronoi"]

    # -- operators ---------------------------------------------------------------------

    def laplacian(self, method: str = "fem-lumped", **opts):
        """Laplacian operator on these particles; see :func:`partdiff.laplacian`."""
        from .operators import laplacian

        return laplacian(self, method, **opts)

    def gradient(self, method: str = "voronoi", **opts):
        """Gradient operators on these particles; see :func:`partdiff.gradient`."""
        from .operators import gradient

        return gradient(self, method, **opts)

    def divergence(self, method: str = "voronoi", **opts):
        """Divergence operators on these particles; see :func:`partdiff.divergence`."""
        from .operators import divergence

        return divergence(self, method, **opts)

    def shape_functions(self, at=None, **opts):
        """Max-ent shape functions; see :func:`partdiff.shape_functions`."""
        from .operators.maxent import shape_functions

        return shape_functions(self, at, **opts)

    # -- moving ------------------------------------------------------------------------

    def update(self, points) -> None:
        """Move the particles (same number); periodic axes are wrapped into the box.

        Everything derived from the positions is rebuilt on next use.
        """
        pts = as_points(points, dims=(self.dim,), min_points=self.n)
        if pts.shape[0] != self.n:
            raise ValueError(f"update needs {self.n} points, got {pts.shape[0]}")
        self._set.set_positions(pts)
        new = self._set.points
        new.flags.writeable = False
        self._points = new
        self._cache.clear()

    # -- shared set-ups (used by the operator modules) ---------------------------------

    def _cached(self, key, build):
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def _warn_near_duplicates(self) -> None:
        """Warn (once per set) if two particles are closer than
        ``NEAR_DUPLICATE_FRACTION`` times the local spacing."""
        if "near_duplicate" in self._cache or self.n <= {1: 2, 2: 6, 3: 12}[self.dim]:
            return
        try:
            found = self._set.near_duplicate(NEAR_DUPLICATE_FRACTION)
        except ValueError:
            found = None  # exact duplicates: the builders raise with their indices
        self._cache["near_duplicate"] = found
        if found is not None:
            a, b, r, h = found
            warnings.warn(
                f"particles {min(a, b)} and {max(a, b)} are {r:.3g} apart, "
                f"{r / h:.1e} times the local spacing {h:.3g}: operator entries near "
                f"them scale like 1/distance (or its square); merge or remove one",
                NearDuplicateWarning,
                stacklevel=4,
            )

    def _fem_mesh(self):
        return self._cached("fem_mesh", self._set.fem_mesh)

    def _sph(self, kernel: str, h, eta: float, k: int):
        return self._cached(("sph", kernel, h, eta, k), lambda: self._set.sph(kernel, h, eta, k))


def _positive_int(k, name: str) -> int:
    import operator

    try:
        if isinstance(k, bool):
            raise TypeError
        k = operator.index(k)
    except TypeError:
        raise ValueError(f"{name} must be a positive integer, got {k!r}") from None
    if k < 1:
        raise ValueError(f"{name} must be >= 1, got {k}")
    return k


def as_particles(points, closure=None, box=None) -> Particles:
    """``points`` if it is a :class:`Particles` (then ``closure`` and ``box`` must be
    ``None`` or equal to its own), else ``Particles(points, closure, box)``."""
    if isinstance(points, Particles):
        if (closure is not None and closure != points.closure) or (
            box is not None and tuple(_as_box(box, points.dim)) != points.box
        ):
            raise ValueError(
                "closure and box are fixed by the Particles object; build another one to "
                "change them"
            )
        return points
    return Particles(points, closure, box)
