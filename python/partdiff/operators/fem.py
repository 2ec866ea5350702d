"""Piecewise-linear finite elements (Galerkin) in 1D and 2D.

Document §4.2 (eq. 4.2, the cotangent formula) and §5.3; docs/definitions.md §3 item 1. With the
hat functions ``s_a`` of a mesh (1D: segments between consecutive nodes; 2D: a
counter-clockwise triangulation):

* stiffness ``Λ_ab = −∫ ∇s_a·∇s_b`` (2D: ``½ (cot θ_ab + cot θ'_ab)``),
* consistent mass ``m_ab = ∫ s_a s_b`` (1D ``h/3``, ``h/6``; 2D ``A/6``, ``A/12`` per
  triangle) and lumped mass ``m_a = Σ_b m_ab``,
* ``G_ab = ∫ s_a ∇s_b`` (one matrix per component).

Operators: the lumped Laplacian ``m₀⁻¹ Λ`` (``fem-lumped``); the full Laplacian
``m⁻¹ Λ`` (``fem-full``, a factorised :class:`FemFullLaplacian`); the gradient
``m₀⁻¹ G``; the divergence ``−m₀⁻¹ Gᵀ``, adjoint of the gradient as in the generic
particle formulation (document §4.3.1, eqs. 4.7 and 4.15), equal to ``m₀⁻¹ G·v`` on
interior rows; their product div∘grad (``fem-divgrad``); and the inverse (Poisson)
problem ``Λ f = m g`` with Dirichlet nodes (the document's §5.3.1 swaps ``f`` and
``g``, docs/definitions.md §9).

Boundary nodes (a ``boundary`` mask) carry known values and act as neighbours, but
nothing is evaluated on them: their rows are zero. ``closure="periodic"`` meshes a
periodic cell instead (no boundary), triangulated in Rust from the points and their
ghost images (``operators::fem::periodic_triangles``). Every builder takes positions or a
:class:`partdiff.Particles`, whose mesh is built once and shared. The Rust core
(``src/operators/fem``) has the derivations; the tests check every exactness claim.

Diagnostics that apply to any operator (consistency residuals, symmetry, largest
eigenvalue of the symmetric part) are in :mod:`partdiff.diagnostics`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator

from .. import _core
from .._sparse import csr_from_parts
from .._validate import as_mask, as_optional_mask, as_points, as_values
from ..particles import Particles, as_particles

__all__ = [
    "FemFullLaplacian",
    "fem_divergence",
    "fem_divgrad",
    "fem_gradient",
    "fem_gradient_matrices",
    "fem_laplacian",
    "fem_mass",
    "fem_poisson",
    "fem_stiffness",
]


# -- meshes --------------------------------------------------------------------------


def _triangulate(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise Delaunay triangles ``(m, 3)`` intp of ``(n, 2)`` points.

    The one place that chooses the triangulator: partdiff's Bowyer–Watson, run by
    ``fem::delaunay_triangles`` in the Rust core. Ties: on a regular grid every cell is
    cocircular and either diagonal is Delaunay, and an arbitrary mix of diagonals makes
    the 2D FEM Laplacian fail to converge even on the regular layout. The points are
    therefore triangulated after a tiny shear ``x += 1e-7 (y − y_min)`` (an affine map,
    so a periodic set stays periodic), which cuts every grid cell along the same
    diagonal; the triangles are then oriented counter-clockwise for the unsheared points
    by the exact orientation test (one that the shear flattens is dropped).
    """
    return _core.fem_delaunay_triangles(np.ascontiguousarray(points, dtype=np.float64))


def _as_simplices(simplices, n: int) -> np.ndarray:
    a = np.asarray(simplices)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"simplices must have shape (m, 3), got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"simplices must be an integer array, got dtype {a.dtype}")
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ValueError(f"simplices must index the {n} points (values in [0, {n}))")
    return np.ascontiguousarray(a, dtype=np.intp)


