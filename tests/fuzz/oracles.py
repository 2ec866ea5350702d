"""Independent oracles for the robustness tests and the fuzz driver.

Nothing here calls partdiff: exact rational arithmetic (``fractions.Fraction``) for
the predicates, Voronoi cells by clipping the box with the bisector half-plane of every
other point (not only the Delaunay neighbours), brute-force nearest neighbours with
``math.hypot`` distances (overflow- and underflow-free), and a NumPy cotangent FEM
assembly with exact triangle areas.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np


def exact(p):
    """A point as a pair of Fractions (every finite double is a rational)."""
    return (Fraction(float(p[0])), Fraction(float(p[1])))


def orient(a, b, c):
    """Exact ``(b - a) x (c - a)`` of Fraction points."""
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def incircle(a, b, c, d):
    """Exact in-circle determinant (> 0: ``d`` strictly inside the circle of CCW abc)."""
    rows = []
    for p in (a, b, c):
        dx, dy = p[0] - d[0], p[1] - d[1]
        rows.append((dx, dy, dx * dx + dy * dy))
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = rows
    return a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)


def check_delaunay(points, simplices):
    """Assert that ``simplices`` is a Delaunay triangulation of ``points``, exactly:
    every triangle counter-clockwise; every edge in one triangle each way at most, the
    edges in a single triangle forming the boundary of the exact convex hull, and the
    areas summing to the hull's (so the triangles tile the hull); every interior edge
    locally Delaunay (the opposite vertex not strictly inside the circumcircle), which on
    a triangulation is equivalent to the empty-circle property (Delaunay's lemma).
    ``O(triangles)`` exact predicates."""
    pts = [exact(p) for p in points]
    total = Fraction(0)
    directed = {}
    for t in simplices:
        v = [int(i) for i in t]
        o = orient(pts[v[0]], pts[v[1]], pts[v[2]])
        assert o > 0, f"triangle {v} is not counter-clockwise"
        total += o
        for k in range(3):
            e = (v[(k + 1) % 3], v[(k + 2) % 3])
            assert e not in directed, f"edge {e} in two triangles the same way"
            directed[e] = v[k]
    boundary = []
    for (a, b), c in directed.items():
        d = directed.get((b, a))
        if d is None:
            boundary.append((a, b))
        elif a < b:
            assert incircle(pts[a], pts[b], pts[c], pts[d]) <= 0, f"edge {a}-{b} not Delaunay"
    hull = convex_hull(pts)
    area2 = sum(orient(hull[0], hull[i], hull[i + 1]) for i in range(1, len(hull) - 1))
    assert total == area2, "triangles do not tile the convex hull"
    # every boundary edge lies on the hull boundary
    for a, b in boundary:
        assert all(orient(pts[a], pts[b], q) >= 0 for q in hull), f"edge {a}-{b} not on hull"


def convex_hull(pts):
    """Exact convex hull (monotone chain) of Fraction points, CCW, no collinear points."""
    p = sorted(set(pts))
    if len(p) < 3:
        return p

    def half(seq):
        h = []
        for q in seq:
            while len(h) >= 2 and orient(h[-2], h[-1], q) <= 0:
                h.pop()
            h.append(q)
        return h

    lower, upper = half(p), half(reversed(p))
    return lower[:-1] + upper[:-1]


def clip_cell(points, a, box, exact_arith=True, relative=False):
    """Voronoi cell of ``points[a]`` in ``box`` as ``(polygon, tags)``: the box clipped
    by ``{x: |x - p_a| <= |x - p_b|}`` for every other ``b``; ``tags[i]`` is the ``b``
    whose bisector made edge ``i`` (``-1`` for a wall); with ``relative`` the polygon
    is returned in coordinates relative to ``points[a]``."""
    # coordinates relative to p_a (in float mode this keeps the precision of a cloud far
    # from the origin; the polygon is translated back at the end)
    conv = Fraction if exact_arith else float
    pa = [conv(float(v)) for v in points[a]]
    x0, y0, x1, y1 = (conv(float(v)) for v in box)
    x0, x1, y0, y1 = x0 - pa[0], x1 - pa[0], y0 - pa[1], y1 - pa[1]
    poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    tags = [-1, -1, -1, -1]
    for b in range(len(points)):
        pb = [conv(float(v)) for v in points[b]]
        if b == a or pb == pa:
            continue
        d = (pb[0] - pa[0], pb[1] - pa[1])
        h = (d[0] * d[0] + d[1] * d[1]) / 2
        s = [p[0] * d[0] + p[1] * d[1] - h for p in poly]
        if all(v <= 0 for v in s):
            continue
        npoly, ntags = [], []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            p, q, sp_, sq = poly[i], poly[j], s[i], s[j]
            if sp_ <= 0:
                npoly.append(p)
                ntags.append(b if (sp_ == 0 and sq > 0) else tags[i])
                if sp_ < 0 < sq:
                    t = sp_ / (sp_ - sq)
                    npoly.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
                    ntags.append(b)
            elif sq < 0:
                t = sp_ / (sp_ - sq)
                npoly.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
                ntags.append(tags[i])
        poly, tags = npoly, ntags
        if not poly:
            break
    if relative:
        return poly, tags
    return [(x + pa[0], y + pa[1]) for x, y in poly], tags


def polygon_area(poly):
    s = 0
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        s += p[0] * q[1] - p[1] * q[0]
    return s / 2


def voronoi_oracle(points, box, exact_arith=True):
    """``(areas, faces)``: cell areas and ``{(a, b): face length}`` (``a < b``, positive
    lengths only) of the box-clipped Voronoi diagram, by clipping every cell."""
    areas = np.zeros(len(points))
    faces = {}
    for a in range(len(points)):
        poly, tags = clip_cell(points, a, box, exact_arith, relative=True)
        areas[a] = float(polygon_area(poly)) if poly else 0.0
        for i, t in enumerate(tags):
            if t < 0:
                continue
            p, q = poly[i], poly[(i + 1) % len(poly)]
            length = math.hypot(float(q[0] - p[0]), float(q[1] - p[1]))
            key = (min(a, t), max(a, t))
            if length > 0:
                # each face is seen from both cells: keep the larger (they agree exactly)
                faces[key] = max(faces.get(key, 0.0), length)
    return areas, faces


def knn_oracle(data, q, k):
    """Brute-force ``k`` nearest of ``q`` by ``math.hypot`` (no overflow, no underflow):
    ``(distances, indices)``, nearest first, ties by index."""
    d = [math.hypot(*(float(x) - float(y) for x, y in zip(q, p, strict=True))) for p in data]
    order = sorted(range(len(data)), key=lambda i: (d[i], i))[:k]
    return [d[i] for i in order], order


def fem_lumped_oracle(points, simplices):
    """Dense lumped FEM Laplacian ``m0^-1 Lambda`` of a triangulation, cotangents and
    areas from exact rational arithmetic (then rounded once)."""
    n = len(points)
    pts = [exact(p) for p in points]
    lam = [[Fraction(0)] * n for _ in range(n)]
    m0 = [Fraction(0)] * n
    for t in simplices:
        v = [int(i) for i in t]
        area2 = orient(pts[v[0]], pts[v[1]], pts[v[2]])
        for k in range(3):
            i, j = v[(k + 1) % 3], v[(k + 2) % 3]
            u = (pts[i][0] - pts[v[k]][0], pts[i][1] - pts[v[k]][1])
            w = (pts[j][0] - pts[v[k]][0], pts[j][1] - pts[v[k]][1])
            cot = (u[0] * w[0] + u[1] * w[1]) / area2
            lam[i][j] += cot / 2
            lam[j][i] += cot / 2
            lam[i][i] -= cot / 2
            lam[j][j] -= cot / 2
            m0[v[k]] += area2 / 6
    return np.array([[float(lam[a][b] / m0[a]) for b in range(n)] for a in range(n)])
