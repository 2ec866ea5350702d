"""Run one fuzz case through the public API and judge it.

:func:`run_case` returns the outcome (``"ok"`` or ``"error:<Class>"``) when the result
is valid or the failure is an allowed, well-formed error; it raises :class:`Invalid`
when a result is wrong (an oracle disagrees) or an error is of the wrong class, has a
message that names no argument or index, or claims something false (points called
collinear or duplicate that are not). Crashes and hangs are detected by the caller,
which runs the cases in a worker process (``tests/fuzz/worker.py``).

Validity checks: the exact ``sanity_check`` and, for small inputs, the exact-rational
Delaunay oracle; Voronoi areas summing to the box (period) area to 1e-12 and every
cell closed (``sum_b A_ab u_ab + wall = 0``), face lengths against the clipping oracle
for small inputs; kd-tree results against ``math.hypot`` brute force; operators finite,
of the right shape, and annihilating constants where the method does.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np

from .oracles import check_delaunay, knn_oracle, voronoi_oracle

#: an error message must name one of these (an argument, or an offending index)
NAMES = re.compile(
    r"points|\bbox\b|box value|\bh\b|\beta\b|\bk\b|k=|leafsize|\br\b|r\[|\bx\b|\bxi\b|"
    r"boundary|closure|duplicates|method|workers|period|margin|kernel|values|"
    r"(point|node|triangle|cell|edge|particle)(s|\(s\))? \[?\d"
)

#: operators assembled with rows that sum to zero (constants are annihilated up to the
#: round-off of the row's own entries); the div∘grad products are left out (their rows
#: cancel between factors: the factors are checked as gradients and divergences)
ZERO_ROW_SUM = {("laplacian", m) for m in ("fem-lumped", "fem-full", "covolume", "sph")} | {
    ("gradient", "voronoi"),
    ("gradient", "fem"),
    ("divergence", "voronoi"),
    ("divergence", "sph"),
}


#: a distance below 2^-1022 is subnormal: its relative precision is lost, and two
#: correct roundings (the tree maps its frame distance back, the oracle rounds
#: ``math.hypot``) may differ by an ulp of the subnormal grid, 2^-1074
SUBNORMAL_ULPS = 2.0 * 2.0**-1074


class Invalid(AssertionError):
    """A wrong result, or a failure that is not an allowed, clear error."""


def _require(cond, msg):
    if not cond:
        raise Invalid(msg)


def _as_array(points):
    """The points as float64, or None when they are not real numbers."""
    try:
        a = np.asarray(points)
        if a.dtype.kind not in "biuf":
            return None
        return a.astype(np.float64)
    except (TypeError, ValueError):
        return None


def _check_error(case, exc):
    """Judge an exception raised by the API; return the outcome name."""
    import partdiff as pdf

    name = type(exc).__name__
    msg = str(exc)
    allowed = (ValueError, TypeError, pdf.GeometryError, pdf.ConvergenceError, MemoryError)
    _require(isinstance(exc, allowed), f"disallowed exception {name}: {msg}")
    if isinstance(exc, MemoryError):
        _require("k=" in msg or "allocate" in msg, f"MemoryError without a reason: {msg}")
        return f"error:{name}"
    _require(NAMES.search(msg) is not None, f"{name} names no argument or index: {msg!r}")
    p = _as_array(case["points"])
    if isinstance(exc, pdf.GeometryError) and p is not None and p.ndim == 2:
        m = re.search(r"points (\d+) and (\d+) are duplicates", msg)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            _require(a != b and (p[a] == p[b]).all(), f"false duplicate claim: {msg}")
        elif "collinear" in msg:
            q = [(Fraction(float(x)), Fraction(float(y))) for x, y in p]
            d = [x for x in q if x != q[0]]
            if d:
                a, b = q[0], d[0]
                _require(
                    all((b[0] - a[0]) * (c[1] - a[1]) == (b[1] - a[1]) * (c[0] - a[0]) for c in q),
                    f"false collinear claim: {msg}",
                )
    return f"error:{name}"


def _check_delaunay(case, tri):
    try:
        tri.sanity_check()
    except Exception as exc:
        raise Invalid(f"sanity_check: {type(exc).__name__}: {exc}") from exc
    pts = np.asarray(tri.points)
    if len(pts) <= 80:
        check_delaunay(pts, tri.simplices)


def _check_voronoi(case, vor, periodic):
    box = vor.box
    _require(np.isfinite(vor.areas).all() and (vor.areas >= 0).all(), "bad cell areas")
    _require(np.isfinite(vor.face_lengths).all() and (vor.face_lengths >= 0).all(), "bad faces")
    # the sums in units of a power of two of the box's size: near 1e154 every cell area
    # is representable while the box's area and the sum of the cells' overflow
    unit = 2.0 ** math.frexp(max(abs(float(x)) for x in box))[1]
    w, hgt = (box[2] - box[0]) / unit, (box[3] - box[1]) / unit
    area_u = w * hgt
    total = float((vor.areas / unit / unit).sum())
    _require(
        abs(total - area_u) <= 1e-12 * area_u,
        f"sum V_a = {total!r} != box area {area_u!r} (in units of {unit!r}^2)",
    )
    # closure of every cell: sum_b A_ab u_ab + wall = 0
    n = vor.n
    s = np.zeros((n, 2))
    e = vor.edges
    w = vor.face_lengths[:, None] * vor.unit_vectors
    np.add.at(s, e[:, 0], w)
    np.add.at(s, e[:, 1], -w)
    s += vor.wall_vectors
    scale = math.sqrt(area_u) * unit
    # periodic: both cells of a face agree to 1e-9 (else the dual refuses), a few faces
    tol = (1e-8 if periodic else 1e-9) * scale
    _require(np.abs(s).max(initial=0.0) <= tol, f"cells not closed: {np.abs(s).max()}")
    if not periodic and n <= 20:
        areas, faces = voronoi_oracle(vor.points, box, exact_arith=True)
        err = np.abs(vor.areas / unit - areas / unit).max() / unit
        tol = 1e-8 * area_u + 1e-12 * np.abs(areas / unit).max() / unit
        _require(err <= tol, f"areas vs clipping: {err} (in units of {unit!r}^2)")
        idx = {(int(a), int(b)): k for k, (a, b) in enumerate(e)}
        for key, length in faces.items():
            if length > 1e-9 * scale:
                _require(key in idx, f"face {key} ({length}) missing from the edges")
        for (a, b), k in idx.items():
            ref = faces.get((a, b), 0.0)
            _require(
                abs(vor.face_lengths[k] - ref) <= 1e-8 * max(ref, scale * 1e-4),
                f"face {a}-{b}: {vor.face_lengths[k]!r} vs clipping {ref!r}",
            )


def _kdtree_queries(case, tree):
    """The API calls of a kd-tree case: ``(data, queries, (d, i), (indptr, idx))``."""
    q = np.atleast_2d(np.asarray(case["opts"]["queries"], dtype=np.float64))
    knn = tree.query(q, k=case["opts"]["k"])
    ball = tree.query_radius(q, case["opts"]["r"])
    return np.asarray(tree.data), q, knn, ball


def _check_kdtree(case, results):
    data, q, (d, i), (indptr, idx) = results
    k = case["opts"]["k"]
    d, i = np.atleast_2d(d), np.atleast_2d(i)
    if k == 1:
        d, i = d.reshape(-1, 1), i.reshape(-1, 1)
    n = len(data)
    kk = min(k, n)
    for row in range(len(q)):
        dd, ii = knn_oracle(data, q[row], kk)
        got = i[row, :kk]
        _require((i[row, kk:] == n).all() and np.isinf(d[row, kk:]).all(), "bad padding")
        if kk == 0:  # an empty tree: padding only
            continue
        _require(len(set(got.tolist())) == kk, "repeated neighbour")
        mine = [math.hypot(*(q[row] - data[j])) for j in got]
        _require(
            np.allclose(d[row, :kk], mine, rtol=4e-16 * 8, atol=SUBNORMAL_ULPS),
            f"distances {d[row, :kk]} vs hypot {mine}",
        )
        _require(np.all(np.diff(d[row, :kk]) >= 0), "not sorted")
        # the same set up to ties within rounding of the k-th distance
        kth = dd[-1]
        band = 1e-14 * kth
        must = {j for j, x in zip(ii, dd, strict=True) if x < kth - band}
        _require(must <= set(got.tolist()), f"missing neighbours {must - set(got.tolist())}")
        _require(max(mine) <= kth + band, f"k-th distance {max(mine)} > brute force {kth}")
    r = case["opts"]["r"]
    for row in range(len(q)):
        got = set(idx[indptr[row] : indptr[row + 1]].tolist())
        dist = [math.hypot(*(q[row] - p)) for p in data]
        inside = {j for j, x in enumerate(dist) if x <= r * (1 - 1e-14)}
        outside = {j for j, x in enumerate(dist) if x > r * (1 + 1e-14)}
        _require(inside <= got and not (got & outside), f"radius query row {row}")


def _check_local_h(case, h, data):
    k = case["opts"]["k"]
    for a in range(len(data)):
        dd, _ = knn_oracle(data, data[a], k + 1)
        _require(
            abs(h[a] - dd[k]) <= max(1e-14 * dd[k], SUBNORMAL_ULPS),
            f"local_h[{a}] = {h[a]} vs {dd[k]}",
        )


def _check_op(case, out, n):
    import scipy.sparse as sp

    mats = list(out) if isinstance(out, tuple) else [out]
    boundary = case["opts"].get("boundary")
    rows = np.ones(n, dtype=bool) if boundary is None else ~np.asarray(boundary)
    # the operator's natural scale, 1/h (gradients) or 1/h^2 (Laplacians), h the mean
    # spacing: entries that cancel to round-off (few periodic points, symmetric
    # configurations) are judged against it rather than against their own noise
    pts = np.asarray(case["points"], dtype=np.float64).reshape(n, -1)
    box = case["opts"].get("box")
    # side lengths multiplied and divided in logarithms: at scales near 1e200 their
    # product overflows although h itself is representable
    if box is not None:
        sides = [float(box[2]) - float(box[0]), float(box[3]) - float(box[1])]
    else:
        sides = [max(float(s), 1e-300) for s in np.ptp(pts, axis=0)]
    logh = (sum(math.log(s) for s in sides) - math.log(n)) / len(sides)
    h = math.exp(min(max(logh, -700.0), 700.0))
    floor = 1e-6 / h / h if case["op"] == "laplacian" else 1e-6 / h
    for m in mats:
        _require(m.shape == (n, n), f"operator shape {m.shape}, expected ({n}, {n})")
        if sp.issparse(m):
            _require(np.isfinite(m.data).all(), "non-finite operator entries")
            absrow = abs(m) @ np.ones(n)
        else:
            absrow = None
        one = np.asarray(m @ np.ones(n), dtype=np.float64)
        _require(np.isfinite(one).all(), "non-finite operator applied to a constant")
        if (case["op"], case["method"]) in ZERO_ROW_SUM and absrow is not None:
            bad = np.abs(one[rows]) > 1e-8 * np.maximum(absrow[rows], floor)
            _require(not bad.any(), f"constants not annihilated at rows {np.flatnonzero(bad)[:5]}")


def _call(case: dict):
    """The public API call of ``case``: its result (a tuple kind, object)."""
    import partdiff as pdf

    kind, opts, pts = case["kind"], case["opts"], case["points"]
    if kind == "delaunay":
        return pdf.Delaunay(pts, duplicates=opts["duplicates"])
    if kind in ("voronoi-box", "voronoi-periodic"):
        periodic = kind == "voronoi-periodic"
        return pdf.Voronoi(pts, closure="periodic" if periodic else "box", box=opts["box"])
    if kind == "kdtree":
        return pdf.KDTree(pts, leafsize=opts["leafsize"])
    if kind == "local_h":
        return pdf.local_h(pts, k=opts["k"])
    build = {"laplacian": pdf.laplacian, "gradient": pdf.gradient, "divergence": pdf.divergence}
    kw = dict(opts)
    if "boundary" in kw and case["op"] != "laplacian":
        kw.pop("boundary")
    return build[case["op"]](pts, case["method"], **kw)


def run_case(case: dict) -> str:
    """Execute ``case`` through the public API; return the outcome or raise Invalid.

    Only the exceptions of the API call itself are judged as errors; the checks that
    follow run outside that ``try``, so a failing check (or a bug of the checker) is a
    find of its own and never passes for an allowed error of the library.
    """
    kind, pts = case["kind"], case["points"]
    try:
        out = _call(case)
        if kind == "kdtree":  # the queries are API calls too: their errors are judged
            out = _kdtree_queries(case, out)
    except Exception as exc:  # noqa: BLE001 - every exception of the API is judged
        return _check_error(case, exc)
    if kind == "delaunay":
        _check_delaunay(case, out)
    elif kind in ("voronoi-box", "voronoi-periodic"):
        _check_voronoi(case, out, kind == "voronoi-periodic")
    elif kind == "kdtree":
        _check_kdtree(case, out)
    elif kind == "local_h":
        _check_local_h(case, out, np.asarray(pts, dtype=np.float64).reshape(len(out), -1))
    elif kind == "op":
        _check_op(case, out, len(np.asarray(pts)))
    return "ok"
