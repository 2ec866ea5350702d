"""partdiff: differential operators on scattered particles.

Gradient, divergence and Laplacian by finite elements on the Delaunay
triangulation, Voronoi particles, SPH, and maximum-entropy shape functions (LME
and SME), with the geometry they stand on (kd-tree, Bowyer–Watson Delaunay,
Voronoi dual) and convergence studies that reproduce the source document's
figures, and particle hydrodynamics (``simulate``: SPH with Adami walls; dam break,
hydrostatic tank, Poiseuille, Taylor–Green, periodic box, or your own particles).

>>> import numpy as np, partdiff as pdf
>>> pts = np.random.default_rng(0).random((500, 2))
>>> L = pdf.laplacian(pts, method="fem-lumped")     # scipy.sparse.csr_array
>>> L.shape
(500, 500)
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import figures
from ._core import ConvergenceError, GeometryError
from .convergence import ConvergenceResult, convergence
from .diagnostics import consistency_residuals, max_symmetric_eigenvalue, symmetry_defect
from .geometry import Delaunay, KDTree, Voronoi, local_h
from .layouts import layout, periodic_layout, test_function
from .operators import divergence, gradient, laplacian
from .operators.maxent import shape_functions
from .particles import NearDuplicateWarning, Particles
from .sim import Setup, SimulationError, SimulationResult, simulate
from .sweeps import sweep

try:
    __version__ = version("partdiff")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "ConvergenceError",
    "ConvergenceResult",
    "Delaunay",
    "GeometryError",
    "KDTree",
    "NearDuplicateWarning",
    "Particles",
    "Setup",
    "SimulationError",
    "SimulationResult",
    "Voronoi",
    "__version__",
    "consistency_residuals",
    "convergence",
    "divergence",
    "figures",
    "gradient",
    "laplacian",
    "layout",
    "local_h",
    "max_symmetric_eigenvalue",
    "periodic_layout",
    "shape_functions",
    "simulate",
    "sweep",
    "symmetry_defect",
    "test_function",
]
