"""Diagnostics for any operator (docs/definitions.md §3 item 6, document §8.2).

* :func:`consistency_residuals`: residuals on the monomials 1, x, y, x², xy, y²
  (a consistent Laplacian of order 2 reproduces all of them);
* :func:`symmetry_defect`: ``‖L − Lᵀ‖_F / ‖L‖_F`` (action–reaction);
* :func:`max_symmetric_eigenvalue`: the largest eigenvalue of ``(L + Lᵀ)/2``; ≤ 0
  means negative semi-definite, the discrete "second law" of document §8.2.

They accept sparse or dense matrices and ``scipy.sparse.linalg.LinearOperator``
(such as ``laplacian(method="fem-full")``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator

from ._validate import RealTypeError, as_mask, as_points, as_real

__all__ = ["consistency_residuals", "max_symmetric_eigenvalue", "symmetry_defect"]

_MONOMIALS_1D = {"1": (0, 0), "x": (1, 0), "x2": (2, 0)}
_MONOMIALS_2D = {"1": (0, 0), "x": (1, 0), "y": (0, 1), "x2": (2, 0), "xy": (1, 1), "y2": (0, 2)}


def _checked_operator(op, n: int | None = None, name: str = "op"):
    """``op`` itself if it is a real square operator (``(n, n)`` when ``n`` is given):
    sparse, ``LinearOperator`` or dense (returned as a float64 array).

    Raises
    ------
    TypeError
        Complex, object or string entries, or not a matrix at all.
    ValueError
        Not square (or not ``(n, n)``), or non-finite entries.
    """
    if sp.issparse(op) or isinstance(op, LinearOperator):
        dtype, shape = np.dtype(op.dtype), tuple(op.shape)
        if dtype.kind not in "biuf":
            raise RealTypeError(f"{name} must have real entries, got dtype {dtype}")
        if sp.issparse(op) and not np.isfinite(op.data).all():
            raise ValueError(f"{name} has non-finite entries")
        a = op
    else:
        a = as_real(op, name=name, what="a real matrix")
        shape = a.shape
        if not np.isfinite(a).all():
            raise ValueError(f"{name} has non-finite entries")
    if len(shape) != 2 or shape[0] != shape[1]:
        raise ValueError(f"{name} must be a square (n, n) operator, got shape {shape}")
    if n is not None and shape[0] != n:
        raise ValueError(f"{name} must have shape ({n}, {n}) (one row per point), got {shape}")
    return a


def _apply(op, f):
    return np.asarray(op @ f, dtype=np.float64).reshape(-1)


def consistency_residuals(op, points, *, kind: str = "laplacian", rows=None) -> dict:
    """Largest residual of an operator on the monomials 1, x, y, x², xy, y².

    Parameters
    ----------
    op : (n, n) matrix or LinearOperator, or a tuple of d of them
        A Laplacian (``kind="laplacian"``) or a gradient (``kind="gradient"``, the
        tuple of component operators).
    points : (n,) or (n, d) array_like, d in {1, 2}
    kind : {"laplacian", "gradient"}
    rows : (n,) bool or index array, optional
        Rows to check (e.g. the interior nodes). Default: all rows.

    Returns
    -------
    residuals : dict
        Monomial name (``"1"``, ``"x"``, ``"y"``, ``"x2"``, ``"xy"``, ``"y2"``; 1D:
        ``"1"``, ``"x"``, ``"x2"``) → ``max |op p − exact|`` over ``rows`` (for a
        gradient, over all components).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 6)
    >>> from partdiff.operators.fem import fem_laplacian
    >>> L = fem_laplacian(x, boundary=[0, 5])
    >>> r = consistency_residuals(L, x, rows=np.arange(1, 5))
    >>> bool(max(r.values()) < 1e-10)
    True
    """
    pts = as_points(points, dims=(1, 2))
    n, d = pts.shape
    if kind == "gradient":
        if not isinstance(op, (tuple, list)):
            raise RealTypeError("op: a gradient must be given as a tuple of d component operators")
        op = tuple(_checked_operator(g, n, name=f"op[{k}]") for k, g in enumerate(op))
    elif kind == "laplacian":
        op = _checked_operator(op, n)
    sel = np.ones(n, dtype=bool) if rows is None else as_mask(rows, n, name="rows")
    monos = _MONOMIALS_1D if d == 1 else _MONOMIALS_2D
    x = pts[:, 0]
    y = pts[:, 1] if d == 2 else np.zeros(n)
    out = {}
    for name, (i, j) in monos.items():
        f = x**i * y**j
        if kind == "laplacian":
            exact = i * (i - 1) * x ** max(i - 2, 0) * y**j + j * (j - 1) * x**i * y ** max(
                j - 2, 0
            )
            res = _apply(op, f) - exact
        elif kind == "gradient":
            if len(op) != d:
                raise ValueError(f"a gradient needs {d} component operators, got {len(op)}")
            grads = [i * x ** max(i - 1, 0) * y**j, j * x**i * y ** max(j - 1, 0)][:d]
            res = np.concatenate([_apply(g, f) - e for g, e in zip(op, grads, strict=True)])
            sel_all = np.tile(sel, d)
            out[name] = float(np.max(np.abs(res[sel_all]), initial=0.0))
            continue
        else:
            raise ValueError(f"kind must be 'laplacian' or 'gradient', got {kind!r}")
        out[name] = float(np.max(np.abs(res[sel]), initial=0.0))
    return out


def _as_matrix(op, n_max: int = 4000):
    op = _checked_operator(op)
    if sp.issparse(op):
        return sp.csr_array(op, dtype=np.float64)
    if isinstance(op, LinearOperator):
        n = op.shape[1]
        if n > n_max:
            raise ValueError(
                f"materialising a {n}×{n} LinearOperator is too costly (limit {n_max})"
            )
        a = np.asarray(op @ np.eye(n), dtype=np.float64)
        if not np.isfinite(a).all():
            raise ValueError("op has non-finite entries")
        return sp.csr_array(a)
    return sp.csr_array(op)


def symmetry_defect(op) -> float:
    """Relative asymmetry ``‖L − Lᵀ‖_F / ‖L‖_F`` (0 for a symmetric operator).

    Parameters
    ----------
    op : (n, n) sparse or dense matrix, or a LinearOperator (materialised; n ≤ 4000)

    Returns
    -------
    defect : float
    """
    a = _as_matrix(op)
    norm = sp.linalg.norm(a)
    return 0.0 if norm == 0 else float(sp.linalg.norm(a - a.T) / norm)


def max_symmetric_eigenvalue(op, *, rows=None) -> float:
    """Largest eigenvalue of the symmetric part ``(L + Lᵀ)/2``.

    A value ≤ 0 (to round-off) means the operator is negative semi-definite, the
    discrete "second law" of document §8.2.

    Parameters
    ----------
    op : (n, n) sparse or dense matrix, or a LinearOperator (materialised; n ≤ 4000)
    rows : (n,) bool or index array, optional
        Restrict to the principal submatrix of these nodes (e.g. the interior).

    Returns
    -------
    lam : float
    """
    a = _as_matrix(op)
    if rows is not None:
        idx = np.flatnonzero(as_mask(rows, a.shape[0], name="rows"))
        a = a[idx][:, idx]
    s = ((a + a.T) * 0.5).tocsr()
    if s.shape[0] <= 2000:
        return float(np.linalg.eigvalsh(s.toarray())[-1])
    from scipy.sparse.linalg import eigsh

    return float(eigsh(s, k=1, which="LA", return_eigenvectors=False, tol=1e-10)[0])
