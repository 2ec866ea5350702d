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

A node whose problem has no solution (too few neighbours, the gap too large, a
particle on or next to the boundary of the cloud) is never a silent NaN: it has a
non-zero ``status`` and an empty row. ``on_failure="raise"`` (default) raises
:class:`partdiff.ConvergenceError` with ``.nodes``; ``on_failure="drop"`` keeps the
empty rows and lists them in ``.failed``. ``gap="adaptive"`` retries such SME nodes
with the gap blended towards the LME second moment of the node (``C0``):
``g = C0 + t (g_requested - C0)``, ``t = 1/2, 1/4, ..., 2**-max_gap_halvings, 0``;
shrinking an isotropic gap towards 0 cannot rescue nodes next to a straight
boundary (see the Rust module documentation of ``maxent``). Nodes that still fail
(their point is on the hull of a one-sided neighbourhood next to an empty region)
are retried with the neighbourhood widened to 1.5 and 2.25 times ``cutoff``.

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
from .._core import ConvergenceError
from .._sparse import csr_from_parts
from .._validate import as_mask, as_points

__all__ = [
    "STATUS_NAMES",
    "MaxEntShapeFunctions",
    "maxent_gradient",
    "maxent_laplacian",
    "shape_functions",
]

#: Meaning of the ``status`` codes (``0`` = solved).
STATUS_NAMES = {
    0: "solved",
    1: "too few neighbours",
    2: "infeasible (point outside the hull of its neighbours' features)",
    3: "Newton did not converge",
}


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
        0 solved, 1 too few neighbours, 2 infeasible, 3 not converged (``STATUS_NAMES``).
    failed : (K,) intp
        Particle indices (entries of ``at``) whose rows are empty.
    iterations : (len(at),) uint32
        Newton iterations of the last attempt.
    residual : (len(at),) float
        Final max-norm of the scaled constraint residual.
    gap_scale : (len(at),) float
        Fraction ``t`` of the requested gap kept (1 unless ``gap="adaptive"`` changed it).
    gap : (len(at), d, d) float
        The dimensionless gap ``g / h_b**2`` used at each node (zeros for LME).
    cutoff : (len(at),) float
        Neighbour radius used at each node, in units of h (``gap="adaptive"`` widens it
        for nodes that still fail).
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
    gap: np.ndarray
    cutoff: np.ndarray

    @property
    def num_adapted(self) -> int:
        """Number of solved nodes whose gap was reduced by ``gap="adaptive"``."""
        return int(np.count_nonzero((self.status == 0) & (self.gap_scale < 1.0)))


def _particles(points, closure=None, box=None):
    """``points`` as a :class:`partdiff.Particles`; max-ent takes no closure (checked by
    the builders, which raise a ValueError for one)."""
    from ..particles import as_particles

    if closure is not None or box is not None:
        # the builders' own check (periodic max-ent is not implemented)
        _evaluation_rows(None, None, closure, box, 0)
    return as_particles(points)


def _positions(points):
    """The positions of a :class:`partdiff.Particles`, or ``points`` as given."""
    from ..particles import Particles

    return points.points if isinstance(points, Particles) else points


def _local_h(points: np.ndarray) -> np.ndarray:
    """h per particle: 2D distance to the 6th nearest other particle, 1D the h rule."""
    if points.shape[1] == 1:
        return _core._h_1d_rule(np.ascontiguousarray(points[:, 0]))
    from ..geometry.kdtree import local_h

    return local_h(points, k=6)


def _neighbours(points: np.ndarray, at: np.ndarray, h: np.ndarray, cutoff: float):
    """CSR neighbour lists ``(indptr, indices)`` of ``points[at]`` within ``cutoff * h``.

    ``h`` has one entry per evaluation point. The only place that searches
    neighbours (the core's kd-tree; rows sorted by index).
    """
    from ..geometry.kdtree import KDTree

    indptr, indices = KDTree(points).query_radius(points[at], cutoff * h)
    return np.ascontiguousarray(indptr, dtype=np.intp), np.ascontiguousarray(indices, dtype=np.intp)


