"""Maximum-entropy shape functions (LME and SME) and the operators built from them.

Local maximum-entropy (LME, Arroyo & Ortiz 2006) and second-order maximum-entropy
with a gap function (SME, Cyron, Arroyo & Ortiz 2009) shape functions at particle
positions, with analytic gradients and Hessians with respect to the evaluation
point (document ch. 6, 7 and Appendix A; docs/definitions.md §3 items 4 and 5). The per-node
Newton solves and the derivative solves run in Rust (``partdiff._core``), in
parallel, with the GIL released.

At evaluation particle b with neighbours a within ``cutoff * h_b``, ``y_a = x_a - x_b``,
``s_a = exp(f_a) / Z`` with

* SME: ``f_a = lambda . y_a/h + mu : (y_a y_a^T - g)/h^2``, ``g = g_star * h_b^2 * I``;
  the minimiser of ``log Z`` enforces ``sum s_a = 1``, ``sum s_a y_a = 0`` and
  ``sum s_a (y_a y_a^T - g) = 0`` (second-order consistency);
* LME: ``f_a = lambda . y_a/h - gamma |y_a|^2 / h^2`` (first-order consistency).

``h_b`` is the distance to the 6th nearest other particle in 2D and, in 1D, the
distance to the farther of the two immediate neighbours (document §7.2.3).

Everything below the argument coercion runs in Rust in one call (``partdiff._core``):
one kd-tree gives ``h``, the neighbour lists and the wider neighbourhoods of the
retries; the parameter defaults (``DEFAULTS``) and the status codes (``STATUS_NAMES``)
are read from the Rust core.

A node whose problem has no solution (too few neighbours, the gap too large, a
particle on or next to the boundary of the cloud) is never a silent NaN: it has a
failure ``status`` and an empty row. ``on_failure="raise"`` (default) raises
:class:`partdiff.ConvergenceError` with ``.nodes`` and ``.status`` and a message
that says why and what helps; ``on_failure="drop"`` keeps the empty rows and lists
them in ``.failed``.

``gap="adaptive"`` (the default) retries such nodes: SME with the gap blended
towards the LME second moment of the node (``C0``), ``g = C0 + t (g_requested - C0)``,
``t = 1/2, 1/4, ..., 2**-max_gap_halvings, 0`` (shrinking an isotropic gap towards 0
cannot rescue nodes next to a straight boundary, see the Rust module documentation
of ``maxent``), then both methods on the neighbourhoods within 1.5 and 2.25 times
``cutoff``. It also re-solves SME nodes whose error indicator ``kappa`` (a bound on
the Laplacian's error relative to the third derivatives of f) exceeds ``kappa_max``
(status "re-solved: ill-conditioned"); a node that no retry brings under the bound
keeps the row of its smallest ``kappa``, flagged "ill-conditioned" (it has a solution,
so it is not a failure; :func:`left_out` lists such rows with the failed ones). A node
on the convex hull of the cloud has no solution with any neighbourhood and is not
retried. ``gap="fixed"`` does one solve per node with the requested gap and
neighbourhood (the document's method).

References
----------
M. Arroyo and M. Ortiz, Int. J. Numer. Meth. Engng 65 (2006) 2167-2202.
C. J. Cyron, M. Arroyo and M. Ortiz, Int. J. Numer. Meth. Engng 79 (2009) 1605-1632.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import _core
from .._sparse import csr_from_parts
from .._validate import as_mask, as_points

__all__ = [
    "DEFAULTS",
    "ILL_CONDITIONED",
    "STATUS_NAMES",
    "MaxEntShapeFunctions",
    "left_out",
    "maxent_gradient",
    "maxent_laplacian",
    "shape_functions",
]

#: The max-ent defaults, defined once in the Rust core (``MaxEntParams::default()``).
DEFAULTS = dict(_core._maxent_defaults())

_TABLE = _core._maxent_status_table()

#: Meaning of the ``status`` codes (``0`` = solved), from the Rust core.
STATUS_NAMES = {code: name for code, name, _reason, _solved in _TABLE}

#: The codes of nodes that have shape functions (a filled row).
SOLVED_CODES = np.array([code for code, _n, _r, solved in _TABLE if solved], dtype=np.uint8)

_ON_HULL = 3  # Surround::OnHull

#: The code of solved nodes whose error indicator stayed above ``kappa_max``.
ILL_CONDITIONED = next(code for code, name, _r, _s in _TABLE if name == "ill-conditioned")


def solved(status) -> np.ndarray:
    """Whether each status code means the node has shape functions (its row is filled)."""
    return np.isin(status, SOLVED_CODES)


def left_out(op) -> np.ndarray:
    """Particles whose rows of a max-ent operator are not certified: empty rows (no
    solution) and rows flagged ill-conditioned (``kappa > kappa_max`` after every retry).

    What the convergence studies leave out of their error measures, and count.

    Parameters
    ----------
    op : csr_array
        A matrix returned by :func:`maxent_laplacian` or one of :func:`maxent_gradient`
        (it carries ``.at``, ``.status`` and ``.failed``).

    Returns
    -------
    (K,) ndarray of intp, increasing
    """
    for name in ("at", "status", "failed"):
        if not hasattr(op, name):
            raise TypeError(f"op must be a max-ent operator (with .{name}), got {type(op)!r}")
    ill = np.asarray(op.at)[np.asarray(op.status) == ILL_CONDITIONED]
    return np.union1d(np.asarray(op.failed, dtype=np.intp), ill).astype(np.intp)


@dataclass(frozen=True)
class MaxEntShapeFunctions:
    """Max-ent shape functions at a set of evaluation particles.

    Rows follow ``at``; columns are particle indices. Failed rows are empty.

    Attributes
    ----------
    values : (len(at), N) scipy.sparse.csr_array
        ``s_a(x_b)``.
    gradient : tuple of d (len(at), N) csr_array, or None
        ``gradient[i][b, a] = d s_a / d x_i`` at ``x_b`` (``derivatives >= 1``).
    hessian : tuple of d*d (len(at), N) csr_array, or None
        ``hessian[i*d + j][b, a] = d2 s_a / dx_i dx_j`` at ``x_b`` (``derivatives == 2``).
    at : (len(at),) intp
        The evaluation particles.
    h : (len(at),) float
        Length scale of each evaluation particle.
    status : (len(at),) uint8
        Outcome per node, ``STATUS_NAMES[code]``: 0 solved, 1 too few neighbours,
        2 infeasible, 3 not converged (failures: empty rows), 4 re-solved:
        ill-conditioned (``kappa <= kappa_max`` after a retry), 5 ill-conditioned (no
        retry brought ``kappa`` under ``kappa_max``: the row of the smallest ``kappa`` is
        kept, flagged; see :func:`left_out`).
    failed : (K,) intp
        Particle indices (entries of ``at``) whose rows are empty.
    iterations : (len(at),) uint32
        Newton iterations of the accepted attempt.
    residual : (len(at),) float
        Final max-norm of the scaled constraint residual.
    gap_scale : (len(at),) float
        Blend fraction ``t`` of the requested gap kept, ``g = C0 + t (g_requested - C0)``
        (1 unless ``gap="adaptive"`` blended it).
    gap_factor : (len(at),) float
        Isotropic factor ``sigma`` of the requested gap, ``g = sigma g_requested``, used by
        a retry of ``gap="adaptive"`` (2, 1/2 or 1/4; 1 otherwise).
    gap : (len(at), d, d) float
        The dimensionless gap ``g / h_b**2`` used at each node (zeros for LME).
    cutoff : (len(at),) float
        Neighbour radius used at each node, in units of h (``gap="adaptive"`` widens it
        for nodes that fail or are ill-conditioned).
    kappa : (len(at),) float
        SME error indicator ``sum_a |h^2 L_ba| |y_a / h|^3`` of the accepted attempt
        (NaN where not computed: LME, failed nodes, ``gap="fixed"`` without the
        Laplacian).
    on_hull : (len(at),) bool
        Failed nodes on (or outside) the convex hull of the cloud: no neighbourhood
        surrounds them, so they have no max-ent shape functions.
    """

    values: sp.csr_array
    gradient: tuple | None
    hessian: tuple | None
    at: np.ndarray
    h: np.ndarray
    status: np.ndarray
    failed: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    gap_scale: np.ndarray
    gap_factor: np.ndarray
    gap: np.ndarray
    cutoff: np.ndarray
    kappa: np.ndarray
    on_hull: np.ndarray

    @property
    def num_adapted(self) -> int:
        """Number of solved nodes whose gap was changed by ``gap="adaptive"``."""
        changed = (self.gap_scale < 1.0) | (self.gap_factor != 1.0)
        return int(np.count_nonzero(solved(self.status) & changed))


def _particles(points, closure=None, box=None):
    """``points`` as a :class:`partdiff.Particles`; max-ent takes no closure (checked by
    the builders, which raise a ValueError for one)."""
    from ..particles import as_particles

    if closure is not None or box is not None:
        # the builders' own check (periodic max-ent is not implemented)
        _evaluation_rows(None, None, closure, box, 0)
    return as_particles(points)


def _source(points):
    """``(source, n, d)``: what the core takes — the Rust particle set of a
    :class:`partdiff.Particles` (its kd-tree, spacing and neighbour lists are reused), else
    the coerced positions — and the number and dimension of the points."""
    from ..particles import Particles

    if isinstance(points, Particles):
        if points.dim not in (1, 2):
            raise ValueError(f"points must have 1 or 2 columns, got shape {points.points.shape}")
        return points._set, points.n, points.dim
    pts = as_points(points, dims=(1, 2))
    return pts, pts.shape[0], pts.shape[1]


def _gap_args(g_star) -> dict:
    """``g_star`` as a number or a float64 matrix (Rust checks its shape and values)."""
    g = np.asarray(g_star, dtype=np.float64)
    if g.ndim == 0:
        return {"g_star": float(g), "g_tensor": None}
    if g.ndim != 2:
        raise ValueError(f"g_star must be a number or a (d, d) array, got shape {g.shape}")
    return {"g_star": float(np.trace(g)) / max(1, g.shape[0]), "g_tensor": np.ascontiguousarray(g)}


def _at_indices(at):
    """``at`` as a C-contiguous intp array (or None); Rust checks the range."""
    if at is None:
        return None
    a = np.asarray(at)
    if a.ndim != 1 or not (np.issubdtype(a.dtype, np.integer) or a.size == 0):
        raise ValueError("at must be a 1-D array of particle indices")
    return np.ascontiguousarray(a, dtype=np.intp)


def _call(pts, at, output, *, method, g_star, gamma, cutoff, on_failure, gap, tol, max_iter,
          max_gap_halvings, kappa_max, weights=None) -> dict:
    """One call of the core; CSR parts come back as ``csr_array``."""
    out = _core._maxent(
        pts, _at_indices(at), output=output, method=method, **_gap_args(g_star),
        gamma=float(gamma), cutoff=float(cutoff), tol=float(tol), max_iter=int(max_iter),
        gap=gap, max_gap_halvings=int(max_gap_halvings), kappa_max=float(kappa_max),
        on_failure=on_failure, weights=weights,
    )
    for key in ("values", "matrix", "stiffness"):
        if key in out:
            out[key] = csr_from_parts(out[key])
    for key in ("gradient", "hessian"):
        if key in out:
            out[key] = tuple(csr_from_parts(q) for q in out[key])
    return out


def _opts(**kwargs) -> dict:
    """The keyword arguments shared by every builder, collected once."""
    return kwargs


def _evaluation_rows(at, boundary, closure, box, n):
    """``at`` from ``at`` or from the complement of ``boundary``; whether to pad to N rows."""
    if closure is not None or box is not None:
        raise ValueError(
            "max-ent operators need no cell closure: closure and box must be None "
            "(periodic max-ent is not implemented)"
        )
    if boundary is None:
        return at, False
    if at is not None:
        raise ValueError("give either at or boundary, not both")
    return np.flatnonzero(~as_mask(boundary, n)), True


def _pad_rows(m: sp.csr_array, rows: np.ndarray, n: int) -> sp.csr_array:
    """Place the rows of ``m`` at ``rows`` (increasing) of an ``(n, ncols)`` matrix."""
    counts = np.zeros(n, dtype=np.intp)
    counts[rows] = np.diff(m.indptr)
    indptr = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(counts, out=indptr[1:])
    return sp.csr_array((m.data, m.indices, indptr), shape=(n, m.shape[1]), copy=False)


def _pu_weights(pts: np.ndarray) -> np.ndarray:
    """Integrals of the linear hat functions (a partition of unity on the hull).

    These are the FEM lumped masses on the Delaunay triangulation: 1D half the
    distance between the two neighbours, 2D one third of the incident triangles' area
    (the default quadrature weights of ``method="sme-galerkin"``, computed in Rust).
    """
    from .fem import fem_mass

    return fem_mass(pts, lumped=True)


def _shape(pts, d, at, derivatives, opts) -> MaxEntShapeFunctions:
    output = {0: "values", 1: "gradient", 2: "hessian"}.get(derivatives)
    if output is None or isinstance(derivatives, bool):
        raise ValueError(f"derivatives must be 0, 1 or 2, got {derivatives!r}")
    out = _call(pts, at, output, **opts)
    status = out["status"]
    return MaxEntShapeFunctions(
        values=out["values"],
        gradient=out.get("gradient"),
        hessian=out.get("hessian"),
        at=out["at"],
        h=out["h"],
        status=status,
        failed=out["at"][~solved(status)],
        iterations=out["iterations"],
        residual=out["residual"],
        gap_scale=out["gap_scale"],
        gap_factor=out["gap_factor"],
        gap=out["gap"].reshape(-1, d, d),
        cutoff=out["cutoff"],
        kappa=out["kappa"],
        on_hull=out["surround"] == _ON_HULL,
    )


def shape_functions(points, at=None, *, method=DEFAULTS["method"], g_star=DEFAULTS["g_star"],
                    gamma=DEFAULTS["gamma"], cutoff=DEFAULTS["cutoff"], derivatives=2,
                    on_failure="raise", gap=DEFAULTS["gap"], tol=DEFAULTS["tol"],
                    max_iter=DEFAULTS["max_iter"], max_gap_halvings=DEFAULTS["max_gap_halvings"],
                    kappa_max=DEFAULTS["kappa_max"]) -> MaxEntShapeFunctions:
    """Max-ent shape functions and their derivatives at particles.

    Parameters
    ----------
    points : (N, d) array_like, d in {1, 2}, or Particles
        Particle positions (a 1-D array is N points in 1D).
    at : (M,) array_like of int, optional
        Indices of the evaluation particles. Default: all.
    method : {"sme", "lme"}
        Second-order (with gap) or local max-ent.
    g_star : float or (d, d) array_like
        SME gap ``g / h**2``: a number (``g_star * I``) or a symmetric positive definite
        tensor. Default 0.25 (document §7.2.3).
    gamma : float
        LME locality ``beta * h**2`` (``beta = gamma / h**2``). Default 0.8.
    cutoff : float
        Neighbours within ``cutoff * h_b``. Default 3.
    derivatives : {0, 1, 2}
        Compute values only, + gradient, + Hessian.
    on_failure : {"raise", "drop"}
        Raise ``ConvergenceError`` (``.nodes``, ``.status``) if a node has no solution,
        or leave its rows empty and list it in ``.failed``.
    gap : {"adaptive", "fixed"}
        ``"adaptive"`` (default): retry failed nodes with the SME gap blended towards the
        node's LME second moment (``.gap_scale``, ``.gap``) and on neighbourhoods within
        1.5 and 2.25 times ``cutoff`` (``.cutoff``), and re-solve SME nodes with
        ``kappa > kappa_max`` the same way (status 4). ``"fixed"``: one solve per node.
    tol : float
        Newton tolerance on the scaled constraint residual. Default 1e-13.
    max_iter : int
        Newton iteration limit. Default 100.
    max_gap_halvings : int
        Blend steps for ``gap="adaptive"`` before using the LME moment itself.
    kappa_max : float
        Bound on the SME error indicator above which ``gap="adaptive"`` re-solves a
        node (``inf``: never); a node no retry brings under it keeps its row of the
        smallest ``kappa``, flagged (status 5). Default 50.

    Returns
    -------
    MaxEntShapeFunctions
        ``.values`` (M, N), ``.gradient`` (d arrays), ``.hessian`` (d*d arrays,
        ``hessian[i*d + j]``), ``.h``, ``.status``, ``.failed`` ...

    Raises
    ------
    ValueError
        Bad input (shape, non-finite coordinates, duplicates, parameters).
    partdiff.ConvergenceError
        Some node has no solution and ``on_failure="raise"``.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 21)
    >>> sf = shape_functions(x, at=[10], derivatives=2)
    >>> f = x**2
    >>> bool(np.isclose((sf.hessian[0] @ f)[0], 2.0))
    True
    """
    pts, _n, d = _source(points)
    opts = _opts(method=method, g_star=g_star, gamma=gamma, cutoff=cutoff, on_failure=on_failure,
                gap=gap, tol=tol, max_iter=max_iter, max_gap_halvings=max_gap_halvings,
                kappa_max=kappa_max)
    return _shape(pts, d, at, derivatives, opts)


def _galerkin_laplacian(pts, n, at, pad, weights, opts):
    """The SME-Galerkin Laplacian (see :func:`maxent_laplacian`), assembled in Rust."""
    w = None if weights is None else np.ascontiguousarray(weights, dtype=np.float64).ravel()
    if w is not None and np.ndim(weights) != 1:
        raise ValueError(f"weights must be a finite non-negative array of shape ({n},)")
    out = _call(pts, at, "galerkin", weights=w, **{**opts, "method": "sme"})
    lap = out["matrix"]
    rows = out["at"]
    if pad:
        lap = _pad_rows(lap, rows, n)
    lap.failed = out["failed"]
    lap.at = rows
    lap.status = out["status"]
    lap.gap_scale = out["gap_scale"]
    lap.stiffness = out["stiffness"]
    lap.mass = out["mass"]
    lap.quadrature_failed = out["quadrature_failed"]
    return lap


def maxent_laplacian(points, method="sme", *, at=None, boundary=None, g_star=DEFAULTS["g_star"],
                     gamma=DEFAULTS["gamma"], cutoff=DEFAULTS["cutoff"], on_failure="raise",
                     gap=DEFAULTS["gap"], tol=DEFAULTS["tol"], max_iter=DEFAULTS["max_iter"],
                     max_gap_halvings=DEFAULTS["max_gap_halvings"], closure=None, box=None,
                     weights=None, kappa_max=DEFAULTS["kappa_max"]) -> sp.csr_array:
    """Max-ent Laplacian operator: ``(L f)_b = sum_a sum_i d2 s_a / dx_i2 (x_b) f_a``.

    Only the d diagonal second-derivative solves are done per node (cheaper than the
    full Hessian). Parameters as in :func:`shape_functions`, plus:

    Parameters
    ----------
    method : {"sme", "lme", "sme-galerkin"}
        ``"sme-galerkin"`` is the symmetric Galerkin form (beyond the document, its
        §8.2): ``K_ab = -sum_q w_q grad s_a(x_q) . grad s_b(x_q)`` over the particles q
        where the SME problem is solvable, lumped mass ``m_a = sum_q w_q s_a(x_q)``,
        ``L = diag(1/m) K``, assembled in Rust in one pass (linear in N). ``K`` is
        symmetric bit for bit and negative semi-definite by construction
        (``L.stiffness``, ``L.mass``). Measured: with this particle (nodal) quadrature
        it does **not** converge, not even on a regular lattice (``L @ x**2`` is
        1.91-1.95 instead of 2 in the interior for 24-96 cells per side, and the error
        on ``cos(2 pi x) cos(2 pi y)`` grows like 1/h); a consistent quadrature (e.g.
        stabilised conforming nodal integration) is needed and is not implemented.
    weights : (N,) array_like, optional
        Quadrature weights ``w_q`` for ``"sme-galerkin"`` (e.g. Voronoi cell areas).
        Default: the integrals of the piecewise-linear hat functions on the Delaunay
        triangulation (a partition of unity: they sum to the area of the hull).
    boundary : (N,) bool mask or index array, optional
        Particles where nothing is evaluated (a boundary ring carrying known values):
        their rows are empty and the result is ``(N, N)``. Exclusive with ``at``.
    closure, box : None
        Accepted for signature compatibility with the other operators; must be None.

    Returns
    -------
    L : (len(at), N) scipy.sparse.csr_array, or (N, N) with ``boundary``
        With extra attributes ``L.failed`` (particle indices of failed, empty rows),
        ``L.at`` (the evaluated particles), ``L.status``, ``L.gap_scale``, ``L.cutoff``
        and ``L.kappa`` (one per evaluated particle, in the order of ``L.at``).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 41)
    >>> L = maxent_laplacian(x, at=np.arange(5, 36))
    >>> bool(np.allclose(L @ x**2, 2.0))
    True
    """
    pts, n, _d = _source(points)
    at, pad = _evaluation_rows(at, boundary, closure, box, n)
    opts = _opts(g_star=g_star, gamma=gamma, cutoff=cutoff, on_failure=on_failure, gap=gap,
                tol=tol, max_iter=max_iter, max_gap_halvings=max_gap_halvings,
                kappa_max=kappa_max)
    if method == "sme-galerkin":
        return _galerkin_laplacian(pts, n, at, pad, weights, {**opts, "method": "sme"})
    out = _call(pts, at, "laplacian", method=method, weights=weights, **opts)
    lap = out["matrix"]
    rows = out["at"]
    if pad:
        lap = _pad_rows(lap, rows, n)
    status = out["status"]
    lap.failed = rows[~solved(status)]
    lap.status = status
    lap.gap_scale = out["gap_scale"]
    lap.cutoff = out["cutoff"]
    lap.kappa = out["kappa"]
    lap.at = rows
    return lap


def maxent_gradient(points, method="sme", *, at=None, boundary=None, g_star=DEFAULTS["g_star"],
                    gamma=DEFAULTS["gamma"], cutoff=DEFAULTS["cutoff"], on_failure="raise",
                    gap=DEFAULTS["gap"], tol=DEFAULTS["tol"], max_iter=DEFAULTS["max_iter"],
                    max_gap_halvings=DEFAULTS["max_gap_halvings"], closure=None, box=None,
                    kappa_max=DEFAULTS["kappa_max"]) -> tuple:
    """Max-ent gradient operators ``G_i[b, a] = d s_a / d x_i (x_b)``.

    Parameters as in :func:`shape_functions` and, for ``boundary``, ``closure`` and
    ``box``, as in :func:`maxent_laplacian`.

    Returns
    -------
    G : tuple of d (len(at), N) scipy.sparse.csr_array, or (N, N) with ``boundary``
        ``grad f = (G[0] @ f, ..., G[d-1] @ f)``; each has ``.failed``, ``.at`` and
        ``.status``.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 41)
    >>> (gx,) = maxent_gradient(x, at=np.arange(5, 36))
    >>> bool(np.allclose(gx @ x**2, 2 * x[5:36]))
    True
    """
    pts, n, d = _source(points)
    at, pad = _evaluation_rows(at, boundary, closure, box, n)
    opts = _opts(method=method, g_star=g_star, gamma=gamma, cutoff=cutoff, on_failure=on_failure,
                gap=gap, tol=tol, max_iter=max_iter, max_gap_halvings=max_gap_halvings,
                kappa_max=kappa_max)
    sf = _shape(pts, d, at, 1, opts)
    grads = tuple(_pad_rows(g, sf.at, n) if pad else g for g in sf.gradient)
    for g in grads:
        g.failed = sf.failed
        g.at = sf.at
        g.status = sf.status
    return grads
