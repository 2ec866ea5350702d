"""Figures of a particle cloud: its geometry and the pointwise error of its Laplacians.

* :func:`geometry` draws the Delaunay triangulation of a 2D cloud next to its Voronoi
  cells clipped to a box, each cell filled with a colour for its area ``V_a`` (times N,
  so a uniform cloud is near 1 everywhere).
* :func:`error_map` draws, for each Laplacian, the pointwise error
  ``|(L f)_a − ∇²f(x_a)|`` at every evaluated particle on one shared logarithmic colour
  scale, so the few particles that dominate the relative L2 error on random clouds
  (docs/definitions.md §4) are visible where they are. Rows are chosen as in the
  convergence studies (:func:`partdiff.convergence`): a cloud of
  :func:`partdiff.layout` leaves out its boundary ring, an array of points the
  operators' default boundary layer, and max-ent rows without a certified solution
  (:func:`partdiff.operators.maxent.left_out`) are left out and marked.

Both build a :class:`matplotlib.figure.Figure` without pyplot (no global state, safe in
threads), write it if given a path and return it with the numbers it shows.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FigureResult", "error_map", "geometry"]


@dataclass(frozen=True)
class FigureResult:
    """A drawn figure, where it was written and the numbers it shows.

    Attributes
    ----------
    path : str or None
        The file written (None if no ``out`` was given).
    figure : matplotlib.figure.Figure
    stats : dict
        :func:`geometry`: ``n``, ``triangles``, ``area_sum``. :func:`error_map`: one
        dict per method (see there).
    errors : dict
        :func:`error_map`: per method, the ``(N,)`` pointwise errors (NaN where the row
        is not evaluated). Empty for :func:`geometry`.
    """

    path: str | None
    figure: object
    stats: dict
    errors: dict = field(default_factory=dict)


def _save(fig, out) -> str | None:
    if out is None:
        return None
    out = os.fspath(out)
    d = os.path.dirname(out)
    if d:
        os.makedirs(d, exist_ok=True)
    root, ext = os.path.splitext(out)
    tmp = f"{root}.tmp{os.getpid()}{ext or '.png'}"
    try:
        fig.savefig(tmp, dpi=120, bbox_inches="tight")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return out


def geometry(points, out=None, *, box=(0.0, 0.0, 1.0, 1.0)) -> FigureResult:
    """Delaunay triangulation and box-clipped Voronoi cells of a 2D cloud.

    Left: the triangles, hull points in red. Right: every Voronoi cell clipped to
    ``box`` (:attr:`partdiff.Voronoi.cells`), filled with the colour of ``V_a · N``
    (colour bar "cell area × N").

    Parameters
    ----------
    points : (N, 2) array_like
        Points inside ``box``.
    out : path, optional
        Image file to write (PNG unless the extension says otherwise).
    box : (4,) tuple of float
        ``(x0, y0, x1, y1)`` of the clipping box.

    Returns
    -------
    FigureResult
        ``stats``: ``n``, ``triangles`` and ``area_sum`` (Σ V_a, the box area).
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from .geometry import Delaunay, Voronoi

    pts = np.asarray(points, dtype=float)
    vor = Voronoi(pts, closure="box", box=box)  # validates the points and the box
    pts = vor.points
    n = len(pts)
    tri = Delaunay(pts)
    indptr, verts = vor.cells
    cells = [verts[indptr[a] : indptr[a + 1]] for a in range(n)]
    fig = Figure(figsize=(10, 5))
    axs = fig.subplots(1, 2)
    axs[0].triplot(pts[:, 0], pts[:, 1], tri.simplices, lw=0.5, color="k")
    axs[0].plot(pts[tri.hull, 0], pts[tri.hull, 1], "r.", ms=4)
    axs[0].set_title(
        f"Delaunay (Bowyer–Watson), {n} points, {len(tri.simplices)} triangles", fontsize=9
    )
    coll = PolyCollection(
        cells, array=vor.areas * n, cmap="viridis", edgecolors="k", linewidths=0.4
    )
    coll.set_gid("voronoi-cells")
    axs[1].add_collection(coll)
    axs[1].plot(pts[:, 0], pts[:, 1], "k.", ms=1.5)
    fig.colorbar(coll, ax=axs[1], label="cell area × N", fraction=0.046, pad=0.04)
    axs[1].set_title(
        f"Voronoi cells clipped to the box, Σ V_a = {vor.areas.sum():.12f}", fontsize=9
    )
    x0, y0, x1, y1 = box
    mx, my = 0.02 * (x1 - x0), 0.02 * (y1 - y0)
    for ax in axs:
        ax.set_aspect("equal")
        ax.set_xlim(x0 - mx, x1 + mx)
        ax.set_ylim(y0 - my, y1 + my)
    stats = {"n": n, "triangles": len(tri.simplices), "area_sum": float(vor.areas.sum())}
    return FigureResult(_save(fig, out), fig, stats)