def _prepare(points, at, method, g_star, gamma, cutoff, on_failure, gap, tol, max_iter,
             max_gap_halvings):
    """Validate the common arguments; return everything the core needs."""
    pts = as_points(_positions(points), dims=(1, 2), min_points=2)
    n, d = pts.shape
    if d == 2 and n < 7:
        raise ValueError(f"max-ent in 2D needs at least 7 points (h = 6th neighbour), got {n}")
    if method not in ("sme", "lme"):
        raise ValueError(f"method must be 'sme' or 'lme', got {method!r}")
    if on_failure not in ("raise", "drop"):
        raise ValueError(f"on_failure must be 'raise' or 'drop', got {on_failure!r}")
    if gap not in ("fixed", "adaptive"):
        raise ValueError(f"gap must be 'fixed' or 'adaptive', got {gap!r}")
    if at is None:
        at_idx = np.arange(n, dtype=np.intp)
    else:
        at_arr = np.asarray(at)
        if at_arr.ndim != 1 or not (np.issubdtype(at_arr.dtype, np.integer) or at_arr.size == 0):
            raise ValueError("at must be a 1-D array of particle indices")
        if at_arr.size and (at_arr.min() < 0 or at_arr.max() >= n):
            raise ValueError(f"at indices must lie in [0, {n})")
        at_idx = np.ascontiguousarray(at_arr, dtype=np.intp)
    g_arr = np.asarray(g_star, dtype=np.float64)
    if g_arr.ndim == 0:
        g_scalar, g_tensor = float(g_arr), None
        if method == "sme" and not (np.isfinite(g_scalar) and g_scalar > 0):
            raise ValueError(f"g_star must be a finite positive number, got {g_scalar}")
    elif g_arr.shape == (d, d):
        if not np.all(np.isfinite(g_arr)) or not np.array_equal(g_arr, g_arr.T):
            raise ValueError("a g_star tensor must be finite and symmetric")
        if np.linalg.eigvalsh(g_arr).min() <= 0:
            raise ValueError("a g_star tensor must be positive definite")
        g_scalar, g_tensor = float(np.trace(g_arr) / d), np.ascontiguousarray(g_arr)
    else:
        raise ValueError(f"g_star must be a number or a ({d}, {d}) array, got shape {g_arr.shape}")
    gamma = float(gamma)
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma must be finite and >= 0, got {gamma}")
    cutoff = float(cutoff)
    if not (np.isfinite(cutoff) and cutoff > 0):
        raise ValueError(f"cutoff must be a finite positive number, got {cutoff}")
    tol = float(tol)
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite positive number, got {tol}")
    if int(max_iter) < 1 or int(max_gap_halvings) < 0:
        raise ValueError("max_iter must be >= 1 and max_gap_halvings >= 0")
    h_all = _local_h(pts)
    h = np.ascontiguousarray(h_all[at_idx])
    if at_idx.size and h.min() <= 0:
        b = int(at_idx[np.argmin(h)])
        raise ValueError(
            f"particle {b} has h = 0: coincident particles (remove or merge duplicates)"
        )
    indptr, indices = _neighbours(pts, at_idx, h, cutoff)
    kwargs = {
        "method": method,
        "g_star": g_scalar,
        "g_tensor": g_tensor,
        "gamma": gamma,
        "tol": tol,
        "max_iter": int(max_iter),
        "gap": gap,
        "max_gap_halvings": int(max_gap_halvings),
    }
    return pts, at_idx, h, indptr, indices, kwargs


#: Neighbourhood widenings tried by ``gap="adaptive"`` for nodes still failing.
_WIDEN = (1.5, 2.25)

_PER_NODE = ("status", "iterations", "residual", "gap_scale")