def _periodic_triangles(points: np.ndarray, box) -> tuple[np.ndarray, np.ndarray]:
    """The periodic FEM triangulation of points filling ``box`` (Rust
    ``fem::periodic_triangles``): ``(simplices, offsets)``, ``(m, 3)`` intp
    counter-clockwise triangles of node indices and ``(m, 3, 2)`` int32 image offsets
    (vertex ``k`` of triangle ``t`` sits at ``points[simplices[t, k]] + offsets[t, k] *
    period``), built from the points and their ghost images with the same tie-breaking
    shear as :func:`_triangulate`, checked to tile the torus.
    """
    return _core.fem_periodic_triangles(np.ascontiguousarray(points, dtype=np.float64), box)


def _particles(points, closure=None, box=None) -> Particles:
    """``points`` as a :class:`partdiff.Particles` with FEM's closure rules: None or
    ``"periodic"`` (default box: the unit cell); a box closure does not apply to raw
    points (FEM meshes the points themselves). A :class:`Particles` is used as it is."""
    if isinstance(points, Particles):
        return as_particles(points, closure, box)
    if closure not in (None, "periodic"):
        if closure == "box":
            raise ValueError(
                "closure='box' does not apply to FEM, which meshes the points themselves; "
                "add a boundary ring (partdiff.layouts) or use closure='periodic'"
            )
        raise ValueError(f"closure must be None or 'periodic', got {closure!r}")
    if closure is None and box is not None:
        raise ValueError("box is only used with closure='periodic'")
    pts = as_points(points, dims=(1, 2), min_points=2)
    if closure == "periodic" and box is None:
        box = (0.0,) * pts.shape[1] + (1.0,) * pts.shape[1]  # the unit cell
    return Particles(pts, closure, box)


def _mesh(points, simplices=None, closure=None, box=None):
    """The core mesh and the points: ``(mesh, points)``.

    ``points`` may be a :class:`partdiff.Particles`, whose mesh is built once and kept
    (its closure decides: periodic meshes the torus, a box is not used by FEM).
    """
    P = _particles(points, closure, box)
    if simplices is None:
        return P._fem_mesh(), P.points
    pts = P.points
    if pts.shape[1] == 1:
        raise ValueError("simplices are only used in 2D; 1D elements join sorted nodes")
    if P.closure == "periodic":
        try:
            tris, offs = simplices
        except (TypeError, ValueError):
            raise ValueError(
                "with closure='periodic', simplices must be a pair (simplices, offsets)"
            ) from None
        tris = _as_simplices(tris, len(pts))
        offs = np.asarray(offs)
        if offs.shape != (len(tris), 3, 2) or not np.issubdtype(offs.dtype, np.integer):
            raise ValueError(
                f"offsets must be an integer array of shape ({len(tris)}, 3, 2), got "
                f"{offs.shape} {offs.dtype}"
            )
        offs = np.ascontiguousarray(offs, dtype=np.int32)
        x0, y0, x1, y1 = P.box
        return _core.FemMesh.from_periodic_triangles(pts, tris, offs, (x1 - x0, y1 - y0)), pts
    return _core.FemMesh.from_triangles(pts, _as_simplices(simplices, len(pts))), pts


# -- matrices ------------------------------------------------------------------------


def fem_stiffness(points, simplices=None, *, closure=None, box=None) -> sp.csr_array:
    """Stiffness matrix ``Λ_ab = −∫ ∇s_a·∇s_b`` of linear elements.

    Parameters
    ----------
    points : (n,) or (n, 1) or (n, 2) array_like
        Node positions. 1D nodes may come in any order.
    simplices : (m, 3) int array_like, optional
        Counter-clockwise triangles (2D only). Default: the Delaunay triangulation.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    K : (n, n) scipy.sparse.csr_array
        Symmetric, zero row sums, negative semi-definite. In 2D the cotangent
        formula (document eq. 4.2).

    Examples
    --------
    >>> import numpy as np
    >>> K = fem_stiffness(np.array([0.0, 0.5, 1.0]))
    >>> K.toarray()
    array([[-2.,  2.,  0.],
           [ 2., -4.,  2.],
           [ 0.,  2., -2.]])
    """
    mesh, _ = _mesh(points, simplices, closure, box)
    return csr_from_parts(mesh.stiffness())


