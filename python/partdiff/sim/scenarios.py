"""The scenarios of docs/definitions.md §5 as particle set-ups, and the user's own.

Each function returns a :class:`Setup`: fluid and wall particles (one array, fluid
first), masses, the domain box with its periodic axes, and the physical parameters.
Fluid starts on a square lattice of spacing Δx (cell centres). Masses are
``ρ_init · V_lattice`` with ``V_lattice = 1/Σ_b W_ab`` of an infinite lattice, so the
SPH density of a lattice particle is exactly ``ρ_init`` (the kernel sum differs from
``1/Δx²`` by 1 % at h = 1.3 Δx); scenarios that start at rest under gravity give
``ρ_init`` the hydrostatic value ``ρ(p = ρ₀ g (H − y))`` of the equation of state, so
the column starts in equilibrium instead of falling onto itself. Walls are several
layers of fixed particles on the same lattice (enough to fill the kernel support).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _core

GAMMA = 7


@dataclass
class Setup:
    """A particle set-up ready for :func:`partdiff.sim.driver.run`.

    Attributes
    ----------
    name : str
        Scenario name.
    x, v : ndarray (N, 2)
        Positions and velocities (walls: zero velocity).
    m : ndarray (N,)
        Masses.
    fluid : ndarray (N,) bool
        False for wall particles.
    lo, hi : tuple
        Domain box; ``periodic`` its periodic axes.
    spacing, h_factor : float
        Δx and h/Δx.
    rho0, c0, background : float
        Equation of state (Tait, γ = 7) and background pressure; ``clamp`` sets p ≥ 0.
    density : str
        Default SPH density form (``"summation"`` or ``"continuity"``).
    transport : float
        Default pressure ``p_t`` of the transport-velocity correction (both schemes), in
        units of ρ₀c₀² (0: off; for flows without a free surface).
    body : tuple
        Body acceleration (gravity, driving force).
    nu, alpha : float
        Default kinematic and artificial viscosity.
    front : tuple or None
        (wall_x, floor_y, band) of the dam-break monitors.
    params : dict
        Physical parameters reported in ``run.params``.
    t_end : float
        Default end time.
    mass_volume : float or None
        The lattice volume the masses were made with (``m = ρ V``), so that another
        scheme can make them ``ρ`` times its own lattice volume (the Voronoi cell Δx²);
        None when the caller gave the masses (used as they are).
    """

    name: str
    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    fluid: np.ndarray
    lo: tuple
    hi: tuple
    periodic: tuple
    spacing: float
    h_factor: float
    rho0: float
    c0: float
    background: float = 0.0
    clamp: bool = False
    body: tuple = (0.0, 0.0)
    nu: float = 0.0
    alpha: float = 0.0
    kernel: str = "wendland"
    density: str = "summation"
    transport: float = 0.0
    front: tuple | None = None
    params: dict = field(default_factory=dict)
    t_end: float = 1.0
    mass_volume: float | None = None

    @property
    def n_fluid(self) -> int:
        """Number of fluid particles."""
        return int(self.fluid.sum())

    @property
    def n_wall(self) -> int:
        """Number of wall particles."""
        return int((~self.fluid).sum())


def lattice(nx: int, ny: int, dx: float, x0: float = 0.0, y0: float = 0.0) -> np.ndarray:
    """Cell centres of an ``nx × ny`` lattice of spacing ``dx`` from ``(x0, y0)``, row by row.

    >>> lattice(2, 1, 0.5)
    array([[0.25, 0.25],
           [0.75, 0.25]])
    """
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    return np.column_stack([x0 + (i.ravel() + 0.5) * dx, y0 + (j.ravel() + 0.5) * dx])


def kernel_support(kernel: str) -> float:
    """Support radius of the kernel in units of h."""
    return 3.0 if kernel == "gaussian" else 2.0


def wall_layers(kernel: str, h_factor: float) -> int:
    """Wall layers needed to fill the kernel support of a fluid particle at the wall."""
    return math.ceil(kernel_support(kernel) * h_factor - 1e-9)


def lattice_volume(kernel: str, h: float, dx: float) -> float:
    """``1/Σ_b W_ab`` of a particle in an infinite square lattice (computed in Rust)."""
    return _core.sim_lattice_volume(kernel, h, dx)


def hydrostatic_density(p, rho0: float, c0: float, background: float = 0.0):
    """Density of the Tait equation of state (γ = 7) at pressure ``p``."""
    b = rho0 * c0**2 / GAMMA
    return rho0 * ((np.asarray(p, dtype=float) - background) / b + 1.0) ** (1.0 / GAMMA)


def _tank_walls(nx: int, ny_tank: int, dx: float, layers: int) -> np.ndarray:
    """Wall particles around a tank ``[0, nx dx] × [0, ny_tank dx]`` (left, right, bottom)."""
    i, j = np.meshgrid(
        np.arange(-layers, nx + layers), np.arange(-layers, ny_tank), indexing="xy"
    )
    i, j = i.ravel(), j.ravel()
    keep = ~((i >= 0) & (i < nx) & (j >= 0))
    return np.column_stack([(i[keep] + 0.5) * dx, (j[keep] + 0.5) * dx])


def _periodic_columns(kernel: str, h_factor: float) -> int:
    """The fewest lattice columns of a periodic axis: the neighbour radius (kernel support
    plus the default Verlet skin, in units of Δx) must stay below half the period."""
    from .config import SimConfig

    return math.floor(2.0 * (kernel_support(kernel) + SimConfig.skin_factor) * h_factor) + 1


def _check_resolution(resolution, least: int = 4, why: str = "") -> int:
    if isinstance(resolution, bool) or int(resolution) != resolution or resolution < least:
        raise ValueError(f"resolution must be an integer >= {least}{why}, got {resolution!r}")
    return int(resolution)


def _sound_speed(speed: float, mach: float) -> float:
    """c₀ = ``speed`` / ``mach``; the weakly compressible model needs ``0 < mach ≤ 0.1``
    (c₀ at least 10 × the flow's speed scale, docs/definitions.md §5)."""
    try:
        m = float(mach)
    except (TypeError, ValueError):
        m = math.nan
    if not (math.isfinite(m) and 0.0 < m <= 0.1):
        raise ValueError(
            f"mach must be in (0, 0.1] (c0 at least 10 x the flow's speed scale), got {mach!r}"
        )
    # speed × (1/mach), not speed / mach: 1/0.1 rounds to exactly 10, so the default is
    # bit for bit 10 × speed
    return speed * (1.0 / m)


def _tank_setup(name, fluid, nx_tank, ny_tank, dx, hf, kernel, rho0, c0, g, depth, **kw):
    layers = wall_layers(kernel, hf)
    walls = _tank_walls(nx_tank, ny_tank, dx, layers)
    vlat = lattice_volume(kernel, hf * dx, dx)
    p0 = rho0 * g * np.clip(depth - fluid[:, 1], 0.0, None)
    m = np.concatenate(
        [hydrostatic_density(p0, rho0, c0) * vlat, np.full(len(walls), rho0 * vlat)]
    )
    x = np.vstack([fluid, walls])
    fl = np.zeros(len(x), dtype=bool)
    fl[: len(fluid)] = True
    width, height = nx_tank * dx, ny_tank * dx
    return Setup(
        name=name,
        x=x,
        v=np.zeros_like(x),
        m=m,
        fluid=fl,
        lo=(-layers * dx, -layers * dx),
        hi=(width + layers * dx, 1.5 * height),
        periodic=(False, False),
        spacing=dx,
        h_factor=hf,
        rho0=rho0,
        c0=c0,
        clamp=True,
        body=(0.0, -g),
        kernel=kernel,
        mass_volume=vlat,
        **kw,
    )


def hydrostatic(
    resolution: int = 20,
    *,
    depth: float = 1.0,
    width: float = 2.0,
    g: float = 9.81,
    rho0: float = 1000.0,
    h_factor: float = 2.0,
    kernel: str = "wendland",
    alpha: float = 0.1,
    density: str = "continuity",
    mach: float = 0.1,
) -> Setup:
    """Fluid at rest in a tank: ``resolution`` particles across the depth H.

    The fluid (H deep, ``width`` wide) starts on a lattice with the hydrostatic density
    and should stay at rest with ``p = ρ₀ g (H − y)``. c₀ = √(2gH) / ``mach`` (the
    free-fall speed over the depth; 10 × by default). Defaults: continuity density with δ-SPH (the summation
    density's surface deficit, clamped, excites a row-alternating pressure mode that the
    symmetric gradient cannot see: ~10 % pressure error) and h = 2Δx (at 1.3Δx the
    lattice second moment of Wendland C2 makes the equilibrium pressure 3.7 % high).

    >>> s = hydrostatic(8)
    >>> s.n_fluid, s.params["H"], s.density
    (128, 1.0, 'continuity')
    """
    n = _check_resolution(resolution)
    dx = depth / n
    nx = round(width / dx)
    c0 = _sound_speed(math.sqrt(2.0 * g * depth), mach)
    fluid = lattice(nx, n, dx)
    s = _tank_setup(
        "hydrostatic", fluid, nx, round(1.5 * n), dx, h_factor, kernel, rho0, c0, g,
        depth, alpha=alpha, density=density,
    )
    s.params = {"H": depth, "W": nx * dx, "g": g, "rho0": rho0, "c0": c0}
    s.t_end = 2.0
    return s


def dam_break(
    resolution: int = 40,
    *,
    a: float = 0.05715,
    g: float = 9.81,
    rho0: float = 1000.0,
    h_factor: float = 1.3,
    kernel: str = "wendland",
    alpha: float = 0.1,
    mach: float = 0.1,
) -> Setup:
    """Martin & Moyce (1952) dam break, n² = 2: a column a wide and 2a high against the
    left wall of a tank 4a long and 4a high, released at t = 0 (docs/definitions.md §5).

    ``resolution`` particles across the column width a. Default a = 2.25 in (their
    larger column). c₀ = √(2g · 2a) / ``mach`` (10 × by default); artificial
    viscosity α = 0.1 (the value of PySPH's ``dam_break_2d``), no physical viscosity. Default end T = t√(2g/a) = 4.

    >>> s = dam_break(10)
    >>> s.n_fluid, round(s.params["H"] / s.params["a"], 6)
    (200, 2.0)
    """
    n = _check_resolution(resolution)
    dx = a / n
    c0 = _sound_speed(math.sqrt(2.0 * g * 2.0 * a), mach)
    fluid = lattice(n, 2 * n, dx)
    s = _tank_setup(
        "dam-break", fluid, 4 * n, 4 * n, dx, h_factor, kernel, rho0, c0, g, 2.0 * a,
        alpha=alpha, front=(0.0, 0.0, 0.1 * a),
    )
    s.params = {"a": a, "H": 2.0 * a, "L": 4 * a, "g": g, "rho0": rho0, "c0": c0,
                "T_scale": math.sqrt(2.0 * g / a)}
    s.t_end = 4.0 / math.sqrt(2.0 * g / a)
    return s


def poiseuille(
    resolution: int = 20,
    *,
    L: float = 1e-3,
    nu: float = 1e-6,
    F: float = 2e-4,
    rho0: float = 1000.0,
    h_factor: float = 2.0,
    kernel: str = "wendland",
    mach: float = 0.1,
) -> Setup:
    """Body-force driven flow between plates at y = 0 and y = L, periodic in x, from rest
    (Morris, Fox & Zhu 1997: L = 1 mm, ν = 10⁻⁶ m²/s, F = 2·10⁻⁴ m/s²).

    ``resolution`` particles across the gap. c₀ = v_max / ``mach`` (10 v_max by default)
    with v_max = F L²/(8ν). The
    periodic length is L, or at coarse resolutions the few more columns that keep the
    neighbour radius (kernel support plus Verlet skin) below half the period (the flow
    does not depend on x). h = 2 Δx by default: the Morris viscous operator is off by
    the kernel's lattice second moment, −3.6 % at h = 1.3 Δx and −0.2 % at 2 Δx for
    Wendland C2 (README, Simulation). Default end: the viscous time L²/ν.

    >>> s = poiseuille(10)
    >>> s.n_fluid, s.periodic
    (100, (True, False))
    """
    n = _check_resolution(resolution)
    dx = L / n
    vmax = F * L**2 / (8.0 * nu)
    c0 = _sound_speed(vmax, mach)
    layers = wall_layers(kernel, h_factor)
    nx = max(n, _periodic_columns(kernel, h_factor))
    fluid = lattice(nx, n, dx)
    walls = np.vstack(
        [lattice(nx, layers, dx, 0.0, -layers * dx), lattice(nx, layers, dx, 0.0, L)]
    )
    vlat = lattice_volume(kernel, h_factor * dx, dx)
    x = np.vstack([fluid, walls])
    fl = np.zeros(len(x), dtype=bool)
    fl[: len(fluid)] = True
    s = Setup(
        name="poiseuille", x=x, v=np.zeros_like(x), m=np.full(len(x), rho0 * vlat),
        fluid=fl, lo=(0.0, -layers * dx), hi=(nx * dx, L + layers * dx), periodic=(True, False),
        spacing=dx, h_factor=h_factor, rho0=rho0, c0=c0, body=(F, 0.0), nu=nu,
        kernel=kernel, mass_volume=vlat,
    )
    s.params = {"L": L, "nu": nu, "F": F, "rho0": rho0, "c0": c0, "v_max": vmax,
                "t_visc": L**2 / nu}
    s.t_end = L**2 / nu
    return s


def taylor_green(
    resolution: int = 50,
    *,
    L: float = 1.0,
    U: float = 1.0,
    Re: float = 100.0,
    rho0: float = 1.0,
    h_factor: float = 2.0,
    kernel: str = "wendland",
    background: float | None = None,
    transport: float | bool = 5.0,
    mach: float = 0.1,
) -> Setup:
    """Taylor–Green vortex in the doubly periodic square of side L at Re = U L/ν = 100:
    u = −U cos(2πx/L) sin(2πy/L), v = U sin(2πx/L) cos(2πy/L) (docs/definitions.md §5).

    c₀ = U / ``mach`` (10 U by default; the Voronoi scheme's decay-rate error falls
    with the Mach number as well as with Δx, docs/simulation.md); h = 2 Δx (see
    :func:`poiseuille`). Both schemes run with the transport-velocity correction at
    ``p_t = transport`` · ρ₀c₀² (5 by default: for SPH the paper's 1 leaves bursts of
    particle disorder with this kernel; without it the Voronoi scheme's lattice
    collapses at the stagnation points, docs/simulation.md), and then need no background
    pressure in the equation of state; without it (``transport=0``) the background is
    ρ₀U² (twice the largest |p| of the vortex, so that p > 0 everywhere). Default end:
    t = 1 (kinetic energy e^(−16π²νt/L²) = 0.21).

    >>> s = taylor_green(10)
    >>> s.n_fluid, s.periodic
    (100, (True, True))
    """
    n = _check_resolution(
        resolution, _periodic_columns(kernel, h_factor),
        f" for kernel {kernel!r} at h_factor {h_factor} (the kernel support plus the Verlet "
        "skin must stay below half the period)",
    )
    dx = L / n
    nu = U * L / Re
    c0 = _sound_speed(U, mach)
    x = lattice(n, n, dx)
    k = 2 * np.pi / L
    v = np.column_stack(
        [-U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]), U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])]
    )
    vlat = lattice_volume(kernel, h_factor * dx, dx)
    transport = float(transport)
    if not (math.isfinite(transport) and transport >= 0):
        raise ValueError(f"transport must be a number >= 0, got {transport!r}")
    if background is None:
        pb = 0.0 if transport > 0 else rho0 * U**2
    else:
        pb = float(background)
    s = Setup(
        name="taylor-green", x=x, v=v, m=np.full(len(x), rho0 * vlat),
        fluid=np.ones(len(x), dtype=bool), lo=(0.0, 0.0), hi=(L, L), periodic=(True, True),
        spacing=dx, h_factor=h_factor, rho0=rho0, c0=c0, background=pb, nu=nu,
        kernel=kernel, mass_volume=vlat, transport=transport,
    )
    s.params = {"L": L, "U": U, "Re": Re, "nu": nu, "rho0": rho0, "c0": c0,
                "background": pb, "decay_rate": 16 * np.pi**2 * nu / L**2}
    s.t_end = 1.0
    return s