def _run_core(core_fn, pts, at_idx, h, indptr, indices, cutoff, kw, **extra) -> dict:
    """Call the core; with ``gap="adaptive"``, retry failed nodes on wider neighbourhoods.

    CSR results come back as ``csr_array``; ``out["cutoff"]`` is the cutoff used per node.
    """
    def call(at_rows, ip, ix, hh):
        out = core_fn(pts, pts[at_rows], ip, ix, hh, **kw, **extra)
        for key in ("values", "matrix"):
            if key in out:
                out[key] = csr_from_parts(out[key])
        for key in ("gradient", "hessian"):
            if key in out:
                out[key] = [csr_from_parts(q) for q in out[key]]
        return out

    out = call(at_idx, indptr, indices, h)
    out["cutoff"] = np.full(at_idx.size, float(cutoff))
    if kw["gap"] != "adaptive":
        return out
    d = pts.shape[1]
    for factor in _WIDEN:
        bad = np.flatnonzero(out["status"] != 0)
        if bad.size == 0:
            break
        ip2, ix2 = _neighbours(pts, at_idx[bad], h[bad], cutoff * factor)
        sub = call(at_idx[bad], ip2, ix2, h[bad])
        # failed rows are empty on both sides: add the retried rows into place
        place = sp.csr_array(
            (np.ones(bad.size), (bad, np.arange(bad.size))), shape=(at_idx.size, bad.size)
        )
        for key in ("values", "matrix"):
            if key in out:
                out[key] = sp.csr_array(out[key] + place @ sub[key])
        for key in ("gradient", "hessian"):
            if key in out:
                out[key] = [sp.csr_array(a + place @ b) for a, b in zip(out[key], sub[key],
                                                                           strict=True)]
        ok = sub["status"] == 0
        rows = bad[ok]
        for key in _PER_NODE:
            out[key][rows] = sub[key][ok]
        out["cutoff"][rows] = cutoff * factor
        gap = out["gap"].reshape(-1, d * d)
        gap[rows] = sub["gap"].reshape(-1, d * d)[ok]
    return out


