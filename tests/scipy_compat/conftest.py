"""Run SciPy's own kd-tree, Delaunay and Voronoi tests against partdiff.

The vendored test modules (``test_scipy_kdtree.py``, ``test_scipy_qhull.py``, unchanged
copies of SciPy's) import ``KDTree``, ``cKDTree``, ``Delaunay`` and ``Voronoi`` from
``scipy.spatial``. While each module is imported, those names (and
``scipy.spatial._qhull.Delaunay`` / ``.Voronoi``) are swapped for the adapter classes
below; afterwards scipy is restored, so no other test sees the swap. ``qhull`` in the
Delaunay/Voronoi module becomes a namespace holding the adapters.

The adapters only map scipy's constructor signatures onto partdiff's:

* ``KDTree`` and ``cKDTree`` are partdiff's :class:`~partdiff.KDTree` under scipy's two
  names (the tests build their test-class names from ``__name__``);
* ``Delaunay(points, furthest_site, incremental, qhull_options)`` is partdiff's
  Delaunay with ``duplicates="merge"`` (Qhull keeps duplicates as coplanar points);
* ``Voronoi(points, ...)`` is partdiff's Voronoi with ``closure="unbounded"``;

and refuse the Qhull-only options (``furthest_site``, ``incremental``, ``qhull_options``)
with ``NotImplementedError``. Tests of what partdiff does not offer are deselected by
:data:`NOT_APPLICABLE`, one reason per group (docs/scipy-parity.md lists the same).
"""

from __future__ import annotations

import re
import types

import pytest
import scipy.spatial
import scipy.spatial._qhull

import partdiff
from partdiff.geometry.delaunay import Delaunay as _Delaunay
from partdiff.geometry.voronoi import Voronoi as _Voronoi

VENDORED = ("test_scipy_kdtree.py", "test_scipy_qhull.py")


class KDTree(partdiff.KDTree):
    """partdiff's KDTree under scipy's name ``KDTree``."""


class cKDTree(partdiff.KDTree):
    """partdiff's KDTree under scipy's name ``cKDTree``."""


# Qhull options that change nothing in a 2-D diagram partdiff computes exactly:
# Qbb (rescale the lifted coordinate), Qc (keep coplanar points), Qx / Q12 (merging
# heuristics of Qhull's floating-point hull).
NEUTRAL_OPTIONS = {"Qbb", "Qc", "Qx", "Q12"}


def _qhull_only(furthest_site, incremental, qhull_options):
    opts = set((qhull_options or "").split())
    if furthest_site or incremental or not opts <= NEUTRAL_OPTIONS:
        raise NotImplementedError(
            "partdiff has no furthest-site, incremental or Qhull-option modes "
            f"(options {sorted(opts - NEUTRAL_OPTIONS)})"
        )


class Delaunay(_Delaunay):
    """partdiff's Delaunay with scipy's signature (duplicates merged, as Qhull does)."""

    def __init__(self, points, furthest_site=False, incremental=False, qhull_options=None):
        _qhull_only(furthest_site, incremental, qhull_options)
        super().__init__(points, duplicates="merge")


class Voronoi(_Voronoi):
    """partdiff's unbounded Voronoi diagram with scipy's signature."""

    def __init__(self, points, furthest_site=False, incremental=False, qhull_options=None):
        _qhull_only(furthest_site, incremental, qhull_options)
        super().__init__(points, closure="unbounded")


QHULL = types.SimpleNamespace(
    Delaunay=Delaunay,
    Voronoi=Voronoi,
    tsearch=lambda tri, xi: tri.find_simplex(xi),
    ConvexHull=scipy.spatial._qhull.ConvexHull,
    HalfspaceIntersection=scipy.spatial._qhull.HalfspaceIntersection,
)