def fem_mass(points, simplices=None, *, lumped: bool = False, closure=None, box=None):
    """Consistent mass matrix ``m_ab = ∫ s_a s_b`` or the lumped masses ``m_a = ∫ s_a``.

    Parameters
    ----------
    points : (n,) or (n, d) array_like, d in {1, 2}
    simplices : (m, 3) int array_like, optional
        Counter-clockwise triangles (2D). Default: Delaunay.
    lumped : bool, optional
        Return the lumped masses (row sums) instead of the matrix.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    m : (n, n) scipy.sparse.csr_array, or (n,) ndarray if ``lumped``
        The lumped masses sum to the measure of the meshed domain.

    Examples
    --------
    >>> import numpy as np
    >>> fem_mass(np.array([0.0, 0.25, 1.0]), lumped=True)
    array([0.125, 0.5  , 0.375])
    """
    mesh, _ = _mesh(points, simplices, closure, box)
    if lumped:
        return mesh.lumped_mass()
    return csr_from_parts(mesh.mass())


def fem_gradient_matrices(
    points, simplices=None, *, closure=None, box=None
) -> tuple[sp.csr_array, ...]:
    """The matrices ``G_ab = ∫ s_a ∂_i s_b``, one per dimension.

    Parameters
    ----------
    points : (n,) or (n, d) array_like
    simplices : (m, 3) int array_like, optional

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    G : tuple of d (n, n) scipy.sparse.csr_array
    """
    mesh, _ = _mesh(points, simplices, closure, box)
    return tuple(csr_from_parts(p) for p in mesh.gradient_matrices())


# -- operators -----------------------------------------------------------------------