def _check_failures(out: dict, at_idx: np.ndarray, on_failure: str, method: str) -> np.ndarray:
    """Failed particle indices; raise ConvergenceError unless ``on_failure="drop"``."""
    status = out["status"]
    bad = np.flatnonzero(status != 0)
    failed = at_idx[bad]
    if bad.size and on_failure == "raise":
        counts = ", ".join(
            f"{int(c)} {STATUS_NAMES[int(s)]}"
            for s, c in zip(*np.unique(status[bad], return_counts=True), strict=True)
        )
        shown = failed[:20].tolist()
        more = f" and {failed.size - 20} more" if failed.size > 20 else ""
        hint = "gap='adaptive' or " if method == "sme" else ""
        err = ConvergenceError(
            f"max-ent ({method}) problem has no solution at {failed.size} node(s) "
            f"{shown}{more}: {counts}; pass {hint}on_failure='drop' to continue without them"
        )
        err.nodes = failed
        err.status = status[bad]
        raise err
    return failed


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
    distance between the two neighbours, 2D one third of the incident triangles' area.
    """
    from .fem import fem_mass

    return fem_mass(pts, lumped=True)


def _galerkin_laplacian(points, at, pad, weights, **opts):
    """The SME-Galerkin Laplacian (see :func:`maxent_laplacian`)."""
    pts = as_points(points, dims=(1, 2), min_points=2)
    n = len(pts)
    if weights is None:
        w = _pu_weights(pts)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be a finite non-negative array of shape ({n},)")
    on_failure = opts.pop("on_failure")
    if on_failure not in ("raise", "drop"):
        raise ValueError(f"on_failure must be 'raise' or 'drop', got {on_failure!r}")
    # quadrature at every particle; those without a solution (the hull) are left out
    quad = shape_functions(pts, method="sme", derivatives=1, on_failure="drop", **opts)
    ok = quad.status == 0
    wq = sp.diags_array(np.where(ok, w, 0.0))
    stiff = -sum(g.T @ wq @ g for g in quad.gradient)
    stiff = sp.csr_array(0.5 * (stiff + stiff.T))  # exact symmetry despite summation order
    mass = quad.values.T @ np.where(ok, w, 0.0)
    rows = np.arange(n, dtype=np.intp) if at is None else np.asarray(at, dtype=np.intp)
    bad = rows[mass[rows] <= 0]
    if bad.size and on_failure == "raise":
        err = ConvergenceError(
            f"max-ent (sme-galerkin): {bad.size} node(s) {bad[:20].tolist()} have no "
            "quadrature support (zero lumped mass); pass on_failure='drop'"
        )
        err.nodes = bad
        err.status = np.full(bad.size, 2, dtype=np.uint8)
        raise err
    inv = np.zeros(n)
    good = mass > 0
    inv[good] = 1.0 / mass[good]
    keep = np.zeros(n, dtype=bool)
    keep[rows] = True
    keep[bad] = False
    lap = sp.csr_array(sp.diags_array(np.where(keep, inv, 0.0)) @ stiff)
    if not pad:
        lap = sp.csr_array(lap[rows])
    lap.eliminate_zeros()
    lap.failed = bad
    lap.at = rows
    lap.status = np.where(np.isin(rows, bad), 2, 0).astype(np.uint8)
    lap.gap_scale = quad.gap_scale[rows]
    lap.stiffness = stiff
    lap.mass = mass
    lap.quadrature_failed = np.flatnonzero(~ok)
    return lap


def shape_functions(points, at=None, *, method="sme", g_star=0.25, gamma=0.8, cutoff=3.0,
                    derivatives=2, on_failure="raise", gap="fixed", tol=1e-13, max_iter=100,
                    max_gap_halvings=6) -> MaxEntShapeFunctions:
    """Max-ent shape functions and their derivatives at particles.

    Parameters
    ----------
    points : (N, d) array_like, d in {1, 2}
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
        Raise ``ConvergenceError`` (``.nodes``) if a node has no solution, or leave its
        rows empty and list it in ``.failed``.
    gap : {"fixed", "adaptive"}
        ``"adaptive"``: at a failed SME node blend the gap towards the node's LME second
        moment until the problem is solvable (``.gap_scale``, ``.gap``); then, for SME
        and LME nodes that still fail (no solution on a one-sided neighbourhood next to
        an empty region), widen the neighbourhood to 1.5 and 2.25 times ``cutoff``
        (``.cutoff``).
    tol : float
        Newton tolerance on the scaled constraint residual. Default 1e-13.
    max_iter : int
        Newton iteration limit. Default 100.
    max_gap_halvings : int
        Blend steps for ``gap="adaptive"`` before using the LME moment itself.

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
    if derivatives not in (0, 1, 2):
        raise ValueError(f"derivatives must be 0, 1 or 2, got {derivatives!r}")
    pts, at_idx, h, indptr, indices, kw = _prepare(
        points, at, method, g_star, gamma, cutoff, on_failure, gap, tol, max_iter,
        max_gap_halvings,
    )
    d = pts.shape[1]
    out = _run_core(
        _core._maxent_shape_functions, pts, at_idx, h, indptr, indices, cutoff, kw,
        derivatives=int(derivatives),
    )
    failed = _check_failures(out, at_idx, on_failure, method)
    grad = tuple(out["gradient"]) if "gradient" in out else None
    hess = tuple(out["hessian"]) if "hessian" in out else None
    return MaxEntShapeFunctions(
        values=out["values"],
        gradient=grad,
        hessian=hess,
        at=at_idx,
        h=h,
        status=out["status"],
        failed=failed,
        iterations=out["iterations"],
        residual=out["residual"],
        gap_scale=out["gap_scale"],
        gap=out["gap"].reshape(-1, d, d),
        cutoff=out["cutoff"],
    )


