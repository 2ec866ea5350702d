"""Run the numpydoc examples of every public module as doctests (against the installed package)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "partdiff",
    "partdiff.operators",
    "partdiff.geometry.kdtree",
    "partdiff.geometry.delaunay",
    "partdiff.geometry.voronoi",
    "partdiff.operators.voronoi",
    "partdiff.operators.fem",
    "partdiff.operators.sph",
    "partdiff.operators.maxent",
    "partdiff.layouts",
    "partdiff.diagnostics",
    "partdiff.convergence",
    "partdiff.particles",
    "partdiff.io",
    "partdiff.sim",
    "partdiff.sim.scenarios",
    "partdiff.sim.validation",
    "partdiff.sim.sweep",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert res.failed == 0, f"{res.failed} doctest(s) failed in {name}"
