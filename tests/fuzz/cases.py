"""Fuzz cases for the public geometry and operator API: a case is a plain dict (so that
it pickles to a worker process and prints as a reproducer), made from a seed by
:func:`random_case`, or from Hypothesis draws by the strategies of
``tests/test_fuzz_properties.py``, which reuse :func:`make_points` and
:func:`make_box`.

Kinds of call: ``delaunay``, ``voronoi-box``, ``voronoi-periodic``, ``kdtree``
(kNN + radius), ``local_h`` and ``op`` (``laplacian`` / ``gradient`` /
``divergence`` of any method).
"""

from __future__ import annotations

import math

import numpy as np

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
KINDS = ("delaunay", "voronoi-box", "voronoi-periodic", "kdtree", "local_h", "op")

LAYOUTS = (
    "uniform",
    "grid",
    "rotated-grid",
    "offset-grid",
    "collinear",
    "collinear-plus-one",
    "duplicates",
    "near-duplicates",
    "cluster",
    "walls",
    "ring",
    "tiny-offset",
)


def _pow10(x) -> float:
    """``10**x`` as a float: ``inf`` or ``0`` beyond the double range (Python's float
    power raises ``OverflowError`` there, and such values are fuzz inputs too)."""
    with np.errstate(over="ignore", under="ignore"):
        return float(np.power(10.0, float(x)))