class FemFullLaplacian(LinearOperator):
    """The full-mass FEM Laplacian ``g = m⁻¹ Λ f`` as a factorised linear operator.

    ``L @ f`` solves the sparse mass system (Cholesky factor computed once in Rust).
    Build it with :func:`fem_laplacian` (``variant="full"``).

    Boundary rows: the Galerkin rows of interior nodes ``I`` couple to the unknown
    Laplacian ``g_B`` on the Dirichlet nodes ``B``, whose own rows of ``Λ`` are not a
    Laplacian (the document computes nothing on boundary particles, §5.3). Rules
    (``boundary_rule``):

    * ``"extrapolate"`` (default): ``g_B`` is the linear least-squares extrapolation of
      ``g`` from the interior nodes within two mesh edges of ``B``; solves
      ``(m_II + m_IB W) g_I = (Λ f)_I`` by sparse LU. Exact whenever ``∇²f`` is linear
      (every cubic in 1D, any node set); ``N⁻²`` in 1D for ``sin 2πx`` and ``cos 2πx``.
    * ``"lump"``: ``m_IB`` moved onto the diagonal — the document's mass lumping
      (§4.2.1) applied to the boundary columns only (``g_B`` = its interior
      neighbour's ``g``). Exact when ``∇²f`` is constant; first order next to the
      boundary (``N⁻¹·⁵`` in 1D on ``sin 2πx``).
    * ``"exclude"``: boundary nodes "do not appear in the matrices" (§4.2.2):
      ``m_II g_I = (Λ f)_I − m_IB g_B`` with ``g_B = 0`` in ``L @ f`` (right for the
      document's ``sin`` test functions, an ``O(1)`` error next to the boundary
      otherwise) or a given ``g_B`` in :meth:`apply`.

    The output is 0 at boundary nodes. Without a mask, ``m g = Λ f`` is solved over
    all nodes.

    ``m⁻¹ Λ`` is a dense matrix, so this is a :class:`scipy.sparse.linalg.LinearOperator`,
    not a sparse matrix. What works: ``L @ f`` and ``L.dot(f)`` (one sparse solve per
    vector, or per column of a 2-D array), ``L.T @ y`` / ``L.H @ y`` (the transposed
    solve), products and sums with other operators (``L @ M``, ``2 * L``, ``L + K``, lazy
    :class:`LinearOperator` compositions), iterative solvers that take a
    ``LinearOperator`` (``scipy.sparse.linalg.gmres(L, b)``, ``bicgstab``, ``eigs``), and
    :meth:`toarray` for small ``n`` (``n`` solves; refused above ``TOARRAY_MAX`` nodes).
    What does not: sparse-matrix methods (``.nnz``, ``.tocsr()``, indexing) and direct
    sparse solvers such as ``scipy.sparse.linalg.spsolve``, which need the matrix
    entries; use ``L.toarray()`` (small ``n``) or an iterative solver instead.

    Attributes
    ----------
    stiffness : (n, n) scipy.sparse.csr_array
    mass : (n, n) scipy.sparse.csr_array
    boundary : (n,) bool ndarray
    boundary_rule : str
    """

    def __init__(self, core, boundary: np.ndarray):
        self._core = core
        n = core.num_nodes
        self.boundary = boundary
        self.boundary_rule = core.rule
        self._stiffness = None
        self._mass = None
        super().__init__(dtype=np.float64, shape=(n, n))

    @property
    def stiffness(self) -> sp.csr_array:
        """The stiffness matrix ``Λ``."""
        if self._stiffness is None:
            self._stiffness = csr_from_parts(self._core.stiffness())
        return self._stiffness

    @property
    def mass(self) -> sp.csr_array:
        """The consistent mass matrix ``m``."""
        if self._mass is None:
            self._mass = csr_from_parts(self._core.mass())
        return self._mass

    #: Largest ``n`` for which :meth:`toarray` builds the dense matrix.
    TOARRAY_MAX = 5000

    def _matvec(self, f):
        f = np.ascontiguousarray(np.asarray(f, dtype=np.float64).reshape(-1))
        return self._core.apply(f)

    def _rmatvec(self, y):
        y = np.ascontiguousarray(np.asarray(y, dtype=np.float64).reshape(-1))
        return self._core.apply_transpose(y)

    def _adjoint(self):
        # real operator: the adjoint is the transpose (scipy's default would build it
        # from _rmatvec too; this keeps .T and .H one object type)
        return _Transposed(self)

    def _transpose(self):
        return _Transposed(self)

    def toarray(self) -> np.ndarray:
        """The dense ``(n, n)`` matrix ``m⁻¹ Λ`` (``n`` solves), for ``n <=`` ``TOARRAY_MAX``.

        Raises
        ------
        ValueError
            For larger ``n``: the matrix is dense (``n²`` entries); apply the operator
            instead.
        """
        n = self.shape[0]
        if n > self.TOARRAY_MAX:
            raise ValueError(
                f"fem-full's m⁻¹Λ is dense: {n} × {n} would need {8 * n * n / 1e9:.1f} GB; "
                f"toarray() is limited to n <= {self.TOARRAY_MAX} (apply L @ f instead)"
            )
        return self.matmat(np.eye(n))

    def apply(self, f, g_boundary=None) -> np.ndarray:
        """Apply the operator, optionally with the Laplacian known on the boundary.

        Parameters
        ----------
        f : (n,) array_like
            Nodal values.
        g_boundary : (n_boundary,) or (n,) array_like, optional
            ``∇²f`` at the boundary nodes (in index order, or a full-length array whose
            boundary entries are used). Only with ``boundary_rule="exclude"``.

        Returns
        -------
        g : (n,) ndarray
            The Laplacian at interior nodes, 0 at boundary nodes.
        """
        n = self.shape[0]
        f = as_values(f, n, name="f")
        if g_boundary is None:
            return self._core.apply(f)
        gb = _boundary_values(g_boundary, self.boundary, "g_boundary")
        return self._core.apply_with_boundary(f, gb)


class _Transposed(LinearOperator):
    """``Lᵀ`` of a :class:`FemFullLaplacian` (the transposed sparse solve)."""

    def __init__(self, full: FemFullLaplacian):
        self._full = full
        super().__init__(dtype=np.float64, shape=full.shape)

    def _matvec(self, y):
        return self._full._rmatvec(y)

    def _rmatvec(self, f):
        return self._full._matvec(f)

    def _transpose(self):
        return self._full

    _adjoint = _transpose

    def toarray(self) -> np.ndarray:
        """The dense transpose (see :meth:`FemFullLaplacian.toarray`)."""
        return self._full.toarray().T


def _boundary_values(values, boundary: np.ndarray, name: str) -> np.ndarray:
    """Full-length array from values at the boundary nodes (or a full-length array)."""
    n = boundary.size
    nb = int(np.count_nonzero(boundary))
    v = np.asarray(values, dtype=np.float64)
    out = np.zeros(n)
    if v.ndim == 0:
        out[boundary] = float(v)
    elif v.shape == (nb,):
        out[boundary] = v
    elif v.shape == (n,):
        out[boundary] = v[boundary]
    else:
        raise ValueError(
            f"{name} must have shape ({nb},) (one value per boundary node) or ({n},), got {v.shape}"
        )
    if not np.isfinite(out).all():
        raise ValueError(f"{name} has non-finite values at boundary nodes")
    return out


