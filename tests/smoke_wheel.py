"""Smoke test of an installed partdiff wheel (no source tree, no compiler needed).

Run as a script in a fresh environment where only the wheel is installed:
``python tests/smoke_wheel.py``. It checks that the extension loads, that the wheel is
the abi3 build, and that each geometry class and one operator give exact answers.
``.ci/run`` runs it in a fresh venv with the wheel it built; the file name keeps it out
of the default pytest collection (the source-tree tests cover the same code).
"""

from __future__ import annotations

import pickle

import numpy as np


def test_extension_loads_and_is_abi3():
    import partdiff
    from partdiff import _core

    name = _core.__file__
    # abi3 builds are named _core.abi3.so (Linux, macOS) or _core.pyd (Windows)
    assert name.endswith((".abi3.so", ".pyd")), name
    assert partdiff.KDTree is not None


def test_geometry_and_an_operator_are_exact():
    from partdiff import Delaunay, KDTree, Voronoi, laplacian

    g = np.linspace(0.0, 1.0, 11)
    pts = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    tree = KDTree(pts)
    d, i = tree.query([0.5, 0.5])
    assert (d, i) == (0.0, 60)
    assert sorted(tree.query_ball_point([0.5, 0.5], 0.1 + 1e-12)) == [49, 59, 60, 61, 71]
    tri = Delaunay(pts)
    assert tri.simplices.shape == (200, 3)
    vor = pickle.loads(pickle.dumps(Voronoi(pts)))
    assert abs(vor.areas.sum() - 1.0) < 1e-14
    # the FEM Laplacian of a linear field vanishes at interior nodes
    lap = laplacian(pts, method="fem-lumped")
    f = 2.0 * pts[:, 0] - 3.0 * pts[:, 1]
    inner = (pts > 0).all(1) & (pts < 1).all(1)
    assert np.abs((lap @ f)[inner]).max() < 1e-10


if __name__ == "__main__":
    test_extension_loads_and_is_abi3()
    test_geometry_and_an_operator_are_exact()
    print("smoke test of the installed wheel: 2 passed, 0 failed")
