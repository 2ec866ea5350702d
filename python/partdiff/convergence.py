"""Convergence studies: methods × layouts × sizes × seeds, as reproducible runs.

Every definition is fixed by docs/definitions.md §4 so that numbers are comparable with the
document's figures:

* domain [0, 1] (1D) or [0, 1]² (2D); layouts ``regular``, ``perturbed``,
  ``random`` with a boundary ring that carries the exact values of f; nothing is
  evaluated on the ring (``partdiff.layouts``);
* errors over the N interior particles: relative L2
  ``sqrt(Σ (g_exact − g)² / Σ g_exact²)`` (document eq. 5.3), the same over the
  deep interior (distance ≥ 0.1 from the boundary), the L1 error
  ``(1/N) Σ |g − g_exact|`` and pointwise quantiles of ``|g − g_exact| / rms(g_exact)``
  (median, 99 %, max), because on random clouds a few particles dominate L2;
* a power law ``err ∝ N^p`` fitted by least squares to the per-N geometric mean
  over seeds (log–log), per (quantity, method, layout, metric).

Studies (``STUDIES``): ``fem1d`` (Fig. 5.5), ``poisson1d`` (Fig. 5.6), ``fem2d``
(Fig. 5.9), ``graddiv`` (Fig. 5.2 and the FEM gradient/divergence of §5.3.3),
``laplacians2d`` (every Laplacian on the same clouds), ``maxent1d`` (Fig. 7.2),
``maxent2d`` (Fig. 7.3).

Running: each (method, layout, N, seed) is one task (:func:`run_case`) that builds its
cloud from its seed, builds the method's operator once and applies it to every test
function of the study. Tasks run in threads or on a Dask cluster
(:mod:`partdiff.distributed`); with ``out`` each finished case is recorded in
``out/cases/`` and a rerun computes only the missing ones. Rows are sorted canonically,
so the table is the same whatever ran where.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np

from ._io import atomic_write, atomic_write_json, provenance, write_csv
from .operators import LAPLACIANS

logger = logging.getLogger(__name__)

__all__ = [
    "STUDIES",
    "ConvergenceResult",
    "Study",
    "convergence",
    "convergence_case",
    "fit_exponent",
    "run_case",
]

METRICS = ("L2_all", "L2_deep", "L1", "med", "p99", "max")

#: Exponents p of the reference lines N^p that :meth:`ConvergenceResult.plot` draws.
REFERENCE_SLOPES = (-0.5, -1.0, -2.0)


@dataclass(frozen=True)
class Study:
    """Definition of one convergence study (see ``STUDIES``)."""

    name: str
    dim: int
    quantity: str  # "laplacian" | "poisson" | "graddiv"
    functions: tuple[str, ...]
    methods: tuple[str, ...]
    layouts: tuple[str, ...]
    sizes: tuple[int, ...]
    seeds: tuple[int, ...] = (0, 1, 2)
    options: dict = field(default_factory=dict)  # per-method builder options
    description: str = ""


_SIZES_1D = tuple(10 * 2**k for k in range(10))  # 10 … 5120
_SIZES_2D = tuple(100 * 4**k for k in range(5))  # 100 … 25 600

STUDIES: dict[str, Study] = {
    s.name: s
    for s in (
        Study(
            "fem1d",
            1,
            "laplacian",
            ("sin1d",),
            ("fem-full", "fem-lumped"),
            ("regular", "random"),
            _SIZES_1D,
            description="1D FEM Laplacian, full and lumped mass (document Fig. 5.5)",
        ),
        Study(
            "poisson1d",
            1,
            "poisson",
            ("sin1d",),
            ("fem-full", "fem-lumped"),
            ("regular", "random"),
            _SIZES_1D,
            description="1D inverse (Poisson) problem f = Λ⁻¹ m g (document Fig. 5.6)",
        ),
        Study(
            "fem2d",
            2,
            "laplacian",
            ("sin2d",),
            ("fem-full", "fem-lumped"),
            ("regular", "perturbed", "random"),
            _SIZES_2D,
            description="2D FEM Laplacian, full and lumped mass (document Fig. 5.9)",
        ),
        Study(
            "graddiv",
            2,
            "graddiv",
            ("P",),
            ("voronoi", "fem"),
            ("regular", "random"),
            _SIZES_2D,
            description="gradient of P = sin 2πx and divergence of v = (sin 2πx, 0) "
            "(document Fig. 5.2 and §5.3.3)",
        ),
        Study(
            "laplacians2d",
            2,
            "laplacian",
            ("sin2d",),
            tuple(m for m in LAPLACIANS if m != "sme-galerkin"),
            ("regular", "random"),
            _SIZES_2D,
            description="every 2D Laplacian on the same clouds",
        ),
        Study(
            "maxent1d",
            1,
            "laplacian",
            ("cos1d",),
            ("fem-full", "lme", "sme"),
            ("random",),
            _SIZES_1D,
            description="1D max-ent Laplacians vs FEM (document Fig. 7.2)",
        ),
        Study(
            "maxent2d",
            2,
            "laplacian",
            ("cos2d_x", "cos2d"),
            ("sme", "lme", "fem-lumped", "sph", "sme-galerkin"),
            ("random",),
            _SIZES_2D,
            description="2D max-ent Laplacians vs FEM and SPH (document Fig. 7.3)",
        ),
    )
}

#: Options every study passes to a method's builder (studies keep going past a
#: failed max-ent node: its row, like a row flagged ill-conditioned, is dropped from the
#: error and counted).
_METHOD_OPTIONS = {
    "lme": {"on_failure": "drop"},
    "sme": {"on_failure": "drop"},
    "sme-galerkin": {"on_failure": "drop"},
}


def error_metrics(approx, exact, deep=None) -> dict:
    """Error measures of an approximation at the evaluated particles.

    Parameters
    ----------
    approx, exact : (M,) or (M, d) array_like
        Approximate and exact values at the M evaluated particles (vector
        fields: the pointwise error is the Euclidean norm of the difference).
    deep : (M,) bool, optional
        Which of them lie in the deep interior.

    Returns
    -------
    dict with ``L2_all``, ``L2_deep``, ``L1``, ``med``, ``p99``, ``max``
    (the last three are pointwise errors relative to the RMS of ``exact``).
    """
    approx = np.asarray(approx, dtype=float)
    exact = np.asarray(exact, dtype=float)
    diff = approx - exact
    if diff.ndim == 2:
        pw, ex2 = np.linalg.norm(diff, axis=1), np.sum(exact**2, axis=1)
    else:
        pw, ex2 = np.abs(diff), exact**2
    if pw.size == 0:
        return dict.fromkeys(METRICS, math.nan)

    def rel_l2(m):
        den = ex2[m].sum()
        return float(np.sqrt((pw[m] ** 2).sum() / den)) if den > 0 else math.nan

    rms = math.sqrt(ex2.mean()) if ex2.mean() > 0 else 1.0
    q = np.quantile(pw, [0.5, 0.99]) / rms
    out = {
        "L2_all": rel_l2(np.ones(pw.size, dtype=bool)),
        "L2_deep": rel_l2(deep) if deep is not None and np.any(deep) else math.nan,
        "L1": float(pw.mean()),
        "med": float(q[0]),
        "p99": float(q[1]),
        "max": float(pw.max() / rms),
    }
    return out


def fit_exponent(n, err) -> float:
    """Least-squares slope p of ``log err = a + p log N`` on the per-N geometric mean.

    Non-finite and non-positive errors are ignored; NaN if fewer than two sizes remain.
    """
    n = np.asarray(n, dtype=float)
    err = np.asarray(err, dtype=float)
    ok = np.isfinite(err) & (err > 0)
    sizes = np.unique(n[ok])
    if sizes.size < 2:
        return math.nan
    logm = np.array([np.log(err[ok & (n == s)]).mean() for s in sizes])
    return float(np.polyfit(np.log(sizes), logm, 1)[0])


def _slope_text(p: float) -> str:
    """``-0.5`` as ``"-1/2"``, ``-1.0`` as ``"-1"``: a reference exponent for a label."""
    frac = Fraction(p).limit_denominator(8)
    return f"{frac.numerator}/{frac.denominator}" if frac.denominator > 1 else f"{frac.numerator}"


#: curves closer than this (relative, at every case) overlay on a log-log plot (0.1 % is
#: far below a line's width): they are drawn once and named together
COINCIDE_RTOL = 1e-3


def _coincide(rows_a, rows_b, metric, rtol=COINCIDE_RTOL) -> bool:
    """Whether two curves have the same (N, seed) cases and equal values of ``metric``
    (within ``rtol`` relative; NaN equals NaN) at every one, with at least one finite."""
    a = {(r["N"], r["seed"]): float(r[metric]) for r in rows_a}
    b = {(r["N"], r["seed"]): float(r[metric]) for r in rows_b}
    if a.keys() != b.keys():
        return False
    finite = False
    for k, x in a.items():
        y = b[k]
        if math.isnan(x) and math.isnan(y):
            continue
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        if abs(x - y) > rtol * max(abs(x), abs(y)):
            return False
        finite = True
    return finite


class ConvergenceResult:
    """Result of :func:`convergence`.

    Attributes
    ----------
    study : Study
    table : list of dict
        One row per (quantity, function, method, layout, N, seed), sorted by them, with
        the columns ``quantity, function, method, dim, layout, N, seed, L2_all, L2_deep,
        L1, med, p99, max, failed, seconds, error``. ``failed``: interior particles
        left out because their max-ent solve failed; ``seconds``: wall time of the case
        (shared among its rows); ``error``: ``""``, or the message of the exception the
        case raised (its errors are then NaN and ``failed`` None).
    exponents : list of dict
        Fitted exponents: ``quantity, function, method, layout, metric, exponent,
        N_min, N_max`` (NaN errors are left out of the fits).
    cases : dict or None
        Set by :func:`convergence`: ``total``, ``loaded`` (from ``out/cases``),
        ``computed`` and ``failed`` case counts.
    paths : dict or None
        Set by :func:`convergence` with ``out``: the files :func:`save` wrote.
    """

    COLUMNS = (
        "quantity",
        "function",
        "method",
        "dim",
        "layout",
        "N",
        "seed",
        *METRICS,
        "failed",
        "seconds",
        "error",
    )

    def __init__(self, study: Study, table: list[dict]):
        self.study = study
        self.table = sorted(
            table,
            key=lambda r: (
                r["quantity"],
                r["function"],
                r["method"],
                r["layout"],
                r["N"],
                r["seed"],
            ),
        )
        self.exponents = self._fit()
        self.cases = None
        self.paths = None

    @property
    def errors(self) -> list[dict]:
        """The rows of cases that raised (non-empty ``error``)."""
        return [r for r in self.table if r.get("error")]

    @classmethod
    def from_json(cls, path) -> ConvergenceResult:
        """Reload a result written by :meth:`to_json` (to re-plot or re-fit it)."""
        with open(path) as f:
            doc = json.load(f)
        st = dict(doc["study"])
        for key in ("functions", "methods", "layouts", "sizes", "seeds"):
            st[key] = tuple(st[key])
        return cls(Study(**st), doc["table"])

    def curves(self):
        """Iterate over ``((quantity, function, method, layout), rows)``."""
        keys = []
        for r in self.table:
            k = (r["quantity"], r["function"], r["method"], r["layout"])
            if k not in keys:
                keys.append(k)
        for k in keys:
            yield (
                k,
                [
                    r
                    for r in self.table
                    if (r["quantity"], r["function"], r["method"], r["layout"]) == k
                ],
            )

    def _fit(self):
        out = []
        for (quantity, function, method, layout), rows in self.curves():
            n = [r["N"] for r in rows]
            for metric in METRICS:
                e = [r[metric] for r in rows]
                out.append(
                    {
                        "quantity": quantity,
                        "function": function,
                        "method": method,
                        "layout": layout,
                        "metric": metric,
                        "exponent": fit_exponent(n, e),
                        "N_min": min(n),
                        "N_max": max(n),
                    }
                )
        return out

    def exponent(self, method, layout, metric="L2_all", quantity=None, function=None) -> float:
        """The fitted exponent of one curve (NaN if absent)."""
        for e in self.exponents:
            if (
                e["method"] == method
                and e["layout"] == layout
                and e["metric"] == metric
                and (quantity is None or e["quantity"] == quantity)
                and (function is None or e["function"] == function)
            ):
                return e["exponent"]
        return math.nan

    # -- output ---------------------------------------------------------------------
    def to_csv(self, path) -> None:
        """Write the table as CSV (atomically)."""
        atomic_write(path, lambda f: write_csv(f, self.COLUMNS, self.table))

    def to_json(self, path) -> None:
        """Write study definition, table and exponents as JSON (atomically), with the
        ``provenance`` of the file: partdiff, numpy, scipy and Python versions, the
        command line and the seeds."""
        doc = {
            "study": {k: v for k, v in self.study.__dict__.items()},
            "table": self.table,
            "exponents": self.exponents,
            "provenance": provenance(self.study.seeds),
        }
        atomic_write_json(path, doc)

    def exponent_table(self, metric="L2_all") -> str:
        """The fitted exponents of one metric as a Markdown table."""
        lines = [
            "| quantity | function | method | layout | exponent | N range |",
            "|---|---|---|---|---|---|",
        ]
        for e in self.exponents:
            if e["metric"] == metric:
                lines.append(
                    f"| {e['quantity']} | {e['function']} | {e['method']} | {e['layout']} | "
                    f"{e['exponent']:+.2f} | {e['N_min']}–{e['N_max']} |"
                )
        return "\n".join(lines)

    def plot(
        self, ax=None, metric="L2_all", quantity=None, function=None, references=REFERENCE_SLOPES
    ):
        """Log–log error vs N in the document's style, one curve per method and layout.

        Points are individual seeds; solid, dotted or dashed lines (by layout) are the
        fitted power laws (exponent in the legend); with more than one seed a shaded
        band spans the smallest to the largest seed's error at each N. Thin grey dashed
        lines are reference slopes (``references``: exponents p of N^p, default
        −1/2, −1, −2), drawn over the data's N range from the geometric mean of the
        errors at the smallest N. Curves equal to an earlier one (same N and seeds,
        values within 0.1 % relative everywhere, where one line would hide the other;
        covolume and lumped FEM agree to 1e-11 on regular layouts) are not drawn again:
        the legend entry of the first names them (``"fem-full regular (-2.00) = fem-lumped regular"``).

        Returns the matplotlib figure.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
        else:
            fig = ax.figure
        # colour per method, marker and line style per layout, filled/open per function
        methods = list(dict.fromkeys(k[2] for k, _ in self.curves()))
        functions = list(dict.fromkeys(k[1] for k, _ in self.curves()))
        # the greys of tab10/tab20 are left to the reference lines
        if len(methods) <= 9:
            colours = [c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 7]
        else:
            colours = [c for i, c in enumerate(plt.get_cmap("tab20").colors) if i not in (14, 15)]
        style = {"regular": ("o", "-"), "perturbed": ("^", ":"), "random": ("s", "--")}
        curves = []  # (key, label, rows, n, e, ok) of the curves with something to draw
        for (q, fn, method, layout), rows in self.curves():
            if (quantity is not None and q != quantity) or (
                function is not None and fn != function
            ):
                continue
            n = np.array([r["N"] for r in rows], dtype=float)
            e = np.array([r[metric] for r in rows], dtype=float)
            ok = np.isfinite(e) & (e > 0)
            if not ok.any():
                continue
            label = f"{method} {layout}"
            if quantity is None and self.study.quantity == "graddiv":
                label += f" {q}"
            if function is None and len(functions) > 1:
                label += f" [{fn}]"
            curves.append(((q, fn, method, layout), label, rows, n, e, ok))
        same = {i: [] for i in range(len(curves))}
        for j in range(len(curves)):
            for i in range(j):
                if i in same and _coincide(curves[i][2], curves[j][2], metric):
                    same[i].append(j)
                    del same[j]
                    break
        for i, twins in same.items():
            (q, fn, method, layout), label, rows, n, e, ok = curves[i]
            p = fit_exponent(n, e)
            colour = colours[methods.index(method) % len(colours)]
            marker, ls = style.get(layout, ("D", "-."))
            equal = "".join(f" = {curves[j][1]}" for j in twins)
            ax.loglog(
                n[ok],
                e[ok],
                marker,
                ms=4,
                alpha=0.75,
                color=colour,
                mfc=colour if functions.index(fn) == 0 else "none",
                label=f"{label} ({p:+.2f}){equal}",
            )
            sizes = np.unique(n[ok])
            if len({r["seed"] for r in rows}) > 1:
                lo = np.array([e[ok & (n == s)].min() for s in sizes])
                hi = np.array([e[ok & (n == s)].max() for s in sizes])
                band = ax.fill_between(sizes, lo, hi, color=colour, alpha=0.15, lw=0)
                band.set_gid(f"seed spread {label}")
            if np.isfinite(p):
                logm = np.array([np.log(e[ok & (n == s)]).mean() for s in sizes])
                a = np.polyfit(np.log(sizes), logm, 1)[1]
                ax.loglog(sizes, np.exp(a) * sizes**p, ls, color=colour, lw=1)
        if curves:
            n_all = np.concatenate([c[3][c[5]] for c in curves])
            e_all = np.concatenate([c[4][c[5]] for c in curves])
            n0, n1 = n_all.min(), n_all.max()
            if n1 > n0:
                y0 = float(np.exp(np.log(e_all[n_all == n0]).mean()))
                x = np.geomspace(n0, n1, 2)
                dashes = [(0, (7, 3)), (0, (4, 2.5)), (0, (2, 2))]
                for k, slope in enumerate(references):
                    (line,) = ax.loglog(
                        x,
                        y0 * (x / n0) ** slope,
                        color="0.55",
                        lw=0.7,
                        ls=dashes[k % len(dashes)],
                        label=f"reference N^{_slope_text(slope)}",
                        zorder=1,
                    )
                    line.set_gid(f"reference {slope:g}")
                # the references may leave the data's range: the axes show the data
                ax.set_ylim(e_all.min() / 2, e_all.max() * 2)
        ax.set_xlabel("N (interior particles)")
        ax.set_ylabel(
            {
                "L2_all": "relative L2 error",
                "L2_deep": "relative L2 error (deep interior)",
                "L1": "L1 error",
                "med": "median pointwise error",
                "p99": "99% pointwise error",
                "max": "max pointwise error",
            }[metric]
        )
        ax.set_title(self.study.description or self.study.name, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        return fig


# -- one task ------------------------------------------------------------------------


def _row_labels(study: Study) -> list[tuple[str, str]]:
    """The (quantity, function) of the rows one case of ``study`` gives, in order."""
    if study.quantity == "graddiv":
        return [("gradient", "P"), ("divergence", "v")]
    return [(study.quantity, f) for f in study.functions]


def _method_options(study: Study, method: str) -> dict:
    return {**_METHOD_OPTIONS.get(method, {}), **study.options.get(method, {})}


def _gradient_and_divergence(pts, method: str, opts: dict):
    """The gradient and divergence operators of one cloud, sharing one geometry.

    Both are built on one :class:`partdiff.Particles`, so they share its FEM mesh, its
    Voronoi dual or its SPH set-up, exactly as :func:`partdiff.gradient` and
    :func:`partdiff.divergence` would build them one at a time.
    """
    from .operators import divergence, gradient
    from .particles import Particles

    rest = dict(opts)
    closure, box = rest.pop("closure", None), rest.pop("box", None)
    if method == "voronoi" and closure is None:
        closure = "box"  # the Voronoi operators' default closure
    if closure is not None and box is None:
        box = (0.0, 0.0, 1.0, 1.0)
    P = Particles(pts, closure=closure, box=box)
    return gradient(P, method=method, **rest), divergence(P, method=method, **rest)


def run_case(study: Study, method: str, layout: str, n: int, seed: int) -> list[dict]:
    """Run one (method, layout, N, seed) case of ``study``; returns its table rows.

    The cloud is built from ``(layout, N, seed)`` alone, so it is the same for every
    test function of the study; the operator of ``method`` on it is built once and
    applied to each function (``graddiv``: the gradient and divergence come from one
    Voronoi dual or FEM mesh). Poisson studies solve one Dirichlet problem per function.

    Returns
    -------
    list of dict
        One row per ``(quantity, function)`` of the study (see
        :attr:`ConvergenceResult.COLUMNS`); ``seconds`` is the case's wall time
        shared equally among its rows, ``error`` is ``""``.
    """
    from . import layouts
    from .operators import laplacian

    opts = _method_options(study, method)
    results = []  # (metrics, failed) in the order of _row_labels(study)
    t0 = time.perf_counter()
    if study.quantity == "graddiv":
        if method == "voronoi":
            # Fig. 5.2 is measured on the periodic unit square (docs/definitions.md §4)
            cloud = layouts.periodic_layout(layout, n, seed=seed)
            opts = {"closure": "periodic", "box": (0.0, 0.0, 1.0, 1.0), **opts}
        else:
            # the mesh methods use the ring layout; errors over the interior
            cloud = layouts.layout(layout, n, study.dim, seed=seed)
        pts, ev, deep = cloud.points, cloud.interior, cloud.deep[cloud.interior]
        P = layouts.test_function("P")
        v = layouts.test_function("v")
        G, D = _gradient_and_divergence(pts, method, opts)
        approx = np.column_stack([(g @ P.value(pts)) for g in G])[ev]
        results.append((error_metrics(approx, P.gradient(pts)[ev], deep), 0))
        vv = v.value(pts)
        approx = sum(d @ vv[:, i] for i, d in enumerate(D))[ev]
        results.append((error_metrics(approx, v.divergence(pts)[ev], deep), 0))
    else:
        # one cloud per (layout, N, seed): layouts.layout does not depend on the function
        cloud = layouts.layout(layout, n, study.dim, seed=seed)
        pts = cloud.points
        fns = [layouts.test_function(f) for f in study.functions]
        if study.quantity == "poisson":
            from .operators.fem import fem_poisson

            ev = cloud.interior
            for fn in fns:
                f = fn.value(pts)
                approx = fem_poisson(
                    pts,
                    fn.laplacian(pts),
                    cloud.boundary,
                    f[cloud.boundary],
                    mass=method.split("-")[1],
                )
                results.append((error_metrics(approx[ev], f[ev], cloud.deep[ev]), 0))
        else:
            L = laplacian(pts, method=method, boundary=cloud.boundary, **opts)  # built once
            ev = cloud.interior.copy()
            if method in _METHOD_OPTIONS:
                from .operators.maxent import left_out

                # no solution, or flagged ill-conditioned (kappa > kappa_max): left out
                failed = left_out(L)
            else:
                failed = np.asarray(getattr(L, "failed", np.zeros(0, dtype=int)), dtype=int)
            if failed.size:
                ev[failed] = False
            dropped = int(np.count_nonzero(cloud.interior) - np.count_nonzero(ev))
            for fn in fns:
                approx = L @ fn.value(pts)
                results.append(
                    (error_metrics(approx[ev], fn.laplacian(pts)[ev], cloud.deep[ev]), dropped)
                )
    dt = time.perf_counter() - t0
    return [
        {
            "quantity": quantity,
            "function": fname,
            "method": method,
            "dim": study.dim,
            "layout": layout,
            "N": n,
            "seed": seed,
            **errs,
            "failed": failed,
            "seconds": dt / len(results),
            "error": "",
        }
        for (quantity, fname), (errs, failed) in zip(_row_labels(study), results, strict=True)
    ]


def _error_rows(study: Study, method, layout, n, seed, error: str, seconds) -> list[dict]:
    """The rows of a case that raised: NaN errors, ``failed`` None, the message in ``error``."""
    labels = _row_labels(study)
    return [
        {
            "quantity": quantity,
            "function": fname,
            "method": method,
            "dim": study.dim,
            "layout": layout,
            "N": n,
            "seed": seed,
            **dict.fromkeys(METRICS, math.nan),
            "failed": None,
            "seconds": (seconds or 0.0) / len(labels),
            "error": error,
        }
        for quantity, fname in labels
    ]


def case_definition(study: Study, method: str, layout: str, n: int, seed: int) -> dict:
    """Everything that determines the rows of one case (the input of its key), as it
    reads back from JSON (tuples as lists), so a stored definition compares equal."""
    from ._io import json_default

    return json.loads(json.dumps(_definition(study, method, layout, n, seed), default=json_default))


def _definition(study, method, layout, n, seed) -> dict:
    return {
        "format": 1,
        "study": study.name,
        "dim": study.dim,
        "quantity": study.quantity,
        "functions": list(study.functions),
        "method": method,
        "options": _method_options(study, method),
        "layout": layout,
        "N": int(n),
        "seed": int(seed),
    }


def _case_key(study: Study, method, layout, n, seed) -> str:
    from .distributed import case_key

    return case_key(
        f"{study.name} {method} {layout} N={n} seed={seed}",
        case_definition(study, method, layout, n, seed),
    )


def _allowed_methods(quantity: str) -> tuple[str, ...]:
    from .operators import DIVERGENCES, GRADIENTS

    if quantity == "poisson":
        return ("fem-full", "fem-lumped")
    if quantity == "graddiv":
        return tuple(m for m in GRADIENTS if m in DIVERGENCES)
    return LAPLACIANS


def _resolve_study(study, methods=None, layouts=None, sizes=None, seeds=None) -> Study:
    """The study with its overrides, validated (every problem is a ValueError)."""
    from .layouts import KINDS, TEST_FUNCTIONS

    if isinstance(study, str):
        if study not in STUDIES:
            raise ValueError(f"unknown study {study!r}; choose one of {', '.join(STUDIES)}")
        study = STUDIES[study]
    elif not isinstance(study, Study):
        raise TypeError(f"study must be a study name or a Study, got {type(study).__name__}")

    def ints(values, name):
        out = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise TypeError(f"{name} must be integers, got {v!r}")
            out.append(int(v))
        return tuple(out)

    study = replace(
        study,
        methods=tuple(methods) if methods is not None else study.methods,
        layouts=tuple(layouts) if layouts is not None else study.layouts,
        sizes=ints(sizes, "sizes") if sizes is not None else study.sizes,
        seeds=ints(seeds, "seeds") if seeds is not None else study.seeds,
    )
    if not study.methods or not study.layouts or not study.sizes or not study.seeds:
        raise ValueError("methods, layouts, sizes and seeds must all be non-empty")
    if any(s < 2 for s in study.sizes):
        raise ValueError("sizes must be >= 2")
    if any(s < 0 for s in study.seeds):
        raise ValueError("seeds must be >= 0")
    allowed = _allowed_methods(study.quantity)
    for m in study.methods:
        if m not in allowed:
            raise ValueError(
                f"unknown method {m!r} for a {study.quantity} study; choose from "
                f"{', '.join(allowed)}"
            )
    for lay in study.layouts:
        if lay not in KINDS:
            raise ValueError(f"unknown layout {lay!r}; choose one of {', '.join(KINDS)}")
    for f in study.functions:
        if f not in TEST_FUNCTIONS:
            raise ValueError(f"unknown test function {f!r} in study {study.name!r}")
    for name in ("methods", "layouts", "sizes", "seeds"):
        values = getattr(study, name)
        if len(set(values)) != len(values):
            raise ValueError(f"{name} has repeated values: {list(values)}")
    return study


def convergence(
    study="fem2d",
    *,
    methods=None,
    layouts=None,
    sizes=None,
    seeds=None,
    workers: int = 2,
    progress: bool = True,
    out=None,
    scheduler=None,
    resume: bool = True,
) -> ConvergenceResult:
    """Run a convergence study over methods × layouts × sizes × seeds.

    Each (method, layout, N, seed) is one task (:func:`run_case`) that builds its cloud
    from its seed where it runs, so the table does not depend on where or in which
    order the cases ran: it equals the serial one row for row (rows sorted by quantity,
    function, method, layout, N, seed; only ``seconds`` is a measurement).

    Parameters
    ----------
    study : str or Study
        A key of ``STUDIES`` (``"fem1d"``, ``"poisson1d"``, ``"fem2d"``,
        ``"graddiv"``, ``"laplacians2d"``, ``"maxent1d"``, ``"maxent2d"``) or a
        :class:`Study`.
    methods, layouts, sizes, seeds : sequence, optional
        Override the study's defaults.
    workers : int
        With ``scheduler=None``: cases run concurrently in this many threads (the Rust
        core releases the GIL and is itself parallel, so 2 suffices on a 2-core machine).
    progress : bool
        A progress bar on stderr (and the dashboard address of a local cluster).
    out : path, optional
        Folder to write ``<study>.csv``, ``<study>.json``, ``<study>_exponents.md``
        and ``<study>.png``; every finished case is also written, as it completes, to
        ``out/cases/<key>.json`` (key: study, method, layout, N, seed and options).
    scheduler : None, str or distributed.Client
        ``None``: threads in this process. ``"local"`` / ``"local:N"``: a Dask
        ``LocalCluster`` of N worker processes for this run. ``"tcp://host:port"``: a
        running Dask scheduler. A ``distributed.Client``: its cluster. See
        :mod:`partdiff.distributed` (needs the ``distributed`` extra).
    resume : bool
        With ``out``: load the cases already in ``out/cases`` and run only the others
        (cases recorded with an error run again). False runs every case.

    Returns
    -------
    ConvergenceResult
        A case that raised gives rows with NaN errors and its message in the ``error``
        column (logged as a warning); the other cases are unaffected.
    """
    from .distributed import CaseStore, Task, parse_scheduler, run_tasks

    study = _resolve_study(study, methods, layouts, sizes, seeds)
    parse_scheduler(scheduler)  # a bad scheduler fails before any work
    cases = [
        (m, lay, n, s)
        for n in sorted(study.sizes)
        for m in study.methods
        for lay in study.layouts
        for s in study.seeds
    ]
    store = CaseStore(os.path.join(out, "cases")) if out is not None else None
    rows: list[dict] = []
    tasks, loaded = [], 0
    for case in cases:
        key = _case_key(study, *case)
        rec = store.load(key) if store is not None and resume else None
        if (
            rec is not None
            and not rec.get("error")
            and rec.get("definition") == case_definition(study, *case)
        ):
            rows.extend(rec["rows"])
            loaded += 1
            continue
        m, lay, n, s = case
        tasks.append(Task(key, run_case, (study, *case), label=f"{m} {lay} N={n} seed={s}"))
    by_key = {t.key: t for t in tasks}
    failures = []

    def on_done(task, outcome):
        case = by_key[task.key].args[1:]
        if outcome["error"] is None:
            case_rows = outcome["value"]
        else:
            seconds = (outcome["run"] or {}).get("seconds")
            case_rows = _error_rows(study, *case, outcome["error"], seconds)
            failures.append((task.label, outcome["error"]))
        rows.extend(case_rows)
        if store is not None:
            store.save(
                task.key,
                {
                    "definition": case_definition(study, *case),
                    "rows": case_rows,
                    "error": outcome["error"],
                    "traceback": outcome["traceback"],
                    "run": outcome["run"],
                    "provenance": provenance([case[3]]),
                },
            )

    run_tasks(
        tasks, on_done, scheduler=scheduler, workers=workers, progress=progress, desc=study.name
    )
    if failures:
        logger.warning(
            "%d of %d case(s) of %s raised (rows with NaN errors and the message in the "
            "'error' column); first: %s: %s",
            len(failures),
            len(cases),
            study.name,
            *failures[0],
        )
    res = ConvergenceResult(study, rows)
    res.cases = {
        "total": len(cases),
        "loaded": loaded,
        "computed": len(tasks),
        "failed": len(failures),
    }
    if out is not None:
        res.paths = save(res, out)
    return res


# -- one case as a sweepable function ---------------------------------------------------


def convergence_case(study: str, method: str, layout: str, n: int, seed: int = 0) -> list[dict]:
    """One case of a convergence study, named by plain values (for :func:`partdiff.sweep`).

    Parameters
    ----------
    study : str
        A key of ``STUDIES``.
    method, layout : str
        A method of that study's quantity and a layout (``regular``, ``perturbed``,
        ``random``).
    n, seed : int
        Interior particles (>= 2) and seed (>= 0).

    Returns
    -------
    list of dict
        The case's rows, as :func:`run_case` gives them.
    """
    st = check_convergence_case(study, method, layout, n, seed)
    return run_case(st, method, layout, n, seed)


def check_convergence_case(study, method, layout, n, seed=0) -> Study:
    """Validate the parameters of :func:`convergence_case`; returns the study."""
    return _resolve_study(study, methods=[method], layouts=[layout], sizes=[n], seeds=[seed])


def case_summary(rows: list[dict]) -> dict:
    """The rows of one case as flat columns ``<quantity>.<function>.<metric>`` (and ``.failed``)."""
    out = {}
    for r in rows:
        for col in (*METRICS, "failed"):
            out[f"{r['quantity']}.{r['function']}.{col}"] = r[col]
    return out


def save(res: ConvergenceResult, out) -> dict:
    """Write a result's CSV, JSON, exponent tables and figure(s) into folder ``out``."""
    os.makedirs(out, exist_ok=True)
    name = res.study.name
    paths = {
        "csv": os.path.join(out, f"{name}.csv"),
        "json": os.path.join(out, f"{name}.json"),
        "exponents": os.path.join(out, f"{name}_exponents.md"),
    }
    res.to_csv(paths["csv"])
    res.to_json(paths["json"])
    md = []
    for metric in METRICS:
        md.append(f"## {metric}\n\n{res.exponent_table(metric)}\n")
    atomic_write(paths["exponents"], lambda f: f.write("\n".join(md)))
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    quantities = sorted({r["quantity"] for r in res.table})
    metrics = ("L1",) if res.study.quantity == "graddiv" else ("L2_all", "med")
    for q in quantities:
        for metric in metrics:
            fig = res.plot(metric=metric, quantity=q)
            suffix = (f"_{q}" if len(quantities) > 1 else "") + (
                "" if metric in ("L2_all", "L1") else f"_{metric}"
            )
            p = os.path.join(out, f"{name}{suffix}.png")
            fig.savefig(p + ".tmp.png", dpi=120, bbox_inches="tight")
            os.replace(p + ".tmp.png", p)
            plt.close(fig)
            paths[f"png{suffix}"] = p
    return paths