def fem_laplacian(
    points,
    simplices=None,
    *,
    variant: str = "lumped",
    boundary=None,
    boundary_rule: str = "extrapolate",
    closure=None,
    box=None,
):
    """FEM Laplacian of linear elements, lumped or full mass (document §5.3).

    Parameters
    ----------
    points : (n,) or (n, d) array_like, d in {1, 2}
        Node positions (1D in any order).
    simplices : (m, 3) int array_like, optional
        Counter-clockwise triangles (2D). Default: the Delaunay triangulation.
    variant : {"lumped", "full"}
        ``"lumped"``: ``m₀⁻¹ Λ``, a sparse matrix (``fem-lumped``). ``"full"``:
        ``m⁻¹ Λ`` with the consistent mass, a :class:`FemFullLaplacian` (``fem-full``).
    boundary : (n,) bool or index array, optional
        Dirichlet nodes: their rows are zero (nothing is evaluated on them).
    boundary_rule : {"extrapolate", "lump", "exclude"}
        How the full variant treats the mass coupling to boundary nodes; see
        :class:`FemFullLaplacian`. Ignored by ``"lumped"``.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    L : (n, n) scipy.sparse.csr_array or FemFullLaplacian
        ``(L @ f)[a] ≈ ∇²f(x_a)``.

    Notes
    -----
    In 1D the lumped variant is exact on quadratics for any node set (row ``a`` is
    ``2/(h₋+h₊) [f₊/h₊ + f₋/h₋ − (1/h₋+1/h₊) f_a]``); in 2D both variants vanish on
    linear functions at interior nodes.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([0.0, 0.1, 0.35, 0.4, 0.8, 1.0])
    >>> L = fem_laplacian(x, boundary=[0, 5])
    >>> np.round(L @ (3 * x**2), 12)
    array([0., 6., 6., 6., 6., 0.])
    """
    if variant not in ("lumped", "full"):
        raise ValueError(f"variant must be 'lumped' or 'full', got {variant!r}")
    mesh, pts = _mesh(points, simplices, closure, box)
    b = as_optional_mask(boundary, len(pts))
    if variant == "lumped":
        return csr_from_parts(mesh.laplacian_lumped(b))
    core = mesh.full_laplacian(b, boundary_rule)
    return FemFullLaplacian(core, np.zeros(len(pts), dtype=bool) if b is None else b)


def fem_gradient(
    points, simplices=None, *, boundary=None, closure=None, box=None
) -> tuple[sp.csr_array, ...]:
    """FEM gradient ``(∇f)_a = (1/m_a) Σ_b G_ab f_b`` with ``G_ab = ∫ s_a ∇s_b``.

    Parameters
    ----------
    points : (n,) or (n, d) array_like
    simplices : (m, 3) int array_like, optional
        Counter-clockwise triangles (2D). Default: Delaunay.
    boundary : (n,) bool or index array, optional
        Nodes whose rows are left empty.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    G : tuple of d (n, n) scipy.sparse.csr_array
        ``(G[i] @ f)[a] ≈ ∂f/∂x_i (x_a)``; exact for linear ``f`` at every node.

    Examples
    --------
    >>> import numpy as np
    >>> (gx,) = fem_gradient(np.array([0.0, 0.3, 1.0]))
    >>> np.round(gx @ np.array([1.0, 1.6, 3.0]), 12)
    array([2., 2., 2.])
    """
    mesh, pts = _mesh(points, simplices, closure, box)
    return tuple(csr_from_parts(p) for p in mesh.gradient(as_optional_mask(boundary, len(pts))))