def periodic_box(
    resolution: int = 32,
    *,
    L: float = 1.0,
    U: float = 1.0,
    rho0: float = 1.0,
    h_factor: float = 1.3,
    kernel: str = "wendland",
    background: float | None = None,
    seed: int = 0,
    mach: float = 0.1,
) -> Setup:
    """Closed periodic box, inviscid, random initial velocities (uniform in [−U, U]²,
    mean removed): total momentum must stay at its initial value and energy be
    conserved up to a bounded drift that shrinks with the time step.

    c₀ = √2 U / ``mach`` (the largest initial speed; 10 × by default); background
    pressure ρ₀c₀²/10 keeps p > 0 through density fluctuations of ~10 %.

    >>> s = periodic_box(8, seed=1)
    >>> s.n_fluid, bool(abs(s.v.sum(axis=0)).max() < 1e-12)
    (64, True)
    """
    n = _check_resolution(
        resolution, _periodic_columns(kernel, h_factor),
        f" for kernel {kernel!r} at h_factor {h_factor} (the kernel support plus the Verlet "
        "skin must stay below half the period)",
    )
    dx = L / n
    rng = np.random.default_rng(seed)
    x = lattice(n, n, dx)
    v = rng.uniform(-U, U, size=x.shape)
    v -= v.mean(axis=0)
    c0 = _sound_speed(math.sqrt(2.0) * U, mach)
    vlat = lattice_volume(kernel, h_factor * dx, dx)
    pb = 0.1 * rho0 * c0**2 if background is None else float(background)
    s = Setup(
        name="periodic-box", x=x, v=v, m=np.full(len(x), rho0 * vlat),
        fluid=np.ones(len(x), dtype=bool), lo=(0.0, 0.0), hi=(L, L), periodic=(True, True),
        spacing=dx, h_factor=h_factor, rho0=rho0, c0=c0, background=pb, kernel=kernel, mass_volume=vlat,
    )
    s.params = {"L": L, "U": U, "rho0": rho0, "c0": c0, "background": pb, "seed": seed}
    s.t_end = 0.5
    return s


