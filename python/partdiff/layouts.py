"""Particle layouts and test functions of the convergence studies (docs/definitions.md §4).

Domains: 1D ``[0, 1]``, 2D ``[0, 1]²``. Layouts of ``n`` interior particles:

* ``"regular"``: the interior grid with spacing ``s = 1/(L+1)``, at ``k s`` for
  ``k = 1 … L`` (1D ``L = n``; 2D an ``L × L`` grid with ``L = round(√n)``, so
  ``n_interior = L²``). The document's formulas of §5.3 do not lie in ``[0, 1]``
  (docs/definitions.md §9 gives the definition used here).
* ``"perturbed"``: the regular grid with every particle displaced uniformly within a
  square (1D: an interval) of side 10 % of the spacing, centred on its grid site.
* ``"random"``: uniform in the open domain.

The boundary ring (``ring=True``) carries the exact values of ``f``; nothing is
evaluated on it. 1D: the points 0 and 1. 2D: ``4M`` points equispaced on the
perimeter with ``M = round(√n) + 1`` segments per side, corners included — spacing
``1/(round(√n) + 1) ≈ 1/√n``, chosen so that for the regular layout the ring lies on
the grid lines and the whole cloud is one ``(L+2) × (L+2)`` grid. Interior particles
come first, the ring after them.

The "deep interior" is the set of interior particles at distance ≥ 0.1 from the
domain boundary (up to 1e-12, so that grid points at exactly 0.1 count on both sides). Periodic clouds (:func:`periodic_layout`) fill the periodic unit
square with no ring.

Test functions (:func:`test_function`) carry exact values, gradients and Laplacians:
``sin1d`` = sin(2πx)/(2π)², ``sin2d`` = sin(2πx) sin(2πy)/(2π)² (FEM, §5.3),
``cos1d`` = cos(2πx)/(2π)², ``cos2d_x`` = cos(2πx)/(2π)² in 2D,
``cos2d`` = cos(2πx) cos(2πy)/(2π)² (max-ent, §7.3), ``P`` = sin(2πx) and the vector
field ``v`` = (sin(2πx), 0) (gradient/divergence study, §5.2), and the monomials
``1``, ``x``, ``y``, ``x2``, ``xy``, ``y2``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "KINDS",
    "TEST_FUNCTIONS",
    "Cloud",
    "TestFunction",
    "layout",
    "periodic_layout",
    "test_function",
]

KINDS = ("regular", "perturbed", "random")
DEEP = 0.1
PERTURBATION = 0.1  # side of the displacement square, in units of the spacing


@dataclass(frozen=True, eq=False)
class Cloud:
    """A particle cloud of the convergence studies.

    Attributes
    ----------
    points : (N, d) ndarray
        Interior particles first, then the boundary ring.
    boundary : (N,) bool ndarray
        The ring (Dirichlet particles; nothing is evaluated on them).
    interior : (N,) bool ndarray
        ``~boundary``.
    deep : (N,) bool ndarray
        Interior particles at distance ≥ 0.1 from the domain boundary.
    dim : int
    kind : str
        ``"regular"``, ``"perturbed"`` or ``"random"``.
    n_interior : int
        Number of interior particles (``L²`` for grids in 2D).
    periodic : bool
        True for :func:`periodic_layout` clouds (domain the periodic unit square).
    spacing : float
        Grid spacing of the regular layout (mean spacing ``n^(-1/d)`` for random).
    """

    points: np.ndarray
    boundary: np.ndarray
    interior: np.ndarray
    deep: np.ndarray
    dim: int
    kind: str
    n_interior: int
    periodic: bool = False
    spacing: float = float("nan")

    @property
    def n(self) -> int:
        """Total number of particles (interior and ring)."""
        return int(self.points.shape[0])


def _check(kind, n, dim, seed):
    if kind not in KINDS:
        raise ValueError(f"unknown layout {kind!r}; choose one of {', '.join(KINDS)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if dim not in (1, 2):
        raise ValueError(f"dim must be 1 or 2, got {dim!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")


def _grid_side(n: int, dim: int) -> int:
    return int(n) if dim == 1 else max(1, round(np.sqrt(n)))


def _open_uniform(rng, shape) -> np.ndarray:
    # Uniform in (0, 1): numpy's [low, high) with the smallest positive low.
    return rng.uniform(np.nextafter(0.0, 1.0), 1.0, size=shape)


def _ring(n: int, dim: int) -> np.ndarray:
    if dim == 1:
        return np.array([[0.0], [1.0]])
    m = max(1, round(np.sqrt(n))) + 1
    t = np.arange(m) / m
    zeros, ones = np.zeros(m), np.ones(m)
    sides = [
        np.column_stack([t, zeros]),  # bottom, left to right
        np.column_stack([ones, t]),  # right, upwards
        np.column_stack([1.0 - t, ones]),  # top, right to left
        np.column_stack([zeros, 1.0 - t]),  # left, downwards
    ]
    return np.vstack(sides)


def layout(kind: str, n: int, dim: int, seed: int = 0, ring: bool = True) -> Cloud:
    """Particles in ``[0, 1]^dim`` for the convergence studies.

    Parameters
    ----------
    kind : {"regular", "perturbed", "random"}
    n : int
        Requested number of interior particles (2D grids use ``L = round(√n)`` per
        side, so ``n_interior = L²``).
    dim : {1, 2}
    seed : int, optional
        Seed of ``np.random.default_rng`` (perturbed and random layouts).
    ring : bool, optional
        Append the boundary ring (default True).

    Returns
    -------
    cloud : Cloud
        ``points`` has shape ``(n_interior + n_ring, dim)``.

    Examples
    --------
    >>> c = layout("regular", 4, 1)
    >>> c.points[:, 0]
    array([0.2, 0.4, 0.6, 0.8, 0. , 1. ])
    >>> c.boundary.nonzero()[0]
    array([4, 5])
    >>> layout("random", 100, 2, seed=3).n_interior
    100
    """
    _check(kind, n, dim, seed)
    if kind == "random":
        inner = _open_uniform(np.random.default_rng(seed), (int(n), dim))
        spacing = float(n) ** (-1.0 / dim)
    else:
        side = _grid_side(n, dim)
        spacing = 1.0 / (side + 1)
        k = np.arange(1, side + 1) * spacing
        if dim == 1:
            inner = k[:, None]
        else:
            gx, gy = np.meshgrid(k, k, indexing="xy")
            inner = np.column_stack([gx.ravel(), gy.ravel()])
        if kind == "perturbed":
            rng = np.random.default_rng(seed)
            half = 0.5 * PERTURBATION * spacing
            inner = inner + rng.uniform(-half, half, size=inner.shape)
    ni = inner.shape[0]
    pts = np.vstack([inner, _ring(n, dim)]) if ring else inner
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    boundary = np.zeros(pts.shape[0], dtype=bool)
    boundary[ni:] = True
    interior = ~boundary
    dist = np.minimum(pts, 1.0 - pts).min(axis=1)
    # A tolerance of 1e-12 keeps grid points at exactly 0.1 from either side (1 − 0.9 < 0.1
    # in floating point).
    deep = interior & (dist >= DEEP - 1e-12)
    return Cloud(pts, boundary, interior, deep, dim, kind, ni, False, spacing)


def periodic_layout(kind: str, n: int, seed: int = 0, dim: int = 2) -> Cloud:
    """Particles filling the periodic unit square (or segment), with no ring.

    Parameters
    ----------
    kind : {"regular", "perturbed", "random"}
        ``"regular"``: the cell-centred grid ``(k + ½)/L``, ``L = round(√n)`` (1D
        ``L = n``); ``"perturbed"``: plus a uniform displacement within a square of side
        10 % of the spacing (wrapped into ``[0, 1)``); ``"random"``: uniform in
        ``[0, 1)^dim``.
    n : int
        Requested number of particles.
    seed : int, optional
    dim : {1, 2}, optional

    Returns
    -------
    cloud : Cloud
        ``periodic=True``; every particle is interior and deep.

    Examples
    --------
    >>> periodic_layout("regular", 4, dim=1).points[:, 0]
    array([0.125, 0.375, 0.625, 0.875])
    """
    _check(kind, n, dim, seed)
    if kind == "random":
        pts = np.random.default_rng(seed).random((int(n), dim))
        spacing = float(n) ** (-1.0 / dim)
    else:
        side = _grid_side(n, dim)
        spacing = 1.0 / side
        k = (np.arange(side) + 0.5) * spacing
        if dim == 1:
            pts = k[:, None]
        else:
            gx, gy = np.meshgrid(k, k, indexing="xy")
            pts = np.column_stack([gx.ravel(), gy.ravel()])
        if kind == "perturbed":
            half = 0.5 * PERTURBATION * spacing
            pts = np.mod(pts + np.random.default_rng(seed).uniform(-half, half, pts.shape), 1.0)
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    ones = np.ones(pts.shape[0], dtype=bool)
    return Cloud(pts, ~ones, ones, ones.copy(), dim, kind, pts.shape[0], True, spacing)


# -- test functions ------------------------------------------------------------------

_TWO_PI = 2.0 * np.pi
_K2 = _TWO_PI**2


def _coords(points) -> np.ndarray:
    a = np.asarray(points, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] not in (1, 2):
        raise ValueError(f"points must have shape (n,) or (n, d) with d in (1, 2), got {a.shape}")
    return a


@dataclass(frozen=True)
class TestFunction:
    """A test function with its exact derivatives.

    Methods take points of shape ``(n,)`` or ``(n, d)``.

    Attributes
    ----------
    name : str
    dim : int or None
        Required dimension (None: any).
    vector : bool
        True for the vector field ``v`` (values ``(n, 2)``, gradient the Jacobian
        ``(n, 2, 2)`` with ``J[:, i, j] = ∂v_i/∂x_j``, and a divergence).
    """

    __test__ = False  # not a pytest test class

    name: str
    dim: int | None
    _value: Callable
    _gradient: Callable
    _laplacian: Callable
    vector: bool = False
    _divergence: Callable | None = None

    def _x(self, points) -> np.ndarray:
        x = _coords(points)
        if self.dim is not None and x.shape[1] != self.dim:
            raise ValueError(
                f"test function {self.name!r} is {self.dim}D, got points of shape {x.shape}"
            )
        return x

    def value(self, points) -> np.ndarray:
        """Values: ``(n,)`` (``(n, 2)`` for a vector field)."""
        return self._value(self._x(points))

    def gradient(self, points) -> np.ndarray:
        """Exact gradient ``(n, d)`` (Jacobian ``(n, 2, 2)`` for a vector field)."""
        return self._gradient(self._x(points))

    def laplacian(self, points) -> np.ndarray:
        """Exact Laplacian ``(n,)`` (``(n, 2)`` for a vector field)."""
        return self._laplacian(self._x(points))

    def divergence(self, points) -> np.ndarray:
        """Exact divergence ``(n,)`` of a vector field."""
        if self._divergence is None:
            raise ValueError(f"{self.name!r} is a scalar function; it has no divergence")
        return self._divergence(self._x(points))


def _s(x):
    return np.sin(_TWO_PI * x)


def _c(x):
    return np.cos(_TWO_PI * x)


def _monomial(name: str, i: int, j: int) -> TestFunction:
    def y_of(p):
        if j and p.shape[1] < 2:
            raise ValueError(f"monomial {name!r} needs 2D points")
        return p[:, 1] if p.shape[1] == 2 else np.zeros(p.shape[0])

    def pw(v, k):
        return v**k if k >= 0 else np.zeros_like(v)

    def value(p):
        return pw(p[:, 0], i) * pw(y_of(p), j)

    def gradient(p):
        x, y = p[:, 0], y_of(p)
        g = [i * pw(x, i - 1) * pw(y, j), j * pw(x, i) * pw(y, j - 1)]
        return np.column_stack(g[: p.shape[1]])

    def laplacian(p):
        x, y = p[:, 0], y_of(p)
        return i * (i - 1) * pw(x, i - 2) * pw(y, j) + j * (j - 1) * pw(x, i) * pw(y, j - 2)

    return TestFunction(name, 2 if j else None, value, gradient, laplacian)


def _build() -> dict[str, TestFunction]:
    fs = [
        TestFunction(
            "sin1d",
            1,
            lambda p: _s(p[:, 0]) / _K2,
            lambda p: (_c(p[:, 0]) / _TWO_PI)[:, None],
            lambda p: -_s(p[:, 0]),
        ),
        TestFunction(
            "sin2d",
            2,
            lambda p: _s(p[:, 0]) * _s(p[:, 1]) / _K2,
            lambda p: (
                np.column_stack([_c(p[:, 0]) * _s(p[:, 1]), _s(p[:, 0]) * _c(p[:, 1])]) / _TWO_PI
            ),
            lambda p: -2.0 * _s(p[:, 0]) * _s(p[:, 1]),
        ),
        TestFunction(
            "cos1d",
            1,
            lambda p: _c(p[:, 0]) / _K2,
            lambda p: (-_s(p[:, 0]) / _TWO_PI)[:, None],
            lambda p: -_c(p[:, 0]),
        ),
        TestFunction(
            "cos2d_x",
            2,
            lambda p: _c(p[:, 0]) / _K2,
            lambda p: np.column_stack([-_s(p[:, 0]) / _TWO_PI, np.zeros(p.shape[0])]),
            lambda p: -_c(p[:, 0]),
        ),
        TestFunction(
            "cos2d",
            2,
            lambda p: _c(p[:, 0]) * _c(p[:, 1]) / _K2,
            lambda p: (
                -np.column_stack([_s(p[:, 0]) * _c(p[:, 1]), _c(p[:, 0]) * _s(p[:, 1])]) / _TWO_PI
            ),
            lambda p: -2.0 * _c(p[:, 0]) * _c(p[:, 1]),
        ),
        TestFunction(
            "P",
            2,
            lambda p: _s(p[:, 0]),
            lambda p: np.column_stack([_TWO_PI * _c(p[:, 0]), np.zeros(p.shape[0])]),
            lambda p: -_K2 * _s(p[:, 0]),
        ),
        TestFunction(
            "v",
            2,
            lambda p: np.column_stack([_s(p[:, 0]), np.zeros(p.shape[0])]),
            lambda p: _jacobian_v(p),
            lambda p: np.column_stack([-_K2 * _s(p[:, 0]), np.zeros(p.shape[0])]),
            vector=True,
            _divergence=lambda p: _TWO_PI * _c(p[:, 0]),
        ),
    ]
    for name, (i, j) in {
        "1": (0, 0),
        "x": (1, 0),
        "y": (0, 1),
        "x2": (2, 0),
        "xy": (1, 1),
        "y2": (0, 2),
    }.items():
        fs.append(_monomial(name, i, j))
    return {f.name: f for f in fs}


def _jacobian_v(p):
    j = np.zeros((p.shape[0], 2, 2))
    j[:, 0, 0] = _TWO_PI * _c(p[:, 0])
    return j


TEST_FUNCTIONS: dict[str, TestFunction] = _build()


def test_function(name: str) -> TestFunction:
    """The test function called ``name`` (see ``TEST_FUNCTIONS``).

    Parameters
    ----------
    name : str
        ``"sin1d"``, ``"sin2d"``, ``"cos1d"``, ``"cos2d_x"``, ``"cos2d"``, ``"P"``,
        ``"v"``, or a monomial ``"1"``, ``"x"``, ``"y"``, ``"x2"``, ``"xy"``, ``"y2"``.

    Returns
    -------
    fn : TestFunction

    Examples
    --------
    >>> import numpy as np
    >>> f = test_function("sin2d")
    >>> float(f.laplacian(np.array([[0.25, 0.25]]))[0])
    -2.0
    """
    try:
        return TEST_FUNCTIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown test function {name!r}; choose one of {', '.join(TEST_FUNCTIONS)}"
        ) from None


test_function.__test__ = False  # not a pytest test