# (module, regex on the test id after "::", reason). Every group says why partdiff has
# no such feature or differs on purpose.
_KD, _QH = "kdtree", "qhull"
NOT_APPLICABLE = [
    # ---- test_scipy_kdtree.py
    (
        _KD,
        (r"^Test_rectangle::|^test_distance_(l2|l1|linf|vectorization)$"
        r"|^test_distance_matrix(_looping)?$"),
        ("tests scipy's own helpers (Rectangle, minkowski_distance, distance_matrix), "
        "no kd-tree: they would run scipy, not partdiff"),
    ),
    (
        _KD,
        (r"^test_kdtree_comparisons$|^test_ckdtree_view$|^test_kdtree_tree_access$"
        r"|^test_kdtree_duplicated_inputs\["),
        ("node objects (tree, size, KDTree.node, cKDTreeNode): partdiff's tree is "
        "implicit (no node objects)"),
    ),
    (
        _KD,
        r"^test_kdtree_attributes$",
        ("partdiff's default leafsize is 16 (not 10) and data is a read-only copy "
        "(not the caller's array)"),
    ),
    (
        _KD,
        r"^Test_vectorization_KDTree::test_single_query$",
        ("a single query's index is a Python int (cKDTree's convention), not a numpy "
        "integer"),
    ),
    (
        _KD,
        r"^test_ckdtree_parallel\[",
        ("workers=-1 uses rayon's pool; partdiff never asks os.cpu_count (no "
        "NotImplementedError)"),
    ),
    (
        _KD,
        r"^test_kdtree_complex_data$|^test_kdtree_nan$|^test_nonfinite_inputs_gh_18223$",
        ("error wording: partdiff's input coercion raises ValueError('... non-finite "
        "coordinates ...') and rejects complex input through numpy's cast, not with "
        "scipy's messages"),
    ),
    (
        _KD,
        r"^Test_sorted_query_ball_point_c?KDTree::test_return_sorted_(None|True)$",
        ("1-D trees: an (M,) query array is M points on the line in partdiff, so a (1,) "
        "query returns a length-1 array of lists, not one list"),
    ),
    # ---- test_scipy_qhull.py
    (_QH, r"^Test_Qhull::", "Qhull internals (_Qhull object)"),
    (
        _QH,
        (r"^TestUtilities::test_(volume_area|random_volume_area"
        r"|incremental_volume_area_random_input)$|^TestConvexHull::"),
        ("ConvexHull: partdiff has no convex-hull class (Delaunay.hull / convex_hull "
        "give the 2-D hull)"),
    ),
    (_QH, r"^Test_HalfspaceIntersection::", "HalfspaceIntersection: not offered"),
    (
        _QH,
        (r"^TestUtilities::test_find_simplex$|^TestUtilities::test_convex_hull$"
        r"|^TestDelaunay::test_2d_square$"),
        ("Qhull's triangle (and hull edge) numbering and vertex order: partdiff's "
        "triangles are the same set, counter-clockwise, in its own order"),
    ),
    (
        _QH,
        r"^TestUtilities::test_more_barycentric_transforms$|^TestDelaunay::test_nd_simplex$",
        "Delaunay in 3 or more dimensions: partdiff triangulates in 2-D only",
    ),
    (
        _QH,
        (r"^TestDelaunay::test_joggle$|^TestDelaunay::test_furthest_site$"
        r"|^TestDelaunay::test_incremental\[|^TestVoronoi::test_incremental\["
        r"|^TestVoronoi::test_furthest_site(_flag)?$"),
        "Qhull modes: joggled input (QJ), furthest-site and incremental construction",
    ),
    (
        _QH,
        (r"^TestVoronoi::test_point_region_structure\[3-"
        r"|^TestVoronoi::test_ridges\[random-[3-8]d\]$"),
        "Voronoi in 3 or more dimensions: partdiff's diagram is 2-D",
    ),
    (
        _QH,
        r"^TestVoronoi::test_point_region_structure\[2-\d+-Qbb Qc Qz-1\]$",
        ("Qhull's Qz option adds a point at infinity with an empty region; partdiff's "
        "regions are exactly one per input point"),
    ),
    (
        _QH,
        r"^TestUtilities::test_degenerate_barycentric_transforms$",
        ("asserts Qhull's count of NaN transforms (< 23): the exact Delaunay of this "
        "point set has 31 slivers (reciprocal condition <= 14 eps, the next triangle "
        "at 2e13 eps) that Qhull partly merges away; tests/test_parity.py runs the "
        "test's other checks on the same points"),
    ),
    (
        _QH,
        r"^TestVoronoi::test_ridges\[pathological-2\]$",
        ("partdiff's exact Delaunay keeps the eps-thin triangle (0, 3, 6) that Qhull "
        "merges away; its Voronoi vertex lies at y = -4.5e15, where the test's 1e-6 "
        "nudge is below the float resolution (the ridge itself is exact)"),
    ),
    (
        _QH,
        r"^TestVoronoi::test_simple$",
        ("compares Qhull's vertex numbering and the starting vertex of each region; "
        "partdiff's vertices are the same set (tests/test_parity.py checks them), "
        "numbered by triangle"),
    ),
    (
        _QH,
        r"^test_gh_20623\[|^test_gh_21286$",
        ("error wording/type for malformed input: partdiff raises ValueError('... shape "
        "(n, d) ...') where scipy says 'dimensions' or raises IndexError"),
    ),
]


def pytest_configure(config):
    config.addinivalue_line("markers", "fail_slow(seconds): SciPy's per-test time budget")


class _SwappedModule(pytest.Module):
    """A vendored SciPy test module imported with partdiff's classes in scipy's place."""

    def _getobj(self):
        saved = {}
        targets = [
            (scipy.spatial, "KDTree", KDTree),
            (scipy.spatial, "cKDTree", cKDTree),
            (scipy.spatial, "Delaunay", Delaunay),
            (scipy.spatial, "Voronoi", Voronoi),
            (scipy.spatial._qhull, "Delaunay", Delaunay),
            (scipy.spatial._qhull, "Voronoi", Voronoi),
        ]
        for mod, name, new in targets:
            saved[(mod, name)] = getattr(mod, name)
            setattr(mod, name, new)
        try:
            module = super()._getobj()
        finally:
            for (mod, name), old in saved.items():
                setattr(mod, name, old)
        if hasattr(module, "qhull"):
            module.qhull = QHULL
        return module


def pytest_pycollect_makemodule(module_path, parent):
    if module_path.name in VENDORED:
        return _SwappedModule.from_parent(parent, path=module_path)
    return None


def _reason(item) -> str | None:
    mod = item.path.name.removeprefix("test_scipy_").removesuffix(".py")
    local = item.nodeid.split("::", 1)[1]
    for m, pattern, reason in NOT_APPLICABLE:
        if m == mod and re.search(pattern, local):
            return reason
    return None


def pytest_collection_modifyitems(config, items):
    keep, dropped = [], []
    for item in items:
        if item.path.name in VENDORED and _reason(item) is not None:
            dropped.append(item)
        else:
            keep.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep
