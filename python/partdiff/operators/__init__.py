"""Public operator builders: ``laplacian``, ``gradient``, ``divergence``.

Each returns ``scipy.sparse.csr_array`` matrices that act on nodal values
(``L @ f``), except ``laplacian(method="fem-full")``, whose ``m⁻¹ Λ`` is dense:
it returns a factorised ``scipy.sparse.linalg.LinearOperator`` that applies the
sparse mass solve, so ``L @ f`` works the same way.

The discretisations live one per module (``fem``, ``voronoi``, ``sph``, ``maxent``);
this module chooses the builder, checks the options against it (a misspelt option is a
``TypeError`` naming the public function, the method and the valid options), decides
which rows are evaluated and dispatches.

Rows
----
Row ``a`` of every operator approximates the derivative at particle ``a`` — but only
where the particle has neighbours on every side. At the particles on and next to the
cloud's convex hull the rows are one-sided or stand on the slivers of the Delaunay mesh
along the hull, and do not approximate the operator: on 4000 random points the median
error of the FEM lumped Laplacian of ``x² + sin 3x + y²`` is 100–200 within a quarter
spacing of the hull, 5–7 within half a spacing, against 0.6–0.8 beyond one spacing
(covolume: 110–140 against 0.3–0.7). So by default (``boundary=None`` or ``"hull"``)
the boundary layer (:attr:`partdiff.Particles.boundary_layer`: the hull particles and
those closer to the hull than their local spacing ``h``) is left out: those rows are
empty, and the particles still act as neighbours.
``boundary=`` a bool mask or an index array names the boundary particles instead (a
ring carrying Dirichlet values); ``boundary="none"`` evaluates every row, the natural
(Neumann-like) rows included, for those who want them. A periodic closure has no hull
and no boundary. ``return_info=True`` returns ``(operator, OperatorInfo)``, which lists
the empty rows and their reason.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from .._validate import as_mask
from ..particles import Particles

__all__ = [
    "DIVERGENCES",
    "GRADIENTS",
    "LAPLACIANS",
    "OperatorInfo",
    "divergence",
    "gradient",
    "laplacian",
    "options",
]

# method -> (module, builder, fixed keyword arguments, builder parameters that are not
# options of this method)
_BUILDERS = {
    "laplacian": {
        "fem-lumped": ("fem", "fem_laplacian", {"variant": "lumped"}, {"boundary_rule"}),
        "fem-full": ("fem", "fem_laplacian", {"variant": "full"}, set()),
        "fem-divgrad": ("fem", "fem_divgrad", {}, set()),
        "voronoi-divgrad": ("voronoi", "voronoi_divgrad", {}, set()),
        "covolume": ("voronoi", "covolume_laplacian", {}, set()),
        "sph": ("sph", "sph_laplacian", {"form": "brookshaw"}, set()),
        "sph-direct": ("sph", "sph_laplacian", {"form": "direct"}, set()),
        "lme": ("maxent", "maxent_laplacian", {"method": "lme"}, {"weights", "g_star"}),
        "sme": ("maxent", "maxent_laplacian", {"method": "sme"}, {"weights", "gamma"}),
        "sme-galerkin": ("maxent", "maxent_laplacian", {"method": "sme-galerkin"}, {"gamma"}),
    },
    "gradient": {
        "voronoi": ("voronoi", "voronoi_gradient", {}, set()),
        "fem": ("fem", "fem_gradient", {}, set()),
        "sph": ("sph", "sph_gradient", {}, set()),
        "lme": ("maxent", "maxent_gradient", {"method": "lme"}, {"g_star"}),
        "sme": ("maxent", "maxent_gradient", {"method": "sme"}, {"gamma"}),
    },
    "divergence": {
        "voronoi": ("voronoi", "voronoi_divergence", {}, set()),
        "fem": ("fem", "fem_divergence", {}, set()),
        "sph": ("sph", "sph_divergence", {}, set()),
    },
}

LAPLACIANS = tuple(_BUILDERS["laplacian"])
GRADIENTS = tuple(_BUILDERS["gradient"])
DIVERGENCES = tuple(_BUILDERS["divergence"])

# parameters every builder has that are not options: the points and the rows
_NOT_OPTIONS = {"points", "boundary"}


@dataclass(frozen=True)
class OperatorInfo:
    """What an operator builder did with the rows (``return_info=True``).

    Attributes
    ----------
    kind : str
        ``"laplacian"``, ``"gradient"`` or ``"divergence"``.
    method : str
        The method.
    boundary : (K,) ndarray of intp
        Particles treated as boundary: their rows are empty (the boundary layer by
        default, see :attr:`partdiff.Particles.boundary_layer`).
    failed : (F,) ndarray of intp
        Max-ent particles without a solution (``on_failure="drop"``): their rows are
        empty too. Empty for the other methods.
    status : ndarray of uint8 or None
        Max-ent status per evaluated particle (0 solved), in the order of ``evaluated``.
    evaluated : (M,) ndarray of intp
        The particles whose rows approximate the operator.
    options : dict
        The options passed to the builder.
    """

    kind: str
    method: str
    boundary: np.ndarray
    failed: np.ndarray
    status: np.ndarray | None
    evaluated: np.ndarray
    options: dict = field(default_factory=dict)


@cache
def _builder(kind: str, method: str):
    """``(builder, module's _particles, fixed arguments, accepted options)``."""
    mod, name, fixed, excluded = _BUILDERS[kind][method]
    module = importlib.import_module(f".{mod}", __name__)
    fn = getattr(module, name)
    params = set(inspect.signature(fn).parameters)
    allowed = frozenset(params - _NOT_OPTIONS - set(fixed) - excluded)
    return fn, module._particles, fixed, allowed


def options(kind: str, method: str) -> tuple[str, ...]:
    """The options that ``partdiff.<kind>(points, method, ...)`` accepts.

    Parameters
    ----------
    kind : {"laplacian", "gradient", "divergence"}
    method : str
        One of ``LAPLACIANS``, ``GRADIENTS`` or ``DIVERGENCES``.

    Returns
    -------
    tuple of str
        Sorted option names (``boundary`` and ``return_info`` are always accepted).

    Examples
    --------
    >>> from partdiff.operators import options
    >>> options("laplacian", "sph")
    ('eta', 'h', 'k', 'kernel')
    """
    if kind not in _BUILDERS:
        raise ValueError(f"kind must be one of {tuple(_BUILDERS)}, got {kind!r}")
    _check_method(kind, method)
    return tuple(sorted(_builder(kind, method)[3]))


def _check_method(kind: str, method) -> str:
    allowed = tuple(_BUILDERS[kind])
    if method not in allowed:
        raise ValueError(
            f"{kind}(): unknown method {method!r}; choose one of {', '.join(allowed)}"
        )
    return method


def _hull_rows(P: Particles) -> np.ndarray | None:
    """The default boundary: the boundary layer (none on a periodic domain)."""
    layer = P.boundary_layer
    if layer.size == 0:
        return None
    mask = np.zeros(P.n, dtype=bool)
    mask[layer] = True
    return mask


def _rows(P: Particles, boundary, opts) -> np.ndarray | None:
    """The boundary mask the builder gets (``None``: every row evaluated)."""
    if isinstance(boundary, str):
        if boundary == "hull":
            return _hull_rows(P)
        if boundary == "none":
            return None
        raise ValueError(
            f"boundary must be None or 'hull' (the convex hull, the default), 'none' "
            f"(every row), a bool mask or an index array; got {boundary!r}"
        )
    if boundary is None:
        # max-ent evaluation points given: they decide the rows
        return None if opts.get("at") is not None else _hull_rows(P)
    return as_mask(boundary, P.n)


def _build(kind: str, points, method: str, boundary, return_info: bool, opts: dict):
    _check_method(kind, method)
    fn, particles, fixed, allowed = _builder(kind, method)
    unknown = sorted(set(opts) - allowed)
    if unknown:
        raise TypeError(
            f"{kind}(method={method!r}) got unexpected option(s) {', '.join(unknown)}; "
            f"valid options: {', '.join(sorted(allowed))}"
        )
    if isinstance(points, Particles):
        P = points  # the builders check that closure and box agree with it
    else:
        # one particle set for the rows and the operator, with the method's closure rules
        P = particles(points, opts.pop("closure", None), opts.pop("box", None))
    P._warn_near_duplicates()
    mask = _rows(P, boundary, opts)
    result = fn(P, boundary=mask, **fixed, **opts)
    if not return_info:
        return result
    n = P.n
    first = result[0] if isinstance(result, tuple) else result
    failed = np.asarray(getattr(first, "failed", np.zeros(0, dtype=np.intp)), dtype=np.intp)
    status = getattr(first, "status", None)
    bnd = np.flatnonzero(mask) if mask is not None else np.zeros(0, dtype=np.intp)
    keep = np.ones(n, dtype=bool)
    at = opts.get("at")
    if at is not None:
        keep[:] = False
        keep[np.asarray(at, dtype=np.intp)] = True
    keep[bnd] = False
    keep[failed] = False
    info = OperatorInfo(
        kind=kind,
        method=method,
        boundary=bnd,
        failed=failed,
        status=None if status is None else np.asarray(status),
        evaluated=np.flatnonzero(keep),
        options=dict(opts),
    )
    return result, info


def laplacian(points, method: str = "fem-lumped", *, boundary=None, return_info=False, **opts):
    """Laplacian operator on a particle cloud.

    Parameters
    ----------
    points : (N, d) array_like or Particles
        Particle positions, d in {1, 2} (the Voronoi and covolume methods are 2D; SPH also
        3D). A :class:`partdiff.Particles` keeps its triangulation, dual, neighbour lists
        and set-ups, so every operator built on it reuses them.
    method : str
        One of ``"fem-lumped"``, ``"fem-full"``, ``"fem-divgrad"``,
        ``"voronoi-divgrad"``, ``"covolume"``, ``"sph"`` (Brookshaw, document
        eq. 5.5 with its factor 2), ``"sph-direct"`` (eq. 5.4), ``"lme"``,
        ``"sme"``, ``"sme-galerkin"``.
    boundary : None, "hull", "none", (N,) bool mask or index array
        Particles on which nothing is evaluated (their rows are empty; they still enter
        as neighbours). Default (``None`` or ``"hull"``): the boundary layer — the
        particles on the convex hull and those closer to it than their local spacing,
        whose rows are one-sided (none with a periodic closure). ``"none"``: every
        row. A mask or index array: those particles (e.g. a ring with Dirichlet values).
        An integer array of 0/1 of length N is refused as ambiguous: pass a bool mask.
    return_info : bool
        Also return an :class:`OperatorInfo` listing the empty rows and why.
    **opts
        The method's options; ``partdiff.operators.options("laplacian", method)`` lists
        them:

        * ``fem-lumped``: ``simplices``, ``closure`` (None or "periodic"), ``box``;
          ``fem-full`` also ``boundary_rule`` ("extrapolate", "lump", "exclude");
          ``fem-divgrad``: ``simplices``, ``closure``, ``box``;
        * ``voronoi-divgrad``, ``covolume``: ``closure`` ("box", "periodic"), ``box``;
        * ``sph``, ``sph-direct``: ``kernel`` ("wendland", "cubic", "gaussian"), ``h``
          (fixed) or ``eta`` and ``k`` (``h_a = eta · local_h(k)``);
        * ``lme``: ``gamma``; ``sme``: ``g_star``; both ``at``, ``cutoff``,
          ``on_failure`` ("raise", "drop"), ``gap`` ("fixed", "adaptive"), ``tol``,
          ``max_iter``, ``max_gap_halvings``; ``sme-galerkin``: as ``sme`` plus
          ``weights``.

    Returns
    -------
    L : (N, N) scipy.sparse.csr_array or LinearOperator
        ``(L @ f)[a]`` approximates ∇²f at every evaluated particle ``a``; boundary rows
        are zero. ``fem-full`` gives a :class:`partdiff.operators.fem.FemFullLaplacian`.
    info : OperatorInfo
        Only with ``return_info=True``. (Max-ent matrices also carry ``.failed`` and
        ``.status`` attributes for convenience; they do not survive arithmetic such as
        ``2 * L`` or ``L.copy()`` — use ``info``.)

    Raises
    ------
    TypeError
        An option the method does not take (named, with the valid ones).
    ValueError
        Bad input, unknown method, bad option values.

    Examples
    --------
    >>> import numpy as np, partdiff as pdf
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> L, info = pdf.laplacian(x, method="fem-lumped", return_info=True)
    >>> info.boundary.tolist()                  # the two ends: rows left empty
    [0, 10]
    >>> bool(np.allclose((L @ x**2)[1:-1], 2.0))
    True
    """
    return _build("laplacian", points, method, boundary, return_info, opts)


def gradient(points, method: str = "voronoi", *, boundary=None, return_info=False, **opts):
    """Gradient operator: a tuple of d ``csr_array`` matrices, ``(G[i] @ f)[a] ≈ ∂f/∂x_i``.

    Parameters
    ----------
    points : (N, d) array_like or Particles
    method : {"voronoi", "fem", "sph", "lme", "sme"}
        ``"voronoi"`` is document eq. 5.2 (2D), ``"fem"`` the lumped Galerkin
        gradient with G_ab = ∫ s_a ∇s_b, ``"sph"`` eq. 4.17 (``form="symmetric"``) or
        the difference form, ``"lme"``/``"sme"`` the max-ent shape-function derivatives.
    boundary, return_info
        As in :func:`laplacian` (default: the boundary-layer rows are empty).
    **opts
        The method's options (``partdiff.operators.options("gradient", method)``).

    Returns
    -------
    G : tuple of d (N, N) scipy.sparse.csr_array
    """
    return _build("gradient", points, method, boundary, return_info, opts)


def divergence(points, method: str = "voronoi", *, boundary=None, return_info=False, **opts):
    """Divergence operator: ``div v ≈ D[0] @ v_x + D[1] @ v_y``.

    Parameters
    ----------
    points : (N, d) array_like or Particles
    method : {"voronoi", "fem", "sph"}
        ``"voronoi"`` is document eq. 5.1, ``"fem"`` the Galerkin divergence
        adjoint to the FEM gradient, ``"sph"`` eq. 4.7 with the SPH volumes.
    boundary, return_info
        As in :func:`laplacian` (default: the boundary-layer rows are empty).
    **opts
        The method's options (``partdiff.operators.options("divergence", method)``).

    Returns
    -------
    D : tuple of d (N, N) scipy.sparse.csr_array
    """
    return _build("divergence", points, method, boundary, return_info, opts)
