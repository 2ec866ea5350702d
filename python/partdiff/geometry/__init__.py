"""The geometry every discretisation stands on: kd-tree neighbour search, the
Bowyer–Watson Delaunay triangulation and its Voronoi dual (mirrors the Rust
``geometry`` module)."""

from __future__ import annotations

from .delaunay import Delaunay
from .kdtree import KDTree, local_h
from .voronoi import Voronoi

__all__ = ["Delaunay", "KDTree", "Voronoi", "local_h"]