def maxent_laplacian(points, method="sme", *, at=None, boundary=None, g_star=0.25, gamma=0.8,
                     cutoff=3.0, on_failure="raise", gap="fixed", tol=1e-13, max_iter=100,
                     max_gap_halvings=6, closure=None, box=None, weights=None) -> sp.csr_array:
    """Max-ent Laplacian operator: ``(L f)_b = sum_a sum_i d2 s_a / dx_i2 (x_b) f_a``.

    Only the d diagonal second-derivative solves are done per node (cheaper than the
    full Hessian). Parameters as in :func:`shape_functions`, plus:

    Parameters
    ----------
    method : {"sme", "lme", "sme-galerkin"}
        ``"sme-galerkin"`` is the symmetric Galerkin form (beyond the document, its
        §8.2): ``K_ab = -sum_q w_q grad s_a(x_q) . grad s_b(x_q)`` over the particles q
        where the SME problem is solvable, lumped mass ``m_a = sum_q w_q s_a(x_q)``,
        ``L = diag(1/m) K``. ``K`` is symmetric and negative semi-definite by
        construction (``L.stiffness``, ``L.mass``). Measured: with this particle
        (nodal) quadrature it does **not** converge, not even on a regular lattice
        (``L @ x**2`` is 1.91-1.95 instead of 2 in the interior for 24-96 cells per
        side, and the error on ``cos(2 pi x) cos(2 pi y)`` grows like 1/h); a
        consistent quadrature (e.g. stabilised conforming nodal integration) is
        needed and is not implemented.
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
        ``L.at`` (the evaluated particles), ``L.status`` and ``L.gap_scale`` (one per
        evaluated particle, in the order of ``L.at``).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 41)
    >>> L = maxent_laplacian(x, at=np.arange(5, 36))
    >>> bool(np.allclose(L @ x**2, 2.0))
    True
    """
    points = _positions(points)
    n = len(as_points(points, dims=(1, 2)))
    at, pad = _evaluation_rows(at, boundary, closure, box, n)
    if method == "sme-galerkin":
        return _galerkin_laplacian(
            points, at, pad, weights, g_star=g_star, gamma=gamma, cutoff=cutoff,
            on_failure=on_failure, gap=gap, tol=tol, max_iter=max_iter,
            max_gap_halvings=max_gap_halvings,
        )
    if weights is not None:
        raise ValueError("weights is only used by method='sme-galerkin'")
    pts, at_idx, h, indptr, indices, kw = _prepare(
        points, at, method, g_star, gamma, cutoff, on_failure, gap, tol, max_iter,
        max_gap_halvings,
    )
    out = _run_core(_core._maxent_laplacian, pts, at_idx, h, indptr, indices, cutoff, kw)
    failed = _check_failures(out, at_idx, on_failure, method)
    lap = out["matrix"]
    if pad:
        lap = _pad_rows(lap, at_idx, n)
    lap.failed = failed
    lap.status = out["status"]
    lap.gap_scale = out["gap_scale"]
    lap.cutoff = out["cutoff"]
    lap.at = at_idx
    return lap


def maxent_gradient(points, method="sme", *, at=None, boundary=None, g_star=0.25, gamma=0.8,
                    cutoff=3.0, on_failure="raise", gap="fixed", tol=1e-13, max_iter=100,
                    max_gap_halvings=6, closure=None, box=None) -> tuple:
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
    points = _positions(points)
    n = len(as_points(points, dims=(1, 2)))
    at, pad = _evaluation_rows(at, boundary, closure, box, n)
    sf = shape_functions(
        points, at, method=method, g_star=g_star, gamma=gamma, cutoff=cutoff, derivatives=1,
        on_failure=on_failure, gap=gap, tol=tol, max_iter=max_iter,
        max_gap_halvings=max_gap_halvings,
    )
    grads = tuple(_pad_rows(g, sf.at, n) if pad else g for g in sf.gradient)
    for g in grads:
        g.failed = sf.failed
        g.at = sf.at
        g.status = sf.status
    return grads