def _rows_and_operator(pts, method, boundary, opts):
    """The Laplacian of ``method`` on ``pts`` and the mask of the rows its error counts."""
    from .convergence import _METHOD_OPTIONS
    from .operators import laplacian
    from .operators.maxent import left_out

    L, info = laplacian(pts, method=method, boundary=boundary, return_info=True, **opts)
    ev = np.zeros(len(pts), dtype=bool)
    ev[info.evaluated] = True
    if method in _METHOD_OPTIONS:  # max-ent: no solution, or flagged ill-conditioned
        ev[left_out(L)] = False
    return L, ev, info


def error_map(
    points,
    methods=("fem-lumped", "sme"),
    *,
    boundary=None,
    function: str = "cos2d",
    out=None,
    title: str | None = None,
) -> FigureResult:
    """Pointwise error of Laplacians on one cloud, one panel per method, one colour scale.

    Each panel colours the evaluated particles by ``|(L f)_a − ∇²f(x_a)|`` on a
    logarithmic scale shared by every panel (one colour bar); particles whose rows are
    not evaluated (the boundary) are grey, max-ent rows left out (no solution, or
    ill-conditioned) are open red circles. Panel titles give the maximum, the 99 %
    quantile and the median of the error over the evaluated particles, and the relative
    L2 error ``sqrt(Σ e_a² / Σ (∇²f)_a²)`` the convergence studies report.

    Parameters
    ----------
    points : partdiff.layouts.Cloud or (N, 2) array_like
        A cloud of :func:`partdiff.layout` (its ring is the boundary, as in the studies)
        or 2D points.
    methods : sequence of str
        Laplacians (``partdiff.operators.LAPLACIANS``), built with the studies'
        options (max-ent: ``on_failure="drop"``).
    boundary : None, "hull", "none", bool mask or index array, optional
        For an array of points: the rows left out, as in :func:`partdiff.laplacian`
        (default: the boundary layer). Not allowed with a Cloud (it has its ring).
    function : str
        A 2D test function of ``partdiff.layouts.TEST_FUNCTIONS`` (default ``"cos2d"``,
        f = cos 2πx cos 2πy / (2π)², ∇²f = −2 cos 2πx cos 2πy).
    out : path, optional
        Image file to write.
    title : str, optional
        Figure title (default: the function and N).

    Returns
    -------
    FigureResult
        ``stats[method]``: ``max``, ``p99``, ``median`` (of the pointwise error over the
        evaluated particles), ``L2`` (relative), ``evaluated`` and ``left_out``
        (max-ent rows without a certified solution) counts. ``errors[method]``: the
        ``(N,)`` pointwise errors, NaN where not evaluated.

    Examples
    --------
    >>> import partdiff as pdf
    >>> from partdiff.figures import error_map
    >>> r = error_map(pdf.layout("random", 400, 2, seed=0), methods=("fem-lumped",))
    >>> sorted(r.stats["fem-lumped"])
    ['L2', 'evaluated', 'left_out', 'max', 'median', 'p99']
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    from ._validate import as_points
    from .convergence import _METHOD_OPTIONS
    from .layouts import TEST_FUNCTIONS, Cloud
    from .operators import LAPLACIANS

    if isinstance(methods, str):
        methods = (methods,)
    methods = tuple(methods)
    if not methods:
        raise ValueError("methods must name at least one Laplacian")
    for m in methods:
        if m not in LAPLACIANS:
            raise ValueError(
                f"methods: unknown Laplacian {m!r}; choose from {', '.join(LAPLACIANS)}"
            )
    if len(set(methods)) != len(methods):
        raise ValueError(f"methods has repeated values: {list(methods)}")
    if function not in TEST_FUNCTIONS or TEST_FUNCTIONS[function].dim not in (2, None):
        names = [k for k, f in TEST_FUNCTIONS.items() if f.dim in (2, None) and not f.vector]
        raise ValueError(
            f"function must be a 2D test function ({', '.join(names)}), got {function!r}"
        )
    fn = TEST_FUNCTIONS[function]
    if fn.vector:
        raise ValueError(f"function must be a scalar test function, got {function!r}")
    if isinstance(points, Cloud):
        if boundary is not None:
            raise ValueError("boundary: a Cloud has its boundary ring; do not pass another")
        if points.dim != 2:
            raise ValueError(f"points: the error map needs a 2D cloud, got dim={points.dim}")
        boundary = points.boundary
        points = points.points
    pts = as_points(points, dims=(2,), min_points=3)
    n = len(pts)
    f, exact = fn.value(pts), fn.laplacian(pts)
    stats, errors, left = {}, {}, {}
    for m in methods:
        L, ev, info = _rows_and_operator(pts, m, boundary, dict(_METHOD_OPTIONS.get(m, {})))
        err = np.full(n, np.nan)
        err[ev] = np.abs(L @ f - exact)[ev]
        e = err[ev]
        den = float(np.sum(exact[ev] ** 2))
        q = np.quantile(e, [0.5, 0.99]) if e.size else (math.nan, math.nan)
        lo = np.setdiff1d(info.evaluated, np.flatnonzero(ev))
        stats[m] = {
            "max": float(e.max()) if e.size else math.nan,
            "p99": float(q[1]),
            "median": float(q[0]),
            "L2": math.sqrt(float(np.sum(e**2)) / den) if den > 0 else math.nan,
            "evaluated": int(e.size),
            "left_out": int(lo.size),
        }
        errors[m], left[m] = err, lo
    finite = np.concatenate([e[np.isfinite(e)] for e in errors.values()])
    positive = finite[finite > 0]
    if positive.size:
        vmax = float(positive.max())
        vmin = float(positive.min())
        if vmin == vmax:
            vmin, vmax = vmin / 10, vmax * 10
    else:  # every error exactly zero (or nothing evaluated): any scale shows it
        vmin, vmax = 1e-16, 1.0
    norm = LogNorm(vmin=vmin, vmax=vmax)
    fig = Figure(figsize=(5.2 * len(methods) + 1.0, 5.0), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(methods), sharex=True, sharey=True))
    sc = None
    for ax, m in zip(axs, methods, strict=True):
        err = errors[m]
        ev = np.isfinite(err)
        ax.scatter(pts[~ev, 0], pts[~ev, 1], s=3, color="0.65", lw=0, label="not evaluated")
        if left[m].size:
            lo = left[m]
            ax.scatter(
                pts[lo, 0],
                pts[lo, 1],
                s=22,
                facecolors="none",
                edgecolors="r",
                lw=0.8,
                label=f"left out ({lo.size})",
            )
        order = np.flatnonzero(ev)[np.argsort(err[ev], kind="stable")]  # largest on top
        sc = ax.scatter(
            pts[order, 0],
            pts[order, 1],
            c=np.maximum(err[order], vmin),
            norm=norm,
            s=7,
            cmap="magma_r",
            lw=0,
        )
        sc.set_gid(f"error {m}")
        s = stats[m]
        ax.set_title(
            f"{m}: max {s['max']:.2e}, p99 {s['p99']:.2e}, median {s['median']:.2e}\n"
            f"relative L2 {s['L2']:.2e}, {s['evaluated']} evaluated, {s['left_out']} left out",
            fontsize=8,
        )
        ax.set_aspect("equal")
        ax.set_xlabel("x")
    axs[0].set_ylabel("y")
    if any(left[m].size for m in methods):
        for ax, m in zip(axs, methods, strict=True):
            if left[m].size:
                ax.legend(fontsize=7, loc="lower right", framealpha=0.8)
    fig.colorbar(sc, ax=list(axs), label="|L f − ∇²f| per particle", shrink=0.85)
    fig.suptitle(title or f"pointwise error of ∇²f, f = {function}, {n} particles", fontsize=9)
    return FigureResult(_save(fig, out), fig, stats, errors)
