"""Input coercion and validation shared by every public function.

Python coerces (dtype, contiguity); the Rust core only checks. Every error names the
argument and the problem: a ``TypeError`` for a value that is not an array of real
numbers (complex, object, string, date dtypes: NumPy would cast complex numbers to
their real part with only a warning), a ``ValueError`` for a wrong shape or value.
"""

from __future__ import annotations

import numpy as np


class RealTypeError(TypeError, ValueError):
    """A value that is not (an array of) real numbers: a ``TypeError``, and also a
    ``ValueError`` as such input was reported before (so existing handlers still work)."""


# dtype kinds that are not real numbers: complex, object, bytes, str, void, datetime,
# timedelta (booleans and integers are real)
_NOT_REAL = {"c": "complex", "O": "object", "S": "bytes", "U": "str", "V": "void",
             "M": "datetime", "m": "timedelta"}


def as_real(x, *, name: str, what: str = "an array of real numbers") -> np.ndarray:
    """Return ``x`` as a float64 ndarray (any shape).

    Raises
    ------
    TypeError
        If ``x`` is (or holds) complex numbers, objects, strings or dates (a
        :class:`RealTypeError`, which is also a ``ValueError``).
    ValueError
        If ``x`` is not array-like (e.g. ragged nested sequences).
    """
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {what}: {exc}") from None
    kind = _NOT_REAL.get(a.dtype.kind)
    if kind is not None:
        raise RealTypeError(f"{name} must be {what}, got an array of dtype {a.dtype} ({kind})")
    return a.astype(np.float64, copy=False)


def as_points(points, *, name: str = "points", dims=(1, 2), min_points: int = 1) -> np.ndarray:
    """Return ``points`` as a C-contiguous ``(n, d)`` float64 array, validated.

    A 1-D array of length n is taken as n points in 1D. Complex, object or string input
    raises ``TypeError`` (see :func:`as_real`).
    """
    a = as_real(points, name=name, what="a numeric array of shape (n, d)")
    if a.ndim == 1 and 1 in dims:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (n, d), got an array with shape {a.shape}")
    if a.shape[1] not in dims:
        raise ValueError(
            f"{name} must have shape (n, d) with d in {tuple(dims)}, got shape {a.shape}"
        )
    if a.shape[0] < min_points:
        raise ValueError(f"{name} needs at least {min_points} points, got {a.shape[0]}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise ValueError(
            f"{name} has non-finite coordinates at index {idx[:10].tolist()}"
            + (f" and {idx.size - 10} more" if idx.size > 10 else "")
        )
    return np.ascontiguousarray(a)


def as_values(values, n: int, *, name: str = "values") -> np.ndarray:
    """Return nodal ``values`` as a C-contiguous ``(n,)`` float64 array, validated."""
    a = np.ascontiguousarray(as_real(values, name=name, what=f"an array of shape ({n},)"))
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} has non-finite entries at {np.flatnonzero(~np.isfinite(a))[:10]}")
    return a


def as_mask(mask, n: int, *, name: str = "boundary") -> np.ndarray:
    """Return a boolean ``(n,)`` mask; accepts booleans or an index array."""
    a = np.asarray(mask)
    if a.dtype.kind in _NOT_REAL:
        raise RealTypeError(
            f"{name} must be a boolean mask of shape ({n},) or an index array, got dtype {a.dtype}"
        )
    if a.dtype == bool:
        if a.shape != (n,):
            raise ValueError(f"{name} mask must have shape ({n},), got {a.shape}")
        return np.ascontiguousarray(a)
    if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must be a boolean mask of shape ({n},) or an index array")
    if a.size == n and a.size and np.all((a == 0) | (a == 1)):
        raise ValueError(
            f"{name} is an integer array of 0s and 1s of length {n}: a mask or an index list? "
            f"Pass a bool array as a mask (e.g. {name}.astype(bool)) or the indices "
            f"(np.flatnonzero({name}))"
        )
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ValueError(f"{name} indices must lie in [0, {n})")
    out = np.zeros(n, dtype=bool)
    out[a] = True
    return out


def as_optional_mask(mask, n: int, *, name: str = "boundary"):
    """``None``, or :func:`as_mask` of ``mask``."""
    return None if mask is None else as_mask(mask, n, name=name)


def real_scalar(x, name: str) -> float:
    """Return ``x`` as a float; ``TypeError`` naming ``name`` if it is not a real number."""
    a = as_real(x, name=name, what="a real number")
    if a.ndim != 0:
        raise RealTypeError(f"{name} must be a real number, got an array of shape {a.shape}")
    return float(a)


def positive(x, name: str) -> float:
    """Return ``x`` as a float, raising if it is not finite and > 0."""
    x = real_scalar(x, name)
    if not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {x}")
    return x
