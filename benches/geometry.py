"""Geometry and operator benchmarks: partdiff vs scipy / NumPy in the same process.

Run from a release install (``pip install .``)::

    python benches/geometry.py                 # 1e4, 1e5, 1e6 points
    python benches/geometry.py --sizes 1e6,4e6 --parts kdtree,delaunay

The logic lives in ``partdiff.bench`` so that ``partdiff bench`` runs the same code.
"""

from partdiff.bench import _cli

if __name__ == "__main__":
    raise SystemExit(_cli())
