"""Figures: the Voronoi cells of the geometry picture, the pointwise error map and the
reference slopes, seed spread and coincident curves of the convergence plots."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import partdiff as pdf
from partdiff.convergence import METRICS, STUDIES, ConvergenceResult
from partdiff.figures import error_map, geometry
from partdiff.operators.maxent import left_out


def _shoelace(xy) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


# -- geometry picture -------------------------------------------------------------------


def test_geometry_fills_each_clipped_voronoi_cell_with_its_area(tmp_path):
    pts = np.random.default_rng(4).random((40, 2))
    r = geometry(pts, out=tmp_path / "g.png")
    assert (tmp_path / "g.png").stat().st_size > 1000 and r.path == str(tmp_path / "g.png")
    vor = pdf.Voronoi(pts, closure="box")
    (cells,) = [c for c in r.figure.axes[1].collections if c.get_gid() == "voronoi-cells"]
    paths = cells.get_paths()
    assert len(paths) == len(pts)  # one polygon per cell
    # each polygon is that cell clipped to the box: its area is V_a, and it holds its point
    for a, path in enumerate(paths):
        assert _shoelace(path.vertices) == pytest.approx(vor.areas[a], rel=1e-12, abs=1e-15)
        assert path.contains_point(pts[a])
    # the colours follow the areas: the array is V_a N, the face colours its colour map
    np.testing.assert_array_equal(cells.get_array(), vor.areas * len(pts))
    r.figure.canvas.draw()
    np.testing.assert_allclose(
        cells.get_facecolor(), cells.cmap(cells.norm(vor.areas * len(pts))), rtol=0, atol=1e-12
    )
    labels = [ax.get_ylabel() for ax in r.figure.axes]
    assert "cell area × N" in labels
    assert r.stats["n"] == 40 and r.stats["area_sum"] == pytest.approx(1.0, abs=1e-12)


def test_geometry_rejects_points_outside_the_box():
    with pytest.raises(ValueError):
        geometry(np.array([[0.1, 0.1], [0.5, 0.9], [1.5, 0.2]]))


# -- error map --------------------------------------------------------------------------


def _errors_by_hand(cloud, method):
    """|L f − ∇²f| of f = cos 2πx cos 2πy / (2π)² over the rows a study evaluates."""
    x, y = cloud.points[:, 0], cloud.points[:, 1]
    f = np.cos(2 * np.pi * x) * np.cos(2 * np.pi * y) / (2 * np.pi) ** 2
    exact = -2.0 * np.cos(2 * np.pi * x) * np.cos(2 * np.pi * y)
    maxent = method in ("lme", "sme", "sme-galerkin")
    opts = {"on_failure": "drop"} if maxent else {}
    L = pdf.laplacian(cloud.points, method=method, boundary=cloud.boundary, **opts)
    ev = cloud.interior.copy()
    if maxent:
        ev[left_out(L)] = False
    return np.abs(L @ f - exact), ev, exact


def test_error_map_statistics_equal_an_independent_computation(tmp_path):
    cloud = pdf.layout("random", 400, 2, seed=2)
    r = error_map(cloud, ("fem-lumped", "sme"), out=tmp_path / "em.png")
    assert (tmp_path / "em.png").stat().st_size > 1000
    every = []
    for m in ("fem-lumped", "sme"):
        err, ev, exact = _errors_by_hand(cloud, m)
        e = err[ev]
        every.append(e)
        s = r.stats[m]
        assert s["max"] == pytest.approx(e.max(), rel=1e-12)
        assert s["median"] == pytest.approx(np.median(e), rel=1e-12)
        assert s["p99"] == pytest.approx(np.quantile(e, 0.99), rel=1e-12)
        assert s["L2"] == pytest.approx(math.sqrt((e**2).sum() / (exact[ev] ** 2).sum()), rel=1e-12)
        assert s["evaluated"] == ev.sum()
        assert s["left_out"] == cloud.interior.sum() - ev.sum()
        np.testing.assert_allclose(r.errors[m][ev], e, rtol=1e-12, atol=0)
        assert np.isnan(r.errors[m][~ev]).all()
    assert r.stats["sme"]["left_out"] > 0  # this cloud has uncertified SME rows: marked
    # two panels on one logarithmic norm spanning every error
    panels = [
        c
        for ax in r.figure.axes
        for c in ax.collections
        if (c.get_gid() or "").startswith("error ")
    ]
    assert [c.get_gid() for c in panels] == ["error fem-lumped", "error sme"]
    assert panels[0].norm is panels[1].norm
    assert isinstance(panels[0].norm, matplotlib.colors.LogNorm)
    allerr = np.concatenate(every)
    assert panels[0].norm.vmin == allerr[allerr > 0].min()
    assert panels[0].norm.vmax == allerr.max()
    # the boundary ring is drawn grey, the statistics are in the titles
    ax0 = r.figure.axes[0]
    grey = [c for c in ax0.collections if c.get_label() == "not evaluated"]
    np.testing.assert_array_equal(grey[0].get_offsets(), cloud.points[cloud.boundary])
    np.testing.assert_allclose(grey[0].get_facecolor()[0][:3], [0.65] * 3)
    s = r.stats["fem-lumped"]
    assert f"max {s['max']:.2e}, p99 {s['p99']:.2e}, median {s['median']:.2e}" in ax0.get_title()


def test_error_map_of_plain_points_leaves_out_the_boundary_layer():
    pts = np.random.default_rng(0).random((300, 2))
    r = error_map(pts, ("covolume",), function="sin2d")
    _, info = pdf.laplacian(pts, method="covolume", return_info=True)
    assert r.stats["covolume"]["evaluated"] == info.evaluated.size
    np.testing.assert_array_equal(np.flatnonzero(np.isfinite(r.errors["covolume"])), info.evaluated)
    assert r.path is None


def test_error_map_rejects_bad_input():
    cloud = pdf.layout("random", 50, 2)
    with pytest.raises(ValueError, match="methods: unknown Laplacian 'nope'"):
        error_map(cloud, ("nope",))
    with pytest.raises(ValueError, match="repeated"):
        error_map(cloud, ("sme", "sme"))
    with pytest.raises(ValueError, match="boundary"):
        error_map(cloud, boundary=cloud.boundary)
    with pytest.raises(ValueError, match="2D test function"):
        error_map(cloud, function="sin1d")
    with pytest.raises(ValueError, match="2D cloud"):
        error_map(pdf.layout("random", 50, 1))


# -- convergence plots ------------------------------------------------------------------


def _row(method, layout, n, seed, value):
    return {
        "quantity": "laplacian",
        "function": "sin1d",
        "method": method,
        "dim": 1,
        "layout": layout,
        "N": n,
        "seed": seed,
        **dict.fromkeys(METRICS, value),
        "failed": 0,
        "seconds": 0.0,
        "error": "",
    }


def _result(curves, seeds=(0,), sizes=(10, 40, 160)):
    """A fem1d result whose curves are ``{(method, layout): f(n, seed)}``."""
    rows = [
        _row(m, lay, n, s, f(n, s)) for (m, lay), f in curves.items() for n in sizes for s in seeds
    ]
    return ConvergenceResult(STUDIES["fem1d"], rows)


def _lines(ax, prefix):
    return [ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith(prefix)]


def test_plot_draws_reference_slopes_over_the_data_range():
    res = _result({("fem-full", "random"): lambda n, s: 3.0 * n**-1.5})
    fig = res.plot()
    ax = fig.axes[0]
    refs = _lines(ax, "reference ")
    assert [ln.get_label() for ln in refs] == [
        "reference N^-1/2",
        "reference N^-1",
        "reference N^-2",
    ]
    for ln, p in zip(refs, (-0.5, -1.0, -2.0), strict=True):
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        slope = np.polyfit(np.log(x), np.log(y), 1)[0]
        assert slope == pytest.approx(p, abs=1e-12)
        assert x.min() == pytest.approx(10) and x.max() == pytest.approx(160)
        assert y[np.argmin(x)] == pytest.approx(3.0 * 10**-1.5, rel=1e-12)  # anchored at the data
        assert ln.get_color() == "0.55" and ln.get_linestyle() == "--"
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "reference N^-1" in legend
    plt.close(fig)


def test_plot_shows_the_seed_spread_only_with_several_seeds():
    curve = {("fem-lumped", "random"): lambda n, s: (1.0 + 0.5 * s) / n}
    one = _result(curve, seeds=(0,)).plot()
    assert not [c for c in one.axes[0].collections if (c.get_gid() or "").startswith("seed spread")]
    two = _result(curve, seeds=(0, 1)).plot()
    (band,) = [c for c in two.axes[0].collections if (c.get_gid() or "").startswith("seed spread")]
    assert band.get_gid() == "seed spread fem-lumped random"
    v = np.concatenate([p.vertices for p in band.get_paths()])
    for n in (10, 40, 160):  # the band spans seed 0 (1/n) to seed 1 (1.5/n) at every N
        ys = v[np.isclose(v[:, 0], n), 1]
        assert ys.min() == pytest.approx(1.0 / n, rel=1e-12)
        assert ys.max() == pytest.approx(1.5 / n, rel=1e-12)
    plt.close(one)
    plt.close(two)


def test_plot_names_coincident_curves_in_one_legend_entry():
    res = _result(
        {
            ("fem-full", "regular"): lambda n, s: 2.0 * n**-2.0,
            ("fem-lumped", "regular"): lambda n, s: 2.0 * n**-2.0 * (1 + 1e-4),
            ("fem-lumped", "random"): lambda n, s: 2.0 * n**-2.0 * (1 + 1e-2),
        }
    )
    fig = res.plot()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "fem-full regular (-2.00) = fem-lumped regular" in legend
    # within 0.1 % relative (the lines overlay): one curve; 1 % apart: its own entry
    assert "fem-lumped random (-2.00)" in legend
    assert not any(t.startswith("fem-lumped regular") for t in legend)
    plt.close(fig)


def test_module_examples():
    import doctest

    from partdiff import figures

    res = doctest.testmod(figures, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
