"""SPH operators as sparse matrices (document §4.3.2 and §5.3.3; docs/definitions.md §3 item 3).

Every builder takes the particle positions and returns ``scipy.sparse.csr_array``
operators acting on nodal values, built in Rust in parallel with the GIL released.

Kernels ``W(r, h) = σ_d h^-d w(r/h)``, normalised in 1D, 2D and 3D:
``"wendland"`` (Wendland C2, support 2h), ``"cubic"`` (Monaghan's cubic spline,
support 2h), ``"gaussian"`` (``exp(-q²)`` truncated at 3h and renormalised).

Smoothing length: a fixed ``h``, or (``h=None``) ``h_a = eta * local_h(points, k)[a]``,
the distance to the ``k``-th nearest other particle times ``eta`` (constant neighbour
number; on a square grid ``local_h`` with ``k = 6`` is ``√2 Δx``, in 1D with ``k = 2`` it is
``Δx``). Pairs use ``h_ab = (h_a + h_b) / 2``; neighbours are the ``b`` with
``r_ab < support · h_ab``.

Formulas (``∇_a W_ab = F(r_ab) (x_a - x_b)``, ``F = W'(r)/r``):

* volume: ``1/V_a = Σ_b W_ab`` (``b = a`` included);
* gradient, eq. 4.17 (``form="symmetric"``): ``(1/V_a) Σ_b (V_a² f_a + V_b² f_b) ∇_a W_ab``;
  ``form="difference"``: ``Σ_b V_b (f_b - f_a) ∇_a W_ab`` (exactly zero on constants);
* divergence (eq. 4.7 with the SPH volume): ``-V_a Σ_b ∇_a W_ab · (v_a - v_b)``; the
  document's eq. 4.16 prints the opposite sign, which holds only if ``∇W_ab`` means
  ``∇_b W_ab``;
* Laplacian, Brookshaw (``form="brookshaw"``, eq. 5.5 with its missing factor 2):
  ``2 Σ_b V_b (f_a - f_b) F_ab``; direct (``form="direct"``, eq. 5.4):
  ``Σ_b V_b f_b ∇²W_ab``.

References
----------
J. J. Monaghan, "Smoothed particle hydrodynamics", Rep. Prog. Phys. 68 (2005) 1703.
L. Brookshaw, Proc. Astron. Soc. Aust. 6 (1985) 207.
"""

from __future__ import annotations

from .._sparse import csr_from_parts
from .._validate import as_optional_mask, real_scalar
from ..particles import _positive_int, as_particles

__all__ = ["sph_divergence", "sph_gradient", "sph_laplacian", "sph_volumes"]

KERNELS = ("wendland", "cubic", "gaussian")
_DEFAULT_K = {1: 2, 2: 6, 3: 12}


def _particles(points, closure=None, box=None):
    """``points`` as a :class:`partdiff.Particles` (SPH takes no closure)."""
    if closure is not None or box is not None:
        raise TypeError("the SPH operators take no closure or box")
    return as_particles(points)


def _setup(points, kernel, h, eta, k):
    """The SPH set-up of ``points`` (a :class:`partdiff.Particles` or positions), built
    once per particle set and parameters; the core checks the parameters."""
    P = as_particles(points)
    if not isinstance(kernel, str):
        raise TypeError(f"kernel must be a string, one of {KERNELS}, got {kernel!r}")
    h = None if h is None else real_scalar(h, "h")
    k = _DEFAULT_K[P.dim] if k is None else _positive_int(k, "k")
    return P, P._sph(kernel, h, real_scalar(eta, "eta"), k)


def sph_volumes(
    points, *, kernel: str = "wendland", h=None, eta: float = 1.3, k=None, return_h=False
):
    """SPH particle volumes ``V_a = 1 / Σ_b W(r_ab, h_ab)`` (document §4.3.2).

    Parameters
    ----------
    points : (n, d) array_like, (n,) for points on a line, or Particles
        Particle positions, ``d`` in {1, 2, 3}.
    kernel : {"wendland", "cubic", "gaussian"}, optional
        Smoothing kernel. Default: "wendland".
    h : float, optional
        Fixed smoothing length. Default: None, i.e. ``h_a = eta * local_h(points, k)``.
    eta : float, optional
        Factor on the local spacing when ``h`` is None. Default: 1.3.
    k : int, optional
        Neighbour that defines the local spacing (default 2 in 1D, 6 in 2D, 12 in 3D).
    return_h : bool, optional
        Also return the smoothing lengths.

    Returns
    -------
    V : (n,) ndarray
    h : (n,) ndarray
        Only if ``return_h``.

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.operators.sph import sph_volumes
    >>> x = np.linspace(0.0, 1.0, 101)
    >>> V = sph_volumes(x, kernel="gaussian", h=0.013)
    >>> bool(abs(V[50] - 0.01) < 1e-4)   # the spacing in the bulk
    True
    """
    _, sph = _setup(points, kernel, h, eta, k)
    v = sph.volumes()
    return (v, sph.h()) if return_h else v


