"""The CSR hand-over from the core to scipy.sparse."""

import numpy as np

from partdiff import _core
from partdiff._sparse import csr_from_parts


def test_csr_parts_become_a_scipy_csr_array_with_intp_indices():
    # the 1D stiffness of nodes 0, 0.5, 1: a real operator of the core
    mesh = _core.ParticleSet(np.array([[0.0], [0.5], [1.0]])).fem_mesh()
    parts = mesh.stiffness()
    data, indices, indptr, shape = parts
    assert shape == (3, 3)
    assert indices.dtype == np.intp and indptr.dtype == np.intp
    m = csr_from_parts(parts)
    np.testing.assert_array_equal(m.toarray(), [[-2, 2, 0], [2, -4, 2], [0, 2, -2]])
    # no copy on the way: the csr_array keeps the arrays the core handed over
    assert np.shares_memory(m.data, data)