def custom(
    fluid,
    walls=None,
    *,
    velocities=None,
    masses=None,
    spacing: float | None = None,
    box=None,
    periodic=(False, False),
    rho0: float = 1000.0,
    c0: float | None = None,
    max_speed: float | None = None,
    gravity=(0.0, -9.81),
    viscosity: float = 0.0,
    alpha: float | None = None,
    h_factor: float = 1.3,
    kernel: str = "wendland",
    background: float = 0.0,
    clamp: bool = True,
    t_end: float = 1.0,
) -> Setup:
    """The user's own problem: fluid and wall particle positions as arrays, physical
    parameters as keywords.

    Parameters
    ----------
    fluid : array (Nf, 2)
        Fluid particle positions.
    walls : array (Nw, 2), optional
        Fixed wall particles (several layers, on the fluid's spacing).
    velocities : array (Nf, 2), optional
        Initial fluid velocities (default rest).
    masses : array (Nf + Nw,) or (Nf,), optional
        Masses; default ``ρ₀ V_lattice(spacing)`` for every particle.
    spacing : float, optional
        Initial particle spacing Δx; default the median nearest-neighbour distance of
        the fluid.
    box : (x0, y0, x1, y1), optional
        Domain; default the bounding box of all particles grown by 2 Δx (and 50 %
        upwards, where fluid may splash). Every particle must lie inside.
    periodic : (bool, bool)
        Periodic axes of the box.
    rho0, c0 : float
        Reference density and sound speed; default c₀ = 10 × max(``max_speed``, the
        largest initial speed, √(2|g|H) with H the height of the fluid).
    gravity : (gx, gy)
        Body acceleration.
    viscosity, alpha : float
        Kinematic viscosity ν and artificial viscosity α (default 0.1 if ν = 0, else 0).
    background, clamp : float, bool
        Background pressure and the p ≥ 0 clamp (free surfaces).

    >>> import numpy as np
    >>> f = lattice(10, 10, 0.1)
    >>> w = np.vstack([lattice(16, 3, 0.1, -0.3, -0.3)])
    >>> s = custom(f, w, spacing=0.1)
    >>> s.n_fluid, s.n_wall
    (100, 48)
    """
    from .._validate import as_points

    f = as_points(fluid, name="fluid", dims=(2,))
    w = np.zeros((0, 2)) if walls is None else as_points(walls, name="walls", dims=(2,), min_points=0)
    nf, nw = len(f), len(w)
    if spacing is None:
        if nf < 2:
            raise ValueError("spacing is needed with fewer than 2 fluid particles")
        from ..geometry import KDTree

        d, _ = KDTree(f).query(f, k=2)
        spacing = float(np.median(d.reshape(nf, -1)[:, 1]))
    if not (math.isfinite(float(spacing)) and spacing > 0):
        raise ValueError(f"spacing must be finite and > 0, got {spacing}")
    dx = float(spacing)
    if nw:
        from ..geometry import KDTree

        d, i = KDTree(w).query(f, k=1)
        d, i = d.reshape(nf, -1)[:, 0], i.reshape(nf, -1)[:, 0]
        bad = np.flatnonzero(d < 0.5 * dx)
        if bad.size:
            a = int(bad[0])
            raise ValueError(
                f"fluid particle {a} overlaps wall particle {int(i[a])} (distance {d[a]:.3e} "
                f"< half the spacing {0.5 * dx:.3e}); {bad.size} fluid particle(s) overlap walls"
            )
    v = np.zeros((nf, 2)) if velocities is None else np.asarray(velocities, dtype=float)
    if v.shape != (nf, 2) or not np.isfinite(v).all():
        raise ValueError(f"velocities must be a finite array of shape ({nf}, 2), got {v.shape}")
    g = np.asarray(gravity, dtype=float)
    if g.shape != (2,) or not np.isfinite(g).all():
        raise ValueError(f"gravity must be two finite numbers, got {gravity!r}")
    x = np.vstack([f, w])
    if box is None:
        lo = x.min(axis=0) - 2 * dx
        hi = x.max(axis=0) + 2 * dx
        hi[1] += 0.5 * (hi[1] - lo[1])
        box = (lo[0], lo[1], hi[0], hi[1])
    box = tuple(float(b) for b in box)
    if len(box) != 4 or not (box[2] > box[0] and box[3] > box[1]):
        raise ValueError(f"box must be (x0, y0, x1, y1) with x1 > x0 and y1 > y0, got {box}")
    per = tuple(bool(p) for p in periodic)
    for k, (a0, a1) in enumerate([(box[0], box[2]), (box[1], box[3])]):
        hi_ok = x[:, k] < a1 if per[k] else x[:, k] <= a1
        out = np.flatnonzero(~((x[:, k] >= a0) & hi_ok))
        if out.size:
            a = int(out[0])
            what = f"fluid particle {a}" if a < nf else f"wall particle {a - nf}"
            raise ValueError(f"{what} at {x[a].tolist()} lies outside the box {box}")
    vlat = lattice_volume(kernel, h_factor * dx, dx)
    if masses is None:
        m = np.full(nf + nw, rho0 * vlat)
    else:
        m = np.asarray(masses, dtype=float)
        if m.shape == (nf,):
            m = np.concatenate([m, np.full(nw, rho0 * vlat)])
        if m.shape != (nf + nw,) or not (np.isfinite(m).all() and (m > 0).all()):
            raise ValueError(
                f"masses must be positive, finite, of shape ({nf},) or ({nf + nw},)"
            )
    height = float(np.ptp(f[:, 1])) + dx
    scale = max(
        float(max_speed or 0.0),
        float(np.sqrt((v**2).sum(axis=1)).max()) if nf else 0.0,
        math.sqrt(2.0 * float(np.hypot(*g)) * height),
    )
    if c0 is None:
        if scale <= 0:
            raise ValueError("give c0 or max_speed: the flow has no velocity scale")
        c0 = 10.0 * scale
    if not (math.isfinite(float(c0)) and c0 > 0):
        raise ValueError(f"c0 must be finite and > 0, got {c0}")
    fl = np.zeros(nf + nw, dtype=bool)
    fl[:nf] = True
    s = Setup(
        name="custom", x=x, v=np.vstack([v, np.zeros((nw, 2))]), m=m, fluid=fl,
        lo=(box[0], box[1]), hi=(box[2], box[3]), periodic=per, spacing=dx,
        h_factor=float(h_factor), rho0=float(rho0), c0=float(c0), background=float(background),
        clamp=bool(clamp), body=(float(g[0]), float(g[1])), nu=float(viscosity),
        alpha=(0.1 if viscosity == 0 else 0.0) if alpha is None else float(alpha),
        kernel=kernel, mass_volume=vlat if masses is None else None,
    )
    s.params = {"rho0": float(rho0), "c0": float(c0), "g": g.tolist(), "spacing": dx}
    s.t_end = float(t_end)
    return s


SCENARIOS = {
    "hydrostatic": hydrostatic,
    "dam-break": dam_break,
    "poiseuille": poiseuille,
    "taylor-green": taylor_green,
    "periodic-box": periodic_box,
}