def sph_gradient(
    points,
    *,
    form: str = "symmetric",
    kernel: str = "wendland",
    h=None,
    eta=1.3,
    k=None,
    boundary=None,
):
    """SPH gradient operators, one per dimension: ``∂f/∂x_i ≈ G[i] @ f``.

    Parameters
    ----------
    points : (n, d) array_like, (n,) for points on a line, or Particles
        Particle positions.
    form : {"symmetric", "difference"}, optional
        "symmetric" is eq. 4.17, ``(1/V_a) Σ_b (V_a² f_a + V_b² f_b) ∇_a W_ab`` (the
        pressure gradient that conserves momentum and energy with eq. 4.14);
        "difference" is ``Σ_b V_b (f_b - f_a) ∇_a W_ab``, exactly zero on constants.
    kernel, h, eta, k
        As in :func:`sph_volumes`.
    boundary : (n,) bool or index array, optional
        Particles on which nothing is evaluated (the boundary ring): their rows are
        empty; they still enter as neighbours.

    Returns
    -------
    G : tuple of d (n, n) scipy.sparse.csr_array

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.operators.sph import sph_gradient
    >>> x = np.linspace(0.0, 1.0, 201)
    >>> (G,) = sph_gradient(x, form="difference", kernel="gaussian", h=1.3 / 200)
    >>> bool(abs((G @ (3 * x))[100] - 3.0) < 1e-2)
    True
    """
    P, sph = _setup(points, kernel, h, eta, k)
    b = as_optional_mask(boundary, P.n)
    return tuple(csr_from_parts(p) for p in sph.gradient(form, b))


def sph_divergence(
    points, *, kernel: str = "wendland", h=None, eta: float = 1.3, k=None, boundary=None
):
    """SPH divergence operators: ``∇·v ≈ Σ_i D[i] @ v[:, i]``.

    ``(∇·v)_a = -V_a Σ_b ∇_a W_ab · (v_a - v_b)``, the generic eq. 4.7 with the SPH volume
    (the document's eq. 4.16 with the sign that gives ``∇·x = d``). Exactly zero on
    constant fields.

    Parameters
    ----------
    points : (n, d) array_like, (n,) for points on a line, or Particles
        Particle positions.
    kernel, h, eta, k
        As in :func:`sph_volumes`.
    boundary : (n,) bool or index array, optional
        Particles on which nothing is evaluated (the boundary ring): their rows are
        empty; they still enter as neighbours.

    Returns
    -------
    D : tuple of d (n, n) scipy.sparse.csr_array

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.operators.sph import sph_divergence
    >>> g = np.linspace(0.0, 1.0, 41)
    >>> p = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    >>> Dx, Dy = sph_divergence(p, kernel="gaussian", h=1.3 / 40)
    >>> div = Dx @ p[:, 0] + Dy @ p[:, 1]          # v = x: div v = 2
    >>> bool(abs(div[20 * 41 + 20] - 2.0) < 1e-2)
    True
    """
    P, sph = _setup(points, kernel, h, eta, k)
    b = as_optional_mask(boundary, P.n)
    return tuple(csr_from_parts(p) for p in sph.divergence(b))


def sph_laplacian(
    points,
    *,
    form: str = "brookshaw",
    kernel: str = "wendland",
    h=None,
    eta=1.3,
    k=None,
    boundary=None,
):
    """SPH Laplacian operator: ``∇²f ≈ L @ f``.

    Parameters
    ----------
    points : (n, d) array_like, (n,) for points on a line, or Particles
        Particle positions.
    form : {"brookshaw", "direct"}, optional
        "brookshaw" (``method="sph"``): ``2 Σ_b V_b (f_a - f_b) F_ab`` with
        ``∇W = r F`` (eq. 5.5 with Brookshaw's factor 2; rows sum to zero).
        "direct" (``method="sph-direct"``): eq. 5.4, ``Σ_b V_b f_b ∇²W_ab``.
    kernel, h, eta, k
        As in :func:`sph_volumes`.
    boundary : (n,) bool or index array, optional
        Particles on which nothing is evaluated (the boundary ring): their rows are
        empty; they still enter as neighbours.

    Returns
    -------
    L : (n, n) scipy.sparse.csr_array

    Examples
    --------
    >>> import numpy as np
    >>> from partdiff.operators.sph import sph_laplacian
    >>> g = np.linspace(0.0, 1.0, 41)
    >>> p = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    >>> L = sph_laplacian(p, kernel="gaussian", h=1.3 / 40)
    >>> lap = L @ (p ** 2).sum(axis=1)             # ∇²(x² + y²) = 4
    >>> bool(abs(lap[20 * 41 + 20] - 4.0) < 1e-2)
    True
    """
    P, sph = _setup(points, kernel, h, eta, k)
    b = as_optional_mask(boundary, P.n)
    return csr_from_parts(sph.laplacian(form, b))
