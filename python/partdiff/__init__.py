"""partdiff: differential operators on scattered particles.

Gradient, divergence and Laplacian by finite elements on the Delaunay
triangulation, Voronoi particles, SPH, and maximum-entropy shape functions (LME
and SME), with the geometry they stand on (kd-tree, Bowyer–Watson Delaunay,
Voronoi dual), convergence studies and a particle hydrodynamics driver.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from ._core import ConvergenceError, GeometryError

try:
    __version__ = version("partdiff")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "ConvergenceError",
    "GeometryError",
    "__version__",
]
