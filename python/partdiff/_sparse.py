"""Hand-over of the core's CSR operators to ``scipy.sparse``."""

from __future__ import annotations

import scipy.sparse as sp


def csr_from_parts(parts) -> sp.csr_array:
    """Wrap ``(data, indices, indptr, shape)`` from the core as a ``csr_array``, no copy."""
    data, indices, indptr, shape = parts
    return sp.csr_array((data, indices, indptr), shape=shape, copy=False)
