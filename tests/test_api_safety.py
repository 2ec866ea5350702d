"""No silent wrong answers from the operator API: default boundary rows, ambiguous masks,
options checked against the method, results that keep their row information,
near-duplicates, the fem-full operator's algebra, and advice that works."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as sla

import partdiff as pdf
from partdiff import layouts

SEED = 20261217


def _cloud(n=2000, seed=SEED):
    return np.random.default_rng(seed).random((n, 2))


@pytest.mark.parametrize("method", ["fem-lumped", "fem-divgrad", "covolume"])
def test_boundary_layer_rows_are_empty_by_default_and_listed(method):
    pts = _cloud()
    f = (pts**2).sum(axis=1) + np.sin(3 * pts[:, 0])
    lap = 4 - 9 * np.sin(3 * pts[:, 0])
    kw = {"closure": "box", "box": (0, 0, 1, 1)} if method == "covolume" else {}
    L, info = pdf.laplacian(pts, method, return_info=True, **kw)
    layer = pdf.Particles(pts).boundary_layer
    np.testing.assert_array_equal(info.boundary, layer)
    assert set(pdf.Particles(pts).hull) <= set(layer)
    assert L[info.boundary].nnz == 0  # those rows are empty
    np.testing.assert_array_equal(np.sort(np.r_[info.boundary, info.evaluated]), np.arange(2000))
    err = np.abs(L @ f - lap)[info.evaluated]
    # evaluated rows approximate the operator (random FEM does not converge: O(1) error,
    # measured median 0.6-0.8, 90th percentile 2-3)
    assert np.median(err) < 1.5 and np.percentile(err, 90) < 5
    # the natural rows are there on request, and they are the bad ones (90th percentile
    # measured 170-2000)
    L_all = pdf.laplacian(pts, method, boundary="none", **kw)
    bad = np.abs(L_all @ f - lap)[info.boundary]
    assert np.percentile(bad, 90) > 20 * np.percentile(err, 90)


def test_periodic_clouds_have_no_boundary_rows():
    x = layouts.periodic_layout("random", 400, seed=SEED).points
    _, info = pdf.laplacian(x, "covolume", closure="periodic", return_info=True)
    assert info.boundary.size == 0 and info.evaluated.size == 400


def test_integer_masks_are_refused_as_ambiguous():
    pts = _cloud(100)
    m = np.zeros(100, dtype=int)
    m[[0, 5]] = 1
    with pytest.raises(ValueError, match="0s and 1s"):
        pdf.laplacian(pts, "fem-lumped", boundary=m)
    L = pdf.laplacian(pts, "fem-lumped", boundary=m.astype(bool))
    L2 = pdf.laplacian(pts, "fem-lumped", boundary=np.flatnonzero(m))
    assert L[[0, 5]].nnz == 0
    np.testing.assert_array_equal(L.toarray(), L2.toarray())
    with pytest.raises(ValueError, match="boundary must be"):
        pdf.laplacian(pts, "fem-lumped", boundary="ring")


def test_misspelt_and_foreign_options_name_the_public_function_and_the_valid_ones():
    pts = _cloud(200)
    with pytest.raises(TypeError, match=r"laplacian\(method='sph'\).*kernal.*valid options: .*kernel"):
        pdf.laplacian(pts, "sph", kernal="wendland")
    with pytest.raises(TypeError, match=r"gradient\(method='fem'\).*g_star"):
        pdf.gradient(pts, "fem", g_star=0.25)
    with pytest.raises(TypeError, match="boundary_rule"):
        pdf.laplacian(pts, "fem-lumped", boundary_rule="lump")  # only fem-full has it
    assert pdf.operators.options("laplacian", "sph") == ("eta", "h", "k", "kernel")
    assert "boundary_rule" in pdf.operators.options("laplacian", "fem-full")
    with pytest.raises(ValueError, match="unknown method 'fem'"):
        pdf.laplacian(pts, "fem")


def test_row_information_survives_arithmetic_through_the_info():
    c = layouts.layout("random", 400, 2, seed=SEED)
    L, info = pdf.laplacian(c.points, "sme", boundary=c.boundary, on_failure="drop", return_info=True)
    assert info.failed.size == L.failed.size
    M = 2 * L  # a new matrix: the convenience attributes are gone ...
    assert not hasattr(M, "failed")
    # ... the info is not: it names the rows that are empty for either reason
    assert M[info.failed].nnz == 0 and M[info.boundary].nnz == 0
    assert info.status is not None and info.method == "sme"


def test_near_duplicates_warn_naming_the_pair():
    pts = _cloud(300)
    pts[17] = pts[250] + [1e-15, 0.0]
    with pytest.warns(pdf.NearDuplicateWarning, match="particles 17 and 250"):
        pdf.laplacian(pts, "fem-lumped", boundary="none")
    P = pdf.Particles(pts)
    with pytest.warns(pdf.NearDuplicateWarning):
        P.laplacian("sph", boundary="none")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        P.gradient("sph", boundary="none")  # warned once per particle set
        pdf.laplacian(_cloud(300), "fem-lumped")  # ordinary clouds do not warn


def test_fem_full_supports_transpose_products_and_densifying():
    c = layouts.layout("random", 300, 2, seed=SEED)
    L = pdf.laplacian(c.points, "fem-full", boundary=c.boundary)
    A = L.toarray()
    rng = np.random.default_rng(0)
    y = rng.random(L.shape[0])
    scale = np.abs(A).max()
    np.testing.assert_allclose(L.T @ y, A.T @ y, atol=1e-11 * scale)
    np.testing.assert_allclose(L.H @ y, A.T @ y, atol=1e-11 * scale)
    np.testing.assert_allclose(L.T.toarray(), A.T, atol=1e-11 * scale)
    np.testing.assert_allclose((2 * L) @ y, 2 * (A @ y), atol=1e-11 * scale)
    np.testing.assert_allclose((L @ L) @ y, A @ (A @ y), atol=1e-9 * scale**2)
    X = rng.random((L.shape[0], 3))
    np.testing.assert_allclose(L @ X, A @ X, atol=1e-11 * scale)
    # an iterative solver works on it (spsolve needs entries and does not: documented)
    interior = ~c.boundary
    b = A @ np.where(interior, y, 0.0)
    x, code = sla.gmres(L, b, rtol=1e-12, maxiter=2000)
    assert code == 0
    np.testing.assert_allclose((A @ x)[interior], b[interior], atol=1e-8 * np.abs(b).max())
    L.TOARRAY_MAX = 10
    with pytest.raises(ValueError, match="dense"):
        L.toarray()


def test_same_input_same_message_and_advice_that_works():
    line = np.column_stack([np.linspace(0, 1, 10), np.linspace(0, 2, 10)])
    with pytest.raises(pdf.GeometryError) as a:
        pdf.Delaunay(line)
    with pytest.raises(pdf.GeometryError) as b:
        pdf.laplacian(line, "fem-lumped", boundary="none")
    assert str(a.value) == str(b.value) and "collinear" in str(a.value)
    pts = _cloud(50)
    pts[30] = pts[3]
    with pytest.raises(pdf.GeometryError, match="3 and 30") as e:
        pdf.laplacian(pts, "fem-lumped")
    # the advice is accepted by the function that gives it
    assert "duplicates=" not in str(e.value)
    with pytest.raises(pdf.GeometryError, match="duplicates='merge'"):
        pdf.Delaunay(pts)
    assert pdf.Delaunay(pts, duplicates="merge").merged[30] == 3
