"""Convergence engine: metric definitions, exponent fits, and the document's curves.

The fast tests check the engine against exact answers (hand-computable errors, an
exact power law). The slow-marked tests rerun the document's studies and assert
the fitted exponents of the main curves, so a regression in any operator shows
up (``pytest -m slow``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import partdiff as pdf
from partdiff.convergence import error_metrics, fit_exponent


def test_error_metrics_by_hand():
    exact = np.array([1.0, -1.0, 2.0, 0.0])
    approx = np.array([1.1, -1.0, 1.8, 0.1])
    e = error_metrics(approx, exact, deep=np.array([True, True, False, False]))
    assert e["L2_all"] == pytest.approx(math.sqrt((0.01 + 0.04 + 0.01) / 6.0), rel=1e-14)
    assert e["L2_deep"] == pytest.approx(math.sqrt(0.01 / 2.0), rel=1e-14)
    assert e["L1"] == pytest.approx(0.4 / 4, rel=1e-14)
    rms = math.sqrt(6.0 / 4)
    assert e["max"] == pytest.approx(0.2 / rms, rel=1e-14)
    assert e["med"] == pytest.approx(np.median([0.1, 0.0, 0.2, 0.1]) / rms, rel=1e-14)


def test_error_metrics_vector_field_uses_euclidean_norm():
    exact = np.array([[3.0, 4.0], [0.0, 0.0]])
    approx = np.array([[3.0, 4.0], [3.0, 4.0]])
    e = error_metrics(approx, exact)
    assert e["L1"] == pytest.approx(2.5)
    assert e["L2_all"] == pytest.approx(1.0)


def test_fit_exponent_recovers_exact_power_law_through_seed_noise():
    n = np.repeat([10, 20, 40, 80, 160], 3)
    # multiplicative seed noise that averages out in the geometric mean
    noise = np.tile([0.5, 1.0, 2.0], 5)
    err = 3.0 * n**-1.7 * noise
    assert fit_exponent(n, err) == pytest.approx(-1.7, abs=1e-12)
    assert math.isnan(fit_exponent([10, 10], [1.0, 2.0]))


def test_fem1d_study_regular_grid_converges_at_second_order(tmp_path):
    res = pdf.convergence(
        "fem1d",
        layouts=["regular"],
        sizes=[20, 40, 80, 160],
        seeds=[0],
        progress=False,
        out=tmp_path,
    )
    assert res.exponent("fem-lumped", "regular") == pytest.approx(-2.0, abs=0.1)
    assert res.exponent("fem-full", "regular") == pytest.approx(-2.0, abs=0.1)
    doc = json.loads((tmp_path / "fem1d.json").read_text())
    assert len(doc["table"]) == 8
    assert (tmp_path / "fem1d.png").stat().st_size > 1000
    assert (
        (tmp_path / "fem1d.csv").read_text().splitlines()[0].startswith("quantity,function,method")
    )


def test_unknown_study_and_empty_sweep_raise():
    with pytest.raises(ValueError, match="unknown study"):
        pdf.convergence("nope")
    with pytest.raises(ValueError, match="non-empty"):
        pdf.convergence("fem1d", sizes=[], progress=False)


# -- the document's figures (slow) -----------------------------------------------------

SEEDS = [0, 1, 2]


@pytest.mark.slow
def test_fig_5_5_fem1d_exponents():
    res = pdf.convergence(
        "fem1d", sizes=[10 * 2**k for k in range(10)], seeds=SEEDS, progress=False
    )
    assert res.exponent("fem-full", "regular") == pytest.approx(-2.0, abs=0.2)
    assert res.exponent("fem-lumped", "regular") == pytest.approx(-2.0, abs=0.2)
    assert res.exponent("fem-full", "random") == pytest.approx(-2.0, abs=0.2)
    assert res.exponent("fem-lumped", "random") == pytest.approx(-1.0, abs=0.2)


@pytest.mark.slow
def test_fig_5_6_poisson1d_exponents():
    res = pdf.convergence(
        "poisson1d", sizes=[10 * 2**k for k in range(10)], seeds=SEEDS, progress=False
    )
    for layout in ("regular", "random"):
        for m in ("fem-full", "fem-lumped"):
            assert res.exponent(m, layout) == pytest.approx(-2.0, abs=0.2)


def _largest_n_error(res, method, layout, metric, quantity=None, function=None) -> float:
    """Geometric mean over seeds of ``metric`` at the largest N of one curve."""
    rows = [
        r
        for r in res.table
        if r["method"] == method
        and r["layout"] == layout
        and (quantity is None or r["quantity"] == quantity)
        and (function is None or r["function"] == function)
    ]
    n = max(r["N"] for r in rows)
    return float(np.exp(np.mean([np.log(r[metric]) for r in rows if r["N"] == n])))


@pytest.mark.slow
def test_fig_5_9_fem2d_exponents():
    res = pdf.convergence(
        "fem2d", sizes=[100 * 4**k for k in range(5)], seeds=SEEDS, progress=False
    )
    assert res.exponent("fem-lumped", "regular") == pytest.approx(-1.0, abs=0.2)
    assert res.exponent("fem-full", "regular") == pytest.approx(-1.0, abs=0.2)
    # "does not converge": a flat error, at the level measured (relative L2 at N = 25 600);
    # a zero operator (error 1 at every N) or a broken one fails the level bands
    levels = {
        ("fem-lumped", "random"): (0.45, 0.9),
        ("fem-full", "random"): (1.1, 1.8),
        ("fem-lumped", "perturbed"): (0.1, 0.3),
        ("fem-full", "perturbed"): (0.35, 0.65),
    }
    for (m, layout), (lo, hi) in levels.items():
        assert res.exponent(m, layout) == pytest.approx(0.0, abs=0.2)
        assert lo < _largest_n_error(res, m, layout, "L2_all") < hi


@pytest.mark.slow
def test_fig_5_2_gradient_converges_divergence_does_not():
    res = pdf.convergence(
        "graddiv", sizes=[100 * 4**k for k in range(5)], seeds=SEEDS, progress=False
    )
    assert res.exponent("voronoi", "random", "L1", quantity="gradient") == pytest.approx(
        -0.5, abs=0.2
    )
    assert res.exponent("voronoi", "random", "L1", quantity="divergence") == pytest.approx(
        0.0, abs=0.2
    )
    # flat at the measured level (L1 ≈ 1.2; a zero operator gives mean |2π cos 2πx| = 4)
    assert 0.8 < _largest_n_error(res, "voronoi", "random", "L1", quantity="divergence") < 1.6
    assert res.exponent("fem", "random", "L1", quantity="gradient") == pytest.approx(-0.5, abs=0.2)
    assert res.exponent("fem", "random", "L1", quantity="divergence") == pytest.approx(
        -0.5, abs=0.2
    )


@pytest.mark.slow
def test_divgrad_and_constant_neighbour_sph_do_not_converge_on_random_points():
    res = pdf.convergence(
        "laplacians2d",
        methods=["fem-divgrad", "sph"],
        layouts=["random"],
        sizes=[100 * 4**k for k in range(5)],
        seeds=SEEDS,
        progress=False,
    )
    # "does not converge": the error does not fall with N (for constant-neighbour
    # SPH it even grows, as |∇f| · disorder / h ~ N^(1/2)); two-sided bands around the
    # measured exponents, and the level of the flat fem-divgrad error (relative L2 ≈ 0.45;
    # a zero operator gives 1)
    assert res.exponent("fem-divgrad", "random") == pytest.approx(0.0, abs=0.2)
    assert 0.3 < _largest_n_error(res, "fem-divgrad", "random", "L2_all") < 0.8
    assert res.exponent("sph", "random") == pytest.approx(0.47, abs=0.2)


@pytest.mark.slow
def test_fig_7_3_sme_converges_on_random_2d_points_lme_does_not():
    res = pdf.convergence(
        "maxent2d",
        methods=["sme", "lme"],
        sizes=[100 * 4**k for k in range(5)],
        seeds=SEEDS,
        progress=False,
    )
    for fn in ("cos2d_x", "cos2d"):
        assert res.exponent("sme", "random", "med", function=fn) <= -0.4
        # LME does not converge: flat (measured -0.07) at a median error of ~0.2 of
        # rms(∇²f) (a zero operator gives ~1)
        assert -0.1 <= res.exponent("lme", "random", "med", function=fn) <= 0.15
        assert 0.1 < _largest_n_error(res, "lme", "random", "med", function=fn) < 0.4


def test_result_round_trips_through_json(tmp_path):
    res = pdf.convergence("fem1d", layouts=["regular"], sizes=[10, 20], seeds=[0], progress=False)
    res.to_json(tmp_path / "r.json")
    back = pdf.ConvergenceResult.from_json(tmp_path / "r.json")
    assert back.study == res.study
    assert back.table == res.table
    assert back.exponent("fem-lumped", "regular") == res.exponent("fem-lumped", "regular")
