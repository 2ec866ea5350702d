"""The CSR hand-over from the core to scipy.sparse."""

import numpy as np

from partdiff import _core
from partdiff._sparse import csr_from_parts


def test_csr_parts_become_a_scipy_csr_array_with_intp_indices():
    parts = _core._csr_identity(5)
    data, indices, indptr, shape = parts
    assert shape == (5, 5)
    assert indices.dtype == np.intp and indptr.dtype == np.intp
    m = csr_from_parts(parts)
    np.testing.assert_array_equal(m.toarray(), np.eye(5))
    # no copy on the way: the csr_array keeps the arrays the core handed over
    assert np.shares_memory(m.data, data)
