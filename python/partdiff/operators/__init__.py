"""Public operator builders: ``laplacian``, ``gradient``, ``divergence``.

Each returns ``scipy.sparse.csr_array`` matrices that act on nodal values
(``L @ f``), except ``laplacian(method="fem-full")``, whose ``m⁻¹ Λ`` is dense:
it returns a factorised ``scipy.sparse.linalg.LinearOperator`` that applies the
sparse mass solve, so ``L @ f`` works the same way.

The discretisations live one per module (``fem``, ``voronoi``, ``sph``,
``maxent``); this module only validates the common arguments and dispatches.
"""

from __future__ import annotations

from .._validate import as_points
from ..particles import Particles

LAPLACIANS = (
    "fem-lumped",
    "fem-full",
    "fem-divgrad",
    "voronoi-divgrad",
    "covolume",
    "sph",
    "sph-direct",
    "lme",
    "sme",
    "sme-galerkin",
)
GRADIENTS = ("voronoi", "fem", "sph", "lme", "sme")
DIVERGENCES = ("voronoi", "fem", "sph")


def _check_method(method: str, allowed) -> str:
    if method not in allowed:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(allowed)}")
    return method


def _points(points):
    """A :class:`partdiff.Particles` as it is (its set-ups are reused), else the
    validated positions (the builders wrap them in a :class:`partdiff.Particles`)."""
    return points if isinstance(points, Particles) else as_points(points, min_points=2)


def laplacian(points, method: str = "fem-lumped", *, boundary=None, **opts):
    """Laplacian operator on a particle cloud.

    Parameters
    ----------
    points : (N, d) array_like or Particles
        Particle positions, d in {1, 2} (the Voronoi and covolume methods are 2D). A
        :class:`partdiff.Particles` keeps its triangulation, dual, neighbour lists and
        set-ups, so every operator built on it reuses them.
    method : str
        One of ``"fem-lumped"``, ``"fem-full"``, ``"fem-divgrad"``,
        ``"voronoi-divgrad"``, ``"covolume"``, ``"sph"`` (Brookshaw, document
        eq. 5.5 with its factor 2), ``"sph-direct"`` (eq. 5.4), ``"lme"``,
        ``"sme"``, ``"sme-galerkin"``.
    boundary : (N,) bool or index array, optional
        Nodes that carry Dirichlet values (the boundary ring). Their rows are not
        evaluated by the mesh methods; they still enter as neighbours.
    **opts
        Passed to the method's builder (e.g. ``kernel=``, ``eta=`` for SPH,
        ``g_star=``, ``cutoff=``, ``on_failure=`` for max-ent, ``closure=``,
        ``box=`` for Voronoi).

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array or LinearOperator
        ``(L @ f)[a]`` approximates ∇²f at particle a.

    Examples
    --------
    >>> import numpy as np, partdiff as pdf
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> L = pdf.laplacian(x, method="fem-lumped")
    >>> bool(np.allclose((L @ x**2)[1:-1], 2.0))
    True
    """
    _check_method(method, LAPLACIANS)
    pts = _points(points)
    if method in ("fem-lumped", "fem-full"):
        from .fem import fem_laplacian

        return fem_laplacian(pts, variant=method.split("-")[1], boundary=boundary, **opts)
    if method == "fem-divgrad":
        from .fem import fem_divgrad

        return fem_divgrad(pts, boundary=boundary, **opts)
    if method in ("lme", "sme", "sme-galerkin"):
        from .maxent import maxent_laplacian

        return maxent_laplacian(pts, method=method, boundary=boundary, **opts)
    if method == "voronoi-divgrad":
        from .voronoi import voronoi_divgrad

        return voronoi_divgrad(pts, boundary=boundary, **opts)
    if method == "covolume":
        from .voronoi import covolume_laplacian

        return covolume_laplacian(pts, boundary=boundary, **opts)
    from .sph import sph_laplacian

    form = "direct" if method == "sph-direct" else "brookshaw"
    return sph_laplacian(pts, form=form, boundary=boundary, **opts)


def gradient(points, method: str = "voronoi", **opts):
    """Gradient operator: a tuple of d ``csr_array`` matrices, ``(G[i] @ f)[a] ≈ ∂f/∂x_i``.

    Parameters
    ----------
    points : (N, d) array_like or Particles
    method : {"voronoi", "fem", "sph", "lme", "sme"}
        ``"voronoi"`` is document eq. 5.2 (2D), ``"fem"`` the lumped Galerkin
        gradient with G_ab = ∫ s_a ∇s_b, ``"sph"`` eq. 4.17, ``"lme"``/``"sme"``
        the max-ent shape-function derivatives.
    **opts
        Passed to the method's builder.

    Returns
    -------
    G : tuple of d (N, N) scipy.sparse.csr_array
    """
    _check_method(method, GRADIENTS)
    pts = _points(points)
    if method == "voronoi":
        from .voronoi import voronoi_gradient

        return voronoi_gradient(pts, **opts)
    if method == "fem":
        from .fem import fem_gradient

        return fem_gradient(pts, **opts)
    if method == "sph":
        from .sph import sph_gradient

        return sph_gradient(pts, **opts)
    from .maxent import maxent_gradient

    return maxent_gradient(pts, method=method, **opts)


def divergence(points, method: str = "voronoi", **opts):
    """Divergence operator: ``div v ≈ D[0] @ v_x + D[1] @ v_y``.

    Parameters
    ----------
    points : (N, d) array_like or Particles
    method : {"voronoi", "fem", "sph"}
        ``"voronoi"`` is document eq. 5.1, ``"fem"`` the Galerkin divergence
        adjoint to the FEM gradient, ``"sph"`` eq. 4.16.

    Returns
    -------
    D : tuple of d (N, N) scipy.sparse.csr_array
    """
    _check_method(method, DIVERGENCES)
    pts = _points(points)
    if method == "voronoi":
        from .voronoi import voronoi_divergence

        return voronoi_divergence(pts, **opts)
    if method == "fem":
        from .fem import fem_divergence

        return fem_divergence(pts, **opts)
    from .sph import sph_divergence

    return sph_divergence(pts, **opts)
