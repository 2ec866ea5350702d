"""Run configuration of a particle simulation: numerics and run options.

The physical set-up (particles, masses, domain, gravity, sound speed) comes from a
scenario (:mod:`partdiff.sim.scenarios`); :class:`SimConfig` holds what the user
chooses about the run itself, with the option names of docs/definitions.md §10.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

SCHEMES = ("sph", "voronoi")
PLANNED_SCHEMES: tuple = ()
VISCOUS_OPERATORS = ("morris", "monaghan", "fem", "covolume", "sme")
#: viscous operators of each scheme; the first is the default
SCHEME_VISCOUS = {"sph": ("morris", "monaghan"), "voronoi": ("fem", "covolume", "sme")}
#: h / Δx of a Voronoi run when none is given: the kernel serves only the wall
#: extrapolation and the time-step rule there (its support, 2.6 Δx, reaches the fluid
#: from the second wall layer)
VORONOI_H_FACTOR = 1.3
KERNELS = ("wendland", "cubic", "gaussian")
DENSITIES = ("summation", "continuity")


@dataclass
class SimConfig:
    """Numerical and run options of :func:`partdiff.simulate`.

    Parameters
    ----------
    scheme : str
        ``"sph"`` (kernel-sum volumes, document §4.3.2) or ``"voronoi"`` (closed Voronoi
        cells with exact volume derivatives and a FEM viscosity, document §4.3.1, §5.1,
        §8.1; docs/simulation.md).
    t_end : float
        Simulated time to reach (seconds).
    viscosity : float or None
        Kinematic viscosity ν (m²/s); 0 is inviscid; None takes the scenario's value.
    viscous_operator : str or None
        SPH: ``"morris"`` (Morris et al. 1997 / document eq. 5.5 with Brookshaw's factor
        2) or ``"monaghan"`` (Monaghan 2005 / Cleary 1998). Voronoi: ``"fem"`` (lumped P1
        Laplacian on the current triangulation), ``"covolume"`` or ``"sme"`` (the SME
        Laplacian rebuilt every step on the neighbours within the kernel support; FEM
        weights where a node has no usable SME row: at a free surface, ill-conditioned
        or anti-diffusive rows; docs/simulation.md). None: the scheme's first.
    alpha : float or None
        Artificial viscosity α (Monaghan 1992); None: the scenario's value when the run is
        inviscid, 0 when a physical viscosity is given.
    kernel : str
        ``"wendland"`` (C2, default), ``"cubic"`` or ``"gaussian"``.
    density : str or None
        ``"summation"`` (the document's kernel-sum volumes) or ``"continuity"`` (density
        integrated in time with δ-SPH diffusion); None takes the scenario's choice.
    delta : float
        δ-SPH coefficient of the continuity density.
    transport : bool, float or None
        Transport-velocity correction: particles move with ``v`` plus a shift of strength
        ``p_t`` that keeps them regularly spaced; for flows without a free surface
        (summation density, no clamp). SPH: the shift a uniform background pressure
        gives (Adami, Hu & Adams 2013); Voronoi: towards each cell's centroid, projected
        onto the motions that keep every cell area to first order. A number is ``p_t``
        in units of ρ₀c₀² (True: 1; False or 0: off); None takes the scenario's choice
        (Taylor–Green: 5, see docs/simulation.md).
    h_factor : float or None
        h / Δx; None takes the scenario's value.
    skin_factor : float
        Verlet skin in units of h.
    cfl, visc_cfl, force_cfl : float
        Time-step factors (acoustic 0.25, viscous 0.125, force 0.25).
    dt : float or None
        A fixed time step instead of the adaptive rule.
    output_every : float or None
        Simulated time between snapshots (None: t_end / 20).
    monitor_every : float or None
        Simulated time between monitor rows (None: output_every / 10).
    max_steps : int or None
        Stop after this many steps in total (a checkpoint is written).
    seed : int
        Seed of random initial data (periodic box).
    workers : int or None
        Threads for the Rust core (None: all cores, or RAYON_NUM_THREADS).
    eta : float
        Voronoi: radius of the disks closing the free-surface cells, in units of Δx.
    """

    scheme: str = "sph"
    t_end: float = 1.0
    viscosity: float | None = None
    viscous_operator: str | None = None
    alpha: float | None = None
    kernel: str = "wendland"
    density: str | None = None
    delta: float = 0.1
    transport: bool | float | None = None
    h_factor: float | None = None
    skin_factor: float = 0.3
    cfl: float = 0.25
    visc_cfl: float = 0.125
    force_cfl: float = 0.25
    dt: float | None = None
    output_every: float | None = None
    monitor_every: float | None = None
    max_steps: int | None = None
    seed: int = 0
    workers: int | None = None
    eta: float = 1.0
    extra: dict = field(default_factory=dict)

    def validate(self) -> SimConfig:
        """Check every option; raise ``ValueError`` naming the first bad one."""
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {self.scheme!r}; expected one of {SCHEMES}")
        ops = SCHEME_VISCOUS[self.scheme]
        if self.viscous_operator is not None and self.viscous_operator not in ops:
            raise ValueError(
                f"unknown viscous_operator {self.viscous_operator!r} for scheme "
                f"{self.scheme!r}; expected one of {ops}"
            )
        if not (math.isfinite(float(self.eta)) and self.eta > 0):
            raise ValueError(f"eta must be finite and > 0, got {self.eta}")
        if self.kernel not in KERNELS:
            raise ValueError(f"unknown kernel {self.kernel!r}; expected one of {KERNELS}")
        if self.density is not None and self.density not in DENSITIES:
            raise ValueError(f"unknown density {self.density!r}; expected one of {DENSITIES}")
        if self.transport is not None and not (
            isinstance(self.transport, bool | int | float)
            and math.isfinite(float(self.transport))
            and float(self.transport) >= 0
        ):
            raise ValueError(
                f"transport must be True, False, None or a number >= 0, got {self.transport!r}"
            )
        if not (math.isfinite(float(self.delta)) and self.delta >= 0):
            raise ValueError(f"delta must be finite and >= 0, got {self.delta}")
        _positive(self.t_end, "t_end")
        for name in ("viscosity", "alpha"):
            x = getattr(self, name)
            if x is not None and not (math.isfinite(float(x)) and float(x) >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {x}")
        for name in ("h_factor", "dt", "output_every", "monitor_every"):
            x = getattr(self, name)
            if x is not None:
                _positive(x, name)
        for name in ("cfl", "visc_cfl", "force_cfl"):
            _positive(getattr(self, name), name)
        if not (math.isfinite(self.skin_factor) and self.skin_factor >= 0):
            raise ValueError(f"skin_factor must be finite and >= 0, got {self.skin_factor}")
        if self.max_steps is not None and (
            int(self.max_steps) != self.max_steps or self.max_steps < 0
        ):
            raise ValueError(f"max_steps must be a non-negative integer, got {self.max_steps}")
        if self.workers is not None and (int(self.workers) != self.workers or self.workers < 1):
            raise ValueError(f"workers must be a positive integer, got {self.workers}")
        if int(self.seed) != self.seed:
            raise ValueError(f"seed must be an integer, got {self.seed}")
        return self

    @property
    def viscous(self) -> str:
        """The viscous operator used: the given one or the scheme's default."""
        return self.viscous_operator or SCHEME_VISCOUS[self.scheme][0]

    def to_dict(self) -> dict:
        """The options as a JSON-able dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SimConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        names = {f.name for f in dataclasses.fields(cls)}
        bad = set(d) - names
        if bad:
            raise ValueError(f"unknown simulation options {sorted(bad)}")
        return cls(**d)


def _positive(x, name: str) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {x!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return x