def make_points(rng: np.random.Generator, layout: str, n: int) -> np.ndarray:
    """``n`` points (about) of one layout in about the unit square."""
    n = max(int(n), 1)
    if layout == "uniform":
        return rng.random((n, 2))
    if layout in ("grid", "rotated-grid", "offset-grid"):
        m = max(round(math.sqrt(n)), 1)
        g = (np.arange(m) + 0.5) / m
        x, y = np.meshgrid(g, g)
        p = np.column_stack([x.ravel(), y.ravel()])
        if layout == "rotated-grid":
            t = rng.choice([1e-12, 1e-9, 1e-6, 1e-3, 0.3, math.pi / 4, math.pi / 6, rng.random()])
            c, s = math.cos(t), math.sin(t)
            p = (p - 0.5) @ np.array([[c, -s], [s, c]]).T + 0.5
        if layout == "offset-grid":
            p = p * 10.0 ** rng.integers(-6, 1) + 10.0 ** rng.integers(0, 8)
        return p
    if layout == "collinear":
        t = rng.random(n)
        d = rng.normal(size=2)
        return np.outer(t, d) + rng.random(2)
    if layout == "collinear-plus-one":
        t = rng.random(max(n - 1, 2))
        p = np.column_stack([t, 0.3 + 0.4 * t])
        off = 10.0 ** rng.uniform(-320, -1)
        return np.vstack([p, [0.5, 0.5 + off]])
    if layout == "duplicates":
        p = rng.random((max(n // 2, 1), 2))
        return p[rng.integers(0, len(p), size=n)]
    if layout == "near-duplicates":
        p = rng.random((n, 2))
        k = rng.integers(0, n, size=max(n // 4, 1))
        j = rng.integers(0, n, size=len(k))
        p[k] = p[j]
        p[k, rng.integers(0, 2)] = np.nextafter(p[k, 0], rng.choice([-1.0, 2.0]))
        return p
    if layout == "cluster":
        c = rng.random(2)
        return c + 10.0 ** rng.uniform(-14, -1) * rng.random((n, 2))
    if layout == "walls":
        t = np.linspace(0.02, 0.98, max(n // 5, 2))
        eps = 10.0 ** rng.uniform(-17, -7, size=(4, len(t))) * rng.choice([-1, 1], (4, len(t)))
        w = np.concatenate(
            [
                np.column_stack([0.01 + eps[0], t]),
                np.column_stack([0.99 + eps[1], t]),
                np.column_stack([t, 0.01 + eps[2]]),
                np.column_stack([t, 0.99 + eps[3]]),
            ]
        )
        return np.vstack([w, 0.05 + 0.9 * rng.random((max(n - len(w), 1), 2))])
    if layout == "ring":
        t = 2 * math.pi * np.arange(n) / n
        return 0.5 + 0.4 * np.column_stack([np.cos(t), np.sin(t)])
    if layout == "tiny-offset":
        p = rng.random((n, 2))
        p[rng.integers(0, n)] = [0.0, 10.0 ** rng.uniform(-323, -40)]
        return p
    raise ValueError(layout)


def make_box(rng: np.random.Generator, points: np.ndarray, style: str):
    """A box for the points: tight, loose, degenerate or extreme."""
    finite = np.isfinite(points).all(axis=1) if points.ndim == 2 and points.shape[1] == 2 else None
    if finite is None or not finite.any():
        return (0.0, 0.0, 1.0, 1.0)
    p = points[finite]
    lo, hi = p.min(axis=0), p.max(axis=0)
    w = max(float((hi - lo).max()), 1e-300)
    if style == "tight":
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    if style == "loose":
        m = w * float(rng.uniform(0.01, 2))
        return (float(lo[0] - m), float(lo[1] - m), float(hi[0] + m), float(hi[1] + m))
    if style == "degenerate":
        return (float(lo[0]), float(lo[1]), float(lo[0]), float(hi[1]))
    if style == "inverted":
        return (float(hi[0]), float(hi[1]), float(lo[0]), float(lo[1]))
    if style == "extreme":
        big = 10.0 ** float(rng.uniform(100, 308))
        return (-big, -big, big, big)
    if style == "elongated":
        a = 10.0 ** float(rng.uniform(1, 8))
        return (0.0, 0.0, 1.0, 1.0 / a) if rng.random() < 0.5 else (0.0, 0.0, 1.0 / a, 1.0)
    if style == "unit":
        return (0.0, 0.0, 1.0, 1.0)
    raise ValueError(style)


BOX_STYLES = ("tight", "loose", "degenerate", "inverted", "extreme", "elongated", "unit")


def damage(rng: np.random.Generator, points: np.ndarray, how: str):
    """Invalid or awkward input: non-finite values, wrong shapes, wrong dtypes."""
    p = np.array(points, dtype=np.float64)
    if how == "none":
        return p
    if how == "nan":
        p[rng.integers(0, len(p)), rng.integers(0, 2)] = np.nan
        return p
    if how == "inf":
        p[rng.integers(0, len(p)), rng.integers(0, 2)] = rng.choice([np.inf, -np.inf])
        return p
    if how == "subnormal":
        p[rng.integers(0, len(p)), rng.integers(0, 2)] = 5e-324 * float(rng.integers(1, 1000))
        return p
    if how == "shape-3d":
        return np.column_stack([p, rng.random(len(p))])
    if how == "shape-flat":
        return p.ravel()
    if how == "shape-empty":
        return np.zeros((0, 2))
    if how == "complex":
        return p + 1j * rng.random(p.shape)
    if how == "object":
        o = p.astype(object)
        o[0, 0] = None
        return o
    if how == "string":
        return p.astype(str)
    if how == "int":
        # integer coordinates; beyond the int64 range the float-to-int cast is undefined
        # (NumPy warns), so the far points are clipped to it first
        big = float(2**62)
        return np.clip(np.nan_to_num(p * 1000, posinf=big, neginf=-big), -big, big).astype(
            np.int64
        )
    if how == "bool":
        return p > 0.5
    if how == "list":
        return p.tolist()
    raise ValueError(how)


DAMAGE = (
    ("none", 30),
    ("nan", 2),
    ("inf", 2),
    ("subnormal", 2),
    ("shape-3d", 1),
    ("shape-flat", 1),
    ("shape-empty", 1),
    ("complex", 1),
    ("object", 1),
    ("string", 1),
    ("int", 1),
    ("bool", 1),
    ("list", 1),
)


def _weighted(rng, items):
    names = [x for x, _ in items]
    w = np.array([x for _, x in items], dtype=float)
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def random_case(seed: int, max_n: int = 200) -> dict:
    """One random case from its seed (reproducible)."""
    rng = np.random.default_rng(seed)
    kind = KINDS[int(rng.integers(0, len(KINDS)))]
    layout = LAYOUTS[int(rng.integers(0, len(LAYOUTS)))]
    n = int(
        rng.choice([1, 2, 3, 4, 5, 8, 20, 60, max_n])
        if rng.random() < 0.5
        else rng.integers(1, max_n + 1)
    )
    pts = make_points(rng, layout, n)
    scale_exp = 0.0 if rng.random() < 0.5 else float(rng.uniform(-300, 300))
    shift = 0.0 if rng.random() < 0.8 else float(10.0 ** rng.uniform(-3, 12))
    pts = pts * 10.0**scale_exp + shift
    how = _weighted(rng, DAMAGE)
    case = {
        "seed": seed,
        "kind": kind,
        "layout": layout,
        "scale_exp": scale_exp,
        "shift": shift,
        "damage": how,
        "opts": {},
    }
    voronoi_op = kind == "op" and rng.random() < 0.5
    if kind in ("voronoi-box", "voronoi-periodic") or voronoi_op:
        style = BOX_STYLES[int(rng.integers(0, len(BOX_STYLES)))]
        if kind == "voronoi-periodic" and rng.random() < 0.6:
            style = "loose"
        box = make_box(rng, pts, style)
        if kind == "voronoi-periodic":
            # wrap into [x0, x1) x [y0, y1) as the periodic closure requires
            x0, y0, x1, y1 = box
            if x1 > x0 and y1 > y0 and np.isfinite(pts).all():
                pts = np.column_stack(
                    [x0 + np.mod(pts[:, 0] - x0, x1 - x0), y0 + np.mod(pts[:, 1] - y0, y1 - y0)]
                )
                pts = np.minimum(pts, np.nextafter([x1, y1], -np.inf))
        case["opts"]["box"] = box
    case["points"] = damage(rng, pts, how)
    if kind == "delaunay":
        case["opts"]["duplicates"] = "merge" if rng.random() < 0.4 else "raise"
    elif kind == "kdtree":
        case["opts"]["k"] = int(rng.choice([1, 2, 3, 7, 50, 10**6]))
        q = make_points(rng, "uniform", int(rng.integers(1, 20))) * 10.0**scale_exp + shift
        if rng.random() < 0.2:
            q[0] = q[0] * 10.0 ** float(rng.uniform(-300, 300))
        case["opts"]["queries"] = q
        case["opts"]["r"] = _pow10(scale_exp + rng.uniform(-3, 1)) * float(rng.choice([0, 1, 1, 1]))
        case["opts"]["leafsize"] = int(rng.choice([1, 2, 16, 10**6]))
    elif kind == "local_h":
        case["opts"]["k"] = int(rng.choice([1, 2, 6, 12]))
    elif kind == "op":
        which = str(rng.choice(["laplacian", "laplacian", "gradient", "divergence"]))
        pool = {"laplacian": LAPLACIANS, "gradient": GRADIENTS, "divergence": DIVERGENCES}[which]
        case["op"] = which
        case["method"] = str(pool[int(rng.integers(0, len(pool)))])
        if case["method"] in ("covolume", "voronoi-divgrad", "voronoi"):
            if rng.random() < 0.3:
                case["opts"]["closure"] = "periodic"
                case["opts"].setdefault("box", make_box(rng, pts, "loose"))
        else:
            case["opts"].pop("box", None)
        if case["method"].startswith("sph") or case["method"] == "sph":
            r = rng.random()
            if r < 0.2:
                case["opts"]["h"] = _pow10(rng.uniform(-310, 310))
            elif r < 0.35:
                case["opts"]["eta"] = _pow10(rng.uniform(-310, 310))
        if rng.random() < 0.3 and np.ndim(case["points"]) == 2 and len(case["points"]) > 0:
            m = len(case["points"])
            case["opts"]["boundary"] = rng.random(m) < 0.3
    return case


def describe(case: dict) -> str:
    """A one-line summary (the seed reproduces the case with :func:`random_case`)."""
    p = case["points"]
    shape = getattr(p, "shape", None) or (len(p),)
    extra = f" {case.get('op')}:{case.get('method')}" if case["kind"] == "op" else ""
    return (
        f"seed={case.get('seed')} kind={case['kind']}{extra} layout={case['layout']} "
        f"shape={shape} scale=1e{case['scale_exp']:.0f} shift={case['shift']:.3g} "
        f"damage={case['damage']} opts={ {k: v for k, v in case['opts'].items() if k not in ('queries', 'boundary')} }"
    )