def fem_divergence(
    points, simplices=None, *, boundary=None, closure=None, box=None
) -> tuple[sp.csr_array, ...]:
    """FEM divergence ``D_i = −m₀⁻¹ G_iᵀ``, the adjoint of :func:`fem_gradient`.

    Follows the generic particle formulation (document §4.3.1): divergence and
    gradient use the same geometric vectors with swapped indices and opposite sign,
    so ``Σ_a m_a p_a (∇·v)_a = −Σ_a m_a v_a·(∇p)_a`` exactly. On interior rows this
    equals ``m₀⁻¹ G·v`` (``(1/m_a) ∫ s_a ∇·v_h``); boundary rows carry the boundary
    flux and are not a divergence.

    Parameters
    ----------
    points : (n,) or (n, d) array_like
    simplices : (m, 3) int array_like, optional
    boundary : (n,) bool or index array, optional
        Nodes whose rows are left empty.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    D : tuple of d (n, n) scipy.sparse.csr_array
        ``∇·v ≈ D[0] @ v_x + D[1] @ v_y``.
    """
    mesh, pts = _mesh(points, simplices, closure, box)
    return tuple(csr_from_parts(p) for p in mesh.divergence(as_optional_mask(boundary, len(pts))))


def fem_divgrad(points, simplices=None, *, boundary=None, closure=None, box=None) -> sp.csr_array:
    """The div∘grad Laplacian ``Σ_i D_i m₀⁻¹ G_i`` (``fem-divgrad``).

    ``m₀`` times it is symmetric negative semi-definite. The inner gradient is taken
    at every node; only the output rows of ``boundary`` nodes are emptied.

    Parameters
    ----------
    points : (n,) or (n, d) array_like
    simplices : (m, 3) int array_like, optional
    boundary : (n,) bool or index array, optional

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    L : (n, n) scipy.sparse.csr_array
    """
    mesh, pts = _mesh(points, simplices, closure, box)
    return csr_from_parts(mesh.divgrad(as_optional_mask(boundary, len(pts))))


def fem_poisson(
    points, g, boundary, f_boundary, simplices=None, *, mass: str = "lumped", closure=None, box=None
):
    """Solve the FEM Poisson problem ``Λ f = M g`` with Dirichlet values.

    Finds ``f`` with ``(Λ f)_a = (M g)_a`` at every interior node and
    ``f = f_boundary`` on the boundary nodes: ``(−Λ_II) f_I = −(M g)_I + Λ_IB f_B``,
    solved by sparse Cholesky (document §4.2.1 and §5.3.1, with ``f`` and ``g`` in
    their usual roles; docs/definitions.md §9).

    Parameters
    ----------
    points : (n,) or (n, d) array_like
    g : (n,) array_like
        The source ``∇²f`` at every node (boundary nodes too; used by ``mass="full"``).
    boundary : (n,) bool or index array
        Dirichlet nodes; at least one, and every node must be connected to one.
    f_boundary : scalar, (n_boundary,) or (n,) array_like
        Values of ``f`` on the boundary nodes (in index order), or a full-length
        array whose boundary entries are used.
    simplices : (m, 3) int array_like, optional
    mass : {"lumped", "full"}
        ``M = m₀`` or the consistent mass matrix ``m``.

    closure : {None, "periodic"}, optional
        ``"periodic"``: the points fill a periodic cell (no boundary, every row is
        evaluated); ``simplices``, if given, is then a pair ``(simplices, offsets)`` with
        ``(m, 3, 2)`` integer image offsets. Default: the mesh covers the convex hull.
    box : tuple, optional
        The periodic cell, ``(x0, x1)`` in 1D or ``(x0, y0, x1, y1)`` in 2D (default:
        the unit cell); points must lie in ``[x0, x1)`` (``× [y0, y1)``).

    Returns
    -------
    f : (n,) ndarray
        In 1D nodally exact on quadratics (lumped) and cubics (full) for any node set.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([0.0, 0.2, 0.7, 1.0])
    >>> f = fem_poisson(x, np.full(4, 2.0), [0, 3], [0.0, 1.0])
    >>> np.round(f - x**2, 12) + 0.0
    array([0., 0., 0., 0.])
    """
    mesh, pts = _mesh(points, simplices, closure, box)
    n = len(pts)
    gv = as_values(g, n, name="g")
    b = as_mask(boundary, n)
    if not b.any():
        raise ValueError("the Poisson problem needs at least one boundary (Dirichlet) node")
    fb = _boundary_values(f_boundary, b, "f_boundary")
    return mesh.poisson(gv, b, fb, mass)
